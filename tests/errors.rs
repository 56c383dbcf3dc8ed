//! Every bad input is refused with an error naming what is wrong, and the
//! world is left exactly as it was (its snapshot bytes do not change).

use tether::{
    BallJointDesc, BodyDesc, DistanceJointDesc, Error, Quat, Shape, Vec3, World, WorldConfig,
};

fn setup() -> (World, tether::BodyHandle, tether::BodyHandle) {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let g = w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    let s = w
        .add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(Vec3::new(0.0, 0.45, 0.0)))
        .unwrap();
    w.step(1.0 / 60.0).unwrap();
    (w, g, s)
}

/// Runs `f` on a world and checks it fails with `argument` named, leaving
/// every byte of the world's state unchanged.
fn refused(argument: &str, f: impl FnOnce(&mut World, tether::BodyHandle, tether::BodyHandle) -> Result<(), Error>) {
    let (mut w, g, s) = setup();
    let before = w.snapshot();
    let err = f(&mut w, g, s).expect_err("the call must be refused");
    assert_eq!(err.argument(), Some(argument), "{err}");
    assert!(err.to_string().contains(argument), "message names the argument: {err}");
    assert_eq!(w.snapshot(), before, "a refused call changed the world");
}

fn sphere(r: f32) -> BodyDesc {
    BodyDesc::dynamic(Shape::Sphere { radius: r })
}

#[test]
fn bad_bodies_are_refused() {
    refused("radius", |w, _, _| w.add_body(&sphere(0.0)).map(drop));
    refused("radius", |w, _, _| w.add_body(&sphere(-1.0)).map(drop));
    refused("radius", |w, _, _| w.add_body(&sphere(f32::NAN)).map(drop));
    refused("half_extents", |w, _, _| {
        w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::new(1.0, 0.0, 1.0) })).map(drop)
    });
    refused("half_extents", |w, _, _| {
        w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::new(1.0, f32::INFINITY, 1.0) })).map(drop)
    });
    refused("half_height", |w, _, _| {
        w.add_body(&BodyDesc::dynamic(Shape::Capsule { radius: 0.1, half_height: -0.1 })).map(drop)
    });
    refused("normal", |w, _, _| w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::ZERO })).map(drop));
    refused("points", |w, _, _| {
        let flat = vec![Vec3::ZERO, Vec3::X, Vec3::Z, Vec3::ONE.with_y(0.0)];
        w.add_body(&BodyDesc::dynamic(Shape::ConvexHull { points: flat })).map(drop)
    });
    refused("mass", |w, _, _| w.add_body(&sphere(1.0).mass(0.0)).map(drop));
    refused("mass", |w, _, _| w.add_body(&sphere(1.0).mass(-2.0)).map(drop));
    refused("mass", |w, _, _| w.add_body(&sphere(1.0).mass(f32::NAN)).map(drop));
    refused("density", |w, _, _| w.add_body(&sphere(1.0).density(0.0)).map(drop));
    refused("position", |w, _, _| w.add_body(&sphere(1.0).position(Vec3::new(f32::NAN, 0.0, 0.0))).map(drop));
    refused("rotation", |w, _, _| w.add_body(&sphere(1.0).rotation(Quat::from_xyzw(0.0, 0.0, 0.0, 0.0))).map(drop));
    refused("linear_velocity", |w, _, _| {
        w.add_body(&sphere(1.0).linear_velocity(Vec3::splat(f32::INFINITY))).map(drop)
    });
    refused("friction", |w, _, _| w.add_body(&sphere(1.0).friction(-0.1)).map(drop));
    refused("restitution", |w, _, _| w.add_body(&sphere(1.0).restitution(1.5)).map(drop));
    refused("kind", |w, _, _| w.add_body(&BodyDesc::dynamic(Shape::Plane { normal: Vec3::Y })).map(drop));
}

#[test]
fn bad_steps_and_state_are_refused() {
    refused("dt", |w, _, _| w.step(0.0));
    refused("dt", |w, _, _| w.step(-1.0 / 60.0));
    refused("dt", |w, _, _| w.step(f32::NAN));
    refused("dt", |w, _, _| w.step(f32::INFINITY));
    refused("position", |w, _, s| w.set_position(s, Vec3::new(0.0, f32::NAN, 0.0)));
    refused("rotation", |w, _, s| w.set_rotation(s, Quat::from_xyzw(f32::NAN, 0.0, 0.0, 1.0)));
    refused("linear_velocity", |w, _, s| w.set_linear_velocity(s, Vec3::splat(f32::NAN)));
    refused("angular_velocity", |w, _, s| w.set_angular_velocity(s, Vec3::splat(f32::INFINITY)));
    refused("linear_velocity", |w, g, _| w.set_linear_velocity(g, Vec3::X));
}

#[test]
fn bad_joints_are_refused() {
    // The seed's Normalise() of a zero vector: anchors that coincide.
    refused("length", |w, _, s| {
        let at = w.body(s).unwrap().position;
        w.add_joint(DistanceJointDesc::new(None, s, at, Vec3::ZERO)).map(drop)
    });
    refused("length", |w, g, s| w.add_joint(DistanceJointDesc::new(Some(g), s, Vec3::ZERO, Vec3::ZERO).length(0.0)).map(drop));
    refused("length", |w, g, s| {
        w.add_joint(DistanceJointDesc::new(Some(g), s, Vec3::ZERO, Vec3::ZERO).length(f32::NAN)).map(drop)
    });
    refused("local_anchor_b", |w, g, s| {
        w.add_joint(BallJointDesc::new(Some(g), s, Vec3::ZERO, Vec3::splat(f32::NAN))).map(drop)
    });
    refused("body_b", |w, _, s| w.add_joint(BallJointDesc::new(Some(s), s, Vec3::ZERO, Vec3::X)).map(drop));
    refused("hertz", |w, g, s| {
        w.add_joint(DistanceJointDesc::new(Some(g), s, Vec3::Y, Vec3::ZERO).spring(0.0, 1.0)).map(drop)
    });
    refused("drive_rate", |w, g, s| {
        w.add_joint(DistanceJointDesc::new(Some(g), s, Vec3::Y, Vec3::ZERO).drive_rate(f32::NAN)).map(drop)
    });
    // Neither body dynamic: the world and the fixed ground.
    refused("body_b", |w, g, _| w.add_joint(BallJointDesc::new(None, g, Vec3::ZERO, Vec3::ZERO)).map(drop));
}

#[test]
fn bad_configs_are_refused() {
    for (arg, c) in [
        ("substeps", WorldConfig { substeps: 0, ..Default::default() }),
        ("iterations", WorldConfig { iterations: 0, ..Default::default() }),
        ("gravity", WorldConfig { gravity: Vec3::new(0.0, f32::NAN, 0.0), ..Default::default() }),
        ("contact_hertz", WorldConfig { contact_hertz: -1.0, ..Default::default() }),
        ("max_linear_speed", WorldConfig { max_linear_speed: 0.0, ..Default::default() }),
    ] {
        let err = World::new(c).err().expect("refused");
        assert_eq!(err.argument(), Some(arg));
        refused(arg, |w, _, _| w.set_config(c));
    }
}

/// A removed body's handle is refused everywhere, and never aliases the body
/// that reuses its slot.
#[test]
fn stale_handles_are_refused() {
    let (mut w, g, s) = setup();
    let j = w.add_joint(DistanceJointDesc::new(Some(g), s, Vec3::new(0.0, 3.0, 0.0), Vec3::ZERO)).unwrap();
    assert_eq!(w.joint_bodies(j), Ok((Some(g), s)));
    w.remove_body(s).unwrap();
    assert_eq!(w.joint_bodies(j), Err(Error::StaleJoint(j)));
    assert!(!w.contains_joint(j), "joints go with their body");
    assert_eq!(w.remove_joint(j), Err(Error::StaleJoint(j)));
    let reuse = w.add_body(&sphere(0.2).position(Vec3::new(5.0, 1.0, 0.0))).unwrap();
    assert_eq!(reuse.index(), s.index(), "the slot is reused");
    let before = w.snapshot();
    assert_eq!(w.body(s), Err(Error::StaleBody(s)));
    assert_eq!(w.set_position(s, Vec3::ZERO), Err(Error::StaleBody(s)));
    assert_eq!(w.remove_body(s), Err(Error::StaleBody(s)));
    assert_eq!(w.add_joint(BallJointDesc::new(Some(g), s, Vec3::ZERO, Vec3::ZERO)), Err(Error::StaleBody(s)));
    assert_eq!(w.snapshot(), before);
    assert_eq!(w.body(reuse).unwrap().position, Vec3::new(5.0, 1.0, 0.0));
}

/// Corrupt snapshots are refused, never a panic.
#[test]
fn corrupt_snapshots_are_refused() {
    let (w, _, _) = setup();
    let good = w.snapshot();
    assert!(matches!(World::restore(&good[..good.len() - 3]), Err(Error::BadSnapshot(_))));
    assert!(matches!(World::restore(b"not a snapshot"), Err(Error::BadSnapshot(_))));
    // Every single-byte truncation and a byte flip at every position either
    // decodes or is refused; none may panic.
    for n in 0..good.len() {
        let _ = World::restore(&good[..n]);
        let mut flipped = good.clone();
        flipped[n] ^= 0xA5;
        if let Ok(mut restored) = World::restore(&flipped) {
            let _ = restored.step(1.0 / 60.0);
        }
    }
}

/// Values beyond the world's limits are refused before they can overflow
/// f32 arithmetic or parry's queries.
#[test]
fn out_of_range_inputs_are_refused() {
    use tether::limits::*;
    refused("position", |w, _, _| w.add_body(&sphere(1.0).position(Vec3::new(0.0, 0.0, 1e30))).map(drop));
    refused("position", |w, _, s| w.set_position(s, Vec3::splat(2.0 * MAX_COORDINATE)));
    refused("half_extents", |w, _, _| {
        w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::new(1.0, 0.5, 1e30) })).map(drop)
    });
    refused("radius", |w, _, _| w.add_body(&sphere(MIN_SIZE * 0.1)).map(drop));
    refused("radius", |w, _, _| w.add_body(&sphere(MAX_SIZE * 10.0)).map(drop));
    refused("linear_velocity", |w, _, s| w.set_linear_velocity(s, Vec3::new(0.0, 2.0 * MAX_SPEED, 0.0)));
    refused("mass", |w, _, _| w.add_body(&sphere(1.0).mass(2.0 * MAX_MASS)).map(drop));
    refused("dt", |w, _, _| w.step(2.0 * MAX_DT));
    refused("gravity", |w, _, _| w.set_config(WorldConfig { gravity: Vec3::new(0.0, -1e30, 0.0), ..Default::default() }));
    // A quaternion whose f32 length overflows is still a direction.
    let (mut w, _, _) = setup();
    let b = w.add_body(&sphere(0.5).position(Vec3::new(5.0, 5.0, 0.0)).rotation(Quat::from_xyzw(0.0, 0.0, 3e38, 3e38))).unwrap();
    let q = w.body(b).unwrap().rotation;
    assert!((q.length() - 1.0).abs() < 1e-6 && (q.z - q.w).abs() < 1e-6, "{q}");
}

/// Removing bodies that had contacts, then stepping, is fine: the contacts
/// go with them.
#[test]
fn removing_touching_bodies_then_stepping() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let g = w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    let box_ = |y: f32| BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.5) }).position(Vec3::new(0.0, y, 0.0));
    let a = w.add_body(&box_(0.5)).unwrap();
    let b = w.add_body(&box_(1.5)).unwrap();
    w.step(1.0 / 60.0).unwrap();
    w.step(1.0 / 60.0).unwrap();
    w.remove_body(g).unwrap();
    w.remove_body(a).unwrap();
    w.step(1.0 / 60.0).unwrap();
    let s = w.body(b).unwrap();
    assert!(s.position.is_finite() && s.linear_velocity.y < 0.0, "{s:?}");
}

/// A joint anchor far beyond its body (the 1e7 m anchor on a 1 m
/// ball sent it to 2.1e5 m/s in one step, and then its own snapshot was
/// refused) is refused, and so is 90 m on that 0.5 m ball; one within `MAX_ANCHOR_REACH` bounding radii is not,
/// and anchors on fixed bodies are only coordinates.
#[test]
fn joint_anchors_far_beyond_their_body_are_refused() {
    use tether::limits::MAX_ANCHOR_REACH;
    let far = Vec3::new(0.0, 1e7, 0.0);
    refused("local_anchor_b", |w, g, s| w.add_joint(BallJointDesc::new(Some(g), s, Vec3::ZERO, far)).map(drop));
    refused("local_anchor_a", |w, g, s| {
        w.add_joint(DistanceJointDesc::new(Some(s), g, Vec3::new(0.0, 0.0, 90.0), Vec3::ZERO)).map(drop)
    });
    let (mut w, g, s) = setup();
    // The ball's bounding radius is that of its bounding box's corner, √3 · 0.5 m.
    let edge = Vec3::new(0.0, 0.0, 0.866 * MAX_ANCHOR_REACH * 0.99);
    let j = w.add_joint(BallJointDesc::new(Some(g), s, Vec3::new(0.0, 1e6, 0.0), edge)).unwrap();
    w.step(1.0 / 60.0).unwrap();
    World::restore(&w.snapshot()).expect("whatever a step produces, restore accepts");
    w.remove_joint(j).unwrap();
}
