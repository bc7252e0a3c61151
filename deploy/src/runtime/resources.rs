//! What a run's processes hold in memory, sampled every [`SAMPLE_EVERY`] into
//! `<run>/resources.csv`: each process's resident set (from `/proc/<pid>/statm`) and the run's
//! shared memory (its files in `/dev/shm`: as allocated, `shm`, and as reserved, their sizes,
//! `shm_reserved`). [`report`] reads the file back: per column, the growth after a warm-up (the
//! soak's figure) and `resources.png`; [`flat`] judges it.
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

/// The run's shared memory in `/dev/shm`, MiB: as allocated (blocks: the pages written so
/// far) and as reserved (the files' sizes: what the segments can ever take).
fn shm_mib(prefix: &RunPrefix) -> (f64, f64) {
    use std::os::unix::fs::MetadataExt;
    let start = format!("pour_{}_", prefix.as_str());
    let (allocated, reserved) = fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&start))
        .filter_map(|e| e.metadata().ok())
        .fold((0.0, 0.0), |(a, r), m| {
            (a + m.blocks() as f64 * 512.0, r + m.size() as f64)
        });
    let mib = (1 << 20) as f64;
    (allocated / mib, reserved / mib)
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
        let mut header = String::from("elapsed_s,shm_mib,shm_reserved_mib,supervisor_mib");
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
        let (shm, shm_reserved) = shm_mib(prefix);
        let mut row = format!(
            "{:.1},{shm:.2},{shm_reserved:.2},{:.1}",
            self.started.elapsed().as_secs_f64(),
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

/// Whether a run's memory stayed flat after the warm-up: every process's resident set grew at
/// most `limit_percent`, and so did the shared memory's reservation. The shared memory's
/// allocated pages are judged against that reservation instead: tmpfs gives a segment's pages
/// as they are first written, so a pool touched further for the first time an hour in grows
/// the allocated figure (issue 37's soak: 1.9 → 2.4 MiB, once) within a reservation that did not
/// change (95 MiB). A file without the reservation (written before it was sampled) judges the
/// allocated pages by the limit like a process.
pub fn flat(growth: &[Growth], limit_percent: f64) -> bool {
    let reserved = growth.iter().find(|g| g.name == "shm_reserved");
    growth.iter().all(|g| match (g.name.as_str(), reserved) {
        ("shm", Some(r)) => g.max_after <= r.at_warmup,
        _ => g.percent() <= limit_percent,
    })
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
    // The shared memory's reservation (~95 MiB) drawn beside its allocated pages (~2 MiB)
    // would flatten them: it goes into the title.
    let reserved = series
        .iter()
        .find(|s| s.label == "shm_reserved")
        .and_then(|s| s.points.last())
        .map(|p| p.1);
    let (shm, rss): (Vec<Series>, Vec<Series>) = series
        .into_iter()
        .filter(|s| s.label != "shm_reserved")
        .partition(|s| s.label == "shm");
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
                title: match reserved {
                    Some(r) => {
                        format!("the run's shared memory, allocated (MiB; {r:.0} MiB reserved)")
                    }
                    None => "the run's shared memory, allocated (MiB)".into(),
                },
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

#[cfg(test)]
mod tests {
    use super::*;

    fn growth(name: &str, at_warmup: f64, max_after: f64) -> Growth {
        Growth {
            name: name.into(),
            at_warmup,
            max_after,
            last: max_after,
        }
    }

    #[test]
    fn a_run_is_flat_when_every_process_and_the_reservation_stay_within_the_limit() {
        let processes = [
            growth("replay", 100.0, 101.5),
            growth("actor-0", 150.0, 150.0),
        ];
        let with = |extra: &[Growth]| [&processes[..], extra].concat();
        // The allocated pages grow 25 % within an unchanged reservation: flat.
        let touched = [growth("shm", 1.9, 2.4), growth("shm_reserved", 95.0, 95.0)];
        assert!(flat(&with(&touched), 2.0));
        // Past the reservation it had at the warm-up, or the reservation itself grows: not.
        assert!(!flat(
            &with(&[growth("shm", 1.9, 96.0), growth("shm_reserved", 95.0, 95.0)]),
            2.0
        ));
        assert!(!flat(
            &with(&[growth("shm", 1.9, 2.0), growth("shm_reserved", 95.0, 97.0)]),
            2.0
        ));
        // A process 2.1 % up: not flat at 2 %, flat at 5 %.
        let grown = with(&[growth("learner", 100.0, 102.1)]);
        assert!(!flat(&grown, 2.0));
        assert!(flat(&grown, 5.0));
        // An older file without the reservation judges the allocated pages like a process.
        assert!(!flat(&with(&[growth("shm", 1.9, 2.4)]), 2.0));
        assert!(flat(&with(&[growth("shm", 1.9, 1.9)]), 2.0));
    }

    #[test]
    fn the_report_reads_the_file_back_per_column() {
        let dir = tempfile::tempdir().unwrap();
        let csv = "elapsed_s,shm_mib,shm_reserved_mib,supervisor_mib,actor-0_mib\n\
                   0.0,1.0,95.0,100.0,150.0\n\
                   300.0,1.9,95.0,100.0,150.0\n\
                   310.0,2.4,95.0,100.5,\n\
                   320.0,2.4,95.0,100.2,151.0\n";
        fs::write(dir.path().join("resources.csv"), csv).unwrap();
        let g = report(dir.path(), 300.0).unwrap();
        let names: Vec<&str> = g.iter().map(|g| g.name.as_str()).collect();
        assert_eq!(names, ["shm", "shm_reserved", "supervisor", "actor-0"]);
        assert_eq!((g[0].at_warmup, g[0].max_after, g[0].last), (1.9, 2.4, 2.4));
        assert_eq!((g[2].max_after, g[2].last), (100.5, 100.2));
        // The empty cell (a process between incarnations) is skipped, not read as 0.
        assert_eq!((g[3].at_warmup, g[3].max_after), (150.0, 151.0));
        assert!(flat(&g, 1.0));
        assert!(!flat(&g, 0.4));
        assert!(dir.path().join("resources.png").exists());
    }
}
