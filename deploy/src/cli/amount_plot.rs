//! `supervisor amount-plot EVAL.jsonl… --out FILE`: the amount task's error (objects in the box
//! − R) against the request R, one colour per object size, from `actor eval --json` (or
//! `actor baseline --policy amount --json`) episode lines, one chart per file.
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use pour_deploy::plot::{self, Chart, Series, Style};

/// `supervisor amount-plot` arguments.
#[derive(Args, Debug)]
pub struct AmountPlotArgs {
    /// Evaluation outputs with one JSON line per episode (`request`, `in_box`, `side`).
    #[arg(required = true)]
    evals: Vec<PathBuf>,
    /// Title of each file's chart, in order (default: the file names).
    #[arg(long, value_delimiter = ',')]
    labels: Option<Vec<String>>,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
}

/// Draws the charts; refuses files without amount episodes.
pub fn run(a: AmountPlotArgs) -> Result<bool> {
    if let Some(l) = &a.labels
        && l.len() != a.evals.len()
    {
        bail!("--labels has {} names for {} files", l.len(), a.evals.len());
    }
    let mut charts = Vec::new();
    for (i, path) in a.evals.iter().enumerate() {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        // (side mm, request, error) of every episode line with a request.
        let mut points: Vec<(i64, f64, f64)> = Vec::new();
        for line in text.lines().filter(|l| l.trim_start().starts_with('{')) {
            let v: serde_json::Value = serde_json::from_str(line)
                .with_context(|| format!("{}: not JSON: {line}", path.display()))?;
            if let (Some(r), Some(b), Some(s)) = (
                v["request"].as_f64(),
                v["in_box"].as_f64(),
                v["side"].as_f64(),
            ) {
                points.push(((s * 1000.0).round() as i64, r, b - r));
            }
        }
        if points.is_empty() {
            bail!(
                "{} has no amount episodes (lines with request, in_box and side)",
                path.display()
            );
        }
        let mut sides: Vec<i64> = points.iter().map(|p| p.0).collect();
        sides.sort_unstable();
        sides.dedup();
        let title = a.labels.as_ref().map_or_else(
            || {
                path.file_stem()
                    .map_or(path.display().to_string(), |n| n.to_string_lossy().into())
            },
            |l| l[i].clone(),
        );
        let mean = points.iter().map(|p| p.2.abs()).sum::<f64>() / points.len() as f64;
        charts.push(Chart {
            title: format!("{title}: objects in the box - request (mean |error| {mean:.2})"),
            x_label: "request R (objects)".into(),
            series: sides
                .iter()
                .enumerate()
                .map(|(k, side)| Series {
                    label: format!("{side} mm"),
                    points: points
                        .iter()
                        .filter(|p| p.0 == *side)
                        .map(|p| (p.1, p.2))
                        .collect(),
                    color: plot::PALETTE[k % plot::PALETTE.len()],
                    style: Style::Squares,
                })
                .collect(),
            rules: vec![
                (0.0, "exact".into()),
                (1.0, "+1".into()),
                (-1.0, "-1".into()),
            ],
        });
    }
    plot::write_png(&a.out, &charts, 900, 300)?;
    eprintln!("wrote {}", a.out.display());
    Ok(true)
}
