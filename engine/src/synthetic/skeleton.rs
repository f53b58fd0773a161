//! The generator's skeleton: the CMU MotionBuilder-friendly layout (31 joints down to 25 by
//! dropping fingers), `Zrotation Yrotation Xrotation` everywhere, Y up, facing +Z, units of
//! about a centimetre (body height about 160).

use crate::model::skeleton::{Axis, ChannelKind, Joint, Skeleton};

const ZYX: [ChannelKind; 3] = [
    ChannelKind::Rotation(Axis::Z),
    ChannelKind::Rotation(Axis::Y),
    ChannelKind::Rotation(Axis::X),
];

/// Height of the hips above the floor in the rest pose.
pub const HIP_HEIGHT: f64 = 94.0;

/// (name, parent name, offset, end site)
type Spec = (
    &'static str,
    Option<&'static str>,
    [f64; 3],
    Option<[f64; 3]>,
);

const SPECS: &[Spec] = &[
    ("Hips", None, [0.0, HIP_HEIGHT, 0.0], None),
    ("LHipJoint", Some("Hips"), [0.0, 0.0, 0.0], None),
    ("LeftUpLeg", Some("LHipJoint"), [9.0, -6.0, 0.0], None),
    ("LeftLeg", Some("LeftUpLeg"), [0.0, -42.0, 0.0], None),
    ("LeftFoot", Some("LeftLeg"), [0.0, -40.0, 0.0], None),
    (
        "LeftToeBase",
        Some("LeftFoot"),
        [0.0, -6.0, 12.0],
        Some([0.0, 0.0, 5.0]),
    ),
    ("RHipJoint", Some("Hips"), [0.0, 0.0, 0.0], None),
    ("RightUpLeg", Some("RHipJoint"), [-9.0, -6.0, 0.0], None),
    ("RightLeg", Some("RightUpLeg"), [0.0, -42.0, 0.0], None),
    ("RightFoot", Some("RightLeg"), [0.0, -40.0, 0.0], None),
    (
        "RightToeBase",
        Some("RightFoot"),
        [0.0, -6.0, 12.0],
        Some([0.0, 0.0, 5.0]),
    ),
    ("LowerBack", Some("Hips"), [0.0, 5.0, 0.0], None),
    ("Spine", Some("LowerBack"), [0.0, 10.0, 0.0], None),
    ("Spine1", Some("Spine"), [0.0, 10.0, 0.0], None),
    ("Neck", Some("Spine1"), [0.0, 15.0, 0.0], None),
    (
        "Head",
        Some("Neck"),
        [0.0, 10.0, 0.0],
        Some([0.0, 15.0, 0.0]),
    ),
    ("LeftShoulder", Some("Spine1"), [3.0, 12.0, 0.0], None),
    ("LeftArm", Some("LeftShoulder"), [15.0, 0.0, 0.0], None),
    ("LeftForeArm", Some("LeftArm"), [28.0, 0.0, 0.0], None),
    (
        "LeftHand",
        Some("LeftForeArm"),
        [25.0, 0.0, 0.0],
        Some([8.0, 0.0, 0.0]),
    ),
    ("RightShoulder", Some("Spine1"), [-3.0, 12.0, 0.0], None),
    ("RightArm", Some("RightShoulder"), [-15.0, 0.0, 0.0], None),
    ("RightForeArm", Some("RightArm"), [-28.0, 0.0, 0.0], None),
    (
        "RightHand",
        Some("RightForeArm"),
        [-25.0, 0.0, 0.0],
        Some([-8.0, 0.0, 0.0]),
    ),
];

/// The generator's skeleton.
pub fn skeleton() -> Skeleton {
    let mut joints: Vec<Joint> = Vec::with_capacity(SPECS.len());
    for &(name, parent, offset, end_site) in SPECS {
        let parent = parent.and_then(|p| joints.iter().position(|j| j.name == p));
        let mut channels = Vec::new();
        if parent.is_none() {
            channels.extend([
                ChannelKind::Position(Axis::X),
                ChannelKind::Position(Axis::Y),
                ChannelKind::Position(Axis::Z),
            ]);
        }
        channels.extend(ZYX);
        joints.push(Joint {
            name: name.to_string(),
            parent,
            offset,
            channels,
            end_site,
        });
    }
    // The table above is a constant of this module and is valid by construction; a failure here
    // is a programming error caught by the unit tests, never by user data.
    #[allow(clippy::expect_used)]
    Skeleton::new(joints).expect("the synthetic skeleton table is valid")
}
