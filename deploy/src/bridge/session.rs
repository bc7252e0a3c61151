//! Opening zenoh sessions for the bridge: the hub listens at the run's endpoint, a joined host
//! connects to it, and neither looks for other peers (no multicast scouting, no gossip), so
//! only that endpoint carries the run. Over `tls/` both ends present their certificate and
//! verify the other's against the run's CA ([`super::tls`]).
use anyhow::{Context, Result, anyhow};
use zenoh::Wait;
use zenoh::qos::CongestionControl;

use super::Link;

/// A zenoh error as an `anyhow` one (zenoh's boxed error is not `Sync`-bound the same way).
pub fn err(e: zenoh::Error) -> anyhow::Error {
    anyhow!("{e}")
}

/// A session in `mode` that uses only the link's endpoint: `ours` is the endpoint list it goes
/// in (`listen` or `connect`), the other one is empty.
fn open(mode: &str, ours: &str, theirs: &str, link: &Link) -> Result<zenoh::Session> {
    let endpoint = &link.endpoint;
    let mut c = zenoh::Config::default();
    let mut settings = vec![
        ("mode".to_owned(), format!("{mode:?}")),
        ("scouting/multicast/enabled".to_owned(), "false".to_owned()),
        ("scouting/gossip/enabled".to_owned(), "false".to_owned()),
        (format!("{ours}/endpoints"), format!("[{endpoint:?}]")),
        (format!("{theirs}/endpoints"), "[]".to_owned()),
    ];
    if let Some(t) = &link.tls {
        settings.extend(t.zenoh_settings(ours == "listen")?);
    }
    for (key, value) in settings {
        c.insert_json5(&key, &value)
            .map_err(|e| anyhow!("zenoh config {key} = {value}: {e}"))?;
    }
    zenoh::open(c).wait().map_err(err)
}

/// The hub's session: a peer listening at the link's endpoint only.
pub fn listen(link: &Link) -> Result<zenoh::Session> {
    open("peer", "listen", "connect", link).with_context(|| format!("listening at {link} (zenoh)"))
}

/// A joined host's session: a client of the hub at the link's endpoint. Failing, it says
/// what the likely causes are for the link's kind (zenoh only says it could not connect).
pub fn connect(link: &Link) -> Result<zenoh::Session> {
    open("client", "connect", "listen", link).with_context(|| {
        let addr = link.endpoint.split_once('/').map_or("", |(_, a)| a);
        match &link.tls {
            Some(t) => format!(
                "connecting to the run at {link} (zenoh, mutual TLS): no run listens there, or \
                 it refused this host's certificate ({}): a certificate from another \
                 `supervisor keys` run than the main host's is refused",
                t.dir.display()
            ),
            None => format!(
                "connecting to the run at {link} (zenoh, plain TCP): no run listens there, or \
                 it listens with TLS (then join tls/{addr} --tls DIR)"
            ),
        }
    })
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
