//! `supervisor dump`: writes a running run's replay contents to `<run-dir>/dumps/`.
use std::time::Duration;

use anyhow::Result;

use super::RunDir;

/// `supervisor dump`: prints the dump's path.
pub fn run(a: RunDir) -> Result<bool> {
    a.required()
        .and_then(|d| pour_deploy::runtime::dump(&d, Duration::from_secs(300)))
        .map(|p| {
            println!("{}", p.display());
            true
        })
}
