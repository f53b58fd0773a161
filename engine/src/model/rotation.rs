//! 3x3 rotation matrices and Euler angles in any channel order.
//!
//! Conventions (those of BVH): column vectors, right-handed axes, angles in degrees, and
//! channels compose *intrinsically* in file order, so a joint with channels
//! `Zrotation Xrotation Yrotation` has the local rotation `R = Rz * Rx * Ry`.

use crate::model::skeleton::Axis;

/// A 3x3 matrix, row-major: `m[row][col]`.
pub type Mat3 = [[f64; 3]; 3];

/// A 3-vector.
pub type Vec3 = [f64; 3];

/// The identity matrix.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// Rotation by `degrees` about one axis.
pub fn axis_rotation(axis: Axis, degrees: f64) -> Mat3 {
    let (s, c) = crate::model::trig::sin_cos_degrees(degrees);
    match axis {
        Axis::X => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        Axis::Y => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        Axis::Z => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
    }
}

/// `m = m * axis_rotation(axis, degrees)`, in place, touching only the two columns the
/// rotation moves.
///
/// Forward kinematics composes three of these per joint and frame; the full product spends
/// two thirds of its multiplications on the rotation's zeros and ones, and the library's
/// `sincos` its time on arguments no channel has ([`crate::model::trig`]). The result equals
/// `mul(m, &axis_rotation(axis, degrees))` exactly (up to the sign of a zero).
#[inline]
pub fn rotate_axis(m: &mut Mat3, axis: Axis, degrees: f64) {
    let (s, c) = crate::model::trig::sin_cos_degrees(degrees);
    turn(m, axis, s, c);
}

/// [`rotate_axis`] by the angle whose sine and cosine are `s` and `c`.
#[inline(always)]
pub fn turn(m: &mut Mat3, axis: Axis, s: f64, c: f64) {
    // Constant column indices per axis keep the matrix in registers once inlined.
    match axis {
        Axis::X => turn_columns::<1, 2>(m, s, c),
        Axis::Y => turn_columns::<2, 0>(m, s, c),
        Axis::Z => turn_columns::<0, 1>(m, s, c),
    }
}

/// Columns (u, v) turn as u' = c u + s v, v' = c v - s u.
#[inline(always)]
fn turn_columns<const U: usize, const V: usize>(m: &mut Mat3, s: f64, c: f64) {
    for row in m.iter_mut() {
        let (a, b) = (row[U], row[V]);
        row[U] = a * c + b * s;
        row[V] = b * c - a * s;
    }
}

/// Matrix product `a * b`.
pub fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in r.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}

/// Matrix times vector.
pub fn apply(m: &Mat3, v: &Vec3) -> Vec3 {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// Transpose (the inverse of a rotation).
pub fn transpose(m: &Mat3) -> Mat3 {
    let mut r = [[0.0; 3]; 3];
    for (i, row) in m.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            r[j][i] = *v;
        }
    }
    r
}

/// Intrinsic Euler composition: `R = R_{axes[0]}(angles[0]) * R_{axes[1]}(angles[1]) * ...`.
pub fn from_euler(axes: &[Axis], angles: &[f64]) -> Mat3 {
    axes.iter().zip(angles).fold(IDENTITY, |acc, (&a, &deg)| {
        mul(&acc, &axis_rotation(a, deg))
    })
}

/// Decomposes a rotation into intrinsic Euler angles (degrees) for a Tait-Bryan order of three
/// distinct axes, the inverse of [`from_euler`]: the middle angle is in [-90, 90]. At gimbal
/// lock (middle angle +-90) the last angle is set to 0.
pub fn to_euler(m: &Mat3, order: [Axis; 3]) -> [f64; 3] {
    let (i, j, k) = (order[0].index(), order[1].index(), order[2].index());
    // +1 for cyclic orders (XYZ, YZX, ZXY), -1 for the others.
    let s = if (j + 3 - i) % 3 == 1 { 1.0 } else { -1.0 };
    let sin_b = (s * m[i][k]).clamp(-1.0, 1.0);
    let b = sin_b.asin();
    let cos_b = b.cos();
    let (a, c) = if cos_b > 1e-9 {
        ((-s * m[j][k]).atan2(m[k][k]), (-s * m[i][j]).atan2(m[i][i]))
    } else {
        ((s * m[k][j]).atan2(m[j][j]), 0.0)
    };
    [a.to_degrees(), b.to_degrees(), c.to_degrees()]
}

/// A unit quaternion `[w, x, y, z]`.
pub type Quat = [f64; 4];

/// The unit quaternion of a rotation matrix (Shepperd's method: pivot on the largest of
/// the four squared components, so no branch divides by a small number).
pub fn to_quat(m: &Mat3) -> Quat {
    let tr = m[0][0] + m[1][1] + m[2][2];
    let q = if tr > m[0][0].max(m[1][1]).max(m[2][2]) {
        let s = (1.0 + tr).sqrt() * 2.0;
        [
            0.25 * s,
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
        ]
    } else if m[0][0] >= m[1][1] && m[0][0] >= m[2][2] {
        let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
        [
            (m[2][1] - m[1][2]) / s,
            0.25 * s,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
        ]
    } else if m[1][1] >= m[2][2] {
        let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
        [
            (m[0][2] - m[2][0]) / s,
            (m[0][1] + m[1][0]) / s,
            0.25 * s,
            (m[1][2] + m[2][1]) / s,
        ]
    } else {
        let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
        [
            (m[1][0] - m[0][1]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            0.25 * s,
        ]
    };
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}

/// The rotation matrix of a unit quaternion.
pub fn from_quat(q: &Quat) -> Mat3 {
    let [w, x, y, z] = *q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// Spherical linear interpolation from `a` (at `t = 0`) to `b` (at `t = 1`) along the
/// shorter arc.
pub fn slerp(a: &Quat, b: &Quat, t: f64) -> Quat {
    let mut dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let mut b = *b;
    if dot < 0.0 {
        dot = -dot;
        b = b.map(|v| -v);
    }
    let (wa, wb) = if dot > 0.9995 {
        (1.0 - t, t) // nearly parallel: lerp, then normalise
    } else {
        let theta = dot.acos();
        let s = theta.sin();
        (((1.0 - t) * theta).sin() / s, (t * theta).sin() / s)
    };
    let q = [0, 1, 2, 3].map(|k| wa * a[k] + wb * b[k]);
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    q.map(|v| v / n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: &Mat3, b: &Mat3) -> bool {
        a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .all(|(x, y)| (x - y).abs() < 1e-9)
    }

    const ORDERS: [[Axis; 3]; 6] = [
        [Axis::X, Axis::Y, Axis::Z],
        [Axis::X, Axis::Z, Axis::Y],
        [Axis::Y, Axis::X, Axis::Z],
        [Axis::Y, Axis::Z, Axis::X],
        [Axis::Z, Axis::X, Axis::Y],
        [Axis::Z, Axis::Y, Axis::X],
    ];

    proptest! {
        #[test]
        fn rotate_axis_is_the_full_product(
            m in proptest::array::uniform3(proptest::array::uniform3(-2.0f64..2.0)),
            deg in -720.0f64..720.0,
            axis in 0usize..3,
        ) {
            let axis = [Axis::X, Axis::Y, Axis::Z][axis];
            let mut fast = m;
            rotate_axis(&mut fast, axis, deg);
            let full = mul(&m, &axis_rotation(axis, deg));
            // Equal as numbers: the only difference allowed is the sign of a zero.
            prop_assert!(fast.iter().flatten().zip(full.iter().flatten()).all(|(a, b)| a == b));
        }

        #[test]
        fn quaternions_round_trip_and_slerp_ends(a in -180.0f64..180.0, b in -89.0f64..89.0, c in -180.0f64..180.0, t in 0.0f64..1.0) {
            let m = from_euler(&[Axis::Z, Axis::X, Axis::Y], &[a, b, c]);
            let q = to_quat(&m);
            prop_assert!(close(&from_quat(&q), &m));
            let q2 = to_quat(&from_euler(&[Axis::Y], &[40.0]));
            prop_assert!(close(&from_quat(&slerp(&q, &q2, 0.0)), &m));
            let mid = slerp(&q, &q2, t);
            prop_assert!((mid.iter().map(|v| v * v).sum::<f64>() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn slerp_halves_an_axis_rotation() {
        let a = to_quat(&IDENTITY);
        let b = to_quat(&axis_rotation(Axis::X, 80.0));
        assert!(close(
            &from_quat(&slerp(&a, &b, 0.5)),
            &axis_rotation(Axis::X, 40.0)
        ));
    }

    #[test]
    fn ninety_about_z_turns_x_into_y() {
        let r = axis_rotation(Axis::Z, 90.0);
        let v = apply(&r, &[1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12);
    }

    #[test]
    fn intrinsic_order_is_left_to_right() {
        // Z then X intrinsic equals Rz * Rx.
        let r = from_euler(&[Axis::Z, Axis::X], &[30.0, 40.0]);
        let expected = mul(&axis_rotation(Axis::Z, 30.0), &axis_rotation(Axis::X, 40.0));
        assert!(close(&r, &expected));
    }

    proptest! {
        #[test]
        fn euler_round_trip(a in -180.0f64..180.0, b in -89.0f64..89.0, c in -180.0f64..180.0, o in 0usize..6) {
            let order = ORDERS[o];
            let m = from_euler(&order, &[a, b, c]);
            let e = to_euler(&m, order);
            prop_assert!(close(&from_euler(&order, &e), &m));
            prop_assert!((e[1] - b).abs() < 1e-6);
        }

        #[test]
        fn gimbal_lock_still_reconstructs(a in -180.0f64..180.0, c in -180.0f64..180.0, o in 0usize..6, up in proptest::bool::ANY) {
            let order = ORDERS[o];
            let b = if up { 90.0 } else { -90.0 };
            let m = from_euler(&order, &[a, b, c]);
            let e = to_euler(&m, order);
            prop_assert!(close(&from_euler(&order, &e), &m));
        }
    }
}
