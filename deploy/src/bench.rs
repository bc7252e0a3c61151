//! The learning benchmark (`supervisor bench-learning`): trains agents with serial training,
//! evaluates each on the testing setting (200 episodes, the thesis's protocol) and prints the
//! thesis-style table with the median and the best seed per group, wall time and env steps per
//! agent. Agents run as child processes, `jobs` side by side (one libtorch thread each).
//!
//! The protocol (issue #4): non-visual TD3 with κ over 5 seeds (the headline), DDPG and
//! Double-DQN (non-visual with κ) and TD3 structural over 3 seeds each. Each agent's run
//! directory keeps its metrics, checkpoints, training summary (`train.json`) and evaluation
//! (`eval.jsonl`); `results.json` is rewritten after every agent, so a cut-off benchmark still
//! leaves what finished.
use std::collections::VecDeque;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use pour_common::config::{RunConfig, Shape};
use pour_common::{Algo, ObsMode};
use serde_json::Value;

/// One agent to train and evaluate.
#[derive(Debug, Clone)]
pub struct Job {
    /// Group name in the table.
    pub group: String,
    /// Algorithm.
    pub algo: Algo,
    /// Observations.
    pub obs: ObsMode,
    /// Training seed.
    pub seed: u64,
    /// The object shapes it trains and is evaluated on (`None`: the config's).
    pub shapes: Option<String>,
    /// Train with the thesis's numbers (`RunConfig::thesis`, `deploy/thesis.toml`) instead of
    /// the benchmark's config.
    pub thesis: bool,
}

impl Job {
    /// The run directory's name: algorithm, observations, variant, seed.
    pub fn dir_name(&self) -> String {
        let mut name = format!("{}-{}", self.algo.name(), self.obs.name());
        if let Some(s) = &self.shapes {
            name += &format!("-{}", s.replace(',', "+"));
        }
        if self.thesis {
            name += "-thesis";
        }
        format!("{name}-s{}", self.seed)
    }
}

/// The protocol, headline first: TD3 non-visual κ, DDPG and Double-DQN over 5 seeds;
/// TD3 structural, TD3 non-visual without κ, TD3 κ on cylinders and on spheres, and TD3 with
/// the thesis's numbers over 3 seeds each; then the visual agents (TD3 on Cam2, Cam1 and
/// Cam1+Cam2, DDPG and Double-DQN on Cam2), 3 seeds each.
pub fn protocol() -> Vec<Job> {
    let mut jobs = Vec::new();
    let mut add = |group: &str, algo, obs, seeds: u64, shapes: Option<&str>, thesis: bool| {
        for seed in 0..seeds {
            jobs.push(Job {
                group: group.into(),
                algo,
                obs,
                seed,
                shapes: shapes.map(str::to_owned),
                thesis,
            });
        }
    };
    let kappa = ObsMode::NonvisualKappa;
    add("TD3 non-visual κ", Algo::Td3, kappa, 5, None, false);
    add("DDPG non-visual κ", Algo::Ddpg, kappa, 5, None, false);
    add("DDQN non-visual κ", Algo::Ddqn, kappa, 5, None, false);
    add(
        "TD3 structural",
        Algo::Td3,
        ObsMode::Structural,
        3,
        None,
        false,
    );
    add(
        "TD3 non-visual",
        Algo::Td3,
        ObsMode::Nonvisual,
        3,
        None,
        false,
    );
    add(
        "TD3 non-visual κ, cylinders",
        Algo::Td3,
        kappa,
        3,
        Some("cylinder"),
        false,
    );
    add(
        "TD3 non-visual κ, spheres",
        Algo::Td3,
        kappa,
        3,
        Some("sphere"),
        false,
    );
    add(
        "TD3 non-visual κ, thesis preset",
        Algo::Td3,
        kappa,
        3,
        None,
        true,
    );
    // The thesis's visual agents (issue 34), 3 seeds each.
    add("TD3 Cam2", Algo::Td3, ObsMode::Cam2, 3, None, false);
    add("TD3 Cam1", Algo::Td3, ObsMode::Cam1, 3, None, false);
    add(
        "TD3 Cam1+Cam2",
        Algo::Td3,
        ObsMode::Cam1Cam2,
        3,
        None,
        false,
    );
    add("DDPG Cam2", Algo::Ddpg, ObsMode::Cam2, 3, None, false);
    add("DDQN Cam2", Algo::Ddqn, ObsMode::Cam2, 3, None, false);
    // The requested amount (issue 35), 3 seeds each.
    add("TD3 amount", Algo::Td3, ObsMode::Amount, 3, None, false);
    add("DDPG amount", Algo::Ddpg, ObsMode::Amount, 3, None, false);
    jobs
}

/// What one agent measured.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The job.
    pub job: Job,
    /// `supervisor start --serial --json`'s summary.
    pub train: Value,
    /// `actor eval --json`'s summary.
    pub eval: Value,
    /// Training wall time, s.
    pub train_s: f64,
    /// Evaluation wall time, s.
    pub eval_s: f64,
    /// `actor eval --json`'s summary of `checkpoints/latest` too (`--eval-latest`), where the
    /// run kept a best beside it.
    pub eval_latest: Option<Value>,
}

/// `jobs`' groups, each with seeds 0 to `seeds − 1` (the protocol's other settings of the
/// group kept), in the groups' order.
pub fn with_seeds(jobs: Vec<Job>, seeds: u64) -> Vec<Job> {
    let mut out: Vec<Job> = Vec::new();
    for j in jobs {
        if out.iter().any(|o| o.group == j.group) {
            continue;
        }
        out.extend((0..seeds).map(|seed| Job { seed, ..j.clone() }));
    }
    out
}

/// Options of the benchmark.
#[derive(Debug, Clone)]
pub struct Options {
    /// Output directory.
    pub out: PathBuf,
    /// Agents side by side.
    pub jobs: usize,
    /// Evaluation episodes (200).
    pub eval_episodes: u32,
    /// Cap on training episodes (None: the config's 1000 with early stopping).
    pub episodes: Option<u64>,
    /// Config file for training.
    pub config: Option<PathBuf>,
    /// Also evaluate `checkpoints/latest` (the policy training ended with).
    pub eval_latest: bool,
}

fn last_json_line(text: &str) -> Result<Value> {
    let line = text
        .lines()
        .rev()
        .find(|l| l.trim_start().starts_with('{'))
        .context("no JSON summary line")?;
    Ok(serde_json::from_str(line)?)
}

/// The config `job` trains with: the thesis preset or the benchmark's (`--config`, else the
/// defaults), with the job's shapes; written into its directory.
fn job_config(dir: &Path, job: &Job, opts: &Options) -> Result<PathBuf> {
    let mut config = if job.thesis {
        RunConfig::thesis()
    } else if job.obs == ObsMode::Amount && opts.config.is_none() {
        // The amount task's preset (`deploy/amount.toml`).
        RunConfig::amount()
    } else if let Some(c) = &opts.config {
        RunConfig::load(c).with_context(|| format!("reading {}", c.display()))?
    } else {
        RunConfig::default()
    };
    if let Some(s) = &job.shapes {
        config.env.shapes = Shape::parse_list(s).map_err(anyhow::Error::msg)?;
    }
    if job.obs == ObsMode::Amount {
        // The amount task's agent steers Δω as far as the task allows (`RunConfig::validate`).
        config.agent.omega_bound = config.env.amount.delta_omega_max;
    }
    let path = dir.join("bench-config.toml");
    fs::write(&path, config.to_toml())?;
    Ok(path)
}

fn run_job(exe_dir: &Path, job: &Job, opts: &Options) -> Result<Outcome> {
    let dir = opts.out.join(job.dir_name());
    fs::create_dir_all(&dir)?;
    let config = job_config(&dir, job, opts)?;
    let log = fs::File::create(dir.join("train.log"))?;
    let t0 = Instant::now();
    let mut cmd = Command::new(exe_dir.join("supervisor"));
    cmd.args(["start", "--serial", "--json", "--algo", job.algo.name()])
        .args(["--obs", job.obs.name(), "--seed", &job.seed.to_string()])
        .arg("--run-dir")
        .arg(&dir);
    if let Some(n) = opts.episodes {
        cmd.args(["--episodes", &n.to_string()]);
    }
    cmd.arg("--config").arg(&config);
    let out = cmd
        .stderr(Stdio::from(log))
        .output()
        .context("starting supervisor start --serial")?;
    let train_s = t0.elapsed().as_secs_f64();
    let stdout = String::from_utf8_lossy(&out.stdout);
    fs::write(dir.join("train.json"), stdout.as_bytes())?;
    if !out.status.success() {
        bail!(
            "training {} failed ({}); see {}/train.log",
            dir.display(),
            out.status,
            dir.display()
        );
    }
    let train = last_json_line(&stdout)?;
    let run = pour_common::RunDir::new(&dir);
    let (best, latest) = (run.best_checkpoint(), run.latest_checkpoint());
    let has_best = best.exists();
    let ckpt = if has_best { best } else { latest.clone() };
    let t1 = Instant::now();
    let eval = evaluate(exe_dir, job, opts, &ckpt, &dir.join("eval"))?;
    let eval_s = t1.elapsed().as_secs_f64();
    let eval_latest = if opts.eval_latest && has_best {
        Some(evaluate(
            exe_dir,
            job,
            opts,
            &latest,
            &dir.join("eval-latest"),
        )?)
    } else {
        None
    };
    Ok(Outcome {
        job: job.clone(),
        train,
        eval,
        train_s,
        eval_s,
        eval_latest,
    })
}

/// `actor eval --setting testing --json` of `ckpt`: its episodes in `<stem>.jsonl`, its
/// progress in `<stem>.log`; returns the summary.
fn evaluate(exe_dir: &Path, job: &Job, opts: &Options, ckpt: &Path, stem: &Path) -> Result<Value> {
    // The evaluation's episodes run on this agent's share of the cores (`actor eval --jobs`,
    // whose summary does not depend on the number): all of them when agents run one at a time.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let eval_jobs = (cores / opts.jobs.max(1)).max(1);
    let mut eval = Command::new(exe_dir.join("actor"));
    eval.args(["eval", "--setting", "testing", "--json"]);
    if let Some(s) = &job.shapes {
        eval.args(["--shapes", s]);
    }
    let out = eval
        .args(["--episodes", &opts.eval_episodes.to_string()])
        .args(["--jobs", &eval_jobs.to_string()])
        .arg("--checkpoint")
        .arg(ckpt)
        .stderr(Stdio::from(fs::File::create(stem.with_extension("log"))?))
        .output()
        .context("starting actor eval")?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    fs::write(stem.with_extension("jsonl"), stdout.as_bytes())?;
    if !out.status.success() {
        bail!("evaluating {} failed ({})", ckpt.display(), out.status);
    }
    last_json_line(&stdout)
}

fn outcome_json(o: &Outcome) -> Value {
    serde_json::json!({
        "group": o.job.group, "algo": o.job.algo.name(), "obs": o.job.obs.name(),
        "seed": o.job.seed, "shapes": o.job.shapes, "thesis": o.job.thesis,
        "train": o.train, "eval": o.eval,
        "train_s": o.train_s, "eval_s": o.eval_s, "eval_latest": o.eval_latest,
    })
}

/// Runs `jobs` and returns what finished (failures are reported and skipped).
pub fn run(jobs: Vec<Job>, opts: &Options) -> Result<Vec<Outcome>> {
    let exe = std::env::current_exe()?;
    let exe_dir = exe.parent().context("binary has no folder")?.to_owned();
    fs::create_dir_all(&opts.out)?;
    let total = jobs.len();
    let queue = Mutex::new(jobs.into_iter().collect::<VecDeque<_>>());
    let done: Mutex<Vec<Outcome>> = Mutex::new(Vec::new());
    let start = Instant::now();
    std::thread::scope(|s| {
        for _ in 0..opts.jobs.max(1) {
            s.spawn(|| {
                loop {
                    let Some(job) = queue.lock().expect("queue").pop_front() else { return };
                    eprintln!("[{:>6.0} s] start {} seed {}", start.elapsed().as_secs_f64(), job.group, job.seed);
                    match run_job(&exe_dir, &job, opts) {
                        Ok(o) => {
                            eprintln!(
                                "[{:>6.0} s] done  {} seed {}: {} episodes in {:.0} s; testing outliers {:.2}, AS {}",
                                start.elapsed().as_secs_f64(),
                                job.group,
                                job.seed,
                                o.train["episodes"],
                                o.train_s,
                                o.eval["mean_outliers"].as_f64().unwrap_or(f64::NAN),
                                o.eval["acceptable_successes"]
                            );
                            let mut d = done.lock().expect("results");
                            d.push(o);
                            let all: Vec<Value> = d.iter().map(outcome_json).collect();
                            let _ = fs::write(
                                opts.out.join("results.json"),
                                serde_json::to_string_pretty(&all).unwrap_or_default(),
                            );
                        }
                        Err(e) => eprintln!("FAILED {} seed {}: {e:#}", job.group, job.seed),
                    }
                }
            });
        }
    });
    let done = done.into_inner().expect("results");
    eprintln!(
        "{} of {total} agents finished in {:.0} s",
        done.len(),
        start.elapsed().as_secs_f64()
    );
    Ok(done)
}

/// Reads the outcomes a (possibly cut-off) benchmark left in `<out>/results.json`.
pub fn load(out: &Path) -> Result<Vec<Outcome>> {
    let path = out.join("results.json");
    let text = fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let v: Vec<Value> =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    v.into_iter()
        .map(|o| {
            let name = |k: &str| {
                o[k].as_str()
                    .map(str::to_owned)
                    .with_context(|| format!("{k} missing"))
            };
            Ok(Outcome {
                job: Job {
                    group: name("group")?,
                    algo: name("algo")?.parse().map_err(anyhow::Error::msg)?,
                    obs: name("obs")?.parse().map_err(anyhow::Error::msg)?,
                    seed: o["seed"].as_u64().context("seed missing")?,
                    shapes: o["shapes"].as_str().map(str::to_owned),
                    thesis: o["thesis"].as_bool().unwrap_or(false),
                },
                train: o["train"].clone(),
                eval: o["eval"].clone(),
                train_s: o["train_s"].as_f64().unwrap_or(f64::NAN),
                eval_s: o["eval_s"].as_f64().unwrap_or(f64::NAN),
                eval_latest: o.get("eval_latest").filter(|v| !v.is_null()).cloned(),
            })
        })
        .collect()
}

/// The order in which the table ranks a group's seeds: by the share of the objects that did not
/// reach the box (outliers and objects kept in the cup), the mean outliers breaking ties. A cup
/// that never pours has no outliers, so ranking by outliers alone called such a seed the best
/// (a Double-DQN seed that kept all 200 piles, 2026-12-20). For agents that keep nothing the
/// order is the outliers' (the episodes are paired, so every seed has the same objects).
/// Results written before the in-box column rank by outliers alone. Amount agents rank by
/// their mean |in box − R| (the outliers breaking ties).
fn rank(a: &Outcome, b: &Outcome) -> std::cmp::Ordering {
    let key = |o: &Outcome| {
        (
            o.eval["mean_abs_error"]
                .as_f64()
                .or_else(|| o.eval["in_box_fraction"].as_f64().map(|v| 1.0 - v))
                .unwrap_or(0.0),
            o.eval["mean_outliers"].as_f64().unwrap_or(f64::NAN),
        )
    };
    let (x, y) = (key(a), key(b));
    x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1))
}

/// The thesis-style table: per group the median seed and the best seed (ranked by `rank`),
/// then one row per agent with wall time and env steps.
pub fn table(outcomes: &[Outcome]) -> String {
    let mut groups: Vec<String> = Vec::new();
    for o in outcomes {
        if !groups.contains(&o.job.group) {
            groups.push(o.job.group.clone());
        }
    }
    let f = |v: &Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let mut out = String::from(
        "| agent (testing setting, 200 episodes) | seeds | μ | σ | TS (0 outliers) | AS (< 5 %) | mean reward | in box % | kept in cup | amount: mean abs error, within ±1 % |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let amount = |v: &Value| {
        v["mean_abs_error"].as_f64().map_or("–".into(), |e| {
            format!(
                "{e:.2}, {:.1}",
                100.0 * v["within_one"].as_f64().unwrap_or(f64::NAN)
            )
        })
    };
    for g in &groups {
        let mut rows: Vec<&Outcome> = outcomes.iter().filter(|o| &o.job.group == g).collect();
        rows.sort_by(|a, b| rank(a, b));
        let median = rows[(rows.len() - 1) / 2];
        for (label, o) in [("median", median), ("best", rows[0])] {
            out += &format!(
                "| {g}, {label} seed ({}) | {} | {:.2} | {:.2} | {} | {} | {:.1} | {} | {} | {} |\n",
                o.job.seed,
                rows.len(),
                f(&o.eval, "mean_outliers"),
                f(&o.eval, "std_outliers"),
                o.eval["total_successes"],
                o.eval["acceptable_successes"],
                f(&o.eval, "mean_reward"),
                // Results written before these columns existed have neither.
                o.eval["in_box_fraction"]
                    .as_f64()
                    .map_or("–".into(), |v| format!("{:.1}", 100.0 * v)),
                o.eval["kept_in_cup"]
                    .as_u64()
                    .map_or("–".into(), |v| v.to_string()),
                amount(&o.eval),
            );
        }
    }
    // The objects in the box beside the outliers: an agent that keeps its pile in the cup has
    // few outliers and pours nothing.
    let in_box = |v: &Value| {
        v["in_box_fraction"]
            .as_f64()
            .map_or("–".into(), |b| format!("{:.1}", 100.0 * b))
    };
    out += "\n| agent | seed | training episodes | env steps | updates | stopped by | training wall s | eval wall s | testing μ | AS | in box % | `latest` μ, AS, in box % |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    for o in outcomes {
        let latest = o.eval_latest.as_ref().map_or("–".into(), |l| {
            format!(
                "{:.2}, {}, {}",
                f(l, "mean_outliers"),
                l["acceptable_successes"],
                in_box(l)
            )
        });
        out += &format!(
            "| {} | {} | {} | {} | {} | {} | {:.0} | {:.0} | {:.2} | {} | {} | {latest} |\n",
            o.job.group,
            o.job.seed,
            o.train["episodes"],
            o.train["env_steps"],
            o.train["updates"],
            // `stop_reason`: results written before the one run summary.
            o.train["ending"]
                .as_str()
                .or(o.train["stop_reason"].as_str())
                .unwrap_or("?"),
            o.train_s,
            o.eval_s,
            f(&o.eval, "mean_outliers"),
            o.eval["acceptable_successes"],
            in_box(&o.eval),
        );
    }
    out
}

/// One PNG of learning curves per group (`<out>/curves-<group>.png`, every seed's training and
/// validation outliers and reward); returns the files written.
pub fn curves(outcomes: &[Outcome], out: &Path) -> Result<Vec<PathBuf>> {
    let mut groups: Vec<&str> = Vec::new();
    for o in outcomes {
        if !groups.contains(&o.job.group.as_str()) {
            groups.push(&o.job.group);
        }
    }
    let mut written = Vec::new();
    for g in groups {
        let mut runs = Vec::new();
        for o in outcomes.iter().filter(|o| o.job.group == g) {
            let metrics = pour_common::RunDir::new(out.join(o.job.dir_name())).metrics();
            runs.push((
                format!("seed {}", o.job.seed),
                crate::plot::read_metrics(&metrics)?,
            ));
        }
        let slug: String = g
            .replace('κ', "kappa")
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() {
                    c.to_ascii_lowercase()
                } else {
                    '-'
                }
            })
            .collect();
        let mut slug = slug.trim_matches('-').to_owned();
        while slug.contains("--") {
            slug = slug.replace("--", "-");
        }
        let path = out.join(format!("curves-{slug}.png"));
        crate::plot::learning_curves(&path, g, &runs, None)?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(seed: u64, mean_outliers: f64, in_box_fraction: f64) -> Outcome {
        Outcome {
            job: Job {
                group: "G".into(),
                algo: Algo::Ddqn,
                obs: ObsMode::NonvisualKappa,
                seed,
                shapes: None,
                thesis: false,
            },
            train: serde_json::json!({}),
            eval: serde_json::json!({
                "mean_outliers": mean_outliers,
                "in_box_fraction": in_box_fraction,
            }),
            train_s: 0.0,
            eval_s: 0.0,
            eval_latest: None,
        }
    }

    #[test]
    fn more_seeds_keep_each_group_once_in_order() {
        let jobs = with_seeds(protocol(), 10);
        assert_eq!(jobs.len(), 15 * 10);
        let first: Vec<&Job> = jobs.iter().take(10).collect();
        assert!(first.iter().all(|j| j.group == "TD3 non-visual κ"));
        assert_eq!(
            first.iter().map(|j| j.seed).collect::<Vec<_>>(),
            (0..10).collect::<Vec<_>>()
        );
        let cylinders: Vec<&Job> = jobs.iter().filter(|j| j.shapes.is_some()).collect();
        assert_eq!(cylinders.len(), 20, "the shapes' groups keep their shapes");
    }

    #[test]
    fn amount_agents_rank_by_their_error_and_show_it() {
        // Seed 1 keeps its piles (no outliers, nothing in the box: its error is the request).
        let mut rows = [
            outcome(0, 0.2, 0.5),
            outcome(1, 0.0, 0.0),
            outcome(2, 0.9, 0.6),
        ];
        for (o, (e, w)) in rows.iter_mut().zip([(3.0, 0.3), (20.0, 0.0), (1.5, 0.55)]) {
            o.eval["mean_abs_error"] = e.into();
            o.eval["within_one"] = w.into();
        }
        let t = table(&rows);
        assert!(t.contains("| G, best seed (2) |"), "{t}");
        assert!(t.contains("| G, median seed (0) |"), "{t}");
        assert!(t.contains("| 1.50, 55.0 |"), "{t}");
        // The amount task's preset trains the amount groups.
        let amount = protocol()
            .into_iter()
            .find(|j| j.obs == ObsMode::Amount)
            .unwrap();
        let dir = std::env::temp_dir().join(format!("pour-bench-amount-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let opts = Options {
            out: dir.clone(),
            jobs: 1,
            eval_episodes: 1,
            episodes: None,
            config: None,
            eval_latest: false,
        };
        let path = job_config(&dir, &amount, &opts).unwrap();
        assert_eq!(RunConfig::load(&path).unwrap(), RunConfig::amount());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_latest_checkpoint_has_its_column() {
        let mut o = outcome(0, 0.2, 0.99);
        o.eval["acceptable_successes"] = 195.into();
        assert!(table(std::slice::from_ref(&o)).contains("| 0.20 | 195 | 99.0 | – |"));
        o.eval_latest = Some(serde_json::json!({
            "mean_outliers": 0.05, "acceptable_successes": 199, "in_box_fraction": 0.062
        }));
        let t = table(&[o]);
        assert!(t.contains("| 0.20 | 195 | 99.0 | 0.05, 199, 6.2 |"), "{t}");
    }

    #[test]
    fn a_seed_that_keeps_its_piles_ranks_last_not_best() {
        // Seed 4 has the fewest outliers because it never pours (nothing reaches the box).
        let rows = [
            outcome(0, 0.74, 0.982),
            outcome(1, 0.62, 0.985),
            outcome(2, 1.12, 0.972),
            outcome(3, 0.85, 0.979),
            outcome(4, 0.04, 0.0),
        ];
        let t = table(&rows);
        assert!(t.contains("| G, median seed (3) |"), "{t}");
        assert!(t.contains("| G, best seed (1) |"), "{t}");
        // Without the in-box column (old results) the outliers decide.
        let mut old = rows.clone();
        for o in &mut old {
            o.eval.as_object_mut().unwrap().remove("in_box_fraction");
        }
        let t = table(&old);
        assert!(t.contains("| G, median seed (0) |"), "{t}");
        assert!(t.contains("| G, best seed (4) |"), "{t}");
    }
}
