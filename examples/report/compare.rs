//! The comparisons the Markdown report draws from the rows: each engine's default row, how
//! much worse tether does than rapier, tether's fastest setting that reaches rapier's error,
//! and how the step time grows with the body count.

use crate::support::{scene, EngineKind, MainMetric, Scene, Size, GROWTH_PAIRS};
use crate::Row;

/// The row of `scene` at `kind`'s default settings, if it was run.
pub fn default_row<'a>(rows: &'a [Row], scene: &str, kind: EngineKind) -> Option<&'a Row> {
    rows.iter()
        .find(|r| r.scene == scene && r.settings.kind() == kind && r.settings.is_default())
}

/// How much worse tether is than rapier on a scene at the defaults (log10 of the error
/// ratio plus log10 of the time ratio, +3 for each failure flag only tether has).
pub fn badness(t: &Row, r: &Row, main: MainMetric) -> f64 {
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

/// Tether's fastest run of `scene`, among every settings measured, whose main error is at most
/// rapier's at its defaults and which has no failure flag; `None` when no run reaches it, or
/// rapier's default run has no finite error to reach.
pub fn tether_at_rapier_error<'a>(rows: &'a [Row], scene: &Scene) -> Option<&'a Row> {
    let rapier = default_row(rows, scene.name, EngineKind::Rapier)?;
    let target = rapier.metrics.value(scene.main);
    if rapier.metrics.steps_run == 0 || !target.is_finite() {
        return None;
    }
    rows.iter()
        .filter(|r| r.scene == scene.name && r.settings.kind() == EngineKind::Tether)
        .filter(|r| !r.metrics.failed() && r.seconds_per_step.is_finite())
        .filter(|r| r.metrics.value(scene.main) <= target)
        .min_by(|a, b| a.seconds_per_step.total_cmp(&b.seconds_per_step))
}

/// One growth pair: a smaller and a larger catalog scene and their dynamic body counts.
pub struct Growth {
    pub small: &'static str,
    pub large: &'static str,
    pub bodies: (usize, usize),
}

/// The step-time bar of issue 7: at most this many times the time for 10× the bodies.
pub const GROWTH_BAR: f64 = 11.0;

impl Growth {
    /// Dynamic bodies of the larger scene over those of the smaller.
    pub fn body_ratio(&self) -> f64 {
        self.bodies.1 as f64 / self.bodies.0 as f64
    }

    /// `kind`'s default time per step on the smaller and the larger scene (s; NaN if not run).
    pub fn times(&self, rows: &[Row], kind: EngineKind) -> (f64, f64) {
        let time =
            |scene: &str| default_row(rows, scene, kind).map_or(f64::NAN, |r| r.seconds_per_step);
        (time(self.small), time(self.large))
    }

    /// The time ratio scaled to exactly 10× the bodies, taking time ∝ bodies^k with the pair's
    /// own k = ln(time ratio) / ln(body ratio). Equal to the time ratio when the body ratio is 10.
    pub fn at_ten_times(&self, time_ratio: f64) -> f64 {
        let k = time_ratio.ln() / self.body_ratio().ln();
        10f64.powf(k)
    }
}

/// The growth pairs of the catalog with at least one scene in `scenes`, in catalog order.
/// Body counts of a scene that was not run come from the catalog at the same `size`.
pub fn growth_pairs(scenes: &[Scene], size: Size) -> Vec<Growth> {
    let bodies = |name: &str| {
        scenes
            .iter()
            .find(|s| s.name == name)
            .map_or_else(|| scene(name, size).dynamic_count(), Scene::dynamic_count)
    };
    let run = |name: &str| scenes.iter().any(|s| s.name == name);
    GROWTH_PAIRS
        .iter()
        .filter(|&&(small, large)| run(small) || run(large))
        .map(|&(small, large)| Growth {
            small,
            large,
            bodies: (bodies(small), bodies(large)),
        })
        .collect()
}
