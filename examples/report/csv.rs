//! `report.csv`: one row per scene × engine × settings, every metric in full precision.

use crate::format::opt;
use crate::support::Scene;
use crate::Row;
use std::fmt::Write as _;

/// The CSV text, with its header line.
pub fn csv(rows: &[Row], scenes: &[Scene]) -> String {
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
