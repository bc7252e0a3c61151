//! The thesis's evaluation protocol (§4.2): a fixed number of episodes with no exploration on a
//! setting, outliers μ and σ, total successes (no outlier), acceptable successes (outliers under
//! 5 % of the objects), mean reward. Episode `i` is reset with seed `seed + i`, so every agent
//! evaluated with the same seed meets the same piles and start poses (paired comparison).
use std::num::NonZeroUsize;

use pour_agent::Policy;
use pour_common::config::ValidationPiles;

use crate::baseline::{EpisodeResult, Summary};
use crate::env::{EnvConfig, PourEnv};
use crate::jobs::parallel_map;
use crate::worker::{Chooser, WorkerError};

/// Runs `episodes` greedy episodes on `env_config` on up to `jobs` threads, each with its own
/// environment and its own policy from `make_policy` (libtorch limited to one thread per
/// worker); `progress` sees each result in episode order. The results do not depend on `jobs`.
pub fn evaluate(
    make_policy: impl Fn() -> Result<Policy, WorkerError> + Sync,
    env_config: EnvConfig,
    episodes: u32,
    seed: u64,
    jobs: NonZeroUsize,
    progress: impl FnMut(usize, &EpisodeResult),
) -> Result<Vec<EpisodeResult>, WorkerError> {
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
    mut progress: impl FnMut(usize, &EpisodeResult),
    mut observe: impl FnMut(usize, u32, &PourEnv),
) -> Result<Vec<EpisodeResult>, WorkerError> {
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
pub struct ValidationRunner {
    env: PourEnv,
    chooser: Chooser,
    seeds: Vec<u64>,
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
        Ok(ValidationRunner {
            seeds: validation_seeds(&env, episodes, seed, piles),
            env,
            chooser: Chooser::greedy(policy),
        })
    }

    /// Plays the validation episodes with `weights`: their summary and the mean number of
    /// objects left in the cup (a cup that never pours has no outliers).
    pub fn run(&mut self, weights: &pour_common::Weights) -> Result<(Summary, f64), WorkerError> {
        self.chooser.policy.load_weights(weights)?;
        let mut results = Vec::with_capacity(self.seeds.len());
        for &seed in &self.seeds {
            results.push(greedy_episode(
                &mut self.env,
                &mut self.chooser,
                0,
                seed,
                &mut |_, _, _| {},
            )?);
        }
        let in_cup = results.iter().map(|r| r.in_cup as f64).sum::<f64>();
        Ok((Summary::of(&results), in_cup / results.len().max(1) as f64))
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
            let setting = env.config().setting;
            let largest = setting.sides().iter().copied().fold(f32::MIN, f32::max);
            let amounts = setting.amounts();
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
) -> Result<EpisodeResult, WorkerError> {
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
            return Ok(EpisodeResult::from_last_step(episode_seed, reward, &step));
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
        use crate::baseline::EpisodeResult;
        let episode = |in_box, in_cup, outliers| EpisodeResult {
            seed: 0,
            total: in_box + in_cup + outliers,
            in_box,
            in_cup,
            outliers,
            reward: 0.0,
            steps: 10,
            truncated: false,
            side: 0.02,
            end: [0.0, 0.0],
            end_omega: -0.4,
        };
        // A pour, a cup that kept its pile, and one that kept 1 of 40 (under 5 %).
        let s = Summary::of(&[episode(40, 0, 0), episode(0, 40, 0), episode(38, 1, 1)]);
        assert_eq!(s.total_successes, 2);
        assert_eq!(s.acceptable_successes, 3);
        assert_eq!(s.kept_in_cup, 1);
        assert!((s.in_box_fraction - 78.0 / 120.0).abs() < 1e-12);
    }
}
