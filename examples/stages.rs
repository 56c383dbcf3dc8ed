//! Where one scene's step time goes, stage by stage (tether only), from
//! `World::stats()`: `cargo run --release --example stages -- pyramid`.
//!
//! Environment: `ITER=n` biased passes per substep; `NUDGE=k` moves every
//! dynamic body by a few µm (a seed, for averaging chaotic scenes; see
//! `support::scene::nudge`); `FROM=s`
//! times only the steps from `s` on (a pile at rest); `TO=s` stops before
//! step `s`; `TRACE=1` prints, every
//! `WINDOW` steps (60), the factorisations, Newton steps and time per step,
//! the fastest body and the spins; `RAPIER=1` also steps the scene in
//! rapier at its defaults and prints rapier's own stage counters, which
//! need its timers built in: `cargo run --release --features
//! rapier-profiler --example stages -- pyramid`.

#[path = "../benches/support/mod.rs"]
mod support;

use support::rapier_engine::RapierEngine;
use support::tether_engine::{default_settings, TetherEngine};
use support::{Engine, Size};
use std::time::Duration;

fn main() {
    let names: Vec<String> = std::env::args().skip(1).collect();
    let names = if names.is_empty() { support::SCENE_NAMES.iter().map(|s| s.to_string()).collect() } else { names };
    for name in names {
        let mut scene = support::scene(&name, Size::Full);
        // A seed for runs of a chaotic scene that differ only by a nudge of
        // a few µm per body (`NUDGE=k`, as the report's `SCENE_NUDGE`): their
        // mean cost is what a change to the solver does, not the path one
        // run happened to take.
        if let Some(k) = std::env::var("NUDGE").ok().and_then(|v| v.parse::<u32>().ok()) {
            support::scene::nudge(&mut scene, k);
        }
        let settings = match (std::env::var("ITER").ok().and_then(|v| v.parse().ok()), default_settings()) {
            (Some(iterations), support::Settings::Tether { substeps, .. }) => support::Settings::Tether { substeps, iterations },
            (_, s) => s,
        };
        let mut engine = TetherEngine::new(&scene, &settings).expect("scene builds");
        engine.world_mut().set_profiling(true);
        let mut sum = tether::StageTimes::default();
        let (mut factorizations, mut newton) = (0u64, 0u64);
        // The most manifolds and contact points one step had.
        let (mut most_manifolds, mut most_points) = (0usize, 0usize);
        let trace = std::env::var_os("TRACE").is_some();
        let from: usize = std::env::var("FROM").ok().and_then(|v| v.parse().ok()).unwrap_or(0).min(scene.steps.saturating_sub(1));
        let to: usize = std::env::var("TO").ok().and_then(|v| v.parse().ok()).unwrap_or(scene.steps).clamp(from + 1, scene.steps);
        let window: usize = std::env::var("WINDOW").ok().and_then(|v| v.parse().ok()).unwrap_or(60).max(1);
        let (mut window_f, mut window_n, mut window_t) = (0u64, 0u64, Duration::ZERO);
        for step in 0..to {
            engine.step().expect("step");
            if trace {
                window_f += u64::from(engine.world().stats().joint_factorizations);
                window_n += u64::from(engine.world().stats().joint_newton_steps);
                window_t += engine.world().stats().times.total;
                if (step + 1) % window == 0 {
                    let w = engine.world();
                    let fastest = w.body_handles().filter_map(|h| w.body(h).ok()).map(|b| b.linear_velocity.length()).fold(0.0f32, f32::max);
                    print!("  fastest {fastest:.2} m/s;");
                    let spins: Vec<f32> = w.body_handles().filter_map(|h| w.body(h).ok()).filter(|b| b.kind == tether::BodyKind::Dynamic).map(|b| b.angular_velocity.length()).collect();
                    if std::env::var_os("SPIN").is_some() {
                        for (i, h) in w.body_handles().enumerate() {
                            let b = w.body(h).expect("body");
                            if b.angular_velocity.length() > 1.0 { println!("    body {i}: w {:?} v {:?} y {:.3}", b.angular_velocity, b.linear_velocity, b.position.y); }
                        }
                    }
                    let (most, mean) = (spins.iter().copied().fold(0.0f32, f32::max), spins.iter().sum::<f32>() / spins.len().max(1) as f32);
                    println!("  steps to {:4}: {:.2} factorisations, {:.2} Newton steps, {:.1} µs per step; spin (rad/s) largest {most:.3}, mean {mean:.3}", step + 1, window_f as f64 / window as f64, window_n as f64 / window as f64, window_t.as_secs_f64() * 1e6 / window as f64);
                    (window_f, window_n, window_t) = (0, 0, Duration::ZERO);
                }
            }
            factorizations += u64::from(engine.world().stats().joint_factorizations);
            most_manifolds = most_manifolds.max(engine.world().stats().manifolds);
            most_points = most_points.max(engine.world().stats().contacts);
            newton += u64::from(engine.world().stats().joint_newton_steps);
            if step < from {
                continue;
            }
            let t = engine.world().stats().times;
            sum.broad_phase += t.broad_phase;
            sum.narrow_phase += t.narrow_phase;
            sum.prepare += t.prepare;
            sum.integrate += t.integrate;
            sum.warm_start += t.warm_start;
            sum.solve += t.solve;
            sum.relax += t.relax;
            sum.restitution += t.restitution;
            sum.store += t.store;
            sum.total += t.total;
        }
        let per = |d: Duration| d.as_secs_f64() * 1e6 / (to - from) as f64;
        let s = engine.world().stats();
        println!(
            "{name:>16}: total {:7.1} µs | broad {:6.1} narrow {:6.1} prepare {:6.1} integrate {:6.1} warm {:6.1} solve {:6.1} relax {:6.1} restitution {:5.1} store {:5.1} | {} contacts, {} joints",
            per(sum.total), per(sum.broad_phase), per(sum.narrow_phase), per(sum.prepare), per(sum.integrate),
            per(sum.warm_start), per(sum.solve), per(sum.relax), per(sum.restitution), per(sum.store), s.contacts, s.joints
        );
        println!(
            "  pairs tested {}, pairs {}, manifolds {} (most in a step {most_manifolds}, with {most_points} points); per step {:.2} joint factorisations, {:.2} Newton steps",
            s.pairs_tested,
            s.pairs,
            s.manifolds,
            factorizations as f64 / to as f64,
            newton as f64 / to as f64
        );
        if std::env::var_os("RAPIER").is_some() {
            if cfg!(feature = "rapier-profiler") {
                rapier_stages(&scene, from, to);
            } else {
                println!("          rapier: its stage timers need `--features rapier-profiler`");
            }
        }
    }
}

/// rapier's own counters for the same steps, per step (µs): where the two
/// engines differ stage by stage.
fn rapier_stages(scene: &support::Scene, from: usize, to: usize) {
    let mut engine = RapierEngine::new(scene, &support::rapier_engine::default_settings());
    engine.world_mut().physics_pipeline.counters.enable();
    let names = ["total", "broad", "narrow", "islands", "assembly", "resolution", "ccd"];
    let mut sum = [0.0f64; 7];
    for step in 0..to {
        engine.step().expect("step");
        if step < from {
            continue;
        }
        let c = &engine.world_mut().physics_pipeline.counters;
        let now = [
            c.step_time_ms(),
            c.broad_phase_time_ms(),
            c.narrow_phase_time_ms(),
            c.island_construction_time_ms(),
            c.assembly_time_ms(),
            c.velocity_resolution_time_ms(),
            c.ccd_time_ms(),
        ];
        for (s, t) in sum.iter_mut().zip(now) {
            *s += t * 1e3;
        }
    }
    let line: Vec<String> = names.iter().zip(sum).map(|(n, s)| format!("{n} {:7.1}", s / (to - from) as f64)).collect();
    println!("          rapier: {}", line.join(" "));
    // Its pairs at the end, as tether's line counts them: pairs whose boxes
    // meet, and the manifolds with points.
    let narrow = &engine.world_mut().narrow_phase;
    let pairs = narrow.contact_pairs().count();
    let manifolds: usize = narrow.contact_pairs().map(|p| p.manifolds().iter().filter(|m| !m.points.is_empty()).count()).sum();
    println!("          rapier: pairs {pairs}, manifolds {manifolds}");
}
