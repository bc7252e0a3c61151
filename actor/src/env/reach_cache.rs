//! The reach table ([`super::reach::Reach`]) computed once per configuration and binary, then
//! reused: building it is a third of a short run's instructions (~0.8 s of a process's first
//! environment, `docs/results.md`), and every `actor validate` process, every job thread of
//! `actor eval` and `actor baseline`, and every actor builds the same one.
//!
//! Two levels, both exact (the table is stored as the f32 bits it was computed with):
//! - in the process, a table per key, shared by every environment built after the first;
//! - on disk, one small text file per key in `$POUR_CACHE_DIR`, else `$XDG_CACHE_HOME/pour`, else
//!   `$HOME/.cache/pour` (`POUR_CACHE_DIR=off`: none). The file names its whole key: the
//!   configuration the table depends on, the cache format and the executable that computed it
//!   (its path, size and modification time), so a rebuilt binary, whose reach code may have
//!   changed, never reads an older binary's table. A file that does not match or does not parse
//!   is recomputed and replaced; one that cannot be written leaves the cache to the process.
//!   The 64 newest tables are kept (~100 kB each).
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use super::reach::Reach;

/// Bumped when the file's layout changes.
const FORMAT: &str = "pour reach table, format 1";

/// The table for `key` (every input of the computation, written out exactly), from the cache
/// or from `compute`, which then fills the cache.
pub(super) fn cached<E>(key: &str, compute: impl FnOnce() -> Result<Reach, E>) -> Result<Reach, E> {
    static MEMO: OnceLock<Mutex<Vec<(String, Reach)>>> = OnceLock::new();
    let memo = MEMO.get_or_init(Mutex::default);
    let lock = || memo.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some((_, reach)) = lock().iter().find(|(k, _)| k == key) {
        return Ok(reach.clone());
    }
    let full = format!("{FORMAT}\n{}\n{key}", executable());
    let reach = on_disk(dir().as_deref(), &full, compute)?;
    lock().push((key.to_owned(), reach.clone()));
    Ok(reach)
}

/// The table for `full` (the whole key) from its file in `dir`, or from `compute`, which then
/// writes the file.
fn on_disk<E>(
    dir: Option<&Path>,
    full: &str,
    compute: impl FnOnce() -> Result<Reach, E>,
) -> Result<Reach, E> {
    let file = dir.map(|d| d.join(format!("reach-{:016x}.txt", fnv1a(full))));
    if let Some(reach) = file.as_deref().and_then(|f| load(f, full)) {
        return Ok(reach);
    }
    let reach = compute()?;
    if let Some(f) = &file {
        // A cache that cannot be written is only slower.
        if store(f, full, &reach).is_ok() {
            prune(f.parent().unwrap_or(Path::new(".")));
        }
    }
    Ok(reach)
}

/// Tables kept at most: every rebuilt binary writes new ones, so the oldest go.
const KEEP: usize = 64;

/// Removes all but the [`KEEP`] newest tables in `dir`.
fn prune(dir: &Path) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    let mut tables: Vec<(std::time::SystemTime, PathBuf)> = entries
        .flatten()
        .filter(|e| {
            let name = e.file_name();
            let name = name.to_string_lossy();
            name.starts_with("reach-") && name.ends_with(".txt")
        })
        .filter_map(|e| Some((e.metadata().ok()?.modified().ok()?, e.path())))
        .collect();
    if tables.len() > KEEP {
        tables.sort();
        for (_, path) in &tables[..tables.len() - KEEP] {
            let _ = fs::remove_file(path);
        }
    }
}

/// The cache folder, if any.
fn dir() -> Option<PathBuf> {
    match std::env::var_os("POUR_CACHE_DIR") {
        Some(d) if d == "off" => None,
        Some(d) if !d.is_empty() => Some(PathBuf::from(d)),
        _ => std::env::var_os("XDG_CACHE_HOME")
            .filter(|d| !d.is_empty())
            .map(|d| PathBuf::from(d).join("pour"))
            .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache/pour"))),
    }
}

/// The running executable, as its path, size and modification time.
fn executable() -> String {
    let exe = std::env::current_exe().ok();
    let meta = exe.as_ref().and_then(|e| fs::metadata(e).ok());
    let modified = meta
        .as_ref()
        .and_then(|m| m.modified().ok())
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_nanos());
    format!(
        "{:?} {} {modified}",
        exe.unwrap_or_default(),
        meta.map_or(0, |m| m.len())
    )
}

/// FNV-1a, 64 bits: a file name for a key (the file holds the whole key, so a collision is a
/// miss, not a wrong table).
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

fn load(file: &Path, key: &str) -> Option<Reach> {
    let text = fs::read_to_string(file).ok()?;
    let table = text.strip_prefix(key)?.strip_prefix("\n--\n")?;
    Reach::from_text(table)
}

/// Written to a file of its own, then renamed into place: a reader sees a whole file or none.
fn store(file: &Path, key: &str, reach: &Reach) -> std::io::Result<()> {
    fs::create_dir_all(file.parent().unwrap_or(Path::new(".")))?;
    let tmp = file.with_extension(format!("tmp{}", std::process::id()));
    let mut f = fs::File::create(&tmp)?;
    write!(f, "{key}\n--\n{}", reach.to_text())?;
    f.sync_all()?;
    fs::rename(&tmp, file)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(z: f32) -> Reach {
        let row = |z: f32| {
            [z, z + 0.25, f32::MIN_POSITIVE, -0.0]
                .map(|v| format!("{:08x}", v.to_bits()))
                .join(" ")
        };
        let grasp = [0.0f64, 0.1, -1e-300]
            .map(|g| format!("{:016x}", g.to_bits()))
            .join(" ");
        let text = format!(
            "{:08x}\n{grasp}\n{}\n{}\nend\n",
            (-0.3f32).to_bits(),
            row(z),
            row(z / 3.0)
        );
        Reach::from_text(&text).unwrap()
    }

    /// The first call computes and writes; the second reads the same bits back without
    /// computing; another key (another binary or config) and a damaged file compute again.
    #[test]
    fn a_table_is_computed_once_per_key_and_read_back_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let mut computed = 0;
        let mut get = |key: &str, z: f32| {
            on_disk::<()>(Some(dir.path()), key, || {
                computed += 1;
                Ok(table(z))
            })
            .unwrap()
        };
        let first = get("key a", 0.1);
        assert_eq!(get("key a", 0.7), first, "read back, not computed");
        assert_eq!(get("key b", 0.7), table(0.7));
        let file = dir
            .path()
            .join(format!("reach-{:016x}.txt", fnv1a("key a")));
        let text = fs::read_to_string(&file).unwrap();
        fs::write(&file, &text[..text.len() - 9]).unwrap();
        assert_eq!(
            get("key a", 0.2),
            table(0.2),
            "a cut file is computed again"
        );
        assert_eq!(get("key a", 0.9), table(0.2), "and replaced");
        assert_eq!(computed, 3);
        assert!(Reach::from_text("not a table").is_none());
    }

    #[test]
    fn only_the_newest_tables_are_kept() {
        let dir = tempfile::tempdir().unwrap();
        let t0 = std::time::UNIX_EPOCH + std::time::Duration::from_secs(1_000_000);
        for i in 0..KEEP as u64 + 2 {
            let f = fs::File::create(dir.path().join(format!("reach-{i}.txt"))).unwrap();
            f.set_modified(t0 + std::time::Duration::from_secs(i))
                .unwrap();
        }
        fs::write(dir.path().join("other.txt"), "").unwrap();
        prune(dir.path());
        let left = |name: &str| dir.path().join(name).exists();
        assert!(
            !left("reach-0.txt") && !left("reach-1.txt"),
            "the two oldest go"
        );
        assert!(left("reach-2.txt") && left(&format!("reach-{}.txt", KEEP + 1)));
        assert!(left("other.txt"), "only tables are pruned");
    }

    #[test]
    fn names_are_stable_and_differ() {
        assert_eq!(fnv1a(""), 0xcbf2_9ce4_8422_2325);
        assert_ne!(fnv1a("a"), fnv1a("b"));
    }
}
