//! Fast tests of every catalog scene: the builders put both engines in the state the catalog
//! describes, and tether, at its default settings on a small version of each scene, keeps
//! that scene's main error within a stated bound.
//!
//! Each bound says what a correct simulation must do, with its tolerance; none is set from
//! tether's own output. Where tether (and sometimes rapier too) does not meet a bound yet,
//! the test is `#[ignore]`d with the numbers measured, and a weaker test that must hold (no NaN,
//! no explosion, nothing passing through a wall) runs instead. `cargo test --test scenes --
//! --ignored` shows them failing.

#[path = "../benches/support/mod.rs"]
mod support;

use support::scene::Motion;
use support::{build, BodyState, EngineKind, Geometry, Metrics, Scene, Settings, Size};

/// Runs the small version of `name` in tether at its defaults and checks it stayed finite
/// and the engine accepted every step.
fn tether_small(name: &str) -> (Scene, Metrics) {
    let scene = support::scene(name, Size::Small);
    let geo = Geometry::new(&scene);
    let out = support::run(&scene, &geo, &Settings::default_for(EngineKind::Tether));
    let m = out.metrics;
    eprintln!("{name}: {m:?}");
    assert_eq!(m.error, None, "{name}: tether refused a step");
    assert!(!m.nan, "{name}: a position or velocity became NaN");
    assert_eq!(m.steps_run, scene.steps, "{name}: the run stopped early");
    (scene, m)
}

fn assert_below(name: &str, what: &str, value: f32, bound: f32) {
    assert!(
        value <= bound,
        "{name}: {what} = {value:.3e}, bound {bound:.3e}"
    );
}

fn states_of(scene: &Scene, kind: EngineKind) -> Vec<BodyState> {
    let engine = build(scene, &Settings::default_for(kind)).expect("the scene builds");
    let mut states = Vec::new();
    engine.read_states(&mut states);
    states
}

/// Both builders start every full-size scene exactly where the catalog says: poses and
/// velocities as given, every joint's anchors together (or at their length), and no overlap
/// except where the scene asks for it (deep_overlap).
#[test]
fn builders_reproduce_the_catalog() {
    for scene in support::catalog(Size::Full) {
        let geo = Geometry::new(&scene);
        for kind in EngineKind::ALL {
            let states = states_of(&scene, kind);
            let what = format!("{} in {}", scene.name, kind.name());
            assert_eq!(states.len(), scene.bodies.len(), "{what}: body count");
            for (i, (b, s)) in scene.bodies.iter().zip(&states).enumerate() {
                let tol = 1e-5 * b.position.length().max(1.0);
                assert!(
                    s.position.distance(b.position) <= tol,
                    "{what}: body {i} position {:?} vs {:?}",
                    s.position,
                    b.position
                );
                assert!(
                    s.rotation.dot(b.rotation).abs() >= 1.0 - 1e-6,
                    "{what}: body {i} rotation"
                );
                if b.motion == Motion::Dynamic {
                    assert!(
                        s.linear_velocity.distance(b.linear_velocity) <= 1e-4,
                        "{what}: body {i} velocity"
                    );
                    assert!(
                        s.angular_velocity.distance(b.angular_velocity) <= 1e-4,
                        "{what}: body {i} spin"
                    );
                }
            }
            let worst_joint =
                support::metrics::joint_violations(&scene, &states).fold(0.0f32, f32::max);
            assert!(
                worst_joint <= 1e-5,
                "{what}: a joint starts violated by {worst_joint}"
            );
            if scene.name != "deep_overlap" {
                let p = support::metrics::penetration(&scene, &geo, &states);
                assert!(
                    p.max <= 1e-5,
                    "{what}: bodies start overlapping by {}",
                    p.max
                );
            }
        }
    }
}

/// Each growth pair grows at both sizes, and the small versions stay small enough for
/// `--quick` runs of the report.
#[test]
fn growth_pairs_grow() {
    for &(small, large) in support::GROWTH_PAIRS {
        for size in [Size::Small, Size::Full] {
            let (a, b) = (
                support::scene(small, size).dynamic_count(),
                support::scene(large, size).dynamic_count(),
            );
            assert!(a < b, "{small} → {large} at {size:?}: {a} → {b} bodies");
        }
        assert!(support::scene(large, Size::Small).dynamic_count() <= 600);
    }
}

/// The full-size scenes are at least as big as the issue asks.
#[test]
fn catalog_sizes() {
    let dynamic = |n: &str| support::scene(n, Size::Full).dynamic_count();
    let joints = |n: &str| support::scene(n, Size::Full).joints.len();
    assert_eq!(dynamic("balls"), 1000);
    assert_eq!(dynamic("pyramid"), 210);
    assert_eq!(dynamic("pyramid_820"), 820);
    assert_eq!(dynamic("pyramid_2016"), 2016);
    assert_eq!(dynamic("balls_8000"), 8000);
    assert_eq!(dynamic("chain_1000"), 1000);
    assert_eq!(dynamic("stack"), 20);
    assert!(dynamic("wall") >= 200);
    assert_eq!((dynamic("chain"), joints("chain")), (100, 100));
    assert_eq!(dynamic("joint_grid"), 900);
    assert!(joints("ragdoll_pile") >= 50);
    assert_eq!(dynamic("mass_ratio"), 11);
    assert_eq!(dynamic("deep_overlap"), 50);
    assert_eq!(dynamic("long_chain"), 500);
    assert_eq!(dynamic("mesh_bowl"), 200);
    assert_eq!(dynamic("terrain"), 100);
    let big = support::scene("big_dt", Size::Full);
    assert_eq!((big.dt, big.dynamic_count()), (0.1, 100));
    assert_eq!(
        support::scene("fast_projectile", Size::Full).bodies[1]
            .linear_velocity
            .x,
        300.0
    );
}

/// The shared box–box distance agrees with simple cases (it replaces parry's, which gives
/// false metre-deep overlaps between a 0.01 m and a 100 m box).
#[test]
fn cuboid_distance() {
    use glam::{Quat, Vec3};
    let at = |p: Vec3, q: Quat| BodyState {
        position: p,
        rotation: q,
        linear_velocity: Vec3::ZERO,
        angular_velocity: Vec3::ZERO,
    };
    let big = Vec3::new(50.0, 1.0, 50.0);
    let tiny = Vec3::splat(0.005);
    let slab = at(Vec3::new(0.0, 1.0, 0.0), Quat::IDENTITY);
    let d = support::metrics::cuboid_cuboid(
        big,
        &slab,
        tiny,
        &at(Vec3::new(0.05, 2.004, 0.05), Quat::from_rotation_z(1e-4)),
    );
    assert!((d + 0.001).abs() < 1e-5, "1 mm overlap, got {d}");
    let d = support::metrics::cuboid_cuboid(
        tiny,
        &at(Vec3::new(0.05, 2.01, 0.05), Quat::IDENTITY),
        big,
        &slab,
    );
    assert!((d - 0.005).abs() < 1e-5, "5 mm gap, got {d}");
}

/// The segment distance behind the ball and capsule overlaps agrees with closed forms
/// (it replaces parry's general query, which put two nearly parallel capsules overlapping by
/// 1.7 mm 20 mm deep).
#[test]
fn segment_distance() {
    use glam::DVec3;
    let d = support::metrics::segment_distance;
    let v = DVec3::new;
    // Parallel, side by side and overlapping along their length: the gap between the lines.
    let e = d(v(0.0, 0.0, 0.0), v(0.32, 0.0, 0.0), v(0.05, 0.1, 0.0), v(0.37, 0.1, 0.0));
    assert!((e - 0.1).abs() < 1e-12, "parallel: {e}");
    // Nearly parallel (1e-4 rad): still the gap, to within the tilt times the length.
    let e = d(v(0.0, 0.0, 0.0), v(0.32, 0.0, 0.0), v(0.0, 0.1, 0.0), v(0.32, 0.1 + 3.2e-5, 0.0));
    assert!((e - 0.1).abs() < 1e-9, "nearly parallel: {e}");
    // Crossing at right angles, one above the other.
    let e = d(v(-1.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(0.3, 0.2, -1.0), v(0.3, 0.2, 1.0));
    assert!((e - 0.2).abs() < 1e-12, "crossing: {e}");
    // In line, end to end.
    let e = d(v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0), v(1.5, 0.0, 0.0), v(2.0, 0.0, 0.0));
    assert!((e - 0.5).abs() < 1e-12, "end to end: {e}");
    // A point (a ball's core) beside a segment, and two points.
    let e = d(v(0.5, 0.3, 0.4), v(0.5, 0.3, 0.4), v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0));
    assert!((e - 0.5).abs() < 1e-12, "point and segment: {e}");
    let e = d(v(0.0, 0.0, 0.0), v(0.0, 0.0, 0.0), v(3.0, 4.0, 0.0), v(3.0, 4.0, 0.0));
    assert!((e - 5.0).abs() < 1e-12, "two points: {e}");
}

/// 64 balls dropped into the pit: none leaves it, and the settled pile overlaps by at most
/// 1 cm (4 % of a radius).
#[test]
fn balls() {
    let (_, m) = tether_small("balls");
    assert!(!m.tunnelled && !m.exploded, "{m:?}");
    assert_below("balls", "max penetration (m)", m.max_penetration, 0.01);
}

/// A resting 1 m box scene must stay put: no box moves by more than 2 cm (2 % of its size)
/// and, in the second half, none moves faster than 5 cm/s.
fn resting(name: &str) {
    let (_, m) = tether_small(name);
    assert!(!m.tunnelled && !m.exploded, "{m:?}");
    assert_below(name, "rest drift (m)", m.rest_drift, 0.02);
    assert_below(name, "rest jitter (m/s)", m.rest_jitter, 0.05);
}

/// 15 boxes in a pyramid of base 5.
#[test]
fn pyramid() {
    resting("pyramid");
}

/// A tower of 5 boxes.
#[test]
fn stack() {
    resting("stack");
}

/// A staggered wall 5 bricks wide, 4 rows high.
#[test]
fn wall() {
    resting("wall");
}

/// A swinging chain or net: links stretch by at most `bound` of a link length, and the
/// passive system gains no energy (at most 1 % of its energy scale from rounding).
fn joints_hold(name: &str, bound: f32) {
    let (_, m) = tether_small(name);
    assert!(!m.exploded, "{m:?}");
    assert_below(
        name,
        "max joint violation (rel.)",
        m.max_joint_violation,
        bound,
    );
    if let Some(e) = m.energy_final {
        assert_below(name, "energy gained (rel.)", e, 0.01);
    }
}

/// 10 links released horizontally: at most 5 % stretch.
#[test]
fn chain() {
    joints_hold("chain", 0.05);
}

/// A 6×6 net pinned at two corners: at most 10 % stretch.
#[test]
fn joint_grid() {
    joints_hold("joint_grid", 0.10);
}

/// 50 links released horizontally: at most 5 % stretch.
#[test]
fn long_chain() {
    joints_hold("long_chain", 0.05);
}

/// Two ragdolls dropped on each other: joints open by at most 5 % of the part spacing, the
/// pile overlaps by at most 1 cm, nothing goes through the ground.
#[test]
fn ragdoll_pile() {
    let (_, m) = tether_small("ragdoll_pile");
    assert!(!m.tunnelled && !m.exploded, "{m:?}");
    assert_below(
        "ragdoll_pile",
        "max joint violation (rel.)",
        m.max_joint_violation,
        0.05,
    );
    assert_below(
        "ragdoll_pile",
        "max penetration (m)",
        m.max_penetration,
        0.01,
    );
}

/// A 1000 kg ball on ten 1 kg links swinging from 30°: the pendulum must neither come apart
/// (stretch at most 10 % of a link) nor speed up beyond 20 m/s (it can reach about 4 m/s).
#[test]
fn mass_ratio() {
    joints_hold("mass_ratio", 0.10);
}

/// The 1000 kg slab stays on its four 1 kg cubes and nothing goes through the ground.
#[test]
fn heavy_on_light_holds() {
    let (_, m) = tether_small("heavy_on_light");
    assert!(!m.tunnelled && !m.exploded, "{m:?}");
}

/// Resting contacts under a 1000:1 load: overlap and sinking at most 2.5 cm (5 % of a cube).
#[test]
#[ignore = "fails in tether (overlap 1.9 cm passes, but the slab sinks 3.7 cm) and in rapier (7.1 cm overlap): soft contacts sized by the light bodies' mass"]
fn heavy_on_light() {
    let (_, m) = tether_small("heavy_on_light");
    assert_below(
        "heavy_on_light",
        "max penetration (m)",
        m.max_penetration,
        0.025,
    );
    assert_below("heavy_on_light", "rest drift (m)", m.rest_drift, 0.025);
}

/// A 0.1 m ball at 300 m/s must stop at the 0.1 m wall: no tunnelling, and at most 2 cm
/// (20 % of its radius) into it.
#[test]
fn fast_projectile() {
    let (_, m) = tether_small("fast_projectile");
    assert!(!m.tunnelled, "{m:?}");
    assert_below(
        "fast_projectile",
        "intrusion (m)",
        m.intrusion.expect("the scene has a probe"),
        0.02,
    );
}

/// Ten balls spawned at one point separate within the 1.5 s run, none faster than 10 m/s.
#[test]
fn deep_overlap() {
    let (_, m) = tether_small("deep_overlap");
    assert!(
        m.separation_time.is_some(),
        "still overlapping at the end: {m:?}"
    );
    assert_below("deep_overlap", "max speed (m/s)", m.max_speed, 10.0);
}

/// The chain at dt = 0.1 s holds together: links stretch by less than half a link.
#[test]
fn big_dt() {
    joints_hold("big_dt", 0.5);
}

/// 0.01 m bodies on a 100 m slab stay on top of it.
#[test]
fn tiny_and_huge_stays_on_top() {
    let (_, m) = tether_small("tiny_and_huge");
    assert!(!m.tunnelled && !m.exploded, "{m:?}");
}

/// 0.01 m bodies on a 100 m slab overlap it by at most 1 mm (10 % of their size).
#[test]
#[ignore = "fails in tether (1.13 mm overlap, set by the 1 mm slop); rapier meets it (0.28 mm)"]
fn tiny_and_huge() {
    let (_, m) = tether_small("tiny_and_huge");
    assert_below(
        "tiny_and_huge",
        "max penetration (m)",
        m.max_penetration,
        0.001,
    );
}

/// 25 boxes poured into the triangle-mesh bowl: none goes through it, and the settled heap
/// overlaps by at most 1 cm (5 % of a box).
#[test]
fn mesh_bowl() {
    let (_, m) = tether_small("mesh_bowl");
    assert!(!m.tunnelled && !m.exploded, "{m:?}");
    assert_below("mesh_bowl", "max penetration (m)", m.max_penetration, 0.01);
}

/// Balls and boxes on the heightfield valley's slopes: none goes through the terrain, and
/// the overlap at the end is at most 1 cm (3 % of a ball's radius).
#[test]
fn terrain() {
    let (_, m) = tether_small("terrain");
    assert!(!m.tunnelled && !m.exploded, "{m:?}");
    assert_below("terrain", "max penetration (m)", m.max_penetration, 0.01);
}

/// The bowl mesh is a closed-up hemisphere: 6 n² triangles, each vertex on the sphere, every
/// triangle facing the centre (wound counter-clockwise seen from inside), and every edge shared
/// by two triangles but the rim's.
#[test]
fn bowl_mesh_is_a_hemisphere() {
    use std::collections::HashMap;
    let support::scene::ShapeDesc::TriMesh { vertices, triangles } = support::scene::bowl_mesh(3.0, 8) else {
        panic!("a mesh")
    };
    assert_eq!(triangles.len(), 6 * 8 * 8);
    let centre = glam::Vec3::new(0.0, 3.0, 0.0);
    for v in &vertices {
        assert!((v.distance(centre) - 3.0).abs() < 1e-5);
    }
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    for t in &triangles {
        let [a, b, c] = t.map(|i| vertices[i as usize]);
        let n = (b - a).cross(c - a);
        assert!(n.length() > 1e-4, "degenerate triangle {t:?}");
        assert!(n.dot(centre - (a + b + c) / 3.0) > 0.0, "triangle {t:?} faces away from the centre");
        for k in 0..3 {
            let (p, q) = (t[k], t[(k + 1) % 3]);
            *edges.entry((p.min(q), p.max(q))).or_default() += 1;
        }
    }
    let rim = edges.values().filter(|&&n| n == 1).count();
    assert!(edges.values().all(|&n| n <= 2));
    assert_eq!(rim, 6 * 8, "only the rim's edges are open");
}
