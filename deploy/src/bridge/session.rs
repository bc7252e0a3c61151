//! Opening zenoh sessions for the bridge: the hub listens at the run's endpoint, a joined host
//! connects to it, and neither looks for other peers (no multicast scouting, no gossip), so
//! only that endpoint carries the run.
use anyhow::{Context, Result, anyhow};
use zenoh::Wait;
use zenoh::qos::CongestionControl;

/// A zenoh error as an `anyhow` one (zenoh's boxed error is not `Sync`-bound the same way).
pub fn err(e: zenoh::Error) -> anyhow::Error {
    anyhow!("{e}")
}

fn base(mode: &str) -> Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| {
        c.insert_json5(k, v)
            .map_err(|e| anyhow!("zenoh config {k} = {v}: {e}"))
    };
    set(&mut c, "mode", &format!("{mode:?}"))?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    // Transitions come in bursts of many kilobytes; the default queues are sized for small
    // messages.
    Ok(c)
}

/// The hub's session: a peer listening at `endpoint` only.
pub fn listen(endpoint: &str) -> Result<zenoh::Session> {
    super::check_endpoint(endpoint)?;
    let mut c = base("peer")?;
    c.insert_json5("listen/endpoints", &format!("[{endpoint:?}]"))
        .map_err(|e| anyhow!("zenoh listen endpoint: {e}"))?;
    c.insert_json5("connect/endpoints", "[]")
        .map_err(|e| anyhow!("zenoh connect endpoints: {e}"))?;
    zenoh::open(c)
        .wait()
        .map_err(err)
        .with_context(|| format!("listening at {endpoint} (zenoh)"))
}

/// A joined host's session: a client of the hub at `endpoint`.
pub fn connect(endpoint: &str) -> Result<zenoh::Session> {
    super::check_endpoint(endpoint)?;
    let mut c = base("client")?;
    c.insert_json5("connect/endpoints", &format!("[{endpoint:?}]"))
        .map_err(|e| anyhow!("zenoh connect endpoint: {e}"))?;
    c.insert_json5("listen/endpoints", "[]")
        .map_err(|e| anyhow!("zenoh listen endpoints: {e}"))?;
    zenoh::open(c)
        .wait()
        .map_err(err)
        .with_context(|| format!("connecting to the run at {endpoint} (zenoh)"))
}

/// A publisher on `key` that never drops: a full network queue blocks the sender
/// (backpressure) instead of losing the message.
pub fn publisher(session: &zenoh::Session, key: &str) -> Result<zenoh::pubsub::Publisher<'static>> {
    session
        .declare_publisher(key.to_owned())
        .congestion_control(CongestionControl::Block)
        .wait()
        .map_err(err)
        .with_context(|| format!("declaring the zenoh publisher {key}"))
}
