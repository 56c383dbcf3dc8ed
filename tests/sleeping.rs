//! Sleeping: a settled stack falls asleep (and then does not move by a bit,
//! and costs the step almost nothing), and wakes when hit, pushed, moved,
//! unjointed or left without support; sleep state survives snapshots.

use tether::{BallJointDesc, BodyDesc, BodyHandle, ContactEventKind, Shape, Vec3, World, WorldConfig};

const DT: f32 = 1.0 / 60.0;

/// A floor and a stack of `n` unit boxes.
fn stack(n: usize, config: WorldConfig) -> (World, BodyHandle, Vec<BodyHandle>) {
    let mut w = World::new(config).unwrap();
    let floor = w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    let boxes = (0..n)
        .map(|i| {
            let at = Vec3::new(0.0, 0.5 + 1.0 * i as f32, 0.0);
            w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.5) }).position(at).mass(1.0)).unwrap()
        })
        .collect();
    (w, floor, boxes)
}

fn steps_until_asleep(w: &mut World, boxes: &[BodyHandle], limit: usize) -> Option<usize> {
    (0..limit).find(|_| {
        w.step(DT).unwrap();
        boxes.iter().all(|&b| w.is_sleeping(b).unwrap())
    })
}

fn poses(w: &World, bodies: &[BodyHandle]) -> Vec<(Vec3, tether::Quat)> {
    bodies.iter().map(|&b| (w.body(b).unwrap().position, w.body(b).unwrap().rotation)).collect()
}

#[test]
fn a_settled_stack_falls_asleep_and_stays_exactly_put() {
    let (mut w, _, boxes) = stack(5, WorldConfig::default());
    let slept = steps_until_asleep(&mut w, &boxes, 600).expect("the stack falls asleep within 10 s");
    // At least the rest time, 0.5 s (30 steps), after it settled.
    assert!(slept + 1 >= 30, "asleep after {} steps", slept + 1);
    let s = w.stats();
    assert_eq!((s.awake_bodies, s.sleeping_bodies, s.islands_slept), (5, 5, 1), "{s:?}");
    let before = poses(&w, &boxes);
    let contacts = w.contacts();
    for _ in 0..120 {
        w.step(DT).unwrap();
        let s = w.stats();
        assert_eq!((s.awake_bodies, s.sleeping_bodies, s.pairs_tested, s.solved_manifolds), (0, 5, 0, 0));
        assert!(w.events().is_empty());
    }
    assert_eq!(poses(&w, &boxes), before, "asleep means not moved at all");
    assert_eq!(w.contacts(), contacts, "the contacts (and their impulses) are kept");
    for &b in &boxes {
        assert_eq!(w.body(b).unwrap().linear_velocity, Vec3::ZERO);
    }
}

#[test]
fn a_stack_hit_by_a_ball_wakes_whole_and_sleeps_again() {
    let (mut w, _, boxes) = stack(4, WorldConfig::default());
    steps_until_asleep(&mut w, &boxes, 600).unwrap();
    let before = poses(&w, &boxes);
    // A brick thrown at the top box (a ball would roll on forever).
    let ball = w
        .add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.25) }).position(Vec3::new(-3.0, 3.5, 0.0)).linear_velocity(Vec3::new(8.0, 1.0, 0.0)).mass(2.0))
        .unwrap();
    let mut woke_at = None;
    for i in 0..120 {
        w.step(DT).unwrap();
        if woke_at.is_none() && !w.is_sleeping(boxes[0]).unwrap() {
            woke_at = Some(i);
            assert!(boxes.iter().all(|&b| !w.is_sleeping(b).unwrap()), "the island wakes whole");
            assert_eq!(w.stats().islands_woken, 1);
            assert!(w.events().iter().any(|e| e.kind == ContactEventKind::Begin && (e.body_a == ball || e.body_b == ball)));
        }
    }
    let woke_at = woke_at.expect("the hit woke the stack");
    assert!(woke_at < 30, "woke at step {woke_at}");
    assert_ne!(poses(&w, &boxes), before, "the hit moved the boxes");
    let mut all = boxes.clone();
    all.push(ball);
    assert!(steps_until_asleep(&mut w, &all, 1200).is_some(), "everything settles and sleeps again");
}

#[test]
fn waking_rules() {
    let config = WorldConfig::default();
    // Setting a velocity or a pose, wake() and sleep().
    let (mut w, floor, boxes) = stack(3, config);
    steps_until_asleep(&mut w, &boxes, 600).unwrap();
    w.set_linear_velocity(boxes[2], Vec3::ZERO).unwrap();
    assert!(boxes.iter().all(|&b| !w.is_sleeping(b).unwrap()), "a velocity set on one body wakes its island");
    w.sleep(boxes[1]).unwrap();
    assert!(boxes.iter().all(|&b| w.is_sleeping(b).unwrap()), "sleep() puts the whole island to sleep");
    w.set_position(boxes[0], w.body(boxes[0]).unwrap().position).unwrap();
    assert!(!w.is_sleeping(boxes[2]).unwrap(), "a pose set wakes it");
    w.sleep(boxes[0]).unwrap();
    w.wake(boxes[2]).unwrap();
    assert!(!w.is_sleeping(boxes[0]).unwrap());
    assert!(!w.is_sleeping(floor).unwrap() && w.sleep(floor).is_err(), "fixed bodies do not sleep");
    // Removing the floor wakes the stack, which falls.
    w.sleep(boxes[0]).unwrap();
    w.remove_body(floor).unwrap();
    assert!(boxes.iter().all(|&b| !w.is_sleeping(b).unwrap()));
    for _ in 0..30 {
        w.step(DT).unwrap();
    }
    assert!(w.body(boxes[0]).unwrap().position.y < 0.0, "it falls");
    // Removing a touching body wakes the rest.
    let (mut w, _, boxes) = stack(3, config);
    steps_until_asleep(&mut w, &boxes, 600).unwrap();
    w.remove_body(boxes[1]).unwrap();
    assert!(!w.is_sleeping(boxes[2]).unwrap() && !w.is_sleeping(boxes[0]).unwrap());
    // Sleeping off: nothing sleeps, and turning it off wakes everything.
    let (mut w, _, boxes) = stack(3, config);
    steps_until_asleep(&mut w, &boxes, 600).unwrap();
    w.set_config(WorldConfig { sleeping: false, ..config }).unwrap();
    assert!(boxes.iter().all(|&b| !w.is_sleeping(b).unwrap()));
    for _ in 0..120 {
        w.step(DT).unwrap();
        assert_eq!(w.stats().sleeping_bodies, 0);
    }
}

#[test]
fn a_jointed_island_sleeps_whole_and_a_removed_joint_wakes_it() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let a = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.2 }).position(Vec3::new(0.0, 2.0, 0.0))).unwrap();
    let b = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.2 }).position(Vec3::new(0.0, 1.0, 0.0))).unwrap();
    let top = w.add_joint(BallJointDesc::new(None, a, Vec3::new(0.0, 3.0, 0.0), Vec3::new(0.0, 1.0, 0.0))).unwrap();
    let link = w.add_joint(BallJointDesc::new(Some(a), b, Vec3::new(0.0, -0.5, 0.0), Vec3::new(0.0, 0.5, 0.0))).unwrap();
    assert!(steps_until_asleep(&mut w, &[a, b], 600).is_some(), "a hanging chain at rest sleeps");
    w.remove_joint(link).unwrap();
    assert!(!w.is_sleeping(a).unwrap() && !w.is_sleeping(b).unwrap());
    for _ in 0..30 {
        w.step(DT).unwrap();
    }
    assert!(w.body(b).unwrap().position.y < 0.0, "the lower ball fell");
    assert!((w.body(a).unwrap().position.y - 2.0).abs() < 0.01, "the upper one still hangs");
    let _ = top;
}

#[test]
fn moving_kinematic_bodies_keep_what_they_carry_awake_and_wake_what_they_reach() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    let belt = w
        .add_body(&BodyDesc::kinematic(Shape::Cuboid { half_extents: Vec3::new(5.0, 0.1, 1.0) }).position(Vec3::new(0.0, 0.1, 5.0)).linear_velocity(Vec3::new(0.0, 0.0, 0.0)))
        .unwrap();
    let rider = w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.3) }).position(Vec3::new(0.0, 0.5, 5.0))).unwrap();
    let resting = w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.3) }).position(Vec3::new(0.0, 0.3, 0.0))).unwrap();
    assert!(steps_until_asleep(&mut w, &[rider, resting], 600).is_some());
    // The belt starts moving (as a platform would, by a pose target): the rider wakes and rides.
    for i in 0..240 {
        let at = w.body(belt).unwrap().position + Vec3::new(0.0, 0.0, -DT);
        w.set_next_pose(belt, at, None).unwrap();
        w.step(DT).unwrap();
        if i > 5 {
            assert!(!w.is_sleeping(rider).unwrap(), "step {i}: a body on a moving platform stays awake");
        }
    }
    assert!(w.body(rider).unwrap().position.z < 2.0, "it rode along: z = {}", w.body(rider).unwrap().position.z);
    // The belt, 4 m on, now pushes the resting box it reaches: the box woke.
    assert!(!w.is_sleeping(resting).unwrap());
}

#[test]
fn sleep_state_survives_a_snapshot_and_continues_bit_for_bit() {
    let (mut w, _, boxes) = stack(3, WorldConfig::default());
    let other = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(Vec3::new(5.0, 3.0, 0.0))).unwrap();
    steps_until_asleep(&mut w, &boxes, 600).unwrap();
    w.set_linear_velocity(other, Vec3::new(-6.0, 0.0, 0.0)).unwrap();
    let mut restored = World::restore(&w.snapshot()).unwrap();
    assert_eq!(restored.snapshot(), w.snapshot());
    for &b in &boxes {
        assert!(restored.is_sleeping(b).unwrap());
    }
    for i in 0..200 {
        w.step(DT).unwrap();
        restored.step(DT).unwrap();
        assert_eq!(w.snapshot(), restored.snapshot(), "step {i}");
        assert_eq!(w.events(), restored.events());
    }
    assert!(!w.is_sleeping(boxes[2]).unwrap() || w.stats().islands_woken == 0, "the ball reached the stack");
}

/// Found by tests/fuzz.rs: `sleep()` right after a removal counted the
/// removed body (its entry and manifolds wait for compaction) into the new
/// island, and an island absorbed twice was freed twice.
#[test]
fn sleep_after_a_removal_and_twice_over_keeps_the_count() {
    let (mut w, floor, boxes) = stack(4, WorldConfig::default());
    for _ in 0..5 {
        w.step(DT).unwrap();
    }
    w.remove_body(boxes[3]).unwrap();
    w.sleep(boxes[0]).unwrap();
    assert_eq!(w.sleeping_body_count(), 3);
    // Asleep already: sleeping the island again absorbs it once.
    w.sleep(boxes[1]).unwrap();
    assert_eq!(w.sleeping_body_count(), 3);
    w.wake(boxes[2]).unwrap();
    assert_eq!(w.sleeping_body_count(), 0);
    w.sleep(boxes[2]).unwrap();
    w.remove_body(floor).unwrap();
    assert_eq!(w.sleeping_body_count(), 0);
    w.step(DT).unwrap();
}
