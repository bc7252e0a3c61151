//! `status.json` (what the supervisor writes every second) and the commands that talk to a
//! running supervisor through its run directory: `supervisor status`, `stop` and `dump`.
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use pour_common::RunDir;

use super::cleanup::pid_alive;
use super::procs::{Figures, Proc};

/// Writes `status.json` (through a temporary file, so a reader never sees half of it): the
/// figures, the live children's pids, whether the run is `running`, its age and the
/// supervisor's pid.
pub(super) fn write_status(
    dir: &Path,
    f: &Figures,
    procs: &[Proc],
    started: Instant,
    running: bool,
) -> Result<()> {
    let mut v = f.to_json();
    let pids: BTreeMap<String, u32> = procs
        .iter()
        .filter(|p| p.child.is_some())
        .map(|p| (p.name(), p.pid))
        .collect();
    v["pids"] = serde_json::json!(pids);
    v["running"] = running.into();
    v["elapsed_s"] = started.elapsed().as_secs_f64().into();
    v["supervisor_pid"] = std::process::id().into();
    let run = RunDir::new(dir);
    // A listening run: what its bridge hub refused (TLS handshakes; each joined host's
    // messages and frames, by kind).
    if let Some(r) = fs::read_to_string(run.bridge_refusals())
        .ok()
        .and_then(|t| serde_json::from_str::<crate::bridge::admit::RefusalsFile>(&t).ok())
    {
        v["bridge_refusals"] = serde_json::to_value(r)?;
    }
    crate::bridge::write_atomic(&run.status(), &v.to_string())?;
    Ok(())
}

/// `supervisor status`: the run's figures as the supervisor last wrote them.
pub fn status(dir: &Path) -> Result<serde_json::Value> {
    let run = RunDir::new(dir);
    let path = run.status();
    let text = fs::read_to_string(&path)
        .with_context(|| format!("no status in {} (has a run started there?)", dir.display()))?;
    let mut v: serde_json::Value = serde_json::from_str(&text).context("reading status.json")?;
    let alive = fs::read_to_string(run.supervisor_pid())
        .ok()
        .and_then(|p| p.trim().parse::<u32>().ok())
        .is_some_and(pid_alive);
    v["running"] = (v["running"].as_bool().unwrap_or(false) && alive).into();
    // Who holds the run's lock now (null when nobody: the run has ended).
    v["owner_pid"] = run.owner().map(|o| o.pid).into();
    Ok(v)
}

/// `supervisor stop`: asks the run's supervisor to shut down in order and waits for it.
pub fn stop(dir: &Path, timeout: Duration) -> Result<()> {
    let run = RunDir::new(dir);
    let pid = fs::read_to_string(run.supervisor_pid())
        .ok()
        .and_then(|p| p.trim().parse::<u32>().ok())
        .with_context(|| format!("no running supervisor in {}", dir.display()))?;
    fs::write(run.stop_request(), "")?;
    let start = Instant::now();
    while pid_alive(pid) {
        if start.elapsed() > timeout {
            bail!("the supervisor (pid {pid}) has not stopped after {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Ok(())
}

/// `supervisor dump`: asks the run's replay to write its contents to `<run>/dumps/<name>` and
/// waits until the file is there.
pub fn dump(dir: &Path, timeout: Duration) -> Result<PathBuf> {
    let run = RunDir::new(dir);
    let pid = fs::read_to_string(run.supervisor_pid())
        .ok()
        .and_then(|p| p.trim().parse::<u32>().ok())
        .filter(|p| pid_alive(*p))
        .with_context(|| format!("no running supervisor in {}", dir.display()))?;
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let name = format!("requested-{secs}.mcap");
    let path = run.dump(&name);
    fs::write(run.dump_request(), &name)?;
    let start = Instant::now();
    while !path.exists() || run.dump_request().exists() {
        if start.elapsed() > timeout || !pid_alive(pid) {
            bail!(
                "the replay did not write {} within {timeout:?}",
                path.display()
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Ok(path)
}
