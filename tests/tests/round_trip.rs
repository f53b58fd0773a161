//! Property tests: random skeletons and curves survive `export -> import` exactly.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::formats::{self, BvhOptions};
use mocapdb::{Axis, ChannelKind, Joint, Motion, Skeleton};
use proptest::prelude::*;

const KINDS: [ChannelKind; 6] = [
    ChannelKind::Position(Axis::X),
    ChannelKind::Position(Axis::Y),
    ChannelKind::Position(Axis::Z),
    ChannelKind::Rotation(Axis::X),
    ChannelKind::Rotation(Axis::Y),
    ChannelKind::Rotation(Axis::Z),
];

/// A random joint tree in depth-first order: each joint's parent is an ancestor of the previous
/// joint (or that joint itself); each joint has a random subset of channels in random order,
/// and maybe an End Site.
fn skeleton() -> impl Strategy<Value = Skeleton> {
    (1usize..12).prop_flat_map(|n| {
        let joint = (
            any::<prop::sample::Index>(),
            prop::array::uniform3(-100.0f64..100.0),
            Just(KINDS.to_vec()).prop_shuffle(),
            0usize..=6,
            prop::option::of(prop::array::uniform3(-10.0f64..10.0)),
        );
        prop::collection::vec(joint, n).prop_map(|specs| {
            let mut chain: Vec<usize> = Vec::new();
            let joints = specs
                .into_iter()
                .enumerate()
                .map(|(i, (parent, offset, kinds, k, end))| {
                    let parent = (i > 0).then(|| {
                        let keep = parent.index(chain.len()) + 1;
                        chain.truncate(keep);
                        chain[keep - 1]
                    });
                    chain.push(i);
                    Joint {
                        name: format!("j{i}"),
                        parent,
                        offset,
                        channels: kinds[..if i == 0 { k.max(1) } else { k }].to_vec(),
                        end_site: end,
                    }
                })
                .collect();
            Skeleton::new(joints).unwrap()
        })
    })
}

fn motion() -> impl Strategy<Value = Motion> {
    (
        skeleton(),
        1usize..20,
        prop::sample::select(vec![1.0 / 30.0, 0.0083333, 0.008342, 0.01, 1.0 / 7.0]),
    )
        .prop_flat_map(|(s, frames, dt)| {
            let n = s.channel_count() * frames;
            (
                Just(s),
                Just(frames),
                Just(dt),
                prop::collection::vec(-720.0f32..720.0, n),
            )
        })
        .prop_map(|(s, frames, dt, curves)| Motion::new("m", s, dt, frames, curves).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(mocapdb_tests::proptest_cases(256)))]

    #[test]
    fn bvh_round_trip(m in motion()) {
        let text = formats::to_bvh_string(&m);
        let back = formats::parse_bvh(text.as_bytes(), "m", "m.bvh", BvhOptions::default()).unwrap();
        prop_assert!(back.warnings.is_empty());
        let b = back.motion;
        prop_assert_eq!(m.skeleton(), b.skeleton());
        prop_assert_eq!(m.frame_time(), b.frame_time());
        prop_assert_eq!(m.frame_count(), b.frame_count());
        for (x, y) in m.curves().iter().zip(b.curves()) {
            prop_assert!((x - y).abs() <= 1e-4, "{} vs {}", x, y);
        }
    }

    #[test]
    fn unwrapped_curves_are_continuous(m in motion()) {
        for (c, ch) in m.skeleton().channels().iter().enumerate() {
            if ch.kind.is_rotation() {
                let curve = m.curve(c);
                for w in curve.windows(2) {
                    prop_assert!((w[1] - w[0]).abs() <= 180.001);
                }
                let mean = curve.iter().map(|&v| f64::from(v)).sum::<f64>() / curve.len() as f64;
                prop_assert!(mean > -180.001 && mean <= 180.001, "mean {}", mean);
            }
        }
    }

    #[test]
    fn garbage_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let _ = formats::parse_bvh(&bytes, "g", "g", BvhOptions::default());
        let _ = formats::parse_asf(&bytes, "g");
    }

    #[test]
    fn mutated_files_never_panic(m in motion(), at in any::<prop::sample::Index>(), byte in any::<u8>(), cut in any::<prop::sample::Index>()) {
        let mut text = formats::to_bvh_string(&m).into_bytes();
        let i = at.index(text.len());
        text[i] = byte;
        let _ = formats::parse_bvh(&text, "m", "m", BvhOptions::default());
        text.truncate(cut.index(text.len() + 1));
        let _ = formats::parse_bvh(&text, "m", "m", BvhOptions::default());
    }
}
