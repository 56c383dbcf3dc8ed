//! One measured run of a scene in one engine: steps it, times only the `step` calls, and
//! feeds every state to the metric tracker.

use super::engine::{build, BodyState, Settings};
use super::metrics::{Geometry, Metrics, Tracker};
use super::scene::Scene;
use std::time::{Duration, Instant};

/// What one run produced.
#[derive(Clone, Debug)]
pub struct RunOutput {
    /// Error metrics.
    pub metrics: Metrics,
    /// Wall time spent inside the engine's `step` calls.
    pub step_time: Duration,
    /// Steps taken.
    pub steps: usize,
}

impl RunOutput {
    /// Mean wall time of one step (s).
    pub fn seconds_per_step(&self) -> f64 {
        if self.steps == 0 {
            f64::NAN
        } else {
            self.step_time.as_secs_f64() / self.steps as f64
        }
    }
}

/// Runs `scene` for its number of steps in the engine `settings` select. Stops early on NaN or
/// on an engine error (recorded in the metrics).
pub fn run(scene: &Scene, geo: &Geometry, settings: &Settings) -> RunOutput {
    let mut engine = match build(scene, settings) {
        Ok(e) => e,
        Err(message) => {
            let metrics = Metrics {
                error: Some(message),
                ..Metrics::default()
            };
            return RunOutput {
                metrics,
                step_time: Duration::ZERO,
                steps: 0,
            };
        }
    };
    let mut states: Vec<BodyState> = Vec::with_capacity(scene.bodies.len());
    engine.read_states(&mut states);
    let mut tracker = Tracker::new(scene, geo, &states);
    let mut step_time = Duration::ZERO;
    let mut steps = 0;
    for step in 1..=scene.steps {
        let t0 = Instant::now();
        let result = engine.step();
        step_time += t0.elapsed();
        steps = step;
        if let Err(message) = result {
            tracker.engine_error(message);
            break;
        }
        engine.read_states(&mut states);
        tracker.observe(step, &states);
        if tracker.is_nan() {
            break;
        }
    }
    RunOutput {
        metrics: tracker.finish(&states),
        step_time,
        steps,
    }
}
