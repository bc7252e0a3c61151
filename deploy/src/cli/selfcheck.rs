//! `supervisor selfcheck`: checks libtorch, rapier3d, MCAP and iceoryx2 on this machine.
use std::path::Path;
use std::process::{Child, Command as Process, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use pour_common::cli::verdict;
use pour_common::iox::{self, RunPrefix};

/// What `selfcheck` is given.
#[derive(Args)]
pub struct SelfcheckArgs {
    /// Internal: act as the publishing process of the iceoryx2 check, in this run prefix.
    #[arg(long, hide = true)]
    iox_publisher: Option<String>,
}

/// Records the iceoryx2 check streams: far more than the subscriber buffer, so the publisher
/// runs into backpressure many times.
const IOX_RECORDS: u64 = 100_000;
/// How long any one check may take before the watchdog kills it.
const CHECK_TIMEOUT: Duration = Duration::from_secs(120);

/// `supervisor selfcheck`; with `--iox-publisher`, the publishing process of the iceoryx2 check.
pub fn run(a: SelfcheckArgs) -> Result<bool> {
    match a.iox_publisher {
        Some(prefix) => iox_publisher(&prefix),
        None => selfcheck(),
    }
}

/// Runs every check, printing one line each; true when all pass.
fn selfcheck() -> Result<bool> {
    let exe = std::env::current_exe().context("locating the supervisor binary")?;
    let bin_dir = exe
        .parent()
        .context("the supervisor binary has no folder")?;
    let mut all_ok = true;
    for name in ["learner", "actor", "replay"] {
        let ok = run_binary_check(bin_dir, name)?;
        all_ok &= ok;
    }
    let ok = iox_check(&exe)?;
    all_ok &= ok;
    println!(
        "selfcheck: {}",
        if all_ok {
            "all checks passed"
        } else {
            "SOME CHECKS FAILED"
        }
    );
    Ok(all_ok)
}

/// Runs `<bin_dir>/<name> selfcheck` under the watchdog and passes its report through.
fn run_binary_check(bin_dir: &Path, name: &str) -> Result<bool> {
    let path = bin_dir.join(name);
    if !path.exists() {
        bail!(
            "{} not found: the supervisor runs its sibling binaries; build them all with `cargo build --release`",
            path.display()
        );
    }
    let child = Process::new(&path)
        .arg("selfcheck")
        .stdin(Stdio::null())
        .spawn()
        .with_context(|| format!("starting {}", path.display()))?;
    let ok = wait_with_watchdog(child, CHECK_TIMEOUT, name)?;
    if !ok {
        println!("{name}: selfcheck FAILED");
    }
    Ok(ok)
}

/// Waits for a child, killing it after `timeout`; true when it exited successfully.
fn wait_with_watchdog(mut child: Child, timeout: Duration, what: &str) -> Result<bool> {
    let start = Instant::now();
    loop {
        if let Some(status) = child
            .try_wait()
            .with_context(|| format!("waiting for {what}"))?
        {
            return Ok(status.success());
        }
        if start.elapsed() > timeout {
            child.kill().ok();
            child.wait().ok();
            println!("{what}: killed after {timeout:?} without finishing");
            return Ok(false);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The iceoryx2 check: this process subscribes, a second supervisor process publishes.
fn iox_check(exe: &Path) -> Result<bool> {
    let prefix = RunPrefix::unique("selfcheck");
    let node = iox::node(&prefix, "selfcheck-subscriber")?;
    let service = iox::probe_service(&node, "selfcheck")?;
    let receiver = service.receiver()?;
    let child = Process::new(exe)
        .args(["selfcheck", "--iox-publisher", prefix.as_str()])
        .stdin(Stdio::null())
        .spawn()
        .context("starting the publishing process")?;
    let child_pid = child.id();
    let start = Instant::now();
    let received = receiver.receive(IOX_RECORDS, CHECK_TIMEOUT);
    let elapsed = start.elapsed();
    if received.is_ok() {
        receiver.acknowledge()?;
    }
    let child_ok = wait_with_watchdog(child, Duration::from_secs(30), "iceoryx2 publisher")?;
    drop((receiver, service, node));
    prefix.remove_leftovers().ok();
    let report = received?;
    let ok = child_ok
        && report.received == IOX_RECORDS
        && report.intact == IOX_RECORDS
        && report.in_order == IOX_RECORDS
        && report.senders == [child_pid];
    println!(
        "iceoryx2: {} of {} records from process {} arrived intact and in order through a {}-record buffer ({:.0} records/s): {}",
        report.intact.min(report.in_order),
        IOX_RECORDS,
        child_pid,
        iox::qos::PROBE.subscriber_buffer,
        report.received as f64 / elapsed.as_secs_f64(),
        verdict(ok)
    );
    Ok(ok)
}

/// The publishing side of [`iox_check`], run in a second process.
fn iox_publisher(prefix: &str) -> Result<bool> {
    let prefix = RunPrefix::new(prefix)?;
    let node = iox::node(&prefix, "selfcheck-publisher")?;
    let service = iox::probe_service(&node, "selfcheck")?;
    let sender = service.sender()?;
    sender.send_sequence(IOX_RECORDS)?;
    sender.wait_for_ack(CHECK_TIMEOUT)?;
    Ok(true)
}
