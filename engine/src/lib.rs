//! # mocapdb
//!
//! An embedded motion-capture database engine, after Cardle, Vlachos, Brooks and Gunopulos,
//! *Fast Motion Capture Matching with Replicated Motion Editing*. This crate is the library
//! users embed: motions and skeletons, BVH and ASF/AMC import and export, forward kinematics,
//! the feature spaces matching compares, body-part groups, a synthetic motion generator
//! with ground-truth labels, the motion database with its exact index and scan search plans
//! ([`database`], [`search`]), replicated editing with undo ([`edit`], [`database::history`]), and the
//! query language's executor ([`execute`]).
//!
//! Frame ranges are half-open everywhere: `[start, end)`.
//!
//! ```
//! use mocapdb::{formats, synthetic, MotionFeatures, FeatureSpace};
//!
//! // A labelled synthetic take, written as BVH and read back.
//! let take = synthetic::generate(&synthetic::Config { seconds: 5.0, seed: 42, ..Default::default() });
//! let text = formats::to_bvh_string(&take.motion);
//! let back = formats::parse_bvh(text.as_bytes(), "take", "take.bvh", Default::default()).unwrap();
//! assert_eq!(back.motion.frame_count(), take.motion.frame_count());
//!
//! // Its matching features.
//! let features = MotionFeatures::compute(&back.motion);
//! assert_eq!(features.get(FeatureSpace::Positions).frame_count(), take.motion.frame_count());
//! ```

#![forbid(unsafe_code)]

// The layers a query flows through, bottom first, each using only those before it
// (docs/design.md, section 1; rustfmt keeps the declarations below in name order):
// error, model, formats, synthetic, features, matching, edit, database, search,
// maintenance, render, execute.
pub mod database;
pub mod edit;
pub mod error;
pub mod execute;
pub mod features;
pub mod formats;
pub mod maintenance;
pub mod matching;
pub mod model;
pub mod render;
pub mod search;
pub mod synthetic;

pub use features::body_parts::BodyParts;

/// The query language's keywords (for shells that complete them).
pub fn query_keywords() -> &'static [&'static str] {
    mocapdb_query::parser::KEYWORDS
}
pub use error::{Error, Format, Result};
pub use features::{FeatureMatrix, FeatureSpace, MotionFeatures, default_weights};
/// The query language crate, for parsing statements (the shell checks a script before it runs).
pub use mocapdb_query as query;
/// The storage crate, for its error and statistics types.
pub use mocapdb_storage as storage;
pub use model::motion::{FrameRange, Motion};
pub use model::skeleton::{Axis, Channel, ChannelKind, Joint, JointId, Skeleton};
