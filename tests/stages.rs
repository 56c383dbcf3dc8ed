//! A step runs only the stages a scene needs, and says so in its stats.

use tether::{BallJointDesc, BodyDesc, HingeJointDesc, Motor, Shape, Vec3, World, WorldConfig};
use std::time::Duration;

#[test]
fn static_world_runs_nothing() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    w.add_body(&BodyDesc::fixed(Shape::Sphere { radius: 1.0 })).unwrap();
    w.step(1.0 / 60.0).unwrap();
    let s = w.stats();
    assert_eq!((s.bodies, s.dynamic_bodies, s.pairs_tested, s.pairs, s.contacts), (2, 0, 0, 0, 0));
    assert_eq!(s.times.broad_phase + s.times.narrow_phase + s.times.solve, Duration::ZERO);
}

#[test]
fn far_apart_bodies_get_no_narrow_phase_and_no_contact_solver() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    for i in 0..10 {
        w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(Vec3::new(3.0 * i as f32, 0.0, 0.0)))
            .unwrap();
    }
    w.step(1.0 / 60.0).unwrap();
    let s = w.stats();
    assert_eq!(s.pairs, 0, "no boxes overlap");
    assert_eq!((s.manifolds, s.contacts, s.joints), (0, 0, 0));
    assert_eq!(s.times.narrow_phase, Duration::ZERO);
    assert_eq!(s.times.restitution, Duration::ZERO);
}

#[test]
fn jointed_bodies_are_not_collision_pairs() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let a = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 })).unwrap();
    let b = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(Vec3::new(0.8, 0.0, 0.0))).unwrap();
    w.add_joint(BallJointDesc::new(Some(a), b, Vec3::new(0.4, 0.0, 0.0), Vec3::new(-0.4, 0.0, 0.0))).unwrap();
    w.step(1.0 / 60.0).unwrap();
    let s = w.stats();
    assert!(s.pairs_tested >= 1, "the boxes overlap and are tested");
    assert_eq!((s.pairs, s.contacts, s.joints), (0, 0, 1), "but joined bodies do not collide");
}

/// A hanging chain: `links` unit spheres on ball joints 0.5 m apart below a
/// world anchor, straight down (at rest) or out along x (to swing).
fn chain(links: usize, swing: bool) -> World {
    let config = WorldConfig { sleeping: false, ..WorldConfig::default() };
    let mut w = World::new(config).unwrap();
    let dir = if swing { Vec3::X } else { -Vec3::Y };
    let mut up = None;
    for i in 0..links {
        let at = Vec3::new(0.0, 10.0, 0.0) + dir * (0.5 * (i + 1) as f32);
        let b = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.1 }).position(at)).unwrap();
        let anchor_a = if up.is_some() { dir * 0.25 } else { Vec3::new(0.0, 10.0, 0.0) + dir * 0.25 };
        w.add_joint(BallJointDesc::new(up, b, anchor_a, -dir * 0.25)).unwrap();
        up = Some(b);
    }
    w
}

#[test]
fn a_jointed_tree_at_rest_reuses_its_factorisation() {
    let mut w = chain(5, false);
    for step in 0..600 {
        w.step(1.0 / 60.0).unwrap();
        let s = w.stats();
        // Nothing moves enough to change the Jacobian, and nothing needs
        // projecting: the first step's factorisation serves every substep of
        // every step.
        assert_eq!((s.joint_factorizations, s.joint_newton_steps), (u32::from(step == 0), 0), "step {step}");
        assert!(s.errors.max_joint_violation < 1e-5, "{:?}", s.errors);
    }
}

#[test]
fn a_swinging_tree_refactors_every_substep() {
    let mut w = chain(5, true);
    for step in 0..120 {
        w.step(1.0 / 60.0).unwrap();
        let s = w.stats();
        // Each substep's position update turns the links, and with them the
        // Jacobian, by more than an even-mass tree's 1e-3 of a link (all
        // but the first substep of all, which starts from rest: 4 cm/s
        // after one substep of gravity, 3e-4 of a link, but that step
        // factors at its start). The step's start keeps the last substep's,
        // made at the poses the step starts from.
        assert!(s.joint_factorizations >= s.substeps, "{} factorisations in {} substeps", s.joint_factorizations, s.substeps);
        // From rest, the first step's motion is within the projection's
        // tolerance.
        assert!(step == 0 || s.joint_newton_steps >= 1);
        assert!(s.errors.max_joint_violation < 1e-4, "{:?}", s.errors);
    }
}

#[test]
fn a_wheel_spinning_on_its_axle_keeps_its_factorisation() {
    // A wheel hinged to the world at its centre, driven at 30 rad/s: it
    // turns 0.125 rad per substep, but about the axis its hinge leaves free,
    // so the hinge's Jacobian does not change and neither does the
    // factorisation.
    let config = WorldConfig { sleeping: false, ..WorldConfig::default() };
    let mut w = World::new(config).unwrap();
    let centre = Vec3::new(0.0, 2.0, 0.0);
    let wheel = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.3 }).position(centre)).unwrap();
    let hinge = HingeJointDesc::new(None, wheel, centre, Vec3::ZERO, Vec3::Z, Vec3::Z).motor(Motor::velocity(30.0));
    w.add_joint(hinge).unwrap();
    for step in 0..300 {
        w.step(1.0 / 60.0).unwrap();
        let s = w.stats();
        assert_eq!(s.joint_factorizations, u32::from(step == 0), "step {step}");
        assert!(s.errors.max_joint_violation < 1e-5, "{:?}", s.errors);
    }
    let spin = w.body(wheel).unwrap().angular_velocity;
    assert!((spin.z - 30.0).abs() < 1e-3 && spin.x.abs() < 1e-4 && spin.y.abs() < 1e-4, "{spin:?}");
}

#[test]
fn a_lopsided_rotor_refactors_as_its_inertia_turns() {
    // A 1 × 0.2 × 0.2 m bar spinning at 10 rad/s about z on a hinge at its
    // centre: its rows stay as they were, but its world inertia turns with
    // it, and the factorisation (M⁻¹ Jᵀ) with it.
    let config = WorldConfig { sleeping: false, gravity: Vec3::ZERO, ..WorldConfig::default() };
    let mut w = World::new(config).unwrap();
    let centre = Vec3::new(0.0, 2.0, 0.0);
    let bar = Shape::Cuboid { half_extents: Vec3::new(0.5, 0.1, 0.1) };
    let rotor = w.add_body(&BodyDesc::dynamic(bar).position(centre)).unwrap();
    let hinge = HingeJointDesc::new(None, rotor, centre, Vec3::ZERO, Vec3::Z, Vec3::Z).motor(Motor::velocity(10.0));
    w.add_joint(hinge).unwrap();
    for step in 0..300 {
        w.step(1.0 / 60.0).unwrap();
        let s = w.stats();
        assert!(s.joint_factorizations >= s.substeps, "step {step}: {} factorisations", s.joint_factorizations);
        assert!(s.errors.max_joint_violation < 1e-5, "{:?}", s.errors);
    }
    let spin = w.body(rotor).unwrap().angular_velocity;
    assert!((spin.z - 10.0).abs() < 1e-3 && spin.x.abs() < 1e-4 && spin.y.abs() < 1e-4, "{spin:?}");
}

/// Stage times are measured only while the world profiles (the total
/// always), and profiling changes no result.
#[test]
fn stage_times_only_while_profiling_and_the_same_results() {
    let build = || {
        let mut w = World::new(WorldConfig::default()).unwrap();
        w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
        for i in 0..5 {
            let at = Vec3::new(0.3 * i as f32, 0.5 + 1.1 * i as f32, 0.0);
            w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.5) }).position(at)).unwrap();
        }
        w
    };
    let (mut quiet, mut profiled) = (build(), build());
    assert!(!quiet.profiling(), "off by default");
    profiled.set_profiling(true);
    assert!(profiled.profiling());
    for _ in 0..30 {
        quiet.step(1.0 / 60.0).unwrap();
        profiled.step(1.0 / 60.0).unwrap();
    }
    let t = quiet.stats().times;
    assert!(t.total > Duration::ZERO);
    assert_eq!(tether::StageTimes { total: Duration::ZERO, ..t }, tether::StageTimes::default(), "no stage timed: {t:?}");
    let t = profiled.stats().times;
    for (name, d) in [("broad", t.broad_phase), ("narrow", t.narrow_phase), ("prepare", t.prepare), ("integrate", t.integrate), ("relax", t.relax)] {
        assert!(d > Duration::ZERO, "{name} timed while profiling");
    }
    assert!(t.broad_phase + t.narrow_phase + t.prepare + t.integrate + t.relax <= t.total);
    let states = |w: &World| w.body_handles().map(|h| w.body(h).unwrap()).collect::<Vec<_>>();
    assert_eq!(states(&quiet), states(&profiled), "profiling changes no result");
}
