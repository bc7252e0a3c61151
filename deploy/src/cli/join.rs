//! `supervisor join tls/ADDR:PORT --tls DIR --actors N [--run-dir DIR]`: this host joins a run
//! started elsewhere with `supervisor start --listen tls/ADDR:PORT --tls DIR` (or over plain
//! `tcp/`, warned about). It gets the run's config and its
//! actor ids from the main host, then runs its actors and the bridge to the main host under a
//! supervisor of its own (restarts with backoff, in-order stop) until the main host stops the
//! run, or Ctrl-C here.
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use pour_deploy::bridge;
use pour_deploy::runtime::{HostMode, Joined, StartOptions};

/// What `join` is given.
#[derive(Args)]
pub struct JoinArgs {
    /// The main host's endpoint, as its `supervisor start --listen` names it.
    #[arg(value_name = "tls/ADDR:PORT")]
    endpoint: String,
    /// This host's certificate folder for a tls/ endpoint (from the same `supervisor keys`
    /// run as the main host's).
    #[arg(long, value_name = "DIR")]
    tls: Option<PathBuf>,
    /// Actor processes to run on this host.
    #[arg(long, default_value_t = 1)]
    actors: u32,
    /// This host's run directory; defaults to runs/joined-HOST-TIMESTAMP.
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// This host's name in the run (default: the hostname). A host that joins again under the
    /// same name with as many actors gets its actor ids back.
    #[arg(long)]
    name: Option<String>,
    /// Print the end-of-run summary as one JSON object.
    #[arg(long)]
    json: bool,
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_owned())
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "host".into())
}

/// Runs `join`.
pub fn run(a: &JoinArgs) -> ExitCode {
    let outcome = || -> Result<(pour_deploy::runtime::Outcome, u32)> {
        let link = bridge::Link::new(&a.endpoint, a.tls.as_deref())?;
        if link.tls.is_none() {
            eprintln!("{}", bridge::TCP_WARNING);
        }
        if a.actors == 0 {
            anyhow::bail!("--actors must be at least 1");
        }
        let name = a.name.clone().unwrap_or_else(hostname);
        eprintln!(
            "joining the run at {} as {name} with {} actors",
            a.endpoint, a.actors
        );
        let reply = bridge::join::request(&link, &name, a.actors)?;
        let config =
            pour_common::RunConfig::parse(&reply.config, std::path::Path::new("<main host>"))
                .context("the main host's config")?;
        let run_dir = a.run_dir.clone().unwrap_or_else(|| {
            let secs = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            PathBuf::from(format!("runs/joined-{}-{secs}", reply.host))
        });
        eprintln!(
            "joined as host {} with actors {}..{} of {}; run directory {}",
            reply.host,
            reply.first_id,
            reply.first_id + a.actors,
            reply.actors_total,
            run_dir.display()
        );
        let exe = std::env::current_exe().context("locating the supervisor binary")?;
        let opts = StartOptions {
            config,
            run_dir,
            actors: a.actors,
            episodes: None,
            duration: None,
            bin_dir: exe.parent().context("no folder")?.to_owned(),
            max_crashes: 5,
            progress: true,
            hosts: HostMode::Joined(Joined {
                link,
                host: reply.host,
                first_id: reply.first_id,
                actors_total: reply.actors_total,
            }),
            resumed_from: None,
        };
        Ok((pour_deploy::runtime::start(&opts)?, reply.host))
    };
    match outcome() {
        Ok((o, host)) => {
            let f = &o.figures;
            // A joined host writes no checkpoint and counts no received transitions (the
            // main host's summary does): those keys are null.
            let mut summary = o.summary(pour_common::RunMode::Joined, std::path::Path::new(""));
            summary.extra.insert("host".into(), host.into());
            let v = summary.to_json();
            if a.json {
                println!("{v}");
            } else {
                println!(
                    "host {host} left the run ({}) after {:.0} s: {} episodes, {} env steps, {} transitions published (the main host's summary reconciles them); restarts: {} actors, {} bridge",
                    o.ending.name(),
                    o.wall_s,
                    f.episodes,
                    f.env_steps,
                    f.transitions_published,
                    f.actor_restarts,
                    f.bridge_restarts
                );
            }
            ExitCode::from(o.ending.exit_code())
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
