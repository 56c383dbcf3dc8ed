//! Sleeping: one step of the settled 820-box pyramid of the catalog, awake and asleep.
//!
//! The pyramid is built and stepped (sleeping on) until every box sleeps; that settled world
//! is then timed two ways, both at tether's default settings: `asleep`, as it is, and
//! `awake`, the same poses with sleeping off (every box integrated, every contact detected
//! and solved). The asleep step must cost at most 5% of the awake one. Run with
//! `cargo bench --bench sleep`.
//!
//! The pyramid settles at the defaults (2 biased and 2 relax passes per substep: its boxes
//! move at under 1.2 mm/s from 6 s on). With the passes of before, 1 biased and 3 relax, it
//! never came to rest: its boxes still moved at 0.2–0.5 m/s after 20 s while it spread by
//! 1.4 m, and this benchmark settled it at 8 substeps.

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
    world.set_config(WorldConfig { sleeping: true, ..defaults }).expect("valid settings");
    let dynamic = scene.dynamic_count();
    for steps in 1..=3600 {
        world.step(scene.dt).expect("the world steps");
        if world.sleeping_body_count() == dynamic {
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
