//! Learning curves as PNG files, with no plotting library: line charts drawn into an RGB
//! buffer (axes, ticks, labels from a small embedded bitmap font, a legend) and encoded with
//! `png`. [`learning_curves`] draws a run's (or a benchmark's) training and validation outliers
//! and rewards against episodes from `metrics.csv` files, with the scripted ceiling as a
//! horizontal line.
use std::fs;
use std::path::Path;

use anyhow::{Context, Result};

mod glyphs;

/// One line of a chart.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// (x, y) points, drawn joined in order.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub color: [u8; 3],
    /// How the points are drawn.
    pub style: Style,
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Style {
    /// A thin line through the points.
    Line,
    /// A filled square at each point (validations).
    Squares,
    /// A hollow square at each point (validations cut short: a mean of the episodes run).
    HollowSquares,
}

/// One chart: its series and horizontal reference lines.
#[derive(Debug, Clone, Default)]
pub struct Chart {
    /// Title above the chart.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Series.
    pub series: Vec<Series>,
    /// Horizontal lines (y, label), dashed.
    pub rules: Vec<(f64, String)>,
}

/// Distinct colours for seeds.
pub const PALETTE: [[u8; 3]; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
];

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<u8>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Canvas {
        Canvas {
            w,
            h,
            px: vec![255; w * h * 3],
        }
    }

    fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let i = (y as usize * self.w + x as usize) * 3;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }

    fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), c: [u8; 3], dash: bool) {
        let n = ((x1 - x0).abs().max((y1 - y0).abs()).ceil() as usize).max(1);
        for k in 0..=n {
            if dash && (k / 4) % 2 == 1 {
                continue;
            }
            let t = k as f64 / n as f64;
            self.set(
                (x0 + t * (x1 - x0)).round() as i64,
                (y0 + t * (y1 - y0)).round() as i64,
                c,
            );
        }
    }

    /// A 5-pixel square centred on (x, y), filled or only its outline (7 pixels wide, so it
    /// reads as hollow).
    fn square(&mut self, x: i64, y: i64, c: [u8; 3], hollow: bool) {
        if hollow {
            for d in -3..=3 {
                for (xx, yy) in [
                    (x + d, y - 3),
                    (x + d, y + 3),
                    (x - 3, y + d),
                    (x + 3, y + d),
                ] {
                    self.set(xx, yy, c);
                }
            }
        } else {
            self.rect(x - 2, y - 2, 5, 5, c);
        }
    }

    fn rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: [u8; 3]) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.set(xx, yy, c);
            }
        }
    }

    /// Text with its top-left corner at (x, y); returns its width.
    fn text(&mut self, x: i64, y: i64, s: &str, c: [u8; 3]) -> i64 {
        let mut cx = x;
        for ch in s.chars() {
            let (w, rows) = glyph(ch);
            for (r, bits) in rows.iter().enumerate() {
                for b in 0..8 {
                    if bits >> b & 1 == 1 {
                        self.set(cx + b, y + r as i64, c);
                    }
                }
            }
            cx += w as i64;
        }
        cx - x
    }

    fn encode(&self, path: &Path) -> Result<()> {
        let file =
            fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut e = png::Encoder::new(std::io::BufWriter::new(file), self.w as u32, self.h as u32);
        e.set_color(png::ColorType::Rgb);
        e.set_depth(png::BitDepth::Eight);
        let mut w = e.write_header()?;
        w.write_image_data(&self.px)?;
        Ok(())
    }
}

/// A glyph of the embedded font (κ, μ, σ drawn as k, u, s; '?' for other characters it lacks).
fn glyph(ch: char) -> (u8, [u8; 12]) {
    let ch = match ch {
        'κ' => 'k',
        'μ' => 'u',
        'σ' => 's',
        c => c,
    };
    let code = ch as u32;
    if (32..=126).contains(&code) {
        glyphs::GLYPHS[(code - 32) as usize]
    } else {
        glyphs::GLYPHS[('?' as u32 - 32) as usize]
    }
}

fn text_width(s: &str) -> i64 {
    s.chars().map(|c| glyph(c).0 as i64).sum()
}

/// "Nice" tick steps (1, 2, 5 × 10^k) covering [lo, hi] with about `n` ticks.
fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / n as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * span {
        out.push(if t.abs() < 1e-12 * span { 0.0 } else { t });
        t += step;
    }
    out
}

fn fmt_tick(v: f64) -> String {
    if v.abs() >= 1000.0 || v.fract() == 0.0 {
        format!("{v:.0}")
    } else if (v * 10.0).fract().abs() < 1e-9 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// Draws `charts` stacked vertically into one PNG of `width` × (`height` per chart).
pub fn write_png(path: &Path, charts: &[Chart], width: usize, height: usize) -> Result<()> {
    let mut c = Canvas::new(width, height * charts.len().max(1));
    for (i, chart) in charts.iter().enumerate() {
        draw_chart(
            &mut c,
            chart,
            (i * height) as i64,
            width as i64,
            height as i64,
        );
    }
    c.encode(path)
}

fn draw_chart(c: &mut Canvas, chart: &Chart, top: i64, width: i64, height: i64) {
    let black = [0, 0, 0];
    let grey = [225, 225, 225];
    let (left, right, ctop, bottom) = (60, width - 190, top + 24, top + height - 34);
    let points = chart.series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in points.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    for (y, _) in &chart.rules {
        (y0, y1) = (y0.min(*y), y1.max(*y));
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if y1 - y0 < 1e-9 {
        (y0, y1) = (y0 - 1.0, y1 + 1.0);
    }
    let pad = 0.04 * (y1 - y0);
    let (y0, y1) = (y0 - pad, y1 + pad);
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    let sx = |x: f64| left as f64 + (x - x0) / (x1 - x0) * (right - left) as f64;
    let sy = |y: f64| bottom as f64 - (y - y0) / (y1 - y0) * (bottom - ctop) as f64;
    c.text(left, top + 6, &chart.title, black);
    for t in ticks(y0, y1, 6) {
        let y = sy(t);
        c.line((left as f64, y), (right as f64, y), grey, false);
        let label = fmt_tick(t);
        c.text(left - 6 - text_width(&label), y as i64 - 6, &label, black);
    }
    for t in ticks(x0, x1, 8) {
        let x = sx(t);
        c.line((x, ctop as f64), (x, bottom as f64), grey, false);
        let label = fmt_tick(t);
        c.text(x as i64 - text_width(&label) / 2, bottom + 4, &label, black);
    }
    c.text(
        (left + right) / 2 - text_width(&chart.x_label) / 2,
        bottom + 18,
        &chart.x_label,
        black,
    );
    c.line(
        (left as f64, ctop as f64),
        (left as f64, bottom as f64),
        black,
        false,
    );
    c.line(
        (left as f64, bottom as f64),
        (right as f64, bottom as f64),
        black,
        false,
    );
    let mut legend_y = ctop;
    for (y, label) in &chart.rules {
        c.line((left as f64, sy(*y)), (right as f64, sy(*y)), black, true);
        c.line(
            (right as f64 + 10.0, legend_y as f64 + 6.0),
            (right as f64 + 26.0, legend_y as f64 + 6.0),
            black,
            true,
        );
        c.text(right + 30, legend_y, label, black);
        legend_y += 14;
    }
    for s in &chart.series {
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .map(|&(x, y)| (sx(x), sy(y)))
            .collect();
        let legend = !s.label.is_empty();
        match s.style {
            Style::Line => {
                for w in pts.windows(2) {
                    c.line(w[0], w[1], s.color, false);
                }
                if legend {
                    c.line(
                        (right as f64 + 10.0, legend_y as f64 + 6.0),
                        (right as f64 + 26.0, legend_y as f64 + 6.0),
                        s.color,
                        false,
                    );
                }
            }
            Style::Squares | Style::HollowSquares => {
                let hollow = s.style == Style::HollowSquares;
                for &(x, y) in &pts {
                    c.square(x as i64, y as i64, s.color, hollow);
                }
                if legend {
                    c.square(right + 18, legend_y + 6, s.color, hollow);
                }
            }
        }
        // A series without a label (one of several of the same colour) has no legend entry.
        if legend {
            c.text(right + 30, legend_y, &s.label, black);
            legend_y += 14;
        }
    }
}

/// A run's curves from its `metrics.csv`.
#[derive(Debug, Clone, Default)]
pub struct RunCurves {
    /// (episode, outliers, reward) of each training episode.
    pub training: Vec<(f64, f64, f64)>,
    /// (episode, outliers, reward) of each validation that ran all its episodes.
    pub validation: Vec<(f64, f64, f64)>,
    /// The same of each validation cut short (`val_episodes` below the file's most): the
    /// means of the episodes it ran, which could no longer beat the best.
    pub validation_cut: Vec<(f64, f64, f64)>,
}

/// Reads `metrics.csv` (the columns of `pour_learner::trainer::METRICS_HEADER`; files without
/// the validation columns give no validation points, and without `val_episodes` none cut
/// short).
pub fn read_metrics(path: &Path) -> Result<RunCurves> {
    let text = fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    let (ep, out, rew) = (col("episode"), col("outliers"), col("reward"));
    let (Some(ep), Some(out), Some(rew)) = (ep, out, rew) else {
        anyhow::bail!(
            "{} lacks the episode, outliers or reward column",
            path.display()
        );
    };
    let (vo, vr, vn) = (col("val_outliers"), col("val_reward"), col("val_episodes"));
    let mut curves = RunCurves::default();
    let mut validations = Vec::new();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok());
        let (Some(e), Some(o), Some(r)) = (num(ep), num(out), num(rew)) else {
            continue;
        };
        curves.training.push((e, o, r));
        if let (Some(vo), Some(vr)) = (vo.and_then(num), vr.and_then(num)) {
            validations.push(((e, vo, vr), vn.and_then(num)));
        }
    }
    // A whole validation has the most episodes: the first one of a run is never cut short.
    let whole = validations.iter().filter_map(|v| v.1).fold(0.0, f64::max);
    for (point, episodes) in validations {
        if episodes.is_some_and(|n| n < whole) {
            curves.validation_cut.push(point);
        } else {
            curves.validation.push(point);
        }
    }
    Ok(curves)
}

/// Mean of the last `window` values at each point (the trailing moving average).
pub fn moving_average(points: &[(f64, f64)], window: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(points.len());
    let mut sum = 0.0;
    for (i, &(x, y)) in points.iter().enumerate() {
        sum += y;
        if i >= window {
            sum -= points[i - window].1;
        }
        out.push((x, sum / (i + 1).min(window) as f64));
    }
    out
}

/// Draws the learning curves of `runs` (label, curves) into `path`: training outliers (a
/// 20-episode moving average) and validation outliers, then the same for rewards, with the
/// scripted ceiling's outliers and reward as dashed lines when given.
pub fn learning_curves(
    path: &Path,
    title: &str,
    runs: &[(String, RunCurves)],
    ceiling: Option<(f64, f64)>,
) -> Result<()> {
    let mut charts = [
        Chart {
            title: format!(
                "{title}: outliers per episode (training: 20-episode mean; squares: validation)"
            ),
            x_label: "episode".into(),
            ..Chart::default()
        },
        Chart {
            title: format!(
                "{title}: reward per episode (training: 20-episode mean; squares: validation)"
            ),
            x_label: "episode".into(),
            ..Chart::default()
        },
    ];
    for (i, (label, curves)) in runs.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        for (k, chart) in charts.iter_mut().enumerate() {
            let pick = |v: &[(f64, f64, f64)]| -> Vec<(f64, f64)> {
                v.iter()
                    .map(|p| (p.0, if k == 0 { p.1 } else { p.2 }))
                    .collect()
            };
            chart.series.push(Series {
                label: format!("{label} training"),
                points: moving_average(&pick(&curves.training), 20),
                color,
                style: Style::Line,
            });
            let validations = [
                (&curves.validation, "validation", Style::Squares),
                (
                    &curves.validation_cut,
                    "validation, cut short",
                    Style::HollowSquares,
                ),
            ];
            for (points, name, style) in validations {
                if !points.is_empty() {
                    chart.series.push(Series {
                        label: format!("{label} {name}"),
                        points: pick(points),
                        color,
                        style,
                    });
                }
            }
        }
    }
    if let Some((outliers, reward)) = ceiling {
        charts[0]
            .rules
            .push((outliers, format!("scripted {outliers:.2}")));
        charts[1]
            .rules
            .push((reward, format!("scripted {reward:.0}")));
    }
    write_png(path, &charts, 1100, 380)
}

/// One step of an `actor eval --trace` CSV: simulated time (s), θ (degrees), ω (rad/s) and the
/// objects still in the cup.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceStep {
    /// Episode index.
    pub episode: usize,
    /// Simulated time since the reset, s.
    pub t: f64,
    /// Cup angle, degrees (negative: pouring).
    pub theta_deg: f64,
    /// Rotation speed, rad/s.
    pub omega: f64,
    /// Objects in the cup.
    pub in_cup: f64,
}

/// Reads an `actor eval --trace` CSV (its header names the columns).
pub fn read_trace(path: &Path) -> Result<Vec<TraceStep>> {
    let text = fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .with_context(|| format!("{} has no column {name:?}", path.display()))
    };
    let (e, t, th, om, cup) = (
        col("episode")?,
        col("t_s")?,
        col("theta_deg")?,
        col("omega")?,
        col("in_cup")?,
    );
    let mut out = Vec::new();
    for (n, line) in lines.enumerate().filter(|(_, l)| !l.is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| -> Result<f64> {
            f.get(i).and_then(|v| v.parse().ok()).with_context(|| {
                format!(
                    "{} line {}: column {i} is not a number",
                    path.display(),
                    n + 2
                )
            })
        };
        out.push(TraceStep {
            episode: num(e)? as usize,
            t: num(t)?,
            theta_deg: num(th)?,
            omega: num(om)?,
            in_cup: num(cup)?,
        });
    }
    Ok(out)
}

/// Draws pour profiles: θ, ω and the objects in the cup against simulated time, for the first
/// `episodes` episodes of each trace (label, steps), one colour per trace.
pub fn pour_profiles(
    path: &Path,
    title: &str,
    traces: &[(String, Vec<TraceStep>)],
    episodes: usize,
) -> Result<()> {
    let mut charts = vec![
        Chart {
            title: format!("{title}: cup angle theta (degrees)"),
            x_label: "simulated time (s)".into(),
            ..Chart::default()
        },
        Chart {
            title: format!("{title}: rotation speed omega (rad/s)"),
            x_label: "simulated time (s)".into(),
            ..Chart::default()
        },
        Chart {
            title: format!("{title}: objects in the cup"),
            x_label: "simulated time (s)".into(),
            ..Chart::default()
        },
    ];
    for (i, (label, steps)) in traces.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        for ep in 0..episodes {
            let of = |f: fn(&TraceStep) -> f64| -> Vec<(f64, f64)> {
                steps
                    .iter()
                    .filter(|s| s.episode == ep)
                    .map(|s| (s.t, f(s)))
                    .collect()
            };
            let label = if ep == 0 {
                label.clone()
            } else {
                String::new()
            };
            for (chart, f) in charts.iter_mut().zip([
                (|s: &TraceStep| s.theta_deg) as fn(&TraceStep) -> f64,
                |s: &TraceStep| s.omega,
                |s: &TraceStep| s.in_cup,
            ]) {
                chart.series.push(Series {
                    label: label.clone(),
                    points: of(f),
                    color,
                    style: Style::Line,
                });
            }
        }
    }
    write_png(path, &charts, 900, 300)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 10.0, 5), vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]);
        // A raw step of 0.26 rounds up to 0.5.
        assert_eq!(ticks(-0.37, 1.2, 6), vec![0.0, 0.5, 1.0]);
        assert_eq!(ticks(-3.0, 40.0, 6), vec![0.0, 10.0, 20.0, 30.0, 40.0]);
    }

    #[test]
    fn the_moving_average_trails_over_its_window() {
        let p: Vec<(f64, f64)> = (0..5).map(|i| (i as f64, i as f64)).collect();
        let m = moving_average(&p, 2);
        assert_eq!(
            m.iter().map(|p| p.1).collect::<Vec<_>>(),
            [0.0, 0.5, 1.5, 2.5, 3.5]
        );
    }

    #[test]
    fn metrics_become_a_png_with_the_curves_drawn() {
        let dir = std::env::temp_dir().join(format!("pour-plot-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let csv = pour_common::RunDir::new(&dir).metrics();
        let mut text =
            String::from("episode,outliers,reward,val_outliers,val_reward,val_episodes\n");
        for e in 1..=60 {
            // The validation at episode 40 stopped after 3 of its 20 episodes.
            let v = match e {
                40 => "4.5,-100,3".to_string(),
                _ if e % 20 == 0 => format!("{},{},20", 1.0, 300.0),
                _ => ",,".into(),
            };
            text += &format!("{e},{},{},{v}\n", 60 - e, 10 * e);
        }
        fs::write(&csv, text).unwrap();
        let curves = read_metrics(&csv).unwrap();
        assert_eq!(curves.training.len(), 60);
        assert_eq!(curves.validation, [(20.0, 1.0, 300.0), (60.0, 1.0, 300.0)]);
        assert_eq!(curves.validation_cut, [(40.0, 4.5, -100.0)]);
        let png = pour_common::RunDir::new(&dir).curves();
        learning_curves(
            &png,
            "test",
            &[("seed 0".into(), curves)],
            Some((0.34, 497.0)),
        )
        .unwrap();
        let decoder = png::Decoder::new(std::io::BufReader::new(fs::File::open(&png).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (1100, 760));
        // The first seed's colour is on the canvas (its curves were drawn).
        let blue = PALETTE[0];
        assert!(buf.chunks(3).any(|p| p == blue));
        // The cut-short validation is a hollow square: somewhere a blue pixel has white at
        // 3 pixels to either side, which neither a filled square nor a line leaves.
        let w = info.width as usize;
        let at = |x: usize, y: usize| &buf[(y * w + x) * 3..(y * w + x) * 3 + 3];
        let hollow = (3..info.height as usize - 3).any(|y| {
            (3..w - 3).any(|x| {
                at(x, y) == blue
                    && at(x, y + 3) == blue
                    && at(x, y - 3) == blue
                    && at(x + 3, y) == [255, 255, 255]
                    && at(x - 3, y) == [255, 255, 255]
            })
        });
        assert!(hollow, "no hollow square drawn");
        fs::remove_dir_all(&dir).unwrap();
    }
    #[test]
    fn a_trace_becomes_profiles_and_a_bad_one_names_its_line() {
        let dir = std::env::temp_dir().join(format!("pour-trace-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let csv = dir.join("trace.csv");
        let mut text = String::from(
            "episode,step,t_s,theta_deg,omega,dy,dz,in_cup,in_box,outliers,cam2_sum\n",
        );
        for ep in 0..2 {
            for step in 0..30 {
                let t = step as f64 / 6.0;
                text += &format!(
                    "{ep},{step},{t},{},-0.4,0.1,0.2,{},0,0,\n",
                    -22.9 * t,
                    (30 - step).min(20)
                );
            }
        }
        fs::write(&csv, &text).unwrap();
        let steps = read_trace(&csv).unwrap();
        assert_eq!(steps.len(), 60);
        assert_eq!(steps[31].episode, 1);
        assert!((steps[31].t - 1.0 / 6.0).abs() < 1e-9 && steps[31].in_cup == 20.0);
        let png = dir.join("profiles.png");
        pour_profiles(&png, "test", &[("a".into(), steps)], 2).unwrap();
        let bytes = fs::read(&png).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        // 3 charts of 300 px, 900 px wide.
        let (w, h) = (
            u32::from_be_bytes(bytes[16..20].try_into().unwrap()),
            u32::from_be_bytes(bytes[20..24].try_into().unwrap()),
        );
        assert_eq!((w, h), (900, 900));
        fs::write(&csv, text.replace("0,5,0.8333", "0,5,x")).unwrap();
        let e = read_trace(&csv).unwrap_err().to_string();
        assert!(e.contains("line 7"), "{e}");
        fs::remove_dir_all(&dir).unwrap();
    }
}
