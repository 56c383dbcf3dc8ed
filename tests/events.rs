//! Contact and sensor events, collision filters and step impulses: begin
//! and end fire once each, in order, whatever the substeps; impulses are the
//! step's total; masked pairs never touch; a sensor never pushes.

use tether::{BodyDesc, BodyHandle, CollisionFilter, ContactEvent, ContactEventKind, Shape, Vec3, World, WorldConfig};

const DT: f32 = 1.0 / 60.0;

fn floor_world() -> (World, BodyHandle) {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let floor = w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    (w, floor)
}

fn ball(at: Vec3) -> BodyDesc {
    BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(at).mass(1.0)
}

/// Steps `n` times and returns every event, with the step it came in.
fn run(w: &mut World, n: usize) -> Vec<(usize, ContactEvent)> {
    let mut out = Vec::new();
    for i in 0..n {
        w.step(DT).unwrap();
        out.extend(w.events().iter().map(|e| (i, *e)));
        assert_eq!(w.stats().events, w.events().len());
    }
    out
}

/// Per pair, events alternate begin, end, begin...
fn assert_alternating(events: &[(usize, ContactEvent)]) {
    let mut state: Vec<((BodyHandle, BodyHandle), bool)> = Vec::new();
    for (step, e) in events {
        let key = if e.body_a < e.body_b { (e.body_a, e.body_b) } else { (e.body_b, e.body_a) };
        let touching = state.iter_mut().find(|(k, _)| *k == key);
        let begin = e.kind == ContactEventKind::Begin;
        match touching {
            Some((_, t)) => {
                assert_ne!(*t, begin, "step {step}: {e:?} repeats the pair's last event");
                *t = begin;
            }
            None => {
                assert!(begin, "step {step}: the pair's first event is an end: {e:?}");
                state.push((key, true));
            }
        }
    }
}

#[test]
fn a_landing_ball_begins_once_and_ends_once_when_lifted() {
    let (mut w, floor) = floor_world();
    let b = w.add_body(&ball(Vec3::new(0.0, 3.0, 0.0))).unwrap();
    let events = run(&mut w, 120);
    assert_eq!(events.len(), 1, "{events:?}");
    let (step, e) = events[0];
    assert_eq!((e.kind, e.body_a, e.body_b, e.sensor), (ContactEventKind::Begin, floor, b, false));
    // It falls 2.5 m: it lands at v = √(2 g h) = 7.0 m/s, at about t = 0.71 s.
    assert!((40..46).contains(&step), "landed at step {step}");
    // The landing's impulse stops the ball (e = 0): about m v plus one step's weight.
    let v = (2.0f32 * 9.81 * 2.5).sqrt();
    assert!(e.impulse > 0.8 * v && e.impulse < 1.3 * v, "impulse {} for m v = {v}", e.impulse);
    // Lift it clear: one end.
    w.set_position(b, Vec3::new(0.0, 5.0, 0.0)).unwrap();
    w.set_linear_velocity(b, Vec3::new(0.0, 3.0, 0.0)).unwrap();
    let events = run(&mut w, 5);
    assert_eq!(events.len(), 1, "{events:?}");
    assert_eq!((events[0].1.kind, events[0].1.body_a, events[0].1.body_b, events[0].1.impulse), (ContactEventKind::End, floor, b, 0.0));
}

#[test]
fn a_bouncing_ball_alternates_begin_and_end_whatever_the_substeps() {
    for substeps in [1, 4, 7] {
        let mut w = World::new(WorldConfig { substeps, ..WorldConfig::default() }).unwrap();
        w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y }).restitution(0.8)).unwrap();
        w.add_body(&ball(Vec3::new(0.0, 4.0, 0.0)).restitution(0.8)).unwrap();
        let events = run(&mut w, 400);
        assert_alternating(&events);
        let begins = events.iter().filter(|(_, e)| e.kind == ContactEventKind::Begin).count();
        assert!(begins >= 4, "{substeps} substeps: {begins} bounces");
        assert!(events.iter().all(|(_, e)| e.kind == ContactEventKind::End || e.impulse > 0.0));
    }
}

#[test]
fn a_resting_ball_carries_its_weight_over_the_step() {
    // The step total, not the last substep's: m g dt over the step.
    for substeps in [1, 4, 8] {
        let mut w = World::new(WorldConfig { substeps, sleeping: false, ..WorldConfig::default() }).unwrap();
        w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
        w.add_body(&ball(Vec3::new(0.0, 0.5, 0.0))).unwrap();
        for _ in 0..60 {
            w.step(DT).unwrap();
        }
        let total: f32 = w.contacts().iter().map(|c| c.normal_impulse).sum();
        let weight = 9.81 * DT;
        assert!((total - weight).abs() < 0.01 * weight, "{substeps} substeps: {total} N·s, m g dt = {weight}");
    }
    // A box on four points: the points share it.
    let (mut w, _) = floor_world();
    w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.5) }).position(Vec3::new(0.0, 0.5, 0.0)).mass(3.0)).unwrap();
    for _ in 0..20 {
        w.step(DT).unwrap();
    }
    let contacts = w.contacts();
    assert_eq!(contacts.len(), 4);
    let total: f32 = contacts.iter().map(|c| c.normal_impulse).sum();
    assert!((total - 3.0 * 9.81 * DT).abs() < 0.01 * 3.0 * 9.81 * DT, "{total}");
}

#[test]
fn removing_a_touching_body_ends_its_pairs_at_the_next_step() {
    let (mut w, floor) = floor_world();
    let a = w.add_body(&ball(Vec3::new(0.0, 0.5, 0.0))).unwrap();
    let b = w.add_body(&ball(Vec3::new(0.0, 1.5, 0.0))).unwrap();
    let begun = run(&mut w, 10);
    assert_eq!(begun.len(), 2, "{begun:?}");
    w.remove_body(a).unwrap();
    let events = run(&mut w, 1);
    let ends: Vec<_> = events.iter().filter(|(_, e)| e.kind == ContactEventKind::End).map(|(_, e)| (e.body_a, e.body_b)).collect();
    assert!(ends.contains(&(floor, a)) && ends.contains(&(a, b)), "{events:?}");
    assert_eq!(events.first().map(|(_, e)| e.kind), Some(ContactEventKind::End), "the removal's ends come first");
    let all = [begun, events, run(&mut w, 120)].concat();
    assert_alternating(&all);
}

#[test]
fn a_sensor_never_pushes_and_reports_entry_and_exit() {
    // The same fall with and without a sensor box in the way: bit for bit alike.
    let sensor_box = BodyDesc::fixed(Shape::Cuboid { half_extents: Vec3::new(2.0, 0.5, 2.0) }).position(Vec3::new(0.0, 3.0, 0.0)).sensor(true);
    let mut plain = World::new(WorldConfig::default()).unwrap();
    let mut with = World::new(WorldConfig::default()).unwrap();
    let pb = plain.add_body(&ball(Vec3::new(0.0, 8.0, 0.0))).unwrap();
    let s = with.add_body(&sensor_box).unwrap();
    let wb = with.add_body(&ball(Vec3::new(0.0, 8.0, 0.0))).unwrap();
    assert!(with.is_sensor(s).unwrap());
    let mut events = Vec::new();
    for i in 0..90 {
        plain.step(DT).unwrap();
        with.step(DT).unwrap();
        assert_eq!(plain.body(pb).unwrap(), with.body(wb).unwrap(), "step {i}: the sensor pushed");
        assert!(with.contacts().is_empty());
        events.extend(with.events().iter().map(|e| (i, *e)));
    }
    assert_eq!(events.len(), 2, "{events:?}");
    let (enter, exit) = (events[0], events[1]);
    assert_eq!((enter.1.kind, enter.1.body_a, enter.1.body_b, enter.1.sensor, enter.1.impulse), (ContactEventKind::Begin, s, wb, true, 0.0));
    assert_eq!((exit.1.kind, exit.1.body_a, exit.1.body_b, exit.1.sensor), (ContactEventKind::End, s, wb, true));
    // It overlaps from y = 4.0 down to y = 2.0: free fall from 8 takes √(2·4/g) = 0.90 s and √(2·6/g) = 1.11 s.
    let t = |i: usize| (i + 1) as f32 * DT;
    assert!((t(enter.0) - 0.903).abs() < 2.0 * DT, "entered at {}", t(enter.0));
    assert!((t(exit.0) - 1.106).abs() < 2.0 * DT, "left at {}", t(exit.0));
}

#[test]
fn a_sensor_sees_a_kinematic_body_and_its_overlap_ends_on_removal() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let trigger = w.add_body(&BodyDesc::fixed(Shape::Sphere { radius: 1.0 }).sensor(true)).unwrap();
    let mover = w.add_body(&BodyDesc::kinematic(Shape::Cuboid { half_extents: Vec3::splat(0.25) }).position(Vec3::new(-3.0, 0.0, 0.0)).linear_velocity(Vec3::new(3.0, 0.0, 0.0))).unwrap();
    let events = run(&mut w, 40);
    assert_eq!(events.len(), 1, "{events:?}");
    assert_eq!((events[0].1.kind, events[0].1.body_a, events[0].1.body_b), (ContactEventKind::Begin, trigger, mover));
    assert_eq!(w.sensor_overlaps(), vec![(trigger, mover)]);
    w.remove_body(mover).unwrap();
    let events = run(&mut w, 1);
    assert_eq!(events.len(), 1);
    assert_eq!((events[0].1.kind, events[0].1.sensor), (ContactEventKind::End, true));
    assert!(w.sensor_overlaps().is_empty());
}

#[test]
fn masked_pairs_never_touch() {
    const PLAYER: u32 = 1;
    const DEBRIS: u32 = 2;
    let (mut w, floor) = floor_world();
    let player = w.add_body(&ball(Vec3::new(0.0, 0.5, 0.0)).filter(PLAYER, !DEBRIS)).unwrap();
    // Debris falls onto the player and through it, onto the floor.
    let debris = w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.2) }).position(Vec3::new(0.0, 3.0, 0.0)).filter(DEBRIS, u32::MAX)).unwrap();
    let events = run(&mut w, 120);
    for (_, e) in &events {
        let pair = (e.body_a, e.body_b);
        assert!(pair != (player, debris) && pair != (debris, player), "{e:?}");
    }
    for c in w.contacts() {
        assert!(!(c.body_a == player && c.body_b == debris || c.body_a == debris && c.body_b == player));
    }
    assert!((w.body(debris).unwrap().position.y - 0.2).abs() < 0.01, "the debris rests on the floor, inside the player");
    assert!(events.iter().any(|(_, e)| e.body_a == floor && e.body_b == debris && e.kind == ContactEventKind::Begin));
    // Either side can refuse: the debris refuses the floor now, and falls through it.
    w.set_collision_filter(debris, CollisionFilter::new(DEBRIS, !1 & !DEBRIS & !PLAYER)).unwrap();
    w.set_collision_filter(floor, CollisionFilter::new(1, u32::MAX)).unwrap();
    let events = run(&mut w, 30);
    assert!(events.iter().any(|(_, e)| e.body_a == floor && e.body_b == debris && e.kind == ContactEventKind::End), "{events:?}");
    assert!(w.body(debris).unwrap().position.y < -0.5);
    assert!((w.body(player).unwrap().position.y - 0.5).abs() < 0.01, "the player still stands on the floor");
}

#[test]
fn a_sensor_made_solid_pushes_and_a_solid_made_sensor_stops() {
    let (mut w, floor) = floor_world();
    let b = w.add_body(&ball(Vec3::new(0.0, 0.5, 0.0))).unwrap();
    run(&mut w, 60);
    w.set_sensor(floor, true).unwrap();
    let events = run(&mut w, 1);
    let kinds: Vec<_> = events.iter().map(|(_, e)| (e.kind, e.sensor)).collect();
    assert!(kinds.contains(&(ContactEventKind::End, false)) && kinds.contains(&(ContactEventKind::Begin, true)), "{kinds:?}");
    run(&mut w, 60);
    assert!(w.body(b).unwrap().position.y < -1.0, "the ball falls through a sensor floor");
}

/// A flat grid mesh of `n` × `n` cells of `cell` metres, top at y = 0.
fn grid_mesh(n: u32, cell: f32) -> Shape {
    let half = n as f32 * cell / 2.0;
    let vertices = (0..=n).flat_map(|i| (0..=n).map(move |j| Vec3::new(i as f32 * cell - half, 0.0, j as f32 * cell - half))).collect();
    let index = |i: u32, j: u32| i * (n + 1) + j;
    let triangles = (0..n)
        .flat_map(|i| (0..n).flat_map(move |j| [[index(i, j), index(i, j + 1), index(i + 1, j + 1)], [index(i, j), index(i + 1, j + 1), index(i + 1, j)]]))
        .collect();
    Shape::TriMesh { vertices, triangles, two_sided: true }
}

#[test]
fn a_box_sliding_across_mesh_triangles_begins_once_and_never_ends() {
    // The box touches several triangles at once and different ones as it
    // goes: one pair, one begin, no end, until it is lifted off.
    let mut w = World::new(WorldConfig::default()).unwrap();
    let mesh = w.add_body(&BodyDesc::fixed(grid_mesh(16, 0.5))).unwrap();
    let b = w
        .add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.3) }).position(Vec3::new(-3.0, 0.31, 0.1)).friction(0.2))
        .unwrap();
    let mut events = run(&mut w, 10);
    w.set_linear_velocity(b, Vec3::new(4.0, 0.0, 0.3)).unwrap();
    events.extend(run(&mut w, 60));
    let touched: std::collections::BTreeSet<u32> = w.contacts().iter().map(|c| c.body_a.index()).collect();
    assert_eq!(touched, [mesh.index()].into(), "contacts are with the mesh");
    assert_eq!(events.len(), 1, "{events:?}");
    assert_eq!((events[0].1.kind, events[0].1.body_a, events[0].1.body_b), (ContactEventKind::Begin, mesh, b));
    assert!(w.body(b).unwrap().position.x > -1.5, "it slid across many triangles (0.5 m cells)");
    w.set_position(b, Vec3::new(0.0, 5.0, 0.0)).unwrap();
    let events = run(&mut w, 2);
    assert_eq!(events.iter().map(|(_, e)| e.kind).collect::<Vec<_>>(), [ContactEventKind::End]);
    // A ray finds the mesh.
    let hit = w.cast_ray(Vec3::new(1.3, 2.0, -0.7), Vec3::new(0.0, -1.0, 0.0), 10.0, &tether::QueryFilter::default()).unwrap().unwrap();
    assert_eq!(hit.body, mesh);
    assert!((hit.distance - 2.0).abs() < 1e-5 && (hit.normal.y.abs() - 1.0).abs() < 1e-5, "{hit:?}");
}
