//! `actor eval` and `actor baseline` on objects of one's own (`--amounts`, `--sides`, issue
//! 36): every episode draws from the lists given, the summary names them, and values the cup
//! cannot take are refused with what is wrong.
use std::path::Path;
use std::process::{Command, Output};

mod support;
use support::json_lines;

/// `actor baseline --policy stay --episodes 1 EXTRA…`.
fn stay(extra: &[&str]) -> Output {
    let mut args = vec!["baseline", "--policy", "stay", "--episodes", "1"];
    args.extend_from_slice(extra);
    actor(&args)
}

fn actor(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_actor"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn the_shipped_policy_pours_forty_cubes_of_22_mm_when_asked() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/td3-nonvisual-kappa");
    let out = actor(&[
        "eval",
        "--json",
        "--jobs",
        "1",
        "--episodes",
        "2",
        "--amounts",
        "40",
        "--sides",
        "0.022",
        "--checkpoint",
        model.to_str().unwrap(),
    ]);
    let lines = json_lines(&out);
    let (episodes, summary) = lines.split_at(lines.len() - 1);
    assert_eq!(episodes.len(), 2);
    for e in episodes {
        assert_eq!(e["objects"], 40);
        assert_eq!(e["side"], serde_json::json!(0.022), "{e}");
    }
    assert_eq!(summary[0]["amounts"], serde_json::json!([40]));
    // The side as given, not the f32's widening (0.02199999988079071).
    assert_eq!(summary[0]["sides"], serde_json::json!([0.022]));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("amounts [40], sides [22.0] mm"), "{stderr}");
}

#[test]
fn the_scripted_baseline_takes_them_too_and_bad_values_are_refused() {
    let out = stay(&["--amounts", "12", "--sides", "0.03", "--json"]);
    let lines = json_lines(&out);
    assert_eq!(lines.last().unwrap()["episodes"], 1);
    assert!(String::from_utf8_lossy(&out.stderr).contains("of 12 outside"));
    for (flag, value, want) in [
        ("--amounts", "0", "1 to 200"),
        ("--sides", "22", "metres"),
        ("--sides", "0.06", "a third of the cup"),
    ] {
        let out = stay(&[flag, value]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{flag} {value}: {err}");
    }
    let out = stay(&["--amounts", "200", "--sides", "0.03"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("do not fit in the cup"));
}
