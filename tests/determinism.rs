//! Determinism: a pinned hash of a 600-step mixed scene, so any change in
//! results is seen and made on purpose, and worlds with equal state but
//! different histories step identically.

use tether::{BallJointDesc, BodyDesc, BodyHandle, DistanceJointDesc, Quat, Shape, Vec3, World, WorldConfig};

/// FNV-1a (64 bits) of the bit patterns of every body's pose and velocities,
/// in body order, with the simulated time.
fn state_hash(world: &World, hash: &mut u64) {
    let mut eat = |bits: u32| {
        for b in bits.to_le_bytes() {
            *hash ^= u64::from(b);
            *hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for h in world.body_handles() {
        let s = world.body(h).unwrap();
        for v in [s.position.to_array(), s.linear_velocity.to_array(), s.angular_velocity.to_array()] {
            v.iter().for_each(|x| eat(x.to_bits()));
        }
        s.rotation.to_array().iter().for_each(|x| eat(x.to_bits()));
    }
    let t = world.time().to_bits();
    eat(t as u32);
    eat((t >> 32) as u32);
}

/// The expected [`mixed_scene_hash`] with the default settings.
///
/// It changes whenever results change: a solver or collision change, a
/// different default, a new stage. When that is intended, run
/// `cargo test --test determinism -- --nocapture golden`, which prints the
/// new value, paste it here, and say in the commit message that results
/// changed and why. Debug and release builds give the same value.
const GOLDEN_HASH: u64 = 0x6c70_c519_9f57_c234;

/// 600 steps of a scene with everything: a floor, a pyramid of boxes, balls,
/// capsules, a convex hull, a chain of ball joints from a fixed pivot, a
/// spring, removals at step 150 (bodies, some touching) and 450 (a joint),
/// bodies added at 450, and a snapshot restored at step 300 that the rest of
/// the run continues from. Returns the hash of the state after every step.
fn mixed_scene_hash() -> u64 {
    // Sleeping off: the hash pins the solver's trajectory of every body
    // (sleeping freezes settled ones; `sleeping_scene_continues_bit_for_bit`
    // covers it).
    let mut w = World::new(WorldConfig { sleeping: false, ..WorldConfig::default() }).unwrap();
    w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    let cube = Shape::Cuboid { half_extents: Vec3::splat(0.5) };
    let mut pyramid = Vec::new();
    for row in 0..4 {
        for i in 0..(4 - row) {
            let x = i as f32 * 1.02 + row as f32 * 0.51 - 1.5;
            let at = Vec3::new(x, 0.5 + row as f32 * 1.0, 0.0);
            pyramid.push(w.add_body(&BodyDesc::dynamic(cube.clone()).position(at)).unwrap());
        }
    }
    let mut balls = Vec::new();
    for i in 0..6 {
        let at = Vec3::new(-3.0 + i as f32 * 0.3, 3.0 + i as f32 * 0.7, 0.4 * (i % 3) as f32 - 0.4);
        balls.push(w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.25 }).position(at).restitution(0.3)).unwrap());
    }
    let capsule = Shape::Capsule { radius: 0.15, half_height: 0.35 };
    let tilted = Quat::from_rotation_z(0.7);
    w.add_body(&BodyDesc::dynamic(capsule.clone()).position(Vec3::new(3.0, 2.0, 0.5)).rotation(tilted)).unwrap();
    let hull = Shape::ConvexHull {
        points: vec![
            Vec3::new(0.0, 0.6, 0.0),
            Vec3::new(0.5, -0.3, 0.4),
            Vec3::new(-0.5, -0.3, 0.4),
            Vec3::new(0.0, -0.3, -0.5),
        ],
    };
    w.add_body(&BodyDesc::dynamic(hull).position(Vec3::new(0.2, 6.0, 0.1)).angular_velocity(Vec3::new(1.0, 2.0, 0.0)))
        .unwrap();
    let pivot = w.add_body(&BodyDesc::fixed(Shape::Sphere { radius: 0.1 }).position(Vec3::new(6.0, 6.0, 0.0))).unwrap();
    let mut prev: BodyHandle = pivot;
    let mut links = Vec::new();
    for i in 0..5 {
        let at = Vec3::new(6.0 + 0.7 * (i + 1) as f32, 6.0, 0.0);
        let link = w.add_body(&BodyDesc::dynamic(capsule.clone()).position(at).rotation(Quat::from_rotation_z(std::f32::consts::FRAC_PI_2))).unwrap();
        let anchor_prev = if prev == pivot { Vec3::ZERO } else { Vec3::new(0.0, -0.35, 0.0) };
        links.push(w.add_joint(BallJointDesc::new(Some(prev), link, anchor_prev, Vec3::new(0.0, 0.35, 0.0))).unwrap());
        prev = link;
    }
    let bob = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.2 }).position(Vec3::new(-5.0, 4.0, 0.0))).unwrap();
    w.add_joint(DistanceJointDesc::new(None, bob, Vec3::new(-5.0, 6.0, 0.0), Vec3::ZERO).length(1.5).spring(2.0, 0.1))
        .unwrap();

    let mut hash = 0xcbf2_9ce4_8422_2325;
    for step in 0..600 {
        match step {
            150 => {
                // Two balls (touching the floor by now) and the top of the pyramid.
                w.remove_body(balls[1]).unwrap();
                w.remove_body(balls[4]).unwrap();
                w.remove_body(*pyramid.last().unwrap()).unwrap();
            }
            300 => w = World::restore(&w.snapshot()).unwrap(),
            450 => {
                w.remove_joint(links[2]).unwrap();
                for i in 0..3 {
                    let at = Vec3::new(-1.0 + i as f32, 5.0, -0.2);
                    w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.3 }).position(at)).unwrap();
                }
            }
            _ => {}
        }
        w.step(1.0 / 60.0).unwrap();
        assert_eq!(w.stats().quarantined, 0);
        state_hash(&w, &mut hash);
    }
    assert!(w.contacts().len() > 10, "the scene has contacts");
    hash
}

#[test]
fn golden_hash_of_the_mixed_scene() {
    let hash = mixed_scene_hash();
    println!("mixed scene hash: {hash:#018x}");
    assert_eq!(
        hash, GOLDEN_HASH,
        "results changed: the mixed scene's hash is {hash:#018x}, GOLDEN_HASH is {GOLDEN_HASH:#018x}. If the change \
         is intended, set GOLDEN_HASH to {hash:#018x} and say so in the commit message."
    );
}

#[test]
fn the_mixed_scene_is_reproducible() {
    assert_eq!(mixed_scene_hash(), mixed_scene_hash());
}

/// The scene the history test builds twice: boxes on a floor, a ball joint
/// chain, a ball on a spring.
fn add_scene(w: &mut World, mut between: impl FnMut(&mut World)) {
    w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    between(w);
    let cube = Shape::Cuboid { half_extents: Vec3::splat(0.4) };
    let mut bodies = Vec::new();
    for i in 0..6 {
        let at = Vec3::new(0.3 * (i % 2) as f32, 0.4 + 0.81 * i as f32, 0.0);
        bodies.push(w.add_body(&BodyDesc::dynamic(cube.clone()).position(at).rotation(Quat::from_rotation_y(0.1 * i as f32))).unwrap());
        between(w);
    }
    let a = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.2 }).position(Vec3::new(3.0, 3.0, 0.0))).unwrap();
    between(w);
    let b = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.2 }).position(Vec3::new(4.0, 3.0, 0.0))).unwrap();
    w.add_joint(BallJointDesc::new(None, a, Vec3::new(3.0, 4.0, 0.0), Vec3::ZERO)).unwrap();
    between(w);
    w.add_joint(DistanceJointDesc::new(Some(a), b, Vec3::ZERO, Vec3::ZERO)).unwrap();
    let c = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.3 }).position(Vec3::new(-3.0, 2.0, 0.0))).unwrap();
    w.add_joint(DistanceJointDesc::new(None, c, Vec3::new(-3.0, 4.0, 0.0), Vec3::ZERO).spring(1.5, 0.2)).unwrap();
    between(w);
}

/// Two worlds with equal state, one built directly and one whose slot
/// tables went through adds and removals of other bodies and joints (so
/// every handle differs), step bit for bit alike: the solver works in the
/// order bodies were added, which removal keeps, and never in slot order.
///
/// They do not step alike when their bodies (or joints) were added in a
/// different relative order, and in one corner: two spheres whose centres
/// coincide exactly are pushed apart along a direction drawn from their
/// slot indices.
#[test]
fn equal_states_with_different_histories_step_identically() {
    let mut plain = World::new(WorldConfig::default()).unwrap();
    add_scene(&mut plain, |_| {});
    let mut churned = World::new(WorldConfig::default()).unwrap();
    let mut decoys: Vec<BodyHandle> = Vec::new();
    let mut round = 0;
    add_scene(&mut churned, |w| {
        // Add decoys far away, join two of them, then remove every other.
        round += 1;
        for k in 0..round {
            let at = Vec3::new(100.0 + 3.0 * k as f32, 50.0, 10.0 * round as f32);
            decoys.push(w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(at)).unwrap());
        }
        if decoys.len() >= 2 {
            let (p, q) = (decoys[decoys.len() - 1], decoys[decoys.len() - 2]);
            let j = w.add_joint(BallJointDesc::new(Some(p), q, Vec3::ZERO, Vec3::new(3.0, 0.0, 0.0))).unwrap();
            if round % 2 == 0 {
                w.remove_joint(j).unwrap();
            }
        }
        decoys.retain(|&d| {
            let keep = d.index() % 2 == 0;
            if !keep {
                w.remove_body(d).unwrap();
            }
            keep
        });
    });
    for d in decoys.drain(..) {
        churned.remove_body(d).unwrap();
    }
    assert_eq!(plain.body_count(), churned.body_count());
    assert_eq!(plain.joint_count(), churned.joint_count());
    let handles = |w: &World| w.body_handles().map(|h| (h.index(), h.generation())).collect::<Vec<_>>();
    assert_ne!(handles(&plain), handles(&churned), "the histories leave different slot tables");
    for step in 0..400 {
        plain.step(1.0 / 60.0).unwrap();
        churned.step(1.0 / 60.0).unwrap();
        let (mut a, mut b) = (0, 0);
        state_hash(&plain, &mut a);
        state_hash(&churned, &mut b);
        assert_eq!(a, b, "the worlds diverged at step {step}");
        if step == 200 {
            // Churn again mid-run, away from the scene, without stepping in between.
            let far = churned.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 1.0 }).position(Vec3::splat(500.0))).unwrap();
            let j = churned.add_joint(BallJointDesc::new(None, far, Vec3::splat(501.0), Vec3::ZERO)).unwrap();
            churned.remove_joint(j).unwrap();
            churned.remove_body(far).unwrap();
        }
    }
    assert!(plain.contacts().len() >= 6);
}
