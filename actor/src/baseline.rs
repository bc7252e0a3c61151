//! Scripted policies: `stay` pours where the arm starts; `grid` pours from each of a grid of
//! fixed ready positions in the movement plane and maps the outliers — the ceiling for a
//! non-visual policy, which can only choose where to pour.
use std::num::NonZeroUsize;

use pour_common::Episode;

use crate::env::actions::MAX_DISPLACEMENT;
use crate::env::{Action, EnvError, PourEnv};
use crate::jobs::parallel_map;

/// Runs one episode with `policy` (observation, cup centre (y, z) → action).
pub fn run_episode(
    env: &mut PourEnv,
    seed: u64,
    mut policy: impl FnMut(&[f32], [f32; 2]) -> Action,
) -> Result<Episode, EnvError> {
    let mut obs = env.reset(seed)?;
    let mut reward = 0.0;
    loop {
        let step = env.step(policy(&obs, env.cup()))?;
        reward += step.reward;
        if step.terminated || step.truncated {
            return Ok(step.episode(seed, reward, env.config().setting));
        }
        obs = step.observation;
    }
}

/// `stay`: never moves; pours where the episode starts.
pub fn stay(env: &mut PourEnv, seed: u64) -> Result<Episode, EnvError> {
    run_episode(env, seed, scripted(None))
}

/// Pours from the fixed ready position (y, z) (world, m); see [`scripted`].
pub fn pour_at(env: &mut PourEnv, seed: u64, y: f32, z: f32) -> Result<Episode, EnvError> {
    run_episode(env, seed, scripted(Some([y, z])))
}

/// One scripted episode: its seed, and the ready position it pours from (None: `stay`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pour {
    /// The seed the episode is reset with.
    pub seed: u64,
    /// The ready position (y, z) (world, m) of [`pour_at`]; None for [`stay`].
    pub at: Option<[f32; 2]>,
}

/// Runs `pours` on up to `jobs` threads, each with its own environment from `make_env`;
/// returns their results in the order of `pours`, which `progress` sees them in too. The
/// results do not depend on `jobs`.
pub fn run_pours<E: From<EnvError> + Send>(
    pours: &[Pour],
    jobs: NonZeroUsize,
    make_env: impl Fn() -> Result<PourEnv, E> + Sync,
    progress: impl FnMut(usize, &Episode),
) -> Result<Vec<Episode>, E> {
    parallel_map(
        pours.len(),
        jobs,
        make_env,
        |env, k| Ok(run_episode(env, pours[k].seed, scripted(pours[k].at))?),
        progress,
    )
}

/// The scripted policy (observation, cup centre → action) of `stay` (`at` = None: never moves)
/// and of a fixed ready position `at` (y, z) (world, m): move the cup centre there (at most the
/// action bound per axis and step; the wrist turns at the fixed ω whenever the arm has arrived
/// within a step), then stand still and pour, as `stay` does at the start: the wrist turns
/// about its axis and the arm no longer moves.
pub fn scripted(at: Option<[f32; 2]>) -> impl FnMut(&[f32], [f32; 2]) -> Action {
    let mut there = at.is_none();
    move |_, cup| match at {
        Some([y, z]) if !there => {
            let d = [y - cup[0], z - cup[1]];
            // This step's target is within reach: the arm gets there (or as near as the
            // clearance rule lets it) and then only pours.
            there = d.iter().all(|v| v.abs() <= MAX_DISPLACEMENT);
            Action::continuous(&d)
        }
        _ => Action::default(),
    }
}

/// The scripted baseline of the amount task (issue 35), with the agent's sensor: go to the
/// ready position `at` (y, z, world, m) as [`scripted`] does, turning at the initial ω until
/// the tilt reaches `slow_from` (rad, > 0: the pile stays in the cup until about 95°), then at
/// the fixed `omega` (rad/s, < 0); once
/// the objects it counts reach R − `lead`, turn back at full speed (+`domega_max` rad/s every
/// step) until the cup is upright, which ends the episode. It counts the box's load sensor
/// (`poured` false) or everything that has left the cup, the box's and what is in flight
/// (`poured` true: the pile's first cup load minus the cup's load now). `lead` stands for the
/// objects still sliding (and, counting the box, in flight) when the turn begins;
/// [`AmountLeads`] gives one per object size. Reads R and the loads from the observation
/// (`ObsField::Request`, `Load`, `CupLoad`).
pub fn amount_scripted(
    at: [f32; 2],
    lead: u32,
    omega: f32,
    slow_from: f32,
    poured: bool,
    env: &PourEnv,
) -> impl FnMut(&[f32], [f32; 2]) -> Action + use<> {
    let c = env.config();
    let layout = c.obs.layout();
    use pour_common::ObsField;
    let [theta_at, omega_at, request_at, load_at, cup_at] = [
        ObsField::Theta,
        ObsField::Omega,
        ObsField::Request,
        ObsField::Load,
        ObsField::CupLoad,
    ]
    .map(|f| layout.offset(f));
    let mut pile: Option<f32> = None;
    let (scale, domega_max, omega0) = (c.amount.count_scale, c.delta_omega_max(), c.omega_initial);
    let mut go = scripted(Some(at));
    let mut stopping = false;
    move |obs, cup| {
        let read = |i: Option<usize>| i.and_then(|i| obs.get(i)).map_or(0.0, |v| v * scale);
        let (request, load, in_cup) = (
            read(request_at).round(),
            read(load_at).round(),
            read(cup_at).round(),
        );
        let counted = if poured {
            *pile.get_or_insert(in_cup) - in_cup
        } else {
            load
        };
        stopping |= counted + lead as f32 >= request;
        let mut a = go(obs, cup);
        let at = |i: Option<usize>, or: f32| i.and_then(|i| obs.get(i)).copied().unwrap_or(or);
        let (theta, now) = (at(theta_at, 0.0), at(omega_at, omega));
        let speed = if theta > -slow_from { omega0 } else { omega };
        let want = if stopping { domega_max } else { speed - now };
        a.domega = want.clamp(-domega_max, domega_max);
        a
    }
}

/// The amount baseline's lead per object size: the training sides' leads, a pile taking the
/// lead of the training side nearest its own.
#[derive(Debug, Clone, PartialEq)]
pub struct AmountLeads(pub Vec<(f32, u32)>);

impl AmountLeads {
    /// The lead for a pile of objects of `side` m.
    pub fn for_side(&self, side: f32) -> u32 {
        self.0
            .iter()
            .min_by(|a, b| (a.0 - side).abs().total_cmp(&(b.0 - side).abs()))
            .map_or(0, |l| l.1)
    }
}

/// The amount baseline's settings ([`amount_scripted`]): where it pours, how fast past which
/// tilt, what it counts and its lead per size.
#[derive(Debug, Clone, PartialEq)]
pub struct AmountScript {
    /// The ready position (y, z), world, m.
    pub at: [f32; 2],
    /// The fixed ω past `slow_from`, rad/s.
    pub omega: f32,
    /// The tilt from which it turns at `omega`, rad.
    pub slow_from: f32,
    /// Whether it counts what has left the cup (else the box's load).
    pub poured: bool,
    /// The lead per object size.
    pub leads: AmountLeads,
}

/// Runs the amount baseline `script` on `seeds` (one environment per thread from `make_env`,
/// which must be of the amount task), each pile with its size's lead.
pub fn run_amount_pours<E: From<EnvError> + Send>(
    seeds: &[u64],
    script: &AmountScript,
    jobs: NonZeroUsize,
    make_env: impl Fn() -> Result<PourEnv, E> + Sync,
    progress: impl FnMut(usize, &Episode),
) -> Result<Vec<Episode>, E> {
    parallel_map(
        seeds.len(),
        jobs,
        make_env,
        |env, k| {
            let s = script;
            let lead = s.leads.for_side(env.pile_of(seeds[k]).side);
            let policy = amount_scripted(s.at, lead, s.omega, s.slow_from, s.poured, env);
            Ok(run_episode(env, seeds[k], policy)?)
        },
        progress,
    )
}

/// Summary of many episodes, in the thesis's terms.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    /// Episodes.
    pub episodes: usize,
    /// Mean outliers per episode.
    pub mean_outliers: f64,
    /// Standard deviation of the outliers (population).
    pub std_outliers: f64,
    /// Outliers over objects, all episodes.
    pub outlier_fraction: f64,
    /// Episodes with 0 outliers.
    pub total_successes: usize,
    /// Episodes with outliers < 5 % of the objects.
    pub acceptable_successes: usize,
    /// Mean episode reward.
    pub mean_reward: f64,
    /// Objects in the box over objects, all episodes: how much was poured where it should be.
    pub in_box_fraction: f64,
    /// Episodes that ended with at least 5 % of their objects still in the cup (a timeout, or a
    /// cup turned past the done angle before its pile slid out). Their objects are neither in
    /// the box nor outliers, so such episodes can count as successes without pouring: read
    /// the successes beside this column.
    pub kept_in_cup: usize,
    /// The amount task's figures, when the episodes had requests.
    pub amount: Option<AmountSummary>,
}

/// How close the box's count came to the request (the amount task).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AmountSummary {
    /// Mean |in box − R|, objects.
    pub mean_abs_error: f64,
    /// Share of the episodes with exactly R in the box.
    pub exact: f64,
    /// Share of the episodes within one object of R.
    pub within_one: f64,
    /// Mean |in box − R| / R.
    pub mean_relative_error: f64,
    /// Mean in box − R (positive: too many).
    pub mean_signed_error: f64,
}

impl AmountSummary {
    /// The figures of the episodes with a request (`None` when none had one).
    pub fn of(results: &[Episode]) -> Option<AmountSummary> {
        // (in box − R, |in box − R|, R) of each episode with a request.
        let asked: Vec<(f64, f64, f64)> = results
            .iter()
            .filter_map(|r| {
                let (q, e) = (r.request?, r.abs_error()?);
                Some((
                    f64::from(r.in_box) - f64::from(q),
                    f64::from(e),
                    f64::from(q),
                ))
            })
            .collect();
        if asked.is_empty() {
            return None;
        }
        let n = asked.len() as f64;
        let mean = |f: &dyn Fn(&(f64, f64, f64)) -> f64| asked.iter().map(f).sum::<f64>() / n;
        Some(AmountSummary {
            mean_abs_error: mean(&|a| a.1),
            exact: mean(&|a| f64::from(u8::from(a.1 == 0.0))),
            within_one: mean(&|a| f64::from(u8::from(a.1 <= 1.0))),
            mean_relative_error: mean(&|a| a.1 / a.2),
            mean_signed_error: mean(&|a| a.0),
        })
    }
}

impl Summary {
    /// Summarises finished episodes.
    pub fn of(results: &[Episode]) -> Summary {
        let n = results.len();
        if n == 0 {
            return Summary::default();
        }
        let outliers: Vec<f64> = results.iter().map(|r| r.outliers as f64).collect();
        let mean = outliers.iter().sum::<f64>() / n as f64;
        let var = outliers.iter().map(|o| (o - mean).powi(2)).sum::<f64>() / n as f64;
        let objects: u64 = results.iter().map(|r| r.objects as u64).sum();
        Summary {
            episodes: n,
            mean_outliers: mean,
            std_outliers: var.sqrt(),
            outlier_fraction: outliers.iter().sum::<f64>() / objects.max(1) as f64,
            total_successes: results.iter().filter(|r| r.outliers == 0).count(),
            acceptable_successes: results
                .iter()
                .filter(|r| (r.outliers as f64) < 0.05 * r.objects as f64)
                .count(),
            mean_reward: results.iter().map(|r| r.reward as f64).sum::<f64>() / n as f64,
            in_box_fraction: results.iter().map(|r| r.in_box as f64).sum::<f64>()
                / objects.max(1) as f64,
            kept_in_cup: results
                .iter()
                .filter(|r| (r.in_cup as f64) >= 0.05 * r.objects as f64)
                .count(),
            amount: AmountSummary::of(results),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ready_position_is_approached_then_the_arm_stands_still() {
        let mut policy = scripted(Some([0.05, 0.2]));
        // 25 cm away: a full step toward it, clipped to the bound.
        let a = policy(&[], [0.0, 0.45]);
        assert_eq!((a.dy, a.dz), (0.05, -MAX_DISPLACEMENT));
        // Within one step's reach: exactly there.
        let a = policy(&[], [0.0, 0.28]);
        assert!((a.dy - 0.05).abs() < 1e-6 && (a.dz + 0.08).abs() < 1e-6);
        // Then it only pours, even though the tilting cup has swung away from the point.
        let a = policy(&[], [0.07, 0.19]);
        assert_eq!(a, Action::default());
        let mut still = scripted(None);
        assert_eq!(still(&[], [0.3, 0.1]), Action::default());
    }
}
