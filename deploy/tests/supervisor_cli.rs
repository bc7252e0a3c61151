//! Invariant: the supervisor's command line answers `--help` and `--version`, refuses bad values
//! with a message naming the choices, and `status` / `stop` without a run say so clearly.
use std::process::Command;

fn supervisor(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_supervisor"))
        .args(args)
        .output()
        .expect("run supervisor");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn help_and_version_answer() {
    let (code, out, _) = supervisor(&["--help"]);
    assert_eq!(code, 0);
    for sub in ["start", "status", "stop", "selfcheck"] {
        assert!(out.contains(sub), "--help lacks {sub}: {out}");
    }
    let (code, out, _) = supervisor(&["--version"]);
    assert_eq!(code, 0);
    assert_eq!(
        out.trim(),
        format!("supervisor {}", env!("CARGO_PKG_VERSION"))
    );
    let (code, out, _) = supervisor(&["start", "--help"]);
    assert_eq!(code, 0);
    assert!(
        out.contains("--actors") && out.contains("--serial"),
        "{out}"
    );
}

#[test]
fn bad_values_are_refused_with_the_choices() {
    let (code, _, err) = supervisor(&["start", "--obs", "cam3"]);
    assert_eq!(code, 2);
    assert!(err.contains("cam3") && err.contains("cam1-cam2"), "{err}");
}

#[test]
fn status_and_stop_need_a_run() {
    for cmd in ["status", "stop"] {
        let (code, _, err) = supervisor(&[cmd]);
        assert_ne!(code, 0, "{cmd}");
        assert!(err.contains("--run-dir is required"), "{cmd}: {err}");
        let dir = tempfile::tempdir().unwrap();
        let (code, _, err) = supervisor(&[cmd, "--run-dir", dir.path().to_str().unwrap()]);
        assert_ne!(code, 0, "{cmd}");
        assert!(
            err.contains(dir.path().to_str().unwrap()) && !err.contains("panicked"),
            "{cmd}: {err}"
        );
    }
}
