//! `supervisor stop`: stops a running run in order.
use std::time::Duration;

use anyhow::Result;

use super::RunDir;

/// `supervisor stop`.
pub fn run(a: RunDir) -> Result<bool> {
    let dir = a.required()?;
    pour_deploy::runtime::stop(&dir, Duration::from_secs(300))?;
    println!("{}: stopped", dir.display());
    Ok(true)
}
