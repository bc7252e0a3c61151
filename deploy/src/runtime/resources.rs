//! What a run's processes hold in memory, sampled every [`SAMPLE_EVERY`] into
//! `<run>/resources.csv`: each process's resident set (from `/proc/<pid>/statm`) and the run's
//! shared memory (its files in `/dev/shm`, as allocated). [`report`] reads the file back: per
//! column, the growth after a warm-up (the soak's figure) and `resources.png`.
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use pour_common::iox::RunPrefix;

use super::procs::Proc;
use crate::plot::{self, Chart, Series, Style};

/// How often a run samples its memory.
pub const SAMPLE_EVERY: Duration = Duration::from_secs(10);

/// Resident set of process `pid`, MiB (None once it is gone).
fn rss_mib(pid: u32) -> Option<f64> {
    let statm = fs::read_to_string(format!("/proc/{pid}/statm")).ok()?;
    let pages: f64 = statm.split_whitespace().nth(1)?.parse().ok()?;
    // SAFETY: sysconf(3) reads a constant of the system.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) } as f64;
    Some(pages * page / (1 << 20) as f64)
}

/// The run's shared memory in `/dev/shm` as allocated (blocks), MiB.
fn shm_mib(prefix: &RunPrefix) -> f64 {
    use std::os::unix::fs::MetadataExt;
    let start = format!("pour_{}_", prefix.as_str());
    fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&start))
        .filter_map(|e| e.metadata().ok())
        .map(|m| m.blocks() as f64 * 512.0)
        .sum::<f64>()
        / (1 << 20) as f64
}

/// Appends samples to `resources.csv`.
pub(super) struct Sampler {
    path: PathBuf,
    names: Vec<String>,
    last: Option<Instant>,
    started: Instant,
}

impl Sampler {
    /// A sampler for `procs` into `<run_dir>/resources.csv` (a new file with its header).
    pub(super) fn new(run_dir: &Path, procs: &[Proc]) -> Result<Sampler> {
        let path = pour_common::RunDir::new(run_dir).resources();
        let names: Vec<String> = procs.iter().map(Proc::name).collect();
        let mut header = String::from("elapsed_s,shm_mib,supervisor_mib");
        for n in &names {
            header += &format!(",{n}_mib");
        }
        fs::write(&path, header + "\n").with_context(|| format!("writing {}", path.display()))?;
        Ok(Sampler {
            path,
            names,
            last: None,
            started: Instant::now(),
        })
    }

    /// Samples when [`SAMPLE_EVERY`] has passed since the last sample.
    pub(super) fn tick(&mut self, procs: &[Proc], prefix: &RunPrefix) -> Result<()> {
        if self.last.is_some_and(|t| t.elapsed() < SAMPLE_EVERY) {
            return Ok(());
        }
        self.last = Some(Instant::now());
        let mut row = format!(
            "{:.1},{:.2},{:.1}",
            self.started.elapsed().as_secs_f64(),
            shm_mib(prefix),
            rss_mib(std::process::id()).unwrap_or(f64::NAN)
        );
        for name in &self.names {
            let rss = procs
                .iter()
                .find(|p| &p.name() == name && p.child.is_some())
                .and_then(|p| rss_mib(p.pid));
            row += &match rss {
                Some(r) => format!(",{r:.1}"),
                None => ",".into(),
            };
        }
        let mut f = fs::OpenOptions::new()
            .append(true)
            .open(&self.path)
            .with_context(|| format!("appending to {}", self.path.display()))?;
        writeln!(f, "{row}")?;
        Ok(())
    }
}

/// One column's growth after the warm-up.
#[derive(Debug, Clone)]
pub struct Growth {
    /// The column (`shm`, `replay`, `actor-3`, …).
    pub name: String,
    /// Its value at the end of the warm-up, MiB.
    pub at_warmup: f64,
    /// The largest value after it, MiB.
    pub max_after: f64,
    /// The last value, MiB.
    pub last: f64,
}

impl Growth {
    /// Growth of the largest value over the warm-up's, %.
    pub fn percent(&self) -> f64 {
        100.0 * (self.max_after - self.at_warmup) / self.at_warmup.max(1e-9)
    }
}

/// Reads `<run_dir>/resources.csv`: every column's growth after `warmup_s`, and
/// `resources.png` drawn beside it.
pub fn report(run_dir: &Path, warmup_s: f64) -> Result<Vec<Growth>> {
    let path = pour_common::RunDir::new(run_dir).resources();
    let text = fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .context("an empty resources.csv")?
        .split(',')
        .collect();
    let mut columns: Vec<Vec<(f64, f64)>> = vec![Vec::new(); header.len()];
    for line in lines {
        let cells: Vec<&str> = line.split(',').collect();
        let Some(t) = cells.first().and_then(|c| c.parse::<f64>().ok()) else {
            continue;
        };
        for (i, c) in cells.iter().enumerate().skip(1) {
            if let Ok(v) = c.parse::<f64>()
                && i < columns.len()
            {
                columns[i].push((t, v));
            }
        }
    }
    let mut out = Vec::new();
    let mut series = Vec::new();
    for (i, name) in header.iter().enumerate().skip(1) {
        let points = &columns[i];
        let name = name.trim_end_matches("_mib").to_owned();
        series.push(Series {
            label: name.clone(),
            points: points.clone(),
            color: plot::PALETTE[(i - 1) % plot::PALETTE.len()],
            style: Style::Line,
        });
        let Some(&(_, at_warmup)) = points.iter().rev().find(|(t, _)| *t <= warmup_s) else {
            continue;
        };
        let after: Vec<f64> = points
            .iter()
            .filter(|(t, _)| *t > warmup_s)
            .map(|p| p.1)
            .collect();
        if let Some(&last) = after.last() {
            out.push(Growth {
                name,
                at_warmup,
                max_after: after.iter().cloned().fold(f64::MIN, f64::max),
                last,
            });
        }
    }
    let (shm, rss): (Vec<Series>, Vec<Series>) = series.into_iter().partition(|s| s.label == "shm");
    plot::write_png(
        &pour_common::RunDir::new(run_dir).resources_plot(),
        &[
            Chart {
                title: "resident memory per process (MiB)".into(),
                x_label: "seconds".into(),
                series: rss,
                rules: Vec::new(),
            },
            Chart {
                title: "the run's shared memory (MiB)".into(),
                x_label: "seconds".into(),
                series: shm,
                rules: Vec::new(),
            },
        ],
        900,
        360,
    )?;
    Ok(out)
}
