//! A run's namespace in iceoryx2, and the node a process joins it with.
use iceoryx2::prelude::*;

use super::Ipc;
use super::error::{NodeError, PrefixError};

/// A run's namespace in iceoryx2: every shared-memory and discovery file of the run starts with
/// `pour_<name>_`, so runs (and parallel tests) never see each other's services.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunPrefix(String);

impl RunPrefix {
    /// Validates a run name for use as a prefix.
    pub fn new(name: &str) -> Result<Self, PrefixError> {
        let ok = !name.is_empty()
            && name.len() <= 48
            && name
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
        if ok {
            Ok(Self(name.to_owned()))
        } else {
            Err(PrefixError::Invalid(name.to_owned()))
        }
    }

    /// A prefix no other live process uses: `tag`, this process id and the time in nanoseconds.
    pub fn unique(tag: &str) -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() % 1_000_000_000_000)
            .unwrap_or(0);
        let tag: String = tag
            .chars()
            .filter(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '_')
            .take(16)
            .collect();
        Self(format!("{tag}_{}_{nanos}", std::process::id()))
    }

    /// The run name.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Removes what iceoryx2 leaves in `/dev/shm` for this prefix after all its nodes are gone
    /// (a small management file per prefix survives even a clean exit). Only call it once no
    /// process of the run is alive; returns how many files this call removed.
    ///
    /// Several processes may clean the same dead run at once (parallel `supervisor start`s each
    /// clean every stale run first): a file another one removed first is not an error.
    pub fn remove_leftovers(&self) -> std::io::Result<usize> {
        let start = format!("pour_{}_", self.0);
        let mut removed = 0;
        for entry in std::fs::read_dir("/dev/shm")? {
            let entry = entry?;
            if entry.file_name().to_string_lossy().starts_with(&start) {
                match std::fs::remove_file(entry.path()) {
                    Ok(()) => removed += 1,
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                    Err(e) => return Err(e),
                }
            }
        }
        Ok(removed)
    }

    /// Takes group and other users' access away from this run's files in `/dev/shm` and
    /// iceoryx2's folder in the temporary directory (iceoryx2 makes a few of them, the node
    /// management segment among them, world-writable whatever the umask says). Every process of a
    /// run is the same user, so owner-only access is all it needs. Returns the files changed.
    pub fn restrict_to_owner(&self) -> std::io::Result<usize> {
        use std::os::unix::fs::PermissionsExt;
        let start = format!("pour_{}_", self.0);
        let mut changed = 0;
        let mut dirs = vec![std::path::PathBuf::from("/dev/shm")];
        let iox_tmp = std::env::temp_dir().join("iceoryx2");
        let mut stack = vec![iox_tmp];
        while let Some(d) = stack.pop() {
            for entry in std::fs::read_dir(&d).into_iter().flatten().flatten() {
                if entry.file_type().is_ok_and(|t| t.is_dir()) {
                    stack.push(entry.path());
                }
            }
            dirs.push(d);
        }
        for dir in dirs {
            for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
                if !entry.file_name().to_string_lossy().starts_with(&start) {
                    continue;
                }
                let Ok(meta) = entry.metadata() else { continue };
                let mode = meta.permissions().mode();
                if mode & 0o077 != 0 {
                    let owner = if meta.is_dir() { 0o700 } else { mode & 0o700 };
                    // A file its process removed since it was listed has nothing left to restrict.
                    match std::fs::set_permissions(
                        entry.path(),
                        std::fs::Permissions::from_mode(owner),
                    ) {
                        Ok(()) => changed += 1,
                        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                        Err(e) => return Err(e),
                    }
                }
            }
        }
        Ok(changed)
    }

    /// The iceoryx2 configuration of this run: the defaults with the run's file prefix.
    pub fn config(&self) -> Result<Config, PrefixError> {
        let mut config = Config::default();
        let prefix = format!("pour_{}_", self.0);
        config.global.prefix =
            FileName::new(prefix.as_bytes()).map_err(|source| PrefixError::FileName {
                prefix: self.0.clone(),
                source,
            })?;
        Ok(config)
    }
}

/// Creates this process's node in the run. `name` appears in `iox2 node list` and in logs.
pub fn node(prefix: &RunPrefix, name: &str) -> Result<Node<Ipc>, NodeError> {
    let node_name = NodeName::new(name).map_err(|source| NodeError::Name {
        name: name.to_owned(),
        source,
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&prefix.config()?)
        .create::<Ipc>()
        .map_err(|source| NodeError::Create {
            name: name.to_owned(),
            source,
        })
}

/// Runs `f` with a node in a run of its own, then removes the run's leftovers (tests).
#[cfg(test)]
pub(crate) fn in_fresh_run(tag: &str, f: impl FnOnce(&RunPrefix, &Node<Ipc>)) {
    let prefix = RunPrefix::unique(tag);
    {
        let node = node(&prefix, tag).unwrap();
        f(&prefix, &node);
    }
    prefix.remove_leftovers().unwrap();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_prefixes_are_validated() {
        assert!(RunPrefix::new("run-1_a").is_ok());
        for bad in ["", "a/b", "a b", "ü", &"x".repeat(49)] {
            assert!(
                matches!(RunPrefix::new(bad), Err(PrefixError::Invalid(_))),
                "{bad:?} accepted"
            );
        }
        let u = RunPrefix::unique("t/e s");
        assert!(RunPrefix::new(u.as_str()).is_ok(), "{u:?}");
        assert_ne!(RunPrefix::unique("t"), RunPrefix::unique("t"));
    }

    /// Parallel `supervisor start`s each clean the same dead run (the CI failure of stop 43:
    /// one of three starts failed with a bare "No such file or directory").
    #[test]
    fn several_cleaners_of_one_dead_run_all_succeed_and_remove_each_file_once() {
        let prefix = RunPrefix::unique("clean");
        let files = 400;
        for i in 0..files {
            std::fs::write(format!("/dev/shm/pour_{}_f{i}", prefix.as_str()), b"x").unwrap();
        }
        let removed: Vec<std::io::Result<usize>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..4)
                .map(|_| s.spawn(|| prefix.remove_leftovers()))
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let mut total = 0;
        for r in removed {
            total += r.expect("a cleaner failed");
        }
        assert_eq!(total, files);
        assert_eq!(prefix.remove_leftovers().unwrap(), 0);
    }
}
