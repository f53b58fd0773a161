//! The motion model: skeletons and their channels, motions (channel curves over frames),
//! rotations and the sines and cosines of channel angles they are built from, Euler
//! unwrapping, forward kinematics, and the name globs every layer above matches joints and
//! motions with.

pub mod glob;
pub mod kinematics;
pub mod motion;
pub mod rotation;
pub mod skeleton;
pub mod trig;
pub mod unwrap;
