//! [`PourEnv`], the MDP of the thesis (§3.1, §3.3.1, §3.4.1, Algorithms 3.1–3.2) on the rapier
//! scene.
//!
//! One step is `frames_per_step` frames (10 at 60 Hz = 0.1667 s), or longer when the move needs
//! it. Within a step the arm first moves the cup to its target (IK, a synchronised joint move
//! from rest to rest with joint speeds ≤ 3.14 rad/s and accelerations ≤ `joint_acceleration`,
//! no rotation while it moves: [`super::motion`]), then the wrist rotates at ω for the rest of
//! the step's frames. Targets outside the movement plane, or from
//! which the turning cup would cut into the box or the floor ([`super::reach`]), are clipped
//! and counted in β. An episode terminates when the cup has rotated past 100° or is empty; it is
//! truncated (a timeout, −200) after 80 steps. Outliers are counted once every object has come to
//! rest (or `settle_max_s` has passed), with the cup held where the episode ended: objects still
//! sliding out of a cup turned past 100° are part of the pour and land where they land.
//!
//! Its parts: the configuration ([`pour_common::config::EnvConfig`]), the observation ([`super::observation`]) and
//! the step's phases and physics substeps ([`super::step`]); this file drives them.
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rapier3d::prelude::*;

use super::actions::Action;
use super::amount::{self, AmountEnd};
use super::arm::{self, ArmConfig, PlanePose};
use super::observation::{self, AmountReading, ObsSource};
use super::reach::Reach;
use super::reward::{Movement, Rewards, Settlement};
use super::scene::{Scene, SceneGeometry};
use super::sensors::cam2;
use super::settings::Pile;
use super::step::{self, Phase, Step, StepInfo, cup_pose};
use pour_common::ObsMode;
use pour_common::config::{AmountCredit, Cam2Exposure, EnvConfig};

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
    /// A requested amount the pile cannot give (the amount task).
    #[error("cannot pour {request} of a pile of {objects} objects: ask for 1 to {objects}")]
    Request {
        /// What was asked for.
        request: u32,
        /// Objects in the pile.
        objects: u32,
    },
}

/// The pouring environment.
pub struct PourEnv {
    config: EnvConfig,
    /// The arm of `config.arm`, validated.
    arm: ArmConfig,
    scene: Option<Scene>,
    q: [f64; 6],
    theta_sign: f64,
    omega: f32,
    steps: u32,
    pile: Option<Pile>,
    /// Cam2's sections over the last step (`Cam2Exposure::Step`): each one's largest value
    /// over its physics steps; None: Cam2 reads the band as it is now.
    cam2_exposure: Option<[f32; cam2::SECTIONS]>,
    /// The amount task's episode: its request, the box's count after the last step and whether
    /// the pour has begun (`None` in the other modes).
    amount: Option<AmountState>,
    done: bool,
    square: [[f32; 2]; 2],
    reach: Option<Reach>,
    target: [f32; 3],
    box_base: Vector,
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
        config
            .validate()
            .map_err(|e| EnvError::Config(e.to_string()))?;
        let arm = ArmConfig::new(config.arm)?;
        let start_q = arm.start_joints()?;
        let start = arm.plane_pose(&start_q);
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
            Some(reach_of(&config, &arm, &square, start_q)?)
        } else {
            None
        };
        Ok(PourEnv {
            q: start_q,
            square,
            reach,
            config,
            arm,
            scene: None,
            theta_sign: 1.0,
            omega: 0.0,
            steps: 0,
            pile: None,
            cam2_exposure: None,
            amount: None,
            done: true,
            target,
            box_base,
        })
    }

    /// The arm (validated kinematics of `config().arm`).
    pub fn arm(&self) -> &ArmConfig {
        &self.arm
    }

    /// The config.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// The cup centre (y, z), world, m.
    pub fn cup(&self) -> [f32; 2] {
        let p = self.arm.plane_pose(&self.q);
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

    /// Whether the observation mode includes the visual action Δω
    /// ([`ObsMode::visual`](pour_common::ObsMode::visual)).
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
        self.reset_inner(seed, None, None, None)
    }

    /// The amount task's request of the running (or last) episode (`None` in other modes).
    pub fn request(&self) -> Option<u32> {
        self.amount.map(|a| a.reading.request)
    }

    /// Like [`PourEnv::reset`], but the cup starts upright with its centre at `start` (y, z,
    /// world, m), clipped to the movement plane and the cup's clearance, instead of at the
    /// perturbed nominal start: training's exploring starts (`[explore] random_starts`). The
    /// pile and the perturbation draws are the same as `reset(seed)`'s. A visual mode's cup
    /// turns at `omega` (rad/s, clamped to the speed limit) from the first step where it is
    /// given (`[explore] random_start_omega`); a non-visual mode ignores it (ω stays ω₀).
    pub fn reset_at(
        &mut self,
        seed: u64,
        start: [f32; 2],
        omega: Option<f32>,
    ) -> Result<Vec<f32>, EnvError> {
        let limit = self.config.speed_limit;
        let omega = omega
            .filter(|_| self.visual())
            .map(|w| w.clamp(-limit, limit));
        self.reset_inner(seed, None, Some(start), omega)
    }

    /// A point drawn uniformly from the reachable movement plane (y uniform over the plane,
    /// then z uniform between the lowest target the clearance allows there and the top).
    pub fn random_start(&self, rng: &mut impl Rng) -> [f32; 2] {
        let [[y0, y1], [_, z1]] = self.square;
        let y = rng.random_range(y0..=y1);
        let z0 = self.lowest_target(y).min(z1);
        [y, rng.random_range(z0..=z1)]
    }

    /// Like [`PourEnv::reset`] but with `amount` objects whatever the setting says (benchmarks,
    /// tests); the size and shape still come from the setting and `seed`.
    pub fn reset_with_amount(&mut self, seed: u64, amount: u32) -> Result<Vec<f32>, EnvError> {
        self.reset_inner(seed, Some(amount), None, None)
    }

    /// The pile `reset(seed)` draws (the first draws of the episode's generator), without
    /// starting an episode: tools choose seeds by their piles.
    pub fn pile_of(&self, seed: u64) -> Pile {
        let c = &self.config;
        Pile::draw(
            c.amounts(),
            c.sides(),
            &c.shapes,
            &mut StdRng::seed_from_u64(seed),
        )
    }

    fn reset_inner(
        &mut self,
        seed: u64,
        amount: Option<u32>,
        start_at: Option<[f32; 2]>,
        omega: Option<f32>,
    ) -> Result<Vec<f32>, EnvError> {
        let mut rng = StdRng::seed_from_u64(seed);
        let c = &self.config;
        let mut pile = Pile::draw(c.amounts(), c.sides(), &c.shapes, &mut rng);
        if let Some(amount) = amount {
            pile.amount = amount;
        }
        let p = c.start_perturbation_deg.to_radians() as f64;
        let d2 = rng.random_range(-p..=p);
        let d3 = rng.random_range(-p..=p);
        self.q = self.arm.perturbed_start(d2, d3)?;
        if let Some([y, z]) = start_at {
            let [[y0, y1], [_, z1]] = self.square;
            let y = y.clamp(y0, y1);
            let z = z.clamp(self.lowest_target(y).min(z1), z1);
            let pose = PlanePose {
                y: y as f64,
                z: z as f64,
                theta: 0.0,
            };
            self.q = self.arm.ik(pose, &self.q)?;
        }
        let start = self.arm.plane_pose(&self.arm.start_joints()?);
        let mut q6 = self.q;
        q6[5] += 1e-3;
        self.theta_sign =
            ((self.arm.plane_pose(&q6).theta - self.arm.plane_pose(&self.q).theta) / 1e-3).signum();
        let mut scene = Scene::new(
            c.scene.clone(),
            1.0 / c.frame_rate,
            Vector::new(0.0, start.y as f32, start.z as f32),
            cup_pose(&self.arm, &self.q),
        );
        scene.world.params.num_solver_iterations = c.solver_iterations;
        // The two distances are in metres; rapier multiplies its normalised ones by the unit.
        scene.world.params.length_unit = c.length_unit;
        scene.world.params.normalized_contact_recycle_distance =
            c.contact_recycle_distance / c.length_unit;
        scene.world.params.normalized_prediction_distance = c.prediction_distance / c.length_unit;
        scene.fill(&pile, c.fill_frames, &mut rng);
        self.scene = Some(scene);
        self.pile = Some(pile);
        self.omega = omega.unwrap_or(c.omega_initial);
        self.steps = 0;
        self.done = false;
        self.cam2_exposure = None;
        self.amount = None;
        if c.obs == ObsMode::Amount {
            let request = match c.amount.request {
                0 => amount::request_for(&c.amount, seed, pile.amount),
                r if r > pile.amount => {
                    self.done = true;
                    return Err(EnvError::Request {
                        request: r,
                        objects: pile.amount,
                    });
                }
                r => r,
            };
            let counts = self.scene.as_ref().expect("set above").count();
            self.amount = Some(AmountState {
                reading: AmountReading {
                    request,
                    in_box: counts.in_box,
                    in_cup: counts.in_cup,
                },
                paid: 0,
                turned: false,
            });
        }
        Ok(self.observe())
    }

    /// Takes one step. Continuous policies pass [`Action::continuous`], Double-DQN
    /// [`super::actions::discrete`]; for non-visual modes Δω is ignored (ω stays fixed).
    pub fn step(&mut self, action: Action) -> Result<Step, EnvError> {
        self.step_observed(action, &mut |_| {})
    }

    /// [`PourEnv::step`], calling `observe` with the scene after every physics step of the step
    /// (each substep of a moving frame and each frame of the end-of-episode settling), for tools
    /// that measure what happens within a step (`crate::containment`). The observer only reads
    /// the scene: the episode is the same as without it.
    pub fn step_observed(
        &mut self,
        action: Action,
        observe: &mut dyn FnMut(&Scene),
    ) -> Result<Step, EnvError> {
        if self.done || self.scene.is_none() {
            return Err(EnvError::NotRunning);
        }
        let visual = self.visual();
        let c = &self.config;
        let dt = 1.0 / c.frame_rate;
        // A step exposure of Cam2 keeps each section's largest value over the step's physics
        // steps (the observer sees each); only modes that observe Cam2 pay for it.
        let exposing = c.cam2.exposure == Cam2Exposure::Step
            && c.obs.fields().contains(&pour_common::ObsField::Cam2);
        let mut exposure = [0.0f32; cam2::SECTIONS];
        let cam2_config = c.cam2;
        let mut observe = |scene: &Scene| {
            if exposing {
                for (e, v) in exposure.iter_mut().zip(cam2::sections(scene, &cam2_config)) {
                    *e = e.max(v);
                }
            }
            observe(scene);
        };
        let observe: &mut dyn FnMut(&Scene) = &mut observe;
        let before = self.arm.plane_pose(&self.q);

        let aim = step::aim(
            c,
            &self.square,
            self.reach.as_ref(),
            &before,
            &mut self.omega,
            action,
            visual,
        );
        let target = self.arm.ik(
            PlanePose {
                y: aim.y as f64,
                z: aim.z as f64,
                theta: before.theta,
            },
            &self.q,
        )?;
        let scene = self.scene.as_mut().expect("checked above");
        let physics_before = scene.world.steps();
        let mut frames = step::move_then_rotate(
            scene,
            c,
            &self.arm,
            &mut self.q,
            &target,
            self.theta_sign,
            self.omega,
            dt,
            observe,
        );
        self.steps += 1;
        let after = self.arm.plane_pose(&self.q);
        let displacement =
            (((after.y - before.y).powi(2) + (after.z - before.z).powi(2)) as f32).sqrt();
        let mut reward = c.rewards.movement(
            &Movement {
                beta: aim.beta,
                displacement,
                delta_omega: aim.domega,
                omega: self.omega,
            },
            visual,
        );

        let counts = scene.count();
        let terminated = match self.amount.as_mut() {
            // The amount task ends once the cup is back upright after pouring (or empty).
            Some(a) => {
                let counted = match c.amount.credit {
                    AmountCredit::Box => counts.in_box,
                    AmountCredit::Poured => counts.total() - counts.in_cup,
                };
                reward += amount::load_reward(&c.amount, a.reading.request, a.paid, counted);
                a.paid = counted;
                (a.reading.in_box, a.reading.in_cup) = (counts.in_box, counts.in_cup);
                a.turned |= amount::turned(&c.amount, after.theta as f32);
                amount::ends_upright(&c.amount, a.turned, after.theta as f32) || counts.in_cup == 0
            }
            None => (after.theta as f32) < -c.done_angle || counts.in_cup == 0,
        };
        let truncated = !terminated && self.steps >= c.max_steps;
        let mut counts_out = counts;
        let mut phase = if after.theta < 0.0 {
            Phase::Pouring
        } else {
            Phase::Ready
        };
        if terminated || truncated {
            // Hold the cup still until every object, poured or still sliding out, is at rest.
            frames += step::settle(scene, c, &self.arm, &self.q, observe);
            counts_out = scene.count();
            reward += match self.amount.as_mut() {
                Some(a) => {
                    let end = AmountEnd {
                        request: a.reading.request,
                        in_box: counts_out.in_box,
                        paid: a.paid,
                        outliers: counts_out.outliers,
                        total: counts_out.total(),
                        timed_out: truncated,
                    };
                    (a.reading.in_box, a.reading.in_cup) = (counts_out.in_box, counts_out.in_cup);
                    amount::settlement(&c.amount, &c.rewards, &end)
                }
                None => c.rewards.settlement(&Settlement {
                    inside: counts_out.in_box,
                    outliers: counts_out.outliers,
                    total: counts_out.total(),
                    timed_out: truncated,
                }),
            };
            phase = Phase::Final;
            self.done = true;
        }
        self.cam2_exposure = exposing.then_some(exposure);
        let info = StepInfo {
            counts: counts_out,
            beta: aim.beta,
            phase,
            theta: after.theta as f32,
            omega: self.omega,
            steps: self.steps,
            frames,
            physics_steps: (scene.world.steps() - physics_before) as u32,
            cup: [after.y as f32, after.z as f32],
            pile: self.pile,
            request: self.amount.map(|a| a.reading.request),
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

    /// Where every episode's scene puts the box ([`Scene::box_base`]), known before any reset.
    pub fn box_base(&self) -> Vector {
        self.box_base
    }

    /// The current observation, in the layout of the config's mode
    /// ([`ObsMode::fields`](pour_common::ObsMode::fields); names: [`PourEnv::observation_names`]).
    pub fn observe(&self) -> Vec<f32> {
        let c = &self.config;
        observation::observe(
            c.obs,
            &ObsSource {
                pose: self.arm.plane_pose(&self.q),
                omega: self.omega,
                target: self.target,
                scene: self.scene.as_ref(),
                pile: self.pile,
                kappa_scale: c.kappa_scale,
                cam1: &c.cam1,
                cam2: &c.cam2,
                cam2_exposure: self.cam2_exposure.as_ref(),
                amount: self.amount.map(|a| a.reading),
                count_scale: c.amount.count_scale,
            },
        )
    }
}

/// The amount task's state of an episode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct AmountState {
    /// The request and the two load sensors' counts after the last step (what it observes).
    reading: AmountReading,
    /// The count the step rewards paid up to (`[env.amount] credit`).
    paid: u32,
    /// Whether the cup has turned past `turned_deg` in this episode.
    turned: bool,
}

/// The region the cup may go to (see [`super::reach`]) for this config and square: the wrist
/// axis's floor over every y the axis takes while the cup centre stays in the square, at every
/// tilt the wrist allows.
fn reach_of(
    config: &EnvConfig,
    arm: &ArmConfig,
    square: &[[f32; 2]; 2],
    start_q: [f64; 6],
) -> Result<Reach, EnvError> {
    let c = config;
    // Every input of the table, written exactly (Debug prints floats round-trip).
    let key = format!(
        "scene {:?}\narm {:?}\nframe_rate {:?}\nsquare {square:?}\ntheta_min {:?}\nstart {start_q:?}",
        c.scene, c.arm, c.frame_rate, c.theta_min
    );
    super::reach_cache::cached(&key, || compute_reach(c, arm, square, start_q))
}

fn compute_reach(
    c: &EnvConfig,
    arm: &ArmConfig,
    square: &[[f32; 2]; 2],
    start_q: [f64; 6],
) -> Result<Reach, EnvError> {
    let start = arm.plane_pose(&start_q);
    let scene = Scene::new(
        c.scene.clone(),
        1.0 / c.frame_rate,
        Vector::new(0.0, start.y as f32, start.z as f32),
        cup_pose(arm, &start_q),
    );
    let grasp = arm.params().grasp;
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The real table survives the cache's text exactly (every bit of every entry).
    #[test]
    fn the_reach_table_round_trips_through_its_text() {
        let env = PourEnv::new(EnvConfig::default()).unwrap();
        let reach = env
            .reach
            .clone()
            .expect("the default config clips by clearance");
        let text = reach.to_text();
        assert_eq!(Reach::from_text(&text), Some(reach));
        assert_eq!(Reach::from_text(&text.replacen('\n', "\n0", 2)), None);
    }
}
