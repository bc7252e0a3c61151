//! Actors on other hosts (`supervisor start --listen tls/ADDR:PORT --tls DIR`, `supervisor
//! join tls/ADDR:PORT --tls DIR --actors N`; or plain `tcp/`), over zenoh.
//!
//! A joined host runs its actors exactly as the main host does: they publish into that host's
//! own iceoryx2 shared memory under its own prefix. Its bridge ([`join`]) takes what they
//! publish there as a local replay would and sends it over zenoh to the main host's hub
//! ([`hub`]), which hands it to the real replay and supervisor; acks, weights and the stop
//! request come back the same way. So the replay's guarantees hold across hosts unchanged:
//!
//! - **nothing lost silently**: a remote actor keeps what the replay has not made durable and
//!   sends it again when it sees a new incarnation. The joined bridge presents one to its
//!   actors whenever the replay restarts *or the bridge itself does*, so what died with a
//!   bridge (or in a broken connection) is sent again; the replay drops what it already has
//!   (counted as duplicates).
//! - **backpressure**: the replay's acks (its rate limiter's admissions) reach the remote
//!   actors, which keep at most their window beyond them; zenoh's blocking congestion control
//!   slows a bridge that sends faster than the network carries.
//! - **the same accounting**: the remote actors' stats records reach the main supervisor, the
//!   replay counts per actor, so `published = received + dropped + lost` holds per host.
//!
//! Only the endpoint given is used: scouting (multicast and gossip) is off.
pub mod admit;
pub mod hub;
pub mod join;
pub mod reorder;
pub mod session;
pub mod tls;
pub mod wire;

use std::path::Path;

use anyhow::{Context, Result, bail};
use pour_common::RunDir;
use serde::{Deserialize, Serialize};

/// The zenoh keys of a run's bridge.
pub mod keys {
    /// Hosts ask to join here (a query; the hub answers).
    pub const JOIN: &str = "pour/bridge/join";
    /// Every joined host's upward messages.
    pub const UP_ALL: &str = "pour/bridge/up/*";
    /// The learner's weights, to every joined host.
    pub const WEIGHTS: &str = "pour/bridge/weights";

    /// Host `host`'s upward messages (transitions, episodes, stats, hello, stopped).
    pub fn up(host: u32) -> String {
        format!("pour/bridge/up/{host}")
    }

    /// Messages to host `host` (acks, heartbeats, stop).
    pub fn down(host: u32) -> String {
        format!("pour/bridge/down/{host}")
    }

    /// The host an upward key names.
    pub fn host_of(key: &str) -> Option<u32> {
        key.strip_prefix("pour/bridge/up/")?.parse().ok()
    }
}

/// Nanoseconds since the epoch.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_nanos() as u64)
        .max(1)
}

/// Where a multi-host run's hosts meet, and how: `tls/ADDR:PORT` with a host's certificate
/// folder (mutual TLS, [`tls`]) or `tcp/ADDR:PORT` (plain, unauthenticated).
///
/// `tls/` is mutual TLS 1.3 over zenoh's QUIC link (so its port is a UDP port), not zenoh's
/// TLS-over-TCP link: in zenoh 1.10.2 that link reads and writes one rustls connection from two
/// tasks at once through an `UnsafeCell` (eclipse-zenoh/zenoh#2557), and our hub and joined
/// bridges died of it (SIGSEGV) in 4 of 13 two-host runs. The QUIC link keeps a connection's
/// sending and receiving streams apart and takes the same certificates and checks. `quic/`,
/// zenoh's own name for it, is taken as the same.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Link {
    /// The endpoint as the user gave it (`tls/…`, `quic/…` or `tcp/…`).
    pub endpoint: String,
    /// The host's certificate folder (`--tls`); set exactly when the endpoint is `tls/`.
    pub tls: Option<tls::TlsDir>,
}

/// What `tcp/` is told, every time it is used.
pub const TCP_WARNING: &str = "warning: tcp/ is unauthenticated and unencrypted: anyone who \
     can reach the endpoint can join the run, read its config and weights and send it \
     transitions; use tls/ADDR:PORT with `supervisor keys` certificates (--tls DIR)";

impl Link {
    /// Checks an endpoint and `--tls` given on the command line together.
    pub fn new(endpoint: &str, tls_dir: Option<&Path>) -> Result<Link> {
        let (scheme, addr) = endpoint.split_once('/').unwrap_or(("", endpoint));
        if scheme != "tcp" && scheme != "tls" && scheme != "quic" {
            bail!(
                "endpoint {endpoint:?}: expected tls/ADDR:PORT (mutual TLS over QUIC, a UDP \
                 port, with --tls DIR) or tcp/ADDR:PORT (plain; for example \
                 tls/192.168.1.10:7447)"
            );
        }
        let Some((host, port)) = addr.rsplit_once(':') else {
            bail!("endpoint {endpoint:?}: no port (expected {scheme}/ADDR:PORT)");
        };
        if host.is_empty() {
            bail!("endpoint {endpoint:?}: no address (expected {scheme}/ADDR:PORT)");
        }
        port.parse::<u16>()
            .ok()
            .filter(|p| *p > 0)
            .with_context(|| format!("endpoint {endpoint:?}: {port:?} is not a port number"))?;
        let tls = match (scheme != "tcp", tls_dir) {
            (true, Some(dir)) => Some(tls::TlsDir::open(dir)?),
            (true, None) => bail!(
                "endpoint {endpoint:?} needs --tls DIR: this host's folder of certificates \
                 (`supervisor keys --out DIR` makes them)"
            ),
            (false, Some(_)) => {
                bail!("--tls is for a tls/ endpoint, not {endpoint:?} (use tls/{addr})")
            }
            (false, None) => None,
        };
        Ok(Link {
            endpoint: endpoint.to_owned(),
            tls,
        })
    }

    /// The endpoint zenoh is given: `quic/ADDR:PORT` for mutual TLS, the same `tcp/` otherwise.
    pub fn zenoh_endpoint(&self) -> String {
        match (&self.tls, self.endpoint.split_once('/')) {
            (Some(_), Some((_, addr))) => format!("quic/{addr}"),
            _ => self.endpoint.clone(),
        }
    }

    /// The arguments that give this link to a child process (`--endpoint E [--tls DIR]`).
    pub fn args(&self) -> Vec<String> {
        let mut v = vec!["--endpoint".to_owned(), self.endpoint.clone()];
        if let Some(t) = &self.tls {
            v.push("--tls".to_owned());
            v.push(t.dir.display().to_string());
        }
        v
    }
}

impl std::fmt::Display for Link {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.endpoint)
    }
}

/// A host's request to join a run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct JoinRequest {
    /// Its name (the hostname, or what `--name` says).
    pub name: String,
    /// Actors it runs.
    pub actors: u32,
}

/// The hub's answer.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct JoinReply {
    /// Why the host may not join (then the rest is empty).
    pub refused: Option<String>,
    /// The host's number in the run (1, 2, …; the main host is 0).
    pub host: u32,
    /// Its first actor id; its actors are `first_id..first_id + actors`.
    pub first_id: u32,
    /// Actors of the whole run with this host's (each actor's exploration scale depends on it).
    pub actors_total: u32,
    /// The run's config (`config.toml` of the main host's run directory).
    pub config: String,
}

impl JoinReply {
    fn refused(why: &str) -> JoinReply {
        JoinReply {
            refused: Some(why.to_owned()),
            host: 0,
            first_id: 0,
            actors_total: 0,
            config: String::new(),
        }
    }

    fn accepted(e: &HostEntry, actors_total: u32, config: &str) -> JoinReply {
        JoinReply {
            refused: None,
            host: e.host,
            first_id: e.first_id,
            actors_total,
            config: config.to_owned(),
        }
    }
}

/// One joined host of a run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct HostEntry {
    /// Its number (1, 2, …).
    pub host: u32,
    /// Its name.
    pub name: String,
    /// Its first actor id.
    pub first_id: u32,
    /// Its actors.
    pub actors: u32,
}

/// The joined hosts of a run, kept in the main host's run directory (`hosts.json`), so a
/// restarted hub and the supervisor know them.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Hosts {
    /// In the order they joined.
    pub hosts: Vec<HostEntry>,
}

/// What a joined host's supervisor knows of one of its actors, over all its incarnations:
/// the authority for that actor's counts. (The actors' own stats records also cross, but a
/// record sent while the link is down is gone; these totals are sent again every second and
/// last after the actors have stopped, so the main host's accounting is exact.)
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ActorTotals {
    /// Transitions published.
    pub published: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Environment steps.
    pub env_steps: u64,
    /// The policy version it acts with.
    pub policy_applied: u64,
    /// Outliers over its recent episodes, and how many episodes that is.
    pub recent_outliers: u64,
    /// Episodes `recent_outliers` covers.
    pub recent_episodes: u64,
    /// Steps per second lately.
    pub env_steps_per_s: f64,
    /// Restarts.
    pub restarts: u64,
    /// Crashed incarnations.
    pub crashed: u64,
    /// Its last incarnation stopped in order.
    pub stopped: bool,
}

/// Reads a map of actor totals (empty when the file is missing or unreadable).
pub fn read_totals(path: &Path) -> std::collections::BTreeMap<u32, ActorTotals> {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

/// Writes `text` to `path` through a temporary file, so a reader never sees half of it.
pub fn write_atomic(path: &Path, text: &str) -> std::io::Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text)?;
    std::fs::rename(tmp, path)
}

impl Hosts {
    /// The hosts of the run in `run_dir` (none when the file does not exist).
    pub fn load(run_dir: &Path) -> Result<Hosts> {
        let path = RunDir::new(run_dir).hosts();
        match std::fs::read_to_string(&path) {
            Ok(text) => {
                serde_json::from_str(&text).with_context(|| format!("reading {}", path.display()))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Hosts::default()),
            Err(e) => Err(e).context("reading hosts.json"),
        }
    }

    /// Writes them (through a temporary file).
    pub fn save(&self, run_dir: &Path) -> Result<()> {
        write_atomic(
            &RunDir::new(run_dir).hosts(),
            &serde_json::to_string_pretty(self)?,
        )?;
        Ok(())
    }

    /// Registers a joining host: the next free actor ids. A host that joins again under the
    /// same name with as many actors (its supervisor restarted) gets its old ids back.
    pub(crate) fn add(&mut self, r: &JoinRequest, local_actors: u32) -> HostEntry {
        if let Some(e) = self
            .hosts
            .iter()
            .find(|e| e.name == r.name && e.actors == r.actors)
        {
            return e.clone();
        }
        let first_id = self.total_actors(local_actors);
        let entry = HostEntry {
            host: self.hosts.len() as u32 + 1,
            name: r.name.clone(),
            first_id,
            actors: r.actors,
        };
        self.hosts.push(entry.clone());
        entry
    }

    /// Their numbers.
    pub fn ids(&self) -> Vec<u32> {
        self.hosts.iter().map(|h| h.host).collect()
    }

    /// Actors of the run: the main host's and every joined host's.
    pub fn total_actors(&self, local_actors: u32) -> u32 {
        local_actors + self.hosts.iter().map(|h| h.actors).sum::<u32>()
    }

    /// The host actor `id` runs on (0: the main host).
    pub fn host_of_actor(&self, id: u32) -> u32 {
        self.hosts
            .iter()
            .find(|h| (h.first_id..h.first_id + h.actors).contains(&id))
            .map_or(0, |h| h.host)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_checked() {
        assert!(Link::new("tcp/127.0.0.1:7447", None).is_ok());
        assert!(Link::new("tcp/[::1]:7447", None).is_ok());
        for bad in [
            "127.0.0.1:7447",
            "udp/1.2.3.4:5",
            "tcp/1.2.3.4",
            "tcp/:80",
            "tcp/h:0",
            "tcp/h:x",
            "tls/h:0",
        ] {
            assert!(Link::new(bad, None).is_err(), "{bad}");
        }
        // tls/ needs a host's folder, and only tls/ takes one.
        let keys = tempfile::tempdir().unwrap();
        tls::make_keys(keys.path(), &["main".into()]).unwrap();
        let main = keys.path().join("main");
        let l = Link::new("tls/127.0.0.1:7447", Some(&main)).unwrap();
        assert_eq!(
            l.args()[2..],
            ["--tls".to_owned(), main.display().to_string()]
        );
        // Mutual TLS goes over zenoh's QUIC link; quic/ is the same; tcp/ stays tcp/.
        assert_eq!(l.zenoh_endpoint(), "quic/127.0.0.1:7447");
        let q = Link::new("quic/127.0.0.1:7447", Some(&main)).unwrap();
        assert_eq!(q.zenoh_endpoint(), "quic/127.0.0.1:7447");
        let t = Link::new("tcp/127.0.0.1:7447", None).unwrap();
        assert_eq!(t.zenoh_endpoint(), "tcp/127.0.0.1:7447");
        let e = Link::new("tls/127.0.0.1:7447", None).unwrap_err();
        assert!(e.to_string().contains("needs --tls"), "{e}");
        let e = Link::new("quic/127.0.0.1:7447", None).unwrap_err();
        assert!(e.to_string().contains("needs --tls"), "{e}");
        let e = Link::new("tcp/127.0.0.1:7447", Some(&main)).unwrap_err();
        assert!(e.to_string().contains("use tls/127.0.0.1:7447"), "{e}");
        assert!(Link::new("tls/127.0.0.1:7447", Some(keys.path())).is_err());
    }

    #[test]
    fn joining_hosts_get_distinct_ids_and_a_rejoin_gets_its_own_back() {
        let mut hosts = Hosts::default();
        let a = hosts.add(
            &JoinRequest {
                name: "a".into(),
                actors: 2,
            },
            1,
        );
        let b = hosts.add(
            &JoinRequest {
                name: "b".into(),
                actors: 3,
            },
            1,
        );
        assert_eq!((a.host, a.first_id, b.host, b.first_id), (1, 1, 2, 3));
        assert_eq!(hosts.total_actors(1), 6);
        assert_eq!(
            hosts.add(
                &JoinRequest {
                    name: "a".into(),
                    actors: 2
                },
                1
            ),
            a
        );
        assert_eq!(
            (0..6).map(|i| hosts.host_of_actor(i)).collect::<Vec<_>>(),
            vec![0, 1, 1, 2, 2, 2]
        );
        assert_eq!(keys::host_of(&keys::up(7)), Some(7));
        assert_eq!(keys::host_of("pour/bridge/up/x"), None);
        let dir = tempfile::tempdir().unwrap();
        hosts.save(dir.path()).unwrap();
        assert_eq!(Hosts::load(dir.path()).unwrap().hosts, hosts.hosts);
        assert!(
            Hosts::load(&dir.path().join("none"))
                .unwrap()
                .hosts
                .is_empty()
        );
    }
}
