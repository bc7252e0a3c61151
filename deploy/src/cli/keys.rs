//! `supervisor keys --out DIR [--hosts main,far,…]`: the certificates of a multi-host run over
//! mutual TLS (`pour_deploy::bridge::tls`): the run's CA in `DIR/ca` and a folder per host,
//! which that host is given as `--tls`.
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

/// What `keys` is given.
#[derive(Args)]
pub struct KeysArgs {
    /// Where to write: `DIR/ca` (the CA; its key stays here) and `DIR/<host>` for each host. Run
    /// again with new names to add hosts, signed by the same CA.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// The hosts' names (letters, digits, '-'), comma-separated: each gets `DIR/<name>`.
    #[arg(long, value_delimiter = ',', default_value = "main,joined")]
    hosts: Vec<String>,
}

/// Runs `keys`.
pub fn run(a: KeysArgs) -> Result<()> {
    let made = pour_deploy::bridge::tls::make_keys(&a.out, &a.hosts)?;
    let ca = a.out.join(pour_deploy::bridge::tls::CA_DIR);
    if made.new_ca {
        println!(
            "made the run's certificate authority in {} (keep ca.key there: it signs new hosts)",
            ca.display()
        );
    } else {
        println!("signed by the existing authority in {}", ca.display());
    }
    for dir in &made.hosts {
        println!("  {}: ca.pem, cert.pem, key.pem", dir.display());
    }
    // The first host of a new CA is taken for the main host; hosts added later join.
    let mut hosts = made.hosts.iter().map(|d| d.display().to_string());
    println!("copy each host its folder; then, e.g.:");
    if made.new_ca
        && let Some(main) = hosts.next()
    {
        println!("  supervisor start --listen tls/0.0.0.0:7447 --tls {main}");
    }
    for far in hosts {
        println!("  supervisor join tls/MAIN_HOST:7447 --tls {far} --actors N");
    }
    Ok(())
}
