//! Mutual TLS for multi-host runs, over zenoh's own QUIC transport (TLS 1.3 in QUIC, rustls).
//!
//! `supervisor keys --out DIR --hosts main,far` makes a certificate authority of the run
//! (`DIR/ca/`: its certificate and private key; the key never leaves this folder) and, for each
//! host, a folder `DIR/<host>/` with the CA's certificate, the host's certificate (signed by the
//! CA, the host's name as its common name) and the host's private key. Each host is given its
//! own folder: `supervisor start --listen tls/ADDR:PORT --tls DIR/main`,
//! `supervisor join tls/ADDR:PORT --tls DIR/far`.
//!
//! The TLS is TLS 1.3 inside zenoh's QUIC link (a UDP port), not zenoh's TLS-over-TCP link: in
//! zenoh 1.10.2 that link shares one rustls connection between its reading and writing tasks
//! (eclipse-zenoh/zenoh#2557) and crashed our hosts; the QUIC link reads and writes separate
//! streams. Both take their settings from zenoh's `transport/link/tls` section, so the
//! certificates and checks are the same ([`super::Link::zenoh_endpoint`]).
//!
//! Both ends verify the other's certificate against the run's CA (`enable_mtls`): a peer
//! without a certificate from it is refused during the TLS handshake, before any zenoh message,
//! so it learns nothing of the run (not its config, not its weights). Host names are not
//! checked against addresses (`verify_name_on_connect` off): the run's CA is what says a peer
//! is one of the run's hosts, and the hub's address may be any of the machine's.
//!
//! The hub counts the handshakes it refused ([`Refusals`]): zenoh logs each failed QUIC
//! accept as a warning (there is no other hook), which the hub's tracing layer counts and
//! prints.
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use anyhow::{Context, Result, bail};
use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose,
};

/// The files of one host's folder.
pub const CA_FILE: &str = "ca.pem";
/// The host's certificate.
pub const CERT_FILE: &str = "cert.pem";
/// The host's private key.
pub const KEY_FILE: &str = "key.pem";
/// The CA's own folder (its key signs new hosts' certificates) under `supervisor keys --out`.
pub const CA_DIR: &str = "ca";
/// The CA's private key in [`CA_DIR`].
pub const CA_KEY_FILE: &str = "ca.key";

/// A host's folder, checked: the three files exist and are PEM of the right kind.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsDir {
    /// The folder.
    pub dir: PathBuf,
}

impl TlsDir {
    /// Checks `dir` (as `--tls` names it).
    pub fn open(dir: &Path) -> Result<TlsDir> {
        let hint = "make one with `supervisor keys --out DIR` and give each host its folder";
        if !dir.is_dir() {
            bail!("--tls {}: no such folder ({hint})", dir.display());
        }
        for (file, marker) in [
            (CA_FILE, "CERTIFICATE"),
            (CERT_FILE, "CERTIFICATE"),
            (KEY_FILE, "PRIVATE KEY"),
        ] {
            let path = dir.join(file);
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("--tls {}: reading {file} ({hint})", dir.display()))?;
            if !text.contains(&format!("-----BEGIN {marker}-----")) {
                bail!(
                    "--tls {}: {file} is not a PEM {} ({hint})",
                    dir.display(),
                    marker.to_lowercase()
                );
            }
        }
        if dir.join(CA_KEY_FILE).exists() {
            bail!(
                "--tls {}: this is the CA's folder (it holds {CA_KEY_FILE}); give a host's folder, \
                 e.g. DIR/main",
                dir.display()
            );
        }
        Ok(TlsDir {
            dir: dir.to_owned(),
        })
    }

    fn file(&self, name: &str) -> Result<String> {
        let p = self.dir.join(name);
        let p = std::fs::canonicalize(&p).with_context(|| format!("{}", p.display()))?;
        p.to_str()
            .map(str::to_owned)
            .with_context(|| format!("{} is not UTF-8", p.display()))
    }

    /// zenoh's TLS settings for this host: `listening` for the hub, otherwise a joined host.
    pub fn zenoh_settings(&self, listening: bool) -> Result<Vec<(String, String)>> {
        let q = |s: String| format!("{s:?}");
        let side = if listening { "listen" } else { "connect" };
        let mut v = vec![
            ("root_ca_certificate".to_owned(), q(self.file(CA_FILE)?)),
            (format!("{side}_certificate"), q(self.file(CERT_FILE)?)),
            (format!("{side}_private_key"), q(self.file(KEY_FILE)?)),
            ("enable_mtls".to_owned(), "true".to_owned()),
        ];
        if !listening {
            v.push(("verify_name_on_connect".to_owned(), "false".to_owned()));
        }
        Ok(v.into_iter()
            .map(|(k, val)| (format!("transport/link/tls/{k}"), val))
            .collect())
    }
}

/// Checks a host name for `supervisor keys --hosts`: a DNS label (it is the certificate's
/// name and a folder's).
pub fn check_host_name(name: &str) -> Result<()> {
    let ok = !name.is_empty()
        && name.len() <= 63
        && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-')
        && !name.starts_with('-')
        && name != CA_DIR;
    if !ok {
        bail!(
            "host name {name:?}: use letters, digits and '-' (at most 63, not \"{CA_DIR}\"), \
             e.g. main,far-1"
        );
    }
    Ok(())
}

fn write_private(path: &Path, text: &str) -> Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
        .with_context(|| format!("creating {}", path.display()))?;
    f.write_all(text.as_bytes())
        .and_then(|()| f.sync_all())
        .with_context(|| format!("writing {}", path.display()))
}

fn write_public(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// What `supervisor keys` made.
#[derive(Debug, Clone)]
pub struct Made {
    /// Whether the CA was made now (false: an existing one signed the new hosts).
    pub new_ca: bool,
    /// Each new host's folder.
    pub hosts: Vec<PathBuf>,
}

/// `supervisor keys --out OUT --hosts …`: the run's CA in `OUT/ca` (made unless there), and a
/// folder per host not yet in `OUT`. A host folder that exists is refused (its key would be
/// replaced under a running host).
pub fn make_keys(out: &Path, hosts: &[String]) -> Result<Made> {
    if hosts.is_empty() {
        bail!("--hosts names no host");
    }
    for (i, h) in hosts.iter().enumerate() {
        check_host_name(h)?;
        if hosts[..i].contains(h) {
            bail!("host {h:?} is named twice");
        }
        if out.join(h).exists() {
            bail!(
                "{} exists: host {h:?} has its keys already (remove the folder to make new ones)",
                out.join(h).display()
            );
        }
    }
    let ca_dir = out.join(CA_DIR);
    let mut ca_params = CertificateParams::new(Vec::<String>::new())?;
    // A name of its own per `supervisor keys` run: a certificate of another run's CA is then
    // refused as of an unknown issuer, not as a bad signature of a namesake.
    let tag: u64 = rand::random();
    ca_params
        .distinguished_name
        .push(DnType::CommonName, format!("pour run CA {tag:016x}"));
    ca_params.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
    ca_params.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    let new_ca = !ca_dir.exists();
    let issuer = if new_ca {
        std::fs::create_dir_all(&ca_dir)
            .with_context(|| format!("creating {}", ca_dir.display()))?;
        let key = KeyPair::generate()?;
        let cert = ca_params.self_signed(&key)?;
        write_private(&ca_dir.join(CA_KEY_FILE), &key.serialize_pem())?;
        write_public(&ca_dir.join(CA_FILE), &cert.pem())?;
        Issuer::new(ca_params, key)
    } else {
        let read = |f: &str| {
            let p = ca_dir.join(f);
            std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))
        };
        let key = KeyPair::from_pem(&read(CA_KEY_FILE)?).with_context(|| {
            format!("{}: not a private key", ca_dir.join(CA_KEY_FILE).display())
        })?;
        Issuer::from_ca_cert_pem(&read(CA_FILE)?, key)
            .with_context(|| format!("{}: not a certificate", ca_dir.join(CA_FILE).display()))?
    };
    let ca_pem = std::fs::read_to_string(ca_dir.join(CA_FILE))?;
    let mut made = Vec::new();
    for h in hosts {
        let mut p = CertificateParams::new(vec![h.clone()])?;
        p.distinguished_name.push(DnType::CommonName, h.as_str());
        p.use_authority_key_identifier_extension = true;
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        // Every host may listen (the hub) or connect (a joined host).
        p.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        let key = KeyPair::generate()?;
        let cert = p.signed_by(&key, &issuer)?;
        let dir = out.join(h);
        std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
        write_public(&dir.join(CA_FILE), &ca_pem)?;
        write_public(&dir.join(CERT_FILE), &cert.pem())?;
        write_private(&dir.join(KEY_FILE), &key.serialize_pem())?;
        made.push(dir);
    }
    Ok(Made {
        new_ca,
        hosts: made,
    })
}

/// The TLS handshakes a listening hub refused, counted from zenoh's TLS link warnings.
#[derive(Debug, Clone, Default)]
pub struct Refusals {
    count: Arc<AtomicU64>,
}

impl Refusals {
    /// Refusals so far.
    pub fn count(&self) -> u64 {
        self.count.load(Ordering::Relaxed)
    }
}

/// The tracing layer that counts (and prints) zenoh's refused TLS handshakes.
struct RefusalLayer {
    refusals: Refusals,
}

/// The text of an event's `message` field.
#[derive(Default)]
struct Message(String);

impl tracing::field::Visit for Message {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}

/// Whether a zenoh warning is a refused handshake, and why: zenoh 1.10's QUIC accept loop
/// (in `zenoh_link_commons::quic`) warns "QUIC acceptor failed: {error} at FILE:LINE. Hint:
/// increase the system open file limit." for every connection whose handshake it did not
/// complete (an unknown CA, no certificate, not QUIC at all, a handshake timeout).
fn is_refusal(target: &str, message: &str) -> Option<String> {
    if !target.starts_with("zenoh_link_commons::quic") && !target.starts_with("zenoh_link_quic") {
        return None;
    }
    let (why, _) = message.split_once(" Hint: increase the system open file limit")?;
    let why = why.strip_suffix('.').unwrap_or(why);
    // zenoh's errors end with where they were made: not the peer's business, nor the user's.
    let why = why.rsplit_once(" at ").map_or(why, |(w, _)| w);
    let why = why.strip_prefix("QUIC acceptor failed: ").unwrap_or(why);
    // A closed handshake carries rustls's words: `... reason: b"invalid peer certificate:
    // UnknownIssuer" })` (the peer closed it) or `reason: "…"` (this end did); they are the part
    // worth printing.
    let reason = ["reason: b\"", "reason: \""]
        .iter()
        .find_map(|k| why.split_once(k))
        .and_then(|(_, r)| r.split_once('"'))
        .map(|(r, _)| r)
        .filter(|r| !r.is_empty());
    Some(reason.unwrap_or(why).to_owned())
}

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for RefusalLayer {
    fn on_event(&self, event: &tracing::Event<'_>, _: tracing_subscriber::layer::Context<'_, S>) {
        if *event.metadata().level() != tracing::Level::WARN {
            return;
        }
        let mut m = Message::default();
        event.record(&mut m);
        if let Some(why) = is_refusal(event.metadata().target(), &m.0) {
            let n = self.refusals.count.fetch_add(1, Ordering::Relaxed) + 1;
            eprintln!(
                "bridge hub: refused a TLS connection: {why} (not a host of this run: \
                 {n} refused so far)"
            );
        }
    }
}

/// Installs the refusal counter as this process's tracing subscriber (the hub's): zenoh's
/// other events are not printed.
pub fn count_refusals() -> Refusals {
    use tracing_subscriber::layer::SubscriberExt;
    let refusals = Refusals::default();
    let subscriber = tracing_subscriber::registry().with(RefusalLayer {
        refusals: refusals.clone(),
    });
    if tracing::subscriber::set_global_default(subscriber).is_err() {
        eprintln!("bridge hub: a tracing subscriber is set already: TLS refusals are not counted");
    }
    refusals
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_make_a_ca_and_hosts_and_refuse_to_replace_them() {
        let dir = tempfile::tempdir().unwrap();
        let made = make_keys(dir.path(), &["main".into(), "far".into()]).unwrap();
        assert!(made.new_ca);
        assert_eq!(made.hosts.len(), 2);
        for h in ["main", "far"] {
            let t = TlsDir::open(&dir.path().join(h)).unwrap();
            let s = t.zenoh_settings(h == "main").unwrap();
            assert!(
                s.iter()
                    .any(|(k, v)| k.ends_with("enable_mtls") && v == "true")
            );
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(dir.path().join(h).join(KEY_FILE))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o077, 0, "{h}: the key is readable by others");
        }
        // The same CA in every host's folder.
        let ca = std::fs::read(dir.path().join("main").join(CA_FILE)).unwrap();
        assert_eq!(
            ca,
            std::fs::read(dir.path().join("far").join(CA_FILE)).unwrap()
        );
        // A host that has keys is refused; a new one is signed by the same CA.
        assert!(make_keys(dir.path(), &["far".into()]).is_err());
        let more = make_keys(dir.path(), &["far-2".into()]).unwrap();
        assert!(!more.new_ca);
        assert_eq!(
            ca,
            std::fs::read(dir.path().join("far-2").join(CA_FILE)).unwrap()
        );
        // The CA's folder is not a host's.
        assert!(TlsDir::open(&dir.path().join(CA_DIR)).is_err());
        assert!(TlsDir::open(&dir.path().join("nowhere")).is_err());
    }

    #[test]
    fn host_names_are_dns_labels() {
        for ok in ["main", "far-1", "A9"] {
            assert!(check_host_name(ok).is_ok(), "{ok}");
        }
        for bad in ["", "ca", "-x", "a/b", "a b", "é"] {
            assert!(check_host_name(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn a_refused_handshake_is_told_from_other_warnings() {
        // As zenoh 1.10.2 warns it (its `Display` of the error, then the hint).
        let w = "QUIC acceptor failed: ConnectionClosed(ConnectionClose { error_code: \
                 Code::crypto(30), frame_type: None, reason: b\"invalid peer certificate: \
                 UnknownIssuer\" }) at /r/zenoh-link-commons-1.10.2/src/quic/unicast.rs:686. \
                 Hint: increase the system open file limit.";
        let target = "zenoh_link_commons::quic::unicast";
        assert_eq!(
            is_refusal(target, w).as_deref(),
            Some("invalid peer certificate: UnknownIssuer")
        );
        // Closed by this end: the reason is a string.
        let w = "QUIC acceptor failed: TransportError(Error { code: Code::crypto(30), frame: \
                 None, reason: \"invalid peer certificate: UnknownIssuer\" }) at /r/u.rs:686. \
                 Hint: increase the system open file limit.";
        assert_eq!(
            is_refusal(target, w).as_deref(),
            Some("invalid peer certificate: UnknownIssuer")
        );
        // Without rustls's reason, zenoh's error less where it was made.
        let w = "QUIC acceptor failed: TimedOut at /r/unicast.rs:686. Hint: increase the \
                 system open file limit.";
        assert_eq!(is_refusal(target, w).as_deref(), Some("TimedOut"));
        assert_eq!(is_refusal("zenoh_link_tcp::unicast", w), None);
        assert_eq!(
            is_refusal(target, "Error getting client cert expiration"),
            None
        );
    }
}
