//! The error-versus-run-time report: sweeps each engine's solver settings over every catalog
//! scene, and writes under `target/report/` a CSV (one row per scene × engine × settings), a
//! Markdown table and one log–log SVG plot per scene (main error against time per step).
//! The growth scenes (larger versions of catalog scenes) run at each engine's default settings
//! only, and the Markdown report compares each growth pair's step times.
//!
//! Run: `cargo run --release --example report` (about 20 minutes on 2 cores).
//! Options: `--quick` (small scenes, one repeat: a smoke test), `--scenes a,b`,
//! `--engines tether,rapier`, `--repeats N`, `--out DIR`, `--defaults` (only each engine's
//! default settings: a quick before-and-after check), `--no-growth` (skip the growth scenes).
//! `SCENE_NUDGE=k` in the environment moves every dynamic body by up to 3 µm (a seed): the
//! mean of a chaotic scene's errors over a few seeds says what a change did, where one run's
//! deepest overlap moves by a third with the path the pile happened to take.
//!
//! This file holds the options, the settings swept and the measuring; each output has its own
//! module: `csv.rs`, `markdown.rs` (with the comparisons of `compare.rs`) and `svg.rs`.

#[path = "../../benches/support/mod.rs"]
mod support;

mod compare;
mod csv;
mod format;
mod host;
mod markdown;
mod svg;

use format::{flag_suffix, fmt_err, fmt_time};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::time::Instant;
use support::{EngineKind, Geometry, Metrics, RunOutput, Scene, Settings, Size};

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
        scenes: support::SCENE_NAMES
            .iter()
            .chain(support::GROWTH_SCENES)
            .map(|s| s.to_string())
            .collect(),
        engines: EngineKind::ALL.to_vec(),
        out: target.join("report"),
        defaults_only: false,
    };
    let mut args = std::env::args().skip(1);
    let mut repeats_given = false;
    let mut growth = true;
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
            "--no-growth" => growth = false,
            other => panic!("unknown option {other} (see the top of examples/report/main.rs)"),
        }
    }
    if !growth {
        o.scenes.retain(|n| !is_growth_scene(n));
    }
    if o.size == Size::Small && !repeats_given {
        o.repeats = 1;
    }
    o
}

/// A growth scene: too big for the sweep, run at the defaults only.
fn is_growth_scene(name: &str) -> bool {
    support::GROWTH_SCENES.contains(&name)
}

/// The settings one scene is run with: the sweep, or only the defaults (`--defaults`, and
/// always for a growth scene).
fn settings_for(scene: &Scene, o: &Options) -> Vec<Settings> {
    let defaults_only = o.defaults_only || is_growth_scene(scene.name);
    o.engines
        .iter()
        .flat_map(|&kind| {
            if defaults_only {
                vec![Settings::default_for(kind)]
            } else {
                sweep(kind)
            }
        })
        .collect()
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

/// How many times each engine's default settings run in all (see [`measure_scene`]), when
/// the settings run more than once.
const DEFAULT_REPEATS: usize = 7;

/// How many times the default settings run when every settings runs `repeats` times: a
/// single run (`--quick`, `--repeats 1`) stays single.
pub(crate) fn default_runs(repeats: usize) -> usize {
    if repeats > 1 {
        DEFAULT_REPEATS.max(repeats)
    } else {
        repeats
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
/// machine slows them alike; then each engine's default settings [`DEFAULT_REPEATS`] times
/// in all, one engine's run right after the other's. Metrics come from the first run; later
/// runs only add times.
///
/// The extra runs of the defaults are for the ratios the bars are on: within a round
/// of the sweep the two engines' default runs are a dozen runs apart, and on this shared
/// machine a slow spell of seconds then fell on one of them (a run of the whole report read
/// the mesh bowl's tether step 1.44 ms, the run before 0.87 ms, rapier's alike).
fn measure_scene(scene: &Scene, geo: &Geometry, all: &[Settings], repeats: usize) -> Vec<Row> {
    let mut rows: Vec<Row> = Vec::with_capacity(all.len());
    for round in 0..default_runs(repeats) {
        for (i, settings) in all.iter().enumerate() {
            if round >= repeats && !settings.is_default() {
                continue;
            }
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

fn main() {
    let o = parse_options();
    let started = Instant::now();
    let load_start = host::load_average();
    std::fs::create_dir_all(&o.out).expect("can create the report folder");
    let scenes: Vec<Scene> = o.scenes.iter().map(|n| support::scene(n, o.size)).collect();
    let mut rows = Vec::new();
    for scene in &scenes {
        let geo = Geometry::new(scene);
        let scene_start = Instant::now();
        for row in measure_scene(scene, &geo, &settings_for(scene, &o), o.repeats) {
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
    write("report.csv", csv::csv(&rows, &scenes));
    let load = (load_start.as_str(), host::load_average());
    write(
        "report.md",
        markdown::markdown(&rows, &scenes, elapsed, &o, (load.0, &load.1)),
    );
    for scene in &scenes {
        let mine: Vec<&Row> = rows.iter().filter(|r| r.scene == scene.name).collect();
        write(&format!("{}.svg", scene.name), svg::svg(scene, &mine));
    }
    eprintln!("report written to {} in {:.0} s", o.out.display(), elapsed);
}
