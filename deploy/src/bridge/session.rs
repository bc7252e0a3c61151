//! Opening zenoh sessions for the bridge: the hub listens at the run's endpoint, a joined host
//! connects to it, and neither looks for other peers (no multicast scouting, no gossip), so
//! only that endpoint carries the run. Over `tls/` (zenoh's QUIC link) both ends present their certificate and
//! verify the other's against the run's CA ([`super::tls`]).
use anyhow::{Context, Result, anyhow};
use zenoh::Wait;
use zenoh::qos::CongestionControl;

use super::Link;

/// A zenoh error as an `anyhow` one (zenoh's boxed error is not `Sync`-bound the same way),
/// without the places in zenoh's sources its messages end with (" at FILE.rs:LINE.").
pub fn err(e: zenoh::Error) -> anyhow::Error {
    anyhow!("{}", without_places(&e.to_string()))
}

fn without_places(text: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(i) = rest.find(" at ") {
        let after = &rest[i + 4..];
        let end = after.find(char::is_whitespace).unwrap_or(after.len());
        let place = &after[..end];
        let is_place = place
            .strip_suffix('.')
            .unwrap_or(place)
            .rsplit_once(".rs:")
            .is_some_and(|(_, line)| !line.is_empty() && line.bytes().all(|b| b.is_ascii_digit()));
        if is_place {
            out.push_str(rest[..i].trim_end());
            rest = &after[end..];
        } else {
            out.push_str(&rest[..i + 4]);
            rest = after;
        }
    }
    out.push_str(rest);
    out
}

/// A session in `mode` that uses only the link's endpoint: `ours` is the endpoint list it goes
/// in (`listen` or `connect`), the other one is empty.
fn open(mode: &str, ours: &str, theirs: &str, link: &Link) -> Result<zenoh::Session> {
    let endpoint = &link.zenoh_endpoint();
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
                "connecting to the run at {link} (zenoh, mutual TLS over QUIC): no run listens there, or \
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
    declare(session, key, CongestionControl::Block)
}

fn declare(
    session: &zenoh::Session,
    key: &str,
    congestion: CongestionControl,
) -> Result<zenoh::pubsub::Publisher<'static>> {
    session
        .declare_publisher(key.to_owned())
        .congestion_control(congestion)
        .wait()
        .map_err(err)
        .with_context(|| format!("declaring the zenoh publisher {key}"))
}

/// Waits until `publisher` has a subscriber (the hub's), at most `within`: zenoh sends a
/// publication only to the subscribers it knows of, so puts made before the hub's declaration
/// reached this session would go nowhere.
pub fn wait_matched(
    publisher: &zenoh::pubsub::Publisher<'static>,
    within: std::time::Duration,
) -> Result<()> {
    let since = std::time::Instant::now();
    while !publisher.matching_status().wait().map_err(err)?.matching() {
        if since.elapsed() > within {
            anyhow::bail!("the main host's hub did not subscribe within {within:?} of connecting");
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    Ok(())
}

/// A publisher of messages each of which the next one supersedes: the hub's to the joined hosts
/// (the learner's newest weights; cumulative acks; heartbeats; stop and resend requests, which
/// it repeats until they take effect). Where a link's queue is full, the message is not queued
/// for that link, and the next one is. A link that cannot take more (a slow network, or a peer
/// that died without closing its QUIC connection: nothing tells the hub until zenoh's lease
/// runs out, and a restarted bridge of the same host subscribes beside its dead self) must not
/// stall the hub's one loop, which carries every host's acks and heartbeats and hands their
/// transitions to the replay: blocking there, the hub went silent for 5 s and the new bridge
/// gave up on it. A host that misses a version of the weights gets the next (its policy lag,
/// per host in `status`); one that misses an ack gets a later one, which covers it.
pub fn newest_publisher(
    session: &zenoh::Session,
    key: &str,
) -> Result<zenoh::pubsub::Publisher<'static>> {
    declare(session, key, CongestionControl::Drop)
}

#[cfg(test)]
mod tests {
    #[test]
    fn zenoh_source_places_are_left_out_of_messages() {
        assert_eq!(
            super::without_places(
                "Unable to connect to any of [Single(quic/1.2.3.4:7447)]!  at \
                 /r/zenoh-1.10.2/src/net/runtime/orchestrator.rs:447."
            ),
            "Unable to connect to any of [Single(quic/1.2.3.4:7447)]!"
        );
        assert_eq!(
            super::without_places("bad at home at /a/b.rs:3. - Caused by x at c.rs:9."),
            "bad at home - Caused by x"
        );
    }
}
