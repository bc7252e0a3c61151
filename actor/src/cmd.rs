//! The `actor` subcommands that drive the environment: baseline, bench, render.
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use pour_actor::baseline::{self, EpisodeResult, Summary};
use pour_actor::env::{Action, EnvConfig, PourEnv, Setting};
use pour_actor::render;
use pour_common::ObsMode;

/// A movement square other than the config's (for mapping where pouring works).
#[derive(Debug, Default)]
pub struct Square {
    /// Centre relative to the cup's start (Δy, Δz), m.
    pub offset: Option<Vec<f32>>,
    /// Half sides (y, z), m.
    pub half: Option<Vec<f32>>,
    /// Where the wrist axis pierces the cup (cup-frame y, z), m.
    pub grasp: Option<Vec<f64>>,
}

fn env_for(setting: &str) -> Result<PourEnv> {
    env_with(setting, &Square::default())
}

fn env_with(setting: &str, square: &Square) -> Result<PourEnv> {
    let setting: Setting = setting.parse().map_err(anyhow::Error::msg)?;
    let mut config = EnvConfig {
        setting,
        ..EnvConfig::default()
    };
    if let Some(o) = &square.offset {
        config.square_offset = [o[0], o[1]];
    }
    if let Some(h) = &square.half {
        if !h.iter().all(|h| *h > 0.0 && *h < 0.5) {
            bail!("--square-half must be in (0, 0.5) m on both axes, not {h:?}");
        }
        config.square_half = [h[0], h[1]];
    }
    if let Some(g) = &square.grasp {
        set_grasp(&mut config, g)?;
    }
    Ok(PourEnv::new(config)?)
}

/// `--grasp GY GZ`: where the wrist axis pierces the cup (cup frame), m.
fn set_grasp(config: &mut EnvConfig, g: &[f64]) -> Result<()> {
    if !g.iter().all(|v| v.abs() <= 0.15) {
        bail!("--grasp must lie within 0.15 m of the cup centre, not {g:?}");
    }
    let mut params = *config.arm.params();
    params.grasp = [0.0, g[0], g[1]];
    config.arm = pour_actor::env::arm::ArmConfig::new(params)
        .map_err(|e| anyhow::anyhow!("--grasp {g:?}: {e}"))?;
    Ok(())
}

fn summary_json(s: &Summary) -> serde_json::Value {
    serde_json::json!({
        "episodes": s.episodes,
        "mean_outliers": s.mean_outliers,
        "std_outliers": s.std_outliers,
        "outlier_fraction": s.outlier_fraction,
        "total_successes": s.total_successes,
        "acceptable_successes": s.acceptable_successes,
        "mean_reward": s.mean_reward,
        "in_box_fraction": s.in_box_fraction,
        "kept_in_cup": s.kept_in_cup,
    })
}

/// `actor baseline --policy stay|at|grid`.
#[allow(clippy::too_many_arguments)]
pub fn baseline(
    policy: &str,
    setting: &str,
    square: Square,
    at: Option<Vec<f32>>,
    episodes: u32,
    points: u32,
    seed: u64,
    json: bool,
) -> Result<()> {
    let mut env = env_with(setting, &square)?;
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    if (policy == "at") != at.is_some() {
        bail!("--at Y Z goes with --policy at, and only with it");
    }
    match policy {
        "stay" | "at" => {
            let mut results = Vec::new();
            for i in 0..episodes as u64 {
                let r = match &at {
                    Some(p) => baseline::pour_at(&mut env, seed + i, p[0], p[1])?,
                    None => baseline::stay(&mut env, seed + i)?,
                };
                eprintln!(
                    "episode {:>3}: {:>2} of {:>2} outside ({} in box), {} steps",
                    i + 1,
                    r.outliers,
                    r.total,
                    r.in_box,
                    r.steps
                );
                results.push(r);
            }
            let s = Summary::of(&results);
            print_summary(policy, &s);
            if json {
                println!("{}", summary_json(&s));
            }
        }
        "grid" => {
            if points < 2 {
                bail!("--points must be at least 2");
            }
            // `points` along y; z gets the same spacing over its (possibly longer) side.
            let [[y0, y1], [z0, z1]] = env.square();
            let (ny, nz) = grid_shape(points, y1 - y0, z1 - z0);
            let mut cells: Vec<(f32, f32, Option<Summary>)> = Vec::new();
            let start = Instant::now();
            for iz in (0..nz).rev() {
                for iy in 0..ny {
                    let y = y0 + (y1 - y0) * iy as f32 / (ny - 1) as f32;
                    let z = z0 + (z1 - z0) * iz as f32 / (nz - 1) as f32;
                    // Cells where the upright cup would cut into the scene are not ready
                    // positions: the arm never goes there (see `PourEnv::lowest_target`).
                    let s = if env.reachable(y, z) {
                        let results: Vec<EpisodeResult> = (0..episodes as u64)
                            .map(|i| baseline::pour_at(&mut env, seed + i, y, z))
                            .collect::<Result<_, _>>()?;
                        Some(Summary::of(&results))
                    } else {
                        None
                    };
                    eprintln!(
                        "y {y:.3} z {z:.3}: {} ({} of {} cells, {:.0} s)",
                        s.map_or("not reachable".to_string(), |s| format!(
                            "outlier fraction {:.3}",
                            s.outlier_fraction
                        )),
                        cells.len() + 1,
                        ny * nz,
                        start.elapsed().as_secs_f32()
                    );
                    cells.push((y, z, s));
                }
            }
            let measured = || cells.iter().filter_map(|c| c.2.map(|s| (c.0, c.1, s)));
            let Some(best) =
                measured().min_by(|a, b| a.2.outlier_fraction.total_cmp(&b.2.outlier_fraction))
            else {
                bail!("no grid cell is reachable");
            };
            let worst = measured().map(|c| c.2.outlier_fraction).fold(0.0, f64::max);
            println!(
                "outlier fraction over the movement plane (rows: z high to low; columns: y toward the box; -: the cup would cut into the box)"
            );
            print!("{:>8}", "z \\ y");
            for cell in &cells[..ny as usize] {
                print!("{:>8.3}", cell.0);
            }
            println!();
            for row in cells.chunks(ny as usize) {
                print!("{:>8.3}", row[0].1);
                for c in row {
                    match c.2 {
                        Some(s) => print!("{:>8.3}", s.outlier_fraction),
                        None => print!("{:>8}", "-"),
                    }
                }
                println!();
            }
            let box_y = env.scene().map_or(0.21, |s| s.box_base.y);
            let box_z = env
                .scene()
                .map_or(0.0, |s| s.box_base.z + s.config.box_height / 2.0);
            let edge = [y0, y1].iter().any(|v| (best.0 - v).abs() < 1e-4)
                || [z0, z1].iter().any(|v| (best.1 - v).abs() < 1e-4)
                || !env.reachable(best.0, best.1 - (z1 - z0) / (nz - 1) as f32);
            println!(
                "best position y {:.3} z {:.3} (box-relative {:+.3}, {:+.3}): outlier fraction {:.3}, {}; worst {:.3}",
                best.0,
                best.1,
                best.0 - box_y,
                best.1 - box_z,
                best.2.outlier_fraction,
                if edge {
                    "on the plane's edge"
                } else {
                    "inside the plane"
                },
                worst
            );
            print_summary("grid best", &best.2);
            if json {
                let mut v = summary_json(&best.2);
                v["best_y"] = (best.0 - box_y).into();
                v["best_z"] = (best.1 - box_z).into();
                v["best_on_edge"] = edge.into();
                v["worst_outlier_fraction"] = worst.into();
                v["grid"] = cells
                    .iter()
                    .map(|c| {
                        serde_json::json!({"y": c.0 - box_y, "z": c.1 - box_z, "outlier_fraction": c.2.map(|s| s.outlier_fraction)})
                    })
                    .collect();
                println!("{v}");
            }
        }
        other => bail!("unknown policy {other:?}; expected stay, at or grid"),
    }
    Ok(())
}

/// Grid points (along y, along z) for `points` along y and the same spacing along z.
fn grid_shape(points: u32, width: f32, height: f32) -> (u32, u32) {
    let nz = ((height / width) * (points - 1) as f32).round() as u32 + 1;
    (points, nz.max(2))
}

fn print_summary(name: &str, s: &Summary) {
    println!(
        "{name}: {} episodes, outliers mean {:.2} σ {:.2} ({:.1} % of objects), total successes {}, acceptable successes {}, mean reward {:.1}, {:.1} % of objects in the box, {} episodes kept ≥ 5 % in the cup",
        s.episodes,
        s.mean_outliers,
        s.std_outliers,
        100.0 * s.outlier_fraction,
        s.total_successes,
        s.acceptable_successes,
        s.mean_reward,
        100.0 * s.in_box_fraction,
        s.kept_in_cup
    );
}

/// `actor bench`: steps/s of full episodes (reset excluded) with the training setting's largest
/// pile, pouring where the arm starts.
pub fn bench(
    obs: ObsMode,
    objects: u32,
    policy: &str,
    grasp: Option<Vec<f64>>,
    json: bool,
) -> Result<()> {
    // `stay` never moves the arm: the time is the pour's. `sweep` moves every step by up to the
    // action bound on both axes (a deterministic sin/cos sweep), as an exploring agent does:
    // the time then includes the substeps that keep the fast-moving wall from passing objects.
    let sweep = match policy {
        "stay" => false,
        "sweep" => true,
        other => bail!("--policy must be stay or sweep, not {other:?}"),
    };
    let mut config = EnvConfig {
        obs,
        ..EnvConfig::default()
    };
    if let Some(g) = &grasp {
        set_grasp(&mut config, g)?;
    }
    let mut env = PourEnv::new(config)?;
    let (mut steps, mut frames, mut busy) = (0u64, 0u64, 0.0f64);
    let mut seed = 0;
    while busy < 5.0 {
        env.reset_with_amount(seed, objects)?;
        seed += 1;
        let t = Instant::now();
        loop {
            let action = if sweep {
                let k = steps as f32 * 0.7;
                Action::continuous(&[0.1 * k.sin(), 0.1 * (1.3 * k).cos()])
            } else {
                Action::default()
            };
            let s = env.step(action)?;
            steps += 1;
            frames += u64::from(s.info.frames);
            if s.terminated || s.truncated {
                break;
            }
        }
        busy += t.elapsed().as_secs_f64();
    }
    let sps = steps as f64 / busy;
    println!(
        "{obs}: {objects} objects, {sps:.1} steps/s, {:.0} frames/s (one thread; episodes of the {policy} policy; the end-of-episode settling is in the time and the frames, resets are in neither)",
        frames as f64 / busy
    );
    if json {
        println!(
            "{}",
            serde_json::json!({"mode": obs.name(), "objects": objects, "policy": policy, "steps_per_second": sps, "frames_per_second": frames as f64 / busy})
        );
    }
    Ok(())
}

/// `actor render`: a PNG strip of an episode.
pub fn render(
    seed: u64,
    at: Option<Vec<f32>>,
    setting: &str,
    every: u32,
    out: &Path,
) -> Result<()> {
    let mut env = env_for(setting)?;
    env.reset(seed)?;
    let view = render::View::default();
    let mut frames = vec![render::frame(env.scene().expect("reset"), &view)];
    let every = every.max(1);
    let mut policy = baseline::scripted(at.map(|p| [p[0], p[1]]));
    loop {
        let s = env.step(policy(&[], env.cup()))?;
        if s.info.steps % every == 0 || s.terminated || s.truncated {
            frames.push(render::frame(env.scene().expect("reset"), &view));
        }
        if s.terminated || s.truncated {
            eprintln!(
                "{} steps: {} in the box, {} in the cup, {} outliers",
                s.info.steps, s.info.counts.in_box, s.info.counts.in_cup, s.info.counts.outliers
            );
            break;
        }
    }
    let file = std::fs::File::create(out).with_context(|| format!("creating {}", out.display()))?;
    render::write_strip(&frames, std::io::BufWriter::new(file))?;
    eprintln!("wrote {} frames to {}", frames.len(), out.display());
    Ok(())
}

/// Where `actor eval` records Foxglove scenes.
pub struct Record<'a> {
    /// The MCAP file.
    pub path: Option<&'a Path>,
    /// Episodes recorded (the first ones).
    pub episodes: u32,
}

/// `actor eval`: the thesis's protocol on a checkpoint.
pub fn eval(
    checkpoint: &Path,
    setting: &str,
    shapes: Option<&str>,
    episodes: u32,
    seed: u64,
    json: bool,
    record: Record,
) -> Result<()> {
    use pour_actor::env::Shape;
    use pour_actor::eval::{evaluate_observed, thesis_table};
    use pour_actor::foxglove::{EPISODE_SPACING_S, SceneRecorder};
    let mut recorder = match record.path {
        Some(p) => Some(SceneRecorder::create(p)?),
        None => None,
    };
    let mut record_error = None;
    let step_s = f64::from(EnvConfig::default().step_seconds());
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let policy = pour_agent::checkpoint::load_policy(checkpoint)
        .with_context(|| format!("loading the checkpoint {}", checkpoint.display()))?;
    let agent = policy.config().clone();
    let setting_v: Setting = setting.parse().map_err(anyhow::Error::msg)?;
    let shapes_v = match shapes {
        Some(s) => Shape::parse_list(s).map_err(anyhow::Error::msg)?,
        None => vec![Shape::Cuboid],
    };
    let shape_names: Vec<&str> = shapes_v.iter().map(|s| s.name()).collect();
    let config = EnvConfig {
        setting: setting_v,
        shapes: shapes_v.clone(),
        obs: agent.obs,
        ..EnvConfig::default()
    };
    tch::set_num_threads(1);
    let start = Instant::now();
    let observe = |episode: usize, step: u32, env: &PourEnv| {
        if let Some(rec) = recorder.as_mut()
            && (episode as u32) < record.episodes
            && record_error.is_none()
            && let Err(e) = rec.record(
                env,
                episode as f64 * EPISODE_SPACING_S + step as f64 * step_s,
            )
        {
            record_error = Some(e);
        }
    };
    let results = evaluate_observed(
        policy,
        config,
        episodes,
        seed,
        |i, r| {
            let line = serde_json::json!({
                "episode": i, "seed": r.seed, "objects": r.total, "side": r.side, "in_box": r.in_box,
                "in_cup": r.in_cup, "outliers": r.outliers, "reward": r.reward, "steps": r.steps,
                "truncated": r.truncated, "end_dy": r.end[0], "end_dz": r.end[1],
            });
            if json {
                println!("{line}");
            }
            if (i + 1) % 20 == 0 || i + 1 == episodes as usize {
                eprintln!(
                    "eval {:>3}/{episodes}: last episode {} of {} outside, {:.1} episodes/s",
                    i + 1,
                    r.outliers,
                    r.total,
                    (i + 1) as f64 / start.elapsed().as_secs_f64()
                );
            }
        },
        observe,
    )?;
    if let Some(e) = record_error {
        return Err(e.into());
    }
    if let Some(rec) = recorder {
        let frames = rec.frames;
        let path = rec.finish()?;
        eprintln!(
            "recorded {frames} scenes of {} episode(s) to {} (open it in Foxglove's 3D panel)",
            record.episodes.min(episodes),
            path.display()
        );
    }
    let s = Summary::of(&results);
    if json {
        let mut v = summary_json(&s);
        v["algo"] = agent.algo.name().into();
        v["obs"] = agent.obs.name().into();
        v["setting"] = setting.into();
        v["shapes"] = shape_names.into();
        v["seed"] = seed.into();
        v["checkpoint"] = checkpoint.display().to_string().into();
        println!("{v}");
    } else {
        let name = format!("{} {}", agent.algo.name().to_uppercase(), agent.obs);
        print!("{}", thesis_table(setting, &[(name, s)]));
    }
    Ok(())
}
