//! Pose functions of the generator's actions.
//!
//! Each action maps normalised time `u` in [0, 1) over one instance (and the instance's
//! parameters) to joint angles in degrees plus a root velocity. Conventions of the skeleton:
//! facing +Z, left is +X; a negative `UpLeg.X` swings the thigh forward, a positive `Leg.X`
//! bends the knee; arms hang at `Arm.Z = -/+80` (left/right), `Arm.Y` swings them (negative
//! forward for the left arm, positive for the right); a positive `Spine.X` leans forward.

use serde::Serialize;
use std::f64::consts::TAU;
use std::fmt;

/// The actions the generator performs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Action {
    /// Walking forward.
    Walk,
    /// Running forward.
    Run,
    /// A standing jump: crouch, flight, landing.
    Jump,
    /// A right-leg front kick.
    Kick,
    /// A right-arm straight punch.
    Punch,
    /// Waving the raised right hand.
    Wave,
    /// Standing still, breathing and swaying.
    Idle,
}

impl Action {
    /// Every action.
    pub const ALL: [Action; 7] = [
        Action::Walk,
        Action::Run,
        Action::Jump,
        Action::Kick,
        Action::Punch,
        Action::Wave,
        Action::Idle,
    ];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Action::Walk => "walk",
            Action::Run => "run",
            Action::Jump => "jump",
            Action::Kick => "kick",
            Action::Punch => "punch",
            Action::Wave => "wave",
            Action::Idle => "idle",
        }
    }

    /// Parses a lower-case name.
    pub fn parse(s: &str) -> Option<Action> {
        Action::ALL
            .into_iter()
            .find(|a| a.name().eq_ignore_ascii_case(s))
    }

    /// Nominal duration of one instance in seconds (before the speed variation).
    pub fn base_seconds(self) -> f64 {
        match self {
            Action::Walk => 3.3,
            Action::Run => 2.1,
            Action::Jump => 1.6,
            Action::Kick => 1.4,
            Action::Punch => 1.0,
            Action::Wave => 2.4,
            Action::Idle => 1.5,
        }
    }

    /// Cycles per instance for periodic actions.
    fn cycles(self) -> f64 {
        match self {
            Action::Walk => 3.0,
            Action::Run => 3.0,
            Action::Wave => 3.0,
            _ => 1.0,
        }
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The angles a pose function sets, by joint and axis; unset ones stay at the rest pose.
#[derive(Debug, Clone, Default)]
pub struct PoseAngles {
    /// (joint name, axis letter, degrees).
    pub angles: Vec<(&'static str, char, f64)>,
    /// Root height offset from the standing height.
    pub lift: f64,
    /// Forward speed in units per second.
    pub speed: f64,
}

impl PoseAngles {
    fn set(&mut self, joint: &'static str, axis: char, v: f64) {
        self.angles.push((joint, axis, v));
    }
}

/// Arms hanging relaxed, the base every action starts from.
fn rest(p: &mut PoseAngles, amp: f64) {
    p.set("LeftArm", 'Z', -80.0);
    p.set("RightArm", 'Z', 80.0);
    p.set("LeftForeArm", 'Y', -10.0 * amp);
    p.set("RightForeArm", 'Y', 10.0 * amp);
}

/// Smooth bump: 0 at u=a, 1 between b and c, 0 again at u=d.
fn bump(u: f64, a: f64, b: f64, c: f64, d: f64) -> f64 {
    let s = |x: f64| x * x * (3.0 - 2.0 * x);
    if u <= a || u >= d {
        0.0
    } else if u < b {
        s((u - a) / (b - a))
    } else if u <= c {
        1.0
    } else {
        s((d - u) / (d - c))
    }
}

/// The pose of `action` at normalised time `u` with amplitude factor `amp`.
pub fn pose(action: Action, u: f64, amp: f64, duration: f64) -> PoseAngles {
    let mut p = PoseAngles::default();
    rest(&mut p, amp);
    let phase = TAU * u * action.cycles();
    match action {
        Action::Walk => {
            let s = phase.sin();
            p.set("LeftUpLeg", 'X', -25.0 * amp * s);
            p.set("RightUpLeg", 'X', 25.0 * amp * s);
            p.set(
                "LeftLeg",
                'X',
                5.0 + 35.0 * amp * (phase + 1.2).sin().max(0.0),
            );
            p.set(
                "RightLeg",
                'X',
                5.0 + 35.0 * amp * (phase + 1.2 + std::f64::consts::PI).sin().max(0.0),
            );
            p.set("LeftArm", 'Y', 20.0 * amp * s);
            p.set("RightArm", 'Y', 20.0 * amp * s);
            p.lift = 2.0 * (2.0 * phase).cos();
            p.speed = 130.0 * amp * action.cycles() * action.base_seconds() / duration;
        }
        Action::Run => {
            let s = phase.sin();
            p.set("Spine", 'X', 10.0 * amp);
            p.set("LeftUpLeg", 'X', -40.0 * amp * s - 10.0);
            p.set("RightUpLeg", 'X', 40.0 * amp * s - 10.0);
            p.set(
                "LeftLeg",
                'X',
                20.0 + 70.0 * amp * (phase + 1.0).sin().max(0.0),
            );
            p.set(
                "RightLeg",
                'X',
                20.0 + 70.0 * amp * (phase + 1.0 + std::f64::consts::PI).sin().max(0.0),
            );
            p.set("LeftArm", 'Y', 35.0 * amp * s);
            p.set("RightArm", 'Y', 35.0 * amp * s);
            p.set("LeftForeArm", 'Y', -80.0 * amp);
            p.set("RightForeArm", 'Y', 80.0 * amp);
            p.lift = -4.0 + 6.0 * (2.0 * phase).cos();
            p.speed = 330.0 * amp * action.cycles() * action.base_seconds() / duration;
        }
        Action::Jump => {
            let crouch = bump(u, 0.0, 0.25, 0.3, 0.42) + bump(u, 0.72, 0.82, 0.86, 1.0);
            let flight = bump(u, 0.38, 0.55, 0.58, 0.76);
            let air = if (0.4..0.74).contains(&u) {
                let x = (u - 0.4) / 0.34;
                4.0 * x * (1.0 - x)
            } else {
                0.0
            };
            p.set("LeftUpLeg", 'X', -50.0 * amp * crouch - 20.0 * flight);
            p.set("RightUpLeg", 'X', -50.0 * amp * crouch - 20.0 * flight);
            p.set("LeftLeg", 'X', 90.0 * amp * crouch + 30.0 * flight);
            p.set("RightLeg", 'X', 90.0 * amp * crouch + 30.0 * flight);
            p.set("Spine", 'X', 25.0 * amp * crouch);
            p.set("LeftArm", 'Y', 40.0 * crouch - 140.0 * amp * flight);
            p.set("RightArm", 'Y', -40.0 * crouch + 140.0 * amp * flight);
            p.lift = -22.0 * amp * crouch + 35.0 * amp * air;
        }
        Action::Kick => {
            let chamber = bump(u, 0.1, 0.35, 0.4, 0.55);
            let extend = bump(u, 0.3, 0.45, 0.5, 0.8);
            p.set("RightUpLeg", 'X', -75.0 * amp * extend - 40.0 * chamber);
            p.set("RightLeg", 'X', 80.0 * chamber * (1.0 - extend) + 5.0);
            p.set("LeftLeg", 'X', 10.0 * extend);
            p.set("Spine", 'X', -12.0 * amp * extend);
            p.set("LeftArm", 'Z', -80.0 + 35.0 * extend);
            p.set("RightArm", 'Z', 80.0 - 35.0 * extend);
        }
        Action::Punch => {
            let reach = bump(u, 0.2, 0.45, 0.55, 0.85);
            p.set("RightArm", 'Z', 80.0 - 70.0 * reach);
            p.set("RightArm", 'Y', 85.0 * amp * reach);
            p.set("RightForeArm", 'Y', 100.0 * (1.0 - reach) * amp + 5.0);
            p.set("LeftArm", 'Y', -30.0 * amp);
            p.set("LeftForeArm", 'Y', -110.0 * amp);
            p.set("Spine", 'Y', -25.0 * amp * reach);
            p.set("LeftUpLeg", 'X', -15.0);
            p.set("LeftLeg", 'X', 20.0);
        }
        Action::Wave => {
            let up = bump(u, 0.0, 0.15, 0.85, 1.0);
            p.set("RightArm", 'Z', 80.0 - 140.0 * up);
            p.set("RightForeArm", 'Z', up * (-40.0 + 30.0 * amp * phase.sin()));
            p.set("Head", 'Z', 5.0 * up);
        }
        Action::Idle => {
            p.set("Spine", 'Z', 2.0 * amp * (TAU * u).sin());
            p.set("Spine1", 'X', 1.5 * (TAU * 2.0 * u).sin());
            p.set("Head", 'Y', 6.0 * amp * (TAU * u).sin());
            p.lift = 0.5 * (TAU * 2.0 * u).sin();
        }
    }
    p
}
