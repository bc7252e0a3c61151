//! The environment's section of the run config (`[env]`): every number of the scene, the arm,
//! the rewards, the sensors and the object settings, so that any of them changes with one
//! config line and is recorded in the run's `config.toml` and every checkpoint.
use serde::{Deserialize, Serialize};

use super::ConfigError;
use crate::ObsMode;

mod amount;
mod arm;
mod objects;
mod reward;
mod scene;
mod sensors;

pub use amount::{AmountConfig, AmountCredit};
pub use arm::{ArmParams, DEFAULT_TOOL_LENGTH};
pub use objects::{
    ObjectsConfig, Setting, Shape, TESTING_AMOUNTS, TESTING_SIDES, TRAINING_AMOUNTS, TRAINING_SIDES,
};
pub use reward::RewardConfig;
pub use scene::SceneConfig;
pub use sensors::{Cam1Config, Cam2Config, Cam2Exposure};

/// Bound of the per-step change of angular velocity Δω of the visual modes, rad/s (thesis §3.1).
pub const THESIS_DELTA_OMEGA_MAX: f32 = 0.1;

/// The UR5's rated joint speed, rad/s (UR CB3 manual: 180°/s, rated 3.14 rad/s; not π).
#[expect(
    clippy::approx_constant,
    reason = "UR rates the joints at 3.14 rad/s; it is not π"
)]
pub(crate) const UR5_JOINT_SPEED: f32 = 3.14;

/// Every number of the environment; defaults are the thesis's unless a field says otherwise.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EnvConfig {
    /// Cup, box, objects and materials.
    pub scene: SceneConfig,
    /// Where the robot stands and how it holds the cup.
    pub arm: ArmParams,
    /// Reward weights.
    pub rewards: RewardConfig,
    /// The wrist depth camera (Cam1).
    pub cam1: Cam1Config,
    /// The side camera (Cam2).
    pub cam2: Cam2Config,
    /// The requested-amount task's constants (the observation mode `amount` only).
    pub amount: AmountConfig,
    /// Which object set episodes draw from.
    pub setting: Setting,
    /// Amounts and sides of one's own in place of the setting's (empty lists: the setting's).
    pub objects: ObjectsConfig,
    /// Which shapes episodes draw from (one per episode).
    pub shapes: Vec<Shape>,
    /// What the agent observes. Not a key of `[env]`: a run's environment observes its agent's
    /// mode (`[agent] obs`), set by [`super::super::RunConfig::env_config`].
    #[serde(skip)]
    pub obs: ObsMode,
    /// Physics frames per second (thesis §3.2: 60 Hz).
    pub frame_rate: f32,
    /// Frames per RL step (thesis §3.5: 10 frames, 0.1667 s).
    pub frames_per_step: usize,
    /// Steps before the timeout (thesis §3.3.1: t > 80 → −200).
    pub max_steps: u32,
    /// Angular velocity at the start of an episode, rad/s (thesis §3.1: −0.4, fixed for
    /// non-visual models).
    pub omega_initial: f32,
    /// Largest |ω| and largest joint speed, rad/s (thesis §3.1: 3.14).
    pub speed_limit: f32,
    /// Smallest rotation angle θ, rad (thesis §3.1: −2.8; θ ≤ 0).
    pub theta_min: f32,
    /// |θ| past which the episode is done, rad (thesis §3.3.1: 100°).
    pub done_angle: f32,
    /// Centre of the movement plane's rectangle relative to the cup centre's start (y, z), m.
    ///
    /// **Deviation.** The thesis (§3.2) centres its 0.2 m × 0.2 m square 10 cm toward the box
    /// and 10 cm lower, which puts the start at its top corner away from the box, a choice
    /// "based on our experience" with its simulator. In this scene the objects leave the rim at
    /// about 0.7–0.9 m/s and land 10–15 cm beyond it, so the good ready positions lie at or
    /// beyond that square's corner away from the box (measured map: `docs/results.md`). Ours is
    /// centred straight below the start, which lies in the middle of its top edge.
    pub square_offset: [f32; 2],
    /// Half sides of the rectangle (y, z), m. The thesis (§3.1): ±0.1 m on both axes. Ours:
    /// ±0.1 m in y and ±0.15 m in z (**deviation**), so that the plane holds both the start (as
    /// the thesis's does) and, 20–30 cm below it, the best pouring positions with room around
    /// them; its bottom, 15 cm above the box's walls, is where the cup's clearance rule
    /// ([`EnvConfig::cup_clearance`]) already raises the targets next to the box.
    pub square_half: [f32; 2],
    /// Whether targets from which the tilting cup would cut into the box or the floor are
    /// clipped like targets outside the square (counted in β). Ours: true; see `pour_actor::env::reach`.
    pub cup_clearance: bool,
    /// Largest random rotation of joints 2 and 3 at the start, degrees (thesis Algorithm 3.1).
    pub start_perturbation_deg: f32,
    /// Most frames the dropped objects get to settle before the first step; filling stops
    /// earlier once nothing moves (ours: at most 4 s).
    pub fill_frames: usize,
    /// Longest wait for the objects to come to rest at the end of an episode, s (ours). The wait
    /// covers the objects still in the cup too: a cup turned past 100° keeps sliding its pile
    /// out (its lower wall then falls toward the rim at ~16°, far steeper than μ 0.06 holds).
    /// Counting those objects as "in the cup" let a policy that turns the cup fast end an
    /// episode before the pile leaves and score 0 outliers without pouring.
    pub settle_max_s: f32,
    /// Speed under which an object counts as at rest, m/s (ours).
    pub rest_speed: f32,
    /// Whether the end-of-episode settling stops as soon as every object's count is final
    /// (ours: true) rather than once every object is at rest. Spilled ice slides on the floor
    /// for seconds without any chance of entering the box; with `true` those seconds are not
    /// simulated. The counts are the same (checked on 50 seeds per policy, `docs/results.md`).
    pub settle_until_final: bool,
    /// Largest acceleration of the leading joint in a move, rad/s² (**deviation**, ours: 10).
    /// The thesis's arm (and ours before) reached the joint speed limit within one frame and
    /// reversed at it, a velocity jump of metres per second at the cup; a real UR5 takes
    /// hundreds of milliseconds to stop from full speed. At 10 rad/s² it takes 0.31 s. A move
    /// lasts as long as the limits need, so a long move can make a step longer than
    /// `frames_per_step` frames (the wrist rotates only in the frames the move leaves). `inf`
    /// gives the old instant start and stop. See `pour_actor::env::motion`.
    pub joint_acceleration: f32,
    /// Farthest any point of the cup may move in one solver substep, m (ours: 1 mm, a tenth of
    /// the 10 mm wall). Steps in which the cup moves farther give the objects in the cup (only
    /// them) more substeps through rapier's per-body additional solver iterations; with the
    /// default `detection_travel` and `solver_iterations` none are needed.
    pub max_wall_travel: f32,
    /// Farthest any point of the cup may move in one rapier step (collision detection, then the
    /// solver), m (ours: 2 mm). Frames in which the cup moves farther are split into that many
    /// steps (at most 16). Within a step the kinematic wall's contacts do not follow its motion,
    /// so more solver substeps do not replace this: with 5 mm or 1 cm the shaking policy pushed
    /// objects through the wall whatever `max_wall_travel` was (`docs/results.md`).
    pub detection_travel: f32,
    /// Relative drift, m, under which rapier reuses a contact pair's points instead of
    /// recomputing them (its `normalized_contact_recycle_distance`; length unit 1 m). Ours:
    /// 5 mm, half the wall. **rapier's default, 5 cm, lets objects fall through the cup:** a
    /// pair (an object and the cup's compound) that already has a contact keeps its old points
    /// until it has drifted 5 cm, so a falling object's new contact with the bottom was never
    /// computed, and a moving wall's contacts went stale. Smaller is not better: with 2 mm the
    /// pile held still keeps jittering at 6 cm/s (recomputed contacts do not rest), with 5 mm
    /// at 1.8 cm/s, under the 5 cm/s the held-still test allows.
    pub contact_recycle_distance: f32,
    /// Distance within which rapier creates contacts ahead of time, m (its
    /// `normalized_prediction_distance`, length unit 1 m). Ours: 1 cm, half rapier's default,
    /// five times `detection_travel`: every contact the wall can make within a rapier step is
    /// still found, with fewer speculative contacts in the pile (1.4× faster). With the old
    /// instant moves 5 mm let objects through the wall; with these moves 5 mm keeps them in but
    /// changes the pour (0.2 → 1.9 outliers in 30 episodes from the best cell), 1 cm does not
    /// (0.17). `docs/results.md`.
    pub prediction_distance: f32,
    /// Solver iterations per frame (rapier's `num_solver_iterations`, default 4). Ours: 2. The
    /// outlier map over the plane with 2 matches the one with 4 within episode noise and runs
    /// 1.4× faster; with 1 the resting pile keeps jittering (the held-still test fails).
    pub solver_iterations: usize,
    /// rapier's length unit, m (`IntegrationParameters::length_unit`; rapier's default and ours:
    /// 1). rapier scales its tolerances for metre-sized bodies by it: the allowed penetration
    /// (1 mm at 1), the largest corrective velocity (10 m/s at 1) and the sleep thresholds.
    /// `prediction_distance` and `contact_recycle_distance` stay in metres whatever it is.
    /// At 0.1 (0.5 mm allowed penetration, 0.3 m/s corrective velocity) two `stay` episodes took
    /// 3 % fewer instructions (callgrind, `docs/results.md`); not adopted: not yet measured
    /// against the containment yardstick and the pour.
    pub length_unit: f32,
    /// Factor applied to κ in the observation (the thesis's code divides κ by 500).
    pub kappa_scale: f32,
}

impl EnvConfig {
    /// Length of one RL step, s (`frames_per_step` / `frame_rate`).
    pub fn step_seconds(&self) -> f32 {
        self.frames_per_step as f32 / self.frame_rate
    }
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            scene: SceneConfig::default(),
            arm: ArmParams::default(),
            rewards: RewardConfig::default(),
            cam1: Cam1Config::default(),
            cam2: Cam2Config::default(),
            amount: AmountConfig::default(),
            setting: Setting::Training,
            objects: ObjectsConfig::default(),
            shapes: vec![Shape::Cuboid],
            obs: ObsMode::NonvisualKappa,
            frame_rate: 60.0,
            frames_per_step: 10,
            max_steps: 80,
            omega_initial: -0.4,
            // The UR5's rated joint speed (a test of the arm checks it against its limit).
            speed_limit: UR5_JOINT_SPEED,
            theta_min: -2.8,
            done_angle: 100f32.to_radians(),
            square_offset: [0.0, -0.15],
            square_half: [0.10, 0.15],
            cup_clearance: true,
            start_perturbation_deg: 5.0,
            fill_frames: 240,
            settle_max_s: 3.0,
            rest_speed: 0.02,
            settle_until_final: true,
            joint_acceleration: 10.0,
            max_wall_travel: 0.001,
            detection_travel: 0.002,
            contact_recycle_distance: 0.005,
            prediction_distance: 0.01,
            solver_iterations: 2,
            length_unit: 1.0,
            kappa_scale: 1.0 / 500.0,
        }
    }
}

impl EnvConfig {
    /// Checks what can be checked without building the scene (the arm's kinematics are checked
    /// when the environment is built).
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError::invalid("env", m));
        if self.shapes.is_empty() {
            return bad("shapes must name at least one shape");
        }
        if !(self.frame_rate > 0.0 && self.frame_rate.is_finite()) || self.frames_per_step == 0 {
            return bad("frame_rate must be positive and frames_per_step at least 1");
        }
        if self.prediction_distance.is_nan() || self.prediction_distance <= 0.0 {
            return bad("prediction_distance must be positive");
        }
        if !(self.length_unit > 0.0 && self.length_unit.is_finite()) {
            return bad("length_unit must be positive and finite");
        }
        if self.contact_recycle_distance.is_nan() || self.contact_recycle_distance < 0.0 {
            return bad("contact_recycle_distance must be ≥ 0");
        }
        if self.max_steps == 0 || self.solver_iterations == 0 {
            return bad("max_steps and solver_iterations must be at least 1");
        }
        if !(self.max_wall_travel > 0.0 && self.detection_travel > 0.0 && self.speed_limit > 0.0) {
            return bad("max_wall_travel, detection_travel and speed_limit must be positive");
        }
        if self.joint_acceleration.is_nan() || self.joint_acceleration <= 0.0 {
            return bad("joint_acceleration must be positive (inf: no limit)");
        }
        if self.square_half.iter().any(|h| h.is_nan() || *h <= 0.0) {
            return bad("square_half must be positive");
        }
        self.objects
            .validate(&self.scene)
            .map_err(|m| ConfigError::invalid("env", m))?;
        let (most, widest) = (
            self.amounts().iter().copied().max().unwrap_or(0),
            self.sides().iter().copied().fold(0.0, f32::max),
        );
        if !ObjectsConfig::fits(&self.scene, most, widest) {
            return bad(&format!(
                "{most} objects of {:.0} mm do not fit in the cup (their volume would exceed half of it): ask for fewer or smaller objects",
                widest * 1000.0
            ));
        }
        self.amount.validate()
    }

    /// The amounts episodes draw from: `[env.objects] amounts`, or the setting's.
    pub fn amounts(&self) -> &[u32] {
        if self.objects.amounts.is_empty() {
            self.setting.amounts()
        } else {
            &self.objects.amounts
        }
    }

    /// The cube sides episodes draw from, m: `[env.objects] sides`, or the setting's.
    pub fn sides(&self) -> &[f32] {
        if self.objects.sides.is_empty() {
            self.setting.sides()
        } else {
            &self.objects.sides
        }
    }

    /// Largest |Δω| an action may ask for in one step, rad/s: the amount task's
    /// (`amount.delta_omega_max`), else the thesis's 0.1 (§3.1).
    pub fn delta_omega_max(&self) -> f32 {
        if self.obs == ObsMode::Amount {
            self.amount.delta_omega_max
        } else {
            THESIS_DELTA_OMEGA_MAX
        }
    }
}
