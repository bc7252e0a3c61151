//! The containment yardstick (issue 13): does the cup hold its objects? Episodes of a scripted
//! [`Policy`], one per seed, watched after every physics step
//! ([`PourEnv::step_observed`]), report the objects that left the cup other than over its rim
//! (`escaped`) and the deepest penetration of an object into any cup collider.
//!
//! - **Left other than over the rim**: each object is tracked while it is inside the cup (cup
//!   frame, [`SceneGeometry::in_cup_local`] with no rim margin). When it goes from inside to
//!   outside, it left over the rim if, at that moment, its centre is at or above the rim height
//!   less its bounding radius ([`over_the_rim`]); otherwise it went through the wall or the
//!   bottom and counts as escaped. An object counts once however often it leaves; one that falls
//!   back in is tracked again.
//! - **Penetration**: after every physics step, for each pair the narrow phase holds between a
//!   cup collider and anything else (only objects touch the cup), the exact signed distance of
//!   the two shapes at their current poses (parry's `query::contact`); the most negative over the
//!   episode, as a depth in mm (0 when nothing ever overlapped). The manifolds' own point
//!   distances are not used: on `stay` seed 1 (20 objects) they read up to 36 mm for a cube on
//!   the cup's cylindrical bottom, where the exact overlap peaked at 20 mm.
use std::str::FromStr;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rapier3d::prelude::*;

use crate::env::actions::{MAX_DELTA_OMEGA, MAX_DISPLACEMENT};
use crate::env::scene::{Scene, SceneConfig, SceneGeometry};
use crate::env::{Action, EnvError, PourEnv};
use pour_common::config::EnvConfig;

/// A scripted way of moving the cup.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Policy {
    /// Hold still and pour where the arm starts (as `actor bench --policy stay`).
    Stay,
    /// Move every step by up to the action bound on both axes, a deterministic sin/cos sweep of
    /// the episode's step index (as `actor bench --policy sweep`, whose index runs on across
    /// episodes).
    Sweep,
    /// An upright cup (ω = 0) shaken sideways: ±[`MAX_DISPLACEMENT`] in y, alternating every
    /// step, in a square centred on the start, until the step limit.
    Shake,
    /// Uniform random actions within the bounds, from an rng seeded with the episode's seed.
    Random,
}

impl Policy {
    /// Every policy, in the order reports list them.
    pub const ALL: [Policy; 4] = [Policy::Stay, Policy::Sweep, Policy::Shake, Policy::Random];

    /// The policy's name on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Policy::Stay => "stay",
            Policy::Sweep => "sweep",
            Policy::Shake => "shake",
            Policy::Random => "random",
        }
    }

    /// The environment the policy runs in: `base` (the default config with the observation
    /// mode, or what `--env` made of it); `shake` also keeps the cup upright (ω = 0) in a square
    /// centred on the start, so its moves stay purely sideways.
    pub fn config(self, base: &EnvConfig) -> EnvConfig {
        let base = base.clone();
        match self {
            Policy::Shake => EnvConfig {
                omega_initial: 0.0,
                square_offset: [0.0, 0.0],
                ..base
            },
            _ => base,
        }
    }

    /// The action at step `step` of an episode (`rng`: the episode's, used by `random`;
    /// `visual`: whether to draw a Δω too).
    pub fn action(self, step: u32, rng: &mut StdRng, visual: bool) -> Action {
        match self {
            Policy::Stay => Action::default(),
            Policy::Sweep => {
                let k = step as f32 * 0.7;
                Action::continuous(&[0.1 * k.sin(), 0.1 * (1.3 * k).cos()])
            }
            Policy::Shake => {
                let dy = if step.is_multiple_of(2) {
                    MAX_DISPLACEMENT
                } else {
                    -MAX_DISPLACEMENT
                };
                Action::continuous(&[dy, 0.0])
            }
            Policy::Random => {
                let d = MAX_DISPLACEMENT;
                let dy = rng.random_range(-d..=d);
                let dz = rng.random_range(-d..=d);
                let domega = if visual {
                    rng.random_range(-MAX_DELTA_OMEGA..=MAX_DELTA_OMEGA)
                } else {
                    0.0
                };
                Action::continuous(&[dy, dz, domega])
            }
        }
    }
}

/// A policy name that is none of [`Policy::ALL`].
#[derive(Debug, thiserror::Error)]
#[error("unknown policy {0:?}: expected stay, sweep, shake or random")]
pub struct UnknownPolicy(pub String);

impl FromStr for Policy {
    type Err = UnknownPolicy;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Policy::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| UnknownPolicy(s.to_string()))
    }
}

/// Why a containment run failed.
#[derive(Debug, thiserror::Error)]
pub enum ContainmentError {
    /// The environment refused to build, reset or step.
    #[error("{policy} seed {seed}: environment")]
    Env {
        /// The policy being run.
        policy: &'static str,
        /// The episode's seed.
        seed: u64,
        /// The environment's error.
        #[source]
        source: EnvError,
    },
}

/// One policy's result over its seeds.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The policy.
    pub policy: Policy,
    /// Episodes run (seeds `0..seeds`).
    pub seeds: u64,
    /// Objects over all episodes.
    pub objects: u64,
    /// Objects that left the cup other than over its rim, over all episodes.
    pub escaped: u64,
    /// The seeds of the episodes in which an object escaped.
    pub escape_seeds: Vec<u64>,
    /// The deepest penetration of an object into a cup collider in any episode, mm (≥ 0).
    pub max_penetration_mm: f32,
}

impl Report {
    /// The report as JSON: `policy`, `seeds`, `objects`, `escaped`, `escape_seeds`,
    /// `max_penetration_mm`.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "policy": self.policy.name(),
            "seeds": self.seeds,
            "objects": self.objects,
            "escaped": self.escaped,
            "escape_seeds": self.escape_seeds,
            "max_penetration_mm": self.max_penetration_mm,
        })
    }
}

/// Whether an object whose centre is at `local` (cup frame) as it leaves the cup leaves over the
/// rim: at or above the rim height less `margin` (the object's bounding radius).
pub fn over_the_rim(config: &SceneConfig, local: Vector, margin: f32) -> bool {
    local.z >= config.cup_height / 2.0 - margin
}

/// What one episode has seen so far, updated after every physics step ([`Tracker::observe`]).
#[derive(Debug, Clone)]
pub struct Tracker {
    inside: Vec<bool>,
    escaped: Vec<bool>,
    /// Each object's bounding radius (its collider's local bounding sphere), m.
    margins: Vec<f32>,
    deepest: f32,
}

impl Tracker {
    /// Starts tracking the scene's objects where they are now; each one's rim margin (see
    /// [`over_the_rim`]) is its bounding radius.
    pub fn new(scene: &Scene) -> Tracker {
        let inv = scene.world.bodies[scene.cup].position().inverse();
        let bodies = &scene.world.bodies;
        let inside = scene
            .objects
            .iter()
            .map(|h| {
                let local = inv.transform_point(bodies[*h].translation());
                scene.config.in_cup_local(local, 0.0)
            })
            .collect::<Vec<_>>();
        let margins = scene
            .objects
            .iter()
            .map(|h| {
                bodies[*h]
                    .colliders()
                    .iter()
                    .map(|c| {
                        scene.world.colliders[*c]
                            .shape()
                            .compute_local_bounding_sphere()
                            .radius
                    })
                    .fold(0.0, f32::max)
            })
            .collect();
        Tracker {
            escaped: vec![false; inside.len()],
            inside,
            margins,
            deepest: 0.0,
        }
    }

    /// Looks at the scene after a physics step: objects that left the cup, and contact depths
    /// with the cup's colliders.
    pub fn observe(&mut self, scene: &Scene) {
        let inv = scene.world.bodies[scene.cup].position().inverse();
        for (i, h) in scene.objects.iter().enumerate() {
            let local = inv.transform_point(scene.world.bodies[*h].translation());
            let now = scene.config.in_cup_local(local, 0.0);
            if self.inside[i] && !now && !over_the_rim(&scene.config, local, self.margins[i]) {
                self.escaped[i] = true;
            }
            self.inside[i] = now;
        }
        // The narrow phase finds the pairs near the cup; the depth is parry's exact contact of
        // the two shapes at their poses after the step (see the module's doc).
        let np = scene.world.narrow_phase();
        let colliders = &scene.world.colliders;
        for c in scene.world.bodies[scene.cup].colliders() {
            let cup = &colliders[*c];
            for pair in np.contact_pairs_with(*c) {
                let other = if pair.collider1 == *c {
                    pair.collider2
                } else {
                    pair.collider1
                };
                let Some(o) = colliders.get(other) else {
                    continue;
                };
                if let Ok(Some(contact)) = rapier3d::parry::query::contact(
                    cup.position(),
                    cup.shape(),
                    o.position(),
                    o.shape(),
                    0.0,
                ) {
                    self.deepest = self.deepest.min(contact.dist);
                }
            }
        }
    }

    /// Objects tracked (the episode's pile).
    pub fn objects(&self) -> u64 {
        self.inside.len() as u64
    }

    /// Objects that escaped (left other than over the rim).
    pub fn escaped(&self) -> u64 {
        self.escaped.iter().filter(|e| **e).count() as u64
    }

    /// The deepest penetration seen, mm (≥ 0).
    pub fn max_penetration_mm(&self) -> f32 {
        (-self.deepest).max(0.0) * 1000.0
    }
}

/// Runs `policy` for one episode per seed in `0..seeds`, observation mode `obs`, with `objects`
/// objects (the setting's draw when `None`); `progress` is called after each episode with the
/// seed done.
pub fn run(
    policy: Policy,
    seeds: u64,
    base: &EnvConfig,
    objects: Option<u32>,
    mut progress: impl FnMut(u64),
) -> Result<Report, ContainmentError> {
    let env_err = |seed| {
        move |source| ContainmentError::Env {
            policy: policy.name(),
            seed,
            source,
        }
    };
    let mut env = PourEnv::new(policy.config(base)).map_err(env_err(0))?;
    let visual = env.visual();
    let mut report = Report {
        policy,
        seeds,
        objects: 0,
        escaped: 0,
        escape_seeds: Vec::new(),
        max_penetration_mm: 0.0,
    };
    for seed in 0..seeds {
        match objects {
            Some(n) => env.reset_with_amount(seed, n),
            None => env.reset(seed),
        }
        .map_err(env_err(seed))?;
        let mut tracker = Tracker::new(env.scene().expect("reset builds the scene"));
        let mut rng = StdRng::seed_from_u64(seed);
        for step in 0.. {
            let action = policy.action(step, &mut rng, visual);
            let s = env
                .step_observed(action, &mut |scene| tracker.observe(scene))
                .map_err(env_err(seed))?;
            if s.terminated || s.truncated {
                break;
            }
        }
        report.objects += tracker.objects();
        let escaped = tracker.escaped();
        if escaped > 0 {
            report.escape_seeds.push(seed);
        }
        report.escaped += escaped;
        report.max_penetration_mm = report.max_penetration_mm.max(tracker.max_penetration_mm());
        progress(seed);
    }
    Ok(report)
}
