//! Helpers the multi-process tests share: the binaries, a small run config, starting a
//! supervisor in its own process group and waiting for it under a watchdog.
#![allow(dead_code)]
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A binary of the workspace (they are all built beside the supervisor).
pub fn bin(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_BIN_EXE_supervisor"))
        .parent()
        .unwrap()
        .to_owned();
    for b in ["actor", "learner", "replay", "supervisor"] {
        let p = dir.join(b);
        assert!(
            p.exists(),
            "{} is missing: `cargo test --workspace` builds it",
            p.display()
        );
    }
    dir.join(name)
}

/// The default config with small networks and buffers (the same code paths) and zstd chunks of
/// `chunk_bytes`, written into `dir`.
pub fn small_config(dir: &Path, chunk_bytes: u64) -> PathBuf {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("pour.toml"))
        .unwrap()
        .replace("hidden = [400, 300]", "hidden = [64, 48]")
        .replace("batch_size = 64 ", "batch_size = 16 ")
        .replace("learning_starts = 64", "learning_starts = 16")
        .replace("capacity = 1000000", "capacity = 20000")
        .replace(
            "chunk_bytes = 1048576",
            &format!("chunk_bytes = {chunk_bytes}"),
        );
    let path = dir.join("small.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Waits for a child under a watchdog; kills its process group on timeout.
pub fn finish(child: Child, limit: Duration) -> Output {
    let pid = child.id() as i32;
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(child.wait_with_output());
    });
    match rx.recv_timeout(limit) {
        Ok(out) => out.unwrap(),
        Err(_) => {
            // SAFETY: signalling the process group we created.
            unsafe { libc::kill(-pid, libc::SIGKILL) };
            panic!("watchdog: the supervisor was still running after {limit:?}; killed its group");
        }
    }
}

/// `supervisor start --json ARGS…` in its own process group, output piped.
fn supervisor_start(args: impl FnOnce(&mut Command) -> &mut Command) -> Child {
    let mut cmd = Command::new(bin("supervisor"));
    cmd.args(["start", "--json"]);
    args(&mut cmd)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .process_group(0)
        .spawn()
        .unwrap()
}

/// `supervisor start --json --config CONFIG --run-dir RUN_DIR ARGS…` in its own process group.
pub fn start(run_dir: &Path, config: &Path, args: &[&str]) -> Child {
    supervisor_start(|c| {
        c.arg("--config")
            .arg(config)
            .arg("--run-dir")
            .arg(run_dir)
            .args(args)
    })
}

/// `supervisor start --json --resume RUN_DIR ARGS` (the run's own config), output piped.
pub fn resume(run_dir: &Path, args: &[&str]) -> Child {
    supervisor_start(|c| c.arg("--resume").arg(run_dir).args(args))
}

/// A TCP port free on loopback now (for a `--listen` endpoint).
pub fn free_port() -> u16 {
    // Free for TCP and for UDP (quic/ endpoints listen on UDP): the kernel picks a TCP port,
    // kept only if no UDP socket has it either.
    loop {
        let tcp = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = tcp.local_addr().unwrap().port();
        if std::net::UdpSocket::bind(("127.0.0.1", port)).is_ok() {
            return port;
        }
    }
}

/// Runs `supervisor start` to its end (watchdog 600 s) and asserts it succeeded, showing its
/// stderr if not.
pub fn start_ok(run_dir: &Path, config: &Path, args: &[&str]) -> Output {
    let out = finish(start(run_dir, config, args), Duration::from_secs(600));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The JSON object on the last line of a command's stdout.
pub fn summary(out: &Output) -> serde_json::Value {
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let line = stdout
        .lines()
        .last()
        .unwrap_or_else(|| panic!("no summary; stderr: {stderr}"));
    serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}; stderr: {stderr}"))
}

/// The run's `status.json` (what `supervisor status --json` shows), if there is one yet.
pub fn status(run_dir: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(run_dir.join("status.json")).ok()?;
    serde_json::from_str(&text).ok()
}

/// The last lines of each process log of a run, for a failure message.
pub fn log_tails(run_dir: &Path) -> String {
    let mut out = String::new();
    for entry in std::fs::read_dir(run_dir.join("logs"))
        .into_iter()
        .flatten()
        .flatten()
    {
        let text = std::fs::read_to_string(entry.path()).unwrap_or_default();
        let lines: Vec<&str> = text.lines().collect();
        let tail = lines[lines.len().saturating_sub(20)..].join("\n");
        out += &format!("\n--- {}\n{tail}", entry.path().display());
    }
    out
}

/// Polls the run's status until `pred` holds (watchdog: `limit`).
pub fn wait_status(
    run_dir: &Path,
    limit: Duration,
    what: &str,
    pred: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let start = Instant::now();
    loop {
        if let Some(s) = status(run_dir)
            && pred(&s)
        {
            return s;
        }
        assert!(
            start.elapsed() < limit,
            "watchdog: {what} not seen within {limit:?}: {:?}{}",
            status(run_dir),
            log_tails(run_dir)
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// `supervisor stop --run-dir RUN_DIR`, asserted to succeed.
pub fn stop(run_dir: &Path) {
    let out = Command::new(bin("supervisor"))
        .args(["stop", "--run-dir"])
        .arg(run_dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
