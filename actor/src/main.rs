//! `actor`: steps pouring environments, evaluates checkpoints, runs scripted baselines.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use pour_common::ObsMode;
use pour_common::cli::{exit_status, verdict};

/// Steps rapier3d pouring environments (UR5 arm, cup, objects, cameras) and publishes
/// transitions; evaluates checkpoints with the thesis's protocol; runs scripted baselines.
#[derive(Parser)]
#[command(name = "actor", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run as an actor process of a distributed run (started by the supervisor).
    Run {
        /// The run directory (config, logs, checkpoints).
        #[arg(long)]
        run_dir: PathBuf,
        /// This actor's id within the run (its seed is the run seed + id).
        #[arg(long)]
        id: u32,
        /// The run's iceoryx2 prefix (the supervisor's).
        #[arg(long)]
        prefix: String,
    },
    /// Evaluate a checkpoint: 200 episodes, outliers μ and σ, total and acceptable successes.
    Eval {
        /// The checkpoint to evaluate (safetensors + its config).
        #[arg(long)]
        checkpoint: PathBuf,
        /// training or testing (testing uses the unseen amounts and sizes).
        #[arg(long, default_value = "testing")]
        setting: String,
        /// Object shapes, comma separated: cuboid,cylinder,sphere.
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
    },
    /// Run a scripted policy: `stay` pours where the arm starts, `grid` searches pour positions.
    Baseline {
        /// `stay` (pour where the arm starts), `at` (pour from the ready position `--at`) or
        /// `grid` (map the square).
        #[arg(long)]
        policy: String,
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
        /// Centre of the movement rectangle relative to the cup's start (Δy, Δz), m; default the
        /// config's.
        #[arg(long, num_args = 2, value_names = ["DY", "DZ"], allow_hyphen_values = true)]
        square_offset: Option<Vec<f32>>,
        /// Half sides of the movement rectangle (y, z), m; default the config's.
        #[arg(long, num_args = 2, value_names = ["HY", "HZ"])]
        square_half: Option<Vec<f32>>,
        /// Where the wrist axis pierces the cup (cup frame: y toward the box, z along the cup
        /// axis from its centre), m; default the config's grasp.
        #[arg(long, num_args = 2, value_names = ["GY", "GZ"], allow_hyphen_values = true)]
        grasp: Option<Vec<f64>>,
        /// First episode seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print one JSON object on the last line.
        #[arg(long)]
        json: bool,
    },
    /// Draw an episode as a PNG strip of side views (one frame every few steps).
    Render {
        /// Episode seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Pour from this ready position (y, z in m, world) instead of where the arm starts.
        #[arg(long, num_args = 2, value_names = ["Y", "Z"], allow_hyphen_values = true)]
        at: Option<Vec<f32>>,
        /// training or testing.
        #[arg(long, default_value = "training")]
        setting: String,
        /// Steps between frames.
        #[arg(long, default_value_t = 4)]
        every: u32,
        /// Output PNG.
        #[arg(long, default_value = "episode.png")]
        out: PathBuf,
    },
    /// Measure environment steps per second.
    Bench {
        /// Observation mode: nonvisual, nonvisual-kappa, cam1, cam2, cam1-cam2, structural.
        #[arg(long, default_value_t = ObsMode::NonvisualKappa)]
        obs: ObsMode,
        /// Objects in the cup.
        #[arg(long, default_value_t = 40)]
        objects: u32,
        /// `stay` (the arm never moves) or `sweep` (it moves every step by up to the action
        /// bound, as an exploring agent does).
        #[arg(long, default_value = "stay")]
        policy: String,
        /// Where the wrist axis pierces the cup (cup frame: y toward the box, z along the cup
        /// axis from its centre), m; default the config's grasp.
        #[arg(long, num_args = 2, value_names = ["GY", "GZ"], allow_hyphen_values = true)]
        grasp: Option<Vec<f64>>,
        /// Print one JSON object on the last line.
        #[arg(long)]
        json: bool,
    },
    /// Check that the physics engine works here: drop an ice cube on a floor.
    Selfcheck,
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Run {
            run_dir,
            id,
            prefix,
        } => run(&run_dir, id, &prefix),
        Command::Eval {
            checkpoint,
            setting,
            shapes,
            episodes,
            seed,
            json,
            record,
            record_episodes,
        } => report(cmd::eval(
            &checkpoint,
            &setting,
            shapes.as_deref(),
            episodes,
            seed,
            json,
            cmd::Record {
                path: record.as_deref(),
                episodes: record_episodes,
            },
        )),
        Command::Baseline {
            policy,
            at,
            setting,
            episodes,
            points,
            square_offset,
            square_half,
            grasp,
            seed,
            json,
        } => report(cmd::baseline(
            &policy,
            &setting,
            cmd::Square {
                offset: square_offset,
                half: square_half,
                grasp,
            },
            at,
            episodes,
            points,
            seed,
            json,
        )),
        Command::Bench {
            obs,
            objects,
            policy,
            grasp,
            json,
        } => report(cmd::bench(obs, objects, &policy, grasp, json)),
        Command::Render {
            seed,
            at,
            setting,
            every,
            out,
        } => report(cmd::render(seed, at, &setting, every, &out)),
        Command::Selfcheck => selfcheck(),
    }
}

mod cmd;

fn report(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(run_dir: &std::path::Path, id: u32, prefix: &str) -> ExitCode {
    let result = pour_common::iox::RunPrefix::new(prefix)
        .map_err(|e| e.to_string())
        .and_then(|p| pour_actor::process::serve(run_dir, id, &p).map_err(|e| e.to_string()));
    match result {
        Ok(c) => {
            eprintln!(
                "actor {id}: stopped after {} episodes, {} steps; {} transitions published, {} taken by the replay; policy version {}",
                c.episodes, c.steps, c.published, c.acknowledged, c.policy_version
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("actor {id}: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn selfcheck() -> ExitCode {
    use pour_actor::selfcheck::{CUBE_SIDE, drop_cube};
    let r = drop_cube(3.0);
    let ok = (r.rest_z - CUBE_SIDE / 2.0).abs() < 0.001 && r.rest_speed < 1e-2;
    println!(
        "rapier3d: 25 mm ice cube dropped 30 cm rests at z = {:.4} m (expected {:.4}), speed {:.1e} m/s: {}",
        r.rest_z,
        CUBE_SIDE / 2.0,
        r.rest_speed,
        verdict(ok)
    );
    exit_status(ok)
}
