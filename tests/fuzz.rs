//! Property and fuzz tests: random worlds driven by random sequences of every
//! public call, with shrinking (proptest) and a checked-in corpus.
//!
//! Each case is a list of operations: add bodies of every shape (sizes 1e-3 to
//! 1e3 m, masses 1e-3 to 1e6 kg, poses and velocities up to `tether::limits`
//! and, now and then, beyond them), add joints of every kind between random
//! pairs, remove bodies and joints, set poses and velocities, step with a
//! random dt, snapshot and restore, and use stale and foreign handles. After
//! every operation the invariants are checked:
//!
//! - no call panics (a panic fails the case);
//! - no value read through the API is non-finite, and every body is within
//!   `tether::limits` (the quarantine's promise);
//! - a refused call leaves the snapshot bytes unchanged;
//! - every snapshot restores, and snapshot, restore and continue equals
//!   continue, bit for bit.
//!
//! `cargo test --test fuzz` runs a fixed seed of at least 100,000 operations
//! (and the regressions below, each a failure the fuzzer found). A longer run
//! with another seed is one command (see the README's Guarantees section):
//!
//! ```sh
//! TETHER_FUZZ_CASES=20000 TETHER_FUZZ_SEED=7 cargo test --release --test fuzz -- --nocapture
//! ```
//!
//! A failing case is shrunk to a short operation list and printed; its seed
//! is appended to `tests/fuzz.proptest-regressions`, which is replayed first
//! on every run (commit it), and the printed list becomes a regression test
//! here.

use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config, FileFailurePersistence, RngAlgorithm, TestRng, TestRunner};
use std::sync::atomic::{AtomicU64, Ordering};
use tether::{
    limits, BallJointDesc, BodyDesc, BodyHandle, BodyKind, DistanceJointDesc, Error, JointHandle, MassSpec, Quat,
    Shape, Vec3, World, WorldConfig,
};

/// One call into the world.
#[derive(Clone, Debug)]
enum Op {
    AddBody(Box<BodyDesc>),
    RemoveBody(Index),
    AddJoint { ball: bool, a: Option<Index>, b: Index, la: Vec3, lb: Vec3, length: Option<f32>, spring: Option<(f32, f32)>, drive: f32, collide: bool },
    RemoveJoint(Index),
    SetPosition(Index, Vec3),
    SetRotation(Index, Quat),
    SetVelocity(Index, Vec3),
    SetAngularVelocity(Index, Vec3),
    Step(f32),
    /// Snapshot, restore, step both `steps` times, compare bytes, go on with
    /// the restored world.
    SnapshotRestore { steps: u8, dt: f32 },
    /// Use a removed body's handle: refused as stale.
    UseStale(Index),
    /// Use a handle of another world: refused as foreign.
    UseForeign,
    SetConfig { substeps: u32, relax: u32, warm: bool, direct: bool, max_speed: f32 },
}

/// A log-uniform magnitude between 10^lo and 10^hi.
fn log_uniform(lo: f32, hi: f32) -> impl Strategy<Value = f32> {
    (lo..hi).prop_map(|e| 10f32.powf(e))
}

fn signed(s: impl Strategy<Value = f32>) -> impl Strategy<Value = f32> {
    (s, any::<bool>()).prop_map(|(x, neg)| if neg { -x } else { x })
}

/// Mostly values of a scene (so bodies touch), sometimes up to `max`, and
/// rarely beyond it or not finite (those calls must be refused).
fn value(scene: f32, max: f32) -> impl Strategy<Value = f32> {
    prop_oneof![
        12 => -scene..scene,
        3 => signed(log_uniform(-3.0, max.log10())),
        1 => prop_oneof![Just(f32::NAN), Just(f32::INFINITY), signed(log_uniform(max.log10(), 30.0))],
    ]
}

fn vec3(scene: f32, max: f32) -> impl Strategy<Value = Vec3> {
    (value(scene, max), value(scene, max), value(scene, max)).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn position() -> impl Strategy<Value = Vec3> {
    vec3(15.0, limits::MAX_COORDINATE)
}

fn velocity() -> impl Strategy<Value = Vec3> {
    prop_oneof![4 => Just(Vec3::ZERO), 6 => vec3(10.0, limits::MAX_SPEED)]
}

fn rotation() -> impl Strategy<Value = Quat> {
    prop_oneof![
        3 => Just(Quat::IDENTITY),
        6 => (-1f32..1.0, -1f32..1.0, -1f32..1.0, -1f32..1.0).prop_map(|(x, y, z, w)| Quat::from_xyzw(x, y, z, w)),
        1 => Just(Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)),
    ]
}

fn size() -> impl Strategy<Value = f32> {
    prop_oneof![8 => log_uniform(-1.0, 0.5), 4 => log_uniform(-3.0, 3.0), 1 => Just(0.0), 1 => Just(1e9)]
}

fn shape() -> impl Strategy<Value = Shape> {
    prop_oneof![
        3 => size().prop_map(|radius| Shape::Sphere { radius }),
        3 => (size(), size(), size()).prop_map(|(x, y, z)| Shape::Cuboid { half_extents: Vec3::new(x, y, z) }),
        2 => (size(), size()).prop_map(|(radius, half_height)| Shape::Capsule { radius, half_height }),
        1 => vec3(1.0, 1.0).prop_map(|normal| Shape::Plane { normal }),
        2 => (size(), prop::collection::vec((-1f32..1.0, -1f32..1.0, -1f32..1.0), 3..10)).prop_map(|(s, pts)| {
            Shape::ConvexHull { points: pts.into_iter().map(|(x, y, z)| Vec3::new(x, y, z) * s).collect() }
        }),
    ]
}

fn body_desc() -> impl Strategy<Value = BodyDesc> {
    let kind = prop_oneof![8 => Just(BodyKind::Dynamic), 2 => Just(BodyKind::Fixed), 1 => Just(BodyKind::Kinematic)];
    let mass = prop_oneof![
        4 => log_uniform(-3.0, 6.0).prop_map(MassSpec::Mass),
        2 => log_uniform(0.0, 4.0).prop_map(MassSpec::Density),
        1 => Just(MassSpec::Mass(-1.0)),
    ];
    (kind, shape(), position(), rotation(), velocity(), velocity(), mass, 0f32..1.5, prop_oneof![0f32..1.0, Just(2.0)])
        .prop_map(|(kind, shape, p, q, v, w, mass, friction, restitution)| {
            // Planes are fixed (a moving plane is refused; a few stay so).
            let kind = if shape.is_plane() && p.x > -12.0 { BodyKind::Fixed } else { kind };
            let mut d = match kind {
                BodyKind::Dynamic => BodyDesc::dynamic(shape),
                BodyKind::Fixed => BodyDesc::fixed(shape),
                BodyKind::Kinematic => BodyDesc::kinematic(shape),
            };
            d = d.position(p).rotation(q).friction(friction).restitution(restitution);
            d.mass = mass;
            if kind != BodyKind::Fixed || p.y > 10.0 {
                d = d.linear_velocity(v).angular_velocity(w);
            }
            d
        })
}

fn dt() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => Just(1.0 / 60.0),
        4 => log_uniform(-4.0, 1.0),
        1 => prop_oneof![Just(0.0), Just(-0.01), Just(11.0), Just(f32::NAN)],
    ]
}

fn op() -> impl Strategy<Value = Op> {
    let joint = (
        any::<bool>(),
        prop::option::weighted(0.8, any::<Index>()),
        any::<Index>(),
        prop_oneof![3 => Just(Vec3::ZERO), 2 => vec3(2.0, limits::MAX_COORDINATE)],
        prop_oneof![3 => Just(Vec3::ZERO), 2 => vec3(2.0, limits::MAX_COORDINATE)],
        prop::option::weighted(0.4, value(5.0, limits::MAX_COORDINATE)),
        prop::option::weighted(0.3, (log_uniform(-1.0, 3.0), 0f32..2.0)),
        prop_oneof![4 => Just(0.0), 1 => value(2.0, limits::MAX_SPEED)],
        any::<bool>(),
    )
        .prop_map(|(ball, a, b, la, lb, length, spring, drive, collide)| Op::AddJoint {
            ball,
            a,
            b,
            la,
            lb,
            length,
            spring,
            drive,
            collide,
        });
    prop_oneof![
        10 => body_desc().prop_map(|d| Op::AddBody(Box::new(d))),
        4 => any::<Index>().prop_map(Op::RemoveBody),
        5 => joint,
        2 => any::<Index>().prop_map(Op::RemoveJoint),
        2 => (any::<Index>(), position()).prop_map(|(i, p)| Op::SetPosition(i, p)),
        1 => (any::<Index>(), rotation()).prop_map(|(i, q)| Op::SetRotation(i, q)),
        2 => (any::<Index>(), velocity()).prop_map(|(i, v)| Op::SetVelocity(i, v)),
        1 => (any::<Index>(), velocity()).prop_map(|(i, v)| Op::SetAngularVelocity(i, v)),
        14 => dt().prop_map(Op::Step),
        1 => (1u8..4, dt()).prop_map(|(steps, dt)| Op::SnapshotRestore { steps, dt }),
        1 => any::<Index>().prop_map(Op::UseStale),
        1 => Just(Op::UseForeign),
        1 => (1u32..6, 0u32..4, any::<bool>(), any::<bool>(), log_uniform(0.0, 5.0))
            .prop_map(|(substeps, relax, warm, direct, max_speed)| Op::SetConfig { substeps, relax, warm, direct, max_speed }),
    ]
}

/// Operations run by this process (all cases), to check the run's size.
static OPS: AtomicU64 = AtomicU64::new(0);

/// The state of one case.
struct Harness {
    world: World,
    /// Another world, whose handles must be refused by this one.
    other: World,
    other_body: BodyHandle,
    bodies: Vec<BodyHandle>,
    joints: Vec<JointHandle>,
    removed: Vec<BodyHandle>,
}

fn pick<T: Copy>(list: &[T], i: &Index) -> Option<T> {
    (!list.is_empty()).then(|| list[i.index(list.len())])
}

impl Harness {
    fn new() -> Harness {
        let mut other = World::new(WorldConfig::default()).unwrap();
        let other_body = other.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 1.0 })).unwrap();
        Harness {
            world: World::new(WorldConfig::default()).unwrap(),
            other,
            other_body,
            bodies: Vec::new(),
            joints: Vec::new(),
            removed: Vec::new(),
        }
    }

    /// Runs one operation and checks every invariant after it.
    fn run(&mut self, op: &Op) {
        OPS.fetch_add(1, Ordering::Relaxed);
        let before = self.world.snapshot();
        let result = self.apply(op);
        if let Err(e) = &result {
            assert_eq!(self.world.snapshot(), before, "{op:?} was refused ({e}) but changed the world");
        }
        self.bodies = self.world.body_handles().collect();
        self.joints = self.world.joint_handles().collect();
        self.check();
    }

    fn apply(&mut self, op: &Op) -> Result<(), Error> {
        let w = &mut self.world;
        let body = |i: &Index| pick(&self.bodies, i);
        match op {
            Op::AddBody(desc) => {
                // Keep cases cheap: a world of at most 48 bodies.
                if self.bodies.len() < 48 {
                    w.add_body(desc)?;
                }
            }
            Op::RemoveBody(i) => {
                if let Some(h) = body(i) {
                    w.remove_body(h)?;
                    assert!(!w.contains_body(h));
                    assert_eq!(w.remove_body(h), Err(Error::StaleBody(h)));
                    self.removed.push(h);
                }
            }
            Op::AddJoint { ball, a, b, la, lb, length, spring, drive, collide } => {
                let (Some(hb), ha) = (body(b), a.as_ref().and_then(body)) else { return Ok(()) };
                let j = if *ball {
                    let mut d = BallJointDesc::new(ha, hb, *la, *lb);
                    d.collide_connected = *collide;
                    w.add_joint(d)?
                } else {
                    let mut d = DistanceJointDesc::new(ha, hb, *la, *lb);
                    d.length = *length;
                    if let Some((hz, zeta)) = spring {
                        d = d.spring(*hz, *zeta);
                    }
                    d.drive_rate = *drive;
                    d.collide_connected = *collide;
                    w.add_joint(d)?
                };
                assert_eq!(w.joint_bodies(j)?, (ha, hb));
                assert!(w.body_joints(hb)?.any(|x| x == j));
            }
            Op::RemoveJoint(i) => {
                if let Some(j) = pick(&self.joints, i) {
                    w.remove_joint(j)?;
                    assert_eq!(w.remove_joint(j), Err(Error::StaleJoint(j)));
                }
            }
            Op::SetPosition(i, p) => {
                if let Some(h) = body(i) {
                    w.set_position(h, *p)?;
                }
            }
            Op::SetRotation(i, q) => {
                if let Some(h) = body(i) {
                    w.set_rotation(h, *q)?;
                }
            }
            Op::SetVelocity(i, v) => {
                if let Some(h) = body(i) {
                    w.set_linear_velocity(h, *v)?;
                }
            }
            Op::SetAngularVelocity(i, v) => {
                if let Some(h) = body(i) {
                    w.set_angular_velocity(h, *v)?;
                }
            }
            Op::Step(dt) => {
                w.step(*dt)?;
                let blob = w.snapshot();
                let restored = World::restore(&blob).unwrap_or_else(|e| panic!("a stepped world's snapshot is refused: {e}"));
                assert_eq!(restored.snapshot(), blob, "restore changed the state");
                assert_eq!(w.stats().quarantined, w.quarantined().iter().map(|q| q.bodies.len()).sum::<usize>());
            }
            Op::SnapshotRestore { steps, dt } => {
                let mut restored = World::restore(&w.snapshot()).expect("a world's own snapshot restores");
                for _ in 0..*steps {
                    let a = w.step(*dt);
                    let b = restored.step(*dt);
                    assert_eq!(a, b);
                    a?;
                }
                assert!(w.snapshot() == restored.snapshot(), "snapshot, restore and continue differs from continue");
                *w = restored;
            }
            Op::UseStale(i) => {
                if let Some(h) = pick(&self.removed, i) {
                    assert!(!w.contains_body(h));
                    assert_eq!(w.body(h), Err(Error::StaleBody(h)));
                    return w.set_position(h, Vec3::ZERO);
                }
            }
            Op::UseForeign => {
                let h = self.other_body;
                assert_eq!(w.body(h), Err(Error::ForeignBody(h)));
                assert!(!w.contains_body(h));
                if let Some(mine) = self.bodies.first() {
                    assert_eq!(self.other.body(*mine), Err(Error::ForeignBody(*mine)));
                    return w.add_joint(BallJointDesc::new(Some(h), *mine, Vec3::ZERO, Vec3::ZERO)).map(|_| ());
                }
                return w.remove_body(h);
            }
            Op::SetConfig { substeps, relax, warm, direct, max_speed } => {
                let config = WorldConfig {
                    substeps: *substeps,
                    relax_iterations: *relax,
                    warm_starting: *warm,
                    direct_joints: *direct,
                    max_linear_speed: *max_speed,
                    ..*w.config()
                };
                w.set_config(config)?;
            }
        }
        Ok(())
    }

    /// Everything readable through the API is finite, and every body is
    /// within the limits.
    fn check(&self) {
        let w = &self.world;
        assert_eq!(w.body_count(), self.bodies.len());
        for &h in &self.bodies {
            let s = w.body(h).expect("listed bodies exist");
            let finite = s.position.is_finite()
                && s.rotation.is_finite()
                && s.linear_velocity.is_finite()
                && s.angular_velocity.is_finite();
            assert!(finite, "body {h:?} is not finite: {s:?}");
            assert!(s.position.abs().max_element() <= limits::MAX_COORDINATE, "body {h:?} beyond the limits: {s:?}");
            assert!(s.linear_velocity.length() <= limits::MAX_SPEED, "body {h:?} too fast: {s:?}");
            assert!(s.angular_velocity.length() <= limits::MAX_SPEED, "body {h:?} spins too fast: {s:?}");
            assert!((s.rotation.length() - 1.0).abs() < 1e-3, "body {h:?} rotation not unit: {s:?}");
        }
        for &j in &self.joints {
            let (a, b) = w.joint_anchors(j).expect("listed joints exist");
            assert!(a.is_finite() && b.is_finite(), "joint {j:?} anchors not finite");
            assert!(w.joint_violation(j).unwrap().is_finite());
        }
        for c in w.contacts() {
            let finite = c.point.is_finite() && c.normal.is_finite() && c.depth.is_finite() && c.normal_impulse.is_finite();
            assert!(finite, "contact not finite: {c:?}");
            assert!(w.contains_body(c.body_a) && w.contains_body(c.body_b), "contact of a removed body: {c:?}");
        }
    }
}

/// Runs a list of operations on a fresh world.
fn run_ops(ops: &[Op]) {
    let mut h = Harness::new();
    for op in ops {
        h.run(op);
    }
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// The seeded run: `TETHER_FUZZ_CASES` cases (default 500) of 1 to 499
/// operations each, from seed `TETHER_FUZZ_SEED` (default 0).
#[test]
fn random_call_sequences_keep_every_invariant() {
    let cases = env_u64("TETHER_FUZZ_CASES", 500) as u32;
    let seed = env_u64("TETHER_FUZZ_SEED", 0);
    let mut seed_bytes = [0u8; 32];
    seed_bytes[..8].copy_from_slice(&seed.to_le_bytes());
    let config = Config {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct("tests/fuzz.proptest-regressions"))),
        max_shrink_iters: 4096,
        ..Config::default()
    };
    let mut runner = TestRunner::new_with_rng(config, TestRng::from_seed(RngAlgorithm::ChaCha, &seed_bytes));
    let start = OPS.load(Ordering::Relaxed);
    let t0 = std::time::Instant::now();
    let result = runner.run(&prop::collection::vec(op(), 1..500), |ops| {
        run_ops(&ops);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let ran = OPS.load(Ordering::Relaxed) - start;
    println!("fuzz: seed {seed}, {cases} cases, {ran} operations in {:.1} s", t0.elapsed().as_secs_f64());
    if cases >= 500 {
        assert!(ran >= 100_000, "the seeded run should have at least 100,000 operations, ran {ran}");
    }
}
