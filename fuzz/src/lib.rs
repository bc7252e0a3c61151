//! Mutation fuzzing of every reader of pour on the stable toolchain (no nightly, no
//! `cargo fuzz`): each [`Target`] starts from valid inputs it makes itself (a transition log, a
//! replay dump, a checkpoint, the shipped configs, wire records), [`mutate`]s them (bit flips,
//! byte overwrites, truncations, splices of two inputs, duplicated ranges and "huge length"
//! words) and feeds the result to the reader. A reader may refuse an input with an error; a
//! panic is a failure, and so is an input it takes longer than the hang limit on (the
//! [`Runner`] counts both and keeps the input).
//!
//! `make fuzz` runs the `fuzz` binary (10⁶ executions unless `FUZZ_ITERATIONS` says otherwise);
//! the suite runs a short pass (`tests/short_run.rs`).
#![warn(missing_docs)]
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

mod targets;
pub use targets::all_targets;

/// One reader under test.
pub trait Target {
    /// Its name (in reports and failure files).
    fn name(&self) -> &'static str;
    /// Valid inputs to mutate.
    fn seeds(&self) -> &[Vec<u8>];
    /// Feeds `data` to the reader. Errors are fine; a panic is a failure.
    fn run(&mut self, data: &[u8]);
}

/// Little-endian words that make length fields huge, negative or zero.
const HUGE: [u64; 6] = [
    u64::MAX,
    u32::MAX as u64,
    i32::MAX as u64,
    0x8000_0000_0000_0000,
    1 << 40,
    0,
];

/// A mutation of `seed` (with `other`, another valid input, for splices): 1 to 4 edits.
pub fn mutate(seed: &[u8], other: &[u8], rng: &mut StdRng) -> Vec<u8> {
    let mut d = seed.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        if d.is_empty() {
            d.push(rng.random());
            continue;
        }
        let at = rng.random_range(0..d.len());
        match rng.random_range(0..8) {
            // Flip one bit.
            0 => d[at] ^= 1 << rng.random_range(0..8),
            // Overwrite a byte with an interesting value.
            1 => d[at] = [0u8, 0xFF, 0x7F, 0x80, b'"', b'\n', b'[', b'0'][rng.random_range(0..8)],
            // Truncate.
            2 => d.truncate(at),
            // Splice: a prefix of this one, the rest of the other.
            3 if !other.is_empty() => {
                let from = rng.random_range(0..other.len());
                d.truncate(at);
                d.extend_from_slice(&other[from..]);
            }
            // A huge (or zero) length word, 4 or 8 bytes.
            4 => {
                let w = HUGE[rng.random_range(0..HUGE.len())].to_le_bytes();
                let n = if rng.random() { 8 } else { 4 };
                for (i, b) in w[..n].iter().enumerate() {
                    if at + i < d.len() {
                        d[at + i] = *b;
                    }
                }
            }
            // Duplicate a range.
            5 => {
                let end = (at + rng.random_range(1..64)).min(d.len());
                let piece = d[at..end].to_vec();
                let to = rng.random_range(0..=d.len());
                d.splice(to..to, piece);
            }
            // Delete a range.
            6 => {
                let end = (at + rng.random_range(1..64)).min(d.len());
                d.drain(at..end);
            }
            // Random bytes over a short range.
            _ => {
                let end = (at + rng.random_range(1..16)).min(d.len());
                for b in &mut d[at..end] {
                    *b = rng.random();
                }
            }
        }
    }
    d
}

/// What a run found, per target and in all.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Inputs fed.
    pub executions: u64,
    /// Panics.
    pub failures: u64,
    /// Inputs that took longer than the hang limit.
    pub hangs: u64,
    /// The slowest execution, ms of wall time.
    pub slowest_ms: f64,
    /// Per target: (name, executions, failures, hangs, slowest ms).
    pub targets: Vec<(String, u64, u64, u64, f64)>,
    /// Where failing inputs were written.
    pub saved: Vec<PathBuf>,
}

impl Report {
    /// As the JSON object `make fuzz` prints last.
    pub fn to_json(&self) -> serde_json::Value {
        let per: serde_json::Map<String, serde_json::Value> = self
            .targets
            .iter()
            .map(|(n, e, f, h, s)| {
                (
                    n.clone(),
                    serde_json::json!({"executions": e, "failures": f, "hangs": h, "slowest_ms": s}),
                )
            })
            .collect();
        serde_json::json!({
            "executions": self.executions,
            "failures": self.failures,
            "hangs": self.hangs,
            "slowest_ms": self.slowest_ms,
            "targets": per,
            "saved": self.saved,
        })
    }
}

/// A progress callback.
pub type Progress = Box<dyn FnMut(&Report)>;

/// CPU time this thread has used (a hang burns CPU; waiting for a busy machine does not).
fn thread_cpu() -> Duration {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime(2) writes the timespec we pass.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) };
    Duration::new(t.tv_sec as u64, t.tv_nsec as u32)
}

/// Runs targets round robin.
pub struct Runner {
    /// Total executions.
    pub iterations: u64,
    /// The generator's seed.
    pub seed: u64,
    /// An execution that uses more CPU time than this counts as a hang (CPU time, so a busy
    /// machine's scheduling does not count).
    pub hang: Duration,
    /// Where failing inputs go (none: not saved).
    pub out: Option<PathBuf>,
    /// Called about every few seconds with the report so far.
    pub progress: Option<Progress>,
}

impl Runner {
    /// Feeds `iterations` mutated inputs to `targets` in turn.
    pub fn run(mut self, targets: &mut [Box<dyn Target>]) -> Report {
        let mut rng = StdRng::seed_from_u64(self.seed);
        let mut report = Report {
            targets: targets
                .iter()
                .map(|t| (t.name().to_owned(), 0, 0, 0, 0.0))
                .collect(),
            ..Report::default()
        };
        // Panics are caught and counted; their messages would flood the output.
        let hook = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        let mut last = Instant::now();
        for i in 0..self.iterations {
            let k = (i % targets.len() as u64) as usize;
            let target = &mut targets[k];
            let seeds = target.seeds();
            let seed = &seeds[rng.random_range(0..seeds.len())];
            let other = &seeds[rng.random_range(0..seeds.len())];
            let input = mutate(seed, other, &mut rng);
            let (start, cpu0) = (Instant::now(), thread_cpu());
            let panicked = catch_unwind(AssertUnwindSafe(|| target.run(&input))).is_err();
            let (took, cpu) = (start.elapsed(), thread_cpu().saturating_sub(cpu0));
            let ms = took.as_secs_f64() * 1e3;
            let row = &mut report.targets[k];
            row.1 += 1;
            row.4 = row.4.max(ms);
            report.executions += 1;
            report.slowest_ms = report.slowest_ms.max(ms);
            let hung = cpu > self.hang;
            if panicked || hung {
                if panicked {
                    row.2 += 1;
                    report.failures += 1;
                } else {
                    row.3 += 1;
                    report.hangs += 1;
                }
                if let Some(dir) = &self.out {
                    let kind = if panicked { "panic" } else { "hang" };
                    let path = dir.join(format!("{}-{kind}-{i}.bin", row.0));
                    if std::fs::create_dir_all(dir).is_ok() && std::fs::write(&path, &input).is_ok()
                    {
                        report.saved.push(path);
                    }
                }
            }
            if let Some(p) = self.progress.as_mut()
                && last.elapsed() >= Duration::from_secs(5)
            {
                last = Instant::now();
                p(&report);
            }
        }
        std::panic::set_hook(hook);
        report
    }
}

/// Replays saved failing inputs (`<target>-<kind>-<n>.bin`) on their targets; returns the
/// files that still panic.
pub fn replay_failures(dir: &Path, targets: &mut [Box<dyn Target>]) -> Vec<PathBuf> {
    let mut still = Vec::new();
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let path = entry.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        let Some(t) = targets
            .iter_mut()
            .find(|t| name.starts_with(&format!("{}-", t.name())))
        else {
            continue;
        };
        let Ok(data) = std::fs::read(&path) else {
            continue;
        };
        if catch_unwind(AssertUnwindSafe(|| t.run(&data))).is_err() {
            still.push(path);
        }
    }
    still
}
