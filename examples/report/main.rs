//! The error-versus-run-time report: sweeps each engine's solver settings over every catalog
//! scene, and writes under `target/report/` a CSV (one row per scene × engine × settings), a
//! Markdown table and one log–log SVG plot per scene (main error against time per step).
//!
//! Run: `cargo run --release --example report` (about 10 minutes on 2 cores).
//! Options: `--quick` (small scenes, one repeat: a smoke test), `--scenes a,b`,
//! `--engines tether,rapier`, `--repeats N`, `--out DIR`, `--defaults` (only each engine's
//! default settings: a quick before-and-after check).

#[path = "../../benches/support/mod.rs"]
mod support;

use std::fmt::Write as _;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::time::Instant;
use support::{EngineKind, Geometry, MainMetric, Metrics, RunOutput, Scene, Settings, Size};

/// The settings swept for one engine: its defaults first, then the grid.
fn sweep(kind: EngineKind) -> Vec<Settings> {
    let default = Settings::default_for(kind);
    // (substeps or rapier solver iterations, iterations or rapier PGS iterations)
    let grid: Vec<(usize, usize)> = vec![
        (1, 1),
        (2, 1),
        (4, 1),
        (8, 1),
        (16, 1),
        (1, 4),
        (2, 2),
        (4, 2),
        (8, 2),
    ];
    let mut list = vec![default];
    for (a, b) in grid {
        let s = match kind {
            EngineKind::Tether => Settings::Tether {
                substeps: a as u32,
                iterations: b as u32,
            },
            EngineKind::Rapier => Settings::Rapier {
                solver_iterations: a,
                pgs_iterations: b,
            },
        };
        if !list.contains(&s) {
            list.push(s);
        }
    }
    list
}

/// Command-line options.
struct Options {
    size: Size,
    repeats: usize,
    scenes: Vec<String>,
    engines: Vec<EngineKind>,
    out: PathBuf,
    /// Only each engine's default settings (a quick before/after check).
    defaults_only: bool,
}

fn parse_options() -> Options {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target"));
    let mut o = Options {
        size: Size::Full,
        repeats: 3,
        scenes: support::SCENE_NAMES.iter().map(|s| s.to_string()).collect(),
        engines: EngineKind::ALL.to_vec(),
        out: target.join("report"),
        defaults_only: false,
    };
    let mut args = std::env::args().skip(1);
    let mut repeats_given = false;
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| panic!("{a} needs a value"));
        match a.as_str() {
            "--quick" => o.size = Size::Small,
            "--repeats" => {
                o.repeats = value().parse().expect("--repeats N");
                repeats_given = true;
            }
            "--scenes" => o.scenes = value().split(',').map(str::to_string).collect(),
            "--engines" => {
                o.engines = value()
                    .split(',')
                    .map(|e| match e {
                        "tether" => EngineKind::Tether,
                        "rapier" => EngineKind::Rapier,
                        other => panic!("unknown engine {other}"),
                    })
                    .collect()
            }
            "--out" => o.out = PathBuf::from(value()),
            "--defaults" => o.defaults_only = true,
            other => panic!("unknown option {other} (see the top of examples/report.rs)"),
        }
    }
    if o.size == Size::Small && !repeats_given {
        o.repeats = 1;
    }
    o
}

/// One row of the report.
struct Row {
    scene: &'static str,
    settings: Settings,
    /// Median over the repeats of the mean step time (s).
    seconds_per_step: f64,
    /// Every repeat's mean step time (s).
    all_seconds: Vec<f64>,
    metrics: Metrics,
    /// Later repeats gave other metrics than the first (the engine is not deterministic).
    differs: bool,
}

fn run_guarded(scene: &Scene, geo: &Geometry, settings: &Settings) -> RunOutput {
    match catch_unwind(AssertUnwindSafe(|| support::run(scene, geo, settings))) {
        Ok(out) => out,
        Err(panic) => {
            let message = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic".into());
            RunOutput {
                metrics: Metrics {
                    error: Some(format!("panicked: {message}")),
                    ..Metrics::default()
                },
                step_time: std::time::Duration::ZERO,
                steps: 0,
            }
        }
    }
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        values[n / 2]
    } else {
        0.5 * (values[n / 2 - 1] + values[n / 2])
    }
}

/// Runs every settings of one scene `repeats` times, round-robin (all settings once, then
/// all again, ...), so that both engines' runs share the same stretch of time and a busy
/// machine slows them alike. Metrics come from the first run; later runs only add times.
fn measure_scene(scene: &Scene, geo: &Geometry, all: &[Settings], repeats: usize) -> Vec<Row> {
    let mut rows: Vec<Row> = Vec::with_capacity(all.len());
    for round in 0..repeats {
        for (i, settings) in all.iter().enumerate() {
            if round == 0 {
                let first = run_guarded(scene, geo, settings);
                rows.push(Row {
                    scene: scene.name,
                    settings: *settings,
                    seconds_per_step: f64::NAN,
                    all_seconds: vec![first.seconds_per_step()],
                    metrics: first.metrics,
                    differs: false,
                });
            } else if rows[i].metrics.steps_run > 0 {
                // A run that failed to start or panicked is not worth repeating.
                let again = run_guarded(scene, geo, settings);
                rows[i].differs |= again.metrics != rows[i].metrics;
                rows[i].all_seconds.push(again.seconds_per_step());
            }
        }
    }
    for r in &mut rows {
        let mut sorted = r.all_seconds.clone();
        r.seconds_per_step = median(&mut sorted);
    }
    rows
}

fn opt(v: Option<f32>) -> String {
    v.map_or(String::new(), |x| format!("{x:.6e}"))
}

fn csv(rows: &[Row], scenes: &[Scene]) -> String {
    let mut s = String::from(
        "scene,engine,settings,substeps_or_solver_iterations,iterations_or_pgs_iterations,default,\
         bodies,joints,dt,steps,steps_run,ms_per_step,ms_per_step_min,ms_per_step_max,repeats,\
         main_metric,main_error,max_penetration,mean_penetration,max_penetration_run,\
         max_joint_violation,mean_joint_violation,rest_drift,rest_jitter,energy_drift,energy_final,\
         intrusion,separation_time,max_speed,tunnelled,exploded,nan,nondeterministic,error\n",
    );
    for r in rows {
        let scene = scenes
            .iter()
            .find(|s| s.name == r.scene)
            .expect("row of a known scene");
        let m = &r.metrics;
        let (a, b) = r.settings.numbers();
        let min = r.all_seconds.iter().copied().fold(f64::INFINITY, f64::min);
        let max = r
            .all_seconds
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        let _ = writeln!(
            s,
            "{},{},{},{a},{b},{},{},{},{},{},{},{:.6},{:.6},{:.6},{},{:?},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{},{},{},{},{:.6e},{},{},{},{},\"{}\"",
            r.scene,
            r.settings.kind().name(),
            r.settings.label(),
            r.settings.is_default(),
            scene.bodies.len(),
            scene.joints.len(),
            scene.dt,
            scene.steps,
            m.steps_run,
            r.seconds_per_step * 1e3,
            min * 1e3,
            max * 1e3,
            r.all_seconds.len(),
            scene.main,
            m.value(scene.main),
            m.max_penetration,
            m.mean_penetration,
            m.max_penetration_run,
            m.max_joint_violation,
            m.mean_joint_violation,
            m.rest_drift,
            m.rest_jitter,
            opt(m.energy_drift),
            opt(m.energy_final),
            opt(m.intrusion),
            opt(m.separation_time),
            m.max_speed,
            m.tunnelled,
            m.exploded,
            m.nan,
            r.differs,
            m.error.clone().unwrap_or_default().replace('"', "'"),
        );
    }
    s
}

fn fmt_time(seconds: f64) -> String {
    if !seconds.is_finite() {
        "—".into()
    } else if seconds < 1e-3 {
        format!("{:.1} µs", seconds * 1e6)
    } else {
        format!("{:.2} ms", seconds * 1e3)
    }
}

fn fmt_err(v: f32) -> String {
    if v.is_nan() {
        "NaN".into()
    } else if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.2e}")
    }
}

fn flag_suffix(m: &Metrics) -> String {
    let f = m.flags();
    if f.is_empty() {
        String::new()
    } else {
        format!(" **{f}**")
    }
}

/// Machine description from /proc/cpuinfo and the core count.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cpu}, {cores} cores available (runs single-threaded)")
}

/// Today's UTC date from the system clock.
fn date() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let days = (secs / 86_400) as i64;
    // Civil-from-days (proleptic Gregorian).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    format!("{y:04}-{m:02}-{d:02}")
}

/// How much worse tether is than rapier on a scene at the defaults (log10 of the error
/// ratio plus log10 of the time ratio, +3 for each failure flag only tether has).
fn badness(t: &Row, r: &Row, main: MainMetric) -> f64 {
    let floor = 1e-9f64;
    let te = (t.metrics.value(main) as f64).max(floor);
    let re = (r.metrics.value(main) as f64).max(floor);
    let mut score = if te.is_finite() && re.is_finite() {
        (te / re).log10()
    } else {
        3.0
    };
    score += (t.seconds_per_step / r.seconds_per_step).log10();
    if t.metrics.failed() && !r.metrics.failed() {
        score += 3.0;
    }
    score
}

/// The 1-minute load average, to show how busy the machine was.
fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|t| t.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}

fn markdown(
    rows: &[Row],
    scenes: &[Scene],
    elapsed: f64,
    o: &Options,
    load: (&str, &str),
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# tether vs rapier: error against run time\n");
    let _ = writeln!(
        s,
        "Measured {} on {}; release build; each time is the median over {} run(s) of the mean wall time of one `step` call; the runs of all settings of a scene are interleaved, so a busy machine slows both engines alike. \
         Sleeping off in both engines. The whole report took {:.0} s. Size: {:?}. \
         Load average (1 min) {} at the start, {} at the end: above 1 means other work shared the machine and times are noisier.\n",
        date(),
        machine(),
        o.repeats,
        elapsed,
        o.size,
        load.0,
        load.1
    );
    let find = |scene: &str, kind: EngineKind| {
        rows.iter()
            .find(|r| r.scene == scene && r.settings.kind() == kind && r.settings.is_default())
    };
    let _ = writeln!(s, "## Default settings\n");
    let _ = writeln!(
        s,
        "tether defaults: `{}`; rapier defaults: `{}`. Ratio = tether time / rapier time (above 1: tether is slower).\n",
        Settings::default_for(EngineKind::Tether).label(),
        Settings::default_for(EngineKind::Rapier).label()
    );
    let _ = writeln!(s, "| scene | dynamic bodies | joints | tether / step | rapier / step | ratio | main error | tether | rapier |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---|---:|---:|");
    let mut scored = Vec::new();
    for scene in scenes {
        let t = find(scene.name, EngineKind::Tether);
        let r = find(scene.name, EngineKind::Rapier);
        let time = |x: Option<&Row>| x.map_or("—".into(), |x| fmt_time(x.seconds_per_step));
        let err = |x: Option<&Row>| {
            x.map_or("—".into(), |x| {
                format!(
                    "{}{}",
                    fmt_err(x.metrics.value(scene.main)),
                    flag_suffix(&x.metrics)
                )
            })
        };
        let ratio = match (t, r) {
            (Some(t), Some(r)) => {
                scored.push((badness(t, r, scene.main), scene, t, r));
                format!("{:.2}", t.seconds_per_step / r.seconds_per_step)
            }
            _ => "—".into(),
        };
        let _ = writeln!(
            s,
            "| [{}]({}.svg) | {} | {} | {} | {} | {} | {} | {} | {} |",
            scene.name,
            scene.name,
            scene.dynamic_count(),
            scene.joints.len(),
            time(t),
            time(r),
            ratio,
            scene.main.label(),
            err(t),
            err(r)
        );
    }
    if !scored.is_empty() {
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        let _ = writeln!(s, "\n## Where tether does worst (at the defaults)\n");
        let _ = writeln!(
            s,
            "Ranked by log10(tether error / rapier error) + log10(tether time / rapier time), plus 3 for a failure flag only tether has.\n"
        );
        for (score, scene, t, r) in scored.iter().take(3) {
            let _ = writeln!(
                s,
                "- **{}** (score {:.2}): {} {} vs {} for rapier; {} vs {} per step{}.",
                scene.name,
                score,
                scene.main.label(),
                fmt_err(t.metrics.value(scene.main)),
                fmt_err(r.metrics.value(scene.main)),
                fmt_time(t.seconds_per_step),
                fmt_time(r.seconds_per_step),
                if t.metrics.flags().is_empty() {
                    String::new()
                } else {
                    format!("; tether flags: {}", t.metrics.flags())
                }
            );
        }
    }
    let _ = writeln!(s, "\n## Every run\n");
    let _ = writeln!(
        s,
        "Penetration on the final poses (see the note on queries below; jointed pairs excluded); joint violation is the largest over the run, \
         relative to link length (ball: anchor separation; distance: stretch only); drift = largest distance a resting body moved; \
         jitter = largest speed of a resting body in the second half; energy = largest |E(t) − E(0)| over the energy scale; \
         speed = largest body speed.\n"
    );
    let _ = writeln!(
        s,
        "| scene | engine | settings | time / step | penetration max | mean | joint max | drift | jitter | energy | speed | flags |"
    );
    let _ = writeln!(
        s,
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"
    );
    for r in rows {
        let m = &r.metrics;
        let _ = writeln!(
            s,
            "| {} | {} | {}{} | {} | {} | {} | {} | {} | {} | {} | {} | {}{} |",
            r.scene,
            r.settings.kind().name(),
            r.settings.label(),
            if r.settings.is_default() {
                " (default)"
            } else {
                ""
            },
            fmt_time(r.seconds_per_step),
            fmt_err(m.max_penetration),
            fmt_err(m.mean_penetration),
            fmt_err(m.max_joint_violation),
            fmt_err(m.rest_drift),
            fmt_err(m.rest_jitter),
            m.energy_drift.map_or("—".into(), fmt_err),
            fmt_err(m.max_speed),
            m.flags(),
            match (&m.error, m.separation_time, m.intrusion) {
                (Some(e), _, _) => format!(" {e}"),
                (None, Some(t), _) => format!(" separated at {t:.2} s"),
                (None, None, Some(i)) => format!(" intrusion {}", fmt_err(i)),
                _ => String::new(),
            }
        );
    }
    let _ = writeln!(s, "\n## Scenes\n");
    for scene in scenes {
        let _ = writeln!(
            s,
            "- **{}**: {}. dt = {:.4} s, {} steps; explosion above {:.0} m/s.",
            scene.name, scene.description, scene.dt, scene.steps, scene.explode_speed
        );
    }
    let _ = writeln!(
        s,
        "\nPairings: ball joints are rapier `SphericalJoint`s (impulse joints); tether distance constraints are paired with rapier \
         `RopeJoint`s of the same length (rapier has no two-sided distance joint), so only stretching is compared. \
         Jointed bodies collide: {} in both engines (tether `collide_connected`, rapier `contacts_enabled`). \
         fast_projectile: rapier with CCD enabled on the ball (`ccd_enabled(true)`, default `max_ccd_substeps` = 1); tether has no CCD \
         setting and relies on its speculative contacts (`contact_margin` plus the distance a body moves in the step). \
         Sleeping: off in rapier (`can_sleep(false)` on every body); tether has no sleeping, so there is no sleeping row. \
         Both engines get the same masses; inertia follows from the shapes at uniform density. \
         Penetration between two boxes is measured with a separating-axis test of our own and against planes from support points, \
         because parry's box–box query reports false metre-deep overlaps between a 0.01 m and a 100 m box; other pairs use parry's contact query.",
        support::scene::JOINTED_BODIES_COLLIDE
    );
    s
}

/// A log–log plot of the main error against time per step, one polyline per engine.
fn svg(scene: &Scene, rows: &[&Row]) -> String {
    let (w, h) = (760.0f64, 440.0f64);
    let (left, right, top, bottom) = (80.0, 230.0, 40.0, 60.0);
    let pts: Vec<(f64, f64, &Row)> = rows
        .iter()
        .map(|r| {
            (
                r.seconds_per_step * 1e3,
                r.metrics.value(scene.main) as f64,
                *r,
            )
        })
        .filter(|(t, _, _)| t.is_finite() && *t > 0.0)
        .collect();
    let positive: Vec<f64> = pts
        .iter()
        .map(|p| p.1)
        .filter(|e| e.is_finite() && *e > 0.0)
        .collect();
    let min_err = positive.iter().copied().fold(f64::INFINITY, f64::min);
    let max_err = positive.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (min_err, max_err) = if min_err.is_finite() {
        (min_err, max_err)
    } else {
        (1e-9, 1e-8)
    };
    // Zeros are drawn on the bottom edge, a decade below the smallest non-zero error;
    // NaN errors on the top edge, a decade above the largest.
    let has_zero = pts.iter().any(|p| p.1 == 0.0);
    let has_nan = pts.iter().any(|p| !p.1.is_finite());
    let y0 = (min_err.log10().floor() - if has_zero { 1.0 } else { 0.0 })
        .min(max_err.log10().ceil() - 1.0);
    let y1 = max_err.log10().ceil().max(y0 + 1.0) + if has_nan { 1.0 } else { 0.0 };
    let y_of = |e: f64| {
        if e.is_finite() && e > 0.0 {
            e
        } else if e == 0.0 {
            10f64.powf(y0)
        } else {
            10f64.powf(y1)
        }
    };
    let (tmin, tmax) = pts.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.0), b.max(p.0))
    });
    let (tmin, tmax) = if tmin.is_finite() {
        (tmin, tmax)
    } else {
        (1e-3, 1e-2)
    };
    let x0 = tmin.log10().floor();
    let x1 = tmax.log10().ceil().max(x0 + 1.0);
    let px = |t: f64| left + (t.log10() - x0) / (x1 - x0) * (w - left - right);
    let py = |e: f64| h - bottom - (y_of(e).log10() - y0) / (y1 - y0) * (h - top - bottom);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="22" text-anchor="middle" font-size="15">{}: {} vs time per step</text>"#,
        (left + w - right) / 2.0,
        scene.name,
        scene.main.label()
    );
    // Grid: ticks at powers of ten, faint lines at 2..9 times them.
    for k in (x0 as i32)..(x1 as i32) {
        for m in 2..10 {
            let x = px(m as f64 * 10f64.powi(k));
            let _ = writeln!(
                s,
                r##"<line x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{}" stroke="#f0f0f0"/>"##,
                h - bottom
            );
        }
    }
    for k in (y0 as i32)..(y1 as i32) {
        for m in 2..10 {
            let y =
                h - bottom - ((m as f64).log10() + k as f64 - y0) / (y1 - y0) * (h - top - bottom);
            let _ = writeln!(
                s,
                r##"<line x1="{left}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#f0f0f0"/>"##,
                w - right
            );
        }
    }
    for k in (x0 as i32)..=(x1 as i32) {
        let x = px(10f64.powi(k));
        let _ = writeln!(
            s,
            r##"<line x1="{x:.1}" y1="{top}" x2="{x:.1}" y2="{}" stroke="#ddd"/>"##,
            h - bottom
        );
        let _ = writeln!(
            s,
            r#"<text x="{x:.1}" y="{}" text-anchor="middle">1e{k}</text>"#,
            h - bottom + 16.0
        );
    }
    for k in (y0 as i32)..=(y1 as i32) {
        let y = h - bottom - (k as f64 - y0) / (y1 - y0) * (h - top - bottom);
        let _ = writeln!(
            s,
            r##"<line x1="{left}" y1="{y:.1}" x2="{}" y2="{y:.1}" stroke="#ddd"/>"##,
            w - right
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{:.1}" text-anchor="end">1e{k}</text>"#,
            left - 6.0,
            y + 4.0
        );
    }
    let _ = writeln!(
        s,
        r#"<rect x="{left}" y="{top}" width="{}" height="{}" fill="none" stroke="black"/>"#,
        w - left - right,
        h - top - bottom
    );
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">time per step (ms, log)</text>"#,
        (left + w - right) / 2.0,
        h - 18.0
    );
    let _ = writeln!(
        s,
        r#"<text transform="translate(18 {}) rotate(-90)" text-anchor="middle">{} (log)</text>"#,
        (top + h - bottom) / 2.0,
        scene.main.label()
    );
    let colours = [
        (EngineKind::Tether, "#d62728"),
        (EngineKind::Rapier, "#1f77b4"),
    ];
    for (i, (kind, colour)) in colours.iter().enumerate() {
        let mut mine: Vec<&(f64, f64, &Row)> = pts
            .iter()
            .filter(|p| p.2.settings.kind() == *kind)
            .collect();
        mine.sort_by(|a, b| a.0.total_cmp(&b.0));
        let path: Vec<String> = mine
            .iter()
            .map(|p| format!("{:.1},{:.1}", px(p.0), py(p.1)))
            .collect();
        if !path.is_empty() {
            let _ = writeln!(
                s,
                r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="1.5"/>"#,
                path.join(" ")
            );
        }
        for p in &mine {
            let (x, y) = (px(p.0), py(p.1));
            let (a, b) = p.2.settings.numbers();
            if p.2.metrics.failed() {
                let _ = writeln!(
                    s,
                    r#"<path d="M{:.1},{:.1}l8,8m0,-8l-8,8" stroke="{colour}" stroke-width="2"><title>{}: {}</title></path>"#,
                    x - 4.0,
                    y - 4.0,
                    p.2.settings.label(),
                    p.2.metrics.flags()
                );
            } else {
                let r = if p.2.settings.is_default() { 6 } else { 3 };
                let _ = writeln!(
                    s,
                    r#"<circle cx="{x:.1}" cy="{y:.1}" r="{r}" fill="{colour}"><title>{}: {} ms, {:.3e}</title></circle>"#,
                    p.2.settings.label(),
                    p.0,
                    p.1
                );
            }
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}" font-size="9" fill="{colour}">{a}×{b}</text>"#,
                x + 5.0,
                y - 5.0
            );
        }
        let ly = top + 20.0 + 20.0 * i as f64;
        let lx = w - right + 12.0;
        let _ = writeln!(
            s,
            r#"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="{colour}" stroke-width="2"/>"#,
            lx + 20.0
        );
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}">{}</text>"#,
            lx + 26.0,
            ly + 4.0,
            kind.name()
        );
    }
    let notes = [
        "big dot: default settings",
        "labels: tether substeps×iterations,",
        "rapier solver×pgs iterations",
        "×: NaN / exploded / tunnelled",
        "zero: on the bottom edge",
        "NaN: on the top edge",
    ];
    for (i, n) in notes.iter().enumerate() {
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" font-size="10">{n}</text>"#,
            w - right + 8.0,
            top + 80.0 + 14.0 * i as f64
        );
    }
    s.push_str("</svg>\n");
    s
}

fn main() {
    let o = parse_options();
    let started = Instant::now();
    let load_start = load_average();
    std::fs::create_dir_all(&o.out).expect("can create the report folder");
    let scenes: Vec<Scene> = o.scenes.iter().map(|n| support::scene(n, o.size)).collect();
    let mut rows = Vec::new();
    for scene in &scenes {
        let geo = Geometry::new(scene);
        let scene_start = Instant::now();
        let all: Vec<Settings> = o
            .engines
            .iter()
            .flat_map(|&kind| if o.defaults_only { vec![Settings::default_for(kind)] } else { sweep(kind) })
            .collect();
        for row in measure_scene(scene, &geo, &all, o.repeats) {
            eprintln!(
                "{:>16} {:>6} {:<40} {:>10}  {} = {}{}",
                scene.name,
                row.settings.kind().name(),
                row.settings.label(),
                fmt_time(row.seconds_per_step),
                scene.main.label(),
                fmt_err(row.metrics.value(scene.main)),
                flag_suffix(&row.metrics)
            );
            rows.push(row);
        }
        eprintln!(
            "{:>16} done in {:.1} s",
            scene.name,
            scene_start.elapsed().as_secs_f64()
        );
    }
    let elapsed = started.elapsed().as_secs_f64();
    let write = |name: &str, text: String| {
        let path = o.out.join(name);
        std::fs::write(&path, text)
            .unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
    };
    write("report.csv", csv(&rows, &scenes));
    write(
        "report.md",
        markdown(&rows, &scenes, elapsed, &o, (&load_start, &load_average())),
    );
    for scene in &scenes {
        let mine: Vec<&Row> = rows.iter().filter(|r| r.scene == scene.name).collect();
        write(&format!("{}.svg", scene.name), svg(scene, &mine));
    }
    eprintln!("report written to {} in {:.0} s", o.out.display(), elapsed);
}
