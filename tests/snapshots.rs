//! Snapshots: the header (magic, version, length, checksum), validation of
//! every index and value, world identity, and adding and removing after a
//! restore. Byte offsets below follow the layout in `crates/tether/src/snapshot.rs`.

use tether::{BallJointDesc, BodyDesc, BodyHandle, Error, Shape, Vec3, World, WorldConfig};

const HEADER: usize = 28;
/// The body slot table's count: after the header, the world id (4), the
/// config (3 vec3 floats, 3 u32, 9 f32, 2 flags, then the sleep flag and 2
/// f32 = 71) and the time (8).
const BODY_SLOTS: usize = HEADER + 4 + 71 + 8;

fn fnv1a(bytes: &[u8]) -> u64 {
    fnv1a_from(0xcbf2_9ce4_8422_2325, bytes)
}

fn fnv1a_from(mut hash: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}

/// Rewrites the checksum (of the version and the payload) after an edit, as
/// a buggy or hostile writer would.
fn reseal(blob: &mut [u8]) {
    let sum = fnv1a_from(fnv1a(&blob[8..12]), &blob[HEADER..]);
    blob[20..28].copy_from_slice(&sum.to_le_bytes());
}

fn u32_at(blob: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(blob[at..at + 4].try_into().unwrap())
}

fn put_u32(blob: &mut [u8], at: usize, v: u32) {
    blob[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

fn refused(blob: &[u8]) -> String {
    match World::restore(blob) {
        Err(Error::BadSnapshot(why)) => why,
        Err(e) => panic!("refused with the wrong error: {e}"),
        Ok(_) => panic!("a corrupt blob was accepted"),
    }
}

fn ball(x: f32) -> BodyDesc {
    BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(Vec3::new(x, 0.5, 0.0))
}

/// A stepped world with a floor, three balls (the middle one removed, so
/// the body slot table has a hole and a one-entry free list) and a joint.
fn world() -> (World, Vec<BodyHandle>) {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let floor = w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    let balls: Vec<BodyHandle> = (0..3).map(|i| w.add_body(&ball(i as f32 * 2.0)).unwrap()).collect();
    w.add_joint(BallJointDesc::new(None, balls[2], Vec3::new(4.0, 3.0, 0.0), Vec3::ZERO)).unwrap();
    for _ in 0..20 {
        w.step(1.0 / 60.0).unwrap();
    }
    w.remove_body(balls[1]).unwrap();
    w.step(1.0 / 60.0).unwrap();
    (w, vec![floor, balls[0], balls[2]])
}

#[test]
fn every_single_byte_change_and_cut_is_refused() {
    let (w, _) = world();
    let good = w.snapshot();
    World::restore(&good).unwrap();
    for at in 0..good.len() {
        for flip in [0x01, 0x80, 0xff] {
            let mut bad = good.clone();
            bad[at] ^= flip;
            assert!(World::restore(&bad).is_err(), "a change of byte {at} (^{flip:#x}) was accepted");
        }
        assert!(World::restore(&good[..at]).is_err(), "a blob cut to {at} bytes was accepted");
    }
    let mut longer = good.clone();
    longer.push(0);
    assert!(refused(&longer).contains("cut short or extended"));
    let mut bad = good.clone();
    bad[HEADER + 40] ^= 1;
    assert!(refused(&bad).contains("checksum mismatch"));
}

#[test]
fn other_versions_are_refused_by_name() {
    let (w, _) = world();
    let good = w.snapshot();
    let current = u32_at(&good, 8);
    let mut future = good.clone();
    put_u32(&mut future, 8, current + 1);
    let why = refused(&future);
    assert!(why.contains(&format!("format version {}", current + 1)) && why.contains("newer tether"), "{why}");
    // Versions 3 and 4 are read (see `version_3_snapshots_are_read`); the one before them is not.
    let mut past = good.clone();
    put_u32(&mut past, 8, 2);
    let why = refused(&past);
    assert!(why.contains("format version 2") && why.contains("not readable"), "{why}");
    let mut v1 = good.clone();
    v1[..8].copy_from_slice(b"TETHERS1");
    assert!(refused(&v1).contains("format version 1"));
    assert!(refused(b"PNG\x0d\x0a\x1a\x0a and more bytes than a header").contains("not a tether snapshot"));
    assert!(refused(b"TETH").contains("too short"));
}

#[test]
fn corrupt_free_lists_and_slots_are_refused_by_name() {
    let (w, _) = world();
    let good = w.snapshot();
    let slots = u32_at(&good, BODY_SLOTS) as usize;
    assert_eq!(slots, 4, "floor and three balls");
    let free_count = BODY_SLOTS + 4 + 8 * slots;
    assert_eq!(u32_at(&good, free_count), 1, "one free slot: the removed ball's");
    let free_entry = free_count + 4;
    assert_eq!(u32_at(&good, free_entry), 2);

    let edit = |f: &dyn Fn(&mut Vec<u8>)| {
        let mut blob = good.clone();
        f(&mut blob);
        reseal(&mut blob);
        refused(&blob)
    };
    // A free entry past the table (made the next add panic before).
    let why = edit(&|b| put_u32(b, free_entry, 9));
    assert!(why.contains("free list entry 0 names slot 9 of a table of 4"), "{why}");
    // A free entry naming a live slot (made the next add overwrite a body).
    let why = edit(&|b| put_u32(b, free_entry, 1));
    assert!(why.contains("names slot 1, which is occupied"), "{why}");
    // A vacant slot missing from the free list.
    let why = edit(&|b| {
        put_u32(b, free_count, 0);
        b.drain(free_entry..free_entry + 4);
        let len = (b.len() - HEADER) as u64;
        b[12..20].copy_from_slice(&len.to_le_bytes());
    });
    assert!(why.contains("missing from the free list"), "{why}");
    // A slot pointing at a body that does not point back.
    let slot1_dense = BODY_SLOTS + 4 + 8 + 4;
    let why = edit(&|b| put_u32(b, slot1_dense, 2));
    assert!(why.contains("does not point back"), "{why}");
}

#[test]
fn values_no_step_could_produce_are_refused() {
    let (w, balls) = world();
    let good = w.snapshot();
    // Find the last ball's centre by its bit pattern (bodies come before
    // contacts) and move it to 1e30.
    let x = w.body(balls[2]).unwrap().position.x.to_bits().to_le_bytes();
    let at = BODY_SLOTS + good[BODY_SLOTS..].windows(4).position(|win| win == x).expect("the ball's x is in the blob");
    let mut blob = good.clone();
    blob[at..at + 4].copy_from_slice(&1e30f32.to_bits().to_le_bytes());
    reseal(&mut blob);
    let why = refused(&blob);
    assert!(why.contains("out of bounds") || why.contains("position"), "{why}");
    // A warm-start impulse of 1e30 (the restored world turned NaN in 3 steps before).
    let contacts = w.contacts();
    assert!(!contacts.is_empty());
    let impulse = contacts[0].normal_impulse.to_bits().to_le_bytes();
    let at = good.windows(4).rposition(|win| win == impulse).expect("the impulse is in the blob");
    let mut blob = good.clone();
    blob[at..at + 4].copy_from_slice(&1e30f32.to_bits().to_le_bytes());
    reseal(&mut blob);
    assert!(refused(&blob).contains("impulse"));
}

#[test]
fn a_restored_world_adds_and_removes_like_the_original() {
    let (mut original, bodies) = world();
    let mut restored = World::restore(&original.snapshot()).unwrap();
    assert_eq!(restored.id(), original.id());
    // The original's handles name the same bodies in the copy.
    for &h in &bodies {
        assert_eq!(restored.body(h).unwrap(), original.body(h).unwrap());
    }
    for w in [&mut original, &mut restored] {
        // Reuses the free slot, then grows the table; removes an old body
        // and a new one; joins new to old.
        let a = w.add_body(&ball(-3.0)).unwrap();
        let b = w.add_body(&ball(-6.0)).unwrap();
        assert_eq!(a.index(), 2, "the removed ball's slot is reused");
        assert_eq!(b.index(), 4);
        w.add_joint(BallJointDesc::new(Some(a), b, Vec3::ZERO, Vec3::new(3.0, 0.0, 0.0))).unwrap();
        w.remove_body(bodies[1]).unwrap();
        for _ in 0..30 {
            w.step(1.0 / 60.0).unwrap();
        }
        w.remove_body(a).unwrap();
        let c = w.add_body(&ball(8.0)).unwrap();
        assert_eq!(c.index(), a.index());
        assert_ne!(c.generation(), a.generation());
        assert_eq!(w.body(a), Err(Error::StaleBody(a)));
        w.step(1.0 / 60.0).unwrap();
    }
    assert_eq!(original.snapshot(), restored.snapshot());
    // And again through a second restore, after all that.
    let again = World::restore(&restored.snapshot()).unwrap();
    assert_eq!(again.snapshot(), restored.snapshot());
}

#[test]
fn handles_of_another_world_are_refused() {
    let (mut w, bodies) = world();
    let (mut other, other_bodies) = world();
    assert_ne!(w.id(), other.id());
    let theirs = other_bodies[1];
    assert_eq!((theirs.index(), theirs.generation()), (bodies[1].index(), bodies[1].generation()));
    let before = w.snapshot();
    assert_eq!(w.body(theirs), Err(Error::ForeignBody(theirs)));
    assert!(!w.contains_body(theirs));
    assert_eq!(w.set_position(theirs, Vec3::ZERO), Err(Error::ForeignBody(theirs)));
    assert_eq!(w.remove_body(theirs), Err(Error::ForeignBody(theirs)));
    assert_eq!(w.add_joint(BallJointDesc::new(Some(bodies[1]), theirs, Vec3::ZERO, Vec3::ZERO)), Err(Error::ForeignBody(theirs)));
    let joint = other.joint_handles().next().unwrap();
    assert_eq!(w.joint_anchors(joint), Err(Error::ForeignJoint(joint)));
    assert_eq!(w.remove_joint(joint), Err(Error::ForeignJoint(joint)));
    assert!(!w.contains_joint(joint));
    assert_eq!(w.snapshot(), before, "refusals changed nothing");
    assert!(Error::ForeignBody(theirs).to_string().contains("another world"));
    // A clone is the same world: it takes the original's handles.
    let copy = w.clone();
    assert_eq!(copy.body(bodies[1]).unwrap(), w.body(bodies[1]).unwrap());
    other.step(1.0 / 60.0).unwrap();
}

/// The scene of `tests/fixtures/snapshot_v3.bin`, which tether's format 3
/// (before the game-facing API) wrote after 30 steps of it.
fn fixture_scene(config: WorldConfig) -> World {
    let mut w = World::new(config).unwrap();
    w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    for i in 0..4 {
        w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.5) }).position(Vec3::new(0.0, 0.5 + 1.01 * i as f32, 0.0)))
            .unwrap();
    }
    let a = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.3 }).position(Vec3::new(3.0, 3.0, 0.0)).restitution(0.5)).unwrap();
    w.add_joint(BallJointDesc::new(None, a, Vec3::new(3.0, 4.0, 0.0), Vec3::ZERO)).unwrap();
    w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.25 }).position(Vec3::new(-2.0, 2.0, 0.0)).linear_velocity(Vec3::new(1.0, 0.0, 0.0)))
        .unwrap();
    w
}

#[test]
fn version_3_snapshots_are_read_and_continue_as_that_tether_would() {
    let blob = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/snapshot_v3.bin")).unwrap();
    assert_eq!(u32_at(&blob, 8), 3);
    let mut old = World::restore(&blob).unwrap();
    assert!(!old.config().sleeping, "a world of format 3 never slept, and goes on so");
    assert_eq!((old.config().iterations, old.config().relax_iterations), (1, 3));
    // The same scene built now with the settings it was saved with (sleeping
    // off, and the solver passes of that time: 1 biased and 3 relax, since
    // changed to 2 and 2), stepped as far. Contacts have been reused longer
    // since (a hair's motion, see the narrow phase), so the bits differ, but
    // a field read wrong would be far off. A 4-box stack settling
    // onto the floor turns chaotically by a few 1e-4 rad: within 1 mm, 0.01
    // rad, 1 cm/s and 0.01 rad/s.
    let mut now = fixture_scene(*old.config());
    for _ in 0..30 {
        now.step(1.0 / 60.0).unwrap();
    }
    let states = |w: &World| w.body_handles().map(|h| w.body(h).unwrap()).collect::<Vec<_>>();
    for (o, n) in states(&old).iter().zip(&states(&now)) {
        assert_eq!((o.kind, o.mass), (n.kind, n.mass));
        assert!(o.position.distance(n.position) < 1e-3, "{o:?} against {n:?}");
        assert!(o.rotation.angle_between(n.rotation) < 1e-2, "{o:?} against {n:?}");
        assert!(o.linear_velocity.distance(n.linear_velocity) < 1e-2, "{o:?} against {n:?}");
        assert!(o.angular_velocity.distance(n.angular_velocity) < 1e-2, "{o:?} against {n:?}");
    }
    // Written as a current snapshot and read back, it goes on as itself,
    // bit for bit, contacts and all (the handles differ only in their
    // world's identity).
    let mut again = World::restore(&old.snapshot()).unwrap();
    for _ in 0..60 {
        old.step(1.0 / 60.0).unwrap();
        again.step(1.0 / 60.0).unwrap();
    }
    assert_eq!(states(&old), states(&again));
    let contacts = |w: &World| {
        w.contacts().iter().map(|c| (c.body_a.index(), c.body_b.index(), c.point, c.normal, c.depth, c.normal_impulse)).collect::<Vec<_>>()
    };
    assert_eq!(contacts(&old), contacts(&again));
    // Written back, it is a current snapshot.
    assert_eq!(u32_at(&old.snapshot(), 8), 6);
}

/// The world of [`world`] ends with what the direct joint solver keeps for
/// the next step: one node (the ball joint to the world, three locked rows
/// of 41 bytes after its joint index and group), then one body (its index,
/// inverse mass and inverse inertia). Each value no step could write is
/// refused by name.
#[test]
fn kept_factorisations_no_step_could_produce_are_refused() {
    let (w, _) = world();
    let good = w.snapshot();
    let bodies = good.len() - (4 + 44);
    let nodes = bodies - (4 + 5 + 3 * 41);
    assert_eq!((u32_at(&good, nodes), u32_at(&good, bodies)), (1, 1), "one kept node and body");
    let edit = |at: usize, bytes: &[u8]| {
        let mut blob = good.clone();
        blob[at..at + bytes.len()].copy_from_slice(bytes);
        reseal(&mut blob);
        refused(&blob)
    };
    let cases: [(usize, Vec<u8>, &str); 8] = [
        (nodes + 4, 7u32.to_le_bytes().to_vec(), "no such joint"),
        (nodes + 8, vec![2], "no such joint or group"),
        (nodes + 9, vec![4], "row kind 4"),
        (nodes + 10, f32::NAN.to_bits().to_le_bytes().to_vec(), "Jacobian entry"),
        (nodes + 10, f32::INFINITY.to_bits().to_le_bytes().to_vec(), "Jacobian entry"),
        (bodies + 4, 9u32.to_le_bytes().to_vec(), "not a dynamic body"),
        (bodies + 4, 0u32.to_le_bytes().to_vec(), "not a dynamic body"),
        (bodies + 8, 0f32.to_bits().to_le_bytes().to_vec(), "inverse mass"),
    ];
    for (at, bytes, why) in cases {
        let got = edit(at, &bytes);
        assert!(got.contains("kept factorisation") && got.contains(why), "{why}: {got}");
    }
    // The same node twice.
    let mut blob = good[..bodies].to_vec();
    blob.extend_from_slice(&good[nodes + 4..bodies]);
    blob.extend_from_slice(&good[bodies..]);
    put_u32(&mut blob, nodes, 2);
    let len = (blob.len() - HEADER) as u64;
    blob[12..20].copy_from_slice(&len.to_le_bytes());
    reseal(&mut blob);
    assert!(refused(&blob).contains("twice"));
}

/// A world whose first chain sleeps while its second swings solves only the
/// second's joints, so the factorisation it keeps names them as the step
/// did; restored, the world keeps it too and goes on bit for bit, through
/// the first chain waking when the second swings into it.
#[test]
fn kept_factorisations_of_a_partly_sleeping_world_restore_bit_for_bit() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let link = |w: &mut World, at: Vec3| w.add_body(&BodyDesc::dynamic(Shape::Capsule { half_height: 0.3, radius: 0.1 }).position(at)).unwrap();
    let mut chains = Vec::new();
    for x in [0.0, 0.9] {
        let mut up = None;
        let mut bodies = Vec::new();
        for k in 0..4 {
            let b = link(&mut w, Vec3::new(x, 3.6 - 0.8 * k as f32, 0.0));
            let anchor_a = if up.is_some() { Vec3::new(0.0, -0.4, 0.0) } else { Vec3::new(x, 4.0, 0.0) };
            w.add_joint(BallJointDesc::new(up, b, anchor_a, Vec3::new(0.0, 0.4, 0.0))).unwrap();
            up = Some(b);
            bodies.push(b);
        }
        chains.push(bodies);
    }
    w.sleep(chains[0][0]).unwrap();
    w.set_linear_velocity(chains[1][3], Vec3::new(1.5, 0.0, 1.0)).unwrap();
    for _ in 0..20 {
        w.step(1.0 / 60.0).unwrap();
    }
    assert!(w.is_sleeping(chains[0][0]).unwrap() && !w.is_sleeping(chains[1][0]).unwrap());
    let mut restored = World::restore(&w.snapshot()).unwrap();
    assert_eq!(restored.snapshot(), w.snapshot());
    for i in 0..240 {
        w.step(1.0 / 60.0).unwrap();
        restored.step(1.0 / 60.0).unwrap();
        assert_eq!(w.snapshot(), restored.snapshot(), "step {i}");
    }
}
