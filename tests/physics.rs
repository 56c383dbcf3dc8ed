//! Physical truths the engine must respect: resting contact, closed-form
//! pendulum motion, conservation laws in collisions, energy-adding drives,
//! and determinism. Each test states its tolerance and why.

use std::f32::consts::PI;
use tether::{
    BallJointDesc, BodyDesc, BodyHandle, DistanceJointDesc, Quat, Shape, Vec3, World, WorldConfig,
};

const DT: f32 = 1.0 / 60.0;

fn world() -> World {
    World::new(WorldConfig::default()).unwrap()
}

fn zero_g() -> World {
    World::new(WorldConfig { gravity: Vec3::ZERO, ..WorldConfig::default() }).unwrap()
}

fn ground(world: &mut World) -> BodyHandle {
    world.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap()
}

/// A sphere dropped from 1 m settles with less than 1% of its radius of
/// overlap and no jitter: speed below 1e-3 m/s over the last of 3 s.
#[test]
fn sphere_comes_to_rest_on_plane() {
    let mut w = world();
    ground(&mut w);
    let r = 0.5;
    let s = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: r }).position(Vec3::new(0.0, 1.5, 0.0))).unwrap();
    let mut worst_late_speed = 0.0f32;
    for step in 0..180 {
        w.step(DT).unwrap();
        let b = w.body(s).unwrap();
        assert!(r - b.position.y < 0.01 * r + 0.05 * (step < 60) as i32 as f32, "step {step}: y = {}", b.position.y);
        if step >= 120 {
            worst_late_speed = worst_late_speed.max(b.linear_velocity.length());
        }
    }
    let b = w.body(s).unwrap();
    let penetration = r - b.position.y;
    assert!(penetration < 0.01 * r, "penetration {penetration}");
    assert!(penetration > -1e-3, "floating {penetration} above the plane");
    assert!(worst_late_speed < 1e-3, "jitter: speed {worst_late_speed}");
}

/// A box resting on a plane touches it at its four bottom corners and stays
/// where it was put, without sliding or turning.
#[test]
fn box_rests_on_four_points_without_drift() {
    let mut w = world();
    let g = ground(&mut w);
    let start = Vec3::new(0.3, 0.5, -0.2);
    let rot = Quat::from_rotation_y(0.4);
    let b = w
        .add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.5) }).position(start).rotation(rot))
        .unwrap();
    for _ in 0..180 {
        w.step(DT).unwrap();
    }
    let contacts: Vec<_> = w.contacts().into_iter().filter(|c| c.body_a == g && c.body_b == b).collect();
    assert_eq!(contacts.len(), 4, "{contacts:#?}");
    for c in &contacts {
        assert!((c.normal - Vec3::Y).length() < 1e-5);
        // Each point is a bottom corner: 0.5·√2 from the box axis.
        let off = c.point - start;
        assert!((Vec3::new(off.x, 0.0, off.z).length() - 0.5 * 2f32.sqrt()).abs() < 0.01, "{c:?}");
    }
    let s = w.body(b).unwrap();
    let drift = Vec3::new(s.position.x - start.x, 0.0, s.position.z - start.z).length();
    assert!(drift < 1e-4, "slid {drift} m");
    assert!((s.position.y - 0.5).abs() < 0.005, "height {}", s.position.y);
    let angle = s.rotation.angle_between(rot);
    assert!(angle < 1e-3, "turned {angle} rad");
    assert!(s.linear_velocity.length() < 1e-3 && s.angular_velocity.length() < 1e-3);
}

/// A ball on a rigid distance constraint from a world point swings as a
/// pendulum: the length stays within 1e-3 of L for 10 s, and the small-angle
/// period is within 1% of 2π√(L/g). The joint is at the ball's centre, so
/// the ball's spin does not couple in: it is a simple pendulum.
#[test]
fn pendulum_length_and_period() {
    let mut w = world();
    let l = 1.0f32;
    let pivot = Vec3::new(0.0, 2.0, 0.0);
    let theta0 = 0.05f32;
    let start = pivot + Vec3::new(l * theta0.sin(), -l * theta0.cos(), 0.0);
    let ball = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.05 }).position(start).mass(1.0)).unwrap();
    let j = w.add_joint(DistanceJointDesc::new(None, ball, pivot, Vec3::ZERO)).unwrap();
    assert!((w.joint_length(j).unwrap().unwrap() - l).abs() < 1e-6);
    let mut worst = 0.0f32;
    let mut crossings = Vec::new();
    let mut last_x = start.x;
    let steps = (10.0 / DT) as usize;
    for step in 1..=steps {
        w.step(DT).unwrap();
        let p = w.body(ball).unwrap().position;
        worst = worst.max(((p - pivot).length() - l).abs());
        // Downward crossings of x = 0, interpolated within the step.
        if last_x > 0.0 && p.x <= 0.0 {
            let frac = last_x / (last_x - p.x);
            crossings.push((step as f32 - 1.0 + frac) * DT);
        }
        last_x = p.x;
    }
    assert!(worst < 1e-3 * l, "length error {worst}");
    assert!(crossings.len() >= 4, "{crossings:?}");
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f32;
    // Finite amplitude lengthens the period by θ₀²/16 ≈ 0.016%: negligible.
    let expected = 2.0 * PI * (l / 9.81).sqrt();
    assert!((period / expected - 1.0).abs() < 0.01, "period {period}, expected {expected}");
}

/// Two spheres meeting head-on, off-centre, in zero gravity: linear momentum
/// is conserved to 1e-5 (relative); with restitution 1, kinetic energy to
/// 1e-3 (relative).
#[test]
fn collision_conserves_momentum_and_elastic_energy() {
    let mut w = zero_g();
    let a = w
        .add_body(
            &BodyDesc::dynamic(Shape::Sphere { radius: 0.5 })
                .position(Vec3::new(-2.0, 0.0, 0.0))
                .linear_velocity(Vec3::new(3.0, 0.0, 0.0))
                .mass(2.0)
                .restitution(1.0)
                .friction(0.0),
        )
        .unwrap();
    let b = w
        .add_body(
            &BodyDesc::dynamic(Shape::Sphere { radius: 0.3 })
                .position(Vec3::new(2.0, 0.1, 0.0))
                .linear_velocity(Vec3::new(-1.0, 0.0, 0.0))
                .mass(1.0)
                .restitution(1.0)
                .friction(0.0),
        )
        .unwrap();
    let momentum = |w: &World| {
        let (sa, sb) = (w.body(a).unwrap(), w.body(b).unwrap());
        sa.linear_velocity * sa.mass + sb.linear_velocity * sb.mass
    };
    let energy = |w: &World| {
        let (sa, sb) = (w.body(a).unwrap(), w.body(b).unwrap());
        0.5 * sa.mass * sa.linear_velocity.length_squared() + 0.5 * sb.mass * sb.linear_velocity.length_squared()
    };
    let (p0, e0) = (momentum(&w), energy(&w));
    let mut touched = false;
    for _ in 0..120 {
        w.step(DT).unwrap();
        touched |= !w.contacts().is_empty();
    }
    assert!(touched, "the spheres must meet");
    let after = w.body(a).unwrap().linear_velocity;
    assert!(after.x < 2.5, "the collision must change A's velocity: {after}");
    let (p1, e1) = (momentum(&w), energy(&w));
    assert!((p1 - p0).length() <= 1e-5 * p0.length(), "momentum {p0} -> {p1}");
    assert!((e1 - e0).abs() <= 1e-3 * e0, "energy {e0} -> {e1}");
}

/// The seed's "adding energy" bias: a distance constraint driven at 0.2 m/s
/// lengthens by 0.2 m/s and lifts a hanging mass, doing work against gravity
/// (potential energy rises by m g Δh).
#[test]
fn drive_adds_energy_at_the_requested_rate() {
    let mut w = world();
    let pivot = Vec3::new(0.0, 5.0, 0.0);
    let ball =
        w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.1 }).position(Vec3::new(0.0, 4.0, 0.0)).mass(1.0)).unwrap();
    let rate = -0.2; // shortening: a winch pulling the mass up
    let j = w.add_joint(DistanceJointDesc::new(None, ball, pivot, Vec3::ZERO).drive_rate(rate)).unwrap();
    let steps = 120; // 2 s
    for _ in 0..steps {
        w.step(DT).unwrap();
    }
    let t = steps as f32 * DT;
    let length = w.joint_length(j).unwrap().unwrap();
    assert!((length - (1.0 + rate * t)).abs() < 1e-4, "rest length {length}");
    let y = w.body(ball).unwrap().position.y;
    let lifted = y - 4.0;
    assert!((lifted + rate * t).abs() < 0.01 * (rate * t).abs(), "lifted {lifted} m, expected {}", -rate * t);
    let v = w.body(ball).unwrap().linear_velocity;
    assert!((v.y + rate).abs() < 0.01, "winch speed {}", v.y);
}

/// A chain of ball joints hanging at rest keeps its links together: anchor
/// separation below 1% of a link's length after the chain has swung down.
#[test]
fn ball_joint_chain_holds_together() {
    let mut w = world();
    let link = 0.5;
    let mut prev: Option<BodyHandle> = None;
    let mut joints = Vec::new();
    for i in 0..20 {
        let body = w
            .add_body(
                &BodyDesc::dynamic(Shape::Capsule { radius: 0.05, half_height: 0.2 })
                    .position(Vec3::new(link * (i as f32 + 0.5), 10.0, 0.0))
                    .rotation(Quat::from_rotation_z(PI / 2.0))
                    .mass(1.0),
            )
            .unwrap();
        let top = Vec3::new(0.0, 0.5 * link, 0.0);
        let desc = match prev {
            None => BallJointDesc::new(None, body, Vec3::new(0.0, 10.0, 0.0), top),
            Some(p) => BallJointDesc::new(Some(p), body, -top, top),
        };
        joints.push(w.add_joint(desc).unwrap());
        prev = Some(body);
    }
    let mut worst = 0.0f32;
    for _ in 0..300 {
        w.step(DT).unwrap();
        for &j in &joints {
            worst = worst.max(w.joint_violation(j).unwrap());
        }
    }
    assert!(worst < 0.01 * link, "a joint opened by {worst} m");
}

/// Same inputs, same bits; and a world restored from a snapshot steps on
/// exactly like the original, warm-starting state included.
#[test]
fn deterministic_and_snapshot_exact() {
    let build = || {
        let mut w = world();
        ground(&mut w);
        for i in 0..30 {
            let shape = match i % 3 {
                0 => Shape::Sphere { radius: 0.3 },
                1 => Shape::Cuboid { half_extents: Vec3::new(0.3, 0.2, 0.25) },
                _ => Shape::Capsule { radius: 0.15, half_height: 0.2 },
            };
            let p = Vec3::new((i % 5) as f32 * 0.5, 0.5 + i as f32 * 0.35, (i % 4) as f32 * 0.3);
            w.add_body(&BodyDesc::dynamic(shape).position(p).rotation(Quat::from_rotation_x(i as f32))).unwrap();
        }
        w
    };
    let poses = |w: &World| -> Vec<u32> {
        w.body_handles()
            .flat_map(|h| {
                let s = w.body(h).unwrap();
                let mut v: Vec<u32> = s.position.to_array().iter().map(|x| x.to_bits()).collect();
                v.extend(s.rotation.to_array().iter().map(|x| x.to_bits()));
                v
            })
            .collect()
    };
    let (mut w1, mut w2) = (build(), build());
    for _ in 0..90 {
        w1.step(DT).unwrap();
        w2.step(DT).unwrap();
    }
    assert_eq!(poses(&w1), poses(&w2));
    let mut restored = World::restore(&w1.snapshot()).unwrap();
    assert_eq!(restored.snapshot(), w1.snapshot());
    for _ in 0..60 {
        w1.step(DT).unwrap();
        restored.step(DT).unwrap();
        assert_eq!(poses(&w1), poses(&restored));
    }
}

/// Two steps of dt/2 and one of dt differ, but a free body under gravity
/// follows the semi-implicit Euler recurrence exactly: after n substeps of h,
/// v = v0 + n g h and y = y0 + Σ v_k h = y0 + v0 n h + g h² n(n+1)/2.
#[test]
fn free_fall_follows_the_integrator_in_closed_form() {
    let mut w = world();
    let b = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.1 }).position(Vec3::new(0.0, 100.0, 0.0))).unwrap();
    let steps = 60;
    for _ in 0..steps {
        w.step(DT).unwrap();
    }
    let n = (steps * w.config().substeps as usize) as f32;
    let h = DT / w.config().substeps as f32;
    let g = -9.81f32;
    let y = 100.0 + g * h * h * n * (n + 1.0) / 2.0;
    let s = w.body(b).unwrap();
    assert!((s.position.y - y).abs() < 1e-3, "{} vs {y}", s.position.y);
    assert!((s.linear_velocity.y - g * h * n).abs() < 1e-4);
    // And within h·g·t/2 of the continuous ½ g t².
    let t = steps as f32 * DT;
    assert!((s.position.y - (100.0 + 0.5 * g * t * t)).abs() <= 0.5 * 9.81 * h * t + 1e-3);
}

/// A free box spinning near its intermediate axis tumbles (the Dzhanibekov
/// effect) while its angular momentum `L = R I Rᵀ ω` and kinetic energy stay
/// fixed. The midpoint gyroscopic step conserves both exactly for a frozen
/// orientation; what remains comes from updating the orientation to first
/// order in `hω` between velocity updates (measured over 6 s: 0.9% for L,
/// 3e-6 for E). Bounds: L within 2%, E within 1e-4.
#[test]
fn free_spin_conserves_angular_momentum() {
    let mut w = zero_g();
    let (a, b, c) = (0.6f32, 0.3, 0.1);
    let m = 2.0f32;
    let inertia = Vec3::new(m / 3.0 * (b * b + c * c), m / 3.0 * (a * a + c * c), m / 3.0 * (a * a + b * b));
    let w0 = Vec3::new(0.05, 6.0, 0.02); // about y, the intermediate axis
    let body = w
        .add_body(
            &BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::new(a, b, c) })
                .mass(m)
                .angular_velocity(w0),
        )
        .unwrap();
    let state = |w: &World| {
        let s = w.body(body).unwrap();
        let r = tether::Mat3::from_quat(s.rotation);
        let i_world = r * tether::Mat3::from_diagonal(inertia) * r.transpose();
        let l = i_world * s.angular_velocity;
        (l, 0.5 * s.angular_velocity.dot(l), s)
    };
    let (l0, e0, _) = state(&w);
    let mut flipped = false;
    let (mut worst_l, mut worst_e) = (0.0f32, 0.0f32);
    for _ in 0..360 {
        w.step(DT).unwrap();
        let (l, e, s) = state(&w);
        worst_l = worst_l.max((l - l0).length() / l0.length());
        worst_e = worst_e.max((e - e0).abs() / e0);
        assert!(e <= e0 * 1.0001, "energy grew: {e0} -> {e}");
        // The body's y axis turns over: it points against its start.
        flipped |= (s.rotation * Vec3::Y).y < -0.9;
    }
    assert!(worst_l < 0.02, "angular momentum drifted by {worst_l}");
    assert!(worst_e < 1e-4, "energy drifted by {worst_e}");
    assert!(flipped, "spin about the intermediate axis is unstable and must tumble");
}

/// A body lifted off the floor falls freely: the floor's contacts from the
/// step before must not hold it up once the narrow phase finds none.
#[test]
fn lifted_body_falls_freely() {
    let mut w = world();
    ground(&mut w);
    let s = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(Vec3::new(0.0, 0.5, 0.0))).unwrap();
    for _ in 0..60 {
        w.step(DT).unwrap();
    }
    w.set_position(s, Vec3::new(0.0, 100.0, 0.0)).unwrap();
    w.set_linear_velocity(s, Vec3::ZERO).unwrap();
    for _ in 0..60 {
        w.step(DT).unwrap();
    }
    let b = w.body(s).unwrap();
    // One second of free fall: v = −g t, y ≈ 100 − g t²/2 (within the
    // integrator's h·g·t/2 of it).
    assert!((b.linear_velocity.y + 9.81).abs() < 1e-3, "{b:?}");
    assert!((b.position.y - (100.0 - 0.5 * 9.81)).abs() < 0.03, "{b:?}");
}

/// A 2 m pendulum released horizontally, on the direct joint solver and on
/// the iterative one: over 10 s the energy stays within 1% of m g L (both
/// measured within 0.6%), and the direct solver keeps the length to 1e-5 L
/// (measured 1.2e-7; the iterative one 7e-4, bound 1e-3 L).
#[test]
fn swinging_pendulum_keeps_its_energy() {
    for direct in [true, false] {
        let mut w = World::new(WorldConfig { direct_joints: direct, ..WorldConfig::default() }).unwrap();
        let l = 2.0f32;
        let pivot = Vec3::new(0.0, 5.0, 0.0);
        let bob = w
            .add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.1 }).position(pivot + Vec3::new(l, 0.0, 0.0)).mass(1.0))
            .unwrap();
        let j = w.add_joint(DistanceJointDesc::new(None, bob, pivot, Vec3::ZERO)).unwrap();
        let energy = |w: &World| {
            let s = w.body(bob).unwrap();
            0.5 * s.linear_velocity.length_squared() + 9.81 * (s.position.y - pivot.y)
        };
        let e0 = energy(&w);
        let (mut worst_e, mut worst_c) = (0.0f32, 0.0f32);
        for _ in 0..600 {
            w.step(DT).unwrap();
            worst_e = worst_e.max((energy(&w) - e0).abs() / (9.81 * l));
            worst_c = worst_c.max(w.joint_violation(j).unwrap() / l);
        }
        assert!(worst_e < 0.01, "direct {direct}: energy drifted by {worst_e} m g L");
        let bound = if direct { 1e-5 } else { 1e-3 };
        assert!(worst_c < bound, "direct {direct}: length error {worst_c} L");
    }
}
