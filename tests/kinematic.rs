//! Kinematic pose targets: the next step moves the body exactly there, at
//! the implied velocity (so it pushes what it meets), and leaves it at rest.

use tether::{BodyDesc, Quat, Shape, Vec3, World, WorldConfig};

const DT: f32 = 1.0 / 60.0;

#[test]
fn a_target_is_reached_exactly_at_the_implied_velocity() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let k = w.add_body(&BodyDesc::kinematic(Shape::Cuboid { half_extents: Vec3::splat(0.5) })).unwrap();
    let target = Vec3::new(0.3, -0.1, 0.05);
    let turn = Quat::from_rotation_y(0.2);
    w.set_next_pose(k, target, Some(turn)).unwrap();
    assert_eq!(w.next_pose(k).unwrap(), Some((target, turn)));
    w.step(DT).unwrap();
    let s = w.body(k).unwrap();
    assert_eq!(s.position, target);
    assert_eq!(s.rotation, turn);
    assert_eq!((s.linear_velocity, s.angular_velocity), (Vec3::ZERO, Vec3::ZERO), "at rest at the target");
    assert_eq!(w.next_pose(k).unwrap(), None);
    w.step(DT).unwrap();
    assert_eq!(w.body(k).unwrap().position, target, "and it stays there");
}

#[test]
fn a_driven_paddle_pushes_a_box_and_is_never_pushed_back() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y }).friction(0.2)).unwrap();
    let paddle = w.add_body(&BodyDesc::kinematic(Shape::Cuboid { half_extents: Vec3::new(0.1, 0.5, 1.0) }).position(Vec3::new(-1.0, 0.5, 0.0))).unwrap();
    let crate_ = w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.4) }).position(Vec3::new(0.0, 0.4, 0.0)).friction(0.2)).unwrap();
    // Drive the paddle along +x at 2 m/s for a second.
    for i in 1..=60 {
        let x = -1.0 + 2.0 * DT * i as f32;
        w.set_next_pose(paddle, Vec3::new(x, 0.5, 0.0), None).unwrap();
        w.step(DT).unwrap();
        assert_eq!(w.body(paddle).unwrap().position, Vec3::new(x, 0.5, 0.0), "step {i}: the paddle is exactly where it was sent");
    }
    let c = w.body(crate_).unwrap().position;
    // The paddle's face ends at x = 1.1: the crate is ahead of it.
    assert!(c.x > 1.1 + 0.35, "the crate was pushed to x = {}", c.x);
}

#[test]
fn targets_are_refused_for_other_kinds_and_bad_values() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let d = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 })).unwrap();
    let f = w.add_body(&BodyDesc::fixed(Shape::Sphere { radius: 0.5 })).unwrap();
    let k = w.add_body(&BodyDesc::kinematic(Shape::Sphere { radius: 0.5 })).unwrap();
    let before = w.snapshot();
    assert_eq!(w.set_next_pose(d, Vec3::X, None).unwrap_err().argument(), Some("position"));
    assert_eq!(w.set_next_pose(f, Vec3::X, None).unwrap_err().argument(), Some("position"));
    assert_eq!(w.set_next_pose(k, Vec3::NAN, None).unwrap_err().argument(), Some("position"));
    assert_eq!(w.set_next_pose(k, Vec3::X, Some(Quat::from_xyzw(0.0, 0.0, 0.0, 0.0))).unwrap_err().argument(), Some("rotation"));
    assert_eq!(w.snapshot(), before);
}

#[test]
fn a_target_too_far_for_one_step_is_a_teleport() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let k = w.add_body(&BodyDesc::kinematic(Shape::Sphere { radius: 0.5 })).unwrap();
    let far = Vec3::new(5e6, 0.0, 0.0);
    w.set_next_pose(k, far, None).unwrap();
    w.step(DT).unwrap();
    let s = w.body(k).unwrap();
    assert_eq!((s.position, s.linear_velocity), (far, Vec3::ZERO));
    // A kinematic body moves by its velocity with no dynamic body in the world, too.
    w.set_linear_velocity(k, Vec3::new(0.0, 1.0, 0.0)).unwrap();
    w.step(0.5).unwrap();
    assert!((w.body(k).unwrap().position.y - 0.5).abs() < 1e-6);
}
