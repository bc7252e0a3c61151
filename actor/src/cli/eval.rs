//! `actor eval`: the thesis's evaluation protocol on a checkpoint.
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use pour_actor::baseline::Summary;
use pour_actor::env::{PourEnv, Setting};
use pour_actor::worker::WorkerError;
use pour_common::Episode;
use pour_common::config::EnvConfig;

use super::{Jobs, Objects, summary_json};

/// What `eval` is given.
#[derive(Args)]
pub struct EvalArgs {
    /// The checkpoint to evaluate (safetensors + its config).
    #[arg(long)]
    checkpoint: PathBuf,
    /// training or testing (testing uses the unseen amounts and sizes).
    #[arg(long, default_value = "testing")]
    setting: String,
    /// Object shapes, comma separated: cuboid,cylinder,sphere (default: the checkpoint's, from
    /// its run.toml).
    #[arg(long)]
    shapes: Option<String>,
    /// Episodes to run.
    #[arg(long, default_value_t = 200)]
    episodes: u32,
    /// First evaluation seed (episodes use seed, seed+1, …; paired across agents). The
    /// default keeps evaluation episodes apart from training's seed-0 episodes.
    #[arg(long, default_value_t = 1_000_000)]
    seed: u64,
    /// Print each episode as a JSON line, then the summary as one JSON object on the last
    /// line.
    #[arg(long)]
    json: bool,
    /// Record the first episodes as Foxglove scenes (foxglove.SceneUpdate) in this MCAP file.
    #[arg(long, value_name = "FILE.mcap")]
    record: Option<PathBuf>,
    /// Episodes to record with --record.
    #[arg(long, default_value_t = 3)]
    record_episodes: u32,
    /// Write every step of every episode to this CSV: episode, step, t_s (simulated), theta_deg,
    /// omega (rad/s), dy, dz (m), the objects in the cup, in the box and outside, and the sum of
    /// Cam2's sections (empty for modes without Cam2): the pour's profile.
    #[arg(long, value_name = "FILE.csv")]
    trace: Option<PathBuf>,
    /// The task to evaluate: `everything` (pour the whole pile, the thesis's) or `amount`
    /// (pour each episode's request; the checkpoint must be an amount agent). Default: the
    /// checkpoint's.
    #[arg(long)]
    task: Option<String>,
    /// Ask every episode for this many objects (the amount task: "pour 12"); default: each
    /// episode's drawn request.
    #[arg(long)]
    request: Option<u32>,
    #[command(flatten)]
    objects: Objects,
    /// With --record or --trace, every episode runs on one thread (they take the steps in
    /// order): --jobs is then 1 by default, and more is refused.
    #[command(flatten)]
    jobs: Jobs,
}

/// `actor eval`: the thesis's protocol on a checkpoint.
pub fn run(a: EvalArgs) -> Result<()> {
    use pour_actor::env::Shape;
    use pour_actor::eval::{evaluate, evaluate_observed, thesis_table};
    use pour_actor::foxglove::{EPISODE_SPACING_S, SceneRecorder};
    let EvalArgs {
        checkpoint,
        setting,
        shapes,
        episodes,
        seed,
        json,
        record,
        record_episodes,
        trace,
        task,
        request,
        objects,
        jobs,
    } = a;
    let in_order = record.is_some() || trace.is_some();
    if in_order && jobs.jobs.is_some_and(|j| j.get() > 1) {
        bail!("--record and --trace run on one thread: give --jobs 1 or leave --jobs out");
    }
    // A live run's directory is its owner's: a recording written into it would mix with the
    // run's own files.
    if let Some((run, owner)) = record
        .as_deref()
        .and_then(pour_common::RunDir::live_run_holding)
    {
        bail!(
            "--record {} is inside {}, a live run owned by {owner}: record elsewhere, or after the run",
            record
                .as_deref()
                .map_or(String::new(), |p| p.display().to_string()),
            run.root().display()
        );
    }
    let mut recorder = match &record {
        Some(p) => Some(SceneRecorder::create(p)?),
        None => None,
    };
    let mut record_error: Option<anyhow::Error> = None;
    let mut tracer = match &trace {
        Some(p) => Some(Tracer::create(p)?),
        None => None,
    };
    let step_s = f64::from(EnvConfig::default().step_seconds());
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let policy = pour_agent::checkpoint::load_policy(&checkpoint)
        .with_context(|| format!("loading the checkpoint {}", checkpoint.display()))?;
    let agent = policy.config().clone();
    let setting_v: Setting = setting.parse().map_err(anyhow::Error::msg)?;
    // The checkpoint's own environment (its `run.toml`'s `[env]`: friction, cameras, the amount
    // task's constants, shapes), the setting and the shapes as the command line says; a
    // checkpoint without one gets the defaults.
    let run_toml = checkpoint.join("run.toml");
    let base = if run_toml.exists() {
        pour_common::RunConfig::load(&run_toml)
            .with_context(|| format!("reading the run config of {}", checkpoint.display()))?
            .env
    } else {
        eprintln!(
            "note: {} has no run.toml: evaluating in the default environment",
            checkpoint.display()
        );
        EnvConfig::default()
    };
    let shapes_v = match shapes.as_deref() {
        Some(s) => Shape::parse_list(s).map_err(anyhow::Error::msg)?,
        None => base.shapes.clone(),
    };
    let shape_names: Vec<&str> = shapes_v.iter().map(|s| s.name()).collect();
    let amount_agent = agent.obs == pour_common::ObsMode::Amount;
    match task.as_deref() {
        None => {}
        Some("amount") if !amount_agent => bail!(
            "--task amount needs an agent trained on the amount task (--obs amount); {} is a {} {} agent that pours everything",
            checkpoint.display(),
            agent.algo,
            agent.obs
        ),
        Some("everything") if amount_agent => bail!(
            "{} is an amount agent: it pours requests, not everything (leave --task out or give --task amount)",
            checkpoint.display()
        ),
        Some("amount" | "everything") => {}
        Some(other) => bail!("--task must be everything or amount, not {other:?}"),
    }
    if request.is_some() && !amount_agent {
        bail!(
            "--request needs an agent trained on the amount task (--obs amount); {} is a {} {} agent",
            checkpoint.display(),
            agent.algo,
            agent.obs
        );
    }
    if request == Some(0) {
        bail!("--request must be at least 1 object");
    }
    let mut config = EnvConfig {
        setting: setting_v,
        shapes: shapes_v.clone(),
        obs: agent.obs,
        ..base
    };
    let plain = EnvConfig {
        setting: setting_v,
        shapes: shapes_v.clone(),
        obs: agent.obs,
        ..EnvConfig::default()
    };
    if config != plain {
        eprintln!(
            "note: evaluating in the checkpoint's environment ({}), which differs from the default",
            run_toml.display()
        );
    }
    objects.apply(&mut config)?;
    let (amounts_v, sides_v) = (config.amounts().to_vec(), config.sides().to_vec());
    // What it evaluates, said once: the agent from the checkpoint, the objects and the scene.
    eprintln!(
        "evaluating {}'s {} {} agent on the {setting} setting: amounts {:?}, sides {:?} mm, shapes {}",
        checkpoint.display(),
        agent.algo,
        agent.obs,
        amounts_v,
        sides_v
            .iter()
            .map(|s| (s * 10_000.0).round() / 10.0)
            .collect::<Vec<_>>(),
        shape_names.join(",")
    );
    if let Some(r) = request {
        let fewest = *config
            .amounts()
            .iter()
            .min()
            .expect("amounts are non-empty");
        if r > fewest {
            bail!(
                "--request {r}: the piles hold {} objects; ask for at most {fewest}",
                config
                    .amounts()
                    .iter()
                    .map(|a| a.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        config.amount.request = r;
    }
    tch::set_num_threads(1);
    let start = Instant::now();
    let observe = |episode: usize, step: u32, env: &PourEnv| {
        if let Some(rec) = recorder.as_mut()
            && (episode as u32) < record_episodes
            && record_error.is_none()
            && let Err(e) = rec.record(
                env,
                episode as f64 * EPISODE_SPACING_S + step as f64 * step_s,
            )
        {
            record_error = Some(e.into());
        }
        if let Some(t) = tracer.as_mut()
            && record_error.is_none()
            && let Err(e) = t.step(episode, step, step as f64 * step_s, env)
        {
            record_error = Some(e);
        }
    };
    let mut progress = |i: usize, r: &Episode| {
        let line = serde_json::json!({
            "episode": i, "seed": r.seed, "objects": r.objects, "side": super::metres(r.side), "in_box": r.in_box,
            "in_cup": r.in_cup, "outliers": r.outliers, "reward": r.reward, "steps": r.steps,
            "truncated": r.truncated, "end_dy": r.end[0], "end_dz": r.end[1],
            "end_omega": r.end_omega,
        });
        let mut line = line;
        if let Some(q) = r.request {
            line["request"] = q.into();
            line["error"] = (i64::from(r.in_box) - i64::from(q)).into();
        }
        if json {
            println!("{line}");
        }
        if (i + 1).is_multiple_of(20) || i + 1 == episodes as usize {
            eprintln!(
                "eval {:>3}/{episodes}: last episode {} of {} outside, {:.1} episodes/s",
                i + 1,
                r.outliers,
                r.objects,
                (i + 1) as f64 / start.elapsed().as_secs_f64()
            );
        }
    };
    let results = if in_order {
        evaluate_observed(policy, config, episodes, seed, &mut progress, observe)?
    } else {
        // Each worker loads its own copy of the checkpoint.
        drop(policy);
        let load = || Ok::<_, WorkerError>(pour_agent::checkpoint::load_policy(&checkpoint)?);
        evaluate(load, config, episodes, seed, jobs.get(), &mut progress)?
    };
    if let Some(e) = record_error {
        return Err(e);
    }
    if let Some(t) = tracer {
        let (path, rows) = t.finish()?;
        eprintln!("traced {rows} steps to {}", path.display());
    }
    if let Some(rec) = recorder {
        let frames = rec.frames;
        let path = rec.finish()?;
        eprintln!(
            "recorded {frames} scenes of {} episode(s) to {} (open it in Foxglove's 3D panel)",
            record_episodes.min(episodes),
            path.display()
        );
    }
    let s = Summary::of(&results);
    if json {
        let mut v = summary_json(&s);
        v["algo"] = agent.algo.name().into();
        v["obs"] = agent.obs.name().into();
        v["setting"] = setting.as_str().into();
        v["shapes"] = shape_names.into();
        v["seed"] = seed.into();
        v["task"] = if amount_agent { "amount" } else { "everything" }.into();
        v["amounts"] = amounts_v.into();
        v["sides"] = sides_v
            .iter()
            .map(|s| super::metres(*s))
            .collect::<Vec<_>>()
            .into();
        v["request"] = request.into();
        v["checkpoint"] = checkpoint.display().to_string().into();
        println!("{v}");
    } else {
        let name = format!("{} {}", agent.algo.name().to_uppercase(), agent.obs);
        print!("{}", thesis_table(&setting, &[(name, s)]));
        if let Some(a) = s.amount {
            println!(
                "requested amount: mean |error| {:.2} objects ({:.1} % of the request), exact {:.1} %, within ±1 {:.1} %, mean error {:+.2}",
                a.mean_abs_error,
                100.0 * a.mean_relative_error,
                100.0 * a.exact,
                100.0 * a.within_one,
                a.mean_signed_error
            );
        }
    }
    Ok(())
}

/// `--trace`: every step of the evaluation as one CSV row.
struct Tracer {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    rows: u64,
}

impl Tracer {
    fn create(path: &std::path::Path) -> Result<Tracer> {
        use std::io::Write;
        let file =
            std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut out = std::io::BufWriter::new(file);
        writeln!(
            out,
            "episode,step,t_s,theta_deg,omega,dy,dz,in_cup,in_box,outliers,cam2_sum"
        )?;
        Ok(Tracer {
            path: path.to_owned(),
            out,
            rows: 0,
        })
    }

    /// The row of `env` after step `step` of `episode` (step 0: after the reset).
    fn step(&mut self, episode: usize, step: u32, t: f64, env: &PourEnv) -> Result<()> {
        use pour_common::ObsField;
        use std::io::Write;
        let Some(scene) = env.scene() else {
            return Ok(());
        };
        let layout = env.config().obs.layout();
        let obs = env.observe();
        let field = |f: ObsField| layout.offset(f).map(|i| obs[i]);
        let n = scene.count();
        let cam2 = layout.offset(ObsField::Cam2).map_or(String::new(), |i| {
            let sum: f32 = obs[i..i + ObsField::Cam2.dim()].iter().sum();
            format!("{sum:.4}")
        });
        let value = |v: Option<f32>| v.map_or(String::new(), |v| format!("{v:.5}"));
        writeln!(
            self.out,
            "{episode},{step},{t:.4},{},{},{},{},{},{},{},{cam2}",
            value(field(ObsField::Theta).map(f32::to_degrees)),
            value(field(ObsField::Omega)),
            value(field(ObsField::Dy)),
            value(field(ObsField::Dz)),
            n.in_cup,
            n.in_box,
            n.outliers,
        )
        .with_context(|| format!("writing {}", self.path.display()))?;
        self.rows += 1;
        Ok(())
    }

    fn finish(mut self) -> Result<(PathBuf, u64)> {
        use std::io::Write;
        self.out
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))?;
        Ok((self.path, self.rows))
    }
}
