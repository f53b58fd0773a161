//! The grid the `body` space's values lie on: steps of 1/32767, so each value is stored in
//! 16 bits ([`crate::database::values`]) and reads back bit for bit. A bone direction's
//! components move by at most half a step, 1.5e-5, when rounded onto it: the direction turns
//! by under 0.0015 degrees, far below what a mocap marker resolves.

/// Steps of the `Unit16` grid per unit: a value `v` in [-1, 1] on the grid is `k / 32767`
/// for an integer `k`, stored as `k: i16`.
pub const UNIT16_STEPS: f32 = 32767.0;

/// The value of grid step `k`: the one definition both the feature space (rounding onto the
/// grid) and the decoder use, so they agree bit for bit.
pub fn unit16_value(k: i16) -> f32 {
    // `+ 0.0` turns the -0.0 of a negative value rounded to zero into +0.0, which decodes
    // from the stored 0 the same way.
    f32::from(k) / UNIT16_STEPS + 0.0
}

/// The grid step nearest `v` (saturating outside [-1, 1]).
pub fn unit16_step(v: f32) -> i16 {
    (v * UNIT16_STEPS)
        .round()
        .clamp(-UNIT16_STEPS, UNIT16_STEPS) as i16
}
