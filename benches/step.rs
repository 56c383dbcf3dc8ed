//! Criterion benchmark of one step of every catalog scene, tether and rapier side by side in
//! one group per scene, each engine at its default settings, single-threaded, sleeping off.
//!
//! Two phases per engine: `moving` times steps inside the scene's moving window (bodies
//! falling, swinging, flying apart), `settled` times steps after the scene's settle time.
//! Only the `step` call is timed; building the scene and reaching the window are not.
//! Run with `cargo bench --bench step` (add a scene name after `--` to run one scene).

mod support;

use criterion::{criterion_group, criterion_main, Bencher, BenchmarkId, Criterion};
use std::time::{Duration, Instant};
use support::{build, Engine, EngineKind, Scene, Settings, Size};

/// Times single steps taken between `window.0` and `window.1` steps after the scene starts;
/// when the window runs out the scene is rebuilt (untimed) and brought back to its start.
fn bench_window(b: &mut Bencher, scene: &Scene, settings: &Settings, window: (usize, usize)) {
    let mut live: Option<(Box<dyn Engine>, usize)> = None;
    b.iter_custom(|iters| {
        let mut total = Duration::ZERO;
        for _ in 0..iters {
            if live.as_ref().is_none_or(|(_, taken)| *taken >= window.1) {
                let mut engine = build(scene, settings).expect("the scene builds");
                for _ in 0..window.0 {
                    engine.step().expect("the engine steps");
                }
                live = Some((engine, window.0));
            }
            let (engine, taken) = live.as_mut().expect("built above");
            let t0 = Instant::now();
            engine.step().expect("the engine steps");
            total += t0.elapsed();
            *taken += 1;
        }
        total
    });
}

fn step_benches(c: &mut Criterion) {
    for scene in support::catalog(Size::Full) {
        let mut group = c.benchmark_group(scene.name);
        for kind in EngineKind::ALL {
            let settings = Settings::default_for(kind);
            let phases = [
                ("moving", scene.moving_window),
                ("settled", (scene.settle_steps, usize::MAX)),
            ];
            for (phase, window) in phases {
                group.bench_function(BenchmarkId::new(kind.name(), phase), |b| {
                    bench_window(b, &scene, &settings, window)
                });
            }
        }
        group.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    targets = step_benches
}
criterion_main!(benches);
