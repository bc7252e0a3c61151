//! What the actor's command-line tests share: the shipped models, and a command's JSON lines.
#![allow(dead_code)]
use std::path::{Path, PathBuf};
use std::process::Output;

/// `models/NAME` of the repository.
pub fn model(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(name)
}

/// The JSON lines of a command's stdout, asserting it succeeded (its stderr shown if not).
pub fn json_lines(out: &Output) -> Vec<serde_json::Value> {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}
