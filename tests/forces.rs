//! Forces, torques and impulses against closed forms: an impulse gives
//! Δv = J/m and Δω = I⁻¹(r × J) at once; a force integrates to F·t/m over
//! the steps it is applied in and is gone after; refusals change nothing.

use tether::{limits, BodyDesc, BodyHandle, Error, Quat, Shape, Vec3, World, WorldConfig};

fn space() -> World {
    World::new(WorldConfig { gravity: Vec3::ZERO, ..WorldConfig::default() }).unwrap()
}

/// A 2 kg unit cube (half extent 0.5): I = m (1² + 1²) / 12 = m/6 about every axis.
fn cube(w: &mut World, at: Vec3) -> BodyHandle {
    w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.5) }).position(at).mass(2.0)).unwrap()
}

fn close(a: Vec3, b: Vec3, tol: f32) -> bool {
    (a - b).length() <= tol * (1.0 + b.length())
}

#[test]
fn an_impulse_at_the_centre_changes_velocity_by_j_over_m() {
    let mut w = space();
    let c = cube(&mut w, Vec3::new(1.0, 2.0, 3.0));
    w.set_linear_velocity(c, Vec3::new(0.5, 0.0, 0.0)).unwrap();
    w.apply_impulse(c, Vec3::new(3.0, -1.0, 4.0), None).unwrap();
    let s = w.body(c).unwrap();
    assert!(close(s.linear_velocity, Vec3::new(0.5 + 1.5, -0.5, 2.0), 1e-6), "{:?}", s.linear_velocity);
    assert_eq!(s.angular_velocity, Vec3::ZERO);
    assert_eq!(s.position, Vec3::new(1.0, 2.0, 3.0), "an impulse moves nothing until the step");
}

#[test]
fn an_impulse_off_centre_turns_the_body_by_its_lever_arm() {
    let mut w = space();
    let c = cube(&mut w, Vec3::ZERO);
    // J along z at the +x face centre: r × J = (0.5, 0, 0) × (0, 0, 1) = (0, −0.5, 0),
    // Δω = I⁻¹ (r × J) = (6/m)(0, −0.5, 0) = (0, −1.5, 0) for m = 2.
    w.apply_impulse(c, Vec3::new(0.0, 0.0, 1.0), Some(Vec3::new(0.5, 0.0, 0.0))).unwrap();
    let s = w.body(c).unwrap();
    assert!(close(s.linear_velocity, Vec3::new(0.0, 0.0, 0.5), 1e-6));
    assert!(close(s.angular_velocity, Vec3::new(0.0, -1.5, 0.0), 1e-5), "{:?}", s.angular_velocity);
    // An angular impulse L gives Δω = I⁻¹ L, the same about any axis of a cube.
    w.apply_angular_impulse(c, Vec3::new(1.0, 0.0, 0.0)).unwrap();
    assert!(close(w.body(c).unwrap().angular_velocity, Vec3::new(3.0, -1.5, 0.0), 1e-5));
}

#[test]
fn an_impulse_on_a_rotated_box_uses_its_world_inertia() {
    // A 1 × 2 × 4 box of mass 3: I = m/12 diag(2² + 4², 1² + 4², 1² + 2²) = diag(5, 4.25, 1.25).
    // Turned a quarter about z, its y axis lies along world x: I_world = diag(4.25, 5, 1.25).
    let mut w = space();
    let b = w
        .add_body(
            &BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::new(0.5, 1.0, 2.0) })
                .rotation(Quat::from_rotation_z(std::f32::consts::FRAC_PI_2))
                .mass(3.0),
        )
        .unwrap();
    w.apply_angular_impulse(b, Vec3::new(1.0, 1.0, 1.0)).unwrap();
    let dw = w.body(b).unwrap().angular_velocity;
    assert!(close(dw, Vec3::new(1.0 / 4.25, 1.0 / 5.0, 1.0 / 1.25), 1e-5), "{dw:?}");
}

#[test]
fn a_force_integrates_to_f_t_over_m_and_is_then_gone() {
    let mut w = space();
    let c = cube(&mut w, Vec3::ZERO);
    let dt = 1.0 / 60.0;
    let f = Vec3::new(6.0, 0.0, -2.0);
    for _ in 0..30 {
        w.apply_force(c, f, None).unwrap();
        assert_eq!(w.applied_force(c).unwrap(), (f, Vec3::ZERO));
        w.step(dt).unwrap();
        assert_eq!(w.applied_force(c).unwrap(), (Vec3::ZERO, Vec3::ZERO), "cleared after the step");
    }
    let t = 30.0 * dt;
    let v = w.body(c).unwrap().linear_velocity;
    assert!(close(v, f * t / 2.0, 1e-5), "v = {v:?}, F t / m = {:?}", f * t / 2.0);
    // x = ½ a t² to first order in the substep (semi-implicit Euler runs
    // ahead by ½ a h t with h the substep).
    let x = w.body(c).unwrap().position;
    let h = dt / w.config().substeps as f32;
    let expected = f / 2.0 * (0.5 * t * t + 0.5 * h * t);
    assert!(close(x, expected, 1e-4), "x = {x:?}, expected {expected:?}");
    // With no force the velocity stays.
    w.step(dt).unwrap();
    assert!(close(w.body(c).unwrap().linear_velocity, v, 1e-7));
}

#[test]
fn forces_add_up_and_a_force_off_centre_adds_its_torque() {
    let mut w = space();
    let c = cube(&mut w, Vec3::new(0.0, 1.0, 0.0));
    // Two equal and opposite forces at ±0.5 along x, pushing ±z: a pure couple.
    w.apply_force(c, Vec3::new(0.0, 0.0, 1.0), Some(Vec3::new(0.5, 1.0, 0.0))).unwrap();
    w.apply_force(c, Vec3::new(0.0, 0.0, -1.0), Some(Vec3::new(-0.5, 1.0, 0.0))).unwrap();
    let (f, tau) = w.applied_force(c).unwrap();
    assert_eq!(f, Vec3::ZERO);
    assert!(close(tau, Vec3::new(0.0, -1.0, 0.0), 1e-6), "{tau:?}");
    w.apply_torque(c, Vec3::new(0.5, 0.0, 0.0)).unwrap();
    let dt = 0.1;
    w.step(dt).unwrap();
    // ω = I⁻¹ τ t with I = m/6 = 1/3.
    let s = w.body(c).unwrap();
    assert!(close(s.angular_velocity, Vec3::new(0.5, -1.0, 0.0) * 3.0 * dt, 1e-5), "{:?}", s.angular_velocity);
    assert!(s.linear_velocity.length() < 1e-7);
}

#[test]
fn a_sphere_spun_by_a_torque_follows_two_fifths_m_r_squared() {
    let mut w = space();
    let ball = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).mass(4.0)).unwrap();
    // I = 2/5 m r² = 0.4.
    for _ in 0..10 {
        w.apply_torque(ball, Vec3::new(0.0, 0.0, 0.2)).unwrap();
        w.step(0.01).unwrap();
    }
    let wz = w.body(ball).unwrap().angular_velocity.z;
    assert!((wz - 0.2 / 0.4 * 0.1).abs() < 1e-6, "{wz}");
}

#[test]
fn a_force_pushes_a_box_resting_on_the_ground_as_friction_allows() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y }).friction(0.5)).unwrap();
    let c = w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.5) }).position(Vec3::new(0.0, 0.5, 0.0)).mass(1.0).friction(0.5)).unwrap();
    for _ in 0..30 {
        w.step(1.0 / 60.0).unwrap();
    }
    // μ m g = 0.5 · 9.81: a push of 2 N holds, 10 N accelerates at (10 − 4.9)/1.
    for _ in 0..30 {
        w.apply_force(c, Vec3::new(2.0, 0.0, 0.0), None).unwrap();
        w.step(1.0 / 60.0).unwrap();
    }
    assert!(w.body(c).unwrap().linear_velocity.x.abs() < 1e-3, "static friction holds a small push");
    for _ in 0..60 {
        w.apply_force(c, Vec3::new(10.0, 0.0, 0.0), None).unwrap();
        w.step(1.0 / 60.0).unwrap();
    }
    let vx = w.body(c).unwrap().linear_velocity.x;
    let expected = (10.0 - 0.5 * 9.81) * 1.0;
    assert!((vx - expected).abs() < 0.05 * expected, "vx = {vx}, (F − μmg) t / m = {expected}");
}

#[test]
fn fixed_and_kinematic_bodies_and_bad_values_are_refused_and_change_nothing() {
    let mut w = space();
    let fixed = w.add_body(&BodyDesc::fixed(Shape::Sphere { radius: 1.0 })).unwrap();
    let kinematic = w.add_body(&BodyDesc::kinematic(Shape::Sphere { radius: 1.0 }).position(Vec3::X * 5.0)).unwrap();
    let c = cube(&mut w, Vec3::new(0.0, 5.0, 0.0));
    let before = w.snapshot();
    for h in [fixed, kinematic] {
        assert_eq!(w.apply_force(h, Vec3::X, None).unwrap_err().argument(), Some("force"));
        assert_eq!(w.apply_torque(h, Vec3::X).unwrap_err().argument(), Some("torque"));
        assert_eq!(w.apply_impulse(h, Vec3::X, None).unwrap_err().argument(), Some("impulse"));
        assert_eq!(w.apply_angular_impulse(h, Vec3::X).unwrap_err().argument(), Some("impulse"));
    }
    assert!(w.apply_force(fixed, Vec3::X, None).unwrap_err().to_string().contains("fixed"));
    for bad in [Vec3::NAN, Vec3::new(f32::INFINITY, 0.0, 0.0), Vec3::splat(1e30)] {
        assert_eq!(w.apply_force(c, bad, None).unwrap_err().argument(), Some("force"));
        assert_eq!(w.apply_torque(c, bad).unwrap_err().argument(), Some("torque"));
        assert_eq!(w.apply_impulse(c, bad, None).unwrap_err().argument(), Some("impulse"));
        assert_eq!(w.apply_force(c, Vec3::X, Some(bad)).unwrap_err().argument(), Some("point"));
        assert_eq!(w.apply_impulse(c, Vec3::X, Some(bad)).unwrap_err().argument(), Some("point"));
    }
    // An impulse that would exceed the speed limit.
    let err = w.apply_impulse(c, Vec3::new(2.0 * limits::MAX_SPEED + 10.0, 0.0, 0.0), None).unwrap_err();
    assert_eq!(err.argument(), Some("impulse"));
    assert_eq!(w.snapshot(), before, "the refusals changed nothing");
    // A total force beyond the limit, in two halves: the second is refused.
    w.apply_force(c, Vec3::new(0.6 * limits::MAX_FORCE, 0.0, 0.0), None).unwrap();
    let half = w.snapshot();
    assert_eq!(w.apply_force(c, Vec3::new(0.6 * limits::MAX_FORCE, 0.0, 0.0), None).unwrap_err().argument(), Some("force"));
    assert_eq!(w.snapshot(), half);
    w.remove_body(c).unwrap();
    assert_eq!(w.apply_force(c, Vec3::X, None), Err(Error::StaleBody(c)));
}

#[test]
fn pushing_a_sleeping_body_wakes_its_island_and_a_zero_push_does_not() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    let c = w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.5) }).position(Vec3::new(0.0, 0.5, 0.0))).unwrap();
    let on_top = w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.5) }).position(Vec3::new(0.0, 1.5, 0.0))).unwrap();
    for _ in 0..120 {
        w.step(1.0 / 60.0).unwrap();
    }
    assert!(w.is_sleeping(c).unwrap() && w.is_sleeping(on_top).unwrap(), "the stack settled and slept");
    w.apply_force(c, Vec3::ZERO, None).unwrap();
    w.apply_impulse(c, Vec3::ZERO, None).unwrap();
    assert!(w.is_sleeping(c).unwrap(), "a zero push wakes nothing");
    w.apply_force(c, Vec3::new(0.1, 0.0, 0.0), None).unwrap();
    assert!(!w.is_sleeping(c).unwrap() && !w.is_sleeping(on_top).unwrap(), "the whole island wakes");
    for _ in 0..120 {
        w.apply_force(on_top, Vec3::new(0.0, 0.0, 1e-3), None).unwrap();
        w.step(1.0 / 60.0).unwrap();
        assert!(!w.is_sleeping(on_top).unwrap(), "a body under a force stays awake");
    }
    for _ in 0..60 {
        w.step(1.0 / 60.0).unwrap();
    }
    assert!(w.is_sleeping(c).unwrap());
    w.apply_impulse(on_top, Vec3::new(0.0, 1.0, 0.0), None).unwrap();
    assert!(!w.is_sleeping(c).unwrap());
}

/// A force that moves a body farther in one step than the contact margin
/// reaches is part of how far it may travel: the body stops at the wall it
/// is pushed into instead of passing into it (the speculative contact is
/// found because the sweep counts the force).
#[test]
fn a_body_pushed_hard_into_a_wall_stops_at_it() {
    let mut w = space();
    let dt = 1.0 / 60.0;
    // A fixed slab 5 cm thick whose face is 10 cm from the cube's.
    w.add_body(&BodyDesc::fixed(Shape::Cuboid { half_extents: Vec3::new(0.025, 2.0, 2.0) }).position(Vec3::new(0.625, 0.0, 0.0))).unwrap();
    let c = cube(&mut w, Vec3::new(0.0, 0.0, 0.0));
    // 2 kg at 1440 N: 720 m/s², 12 m/s and 20 cm in one step (semi-implicit
    // Euler), twice the gap and far past the 2 cm margin.
    w.apply_force(c, Vec3::new(1440.0, 0.0, 0.0), None).unwrap();
    w.step(dt).unwrap();
    let x = w.body(c).unwrap().position.x;
    assert!(x <= 0.1 + 2e-3, "the cube's face went {} m into the slab", x - 0.1);
    assert!(x > 0.09, "the cube stopped short, at {x}");
    // The force is gone: it rests against the slab, pushed no farther.
    for _ in 0..30 {
        w.step(dt).unwrap();
    }
    assert!(w.body(c).unwrap().position.x <= 0.1 + 2e-3);
}

/// A cube at 6 m/s strikes the first of two resting cubes, the second 12 mm
/// beyond it: between those two, points are found (within the contact
/// margin) but they are farther apart than either resting cube's sweep, so
/// a solver that left them out would let the struck cube run 3–4 cm into
/// the next within the step. The push must travel on through the gap in
/// the same step: the cubes never overlap by more than a few millimetres,
/// and the row's momentum (12 kg·m/s) is kept.
#[test]
fn a_push_travels_through_a_row_of_resting_cubes_with_gaps() {
    let mut w = space();
    let dt = 1.0 / 60.0;
    let a = cube(&mut w, Vec3::new(0.0, 0.0, 0.0));
    let b = cube(&mut w, Vec3::new(1.0 + 0.05, 0.0, 0.0));
    let c = cube(&mut w, Vec3::new(2.0 + 0.05 + 0.012, 0.0, 0.0));
    w.set_linear_velocity(a, Vec3::new(6.0, 0.0, 0.0)).unwrap();
    let mut deepest = 0.0f32;
    for _ in 0..30 {
        w.step(dt).unwrap();
        let x = |h| w.body(h).unwrap().position.x;
        deepest = deepest.max(1.0 - (x(b) - x(a))).max(1.0 - (x(c) - x(b)));
    }
    assert!(deepest < 5e-3, "two cubes overlapped by {deepest} m");
    let momentum: f32 = [a, b, c].iter().map(|&h| 2.0 * w.body(h).unwrap().linear_velocity.x).sum();
    assert!((momentum - 12.0).abs() < 1e-3 * 12.0, "momentum {momentum}");
    assert!(w.body(c).unwrap().linear_velocity.x > 1.0, "the last cube was not pushed on");
}
