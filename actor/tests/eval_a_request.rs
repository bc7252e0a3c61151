//! `actor eval` on the amount task (issue 35), with the shipped `models/td3-amount`: `--request
//! 12` asks every episode for 12 objects and the summary reports the error; the per-episode
//! lines carry R and the error; a request no pile can give, `--task amount` on an agent that
//! pours everything and `--request` on one are refused with what to do.
use std::path::Path;
use std::process::{Command, Output};

mod support;
use support::{json_lines, model};

fn eval(checkpoint: &Path, extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_actor"))
        .args(["eval", "--json", "--jobs", "1", "--checkpoint"])
        .arg(checkpoint)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn a_request_of_12_is_asked_of_every_episode_and_its_error_reported() {
    let out = eval(
        &model("td3-amount"),
        &["--request", "12", "--episodes", "3", "--setting", "testing"],
    );
    let all = json_lines(&out);
    let (episodes, summary) = all.split_at(all.len() - 1);
    assert_eq!(episodes.len(), 3);
    let mut error = 0.0;
    for e in episodes {
        assert_eq!(e["request"], 12);
        let in_box = e["in_box"].as_i64().unwrap();
        assert_eq!(e["error"].as_i64().unwrap(), in_box - 12);
        error += (in_box - 12).abs() as f64 / 3.0;
    }
    let s = &summary[0];
    assert_eq!(s["task"], "amount");
    assert_eq!(s["request"], 12);
    assert!(
        (s["mean_abs_error"].as_f64().unwrap() - error).abs() < 1e-9,
        "{s}"
    );
    for k in [
        "exact",
        "within_one",
        "mean_relative_error",
        "mean_outliers",
    ] {
        assert!(s[k].is_number(), "{k} in {s}");
    }
    // The model's run config (friction 0.3) differs from the default environment: said so.
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("checkpoint's environment"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn requests_and_tasks_that_do_not_fit_are_refused_with_what_to_do() {
    let refused = |out: Output, want: &[&str]| {
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        for w in want {
            assert!(err.contains(w), "{w:?} not in {err}");
        }
    };
    // The testing setting's smallest pile holds 32.
    refused(
        eval(
            &model("td3-amount"),
            &["--request", "40", "--episodes", "1"],
        ),
        &["--request 40", "at most 32"],
    );
    refused(
        eval(&model("td3-amount"), &["--request", "0", "--episodes", "1"]),
        &["at least 1"],
    );
    refused(
        eval(
            &model("td3-nonvisual-kappa"),
            &["--task", "amount", "--episodes", "1"],
        ),
        &["--task amount needs an agent trained on the amount task"],
    );
    refused(
        eval(
            &model("td3-nonvisual-kappa"),
            &["--request", "12", "--episodes", "1"],
        ),
        &["--request needs an agent trained on the amount task"],
    );
    refused(
        eval(&model("td3-amount"), &["--task", "all", "--episodes", "1"]),
        &["--task must be everything or amount"],
    );
}
