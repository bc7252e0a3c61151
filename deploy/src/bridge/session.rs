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

/// A session in `mode` that uses only `endpoint`: `ours` is the endpoint list it goes in
/// (`listen` or `connect`), the other one is empty.
fn open(mode: &str, ours: &str, theirs: &str, endpoint: &str) -> Result<zenoh::Session> {
    super::check_endpoint(endpoint)?;
    let mut c = zenoh::Config::default();
    for (key, value) in [
        ("mode".to_owned(), format!("{mode:?}")),
        ("scouting/multicast/enabled".to_owned(), "false".to_owned()),
        ("scouting/gossip/enabled".to_owned(), "false".to_owned()),
        (format!("{ours}/endpoints"), format!("[{endpoint:?}]")),
        (format!("{theirs}/endpoints"), "[]".to_owned()),
    ] {
        c.insert_json5(&key, &value)
            .map_err(|e| anyhow!("zenoh config {key} = {value}: {e}"))?;
    }
    zenoh::open(c).wait().map_err(err)
}

/// The hub's session: a peer listening at `endpoint` only.
pub fn listen(endpoint: &str) -> Result<zenoh::Session> {
    open("peer", "listen", "connect", endpoint)
        .with_context(|| format!("listening at {endpoint} (zenoh)"))
}

/// A joined host's session: a client of the hub at `endpoint`.
pub fn connect(endpoint: &str) -> Result<zenoh::Session> {
    open("client", "connect", "listen", endpoint)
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
