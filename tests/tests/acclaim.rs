//! ASF/AMC reader behaviour on small hand-written files.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use mocapdb::Error;
use mocapdb::formats::{parse_amc, parse_asf};
use mocapdb::model::kinematics::pose;

use mocapdb_tests::TINY_ASF as ASF;

fn amc(frames: &[(&str, &str, &str)]) -> String {
    let mut s = String::from("#!OML:ASF tiny.asf\n:FULLY-SPECIFIED\n:DEGREES\n");
    for (i, (root, femur, tibia)) in frames.iter().enumerate() {
        s.push_str(&format!(
            "{}\nroot {root}\nfemur {femur}\ntibia {tibia}\n",
            i + 1
        ));
    }
    s
}

fn parse_err(text: &str) -> (usize, usize, String) {
    let asf = parse_asf(ASF.as_bytes(), "tiny.asf").unwrap();
    match parse_amc(text.as_bytes(), &asf, 120.0, "m", "m.amc") {
        Err(Error::Parse {
            line,
            column,
            message,
            ..
        }) => (line, column, message),
        other => panic!("expected an error, got {other:?}"),
    }
}

#[test]
fn skeleton_layout() {
    let asf = parse_asf(ASF.as_bytes(), "tiny.asf").unwrap();
    let s = &asf.skeleton;
    let names: Vec<&str> = s.joints().iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["root", "hip", "femur", "tibia"]);
    assert_eq!(asf.length_unit, 0.45);
    // femur sits at the end of hip: offset = hip direction * length.
    assert_eq!(s.joint(2).offset, [2.0, 0.0, 0.0]);
    assert_eq!(s.joint(3).offset, [0.0, -10.0, 0.0]);
    assert_eq!(s.joint(3).end_site, Some([0.0, -8.0, 0.0]));
    assert!(
        s.joint(1).channels.is_empty(),
        "a bone without dofs has no channels"
    );
    assert_eq!(s.channel_count(), 6 + 3 + 3);
}

#[test]
fn axis_conjugation_turns_the_dof_frame() {
    // femur's axis is rotated 90 degrees about Z, so its local "rx" is the world Y axis:
    // rx = 90 swings the (downward) femur about world Y, which leaves it pointing down,
    // while rz = 90 (about the axis frame's Z = world Z) swings it sideways.
    let asf = parse_asf(ASF.as_bytes(), "tiny.asf").unwrap();
    let m = parse_amc(
        amc(&[
            ("0 0 0 0 0 0", "0 0 90", "0"),
            ("0 0 0 0 0 0", "0 90 0", "0"),
        ])
        .as_bytes(),
        &asf,
        120.0,
        "m",
        "m.amc",
    )
    .unwrap();
    let knee = |f: usize| pose(&m, f).positions[3];
    let k0 = knee(0);
    assert!(
        (k0[0] - 12.0).abs() < 1e-6 && (k0[1] - 0.0).abs() < 1e-6,
        "{k0:?}"
    );
    // ry in the axis frame is -X in the world: rotating a -Y vector about X moves it in Z.
    let k1 = knee(1);
    assert!(
        (k1[0] - 2.0).abs() < 1e-6 && k1[1].abs() < 1e-6 && (k1[2].abs() - 10.0).abs() < 1e-6,
        "{k1:?}"
    );
}

#[test]
fn radians_are_converted() {
    let asf_rad = ASF
        .replace("angle deg", "angle rad")
        .replace("axis 0 0 90 XYZ", "axis 0 0 1.5707963267948966 XYZ");
    let asf = parse_asf(asf_rad.as_bytes(), "tiny.asf").unwrap();
    assert!(asf.radians);
    // The AMC header decides how its own values are read; :RADIANS and the ASF agree here.
    let text =
        amc(&[("0 0 0 0 0 0", "0 0 1.5707963267948966", "0")]).replace(":DEGREES", ":RADIANS");
    let m = parse_amc(text.as_bytes(), &asf, 120.0, "m", "m.amc").unwrap();
    let k = pose(&m, 0).positions[3];
    assert!((k[0] - 12.0).abs() < 1e-5, "{k:?}");
    // Without a header line the ASF's unit applies.
    let text = amc(&[("0 0 0 0 0 0", "0 0 1.5707963267948966", "0")]).replace(":DEGREES\n", "");
    let m = parse_amc(text.as_bytes(), &asf, 120.0, "m", "m.amc").unwrap();
    assert!((pose(&m, 0).positions[3][0] - 12.0).abs() < 1e-5);
}

#[test]
fn amc_errors_name_the_place() {
    let ok = amc(&[("0 0 0 0 0 0", "1 2 3", "4"), ("0 0 0 0 0 0", "1 2 3", "4")]);
    let asf = parse_asf(ASF.as_bytes(), "tiny.asf").unwrap();
    assert_eq!(
        parse_amc(ok.as_bytes(), &asf, 120.0, "m", "m")
            .unwrap()
            .frame_count(),
        2
    );

    let (l, c, m) = parse_err(&ok.replace("femur 1 2 3\ntibia 4\n2", "femur 1 2\ntibia 4\n2"));
    assert!(m.contains("3 dofs in the ASF, this line gives 2"), "{m}");
    assert_eq!((l, c), (6, 1));
    let (_, _, m) = parse_err(&ok.replace("tibia 4\n2", "tibia x\n2"));
    assert!(m.contains("expected a number, found 'x'"), "{m}");
    let (_, _, m) = parse_err(&ok.replace("tibia 4\n2", "tibia nan\n2"));
    assert!(m.contains("not a finite"), "{m}");
    let (_, _, m) = parse_err(&ok.replace("\n2\n", "\n3\n"));
    assert!(m.contains("jump from 1 to 3"), "{m}");
    let (_, _, m) = parse_err(&ok.replace("tibia 4\n2", "shin 4\n2"));
    assert!(m.contains("unknown bone 'shin'"), "{m}");
    let (_, _, m) = parse_err(&ok.replacen("tibia 4\n", "", 1));
    assert!(m.contains("no line for bone 'tibia'"), "{m}");
    let (_, _, m) = parse_err(&ok.replacen("tibia 4\n", "tibia 4\ntibia 4\n", 1));
    assert!(m.contains("twice"), "{m}");
    let (_, _, m) = parse_err(":FULLY-SPECIFIED\n");
    assert!(m.contains("no frames"), "{m}");
    let (_, _, m) = parse_err("root 0 0 0 0 0 0\n");
    assert!(m.contains("expected a frame number"), "{m}");
}

#[test]
fn asf_errors_name_the_place() {
    let err = |text: &str| match parse_asf(text.as_bytes(), "t.asf") {
        Err(Error::Parse { line, message, .. }) => (line, message),
        other => panic!("expected an error, got {other:?}"),
    };
    let (_, m) = err(&ASF.replace("femur tibia", "femur shin"));
    assert!(m.contains("unknown bone 'shin'"), "{m}");
    let (_, m) = err(&ASF.replace("    femur tibia\r\n", ""));
    assert!(m.contains("'tibia' is not in the :hierarchy"), "{m}");
    let (l, m) = err(&ASF.replace("dof rx\r\n", "dof rx tx\r\n"));
    assert!(m.contains("not supported"), "{m}");
    assert_eq!(l, 38);
    let (_, m) = err(&ASF.replace("length 8", "length abc"));
    assert!(m.contains("expected a bone length, found 'abc'"), "{m}");
    let (_, m) = err(&ASF.replace("angle deg", "angle furlongs"));
    assert!(m.contains("'deg' or 'rad'"), "{m}");
    let (_, m) = err("hello\n");
    assert!(m.contains("not an ASF"), "{m}");
    let (_, m) = err(&ASF.replace("  end\r\n:hierarchy", ":hierarchy"));
    assert!(m.contains("before the bone's 'end'"), "{m}");
}

#[test]
fn truncated_acclaim_never_panics() {
    let asf = parse_asf(ASF.as_bytes(), "tiny.asf").unwrap();
    for cut in 0..ASF.len() {
        let _ = parse_asf(&ASF.as_bytes()[..cut], "t");
    }
    let text = amc(&[("0 0 0 0 0 0", "1 2 3", "4"), ("0 0 0 0 0 0", "1 2 3", "4")]);
    for cut in 0..text.len() {
        let _ = parse_amc(&text.as_bytes()[..cut], &asf, 120.0, "m", "m");
    }
}
