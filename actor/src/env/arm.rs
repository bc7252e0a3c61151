//! UR5 kinematics for the pouring setup: forward kinematics of the standard DH chain, and a
//! closed-form inverse for the one family of poses the task uses, a cup moved in the vertical
//! world plane x = 0.
//!
//! The cup is gripped from the side, so the tool axis (joint 6) is perpendicular to the
//! movement plane. With q5 = 0 the joint-6 axis is parallel to the axes of joints 2, 3 and 4,
//! which makes joints 2–4 a planar three-link arm and joint 6 a pure tilt of the cup about an
//! axis parallel to world x. That planar arm has one redundant degree of freedom (joints 2, 3,
//! 4 and 6 all turn about parallel axes), which is removed by holding the wrist angle
//! q2 + q3 + q4 fixed ([`ArmParams::wrist_angle`]): joint 6 alone then sets the tilt, and any
//! straight joint-space move between two poses of equal tilt keeps the cup's tilt constant.
//!
//! Only `std` is used so the module can be tested on its own.

use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::fmt;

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
/// Height of the cup (m); its centre is the midpoint of its axis.
pub const CUP_HEIGHT: f64 = 0.20;
/// Distance from the joint-2 axis at which the two-link arm (upper arm + forearm) is fully
/// stretched, |a2| + |a3| (m).
pub const REACH: f64 = 0.81725;
/// Default [`ArmParams::tool_length`] (m).
pub const DEFAULT_TOOL_LENGTH: f64 = 0.12;

/// Tolerance for the geometric consistency checks of a configuration; far above rounding
/// error, far below anything that would be visible in the simulation.
const CONFIG_TOL: f64 = 1e-9;

/// A rigid transform: `p_parent = rotation · p_child + translation`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Rotation matrix, row-major (`rotation[row][col]`); its columns are the child's axes in
    /// the parent frame.
    pub rotation: [[f64; 3]; 3],
    /// Origin of the child frame in the parent frame (m).
    pub translation: [f64; 3],
}

impl Pose {
    /// The identity transform.
    pub const IDENTITY: Pose = Pose {
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };

    /// A pure rotation by `angle` about the x axis (right-handed).
    pub fn rot_x(angle: f64) -> Pose {
        let (s, c) = angle.sin_cos();
        Pose {
            rotation: [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
            translation: [0.0; 3],
        }
    }

    /// A pure rotation by `angle` about the z axis (right-handed).
    pub fn rot_z(angle: f64) -> Pose {
        let (s, c) = angle.sin_cos();
        Pose {
            rotation: [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
            translation: [0.0; 3],
        }
    }

    /// This pose with its translation replaced by `t`.
    pub fn with_translation(self, t: [f64; 3]) -> Pose {
        Pose {
            translation: t,
            ..self
        }
    }

    /// `self ∘ other`: `other` is expressed in `self`'s child frame (parent←a ∘ a←b = parent←b).
    pub fn compose(&self, other: &Pose) -> Pose {
        let mut rotation = [[0.0; 3]; 3];
        for (i, row) in rotation.iter_mut().enumerate() {
            for (j, cell) in row.iter_mut().enumerate() {
                *cell = (0..3)
                    .map(|k| self.rotation[i][k] * other.rotation[k][j])
                    .sum();
            }
        }
        Pose {
            rotation,
            translation: self.apply(other.translation),
        }
    }

    /// The inverse transform (child←parent); uses Rᵀ, so `self` must be a proper rigid motion.
    pub fn inverse(&self) -> Pose {
        let rt = transpose(&self.rotation);
        let t = mat_vec(&rt, self.translation);
        Pose {
            rotation: rt,
            translation: [-t[0], -t[1], -t[2]],
        }
    }

    /// Maps a point from the child frame into the parent frame.
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let r = self.rotate(p);
        [
            r[0] + self.translation[0],
            r[1] + self.translation[1],
            r[2] + self.translation[2],
        ]
    }

    /// Maps a direction (no translation) from the child frame into the parent frame.
    pub fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        mat_vec(&self.rotation, v)
    }

    /// Determinant of the rotation; +1 for a proper (right-handed) rotation.
    pub fn det(&self) -> f64 {
        let m = &self.rotation;
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    }

    /// Whether the rotation is orthonormal with det = +1, within `tol` per entry of RᵀR − I.
    pub fn is_proper_rotation(&self, tol: f64) -> bool {
        let rtr = transpose(&self.rotation);
        let all_ok = (0..3).all(|i| {
            (0..3).all(|j| {
                let dot: f64 = (0..3).map(|k| rtr[i][k] * self.rotation[k][j]).sum();
                let want = if i == j { 1.0 } else { 0.0 };
                (dot - want).abs() <= tol
            })
        });
        all_ok && (self.det() - 1.0).abs() <= tol
    }
}

fn transpose(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut t = [[0.0; 3]; 3];
    for (i, row) in m.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            t[j][i] = *v;
        }
    }
    t
}

fn mat_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// One standard-DH link transform: Rz(q)·Tz(d)·Tx(a)·Rx(alpha).
fn dh_link(q: f64, d: f64, a: f64, alpha: f64) -> Pose {
    let (sq, cq) = q.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    Pose {
        rotation: [
            [cq, -sq * ca, sq * sa],
            [sq, cq * ca, -cq * sa],
            [0.0, sa, ca],
        ],
        translation: [a * cq, a * sq, d],
    }
}

/// Pose of the flange (DH frame 6) in the DH base frame for joint angles `q` (rad).
pub fn fk_flange(q: &[f64; 6]) -> Pose {
    (0..6).fold(Pose::IDENTITY, |acc, i| {
        acc.compose(&dh_link(q[i], UR5_D[i], UR5_A[i], UR5_ALPHA[i]))
    })
}

/// Distance from the joint-2 axis to the joint-4 axis as a fraction of [`REACH`]. It depends
/// only on the elbow angle; values near 1 (stretched) or near 0.04 (folded) are singular, so
/// this is the margin to watch when placing the base.
pub fn reach_ratio(q: &[f64; 6]) -> f64 {
    let (a2, a3) = (UR5_A[1], UR5_A[2]);
    (a2 * a2 + a3 * a3 + 2.0 * a2 * a3 * q[2].cos()).sqrt() / REACH
}

/// The cup's pose within the movement plane x = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanePose {
    /// Horizontal position of the cup centre (m); +y points toward the target box.
    pub y: f64,
    /// Height of the cup centre (m).
    pub z: f64,
    /// Tilt about world x (rad): 0 upright, negative tips the cup's top toward +y (clockwise
    /// seen from +x). The task uses [-2.8, 0].
    pub theta: f64,
}

impl PlanePose {
    /// World pose of the cup frame: rotation Rx(θ), origin (0, y, z).
    pub fn to_pose(&self) -> Pose {
        Pose::rot_x(self.theta).with_translation([0.0, self.y, self.z])
    }
}

/// Why a configuration was rejected or a joint solution could not be found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IkError {
    /// The wrist point for this target lies outside the annulus the upper arm and forearm
    /// can reach.
    Unreachable {
        /// The requested cup pose.
        target: PlanePose,
    },
    /// Every 2π-equivalent of the solution puts `joint` (0-based) outside [`JOINT_LIMITS`].
    JointLimit {
        /// The requested cup pose.
        target: PlanePose,
        /// 0-based joint index.
        joint: usize,
        /// The offending angle (rad), nearest the reference.
        value: f64,
    },
    /// A target, reference joint or configuration value is NaN or infinite.
    NonFinite,
    /// The base rotation is not orthonormal with det = +1.
    BadBaseRotation,
    /// The base is tilted so that no joint-1 angle puts the joint-2 axis along world x, so
    /// the arm cannot move in the plane x = 0.
    BaseMisaligned,
    /// The out-of-plane distance from the shoulder to the grasp point does not match the one
    /// the arm's offsets (d4, d6) and the tool length produce.
    PlaneOffset {
        /// |x(grasp point) − x(frame-1 origin)| in the world (m).
        actual: f64,
        /// |d4 + cos(q5)·(d6 + tool_length)| (m).
        required: f64,
    },
    /// q5 is neither 0 nor ±π (or is outside its range): only then is the tool axis parallel
    /// to joints 2–4.
    WristNotPlanar {
        /// The configured q5 (rad).
        q5: f64,
    },
}

impl fmt::Display for IkError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IkError::Unreachable { target } => write!(
                f,
                "cup pose y = {:.4} m, z = {:.4} m, theta = {:.4} rad is out of the arm's reach",
                target.y, target.z, target.theta
            ),
            IkError::JointLimit {
                target,
                joint,
                value,
            } => write!(
                f,
                "cup pose y = {:.4} m, z = {:.4} m, theta = {:.4} rad needs joint {} at {:.4} rad, \
                 outside ±{:.4} rad",
                target.y,
                target.z,
                target.theta,
                joint + 1,
                value,
                JOINT_LIMITS[*joint]
            ),
            IkError::NonFinite => write!(f, "a target, reference joint or setting is not finite"),
            IkError::BadBaseRotation => {
                write!(
                    f,
                    "the arm base rotation is not a proper rotation (det = +1)"
                )
            }
            IkError::BaseMisaligned => write!(
                f,
                "the arm base is tilted so the shoulder axis cannot lie along world x"
            ),
            IkError::PlaneOffset { actual, required } => write!(
                f,
                "the grasp point is {actual:.5} m from the shoulder along world x, but the arm \
                 puts it {required:.5} m away; move the base along x"
            ),
            IkError::WristNotPlanar { q5 } => write!(
                f,
                "q5 = {q5:.4} rad keeps the tool axis off the joint-2..4 axes; use 0 or ±π"
            ),
        }
    }
}

impl std::error::Error for IkError {}

/// The settings of the arm; validated into an [`ArmConfig`] by [`ArmConfig::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmParams {
    /// World ← DH-base transform. Default: rotation Rz(π/2) (DH x along world +y, DH z up;
    /// chosen so that q1 = 0 puts the shoulder axis along world +x), origin at
    /// (−(d4 + d6 + tool_length), −0.39, 0.25) m:
    /// x so that the tool tip lands exactly in the plane x = 0 (the arm itself stays at
    /// x ≤ −tool_length, clear of everything in the plane); y = −0.39 on the side away from the
    /// box; z = 0.25, a riser above the table, which centres the shoulder on the reachable
    /// region's height (0.30 for a cup held at its centre, less the default grasp's 5 cm, so
    /// that the arm takes the same poses). This placement balances the two elbow singularities
    /// over cup-centre positions y ∈ [−0.15, 0.40], z ∈ [0.15, 0.60] (upright): at most 0.91
    /// of [`REACH`] at the far corner and an elbow no more folded than about 160°, while the
    /// movement plane y ∈ [−0.1, 0.1], z ∈ [0.15, 0.45] stays within 0.24..0.57 of reach
    /// (elbow at most 153°, at its corner nearest the shoulder).
    pub base: Pose,
    /// Distance along the tool axis from the flange to the movement plane (m). Default
    /// [`DEFAULT_TOOL_LENGTH`] = 0.12, a side gripper's length. Changing it (or `grasp[0]`)
    /// requires moving `base` along x by the same amount.
    pub tool_length: f64,
    /// Where the tool axis pierces the cup's mid-plane, in the cup frame (origin at the cup
    /// centre, z along the cup axis bottom→top, y toward the box when upright), m. Default
    /// (0, 0, −0.05): the gripper holds the cup 5 cm above its bottom, level with the centre of
    /// mass of a settled pile (45 cubes of 25 mm fill it to about 9 cm), which keeps the load's
    /// torque on the wrist small. The thesis gives no grasp; this one is ours. The cup then
    /// swings toward the box as it tilts, so a still cup pours farther than one turned about
    /// its centre: pouring where the arm starts loses about 80 % of the objects instead of 44 %
    /// (measured in `docs/results.md`).
    pub grasp: [f64; 3],
    /// q2 + q3 + q4 (rad), held fixed to remove the planar arm's redundancy. Default π/2: the
    /// wrist-1 link (d5) points horizontally toward the box, which puts the wrist point 9.5 cm
    /// nearer the base than the cup and so saves reach where the region is farthest.
    pub wrist_angle: f64,
    /// Fixed wrist-2 angle (rad). Default 0: the tool axis then is parallel to joints 2–4 and
    /// points away from the arm; ±π also works (tool pointing back toward the arm).
    pub q5: f64,
    /// Which of the two elbow solutions [`ArmConfig::ik`] returns. Default true: the elbow
    /// above the shoulder–wrist line, away from the table and the box.
    pub elbow_up: bool,
}

impl Default for ArmParams {
    fn default() -> Self {
        let tool_length = DEFAULT_TOOL_LENGTH;
        ArmParams {
            base: Pose::rot_z(FRAC_PI_2).with_translation([
                -(UR5_D[3] + UR5_D[5] + tool_length),
                -0.39,
                0.25,
            ]),
            tool_length,
            grasp: [0.0, 0.0, -0.05],
            wrist_angle: FRAC_PI_2,
            q5: 0.0,
            elbow_up: true,
        }
    }
}

/// A validated arm setup: the [`ArmParams`] plus the quantities derived from them once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmConfig {
    params: ArmParams,
    /// The joint-1 angle (principal value) that puts the shoulder axis along world ±x.
    q1: f64,
    /// Cup frame ← flange: fixed by the grip.
    flange_to_cup: Pose,
    /// Flange ← cup, the inverse of `flange_to_cup`.
    cup_in_flange: Pose,
}

impl Default for ArmConfig {
    /// [`ArmParams::default`], validated.
    fn default() -> Self {
        ArmConfig::new(ArmParams::default()).expect("the default arm parameters are consistent")
    }
}

impl ArmConfig {
    /// Checks `params` and derives the fixed grip. The grip (cup ← flange) is defined so that
    /// the cup is upright exactly when q6 = 0 at the configured wrist angle; a tilt θ then is
    /// q6 = ±θ, well inside joint 6's range for the task's θ ∈ [−2.8, 0].
    pub fn new(params: ArmParams) -> Result<Self, IkError> {
        let finite = params.base.rotation.iter().flatten().all(|v| v.is_finite())
            && params.base.translation.iter().all(|v| v.is_finite())
            && params.grasp.iter().all(|v| v.is_finite())
            && params.tool_length.is_finite()
            && params.wrist_angle.is_finite()
            && params.q5.is_finite();
        if !finite {
            return Err(IkError::NonFinite);
        }
        if !params.base.is_proper_rotation(CONFIG_TOL) {
            return Err(IkError::BadBaseRotation);
        }
        let (s5, c5) = params.q5.sin_cos();
        if s5.abs() > CONFIG_TOL || params.q5.abs() > JOINT_LIMITS[4] {
            return Err(IkError::WristNotPlanar { q5: params.q5 });
        }
        let sigma = c5.signum();
        // World x seen from the DH base; its vertical part must vanish for joint 1 to be able
        // to turn the (horizontal) shoulder axis onto it.
        let x_in_base = params.base.inverse().rotate([1.0, 0.0, 0.0]);
        if x_in_base[2].abs() > CONFIG_TOL {
            return Err(IkError::BaseMisaligned);
        }
        // Along the shoulder axis the tool point sits d4 + σ(d6 + L) from the frame-1 origin,
        // whatever joints 2–4 do; the plane must be exactly that far from the shoulder.
        let required = UR5_D[3] + sigma * (UR5_D[5] + params.tool_length);
        let shoulder = params.base.apply([0.0, 0.0, UR5_D[0]]);
        let offset = params.grasp[0] - shoulder[0];
        if (offset.abs() - required.abs()).abs() > CONFIG_TOL || required.abs() < CONFIG_TOL {
            return Err(IkError::PlaneOffset {
                actual: offset.abs(),
                required: required.abs(),
            });
        }
        // Shoulder axis z1 = (sin q1, −cos q1, 0) in the base must equal s·(world x).
        let s = offset.signum() * required.signum();
        let q1 = (s * x_in_base[0]).atan2(-s * x_in_base[1]);
        let tool_sign = sigma * s;
        let upright = [q1, 0.0, 0.0, params.wrist_angle, params.q5, 0.0];
        let rotation = params.base.compose(&fk_flange(&upright)).rotation;
        let g = params.grasp;
        let flange_to_cup = Pose {
            rotation,
            translation: [g[0] - params.tool_length * tool_sign, g[1], g[2]],
        };
        Ok(ArmConfig {
            params,
            q1,
            flange_to_cup,
            cup_in_flange: flange_to_cup.inverse(),
        })
    }

    /// The parameters this configuration was built from.
    pub fn params(&self) -> &ArmParams {
        &self.params
    }

    /// World positions of the arm's joint frames for `q`: the base, DH frames 1–6 (frame 6 is
    /// the flange) and the cup centre (for drawing the arm).
    pub fn joint_positions(&self, q: &[f64; 6]) -> Vec<[f64; 3]> {
        let mut pose = self.params.base;
        let mut out = vec![pose.translation];
        for i in 0..6 {
            pose = pose.compose(&dh_link(q[i], UR5_D[i], UR5_A[i], UR5_ALPHA[i]));
            out.push(pose.translation);
        }
        out.push(self.cup_pose(q).translation);
        out
    }

    /// World pose of the cup frame for joint angles `q`.
    pub fn cup_pose(&self, q: &[f64; 6]) -> Pose {
        self.params
            .base
            .compose(&fk_flange(q))
            .compose(&self.cup_in_flange)
    }

    /// The cup's in-plane pose for joint angles `q`. Meaningful when q keeps the cup in the
    /// plane (q1 and q5 as [`ArmConfig::ik`] sets them); θ is in (−π, π].
    pub fn plane_pose(&self, q: &[f64; 6]) -> PlanePose {
        let p = self.cup_pose(q);
        PlanePose {
            y: p.translation[1],
            z: p.translation[2],
            theta: p.rotation[2][1].atan2(p.rotation[1][1]),
        }
    }

    /// Joint angles that put the cup at `target`. Closed form: joint 1 and q5 are fixed by the
    /// configuration, joints 2–3 solve a two-link triangle for the wrist point (the branch
    /// given by [`ArmParams::elbow_up`]), joint 4 completes the fixed wrist angle and joint 6
    /// sets the tilt. Joints 1, 2, 4 and 6 are shifted by multiples of 2π to lie nearest
    /// `q_ref` (so a trajectory never unwinds a joint) while staying within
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
        let base = &p.base;
        let cup = target.to_pose();
        // The flange and the grasp point project onto the same point of the arm's plane (the
        // tool axis is perpendicular to it), so the grasp point is solved for directly.
        let grasp_world = cup.apply(p.grasp);
        let in_base = base.inverse().apply(grasp_world);
        let rel = [in_base[0], in_base[1], in_base[2] - UR5_D[0]];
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
        let x1_world = base.rotate([c1, s1, 0.0]);
        let y1_world = base.rotate([0.0, 0.0, 1.0]);
        let solve = |s3: f64| {
            let q3 = s3.atan2(c3);
            let q2 = wy.atan2(wx) - (a3 * s3).atan2(a2 + a3 * c3);
            let height = a2 * (q2.cos() * x1_world[2] + q2.sin() * y1_world[2]);
            (q2, q3, height)
        };
        let (first, second) = (solve(s3), solve(-s3));
        let pick_first = (first.2 >= second.2) == p.elbow_up;
        let (q2, q3, _) = if pick_first { first } else { second };
        let q4 = phi - q2 - q3;
        // Joint 6: the residual rotation between the flange at q6 = 0 and the desired flange.
        let wrist = fk_flange(&[self.q1, q2, q3, q4, p.q5, 0.0]);
        let want = base
            .inverse()
            .compose(&cup)
            .compose(&self.flange_to_cup)
            .rotation;
        let m = mat_mat_tn(&wrist.rotation, &want);
        let q6 = m[1][0].atan2(m[0][0]);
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

    /// The task's start: the cup upright with its centre at world (0, 0, 0.45), solved with
    /// all-zero reference joints.
    pub fn start_joints(&self) -> Result<[f64; 6], IkError> {
        self.ik(
            PlanePose {
                y: 0.0,
                z: 0.45,
                theta: 0.0,
            },
            &[0.0; 6],
        )
    }

    /// The start pose with joint 2 moved by `d2` and joint 3 by `d3` (rad; the thesis draws
    /// each from U(−5°, 5°) per episode), and joint 4 moved by −(d2 + d3). That compensation
    /// keeps q2 + q3 + q4, hence the cup's orientation, unchanged: the cup starts upright but
    /// a few centimetres away from the nominal start.
    pub fn perturbed_start(&self, d2: f64, d3: f64) -> Result<[f64; 6], IkError> {
        let mut q = self.start_joints()?;
        q[1] += d2;
        q[2] += d3;
        q[3] -= d2 + d3;
        Ok(q)
    }
}

/// aᵀ·b for 3×3 matrices.
fn mat_mat_tn(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, cell) in row.iter_mut().enumerate() {
            *cell = (0..3).map(|k| a[k][i] * b[k][j]).sum();
        }
    }
    m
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

/// One frame of synchronised joint motion from `q` toward `target`: all joints move along the
/// straight joint-space line, scaled so the joint with the farthest to go moves at
/// `max_speed` (rad/s) for `dt` seconds and every joint arrives in the same frame. Returns the
/// new joints and whether `target` was reached (then they equal `target` exactly). A
/// non-positive or NaN step leaves `q` where it is.
///
/// Between two IK solutions of equal tilt, q1, q5, q6 and q2 + q3 + q4 are equal at both
/// ends, so they stay constant along the line and the cup does not rotate on the way.
pub fn move_towards(q: &[f64; 6], target: &[f64; 6], max_speed: f64, dt: f64) -> ([f64; 6], bool) {
    let delta: [f64; 6] = std::array::from_fn(|i| target[i] - q[i]);
    let farthest = delta.iter().fold(0.0_f64, |m, d| m.max(d.abs()));
    let step = max_speed * dt;
    if farthest <= step {
        return (*target, true);
    }
    if step.is_nan() || step <= 0.0 {
        return (*q, false);
    }
    let k = step / farthest;
    (std::array::from_fn(|i| q[i] + delta[i] * k), false)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    fn linspace(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
        (0..n).map(move |i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
    }

    const EXT_Y: (f64, f64) = (-0.15, 0.40);
    const EXT_Z: (f64, f64) = (0.15, 0.60);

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
            let p = fk_flange(&q).translation;
            for k in 0..3 {
                assert!(close(p[k], want[k], 1e-4), "q = {q:?}: {p:?} vs {want:?}");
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
            assert!(fk_flange(&q).is_proper_rotation(1e-12), "q = {q:?}");
        }
    }

    #[test]
    fn default_base_is_proper_and_off_the_plane() {
        let p = ArmParams::default();
        assert!(close(p.base.det(), 1.0, 1e-12));
        assert!(p.base.is_proper_rotation(1e-12));
        assert!(p.base.translation[0] < -0.2, "base out of the plane");
        assert!(
            p.base.translation[1] < -0.2,
            "base on the side away from the box"
        );
        let cfg = ArmConfig::default();
        assert!(close(cfg.q1, 0.0, 1e-12));
    }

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
                    for i in 0..3 {
                        assert!(close(got.translation[i], want.translation[i], 1e-9));
                        for j in 0..3 {
                            assert!(close(got.rotation[i][j], want.rotation[i][j], 1e-9));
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
    fn a_frame(cfg: &ArmConfig, q: &[f64; 6], k: usize) -> [f64; 3] {
        let pose = (0..k).fold(cfg.params.base, |acc, i| {
            acc.compose(&dh_link(q[i], UR5_D[i], UR5_A[i], UR5_ALPHA[i]))
        });
        pose.translation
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
        params.base.translation[0] = -(UR5_D[3] - UR5_D[5] - params.tool_length);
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
            assert!(close(cfg.cup_pose(&q).translation[0], 0.0, 1e-9));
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
    fn start_pose_is_upright_at_start() {
        let cfg = ArmConfig::default();
        let q = cfg.start_joints().unwrap();
        println!("start joints: {q:?}");
        let p = cfg.cup_pose(&q);
        assert!(close(p.translation[0], 0.0, 1e-9));
        assert!(close(p.translation[1], 0.0, 1e-9));
        assert!(close(p.translation[2], 0.45, 1e-9));
        let pp = cfg.plane_pose(&q);
        assert!(close(pp.theta, 0.0, 1e-9));
        // Upright: the cup axis is world +z.
        let axis = p.rotate([0.0, 0.0, 1.0]);
        assert!(close(axis[2], 1.0, 1e-9));
        assert!(close(q[5], 0.0, 1e-9), "q6 = 0 when upright");
    }

    #[test]
    fn perturbed_start_stays_upright_and_near() {
        let cfg = ArmConfig::default();
        let d = 5.0_f64.to_radians();
        let mut worst = 0.0_f64;
        for d2 in [-d, -d / 2.0, 0.0, d / 2.0, d] {
            for d3 in [-d, 0.0, d] {
                let q = cfg.perturbed_start(d2, d3).unwrap();
                let pp = cfg.plane_pose(&q);
                assert!(close(pp.theta, 0.0, 1e-9));
                assert!(close(cfg.cup_pose(&q).translation[0], 0.0, 1e-9));
                let shift = (pp.y.powi(2) + (pp.z - 0.45).powi(2)).sqrt();
                worst = worst.max(shift);
            }
        }
        println!("largest start shift: {worst:.4} m");
        assert!(worst > 0.01 && worst < 0.08, "shift {worst}");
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
        let axis = cfg.cup_pose(&q).rotate([0.0, 0.0, 1.0]);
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
        let top = cfg.cup_pose(&q).apply([0.0, 0.0, CUP_HEIGHT / 2.0]);
        assert!(top[1] > 0.1 && top[2] > 0.35);
    }

    #[test]
    fn move_towards_respects_speed_and_arrives() {
        let cfg = ArmConfig::default();
        let a = cfg.start_joints().unwrap();
        let b = cfg
            .ik(
                PlanePose {
                    y: 0.2,
                    z: 0.25,
                    theta: -2.8,
                },
                &a,
            )
            .unwrap();
        let dt = 1.0 / 60.0;
        let farthest = (0..6).fold(0.0_f64, |m, i| m.max((b[i] - a[i]).abs()));
        let expected_frames = (farthest / (JOINT_SPEED_LIMIT * dt)).ceil() as usize;
        let mut q = a;
        let mut frames = 0;
        loop {
            let (next, done) = move_towards(&q, &b, JOINT_SPEED_LIMIT, dt);
            frames += 1;
            for i in 0..6 {
                assert!((next[i] - q[i]).abs() <= JOINT_SPEED_LIMIT * dt + 1e-12);
            }
            // Synchronised: every joint has covered the same fraction of its way.
            let frac = |i: usize| (next[i] - a[i]) / (b[i] - a[i]);
            let f5 = frac(5);
            for i in [1, 2, 3] {
                assert!(close(frac(i), f5, 1e-9));
            }
            q = next;
            if done {
                break;
            }
            assert!(frames <= expected_frames, "too slow");
        }
        assert_eq!(q, b);
        assert_eq!(frames, expected_frames);
        // Degenerate steps do not move or panic.
        assert_eq!(move_towards(&a, &b, 0.0, dt), (a, false));
        assert_eq!(move_towards(&a, &a, 0.0, dt), (a, true));
        assert_eq!(move_towards(&a, &b, f64::NAN, dt), (a, false));
    }

    #[test]
    fn cup_keeps_its_tilt_along_a_move() {
        let cfg = ArmConfig::default();
        let q_ref = cfg.start_joints().unwrap();
        for theta in [0.0, -1.0, -2.8] {
            let a = cfg
                .ik(
                    PlanePose {
                        y: -0.1,
                        z: 0.55,
                        theta,
                    },
                    &q_ref,
                )
                .unwrap();
            let b = cfg
                .ik(
                    PlanePose {
                        y: 0.35,
                        z: 0.2,
                        theta,
                    },
                    &a,
                )
                .unwrap();
            let mut q = a;
            loop {
                let (next, done) = move_towards(&q, &b, JOINT_SPEED_LIMIT, 0.01);
                q = next;
                let pp = cfg.plane_pose(&q);
                assert!(
                    close(pp.theta, theta, 1e-9),
                    "theta {} vs {theta}",
                    pp.theta
                );
                assert!(close(cfg.cup_pose(&q).translation[0], 0.0, 1e-9));
                if done {
                    break;
                }
            }
        }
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

    #[test]
    fn bad_configs_are_rejected() {
        let mut mirrored = ArmParams::default();
        mirrored.base.rotation[2][2] = -1.0;
        assert_eq!(ArmConfig::new(mirrored), Err(IkError::BadBaseRotation));

        let tilted = ArmParams {
            base: Pose::rot_z(FRAC_PI_2)
                .compose(&Pose::rot_x(0.3))
                .with_translation(ArmParams::default().base.translation),
            ..ArmParams::default()
        };
        // Tilting about DH x (world y) lifts the shoulder axis off world x.
        assert_eq!(ArmConfig::new(tilted), Err(IkError::BaseMisaligned));

        let longer_tool = ArmParams {
            tool_length: 0.15,
            ..ArmParams::default()
        };
        assert!(matches!(
            ArmConfig::new(longer_tool),
            Err(IkError::PlaneOffset { .. })
        ));
        let bent = ArmParams {
            q5: 0.4,
            ..ArmParams::default()
        };
        assert_eq!(
            ArmConfig::new(bent),
            Err(IkError::WristNotPlanar { q5: 0.4 })
        );
    }
}
