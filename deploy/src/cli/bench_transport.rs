//! `supervisor bench-transport`: iceoryx2 between two processes against a crossbeam channel,
//! and the multi-host bridge's zenoh leg over loopback TCP.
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
    /// Weights messages through the bridge leg (zenoh), for the broadcast latency.
    #[arg(long, default_value_t = 200)]
    weights: u64,
    /// Values per weights message (default: the parameters of the shipped TD3 non-visual κ
    /// policy, `models/td3-nonvisual-kappa`).
    #[arg(long, default_value_t = 124_832)]
    weights_len: usize,
    /// Milliseconds between weights messages.
    #[arg(long, default_value_t = 50)]
    weights_pace_ms: u64,
    /// Internal: act as the publishing process, in this prefix.
    #[arg(long, hide = true)]
    publisher: Option<String>,
    /// Internal: act as the bridge leg's publishing process, a zenoh client of this endpoint.
    #[arg(long, hide = true)]
    zenoh_publisher: Option<String>,
}

/// `supervisor bench-transport`; with `--publisher`, its publishing process.
pub fn run(a: BenchTransportArgs) -> Result<bool> {
    let plan = pour_deploy::transport_bench::WeightsPlan {
        count: a.weights,
        len: a.weights_len,
        pace: Duration::from_millis(a.weights_pace_ms),
    };
    if let Some(endpoint) = &a.zenoh_publisher {
        return pour_deploy::transport_bench::zenoh_publisher(
            endpoint,
            a.records,
            a.paced,
            Duration::from_micros(a.pace_us),
            plan,
        )
        .map(|()| true);
    }
    match a.publisher {
        Some(prefix) => pour_deploy::transport_bench::publisher(
            &prefix,
            a.records,
            a.paced,
            Duration::from_micros(a.pace_us),
        )
        .map(|()| true),
        None => bench_transport(a.records, a.paced, a.pace_us, plan, a.json),
    }
}

/// `supervisor bench-transport`.
fn bench_transport(
    records: u64,
    paced: u64,
    pace_us: u64,
    plan: pour_deploy::transport_bench::WeightsPlan,
    json: bool,
) -> Result<bool> {
    if records == 0 {
        bail!("--records must be at least 1");
    }
    let exe = std::env::current_exe()?;
    let (iox, ch) =
        pour_deploy::transport_bench::run(&exe, records, paced, Duration::from_micros(pace_us))?;
    let (zen, weights) = pour_deploy::transport_bench::run_zenoh(
        &exe,
        records,
        paced,
        Duration::from_micros(pace_us),
        plan,
    )?;
    let ratio = ch.records_per_s / iox.records_per_s;
    let bridge_ratio = zen.records_per_s / iox.records_per_s;
    if json {
        println!(
            "{}",
            serde_json::json!({
                "record_bytes": std::mem::size_of::<pour_common::wire::TransitionRecord>(),
                "iceoryx2": {"records_per_s": iox.records_per_s, "p50_us": iox.p50_us, "p99_us": iox.p99_us, "received": iox.received},
                "crossbeam": {"records_per_s": ch.records_per_s, "p50_us": ch.p50_us, "p99_us": ch.p99_us, "received": ch.received},
                "zenoh_bridge_leg": {"records_per_s": zen.records_per_s, "p50_us": zen.p50_us, "p99_us": zen.p99_us, "received": zen.received},
                "weights_over_zenoh": {"bytes": weights.bytes, "p50_us": weights.p50_us, "p99_us": weights.p99_us, "received": weights.received},
                "crossbeam_over_iceoryx2": ratio,
                "zenoh_over_iceoryx2": bridge_ratio,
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
            (
                "zenoh over loopback TCP, two processes (the bridge leg)",
                &zen,
            ),
        ] {
            println!(
                "| {name} | {:.0} | {:.1} | {:.1} |",
                r.records_per_s, r.p50_us, r.p99_us
            );
        }
        println!(
            "crossbeam is {ratio:.2}× iceoryx2's throughput; the zenoh leg {bridge_ratio:.2}×"
        );
        println!(
            "weights of {} bytes over zenoh, every {} ms: p50 {:.0} µs, p99 {:.0} µs ({} received)",
            weights.bytes,
            plan.pace.as_millis(),
            weights.p50_us,
            weights.p99_us,
            weights.received
        );
    }
    Ok(true)
}
