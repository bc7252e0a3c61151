//! The MDP of the thesis (§3.1, §3.3.1, §3.4.1, Algorithms 3.1–3.2) on the rapier scene.
//!
//! One step is `frames_per_step` frames (10 at 60 Hz = 0.1667 s). Within a step the arm first
//! moves the cup to its target (IK, joint speeds ≤ 3.14 rad/s, no rotation while it moves), then
//! the wrist rotates at ω for the rest of the step. Targets outside the movement plane, or from
//! which the turning cup would cut into the box or the floor ([`super::reach`]), are clipped
//! and counted in β. An episode terminates when the cup has
//! rotated past 100° or is empty; it is truncated (a timeout, −200) after 80 steps. Outliers are
//! counted once every object has come to rest (or `settle_max_s` has passed), with the cup held
//! where the episode ended: objects still sliding out of a cup turned past 100° are part of the
//! pour and land where they land.
use pour_common::{ObsField, ObsMode};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rapier3d::prelude::*;

use super::actions::Action;
use super::arm::{self, ArmConfig, PlanePose};
use super::reach::Reach;
use super::reward::{Movement, RewardConfig, Settlement};
use super::scene::{Counts, Scene, SceneConfig};
use super::sensors;
use super::settings::{Pile, Setting, Shape};

/// Every number of the environment; defaults are the thesis's unless a field says otherwise.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvConfig {
    /// Cup, box, objects and materials.
    pub scene: SceneConfig,
    /// Where the robot stands and how it holds the cup.
    pub arm: ArmConfig,
    /// Reward weights.
    pub rewards: RewardConfig,
    /// Which object set episodes draw from.
    pub setting: Setting,
    /// Which shapes episodes draw from (one per episode).
    pub shapes: Vec<Shape>,
    /// What the agent observes.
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
    /// clipped like targets outside the square (counted in β). Ours: true; see [`super::reach`].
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
    /// Farthest any point of the cup may move in one physics substep, m (ours: 1 mm, a tenth of
    /// the 10 mm wall; 4 mm lets the sideways-shaking test push an object out); frames in which
    /// the arm moves faster are split into substeps (at most 16).
    pub max_wall_travel: f32,
    /// Solver iterations per frame (rapier's `num_solver_iterations`, default 4). Ours: 2. The
    /// outlier map over the plane with 2 matches the one with 4 within episode noise and runs
    /// 1.4× faster; with 1 the resting pile keeps jittering (the held-still test fails).
    pub solver_iterations: usize,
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
            arm: ArmConfig::default(),
            rewards: RewardConfig::default(),
            setting: Setting::Training,
            shapes: vec![Shape::Cuboid],
            obs: ObsMode::NonvisualKappa,
            frame_rate: 60.0,
            frames_per_step: 10,
            max_steps: 80,
            omega_initial: -0.4,
            speed_limit: arm::JOINT_SPEED_LIMIT as f32,
            theta_min: -2.8,
            done_angle: 100f32.to_radians(),
            square_offset: [0.0, -0.15],
            square_half: [0.10, 0.15],
            cup_clearance: true,
            start_perturbation_deg: 5.0,
            fill_frames: 240,
            settle_max_s: 3.0,
            rest_speed: 0.02,
            max_wall_travel: 0.001,
            solver_iterations: 2,
            kappa_scale: 1.0 / 500.0,
        }
    }
}

/// Errors of the environment.
#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    /// `step` before `reset`, or after the episode ended.
    #[error("the episode is not running: call reset first")]
    NotRunning,
    /// The arm cannot reach a pose the environment asked for.
    #[error("inverse kinematics failed: {0}")]
    Kinematics(#[from] arm::IkError),
    /// A configuration value is out of its range.
    #[error("invalid environment config: {0}")]
    Config(String),
}

/// The thesis's stages of a pour (§3.4.1), as far as the environment can tell them apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Phase {
    /// Moving to the ready position; the cup has not rotated yet.
    #[default]
    Ready,
    /// The cup is rotating (θ < 0).
    Pouring,
    /// The episode has ended and the objects were counted.
    Final,
}

/// What one step reports besides the observation and reward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepInfo {
    /// Objects in the box, in the cup, and elsewhere (outliers); final counts once the episode
    /// has ended.
    pub counts: Counts,
    /// Axes whose target left the square this step (clipped), 0–2.
    pub beta: u32,
    /// The stage of the pour.
    pub phase: Phase,
    /// Rotation angle after the step, rad.
    pub theta: f32,
    /// Angular velocity after the step, rad/s.
    pub omega: f32,
    /// Steps taken in this episode.
    pub steps: u32,
    /// Physics frames this step simulated (`frames_per_step`, plus the settling at the end).
    pub frames: u32,
    /// The cup centre after the step, (y, z) world, m.
    pub cup: [f32; 2],
    /// The episode's pile.
    pub pile: Option<Pile>,
}

/// One step's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The observation after the step (layout: the mode's [`ObsMode::fields`]).
    pub observation: Vec<f32>,
    /// Movement reward, plus the settlement reward on the last step.
    pub reward: f32,
    /// The episode ended by itself (rotated past 100°, or the cup is empty).
    pub terminated: bool,
    /// The episode was cut off by the step limit (not a terminal state for bootstrapping).
    pub truncated: bool,
    /// Counts, β, phase.
    pub info: StepInfo,
}

/// The pouring environment.
pub struct PourEnv {
    config: EnvConfig,
    scene: Option<Scene>,
    q: [f64; 6],
    theta_sign: f64,
    omega: f32,
    steps: u32,
    pile: Option<Pile>,
    done: bool,
    square: [[f32; 2]; 2],
    reach: Option<Reach>,
    target: [f32; 3],
}

impl PourEnv {
    /// An environment with this config (no episode yet: call [`PourEnv::reset`]).
    pub fn new(config: EnvConfig) -> Result<PourEnv, EnvError> {
        if config.frames_per_step == 0 || config.frame_rate.is_nan() || config.frame_rate <= 0.0 {
            return Err(EnvError::Config(
                "frames_per_step and frame_rate must be positive".into(),
            ));
        }
        if config.max_wall_travel.is_nan() || config.max_wall_travel <= 0.0 {
            return Err(EnvError::Config("max_wall_travel must be positive".into()));
        }
        if config.solver_iterations == 0 {
            return Err(EnvError::Config(
                "solver_iterations must be at least 1".into(),
            ));
        }
        if config.shapes.is_empty() {
            return Err(EnvError::Config("no object shape".into()));
        }
        let start_q = config.arm.start_joints()?;
        let start = config.arm.plane_pose(&start_q);
        let (cy, cz) = (
            start.y as f32 + config.square_offset[0],
            start.z as f32 + config.square_offset[1],
        );
        let [hy, hz] = config.square_half;
        if !(hy > 0.0 && hz > 0.0) {
            return Err(EnvError::Config("square_half must be positive".into()));
        }
        let box_base = config
            .scene
            .box_base(Vector::new(0.0, start.y as f32, start.z as f32));
        let target = [box_base.x, box_base.y, box_base.z + config.scene.box_height];
        let square = [[cy - hy, cy + hy], [cz - hz, cz + hz]];
        let reach = if config.cup_clearance {
            Some(reach_of(&config, &square, start_q)?)
        } else {
            None
        };
        Ok(PourEnv {
            q: start_q,
            square,
            reach,
            config,
            scene: None,
            theta_sign: 1.0,
            omega: 0.0,
            steps: 0,
            pile: None,
            done: true,
            target,
        })
    }

    /// The config.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// The cup centre (y, z), world, m.
    pub fn cup(&self) -> [f32; 2] {
        let p = self.config.arm.plane_pose(&self.q);
        [p.y as f32, p.z as f32]
    }

    /// The arm's joint angles, rad.
    pub fn joints(&self) -> [f64; 6] {
        self.q
    }

    /// The movement square: [[y_min, y_max], [z_min, z_max]], world, m.
    pub fn square(&self) -> [[f32; 2]; 2] {
        self.square
    }

    /// The lowest height the arm takes an upright cup centre at `y` to unclipped in the first
    /// step: the square's bottom, or higher where the cup turning at the initial ω would touch
    /// the scene ([`EnvConfig::cup_clearance`]).
    pub fn lowest_target(&self, y: f32) -> f32 {
        let c = &self.config;
        let z0 = self.square[1][0];
        let theta_end = (c.omega_initial * c.step_seconds()).min(0.0);
        self.reach
            .as_ref()
            .map_or(z0, |r| r.centre_floor(y, 0.0, theta_end).max(z0))
    }

    /// Whether a cup centre at (y, z), upright, is a target the arm goes to unclipped in the
    /// first step (inside the square and not below [`PourEnv::lowest_target`]).
    pub fn reachable(&self, y: f32, z: f32) -> bool {
        let [[y0, y1], [_, z1]] = self.square;
        (y0..=y1).contains(&y) && (self.lowest_target(y)..=z1).contains(&z)
    }

    /// The scene of the running (or last) episode.
    pub fn scene(&self) -> Option<&Scene> {
        self.scene.as_ref()
    }

    /// The scene, mutably (tools that keep simulating after an episode ends).
    pub fn scene_mut(&mut self) -> Option<&mut Scene> {
        self.scene.as_mut()
    }

    /// Whether the observation mode includes the visual action Δω ([`ObsMode::visual`]).
    pub fn visual(&self) -> bool {
        self.config.obs.visual()
    }

    /// Dimension of the continuous action: 2 (Δy, Δz) or 3 (with Δω).
    pub fn action_dim(&self) -> usize {
        self.config.obs.action_dim()
    }

    /// Number of discrete actions for Double-DQN: 9 or 27 (Appendix A).
    pub fn discrete_actions(&self) -> usize {
        self.config.obs.discrete_actions()
    }

    /// Names of the observation's components, in order; its length is the fixed dimension.
    pub fn observation_names(&self) -> Vec<String> {
        self.config.obs.observation_names()
    }

    /// Starts an episode: draws the pile, perturbs joints 2 and 3, drops the objects into the
    /// cup and lets them settle. Everything random comes from `seed`.
    pub fn reset(&mut self, seed: u64) -> Result<Vec<f32>, EnvError> {
        self.reset_inner(seed, None)
    }

    /// Like [`PourEnv::reset`] but with `amount` objects whatever the setting says (benchmarks,
    /// tests); the size and shape still come from the setting and `seed`.
    pub fn reset_with_amount(&mut self, seed: u64, amount: u32) -> Result<Vec<f32>, EnvError> {
        self.reset_inner(seed, Some(amount))
    }

    fn reset_inner(&mut self, seed: u64, amount: Option<u32>) -> Result<Vec<f32>, EnvError> {
        let mut rng = StdRng::seed_from_u64(seed);
        let c = &self.config;
        let mut pile = Pile::draw(c.setting, &c.shapes, &mut rng);
        if let Some(amount) = amount {
            pile.amount = amount;
        }
        let p = c.start_perturbation_deg.to_radians() as f64;
        let d2 = rng.random_range(-p..=p);
        let d3 = rng.random_range(-p..=p);
        self.q = c.arm.perturbed_start(d2, d3)?;
        let start = c.arm.plane_pose(&c.arm.start_joints()?);
        let mut q6 = self.q;
        q6[5] += 1e-3;
        self.theta_sign =
            ((c.arm.plane_pose(&q6).theta - c.arm.plane_pose(&self.q).theta) / 1e-3).signum();
        let mut scene = Scene::new(
            c.scene.clone(),
            1.0 / c.frame_rate,
            Vector::new(0.0, start.y as f32, start.z as f32),
            cup_pose(&c.arm, &self.q),
        );
        scene.world.params.num_solver_iterations = c.solver_iterations;
        scene.fill(&pile, c.fill_frames, &mut rng);
        self.scene = Some(scene);
        self.pile = Some(pile);
        self.omega = c.omega_initial;
        self.steps = 0;
        self.done = false;
        Ok(self.observe())
    }

    /// Takes one step. Continuous policies pass [`Action::continuous`], Double-DQN
    /// [`super::actions::discrete`]; for non-visual modes Δω is ignored (ω stays fixed).
    pub fn step(&mut self, action: Action) -> Result<Step, EnvError> {
        if self.done || self.scene.is_none() {
            return Err(EnvError::NotRunning);
        }
        let visual = self.visual();
        let c = &self.config;
        let dt = 1.0 / c.frame_rate;
        let before = c.arm.plane_pose(&self.q);

        // Target of the cup centre; clip to the square and count clipped axes in β.
        let mut beta = 0;
        let mut clip = |v: f32, range: [f32; 2]| {
            if v < range[0] || v > range[1] {
                beta += 1;
            }
            v.clamp(range[0], range[1])
        };
        let domega = if visual { action.domega } else { 0.0 };
        self.omega = (self.omega + domega).clamp(-c.speed_limit, c.speed_limit);
        let theta = before.theta as f32;
        // The tilt this step ends at if the arm arrives at once (the most it can turn).
        let theta_end = (theta + self.omega * c.step_seconds()).clamp(c.theta_min, 0.0);
        let ty = clip(before.y as f32 + action.dy, self.square[0]);
        let [z_low, z_high] = self.square[1];
        let z_low = self.reach.as_ref().map_or(z_low, |r| {
            r.centre_floor(ty, theta, theta_end).clamp(z_low, z_high)
        });
        let tz = clip(before.z as f32 + action.dz, [z_low, z_high]);

        let target = c.arm.ik(
            PlanePose {
                y: ty as f64,
                z: tz as f64,
                theta: before.theta,
            },
            &self.q,
        )?;
        let scene = self.scene.as_mut().expect("checked above");
        let mut arrived = false;
        let mut frames = c.frames_per_step as u32;
        for _ in 0..c.frames_per_step {
            let q_from = self.q;
            if !arrived {
                let (q, reached) =
                    arm::move_towards(&self.q, &target, c.speed_limit as f64, dt as f64);
                self.q = q;
                arrived = reached;
            } else {
                // Rotate the wrist at ω, keeping θ within [θ_min, 0].
                let theta = c.arm.plane_pose(&self.q).theta as f32;
                let next = (theta + self.omega * dt).clamp(c.theta_min, 0.0);
                self.q[5] += self.theta_sign * (next - theta) as f64;
            }
            advance_frame(scene, &c.arm, &q_from, &self.q, c.max_wall_travel, dt);
        }
        scene.let_poured_objects_sleep();
        self.steps += 1;
        let after = c.arm.plane_pose(&self.q);
        let displacement =
            (((after.y - before.y).powi(2) + (after.z - before.z).powi(2)) as f32).sqrt();
        let mut reward = c.rewards.movement(
            &Movement {
                beta,
                displacement,
                delta_omega: domega,
                omega: self.omega,
            },
            visual,
        );

        let counts = scene.count();
        let terminated = (after.theta as f32) < -c.done_angle || counts.in_cup == 0;
        let truncated = !terminated && self.steps >= c.max_steps;
        let mut counts_out = counts;
        let mut phase = if after.theta < 0.0 {
            Phase::Pouring
        } else {
            Phase::Ready
        };
        if terminated || truncated {
            // Hold the cup still until every object, poured or still sliding out, is at rest.
            let max_frames = (c.settle_max_s * c.frame_rate) as usize;
            for frame in 0..max_frames {
                if scene.objects_at_rest(c.rest_speed) {
                    break;
                }
                drive_cup(scene, cup_pose(&c.arm, &self.q));
                scene.world.step();
                frames += 1;
                if frame % 10 == 9 {
                    scene.let_poured_objects_sleep();
                }
            }
            counts_out = scene.count();
            reward += c.rewards.settlement(&Settlement {
                inside: counts_out.in_box,
                outliers: counts_out.outliers,
                total: counts_out.total(),
                timed_out: truncated,
            });
            phase = Phase::Final;
            self.done = true;
        }
        let info = StepInfo {
            counts: counts_out,
            beta,
            phase,
            theta: after.theta as f32,
            omega: self.omega,
            steps: self.steps,
            frames,
            cup: [after.y as f32, after.z as f32],
            pile: self.pile,
        };
        Ok(Step {
            observation: self.observe(),
            reward,
            terminated,
            truncated,
            info,
        })
    }

    /// The box's top centre (x, y, z), world, m: the point the observation's Δy, Δz are
    /// measured to.
    pub fn target(&self) -> [f32; 3] {
        self.target
    }

    /// The current observation: each of the mode's fields ([`ObsMode::fields`], defined once in
    /// `pour_common::layout`) in layout order, each checked against its length, so what the
    /// environment writes cannot drift from what the networks read (names:
    /// [`PourEnv::observation_names`]).
    pub fn observe(&self) -> Vec<f32> {
        let c = &self.config;
        let pose = c.arm.plane_pose(&self.q);
        let dy = pose.y as f32 - self.target[1];
        let dz = pose.z as f32 - self.target[2];
        let scene = self.scene.as_ref();
        let mut obs = Vec::with_capacity(c.obs.obs_dim());
        for &field in c.obs.fields() {
            let start = obs.len();
            match field {
                ObsField::Theta => obs.push(pose.theta as f32),
                ObsField::Omega => obs.push(self.omega),
                ObsField::Dy => obs.push(dy),
                ObsField::Dz => obs.push(dz),
                ObsField::Distance => obs.push((dy * dy + dz * dz).sqrt()),
                ObsField::Cam1 => match scene {
                    Some(s) => obs.extend_from_slice(&sensors::cam1::pooled_depth(
                        s,
                        &sensors::cam1::Cam1Config::default(),
                    )),
                    None => obs.extend(std::iter::repeat_n(
                        1.0,
                        sensors::cam1::POOLED * sensors::cam1::POOLED,
                    )),
                },
                ObsField::Cam2 => match scene {
                    Some(s) => obs.extend_from_slice(&sensors::cam2::sections(
                        s,
                        &sensors::cam2::Cam2Config::default(),
                    )),
                    None => obs.extend([0.0; sensors::cam2::SECTIONS]),
                },
                ObsField::Kappa => obs.push(self.pile.map_or(0.0, |p| p.kappa()) * c.kappa_scale),
            }
            // The sensors' sizes are the layout's constants; a mismatch is a bug, not bad input.
            assert_eq!(
                obs.len() - start,
                field.dim(),
                "observation field {field:?} has the wrong length"
            );
        }
        obs
    }
}

/// Simulates one frame in which the arm goes from `q_from` to `q_to`, in as many equal substeps as
/// keep every point of the cup within `max_travel` metres per substep. At the joint speed limit
/// the cup moves up to about 3 cm in one 60 Hz frame, six times its wall's thickness: stepped in
/// one go, the wall would jump past the objects pressed against it.
fn advance_frame(
    scene: &mut Scene,
    arm: &ArmConfig,
    q_from: &[f64; 6],
    q_to: &[f64; 6],
    max_travel: f32,
    dt: f32,
) {
    let a = arm.plane_pose(q_from);
    let b = arm.plane_pose(q_to);
    // The rim is the cup's point farthest from its centre: ~0.13 m.
    let reach = (scene.config.cup_height / 2.0).hypot(scene.config.cup_top_diameter / 2.0) as f64;
    let travel = (b.y - a.y).hypot(b.z - a.z) + (b.theta - a.theta).abs() * reach;
    let n = ((travel / max_travel as f64).ceil() as usize).clamp(1, 16);
    scene.world.params.dt = dt / n as f32;
    for i in 1..=n {
        let t = i as f64 / n as f64;
        let q: [f64; 6] = std::array::from_fn(|j| q_from[j] + (q_to[j] - q_from[j]) * t);
        drive_cup(scene, cup_pose(arm, &q));
        scene.world.step();
    }
    scene.world.params.dt = dt;
}

/// Moves the kinematic cup to `pose` by the next frame. q and −q are the same rotation, but
/// rapier derives the cup's velocity from the quaternion difference: a sign flip (which the matrix
/// → quaternion conversion makes at θ = −90°) would read as a full turn in one frame and fling
/// the objects out at tens of m/s. So the new quaternion is taken on the current one's side.
fn drive_cup(scene: &mut Scene, mut pose: Pose) {
    let body = &mut scene.world.bodies[scene.cup];
    if pose.rotation.dot(body.position().rotation) < 0.0 {
        pose.rotation = -pose.rotation;
    }
    body.set_next_kinematic_position(pose);
}

/// The region the cup may go to (see [`super::reach`]) for this config and square: the wrist
/// axis's floor over every y the axis takes while the cup centre stays in the square, at every
/// tilt the wrist allows.
fn reach_of(
    config: &EnvConfig,
    square: &[[f32; 2]; 2],
    start_q: [f64; 6],
) -> Result<Reach, EnvError> {
    let c = config;
    let start = c.arm.plane_pose(&start_q);
    let scene = Scene::new(
        c.scene.clone(),
        1.0 / c.frame_rate,
        Vector::new(0.0, start.y as f32, start.z as f32),
        cup_pose(&c.arm, &start_q),
    );
    let grasp = c.arm.params().grasp;
    let r = (grasp[1].hypot(grasp[2]) as f32) + 0.01;
    Reach::compute(
        &scene,
        grasp,
        [square[0][0] - r, square[0][1] + r],
        [0.0, square[1][1] + 1.0],
        -c.theta_min,
    )
    .map_err(|e| EnvError::Config(format!("no clear height above the movement square: {e}")))
}

/// The cup body's pose (rapier) for joints `q`.
pub fn cup_pose(arm: &ArmConfig, q: &[f64; 6]) -> Pose {
    super::physics::to_rapier(&arm.cup_pose(q))
}
