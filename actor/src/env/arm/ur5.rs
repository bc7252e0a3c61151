//! The UR5 itself: its DH table, joint limits and forward kinematics of the standard DH chain.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{IsometryMatrix3, Rotation3, Translation3, Vector3};

/// UR5 DH link offsets d1..d6 (m), from the UR CB3 manual.
pub const UR5_D: [f64; 6] = [0.089159, 0.0, 0.0, 0.10915, 0.09465, 0.0823];
/// UR5 DH link lengths a1..a6 (m); a2 and a3 are negative in UR's convention.
pub const UR5_A: [f64; 6] = [0.0, -0.425, -0.39225, 0.0, 0.0, 0.0];
/// UR5 DH link twists alpha1..alpha6 (rad).
pub const UR5_ALPHA: [f64; 6] = [FRAC_PI_2, 0.0, 0.0, FRAC_PI_2, -FRAC_PI_2, 0.0];
/// Maximum speed of every joint (rad/s), the UR5's rated limit.
#[expect(
    clippy::approx_constant,
    reason = "UR rates the joints at 3.14 rad/s; it is not π"
)]
pub const JOINT_SPEED_LIMIT: f64 = 3.14;
/// Joint ranges (rad), symmetric about 0: ±2π for every joint except the elbow (joint 3, ±π).
pub const JOINT_LIMITS: [f64; 6] = [TAU, TAU, PI, TAU, TAU, TAU];
/// Distance from the joint-2 axis at which the two-link arm (upper arm + forearm) is fully
/// stretched, |a2| + |a3| (m).
pub const REACH: f64 = 0.81725;

/// One standard-DH link transform: Rz(q)·Tz(d)·Tx(a)·Rx(alpha). The product Rz(q)·Rx(alpha)
/// is exactly the DH matrix (every other term of each entry is a zero).
pub(super) fn dh_link(q: f64, d: f64, a: f64, alpha: f64) -> IsometryMatrix3<f64> {
    let (sq, cq) = q.sin_cos();
    let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), q)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), alpha);
    IsometryMatrix3::from_parts(Translation3::new(a * cq, a * sq, d), rotation)
}

/// DH frame `i + 1` in DH frame `i` for joint `i` (0-based) at angle `q`.
pub(super) fn link(i: usize, q: f64) -> IsometryMatrix3<f64> {
    dh_link(q, UR5_D[i], UR5_A[i], UR5_ALPHA[i])
}

/// Pose of the flange (DH frame 6) in the DH base frame for joint angles `q` (rad).
pub fn fk_flange(q: &[f64; 6]) -> IsometryMatrix3<f64> {
    (0..6).fold(IsometryMatrix3::identity(), |acc, i| acc * link(i, q[i]))
}

/// Distance from the joint-2 axis to the joint-4 axis as a fraction of [`REACH`]. It depends
/// only on the elbow angle; values near 1 (stretched) or near 0.04 (folded) are singular, so
/// this is the margin to watch when placing the base.
pub fn reach_ratio(q: &[f64; 6]) -> f64 {
    let (a2, a3) = (UR5_A[1], UR5_A[2]);
    (a2 * a2 + a3 * a3 + 2.0 * a2 * a3 * q[2].cos()).sqrt() / REACH
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    /// The flange positions of REFERENCE.md §4 (UR CB3 DH table), to 1e-4 m.
    #[test]
    fn fk_matches_reference_vectors() {
        let h = FRAC_PI_2;
        let cases: [([f64; 6], [f64; 3]); 5] = [
            ([0.0; 6], [-0.81725, -0.19145, -0.00549]),
            ([0.0, -h, 0.0, -h, 0.0, 0.0], [0.0, -0.19145, 1.00106]),
            ([0.0, -h, h, -h, -h, 0.0], [-0.48690, -0.10915, 0.43186]),
            (
                [0.0, 0.0, 1.0, 0.0, 1.0, 0.0],
                [-0.59471, -0.15362, -0.35032],
            ),
            (
                [0.5, -1.0, 1.2, -1.8, -1.57, 0.3],
                [-0.57166, -0.43675, 0.28935],
            ),
        ];
        for (q, want) in cases {
            let p = fk_flange(&q).translation.vector;
            for k in 0..3 {
                assert!(close(p[k], want[k], 1e-4), "q = {q:?}: {p:?} vs {want:?}");
            }
        }
    }

    /// Each DH link is Rz(q)·Tz(d)·Tx(a)·Rx(α): exactly (bit for bit) the matrix of the DH
    /// convention, so the chain's products are those of the DH matrices.
    #[test]
    fn dh_link_matches_the_dh_matrix() {
        for (q, d, a, alpha) in [
            (0.3, 0.1, -0.4, FRAC_PI_2),
            (-2.0, 0.0, 0.2, -FRAC_PI_2),
            (5.5, 0.05, 0.0, 0.0),
        ] {
            let (sq, cq) = f64::sin_cos(q);
            let (sa, ca) = f64::sin_cos(alpha);
            let want = [
                [cq, -sq * ca, sq * sa, a * cq],
                [sq, cq * ca, -cq * sa, a * sq],
                [0.0, sa, ca, d],
            ];
            let got = dh_link(q, d, a, alpha).to_homogeneous();
            for (i, row) in want.iter().enumerate() {
                for (j, w) in row.iter().enumerate() {
                    assert_eq!(got[(i, j)], *w, "({i}, {j}) at q = {q}");
                }
            }
        }
    }

    #[test]
    fn fk_rotation_is_proper() {
        for i in 0..50 {
            let t = i as f64;
            let q = [
                (t * 0.37).sin() * 6.0,
                (t * 0.71).cos() * 3.0,
                (t * 1.3).sin() * 3.0,
                (t * 0.23).cos() * 6.0,
                (t * 0.91).sin() * 6.0,
                (t * 1.7).cos() * 6.0,
            ];
            let r = fk_flange(&q).rotation.into_inner();
            let rtr = r.transpose() * r;
            assert!(
                (rtr - nalgebra::Matrix3::identity()).abs().max() <= 1e-12,
                "q = {q:?}"
            );
            assert!(close(r.determinant(), 1.0, 1e-12), "q = {q:?}");
        }
    }
}
