//! The thesis's evaluation protocol (§4.2): a fixed number of episodes with no exploration on a
//! setting, outliers μ and σ, total successes (no outlier), acceptable successes (outliers under
//! 5 % of the objects), mean reward. Episode `i` is reset with seed `seed + i`, so every agent
//! evaluated with the same seed meets the same piles and start poses (paired comparison).
use std::num::NonZeroUsize;

use pour_agent::Policy;
use pour_common::config::ValidationPiles;

use pour_common::Episode;

use crate::baseline::Summary;
use crate::env::PourEnv;
use crate::env::reward::Rewards;
use crate::jobs::parallel_map;
use crate::worker::{Chooser, WorkerError};
use pour_common::config::EnvConfig;

/// Runs `episodes` greedy episodes on `env_config` on up to `jobs` threads, each with its own
/// environment and its own policy from `make_policy` (libtorch limited to one thread per
/// worker); `progress` sees each result in episode order. The results do not depend on `jobs`.
pub fn evaluate(
    make_policy: impl Fn() -> Result<Policy, WorkerError> + Sync,
    env_config: EnvConfig,
    episodes: u32,
    seed: u64,
    jobs: NonZeroUsize,
    progress: impl FnMut(usize, &Episode),
) -> Result<Vec<Episode>, WorkerError> {
    let init = || {
        tch::set_num_threads(1);
        let policy = make_policy()?;
        check_modes(&env_config, &policy)?;
        Ok((PourEnv::new(env_config.clone())?, Chooser::greedy(policy)))
    };
    parallel_map(
        episodes as usize,
        jobs,
        init,
        |(env, chooser), i| greedy_episode(env, chooser, i, seed, &mut |_, _, _| {}),
        progress,
    )
}

/// Like [`evaluate`] on one thread, with `policy`; `observe(episode, step, env)` also sees the
/// environment after each reset (step 0) and each step (recording scenes, for instance).
pub fn evaluate_observed(
    policy: Policy,
    env_config: EnvConfig,
    episodes: u32,
    seed: u64,
    mut progress: impl FnMut(usize, &Episode),
    mut observe: impl FnMut(usize, u32, &PourEnv),
) -> Result<Vec<Episode>, WorkerError> {
    check_modes(&env_config, &policy)?;
    let mut env = PourEnv::new(env_config)?;
    let mut chooser = Chooser::greedy(policy);
    let mut results = Vec::with_capacity(episodes as usize);
    for i in 0..episodes as usize {
        let r = greedy_episode(&mut env, &mut chooser, i, seed, &mut observe)?;
        progress(i, &r);
        results.push(r);
    }
    Ok(results)
}

/// Greedy validation during training: one environment and one policy kept between runs, each
/// run loading the newest weights and playing the same episodes without exploration, from the
/// nominal start (the episodes' seeds: [`validation_seeds`]).
///
/// Each run plays first the episodes that have lost the most objects in all earlier runs, then
/// the largest piles. Every episode builds its scene afresh, so the order changes no episode's
/// result, and the results are put back in the validation's order before they are summed (the
/// same floating sums). It only makes a run that cannot beat the best
/// ([`ValidationRunner::run`] with `beat`) find out sooner.
pub struct ValidationRunner {
    env: PourEnv,
    chooser: Chooser,
    seeds: Vec<u64>,
    /// Objects each episode's pile has.
    amounts: Vec<u32>,
    /// The most each episode can earn, where the rewards have a simple bound
    /// ([`crate::env::reward::Rewards::episode_bound`]).
    reward_bounds: Option<Vec<f64>>,
    /// Objects each episode left out of the box, summed over the runs that played it.
    lost: Vec<u64>,
    /// The screen: the first this many episodes (in the validation's order) are played first,
    /// and a run told the best goes on past them only if their mean objects outside the box
    /// do not exceed the best's (`train.validation_screen`; 0: no screen).
    screen: usize,
    /// Whether a run told the best stops once it cannot beat it (`train.validation_cutoff`).
    cutoff: bool,
}

impl ValidationRunner {
    /// A runner of `episodes` episodes of `env_config` for policies of `agent`, their piles
    /// chosen by `piles` from seed `seed` on.
    pub fn new(
        agent: &pour_agent::AgentConfig,
        env_config: EnvConfig,
        episodes: u32,
        seed: u64,
        piles: ValidationPiles,
    ) -> Result<ValidationRunner, WorkerError> {
        let policy = Policy::new(agent)?;
        check_modes(&env_config, &policy)?;
        let env = PourEnv::new(env_config)?;
        let seeds = validation_seeds(&env, episodes, seed, piles);
        let amounts: Vec<u32> = seeds.iter().map(|&s| env.pile_of(s).amount).collect();
        let c = env.config();
        let reward_bounds = amounts
            .iter()
            .map(|&a| c.rewards.episode_bound(a, c.obs.visual()))
            .collect();
        Ok(ValidationRunner {
            lost: vec![0; seeds.len()],
            amounts,
            reward_bounds,
            seeds,
            env,
            chooser: Chooser::greedy(policy),
            screen: 0,
            cutoff: true,
        })
    }

    /// The same runner with a screen of `screen` episodes (0: none, or the whole validation
    /// when it has no more) and the cutoff on or off (a new runner: the screen off, the
    /// cutoff on). See [`ValidationRunner::run`].
    pub fn screened(mut self, screen: u32, cutoff: bool) -> ValidationRunner {
        self.screen = (screen as usize).min(self.seeds.len());
        self.cutoff = cutoff;
        self
    }

    /// Plays the validation episodes with `weights`. With `beat`, the best validation's
    /// (objects per episode not in the box, mean reward), it stops after the first episode
    /// from which the run can no longer beat it ([`ValidationRunner::cannot_beat`], when the
    /// cutoff is on), and after the screen's episodes when their mean objects outside the box
    /// exceed the best's (a screen's episodes are played before the others). A run stopped
    /// either way is cut short, and a run cut short is never the best.
    ///
    /// Why a screen: the best is the fewest objects outside the box over the whole
    /// validation; twenty episodes of the largest piles rank noise (a policy's twenty can read
    /// 0 or 4 outliers), so a candidate has to hold its screen's level over more episodes, but
    /// a policy already worse than the best on the screen is not worth them.
    pub fn run(
        &mut self,
        weights: &pour_common::Weights,
        beat: Option<[f64; 2]>,
    ) -> Result<ValidationRun, WorkerError> {
        self.chooser.policy.load_weights(weights)?;
        let mut order: Vec<usize> = (0..self.seeds.len()).collect();
        let screen = self.screen;
        order.sort_by_key(|&i| {
            (
                screen > 0 && i >= screen,
                std::cmp::Reverse(self.lost[i]),
                std::cmp::Reverse(self.amounts[i]),
                i,
            )
        });
        let mut played = vec![None; self.seeds.len()];
        let mut run = ValidationRun {
            results: Vec::with_capacity(self.seeds.len()),
            planned: self.seeds.len(),
        };
        for i in order {
            let r = greedy_episode(
                &mut self.env,
                &mut self.chooser,
                0,
                self.seeds[i],
                &mut |_, _, _| {},
            )?;
            self.lost[i] += u64::from(r.lost());
            played[i] = Some(r);
            run.results.push(r);
            if self.cutoff && beat.is_some_and(|b| self.cannot_beat(&run, &played, b)) {
                break;
            }
            if run.results.len() == screen
                && screen < run.planned
                && beat.is_some_and(|[not_in_box, _]| run.mean_not_in_box() > not_in_box)
            {
                break;
            }
        }
        // The validation's order, whatever order they were played in.
        run.results = played.into_iter().flatten().collect();
        Ok(run)
    }

    /// Whether `run` (its episodes so far; `played` by the validation's order) can no longer
    /// beat `[not_in_box, reward]`: fewer objects outside the box, or as many and a higher
    /// reward (the learner's rule, `Validation::beats`).
    /// - Its objects outside the box already exceed the best's ([`ValidationRun::cannot_reach`]).
    /// - Or they already reach the best's, so it can at most tie, and its mean reward cannot
    ///   exceed the best's even if every episode left earns the most it can
    ///   (`reward_bounds`; their margin covers the `f32` step rewards, `REWARD_SLACK` the
    ///   `f64` mean).
    pub fn cannot_beat(
        &self,
        run: &ValidationRun,
        played: &[Option<Episode>],
        [not_in_box, reward]: [f64; 2],
    ) -> bool {
        /// Covers the rounding of a mean of a few dozen rewards of a few hundred in `f64`.
        const REWARD_SLACK: f64 = 1e-6;
        if run.cannot_reach(not_in_box) {
            return true;
        }
        let Some(bounds) = &self.reward_bounds else {
            return false;
        };
        if run.lower_bound() < not_in_box {
            return false;
        }
        let most = played
            .iter()
            .zip(bounds)
            .map(|(p, &b)| p.map_or(b, |e| f64::from(e.reward)))
            .sum::<f64>()
            / run.planned.max(1) as f64;
        most + REWARD_SLACK <= reward
    }
}

/// The episodes one validation ran ([`ValidationRunner::run`]).
#[derive(Debug, Clone)]
pub struct ValidationRun {
    /// Each episode run, in the validation's order (not the order they were played in).
    pub results: Vec<Episode>,
    /// The episodes a whole validation has (more than `results` when it was cut short).
    pub planned: usize,
}

impl ValidationRun {
    /// The thesis's summary of the episodes run.
    pub fn summary(&self) -> Summary {
        Summary::of(&self.results)
    }

    /// Mean objects left in the cup at the end of the episodes run (a cup that never pours
    /// has no outliers).
    pub fn mean_in_cup(&self) -> f64 {
        self.in_cup_sum() / self.results.len().max(1) as f64
    }

    /// Mean of what [`Episode::off_target`] counts: objects left in the cup, or the amount
    /// task's |in box − R|.
    pub fn mean_off_target(&self) -> f64 {
        self.off_target_sum() / self.results.len().max(1) as f64
    }

    /// The amount task's mean |in box − R| (`None` when the episodes had no request).
    pub fn mean_abs_error(&self) -> Option<f64> {
        self.results
            .iter()
            .any(|r| r.request.is_some())
            .then(|| self.mean_off_target())
    }

    /// Objects per episode that did not end where they were asked for ([`Episode::lost`]),
    /// over the episodes run: mean outliers plus [`ValidationRun::mean_off_target`], computed
    /// as the learner ranks validations.
    pub fn not_in_box(&self) -> f64 {
        self.summary().mean_outliers + self.mean_off_target()
    }

    /// Objects outside the box per episode *played*: the screen's test (equal to
    /// [`ValidationRun::not_in_box`] up to the floating sums' order).
    pub fn mean_not_in_box(&self) -> f64 {
        let lost = self
            .results
            .iter()
            .map(|r| f64::from(r.lost()))
            .sum::<f64>();
        lost / self.results.len().max(1) as f64
    }

    /// Whether the whole validation's [`ValidationRun::not_in_box`] must exceed `beat`,
    /// whatever the episodes not run yet hold. The objects outside the box so far, divided by
    /// the *planned* episodes, are a lower bound of the whole run's mean: the remaining
    /// episodes add objects, never remove them. The bound is computed with the same floating
    /// operations as the whole run's mean (sums of whole numbers, exact; one division each;
    /// one addition), each of them monotonic, so "bound > beat" implies "mean > beat" exactly:
    /// a run cut here could not have tied either.
    pub fn cannot_reach(&self, beat: f64) -> bool {
        self.lower_bound() > beat
    }

    /// The objects outside the box so far per planned episode: what the whole run's
    /// [`ValidationRun::not_in_box`] is at least ([`ValidationRun::cannot_reach`]).
    pub fn lower_bound(&self) -> f64 {
        let n = self.planned.max(1) as f64;
        let outliers = self.results.iter().map(|r| r.outliers as f64).sum::<f64>();
        outliers / n + self.off_target_sum() / n
    }

    /// Whether the run stopped before its planned episodes.
    pub fn cut_short(&self) -> bool {
        self.results.len() < self.planned
    }

    fn in_cup_sum(&self) -> f64 {
        self.results.iter().map(|r| r.in_cup as f64).sum::<f64>()
    }

    fn off_target_sum(&self) -> f64 {
        self.results
            .iter()
            .map(|r| r.off_target() as f64)
            .sum::<f64>()
    }
}

/// The seeds of `episodes` validation episodes of `env`'s setting from `first` on
/// ([`ValidationPiles`]): `first + i`, or for `Largest` the next seed whose pile has the
/// setting's largest objects and the (i mod amounts)-th amount.
pub fn validation_seeds(
    env: &PourEnv,
    episodes: u32,
    first: u64,
    piles: ValidationPiles,
) -> Vec<u64> {
    match piles {
        ValidationPiles::Drawn => (0..episodes as u64)
            .map(|i| first.wrapping_add(i))
            .collect(),
        ValidationPiles::Largest => {
            let largest = env
                .config()
                .sides()
                .iter()
                .copied()
                .fold(f32::MIN, f32::max);
            let amounts = env.config().amounts();
            let mut next = first;
            (0..episodes as usize)
                .map(|i| {
                    let amount = amounts[i % amounts.len()];
                    // Each (size, amount) is drawn with probability 1/15 in the training
                    // setting: the search ends within a few dozen seeds.
                    loop {
                        let (seed, pile) = (next, env.pile_of(next));
                        next = next.wrapping_add(1);
                        if pile.side == largest && pile.amount == amount {
                            return seed;
                        }
                    }
                })
                .collect()
        }
    }
}

fn check_modes(env_config: &EnvConfig, policy: &Policy) -> Result<(), WorkerError> {
    if env_config.obs != policy.config().obs {
        return Err(WorkerError::Mode {
            env: env_config.obs,
            agent: policy.config().obs,
        });
    }
    Ok(())
}

/// Episode `i` of an evaluation seeded `seed` (reset with `seed + i`), with no exploration.
fn greedy_episode(
    env: &mut PourEnv,
    chooser: &mut Chooser,
    i: usize,
    seed: u64,
    observe: &mut impl FnMut(usize, u32, &PourEnv),
) -> Result<Episode, WorkerError> {
    let episode_seed = seed.wrapping_add(i as u64);
    let mut obs = env.reset(episode_seed)?;
    observe(i, 0, env);
    let mut reward = 0.0;
    loop {
        let (action, _) = chooser.choose(&obs, u64::MAX)?;
        let step = env.step(action)?;
        observe(i, step.info.steps, env);
        reward += step.reward;
        if step.terminated || step.truncated {
            return Ok(step.episode(episode_seed, reward, env.config().setting));
        }
        obs = step.observation;
    }
}

/// A table in the layout of the thesis's Tables 4.3–4.5: one column per agent, rows μ, σ,
/// "0 outlier" (total successes), "outliers < 5%" (acceptable successes), plus mean reward and
/// episodes, so rows can be put beside the thesis's.
pub fn thesis_table(setting: &str, columns: &[(String, Summary)]) -> String {
    let width = columns
        .iter()
        .map(|(n, _)| n.len())
        .max()
        .unwrap_or(0)
        .max(8)
        + 2;
    let mut out = format!("{:<18}{:<16}", "", "");
    for (name, _) in columns {
        out += &format!("{name:>width$}");
    }
    out.push('\n');
    let label = format!("{} setting", capitalise(setting));
    let rows: [(&str, Cell); 8] = [
        ("μ", Box::new(|s| format!("{:.2}", s.mean_outliers))),
        ("σ", Box::new(|s| format!("{:.2}", s.std_outliers))),
        ("0 outlier", Box::new(|s| s.total_successes.to_string())),
        (
            "outliers < 5%",
            Box::new(|s| s.acceptable_successes.to_string()),
        ),
        ("mean reward", Box::new(|s| format!("{:.1}", s.mean_reward))),
        (
            "in box %",
            Box::new(|s| format!("{:.1}", 100.0 * s.in_box_fraction)),
        ),
        ("kept in cup", Box::new(|s| s.kept_in_cup.to_string())),
        ("episodes", Box::new(|s| s.episodes.to_string())),
    ];
    for (i, (name, cell)) in rows.iter().enumerate() {
        let first = if i == 0 { label.as_str() } else { "" };
        out += &format!("{first:<18}{name:<16}");
        for (_, s) in columns {
            out += &format!("{:>width$}", cell(s));
        }
        out.push('\n');
    }
    out
}

/// Formats one cell of a row.
type Cell = Box<dyn Fn(&Summary) -> String>;

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().collect::<String>() + c.as_str())
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `Largest` validation: every episode pours the training setting's largest objects, the
    /// amounts in turn, seeds increasing from the first; `Drawn` is seed + i. And the pile a
    /// seed is chosen by is the pile `reset` builds.
    #[test]
    fn largest_validation_piles_are_the_largest_objects_each_amount_in_turn() {
        use crate::env::Setting;
        let mut env = PourEnv::new(EnvConfig::default()).unwrap();
        assert_eq!(env.config().setting, Setting::Training);
        let drawn = validation_seeds(&env, 4, 77, ValidationPiles::Drawn);
        assert_eq!(drawn, vec![77, 78, 79, 80]);
        let seeds = validation_seeds(&env, 12, 2_000_000, ValidationPiles::Largest);
        assert_eq!(seeds.len(), 12);
        assert!(seeds[0] >= 2_000_000 && seeds.windows(2).all(|w| w[0] < w[1]));
        let amounts = Setting::Training.amounts();
        for (i, &seed) in seeds.iter().enumerate() {
            let pile = env.pile_of(seed);
            assert_eq!(pile.side, 0.025, "episode {i}");
            assert_eq!(pile.amount, amounts[i % amounts.len()], "episode {i}");
        }
        // Drawn piles vary in size, so the search did skip seeds.
        let drawn = validation_seeds(&env, 30, 77, ValidationPiles::Drawn);
        let sides: Vec<f32> = drawn.iter().map(|&s| env.pile_of(s).side).collect();
        assert!(sides.iter().any(|&a| a != 0.025), "{sides:?}");
        env.reset(seeds[1]).unwrap();
        let scene = env.scene().unwrap();
        assert_eq!(scene.objects.len(), amounts[1] as usize);
    }

    /// Validations give the same results whatever order they play their episodes in (the
    /// largest piles first, then the worst so far first). One told the best stops at the first episode after
    /// which it cannot reach it; told a tie (the whole run's own score), it plays them all,
    /// since the reward may still break the tie.
    #[test]
    fn a_validation_stops_once_it_cannot_reach_the_best() {
        use pour_common::ObsMode;
        let agent = pour_agent::AgentConfig {
            obs: ObsMode::NonvisualKappa,
            ..pour_agent::AgentConfig::default()
        };
        let env = EnvConfig {
            obs: ObsMode::NonvisualKappa,
            ..EnvConfig::default()
        };
        let mut runner =
            ValidationRunner::new(&agent, env, 4, 2_000_000, ValidationPiles::Drawn).unwrap();
        let weights = drifting_weights(&agent);
        let whole = runner.run(&weights, None).unwrap();
        assert_eq!((whole.results.len(), whole.planned), (4, 4));
        assert!(!whole.cut_short());
        let seeds: Vec<u64> = whole.results.iter().map(|r| r.seed).collect();
        assert_eq!(seeds, runner.seeds);
        let lost = |r: &Episode| r.outliers + r.in_cup;
        // The first played once losses are known: the most lost, then the largest pile.
        let worst = (0..4)
            .max_by_key(|&i| (lost(&whole.results[i]), whole.results[i].objects, 3 - i))
            .unwrap();
        assert!(
            lost(&whole.results[worst]) > 0,
            "the drifting policy leaves some object out of the box"
        );
        // Played worst first now, summed in the validation's order: the same run.
        let again = runner.run(&weights, None).unwrap();
        assert_eq!(again.results, whole.results);
        assert_eq!(again.summary().mean_reward, whole.summary().mean_reward);
        let own = [whole.not_in_box(), whole.summary().mean_reward];
        let tie = runner.run(&weights, Some(own)).unwrap();
        assert_eq!(tie.results, whole.results);
        // Half of what the worst episode leaves out, per planned episode: out of reach after
        // that episode, which is played first (whatever the best's reward).
        let beat = f64::from(lost(&whole.results[worst])) / 4.0 / 2.0;
        let cut = runner
            .run(&weights, Some([beat, f64::NEG_INFINITY]))
            .unwrap();
        assert_eq!(cut.results, [whole.results[worst]]);
        assert!(cut.cut_short() && cut.cannot_reach(beat) && whole.not_in_box() > beat);
    }

    /// A screened validation plays its screen's episodes first and stops after them when
    /// their mean objects outside the box exceed the best's; no worse, it plays them all. The
    /// screen works with the cutoff off, and a run without a best plays everything.
    #[test]
    fn a_screened_validation_stops_after_a_screen_worse_than_the_best() {
        let agent = pour_agent::AgentConfig {
            obs: pour_common::ObsMode::NonvisualKappa,
            ..pour_agent::AgentConfig::default()
        };
        let env = env_config_kappa();
        let weights = drifting_weights(&agent);
        let mut runner = ValidationRunner::new(&agent, env, 4, 2_000_000, ValidationPiles::Drawn)
            .unwrap()
            .screened(2, false);
        let whole = runner.run(&weights, None).unwrap();
        assert_eq!(whole.results.len(), 4);
        let lost = |r: &Episode| f64::from(r.outliers + r.in_cup);
        let screen = (lost(&whole.results[0]) + lost(&whole.results[1])) / 2.0;
        assert!(screen > 0.0, "the drifting policy spills on the screen");
        // A best equal to the screen's mean: the screen passes, every episode is played.
        let passed = runner.run(&weights, Some([screen, 0.0])).unwrap();
        assert_eq!(passed.results, whole.results);
        // A better best: only the screen's two episodes, the validation's first two.
        let cut = runner.run(&weights, Some([screen - 0.25, 0.0])).unwrap();
        assert_eq!(cut.results, whole.results[..2]);
        assert!(cut.cut_short());
        // A screen as long as the validation is none.
        let mut unscreened = ValidationRunner::new(
            &agent,
            env_config_kappa(),
            4,
            2_000_000,
            ValidationPiles::Drawn,
        )
        .unwrap()
        .screened(4, false);
        let all = unscreened.run(&weights, Some([0.0, 0.0])).unwrap();
        assert_eq!(all.results, whole.results);
    }

    /// Every weight 0.3: the actor's output saturates, a constant full-speed drift away from
    /// the nominal start, which spills.
    fn drifting_weights(agent: &pour_agent::AgentConfig) -> pour_common::Weights {
        let policy = Policy::new(agent).unwrap();
        pour_common::Weights {
            version: 1,
            algo: agent.algo,
            obs: agent.obs,
            data: vec![0.3; policy.flat().len()],
        }
    }

    fn env_config_kappa() -> EnvConfig {
        EnvConfig {
            obs: pour_common::ObsMode::NonvisualKappa,
            ..EnvConfig::default()
        }
    }

    /// A validation that leaves every object in the box ties a best of 0 objects outside: it
    /// plays every episode when it may still earn the best's reward, and stops after one when
    /// it cannot even if every episode left earns the most an episode can.
    #[test]
    fn a_validation_that_can_only_tie_stops_once_its_reward_cannot_win() {
        let model =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/td3-nonvisual-kappa");
        let policy = pour_agent::checkpoint::load_policy(&model).unwrap();
        let agent = policy.config().clone();
        let env = EnvConfig {
            obs: agent.obs,
            ..EnvConfig::default()
        };
        let mut runner =
            ValidationRunner::new(&agent, env, 4, 2_000_000, ValidationPiles::Drawn).unwrap();
        let weights = pour_common::Weights {
            version: 1,
            algo: agent.algo,
            obs: agent.obs,
            data: policy.flat(),
        };
        let whole = runner.run(&weights, None).unwrap();
        assert_eq!(
            whole.not_in_box(),
            0.0,
            "the shipped policy pours these piles"
        );
        let reward = whole.summary().mean_reward;
        let tie = runner.run(&weights, Some([0.0, reward])).unwrap();
        assert_eq!(tie.results, whole.results);
        let lower = runner.run(&weights, Some([0.0, reward - 1.0])).unwrap();
        assert_eq!(lower.results, whole.results);
        // No episode earns 1,000 more than these did.
        let out_of_reach = runner.run(&weights, Some([0.0, reward + 1000.0])).unwrap();
        assert_eq!(out_of_reach.results.len(), 1);
        assert!(whole.results.contains(&out_of_reach.results[0]));
    }

    #[test]
    fn the_table_has_the_thesis_rows_per_agent() {
        let s = Summary {
            episodes: 200,
            mean_outliers: 1.3,
            std_outliers: 1.4,
            outlier_fraction: 0.03,
            total_successes: 65,
            acceptable_successes: 180,
            mean_reward: -12.0,
            in_box_fraction: 0.95,
            kept_in_cup: 7,
            amount: None,
        };
        let t = thesis_table("testing", &[("TD3".into(), s), ("DDPG".into(), s)]);
        let lines: Vec<&str> = t.lines().collect();
        assert!(lines[0].contains("TD3") && lines[0].contains("DDPG"));
        assert!(lines[1].starts_with("Testing setting") && lines[1].contains("1.30"));
        assert!(lines[3].contains("0 outlier") && lines[3].matches("65").count() == 2);
        assert!(lines[4].contains("outliers < 5%") && lines[4].contains("180"));
        assert!(lines[6].contains("in box %") && lines[6].contains("95.0"));
        assert!(lines[7].contains("kept in cup") && lines[7].matches(" 7").count() == 2);
    }

    #[test]
    fn successes_without_pouring_are_counted_apart() {
        let episode = |in_box, in_cup, outliers| Episode {
            seed: 0,
            objects: in_box + in_cup + outliers,
            in_box,
            in_cup,
            outliers,
            reward: 0.0,
            steps: 10,
            truncated: false,
            side: 0.02,
            end: [0.0, 0.0],
            end_omega: -0.4,
            ..Episode::default()
        };
        // A pour, a cup that kept its pile, and one that kept 1 of 40 (under 5 %).
        let s = Summary::of(&[episode(40, 0, 0), episode(0, 40, 0), episode(38, 1, 1)]);
        assert_eq!(s.total_successes, 2);
        assert_eq!(s.acceptable_successes, 3);
        assert_eq!(s.kept_in_cup, 1);
        assert!((s.in_box_fraction - 78.0 / 120.0).abs() < 1e-12);
    }
}
