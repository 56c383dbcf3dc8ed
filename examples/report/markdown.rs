//! `report.md`: the default-settings table (with tether's time at rapier's error), where
//! tether does worst, the growth table, every run, and the scene notes.

use crate::compare::{self, Growth, GROWTH_BAR};
use crate::format::{flag_suffix, fmt_err, fmt_ratio, fmt_time};
use crate::support::{self, EngineKind, Scene, Settings};
use crate::{host, Options, Row};
use std::fmt::Write as _;

/// A scene's tether and rapier default rows with its badness score (see [`compare::badness`]).
type Scored<'a> = (f64, &'a Scene, &'a Row, &'a Row);

/// The whole Markdown report.
pub fn markdown(
    rows: &[Row],
    scenes: &[Scene],
    elapsed: f64,
    o: &Options,
    load: (&str, &str),
) -> String {
    let mut s = String::new();
    header(&mut s, elapsed, o, load);
    let scored = defaults_table(&mut s, rows, scenes);
    worst(&mut s, scored);
    growth_table(&mut s, rows, &compare::growth_pairs(scenes, o.size));
    every_run(&mut s, rows);
    scene_notes(&mut s, scenes);
    s
}

/// Title and how the numbers were measured.
fn header(s: &mut String, elapsed: f64, o: &Options, load: (&str, &str)) {
    let _ = writeln!(s, "# tether vs rapier: error against run time\n");
    let _ = writeln!(
        s,
        "Measured {} on {}; release build; each time is the median over {} run(s) of the mean wall time of one `step` call, each engine's default settings over {}; the runs of all settings of a scene are interleaved, and then the two engines' default runs one after the other, so a busy machine slows both engines alike. \
         Sleeping off in both engines. The whole report took {:.0} s. Size: {:?}. \
         Load average (1 min) {} at the start, {} at the end: above 1 means other work shared the machine and times are noisier.\n",
        host::date(),
        host::machine(),
        o.repeats,
        crate::default_runs(o.repeats),
        elapsed,
        o.size,
        load.0,
        load.1
    );
}

/// One line per scene at both engines' defaults; returns the scenes scored for [`worst`].
fn defaults_table<'a>(s: &mut String, rows: &'a [Row], scenes: &'a [Scene]) -> Vec<Scored<'a>> {
    let _ = writeln!(s, "## Default settings\n");
    let _ = writeln!(
        s,
        "tether defaults: `{}`; rapier defaults: `{}`. Ratio = tether time / rapier time (above 1: tether is slower). \
         *tether at rapier's error*: the fastest of tether's settings measured on the scene whose main error is at most rapier's default one, \
         with no failure flag (substeps×iterations), and its time over rapier's default time; — if none reaches it.{}\n",
        Settings::default_for(EngineKind::Tether).label(),
        Settings::default_for(EngineKind::Rapier).label(),
        growth_note(scenes)
    );
    let _ = writeln!(s, "| scene | dynamic bodies | joints | tether / step | rapier / step | ratio | main error | tether | rapier | tether at rapier's error | ratio |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|---|---:|---:|---:|---:|");
    let mut scored = Vec::new();
    for scene in scenes {
        let t = compare::default_row(rows, scene.name, EngineKind::Tether);
        let r = compare::default_row(rows, scene.name, EngineKind::Rapier);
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
                scored.push((compare::badness(t, r, scene.main), scene, t, r));
                fmt_ratio(t.seconds_per_step / r.seconds_per_step)
            }
            _ => "—".into(),
        };
        let (matched, matched_ratio) = match (compare::tether_at_rapier_error(rows, scene), r) {
            (Some(m), Some(r)) => {
                let (a, b) = m.settings.numbers();
                (
                    format!("{} ({a}×{b})", fmt_time(m.seconds_per_step)),
                    fmt_ratio(m.seconds_per_step / r.seconds_per_step),
                )
            }
            _ => ("—".into(), "—".into()),
        };
        let _ = writeln!(
            s,
            "| [{}]({}.svg) | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            scene.name,
            scene.name,
            scene.dynamic_count(),
            scene.joints.len(),
            time(t),
            time(r),
            ratio,
            scene.main.label(),
            err(t),
            err(r),
            matched,
            matched_ratio
        );
    }
    scored
}

/// A sentence naming the growth scenes of this run, which only ran at the defaults.
fn growth_note(scenes: &[Scene]) -> String {
    let growth: Vec<&str> = scenes
        .iter()
        .map(|s| s.name)
        .filter(|n| support::GROWTH_SCENES.contains(n))
        .collect();
    if growth.is_empty() {
        String::new()
    } else {
        format!(
            " The growth scenes ({}) ran at the defaults only, so there only tether's default can reach rapier's error.",
            growth.join(", ")
        )
    }
}

/// The three scenes with the highest badness score.
fn worst(s: &mut String, mut scored: Vec<Scored<'_>>) {
    if scored.is_empty() {
        return;
    }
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

/// Each growth pair: both engines' default time per step on the smaller and the larger
/// scene, their ratio, that ratio scaled to 10× the bodies, and whether tether meets the bar.
fn growth_table(s: &mut String, rows: &[Row], pairs: &[Growth]) {
    if pairs.is_empty() {
        return;
    }
    let _ = writeln!(s, "\n## Growth: time for 10× the bodies\n");
    let _ = writeln!(
        s,
        "Each engine at its defaults. Time ratio = time per step on the larger scene / on the smaller. \
         *At 10×* scales it to exactly ten times the bodies, taking time ∝ bodies^k with the pair's own \
         k = ln(time ratio) / ln(body ratio) (the same number when the body ratio is 10; 10 is linear growth). \
         Bar (issue 7): tether ≤ {GROWTH_BAR}× for 10× the bodies.\n"
    );
    let _ = writeln!(
        s,
        "| pair | dynamic bodies | body ratio | tether small | tether large | time ratio | at 10× | rapier small | rapier large | time ratio | at 10× | tether ≤ {GROWTH_BAR}× |"
    );
    let _ = writeln!(
        s,
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"
    );
    for g in pairs {
        let mut cells = Vec::new();
        let mut tether_at_ten = f64::NAN;
        for kind in EngineKind::ALL {
            let (small, large) = g.times(rows, kind);
            let ratio = large / small;
            let at_ten = g.at_ten_times(ratio);
            if kind == EngineKind::Tether {
                tether_at_ten = at_ten;
            }
            cells.push(format!(
                "{} | {} | {} | {}",
                fmt_time(small),
                fmt_time(large),
                fmt_ratio(ratio),
                fmt_ratio(at_ten)
            ));
        }
        let verdict = if !tether_at_ten.is_finite() {
            "—"
        } else if tether_at_ten <= GROWTH_BAR {
            "yes"
        } else {
            "**no**"
        };
        let _ = writeln!(
            s,
            "| {} → {} | {} → {} | {:.1} | {} | {verdict} |",
            g.small,
            g.large,
            g.bodies.0,
            g.bodies.1,
            g.body_ratio(),
            cells.join(" | ")
        );
    }
}

/// Every row: all metrics of every scene × engine × settings.
fn every_run(s: &mut String, rows: &[Row]) {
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
}

/// What each scene is, and how the two engines are paired.
fn scene_notes(s: &mut String, scenes: &[Scene]) {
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
}
