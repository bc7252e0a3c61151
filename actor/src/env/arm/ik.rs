//! The closed-form inverse kinematics for a cup in the movement plane x = 0.

use std::f64::consts::TAU;

use nalgebra::{Point3, Vector3};

use super::ur5::{JOINT_LIMITS, UR5_A, UR5_D, fk_flange};
use super::{ArmConfig, IkError, PlanePose};

impl ArmConfig {
    /// Joint angles that put the cup at `target`. Closed form: joint 1 and q5 are fixed by the
    /// configuration, joints 2–3 solve a two-link triangle for the wrist point (the branch
    /// given by [`super::ArmParams::elbow_up`]), joint 4 completes the fixed wrist angle and
    /// joint 6 sets the tilt. Joints 1, 2, 4 and 6 are shifted by multiples of 2π to lie
    /// nearest `q_ref` (so a trajectory never unwinds a joint) while staying within
    /// [`JOINT_LIMITS`].
    pub fn ik(&self, target: PlanePose, q_ref: &[f64; 6]) -> Result<[f64; 6], IkError> {
        if ![target.y, target.z, target.theta]
            .iter()
            .all(|v| v.is_finite())
            || !q_ref.iter().all(|v| v.is_finite())
        {
            return Err(IkError::NonFinite);
        }
        let p = &self.params;
        let base = &self.base;
        let cup = target.to_pose();
        // The flange and the grasp point project onto the same point of the arm's plane (the
        // tool axis is perpendicular to it), so the grasp point is solved for directly.
        let grasp_world = cup * Point3::from(p.grasp);
        let in_base = base.inverse() * grasp_world;
        let rel = [in_base.x, in_base.y, in_base.z - UR5_D[0]];
        let (s1, c1) = self.q1.sin_cos();
        // Frame-1 coordinates: x1 = (cos q1, sin q1, 0) horizontal, y1 = base z.
        let (px, py) = (rel[0] * c1 + rel[1] * s1, rel[2]);
        let phi = p.wrist_angle;
        let (sp, cp) = phi.sin_cos();
        let (d5, a2, a3) = (UR5_D[4], UR5_A[1], UR5_A[2]);
        // The flange sits d5·(sin φ, −cos φ) past the joint-4 axis.
        let (wx, wy) = (px - d5 * sp, py + d5 * cp);
        let c3 = (wx * wx + wy * wy - a2 * a2 - a3 * a3) / (2.0 * a2 * a3);
        if c3.abs() > 1.0 + 1e-12 {
            return Err(IkError::Unreachable { target });
        }
        let c3 = c3.clamp(-1.0, 1.0);
        let s3 = (1.0 - c3 * c3).sqrt();
        // Elbow height in the world for a shoulder angle q2 (the elbow is at a2·(cos, sin)).
        let x1_world = base.rotation * Vector3::new(c1, s1, 0.0);
        let y1_world = base.rotation * Vector3::z();
        let solve = |s3: f64| {
            let q3 = s3.atan2(c3);
            let q2 = wy.atan2(wx) - (a3 * s3).atan2(a2 + a3 * c3);
            let height = a2 * (q2.cos() * x1_world.z + q2.sin() * y1_world.z);
            (q2, q3, height)
        };
        let (first, second) = (solve(s3), solve(-s3));
        let pick_first = (first.2 >= second.2) == p.elbow_up;
        let (q2, q3, _) = if pick_first { first } else { second };
        let q4 = phi - q2 - q3;
        // Joint 6: the residual rotation between the flange at q6 = 0 and the desired flange,
        // a turn about the flange's z axis.
        let wrist = fk_flange(&[self.q1, q2, q3, q4, p.q5, 0.0]);
        let want = (base.inverse() * cup * self.flange_to_cup).rotation;
        let m = wrist.rotation.inverse() * want;
        let q6 = m[(1, 0)].atan2(m[(0, 0)]);
        let raw = [self.q1, q2, q3, q4, p.q5, q6];
        let mut q = [0.0; 6];
        for j in 0..6 {
            q[j] = match j {
                2 | 4 => raw[j],
                _ => unwrap_near(raw[j], q_ref[j], JOINT_LIMITS[j]).unwrap_or(raw[j]),
            };
            if q[j].abs() > JOINT_LIMITS[j] + 1e-12 {
                return Err(IkError::JointLimit {
                    target,
                    joint: j,
                    value: q[j],
                });
            }
        }
        Ok(q)
    }
}

/// `angle` plus the multiple of 2π nearest `reference`; if that leaves [−limit, limit], the
/// next one toward zero; `None` if neither fits.
fn unwrap_near(angle: f64, reference: f64, limit: f64) -> Option<f64> {
    let near = angle + ((reference - angle) / TAU).round() * TAU;
    if near.abs() <= limit {
        return Some(near);
    }
    let alt = near - TAU.copysign(near);
    (alt.abs() <= limit).then_some(alt)
}

#[cfg(test)]
mod tests {
    use std::f64::consts::{FRAC_PI_2, PI};

    use super::super::ur5::{link, reach_ratio};
    use super::super::{ArmParams, CUP_HEIGHT};
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    fn linspace(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
        (0..n).map(move |i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
    }

    const EXT_Y: (f64, f64) = (-0.15, 0.40);
    const EXT_Z: (f64, f64) = (0.15, 0.60);

    fn round_trip(cfg: &ArmConfig) -> f64 {
        let mut worst_ratio = 0.0_f64;
        let q_ref = cfg.start_joints().unwrap();
        for y in linspace(EXT_Y.0, EXT_Y.1, 12) {
            for z in linspace(EXT_Z.0, EXT_Z.1, 10) {
                for theta in [0.0, -0.5, -1.4, -2.8] {
                    let target = PlanePose { y, z, theta };
                    let q = cfg.ik(target, &q_ref).unwrap_or_else(|e| panic!("{e}"));
                    let got = cfg.cup_pose(&q);
                    let want = target.to_pose();
                    let (gr, wr) = (got.rotation, want.rotation);
                    for i in 0..3 {
                        assert!(close(
                            got.translation.vector[i],
                            want.translation.vector[i],
                            1e-9
                        ));
                        for j in 0..3 {
                            assert!(close(gr[(i, j)], wr[(i, j)], 1e-9));
                        }
                    }
                    let pp = cfg.plane_pose(&q);
                    assert!(close(pp.y, y, 1e-9) && close(pp.z, z, 1e-9));
                    assert!(close(pp.theta, theta, 1e-9));
                    for j in 0..6 {
                        assert!(q[j].abs() <= JOINT_LIMITS[j]);
                    }
                    // The wrist angle holds up to a whole turn (q4 is unwrapped on its own).
                    let turns = (q[1] + q[2] + q[3] - cfg.params.wrist_angle) / TAU;
                    assert!(close(turns, turns.round(), 1e-9));
                    // Elbow up: the elbow (frame 2 origin) is higher than the straight line
                    // from the shoulder to the joint-4 axis at the elbow's horizontal place.
                    let elbow = a_frame(cfg, &q, 2);
                    let shoulder = a_frame(cfg, &q, 1);
                    let wrist = a_frame(cfg, &q, 3);
                    let t = (elbow[1] - shoulder[1]) / (wrist[1] - shoulder[1]);
                    let line_z = shoulder[2] + t * (wrist[2] - shoulder[2]);
                    assert!(elbow[2] > line_z, "elbow down at {target:?}");
                    worst_ratio = worst_ratio.max(reach_ratio(&q));
                }
            }
        }
        worst_ratio
    }

    /// World origin of DH frame `k` (0 = base).
    fn a_frame(cfg: &ArmConfig, q: &[f64; 6], k: usize) -> Vector3<f64> {
        let pose = (0..k).fold(*cfg.base(), |acc, i| acc * link(i, q[i]));
        pose.translation.vector
    }

    #[test]
    fn ik_fk_round_trip_default_grasp() {
        let ratio = round_trip(&ArmConfig::default());
        assert!(ratio < 0.92, "reach ratio {ratio}");
    }

    #[test]
    fn ik_fk_round_trip_offset_grasp() {
        let params = ArmParams {
            grasp: [0.0, 0.03, -0.05],
            ..ArmParams::default()
        };
        round_trip(&ArmConfig::new(params).unwrap());
    }

    #[test]
    fn ik_fk_round_trip_flipped_wrist() {
        // q5 = π turns the tool back toward the arm; the base moves to keep the plane.
        let mut params = ArmParams {
            q5: PI,
            ..ArmParams::default()
        };
        params.base_xyz[0] = -(UR5_D[3] - UR5_D[5] - params.tool_length);
        let cfg = ArmConfig::new(params).unwrap();
        let q_ref = [0.0; 6];
        for theta in [0.0, -1.4, -2.8] {
            let target = PlanePose {
                y: 0.1,
                z: 0.35,
                theta,
            };
            let q = cfg.ik(target, &q_ref).unwrap();
            let pp = cfg.plane_pose(&q);
            assert!(close(pp.y, 0.1, 1e-9) && close(pp.z, 0.35, 1e-9));
            assert!(close(pp.theta, theta, 1e-9));
            assert!(close(cfg.cup_pose(&q).translation.x, 0.0, 1e-9));
        }
    }

    #[test]
    fn reach_margin_over_regions() {
        let cfg = ArmConfig::default();
        let q_ref = cfg.start_joints().unwrap();
        let stats = |ys: (f64, f64), zs: (f64, f64)| {
            let (mut lo, mut hi, mut fold) = (f64::MAX, 0.0_f64, 0.0_f64);
            for y in linspace(ys.0, ys.1, 56) {
                for z in linspace(zs.0, zs.1, 46) {
                    let t = PlanePose { y, z, theta: 0.0 };
                    let q = cfg.ik(t, &q_ref).unwrap();
                    lo = lo.min(reach_ratio(&q));
                    hi = hi.max(reach_ratio(&q));
                    fold = fold.max(q[2].abs());
                }
            }
            (lo, hi, fold.to_degrees())
        };
        let ext = stats(EXT_Y, EXT_Z);
        let task = stats((-0.1, 0.1), (0.15, 0.45));
        println!(
            "extended region: reach ratio {:.3}..{:.3}, max |q3| {:.1} deg",
            ext.0, ext.1, ext.2
        );
        println!(
            "task square:     reach ratio {:.3}..{:.3}, max |q3| {:.1} deg",
            task.0, task.1, task.2
        );
        assert!(ext.1 < 0.91 && ext.2 < 162.0);
        assert!(task.1 < 0.6 && task.2 < 155.0);
    }

    #[test]
    fn negative_tilt_points_the_cup_toward_the_box() {
        let cfg = ArmConfig::default();
        let q_ref = cfg.start_joints().unwrap();
        let target = PlanePose {
            y: 0.1,
            z: 0.35,
            theta: -FRAC_PI_2,
        };
        let q = cfg.ik(target, &q_ref).unwrap();
        let axis = cfg.cup_pose(&q).rotation * Vector3::z();
        assert!(close(axis[0], 0.0, 1e-9));
        assert!(close(axis[1], 1.0, 1e-9), "axis {axis:?}");
        assert!(close(axis[2], 0.0, 1e-9));
        // A small negative tilt moves the cup's top toward +y and its rim stays above centre.
        let q = cfg
            .ik(
                PlanePose {
                    theta: -0.3,
                    ..target
                },
                &q_ref,
            )
            .unwrap();
        let top = cfg.cup_pose(&q) * Point3::new(0.0, 0.0, CUP_HEIGHT / 2.0);
        assert!(top[1] > 0.1 && top[2] > 0.35);
    }

    #[test]
    fn unreachable_and_bad_input_err() {
        let cfg = ArmConfig::default();
        let q_ref = [0.0; 6];
        let far = PlanePose {
            y: 2.0,
            z: 0.4,
            theta: 0.0,
        };
        assert_eq!(
            cfg.ik(far, &q_ref),
            Err(IkError::Unreachable { target: far })
        );
        let nan = PlanePose { y: f64::NAN, ..far };
        assert_eq!(cfg.ik(nan, &q_ref), Err(IkError::NonFinite));
        let good = PlanePose { y: 0.1, ..far };
        assert_eq!(cfg.ik(good, &[f64::INFINITY; 6]), Err(IkError::NonFinite));
        assert!(!format!("{}", IkError::Unreachable { target: far }).is_empty());
    }

    #[test]
    fn q6_follows_the_reference_turn() {
        let cfg = ArmConfig::default();
        let mut q_ref = cfg.start_joints().unwrap();
        q_ref[5] = TAU - 0.2;
        let target = PlanePose {
            y: 0.1,
            z: 0.3,
            theta: -0.5,
        };
        let q = cfg.ik(target, &q_ref).unwrap();
        assert!(close(q[5], TAU - 0.5, 1e-9), "q6 = {}", q[5]);
        assert!(close(cfg.plane_pose(&q).theta, -0.5, 1e-9));
    }
}
