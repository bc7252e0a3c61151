//! Where the robot stands and how it holds the cup (`[env.arm]`). Validated and turned into
//! kinematics by the environment (`pour_actor::env::arm::ArmConfig`).
use std::f64::consts::FRAC_PI_2;

use serde::{Deserialize, Serialize};

/// Distance along the tool axis from the flange to the movement plane, m (ours: a side
/// gripper's length).
pub const DEFAULT_TOOL_LENGTH: f64 = 0.12;

/// The settings of the arm; the environment validates them into its kinematics
/// (`pour_actor::env::arm::ArmConfig::new`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ArmParams {
    /// World ← DH-base transform, its translation: the origin of the DH base in the world (m).
    /// Default (−(d4 + d6 + tool_length), −0.39, 0.25) m:
    /// x so that the tool tip lands exactly in the plane x = 0 (the arm itself stays at
    /// x ≤ −tool_length, clear of everything in the plane); y = −0.39 on the side away from the
    /// box; z = 0.25, a riser above the table, which centres the shoulder on the reachable
    /// region's height (0.30 for a cup held at its centre, less the default grasp's 5 cm, so
    /// that the arm takes the same poses). This placement balances the two elbow singularities
    /// over cup-centre positions y ∈ [−0.15, 0.40], z ∈ [0.15, 0.60] (upright): at most 0.91
    /// of the arm's reach at the far corner and an elbow no more folded than about 160°, while the
    /// movement plane y ∈ [−0.1, 0.1], z ∈ [0.15, 0.45] stays within 0.24..0.57 of reach
    /// (elbow at most 153°, at its corner nearest the shoulder).
    pub base_xyz: [f64; 3],
    /// World ← DH-base transform, its rotation: roll, pitch, yaw (rad) about the world's x, y
    /// and z axes, applied in that order: Rz(yaw)·Ry(pitch)·Rx(roll), the convention of
    /// nalgebra's `UnitQuaternion::from_euler_angles` (built as the matrix,
    /// `Rotation3::from_euler_angles`). Default (0, 0, π/2): rotation Rz(π/2) (DH x along
    /// world +y, DH z up; chosen so that q1 = 0 puts the shoulder axis along world +x).
    pub base_rpy: [f64; 3],
    /// Distance along the tool axis from the flange to the movement plane (m). Default
    /// [`DEFAULT_TOOL_LENGTH`] = 0.12, a side gripper's length. Changing it (or `grasp[0]`)
    /// requires moving the base (`base_xyz[0]`) along x by the same amount.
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
    /// Which of the two elbow solutions the environment's IK returns. Default true: the elbow
    /// above the shoulder–wrist line, away from the table and the box.
    pub elbow_up: bool,
}

impl Default for ArmParams {
    fn default() -> Self {
        ArmParams {
            // −(d4 + d6 + tool_length) = −(0.10915 + 0.0823 + 0.12) m, exactly this f64 (a test
            // of the arm checks it against the DH table).
            base_xyz: [-0.31145, -0.39, 0.25],
            base_rpy: [0.0, 0.0, FRAC_PI_2],
            tool_length: DEFAULT_TOOL_LENGTH,
            grasp: [0.0, 0.0, -0.05],
            wrist_angle: FRAC_PI_2,
            q5: 0.0,
            elbow_up: true,
        }
    }
}
