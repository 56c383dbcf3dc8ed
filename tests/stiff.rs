//! The stiff and extreme cases at full size and default settings, each against the bound a
//! correct simulation must meet: long chains that fold onto themselves for 10 s, large mass
//! ratios, free spin, restitution, tiny bodies. Bounds come from the physics (a rigid joint
//! holds, a free spin keeps its speed, an elastic collision keeps its energy), never from
//! tether's own output. Cases tether does not meet yet are `#[ignore]`d with the numbers
//! measured: `cargo test --test stiff -- --ignored` shows them failing.

#[path = "../benches/support/mod.rs"]
mod support;

use support::{EngineKind, Geometry, Metrics, Settings, Size};

/// Runs the full scene `name` in tether at its defaults; it must stay finite and never be
/// refused.
fn run(name: &str) -> Metrics {
    let scene = support::scene(name, Size::Full);
    let geo = Geometry::new(&scene);
    let out = support::run(&scene, &geo, &Settings::default_for(EngineKind::Tether));
    let m = out.metrics;
    eprintln!("{name}: {m:?}");
    assert_eq!(m.error, None, "{name}: tether refused a step");
    assert!(!m.nan, "{name}: NaN");
    assert!(!m.exploded, "{name}: exploded");
    assert_eq!(m.steps_run, scene.steps, "{name}: the run stopped early");
    m
}

fn holds(name: &str, bound: f32) {
    let m = run(name);
    assert!(
        m.max_joint_violation <= bound,
        "{name}: joints opened by {:.3e} of a link over the run, bound {bound:.0e}",
        m.max_joint_violation
    );
}

/// 500 capsule links on ball joints, released horizontally, 10 s: the free end whips past
/// 150 m/s and the chain folds onto itself (up to 23 contact pairs in a step). Every joint
/// within 1e-3 of a link.
#[test]
fn long_chain_holds_for_10_s() {
    holds("long_chain", 1e-3);
}

/// The same with 1,000 links.
#[test]
fn chain_of_1000_holds_for_10_s() {
    holds("chain_1000", 1e-3);
}

/// The seed's distance constraint: 1,000 balls 0.125 m apart, released horizontally, 10 s.
#[test]
fn distance_chain_of_1000_holds_for_10_s() {
    holds("distance_chain", 1e-3);
}

/// 100 capsule links, 10 s.
#[test]
fn chain_holds_for_10_s() {
    holds("chain", 1e-3);
}

/// A 1:1000 ball on 10 links swinging for 10 s.
#[test]
fn mass_ratio_chain_holds_for_10_s() {
    holds("mass_ratio", 1e-3);
}

/// A box spinning at 1000 rad/s about its axis of largest inertia keeps its speed within 1%:
/// its kinetic energy ½Iω² within 2%.
#[test]
fn free_spin_keeps_its_speed() {
    let m = run("free_spin");
    let drift = m.energy_drift.expect("free_spin has an energy scale");
    assert!(drift <= 0.0199, "energy drifted by {drift:.3e} (speed by about half that)");
}

/// Balls of 5 mm radius resting on the ground overlap it by at most 10% of their radius.
#[test]
fn tiny_spheres_rest_on_the_surface() {
    let m = run("tiny_spheres");
    assert!(m.max_penetration <= 0.1 * 0.005, "overlap {:.3e} m", m.max_penetration);
}

/// A 1:10⁴ bob on 10 point links of the seed's distance constraint, released horizontally,
/// 10 s.
#[test]
fn heavy_bob_holds_for_10_s() {
    holds("heavy_bob", 1e-3);
}

/// The 100-link chain at dt = 0.1 s for 10 s: links fold onto each other and collide.
#[test]
fn big_dt_chain_holds() {
    holds("big_dt", 1e-3);
}

/// Four 1 m boxes of 1, 10, 100, 1000 kg from the bottom up stand, the top sinking ≤ 1 cm.
#[test]
fn heavy_tower_stands() {
    let m = run("heavy_tower");
    assert!(m.rest_drift <= 0.01, "rest drift {:.3e} m", m.rest_drift);
}

/// A 100 kg box on a 1 kg box overlaps it by at most 5 mm.
#[test]
fn heavy_pair_overlap() {
    let m = run("heavy_pair");
    assert!(m.max_penetration <= 0.005, "overlap {:.3e} m", m.max_penetration);
}

/// Newton's cradle at restitution 1 keeps at least 90% of its energy.
#[test]
fn cradle_keeps_its_energy() {
    let m = run("cradle");
    let kept = 1.0 + m.energy_final.expect("cradle has an energy scale");
    assert!(kept >= 0.9, "kept {kept:.3}");
}

/// `World::stats().errors` agrees with the catalog's own metrics, step by step: the largest
/// joint violation the step reports is the largest one measured on the poses it leaves (the
/// chain's ball joints, in metres, up to the rounding of f32 world coordinates), and the reported overlap of a resting pyramid matches the
/// metrics' exact penetration to within the slop and the first-order motion of a step.
#[test]
fn step_errors_agree_with_the_metrics() {
    use support::tether_engine::{default_settings, TetherEngine};
    use support::{BodyState, Engine};
    let mut states: Vec<BodyState> = Vec::new();

    let chain = support::scene("chain", Size::Full);
    let mut engine = TetherEngine::new(&chain, &default_settings()).expect("builds");
    for step in 0..120 {
        engine.step().expect("steps");
        engine.read_states(&mut states);
        let measured = support::metrics::joint_violations(&chain, &states)
            .zip(&chain.joints)
            .map(|(rel, j)| rel * j.ref_length)
            .fold(0.0f32, f32::max);
        let reported = engine.world().stats().errors.max_joint_violation;
        // The solver measures in each step's frame; the metrics see poses
        // rounded to f32 world coordinates (the chain reaches 50 m, where
        // one ulp is 3.8e-6 m).
        let far = states.iter().map(|s| s.position.abs().max_element()).fold(0.0f32, f32::max);
        let rounding = 4.0 * f32::EPSILON * far;
        assert!(
            (reported - measured).abs() <= rounding + 0.05 * measured,
            "step {step}: reported {reported:.3e} m, measured {measured:.3e} m"
        );
    }

    let pyramid = support::scene("pyramid", Size::Full);
    let geo = Geometry::new(&pyramid);
    let mut engine = TetherEngine::new(&pyramid, &default_settings()).expect("builds");
    for step in 0..pyramid.steps {
        engine.step().expect("steps");
        if step % 50 != 49 {
            continue;
        }
        engine.read_states(&mut states);
        let measured = support::metrics::penetration(&pyramid, &geo, &states).max;
        let reported = engine.world().stats().errors.max_penetration;
        assert!(
            (reported - measured).abs() <= 1.5e-3,
            "step {step}: reported overlap {reported:.3e} m, measured {measured:.3e} m"
        );
    }
}

/// A ball on a hinge 1 m above it, released 1 rad out, 10 s: the mean period agrees with
/// the closed form `4 √(I/(m g L)) K(sin(θ₀/2))` within 1e-3 (the step, 1/60 s, resolves a
/// crossing to well under that over five periods), and the hinge holds within 1e-4.
#[test]
fn hinged_pendulum_keeps_its_period() {
    let m = run("hinge_pendulum");
    let error = m.period_error.expect("the scene measures its period");
    assert!(error <= 1e-3, "period off by {error:.2e}");
    assert!(m.max_joint_violation <= 1e-4, "hinge opened by {:.2e}", m.max_joint_violation);
}

/// Six hinges with spring motors hold a pose against gravity: after 10 s each is within
/// 1e-4 rad of the static equilibrium of its spring and gravity (solved in the scene).
#[test]
fn robot_arm_holds_its_equilibrium() {
    let m = run("robot_arm");
    let error = m.hold_error.expect("the scene measures its hold error");
    assert!(error <= 1e-4, "arm {error:.2e} rad from its equilibrium");
    assert!(m.max_joint_violation <= 1e-4, "hinges opened by {:.2e}", m.max_joint_violation);
}

/// 40 capsule links on ball joints dropped end first from 1 m: the top links land at 20 m/s,
/// a third of a link a step, on links the joints tie them to, and the chain piles up on the
/// ground. Every joint holds within 1e-3 of a link.
#[test]
fn a_dropped_chain_holds_its_joints() {
    holds("chain_drop", 1e-3);
}

/// The same dropped chain: at no sampled step should any pair overlap by more than 5 mm (a
/// twentieth of a link's thickness). Not met yet, and not by the narrow phase: measured
/// 5.2e-2 m (links 1 and 3 folding onto each other as they land, at step 50), links 2-3 cm
/// into the ground later, the same with and without the relative sweeps of linked bodies
/// (`narrow::relative_sweep`). The links then move at 0.3-6 m/s, slowly enough for their
/// points to be found in time: the position projection puts the links back on their joints
/// after the contacts have acted, and can put a landed link back into what stopped it.
#[test]
#[ignore]
fn a_dropped_chain_piles_up_without_passing_through_itself() {
    let m = run("chain_drop");
    assert!(m.max_penetration_run <= 5e-3, "links overlapped by {:.2e} m", m.max_penetration_run);
}

/// Ten ragdolls with hinge knees and elbows and cone-limited shoulders and hips, piled for
/// 10 s: every joint within 1e-3 of its size (anchors) and rad (axes, limits).
#[test]
fn limited_ragdolls_hold_for_10_s() {
    holds("ragdoll_limits", 1e-3);
}

/// A 300 kg car on four motorised hinged wheels drives across a bumpy heightfield for 10 s:
/// it covers more than 20 m along +x without leaving its lane by more than 1 m, and the
/// hinges hold within 1e-3 of a wheel's radius.
#[test]
fn the_car_drives_20_m_on_its_hinges() {
    holds("car", 1e-3);
    let scene = support::scene("car", Size::Full);
    let mut engine = support::engine::build(&scene, &Settings::default_for(EngineKind::Tether)).expect("the car builds");
    let mut states = Vec::new();
    engine.read_states(&mut states);
    let start = states[1].position;
    for _ in 0..scene.steps {
        engine.step().expect("step");
    }
    engine.read_states(&mut states);
    let moved = states[1].position - start;
    assert!(moved.x > 20.0 && moved.z.abs() < 1.0, "the chassis moved {moved}");
}
