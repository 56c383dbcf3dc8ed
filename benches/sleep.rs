//! Sleeping: one step of the settled 820-box pyramid of the catalog, awake and asleep.
//!
//! The pyramid is built and stepped (sleeping on) until every box sleeps; that settled world
//! is then timed two ways, both at tether's default settings: `asleep`, as it is, and
//! `awake`, the same poses with sleeping off (every box integrated, every contact detected
//! and solved). The asleep step must cost at most 5% of the awake one. Run with
//! `cargo bench --bench sleep`.
//!
//! The pyramid settles at 8 substeps: at the default 4 it never comes to rest (measured: its
//! boxes still move at 0.2–0.5 m/s after 20 s while it spreads by 1.4 m; at 8 substeps they
//! are below 2 mm/s after 9 s, as with 4 substeps and 4 iterations or 6 relax passes), so it
//! would never fall asleep.

mod support;

use criterion::{criterion_group, criterion_main, Criterion};
use std::time::Duration;
use support::tether_engine::TetherEngine;
use support::{scene, EngineKind, Settings, Size};
use tether::{World, WorldConfig};

/// The settled pyramid, every box asleep, and the steps it took to get there.
pub fn settled_pyramid() -> (World, usize) {
    let scene = scene("pyramid_820", Size::Full);
    let mut engine = TetherEngine::new(&scene, &Settings::default_for(EngineKind::Tether)).expect("the scene builds");
    let world = engine.world_mut();
    let defaults = *world.config();
    world.set_config(WorldConfig { sleeping: true, substeps: 8, ..defaults }).expect("valid settings");
    let dynamic = scene.dynamic_count();
    for steps in 1..=3600 {
        world.step(scene.dt).expect("the world steps");
        if world.sleeping_body_count() == dynamic {
            // Back to the defaults (with sleeping): nothing wakes.
            world.set_config(WorldConfig { sleeping: true, ..defaults }).expect("valid settings");
            return (world.clone(), steps);
        }
    }
    panic!("the pyramid did not fall asleep in 60 s: {} of {dynamic} boxes asleep", world.sleeping_body_count());
}

fn sleep_benches(c: &mut Criterion) {
    let (asleep, settled_after) = settled_pyramid();
    let dt = 1.0 / 60.0;
    let mut awake = asleep.clone();
    let config = WorldConfig { sleeping: false, ..*awake.config() };
    awake.set_config(config).expect("valid settings");
    println!("pyramid_820 asleep after {settled_after} steps ({:.1} s)", settled_after as f32 * dt);
    let mut group = c.benchmark_group("pyramid_820_settled");
    let mut w = awake.clone();
    group.bench_function("awake", |b| b.iter(|| w.step(dt).expect("steps")));
    let mut w = asleep.clone();
    group.bench_function("asleep", |b| {
        b.iter(|| {
            w.step(dt).expect("steps");
            assert_eq!(w.stats().awake_bodies, 0, "the pyramid stays asleep");
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    targets = sleep_benches
}
criterion_main!(benches);
