//! `supervisor bench-transport`: iceoryx2 between two processes against a crossbeam channel.
use std::time::Duration;

use anyhow::{Result, bail};
use clap::Args;

/// What `bench-transport` is given.
#[derive(Args)]
pub struct BenchTransportArgs {
    /// Records in the saturated phase.
    #[arg(long, default_value_t = 200_000)]
    records: u64,
    /// Records in the paced (latency) phase.
    #[arg(long, default_value_t = 20_000)]
    paced: u64,
    /// Microseconds between paced records.
    #[arg(long, default_value_t = 50)]
    pace_us: u64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
    /// Internal: act as the publishing process, in this prefix.
    #[arg(long, hide = true)]
    publisher: Option<String>,
}

/// `supervisor bench-transport`; with `--publisher`, its publishing process.
pub fn run(a: BenchTransportArgs) -> Result<bool> {
    match a.publisher {
        Some(prefix) => pour_deploy::transport_bench::publisher(
            &prefix,
            a.records,
            a.paced,
            Duration::from_micros(a.pace_us),
        )
        .map(|()| true),
        None => bench_transport(a.records, a.paced, a.pace_us, a.json),
    }
}

/// `supervisor bench-transport`.
fn bench_transport(records: u64, paced: u64, pace_us: u64, json: bool) -> Result<bool> {
    if records == 0 {
        bail!("--records must be at least 1");
    }
    let exe = std::env::current_exe()?;
    let (iox, ch) =
        pour_deploy::transport_bench::run(&exe, records, paced, Duration::from_micros(pace_us))?;
    let ratio = ch.records_per_s / iox.records_per_s;
    if json {
        println!(
            "{}",
            serde_json::json!({
                "record_bytes": std::mem::size_of::<pour_common::wire::TransitionRecord>(),
                "iceoryx2": {"records_per_s": iox.records_per_s, "p50_us": iox.p50_us, "p99_us": iox.p99_us, "received": iox.received},
                "crossbeam": {"records_per_s": ch.records_per_s, "p50_us": ch.p50_us, "p99_us": ch.p99_us, "received": ch.received},
                "crossbeam_over_iceoryx2": ratio,
            })
        );
    } else {
        println!(
            "transitions of {} bytes, {records} saturated + {paced} paced (every {pace_us} µs)",
            std::mem::size_of::<pour_common::wire::TransitionRecord>()
        );
        println!("| transport | records/s | p50 µs | p99 µs |\n|---|---|---|---|");
        for (name, r) in [
            ("iceoryx2, two processes", &iox),
            ("crossbeam, two threads", &ch),
        ] {
            println!(
                "| {name} | {:.0} | {:.1} | {:.1} |",
                r.records_per_s, r.p50_us, r.p99_us
            );
        }
        println!("crossbeam is {ratio:.2}× iceoryx2's throughput");
    }
    Ok(true)
}
