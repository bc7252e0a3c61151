//! `actor baseline`: scripted policies, and the map of where pouring works (`grid`).
use std::time::Instant;

use anyhow::{Result, bail};
use clap::Args;
use pour_actor::baseline::{self, Pour, Summary};

use super::{Jobs, Objects, Square, config_with, env_with, summary_json};

/// What `baseline` is given.
#[derive(Args)]
pub struct BaselineArgs {
    /// `stay` (pour where the arm starts), `at` (pour from the ready position `--at`),
    /// `grid` (map the square) or `amount` (the amount task's scripted baseline: pour from
    /// `--at`, turn back once the box holds R − lead).
    #[arg(long)]
    policy: String,
    /// `amount`'s lead per training object size (25, 19, 16 mm), objects, comma separated: the
    /// count at which the cup turns back is R − lead (a testing pile takes the nearest
    /// training size's); one number for every size.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    lead: Vec<u32>,
    /// `amount`: ask every episode for this many objects (default: each episode's draw).
    #[arg(long)]
    request: Option<u32>,
    /// `amount`: the fixed ω it tilts at once past `--slow-from`, rad/s (negative: toward the
    /// box); before, the initial ω (−0.4).
    #[arg(long, default_value_t = -0.4, allow_hyphen_values = true)]
    omega: f32,
    /// `amount`: the objects' friction (default: the amount task's preset, 0.3; ice: 0.06).
    #[arg(long)]
    object_friction: Option<f32>,
    /// `amount`: what it counts toward R − lead: `poured` (everything that has left the cup:
    /// the cup's load sensor) or `box` (the box's load sensor alone).
    #[arg(long, default_value = "poured")]
    count: String,
    /// `amount`: the tilt, degrees, from which it turns at `--omega`.
    #[arg(long, default_value_t = 0.0)]
    slow_from: f32,
    /// The ready position for `--policy at`: cup centre (y, z), world, m.
    #[arg(long, num_args = 2, value_names = ["Y", "Z"], allow_hyphen_values = true)]
    at: Option<Vec<f32>>,
    /// training or testing.
    #[arg(long, default_value = "training")]
    setting: String,
    /// Episodes (per grid position for `grid`).
    #[arg(long, default_value_t = 10)]
    episodes: u32,
    /// Grid points per axis for `grid`.
    #[arg(long, default_value_t = 5)]
    points: u32,
    #[command(flatten)]
    square: Square,
    #[command(flatten)]
    objects: Objects,
    /// First episode seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print one JSON object on the last line.
    #[arg(long)]
    json: bool,
    /// `grid` runs its cells' episodes on these threads too.
    #[command(flatten)]
    jobs: Jobs,
}

/// `actor baseline --policy stay|at|grid`.
pub fn run(a: BaselineArgs) -> Result<()> {
    let BaselineArgs {
        policy,
        at,
        setting,
        episodes,
        points,
        square,
        objects,
        seed,
        json,
        jobs,
        lead,
        request,
        omega,
        slow_from,
        object_friction,
        count,
    } = a;
    let env = env_with(&setting, &square, &objects)?;
    let make_env = || env_with(&setting, &square, &objects);
    if episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    if (policy == "at" || policy == "amount") != at.is_some() {
        bail!("--at Y Z goes with --policy at or amount, and only with them");
    }
    if policy != "amount" && (request.is_some() || lead != [0]) {
        bail!("--lead and --request go with --policy amount");
    }
    match policy.as_str() {
        "amount" => {
            let at = at.map(|p| [p[0], p[1]]).expect("checked above");
            let sides = pour_common::config::TRAINING_SIDES;
            let leads = match lead.len() {
                1 => sides.iter().map(|&s| (s, lead[0])).collect(),
                n if n == sides.len() => sides.iter().copied().zip(lead.iter().copied()).collect(),
                n => bail!(
                    "--lead takes one number or {} (one per training size: 25, 19, 16 mm), not {n}",
                    sides.len()
                ),
            };
            let leads = baseline::AmountLeads(leads);
            let mut config = config_with(&setting, &square, &objects)?;
            // The amount task's preset environment (`deploy/amount.toml`) on this setting.
            let preset = pour_common::RunConfig::amount().env;
            config.obs = pour_common::ObsMode::Amount;
            config.amount = preset.amount;
            config.scene.object_friction = object_friction.unwrap_or(preset.scene.object_friction);
            if !(config.scene.object_friction >= 0.0 && config.scene.object_friction.is_finite()) {
                bail!("--object-friction must be a finite number ≥ 0");
            }
            if request == Some(0) {
                bail!("--request must be at least 1 object");
            }
            config.amount.request = request.unwrap_or(0);
            let seeds: Vec<u64> = (0..episodes as u64).map(|i| seed + i).collect();
            let make_env = || -> Result<pour_actor::env::PourEnv> {
                Ok(pour_actor::env::PourEnv::new(config.clone())?)
            };
            if !(omega < 0.0 && omega >= -pour_common::config::EnvConfig::default().speed_limit) {
                bail!("--omega must lie in [-3.14, 0) rad/s, not {omega}");
            }
            let poured = match count.as_str() {
                "poured" => true,
                "box" => false,
                other => bail!("--count must be poured or box, not {other:?}"),
            };
            let script = baseline::AmountScript {
                at,
                omega,
                slow_from: slow_from.to_radians(),
                poured,
                leads,
            };
            let results =
                baseline::run_amount_pours(&seeds, &script, jobs.get(), make_env, |i, r| {
                    eprintln!(
                        "episode {:>3}: asked {:>2}, {:>2} in the box, {:>2} outside, {} steps",
                        i + 1,
                        r.request.unwrap_or(0),
                        r.in_box,
                        r.outliers,
                        r.steps
                    );
                })?;
            let s = Summary::of(&results);
            print_summary(&policy, &s);
            if let Some(a) = s.amount {
                println!(
                    "requested amount: mean |error| {:.2}, exact {:.1} %, within ±1 {:.1} %, mean error {:+.2}",
                    a.mean_abs_error,
                    100.0 * a.exact,
                    100.0 * a.within_one,
                    a.mean_signed_error
                );
            }
            if json {
                for r in &results {
                    println!(
                        "{}",
                        serde_json::json!({"seed": r.seed, "objects": r.objects, "side": super::metres(r.side),
                            "request": r.request, "in_box": r.in_box, "outliers": r.outliers,
                            "in_cup": r.in_cup, "steps": r.steps})
                    );
                }
                println!("{}", summary_json(&s));
            }
        }
        "stay" | "at" => {
            let at = at.map(|p| [p[0], p[1]]);
            let pours: Vec<Pour> = (0..episodes as u64)
                .map(|i| Pour { seed: seed + i, at })
                .collect();
            let results = baseline::run_pours(&pours, jobs.get(), make_env, |i, r| {
                eprintln!(
                    "episode {:>3}: {:>2} of {:>2} outside ({} in box), {} steps",
                    i + 1,
                    r.outliers,
                    r.objects,
                    r.in_box,
                    r.steps
                );
            })?;
            let s = Summary::of(&results);
            print_summary(&policy, &s);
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
            // The cells in grid order, with whether the cup can pour there.
            let mut plane: Vec<(f32, f32, bool)> = Vec::new();
            for iz in (0..nz).rev() {
                for iy in 0..ny {
                    let y = y0 + (y1 - y0) * iy as f32 / (ny - 1) as f32;
                    let z = z0 + (z1 - z0) * iz as f32 / (nz - 1) as f32;
                    // Cells where the upright cup would cut into the scene are not ready
                    // positions: the arm never goes there (see `PourEnv::lowest_target`).
                    plane.push((y, z, env.reachable(y, z)));
                }
            }
            // Every reachable cell's episodes, cell after cell, as one list.
            let pours: Vec<Pour> = plane
                .iter()
                .filter(|c| c.2)
                .flat_map(|&(y, z, _)| {
                    (0..episodes as u64).map(move |i| Pour {
                        seed: seed + i,
                        at: Some([y, z]),
                    })
                })
                .collect();
            let mut cells: Vec<(f32, f32, Option<Summary>)> = Vec::new();
            let start = Instant::now();
            // Records the next cell, measured as `s` (if given), and the unreachable cells
            // after it, each with a progress line, in grid order.
            let mut advance = |s: Option<Summary>| {
                let mut next = s;
                while let Some(&(y, z, reachable)) = plane.get(cells.len()) {
                    if reachable && next.is_none() {
                        break;
                    }
                    let s = next.take();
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
            };
            advance(None);
            let mut cell_results = Vec::new();
            baseline::run_pours(&pours, jobs.get(), make_env, |_, r| {
                cell_results.push(*r);
                if cell_results.len() == episodes as usize {
                    advance(Some(Summary::of(&cell_results)));
                    cell_results.clear();
                }
            })?;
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
            // As the scene of any episode puts the box (this env has run none).
            let box_y = env.box_base().y;
            let box_z = env.box_base().z + env.config().scene.box_height / 2.0;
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
