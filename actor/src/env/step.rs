//! One step's phases (thesis Algorithm 3.2) and what a step reports ([`Step`], [`StepInfo`],
//! [`Phase`]). `aim` turns the action into the cup centre's clipped target, `move_then_rotate`
//! runs the step's frames (the arm moves the cup to the target, then the wrist rotates at ω), and
//! `settle` holds the cup still at the end of an episode until the objects come to rest, so they
//! can be counted. Each frame is simulated in as many rapier steps as keep the cup's wall from
//! moving more than `detection_travel` between two collision detections (`advance_frame`).
//! Every function that steps the world takes an observer, called
//! with the scene after each physics step (substeps included), which only reads it
//! ([`super::PourEnv::step_observed`]).
use pour_common::Episode;
use pour_common::config::Setting;
use rapier3d::prelude::*;

use super::actions::Action;
use super::arm::{ArmConfig, PlanePose};
use super::motion::JointMove;
use super::reach::Reach;
use super::scene::{Counts, Scene};
use super::settings::Pile;
use pour_common::config::EnvConfig;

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
    /// Physics frames this step simulated (`frames_per_step`, more when the move took longer,
    /// plus the settling at the end).
    pub frames: u32,
    /// rapier steps this step took: one per frame, more in a frame whose moving wall is split
    /// into several collision detections (`detection_travel`), the settling's included.
    pub physics_steps: u32,
    /// The cup centre after the step, (y, z) world, m.
    pub cup: [f32; 2],
    /// The episode's pile.
    pub pile: Option<Pile>,
    /// The amount task's request R (`None` in the other modes).
    pub request: Option<u32>,
}

/// One step's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The observation after the step (layout: the mode's
    /// [`ObsMode::fields`](pour_common::ObsMode::fields)).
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

impl Step {
    /// The episode that ended with this step, reset with `seed` in `setting`, `reward` summed
    /// over its steps. The actor, its episode counter and the policy version are the caller's
    /// ([`Episode::by`]).
    pub fn episode(&self, seed: u64, reward: f32, setting: Setting) -> Episode {
        let c = self.info.counts;
        Episode {
            seed,
            setting,
            objects: c.total(),
            in_box: c.in_box,
            in_cup: c.in_cup,
            outliers: c.outliers,
            reward,
            steps: self.info.steps,
            truncated: self.truncated,
            side: self.info.pile.map_or(0.0, |p| p.side),
            end: [
                self.observation.get(2).copied().unwrap_or(f32::NAN),
                self.observation.get(3).copied().unwrap_or(f32::NAN),
            ],
            end_omega: self.observation.get(1).copied().unwrap_or(f32::NAN),
            request: self.info.request,
            ..Episode::default()
        }
    }
}

/// Where the arm takes the cup centre this step (phase 1, [`aim`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Aim {
    /// Target y of the cup centre, world, m (clipped).
    pub y: f32,
    /// Target z of the cup centre, world, m (clipped).
    pub z: f32,
    /// Axes whose target was clipped, 0–2.
    pub beta: u32,
    /// The Δω applied (0 for non-visual modes).
    pub domega: f32,
}

/// Phase 1: changes ω by the action's Δω (visual modes only, within the speed limit) and moves
/// the cup centre's target by (Δy, Δz) from `before`, clipped to the square and, in z, to the
/// clearance floor at the tilt the step may reach; clipped axes are counted in β.
pub(super) fn aim(
    c: &EnvConfig,
    square: &[[f32; 2]; 2],
    reach: Option<&Reach>,
    before: &PlanePose,
    omega: &mut f32,
    action: Action,
    visual: bool,
) -> Aim {
    // Target of the cup centre; clip to the square and count clipped axes in β.
    let mut beta = 0;
    let mut clip = |v: f32, range: [f32; 2]| {
        if v < range[0] || v > range[1] {
            beta += 1;
        }
        v.clamp(range[0], range[1])
    };
    let bound = c.delta_omega_max();
    let domega = if visual {
        action.domega.clamp(-bound, bound)
    } else {
        0.0
    };
    *omega = (*omega + domega).clamp(-c.speed_limit, c.speed_limit);
    let theta = before.theta as f32;
    // The tilt this step ends at if the arm arrives at once (the most it can turn).
    let theta_end = (theta + *omega * c.step_seconds()).clamp(c.theta_min, 0.0);
    let ty = clip(before.y as f32 + action.dy, square[0]);
    let [z_low, z_high] = square[1];
    let z_low = reach.map_or(z_low, |r| {
        r.centre_floor(ty, theta, theta_end).clamp(z_low, z_high)
    });
    let tz = clip(before.z as f32 + action.dz, [z_low, z_high]);
    Aim {
        y: ty,
        z: tz,
        beta,
        domega,
    }
}

/// Phase 2: the move, then the rotation. The arm takes the joints `q` to `target` along a
/// synchronised rest-to-rest move limited in joint speed and acceleration ([`JointMove`]; no
/// rotation while it moves), which lasts as many frames as it needs; the wrist then rotates at
/// `omega` for the rest of the step's `frames_per_step` frames, if any, keeping θ within
/// [θ_min, 0] (`theta_sign`: the sign of dθ/dq₆). Returns the frames simulated (at least
/// `frames_per_step`). `observe` sees the scene after every physics step.
#[expect(
    clippy::too_many_arguments,
    reason = "the phase's inputs, each named at the call"
)]
pub(super) fn move_then_rotate(
    scene: &mut Scene,
    c: &EnvConfig,
    arm: &ArmConfig,
    q: &mut [f64; 6],
    target: &[f64; 6],
    theta_sign: f64,
    omega: f32,
    dt: f32,
    observe: &mut dyn FnMut(&Scene),
) -> u32 {
    let motion = JointMove::new(q, target, c.speed_limit as f64, c.joint_acceleration as f64);
    let move_frames = motion.profile().frames(dt as f64);
    for k in 1..=move_frames {
        let q_from = *q;
        *q = motion.at(k as f64 * dt as f64);
        advance_frame(scene, c, arm, &q_from, q, dt, observe);
    }
    let rotate_frames = c.frames_per_step.saturating_sub(move_frames);
    for _ in 0..rotate_frames {
        let q_from = *q;
        // Rotate the wrist at ω, keeping θ within [θ_min, 0].
        let theta = arm.plane_pose(q).theta as f32;
        let next = (theta + omega * dt).clamp(c.theta_min, 0.0);
        q[5] += theta_sign * (next - theta) as f64;
        advance_frame(scene, c, arm, &q_from, q, dt, observe);
    }
    scene.let_poured_objects_sleep();
    (move_frames + rotate_frames) as u32
}

/// Phase 3, at the end of an episode: holds the cup still at `q` until every object, poured or
/// still sliding out, is at rest (or, with `settle_until_final`, until every object's count is
/// final: [`Scene::counts_final`]), or `settle_max_s` has passed. Returns the frames simulated.
/// `observe` sees the scene after every physics step.
pub(super) fn settle(
    scene: &mut Scene,
    c: &EnvConfig,
    arm: &ArmConfig,
    q: &[f64; 6],
    observe: &mut dyn FnMut(&Scene),
) -> u32 {
    let mut frames = 0;
    let max_frames = (c.settle_max_s * c.frame_rate) as usize;
    scene.set_cup_substeps(0);
    for frame in 0..max_frames {
        let done = if c.settle_until_final {
            scene.counts_final(c.rest_speed)
        } else {
            scene.objects_at_rest(c.rest_speed)
        };
        if done {
            break;
        }
        drive_cup(scene, cup_pose(arm, q));
        scene.world.step();
        observe(scene);
        frames += 1;
        if frame % 10 == 9 {
            scene.let_poured_objects_sleep();
        }
    }
    frames
}

/// Simulates one frame in which the arm goes from `q_from` to `q_to`. `travel` is how far the
/// cup's farthest point moves in it. Collision detection runs once per `detection_travel` of
/// it (the frame is split into that many rapier steps, each a full pipeline pass): within the
/// prediction distance, contacts are found before the wall can reach an object. Within each
/// pass, the objects in the cup (and only they, through rapier's per-body additional solver
/// iterations) get as many solver substeps as keep the wall within `max_wall_travel` per
/// substep; the rest of the scene keeps `solver_iterations`.
fn advance_frame(
    scene: &mut Scene,
    c: &EnvConfig,
    arm: &ArmConfig,
    q_from: &[f64; 6],
    q_to: &[f64; 6],
    dt: f32,
    observe: &mut dyn FnMut(&Scene),
) {
    let a = arm.plane_pose(q_from);
    let b = arm.plane_pose(q_to);
    // The rim is the cup's point farthest from its centre: ~0.13 m.
    let reach = (scene.config.cup_height / 2.0).hypot(scene.config.cup_top_diameter / 2.0) as f64;
    let travel = (b.y - a.y).hypot(b.z - a.z) + (b.theta - a.theta).abs() * reach;
    let passes = ((travel / c.detection_travel as f64).ceil() as usize).clamp(1, 16);
    let substeps = ((travel / passes as f64 / c.max_wall_travel as f64).ceil() as usize).max(1);
    scene.set_cup_substeps(substeps.saturating_sub(c.solver_iterations));
    scene.world.params.dt = dt / passes as f32;
    for i in 1..=passes {
        let t = i as f64 / passes as f64;
        let q: [f64; 6] = std::array::from_fn(|j| q_from[j] + (q_to[j] - q_from[j]) * t);
        drive_cup(scene, cup_pose(arm, &q));
        scene.world.step();
        observe(scene);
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

/// The cup body's pose (rapier) for joints `q`.
pub fn cup_pose(arm: &ArmConfig, q: &[f64; 6]) -> Pose {
    super::physics::to_rapier(&arm.cup_pose(q))
}
