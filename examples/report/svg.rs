//! The `<scene>.svg` plots: main error against time per step on log–log axes, one polyline
//! per engine through its settings, the defaults drawn bigger, failed runs as crosses.

use crate::support::{EngineKind, Scene};
use crate::Row;
use std::fmt::Write as _;

/// Picture size and the margins around the plot area (px); the legend sits in the right one.
const W: f64 = 760.0;
const H: f64 = 440.0;
const LEFT: f64 = 80.0;
const RIGHT: f64 = 230.0;
const TOP: f64 = 40.0;
const BOTTOM: f64 = 60.0;

/// Each engine's colour, in legend order.
const COLOURS: [(EngineKind, &str); 2] = [
    (EngineKind::Tether, "#d62728"),
    (EngineKind::Rapier, "#1f77b4"),
];

/// Lines of the legend's note, below the engines.
const NOTES: [&str; 6] = [
    "big dot: default settings",
    "labels: tether substeps×iterations,",
    "rapier solver×pgs iterations",
    "×: NaN / exploded / tunnelled",
    "zero: on the bottom edge",
    "NaN: on the top edge",
];

/// One run on the plot: time per step (ms), main error, and the row it comes from.
struct Point<'a> {
    ms: f64,
    err: f64,
    row: &'a Row,
}

/// The decades shown on each axis (log10 of the first and last tick) and the mapping from
/// values to pixels.
struct Frame {
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Frame {
    /// Whole decades around every point. Zero errors are drawn on the bottom edge, a decade
    /// below the smallest non-zero error; NaN errors on the top edge, a decade above the largest.
    fn fit(pts: &[Point]) -> Frame {
        let positive = pts
            .iter()
            .map(|p| p.err)
            .filter(|e| e.is_finite() && *e > 0.0);
        let (min_err, max_err) = positive.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), e| {
            (a.min(e), b.max(e))
        });
        let (min_err, max_err) = if min_err.is_finite() {
            (min_err, max_err)
        } else {
            (1e-9, 1e-8)
        };
        let has_zero = pts.iter().any(|p| p.err == 0.0);
        let has_nan = pts.iter().any(|p| !p.err.is_finite());
        let y0 = (min_err.log10().floor() - if has_zero { 1.0 } else { 0.0 })
            .min(max_err.log10().ceil() - 1.0);
        let y1 = max_err.log10().ceil().max(y0 + 1.0) + if has_nan { 1.0 } else { 0.0 };
        let (tmin, tmax) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
            (a.min(p.ms), b.max(p.ms))
        });
        let (tmin, tmax) = if tmin.is_finite() {
            (tmin, tmax)
        } else {
            (1e-3, 1e-2)
        };
        let x0 = tmin.log10().floor();
        let x1 = tmax.log10().ceil().max(x0 + 1.0);
        Frame { x0, x1, y0, y1 }
    }

    /// Pixel column of a time per step (ms).
    fn px(&self, ms: f64) -> f64 {
        LEFT + (ms.log10() - self.x0) / (self.x1 - self.x0) * (W - LEFT - RIGHT)
    }

    /// Pixel row of log10 of an error.
    fn py_log(&self, log_err: f64) -> f64 {
        H - BOTTOM - (log_err - self.y0) / (self.y1 - self.y0) * (H - TOP - BOTTOM)
    }

    /// Pixel row of an error: zero on the bottom edge, NaN or infinite on the top edge.
    fn py(&self, err: f64) -> f64 {
        let shown = if err.is_finite() && err > 0.0 {
            err
        } else if err == 0.0 {
            10f64.powf(self.y0)
        } else {
            10f64.powf(self.y1)
        };
        self.py_log(shown.log10())
    }
}

/// A log–log plot of the main error against time per step, one polyline per engine.
pub fn svg(scene: &Scene, rows: &[&Row]) -> String {
    let pts: Vec<Point> = rows
        .iter()
        .map(|r| Point {
            ms: r.seconds_per_step * 1e3,
            err: r.metrics.value(scene.main) as f64,
            row: r,
        })
        .filter(|p| p.ms.is_finite() && p.ms > 0.0)
        .collect();
    let frame = Frame::fit(&pts);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="22" text-anchor="middle" font-size="15">{}: {} vs time per step</text>"#,
        (LEFT + W - RIGHT) / 2.0,
        scene.name,
        scene.main.label()
    );
    axes(&mut s, &frame, scene.main.label());
    for (i, (kind, colour)) in COLOURS.iter().enumerate() {
        let mut mine: Vec<&Point> = pts
            .iter()
            .filter(|p| p.row.settings.kind() == *kind)
            .collect();
        mine.sort_by(|a, b| a.ms.total_cmp(&b.ms));
        series(&mut s, &frame, &mine, colour);
        legend_entry(&mut s, i, kind.name(), colour);
    }
    for (i, n) in NOTES.iter().enumerate() {
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" font-size="10">{n}</text>"#,
            W - RIGHT + 8.0,
            TOP + 80.0 + 14.0 * i as f64
        );
    }
    s.push_str("</svg>\n");
    s
}

/// Grid (faint lines at 2..9 times each power of ten), ticks and their labels at the powers
/// of ten, the frame and both axis titles.
fn axes(s: &mut String, f: &Frame, error_label: &str) {
    let (x0, x1, y0, y1) = (f.x0 as i32, f.x1 as i32, f.y0 as i32, f.y1 as i32);
    for k in x0..x1 {
        for m in 2..10 {
            let x = f.px(m as f64 * 10f64.powi(k));
            vertical(s, x, "#f0f0f0");
        }
    }
    for k in y0..y1 {
        for m in 2..10 {
            let y = f.py_log((m as f64).log10() + k as f64);
            horizontal(s, y, "#f0f0f0");
        }
    }
    for k in x0..=x1 {
        let x = f.px(10f64.powi(k));
        vertical(s, x, "#ddd");
        let _ = writeln!(
            s,
            r#"<text x="{x:.1}" y="{}" text-anchor="middle">1e{k}</text>"#,
            H - BOTTOM + 16.0
        );
    }
    for k in y0..=y1 {
        let y = f.py_log(k as f64);
        horizontal(s, y, "#ddd");
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{:.1}" text-anchor="end">1e{k}</text>"#,
            LEFT - 6.0,
            y + 4.0
        );
    }
    let _ = writeln!(
        s,
        r#"<rect x="{LEFT}" y="{TOP}" width="{}" height="{}" fill="none" stroke="black"/>"#,
        W - LEFT - RIGHT,
        H - TOP - BOTTOM
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">time per step (ms, log)</text>"#,
        (LEFT + W - RIGHT) / 2.0,
        H - 18.0
    );
    let _ = writeln!(
        s,
        r#"<text transform="translate(18 {}) rotate(-90)" text-anchor="middle">{error_label} (log)</text>"#,
        (TOP + H - BOTTOM) / 2.0
    );
}

/// A grid line across the plot area at pixel column `x`.
fn vertical(s: &mut String, x: f64, colour: &str) {
    let _ = writeln!(
        s,
        r#"<line x1="{x:.1}" y1="{TOP}" x2="{x:.1}" y2="{}" stroke="{colour}"/>"#,
        H - BOTTOM
    );
}

/// A grid line across the plot area at pixel row `y`.
fn horizontal(s: &mut String, y: f64, colour: &str) {
    let _ = writeln!(
        s,
        r#"<line x1="{LEFT}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="{colour}"/>"#,
        W - RIGHT
    );
}

/// One engine's runs, sorted by time: the polyline through them, then a marker for each
/// (a dot, bigger at the defaults; a cross for a failed run) labelled with its settings.
fn series(s: &mut String, f: &Frame, mine: &[&Point], colour: &str) {
    let path: Vec<String> = mine
        .iter()
        .map(|p| format!("{:.1},{:.1}", f.px(p.ms), f.py(p.err)))
        .collect();
    if !path.is_empty() {
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="1.5"/>"#,
            path.join(" ")
        );
    }
    for p in mine {
        let (x, y) = (f.px(p.ms), f.py(p.err));
        let settings = &p.row.settings;
        let (a, b) = settings.numbers();
        if p.row.metrics.failed() {
            let _ = writeln!(
                s,
                r#"<path d="M{:.1},{:.1}l8,8m0,-8l-8,8" stroke="{colour}" stroke-width="2"><title>{}: {}</title></path>"#,
                x - 4.0,
                y - 4.0,
                settings.label(),
                p.row.metrics.flags()
            );
        } else {
            let r = if settings.is_default() { 6 } else { 3 };
            let _ = writeln!(
                s,
                r#"<circle cx="{x:.1}" cy="{y:.1}" r="{r}" fill="{colour}"><title>{}: {} ms, {:.3e}</title></circle>"#,
                settings.label(),
                p.ms,
                p.err
            );
        }
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{:.1}" font-size="9" fill="{colour}">{a}×{b}</text>"#,
            x + 5.0,
            y - 5.0
        );
    }
}

/// The `i`-th engine in the legend: a short line of its colour and its name.
fn legend_entry(s: &mut String, i: usize, name: &str, colour: &str) {
    let ly = TOP + 20.0 + 20.0 * i as f64;
    let lx = W - RIGHT + 12.0;
    let _ = writeln!(
        s,
        r#"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="{colour}" stroke-width="2"/>"#,
        lx + 20.0
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}">{name}</text>"#,
        lx + 26.0,
        ly + 4.0
    );
}
