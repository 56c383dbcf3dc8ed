//! Property and fuzz tests: random worlds driven by random sequences of every
//! public call, with shrinking (proptest) and a checked-in corpus.
//!
//! Each case is a list of operations: add bodies of every shape (spheres,
//! boxes, capsules, planes, convex hulls, triangle meshes and heightfields;
//! sizes 1e-3 to 1e3 m, masses 1e-3 to 1e6 kg, poses and velocities up to
//! `tether::limits` and, now and then, beyond them; some sensors, some with
//! collision filters), add joints of every kind between random pairs, remove
//! bodies and joints, set poses and velocities, apply forces, torques and
//! impulses, give kinematic targets, change filters and sensors, wake and
//! sleep bodies, query (rays, sphere casts, points, boxes), step with a
//! random dt, snapshot and restore, and use stale and foreign handles. After
//! every operation the invariants are checked:
//!
//! - no call panics (a panic fails the case);
//! - no value read through the API is non-finite, and every body is within
//!   `tether::limits` (the quarantine's promise);
//! - a refused call leaves the snapshot bytes unchanged;
//! - every snapshot restores, and snapshot, restore and continue equals
//!   continue, bit for bit (events included);
//! - sleeping bodies are dynamic and at rest, no contact involves a sensor or
//!   a pair whose filters refuse it, and each pair's events alternate, begin
//!   first;
//! - query results name live bodies, within the distance asked, with unit
//!   normals.
//!
//! `cargo test --release --test fuzz` (run by `.ci/run`) runs a fixed seed of
//! at least 100,000 operations, and the regressions below, each a failure
//! the fuzzer found; a debug `cargo test` runs a sixth of it. A longer run
//! with another seed is one command (see the README's Guarantees section):
//!
//! ```sh
//! TETHER_FUZZ_CASES=20000 TETHER_FUZZ_SEED=7 TETHER_FUZZ_MAX_BODIES=64 cargo test --release --test fuzz -- --nocapture
//! ```
//!
//! A failing case is shrunk to a short operation list and printed; its seed
//! is appended to `tests/fuzz.proptest-regressions`, which is replayed first
//! on every run (commit it), and the printed list becomes a regression test
//! here.

use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence, RngAlgorithm, TestRng, TestRunner};
use std::sync::atomic::{AtomicU64, Ordering};
use std::collections::HashMap;
use tether::{
    limits, BallJointDesc, BodyDesc, BodyHandle, BodyKind, CollisionFilter, ContactEventKind, DistanceJointDesc, Error,
    FixedJointDesc, HingeJointDesc, JointDesc, JointHandle, MassSpec, Motor, QueryFilter, Quat, Shape, SliderJointDesc,
    Vec3, World, WorldConfig,
};

/// Picks one of a list: `Pick(k)` is the element at `k/65536` of the way
/// along (shrinks toward the first).
#[derive(Copy, Clone, Debug)]
struct Pick(u16);

impl Pick {
    fn index(self, len: usize) -> usize {
        (self.0 as usize * len) >> 16
    }
}

impl Arbitrary for Pick {
    type Parameters = ();
    type Strategy = proptest::strategy::Map<proptest::num::u16::Any, fn(u16) -> Pick>;
    fn arbitrary_with(_: ()) -> Self::Strategy {
        any::<u16>().prop_map(Pick)
    }
}

/// The parameters of [`Op::AddRowJoint`].
#[derive(Clone, Debug)]
struct RowJoint {
    kind: u8,
    a: Option<Pick>,
    b: Pick,
    la: Vec3,
    lb: Vec3,
    axis_a: Vec3,
    axis_b: Vec3,
    limits: Option<(f32, f32)>,
    /// target position, target velocity, stiffness, damping, max force
    motor: Option<(f32, f32, f32, f32, f32)>,
    collide: bool,
}

/// One call into the world.
#[derive(Clone, Debug)]
enum Op {
    AddBody(Box<BodyDesc>),
    RemoveBody(Pick),
    AddJoint { ball: bool, a: Option<Pick>, b: Pick, la: Vec3, lb: Vec3, length: Option<f32>, spring: Option<(f32, f32)>, drive: f32, collide: bool },
    /// A hinge (0), slider (1), weld (2) or limited ball joint (3), with
    /// random axes, limits and motor (any of them possibly invalid).
    AddRowJoint(Box<RowJoint>),
    RemoveJoint(Pick),
    SetPosition(Pick, Vec3),
    SetRotation(Pick, Quat),
    SetVelocity(Pick, Vec3),
    SetAngularVelocity(Pick, Vec3),
    Step(f32),
    /// Snapshot, restore, step both `steps` times, compare bytes, go on with
    /// the restored world.
    SnapshotRestore { steps: u8, dt: f32 },
    /// Use a removed body's handle: refused as stale.
    UseStale(Pick),
    /// Use a handle of another world: refused as foreign.
    UseForeign,
    SetConfig { substeps: u32, relax: u32, warm: bool, direct: bool, max_speed: f32, sleeping: bool },
    /// A force (with `torque` false) or torque, at a point or not.
    Push { body: Pick, v: Vec3, point: Option<Vec3>, torque: bool, impulse: bool },
    SetNextPose(Pick, Vec3, Option<Quat>),
    SetFilter(Pick, u32, u32),
    SetSensor(Pick, bool),
    Wake(Pick),
    Sleep(Pick),
    /// 0: ray, 1: sphere cast, 2: point, 3: box; `exclude` one body.
    Query { kind: u8, origin: Vec3, direction: Vec3, size: f32, max: f32, mask: u32, exclude: Option<Pick> },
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
        40 => -scene..scene,
        10 => signed(log_uniform(-3.0, max.log10())),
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
    prop_oneof![16 => log_uniform(-1.0, 0.5), 8 => log_uniform(-3.0, 3.0), 1 => Just(0.0), 1 => Just(1e9)]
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
        2 => mesh(),
        1 => heightfield(),
    ]
}

/// A small random triangle mesh: a few vertices (now and then one not
/// finite or out of range) and triangles between them, mostly of three
/// distinct vertices; one case in ten keeps its bad triangles (an index out
/// of range, a repeated one), which must be refused.
fn mesh() -> impl Strategy<Value = Shape> {
    let vertex = (value(1.0, 1e6), value(1.0, 1e6), value(1.0, 1e6));
    (size(), prop::collection::vec(vertex, 3..12), prop::collection::vec((0u32..13, 0u32..13, 0u32..13), 0..10), any::<bool>(), 0u8..10)
        .prop_map(|(s, pts, tris, two_sided, bad)| {
            let n = pts.len() as u32;
            let keep_bad = bad == 0;
            let triangles = tris
                .into_iter()
                .map(|(a, b, c)| if keep_bad { [a, b, c] } else { [a % n, b % n, c % n] })
                .filter(|t| keep_bad || (t[0] != t[1] && t[1] != t[2] && t[0] != t[2]))
                .collect();
            Shape::TriMesh { vertices: pts.into_iter().map(|(x, y, z)| Vec3::new(x, y, z) * s).collect(), triangles, two_sided }
        })
}

/// A small random heightfield: 1 to 6 rows and columns (1 is refused), its
/// heights mostly within a metre or two, the scale of every size.
fn heightfield() -> impl Strategy<Value = Shape> {
    (1usize..7, 1usize..7, size(), size(), size())
        .prop_flat_map(|(rows, cols, sx, sy, sz)| {
            let n = rows * cols;
            (Just((rows, cols, Vec3::new(sx, sy, sz))), prop::collection::vec(value(1.0, 1e6), n.saturating_sub(1)..=n))
        })
        .prop_map(|((rows, cols, scale), heights)| Shape::HeightField { heights, rows, cols, scale })
}

fn body_desc() -> impl Strategy<Value = BodyDesc> {
    let kind = prop_oneof![8 => Just(BodyKind::Dynamic), 2 => Just(BodyKind::Fixed), 1 => Just(BodyKind::Kinematic)];
    let mass = prop_oneof![
        12 => log_uniform(-3.0, 6.0).prop_map(MassSpec::Mass),
        6 => log_uniform(0.0, 4.0).prop_map(MassSpec::Density),
        1 => Just(MassSpec::Mass(-1.0)),
        1 => Just(MassSpec::Density(0.0)),
    ];
    let extras = (prop::bool::weighted(0.1), prop_oneof![8 => Just(CollisionFilter::ALL), 1 => (0u32..8, 0u32..8).prop_map(|(g, m)| CollisionFilter::new(1 << g, !(1 << m)))]);
    (kind, shape(), position(), rotation(), velocity(), velocity(), mass, 0f32..1.5, prop_oneof![20 => 0f32..1.0, 1 => Just(2.0)], extras)
        .prop_map(|(kind, shape, p, q, v, w, mass, friction, restitution, (sensor, filter))| {
            // Planes are fixed, meshes and heightfields fixed or kinematic
            // (a moving plane or a dynamic mesh is refused; a few stay so).
            let kind = if shape.is_plane() && p.x > -12.0 { BodyKind::Fixed } else { kind };
            let kind = if !shape.has_volume() && kind == BodyKind::Dynamic && p.x > -12.0 { BodyKind::Fixed } else { kind };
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
            d.sensor(sensor).filter(filter.groups, filter.mask)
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
        prop::option::weighted(0.8, any::<Pick>()),
        any::<Pick>(),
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
    let axis = || prop_oneof![8 => vec3(1.0, 2.0), 1 => Just(Vec3::ZERO), 1 => Just(Vec3::splat(f32::NAN))];
    let row_joint = (
        (0u8..4, prop::option::weighted(0.8, any::<Pick>()), any::<Pick>()),
        (prop_oneof![3 => Just(Vec3::ZERO), 2 => vec3(2.0, limits::MAX_COORDINATE)], prop_oneof![3 => Just(Vec3::ZERO), 2 => vec3(2.0, 10.0)]),
        (axis(), axis()),
        prop::option::weighted(0.5, (value(1.0, 4.0), value(1.0, 4.0))),
        prop::option::weighted(
            0.5,
            (value(2.0, 10.0), value(20.0, limits::MAX_SPEED), prop_oneof![Just(0.0), Just(f32::INFINITY), log_uniform(-2.0, 6.0)], prop_oneof![Just(0.0), Just(f32::INFINITY), log_uniform(-2.0, 4.0)], prop_oneof![Just(f32::INFINITY), log_uniform(-1.0, 6.0), Just(-1.0)]),
        ),
        any::<bool>(),
    )
        .prop_map(|((kind, a, b), (la, lb), (axis_a, axis_b), limits, motor, collide)| {
            Op::AddRowJoint(Box::new(RowJoint { kind, a, b, la, lb, axis_a, axis_b, limits, motor, collide }))
        });
    prop_oneof![
        14 => body_desc().prop_map(|d| Op::AddBody(Box::new(d))),
        3 => row_joint,
        3 => any::<Pick>().prop_map(Op::RemoveBody),
        5 => joint,
        2 => any::<Pick>().prop_map(Op::RemoveJoint),
        2 => (any::<Pick>(), position()).prop_map(|(i, p)| Op::SetPosition(i, p)),
        1 => (any::<Pick>(), rotation()).prop_map(|(i, q)| Op::SetRotation(i, q)),
        2 => (any::<Pick>(), velocity()).prop_map(|(i, v)| Op::SetVelocity(i, v)),
        1 => (any::<Pick>(), velocity()).prop_map(|(i, v)| Op::SetAngularVelocity(i, v)),
        14 => dt().prop_map(Op::Step),
        1 => (1u8..4, dt()).prop_map(|(steps, dt)| Op::SnapshotRestore { steps, dt }),
        1 => any::<Pick>().prop_map(Op::UseStale),
        1 => Just(Op::UseForeign),
        1 => (1u32..6, 0u32..4, any::<bool>(), any::<bool>(), log_uniform(0.0, 5.0), prop::bool::weighted(0.8))
            .prop_map(|(substeps, relax, warm, direct, max_speed, sleeping)| Op::SetConfig { substeps, relax, warm, direct, max_speed, sleeping }),
        3 => (any::<Pick>(), vec3(20.0, limits::MAX_FORCE), prop::option::weighted(0.4, position()), any::<bool>(), any::<bool>())
            .prop_map(|(body, v, point, torque, impulse)| Op::Push { body, v, point, torque, impulse }),
        1 => (any::<Pick>(), position(), prop::option::weighted(0.5, rotation())).prop_map(|(i, p, q)| Op::SetNextPose(i, p, q)),
        1 => (any::<Pick>(), prop_oneof![Just(u32::MAX), 0u32..4], prop_oneof![Just(u32::MAX), 0u32..4]).prop_map(|(i, g, m)| Op::SetFilter(i, g, m)),
        1 => (any::<Pick>(), prop::bool::weighted(0.3)).prop_map(|(i, s)| Op::SetSensor(i, s)),
        1 => any::<Pick>().prop_map(Op::Wake),
        1 => any::<Pick>().prop_map(Op::Sleep),
        3 => (0u8..4, position(), vec3(1.0, 1e3), prop_oneof![size(), Just(-1.0)], prop_oneof![Just(f32::INFINITY), value(20.0, 1e6)], prop_oneof![3 => Just(u32::MAX), 1 => any::<u32>()], prop::option::weighted(0.2, any::<Pick>()))
            .prop_map(|(kind, origin, direction, size, max, mask, exclude)| Op::Query { kind, origin, direction, size, max, mask, exclude }),
    ]
}

/// Operations run by this process (all cases), to check the run's size.
static OPS: AtomicU64 = AtomicU64::new(0);
/// Of those: refused, steps taken, bodies quarantined, most bodies and
/// joints at once.
static REFUSED: AtomicU64 = AtomicU64::new(0);
static STEPS: AtomicU64 = AtomicU64::new(0);
static QUARANTINED: AtomicU64 = AtomicU64::new(0);
static MOST_BODIES: AtomicU64 = AtomicU64::new(0);
static MOST_JOINTS: AtomicU64 = AtomicU64::new(0);
/// Triangle meshes and heightfields added (not refused).
static STATIC_GEOMETRY: AtomicU64 = AtomicU64::new(0);

/// The state of one case.
struct Harness {
    world: World,
    /// Another world, whose handles must be refused by this one.
    other: World,
    other_body: BodyHandle,
    bodies: Vec<BodyHandle>,
    joints: Vec<JointHandle>,
    removed: Vec<BodyHandle>,
    /// Per body pair (in handle order): whether its last event was a begin.
    touching: HashMap<(BodyHandle, BodyHandle), bool>,
}

fn pick<T: Copy>(list: &[T], i: &Pick) -> Option<T> {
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
            touching: HashMap::new(),
        }
    }

    /// Each pair's events alternate, begin first.
    fn follow_events(&mut self) {
        for e in self.world.events() {
            let key = if e.body_a < e.body_b { (e.body_a, e.body_b) } else { (e.body_b, e.body_a) };
            let begin = e.kind == ContactEventKind::Begin;
            let was = self.touching.insert(key, begin).unwrap_or(false);
            assert_ne!(was, begin, "{e:?} repeats its pair's last event");
            assert!(e.impulse.is_finite() && e.impulse >= 0.0, "{e:?}");
        }
    }

    /// Runs one operation and checks every invariant after it.
    fn run(&mut self, op: &Op) {
        OPS.fetch_add(1, Ordering::Relaxed);
        let before = self.world.snapshot();
        let result = self.apply(op);
        if matches!(op, Op::Step(_)) && result.is_ok() {
            STEPS.fetch_add(1, Ordering::Relaxed);
            QUARANTINED.fetch_add(self.world.stats().quarantined as u64, Ordering::Relaxed);
            if let Ok(strict) = std::env::var("TETHER_FUZZ_STRICT") {
                // Shrinks to the smallest scene the solver blows up on, for
                // its own regression tests: TETHER_FUZZ_STRICT=NonFinite (or
                // SpeedOutOfRange, ...; `any` for every quarantine).
                for q in self.world.quarantined() {
                    assert!(strict != "any" && format!("{:?}", q.reason) != strict, "quarantined: {q:?}");
                }
            }
            if std::env::var("TETHER_FUZZ_VERBOSE").is_ok() {
                for q in self.world.quarantined() {
                    let s = self.world.body(q.cause).unwrap();
                    eprintln!("quarantine: {:?} of {} bodies, cause at {} moving {}", q.reason, q.bodies.len(), s.position, s.linear_velocity);
                }
            }
        }
        if let Err(e) = &result {
            REFUSED.fetch_add(1, Ordering::Relaxed);
            assert_eq!(self.world.snapshot(), before, "{op:?} was refused ({e}) but changed the world");
        }
        self.bodies = self.world.body_handles().collect();
        self.joints = self.world.joint_handles().collect();
        MOST_BODIES.fetch_max(self.bodies.len() as u64, Ordering::Relaxed);
        MOST_JOINTS.fetch_max(self.joints.len() as u64, Ordering::Relaxed);
        self.check(matches!(op, Op::Step(_) | Op::SnapshotRestore { .. }) && result.is_ok());
    }

    fn apply(&mut self, op: &Op) -> Result<(), Error> {
        let w = &mut self.world;
        let body = |i: &Pick| pick(&self.bodies, i);
        match op {
            Op::AddBody(desc) => {
                // Keep cases cheap: at most TETHER_FUZZ_MAX_BODIES (default 24).
                if self.bodies.len() < max_bodies() {
                    w.add_body(desc)?;
                    if !desc.shape.has_volume() && !desc.shape.is_plane() {
                        STATIC_GEOMETRY.fetch_add(1, Ordering::Relaxed);
                    }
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
            Op::AddRowJoint(r) => {
                let (Some(hb), ha) = (body(&r.b), r.a.as_ref().and_then(body)) else { return Ok(()) };
                let motor = r.motor.map(|(x, v, k, c, max)| Motor { target_position: x, target_velocity: v, stiffness: k, damping: c, max_force: max });
                let desc: JointDesc = match r.kind {
                    0 => HingeJointDesc { limits: r.limits, motor, collide_connected: r.collide, ..HingeJointDesc::new(ha, hb, r.la, r.lb, r.axis_a, r.axis_b) }.into(),
                    1 => SliderJointDesc { limits: r.limits, motor, collide_connected: r.collide, ..SliderJointDesc::new(ha, hb, r.la, r.lb, r.axis_a) }.into(),
                    2 => FixedJointDesc { collide_connected: r.collide, ..FixedJointDesc::new(ha, hb, r.la, r.lb) }.into(),
                    _ => BallJointDesc {
                        swing_limit: r.limits.map(|(lo, _)| lo.abs()),
                        twist_limits: r.limits,
                        local_axis_b: Some(r.axis_b).filter(|a| a.x > 0.0),
                        collide_connected: r.collide,
                        ..BallJointDesc::new(ha, hb, r.la, r.lb)
                    }
                    .into(),
                };
                let j = w.add_joint(desc)?;
                assert_eq!(w.joint_bodies(j)?, (ha, hb));
                let (lin, ang) = (w.joint_violation(j)?, w.joint_angular_violation(j)?);
                assert!(lin.is_finite() && ang.is_finite());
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
                self.follow_events();
                let w = &mut self.world;
                let blob = w.snapshot();
                let restored = World::restore(&blob).unwrap_or_else(|e| panic!("a stepped world's snapshot is refused: {e}"));
                assert_eq!(restored.snapshot(), blob, "restore changed the state");
                assert_eq!(w.stats().quarantined, w.quarantined().iter().map(|q| q.bodies.len()).sum::<usize>());
            }
            Op::SnapshotRestore { steps, dt } => {
                let mut restored = World::restore(&w.snapshot()).expect("a world's own snapshot restores");
                for _ in 0..*steps {
                    let a = self.world.step(*dt);
                    let b = restored.step(*dt);
                    assert_eq!(a, b);
                    a?;
                    assert_eq!(self.world.events(), restored.events(), "a restored world reports other events");
                    self.follow_events();
                }
                assert!(self.world.snapshot() == restored.snapshot(), "snapshot, restore and continue differs from continue");
                self.world = restored;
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
            Op::SetConfig { substeps, relax, warm, direct, max_speed, sleeping } => {
                let config = WorldConfig {
                    substeps: *substeps,
                    relax_iterations: *relax,
                    warm_starting: *warm,
                    direct_joints: *direct,
                    max_linear_speed: *max_speed,
                    sleeping: *sleeping,
                    ..*w.config()
                };
                w.set_config(config)?;
            }
            Op::Push { body: i, v, point, torque, impulse } => {
                if let Some(h) = body(i) {
                    match (torque, impulse) {
                        (false, false) => w.apply_force(h, *v, *point)?,
                        (true, false) => w.apply_torque(h, *v)?,
                        (false, true) => w.apply_impulse(h, *v, *point)?,
                        (true, true) => w.apply_angular_impulse(h, *v)?,
                    }
                }
            }
            Op::SetNextPose(i, p, q) => {
                if let Some(h) = body(i) {
                    w.set_next_pose(h, *p, *q)?;
                    assert!(w.next_pose(h)?.is_some());
                }
            }
            Op::SetFilter(i, g, m) => {
                if let Some(h) = body(i) {
                    let f = CollisionFilter::new(*g, *m);
                    w.set_collision_filter(h, f)?;
                    assert_eq!(w.collision_filter(h)?, f);
                }
            }
            Op::SetSensor(i, on) => {
                if let Some(h) = body(i) {
                    w.set_sensor(h, *on)?;
                }
            }
            Op::Wake(i) => {
                if let Some(h) = body(i) {
                    w.wake(h)?;
                    assert!(!w.is_sleeping(h)?);
                }
            }
            Op::Sleep(i) => {
                if let Some(h) = body(i) {
                    w.sleep(h)?;
                    assert!(w.is_sleeping(h)?);
                }
            }
            Op::Query { kind, origin, direction, size, max, mask, exclude } => {
                let ex: Vec<BodyHandle> = exclude.as_ref().and_then(body).into_iter().collect();
                let filter = QueryFilter::new().mask(*mask).exclude(&ex);
                let check_hit = |hit: Option<tether::RayHit>| {
                    if let Some(hit) = hit {
                        assert!(w.contains_body(hit.body) && !ex.contains(&hit.body), "{hit:?}");
                        assert!(hit.point.is_finite() && hit.distance.is_finite() && hit.distance >= 0.0 && hit.distance <= *max, "{hit:?}");
                        assert!((hit.normal.length() - 1.0).abs() < 1e-3, "{hit:?}");
                    }
                };
                match kind {
                    0 => check_hit(w.cast_ray(*origin, *direction, *max, &filter)?),
                    1 => check_hit(w.cast_sphere(*origin, *size, *direction, *max, &filter)?),
                    2 => {
                        for h in w.bodies_at(*origin, &filter)? {
                            assert!(w.contains_body(h) && !ex.contains(&h));
                        }
                    }
                    _ => {
                        let lo = origin.min(*origin + *direction);
                        let hi = origin.max(*origin + *direction);
                        let found = w.bodies_in_box(lo, hi, &filter)?;
                        assert!(found.windows(2).all(|p| p[0] != p[1]));
                    }
                }
            }
        }
        Ok(())
    }

    /// Everything readable through the API is finite, and every body is
    /// within the limits.
    fn check(&self, stepped: bool) {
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
            assert!(w.joint_length(j).unwrap().is_none_or(f32::is_finite));
            let (ja, jb) = w.joint_bodies(j).unwrap();
            assert!(w.contains_body(jb) && ja.is_none_or(|a| w.contains_body(a)));
        }
        for c in w.contacts() {
            let finite = c.point.is_finite() && c.normal.is_finite() && c.depth.is_finite() && c.normal_impulse.is_finite();
            assert!(finite, "contact not finite: {c:?}");
            assert!(w.contains_body(c.body_a) && w.contains_body(c.body_b), "contact of a removed body: {c:?}");
            // The last step's contacts: a body made a sensor since keeps them until the next.
            if stepped {
                assert!(!w.is_sensor(c.body_a).unwrap() && !w.is_sensor(c.body_b).unwrap(), "a sensor has a contact: {c:?}");
                let (fa, fb) = (w.collision_filter(c.body_a).unwrap(), w.collision_filter(c.body_b).unwrap());
                assert!(fa.interacts_with(fb), "a filtered pair has a contact: {c:?}");
            }
        }
        let mut asleep = 0;
        for &h in &self.bodies {
            if w.is_sleeping(h).unwrap() {
                asleep += 1;
                let s = w.body(h).unwrap();
                assert_eq!(s.kind, BodyKind::Dynamic, "only dynamic bodies sleep");
                assert_eq!((s.linear_velocity, s.angular_velocity), (Vec3::ZERO, Vec3::ZERO), "a sleeping body moves");
            }
        }
        assert_eq!(asleep, w.sleeping_body_count());
    }
}

/// Runs a list of operations on a fresh world.
fn run_ops(ops: &[Op]) {
    let mut h = Harness::new();
    for op in ops {
        h.run(op);
    }
}

fn max_bodies() -> usize {
    static MAX: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *MAX.get_or_init(|| env_u64("TETHER_FUZZ_MAX_BODIES", 24) as usize)
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// The seeded run: `TETHER_FUZZ_CASES` cases of 1 to 499 operations each,
/// from seed `TETHER_FUZZ_SEED` (default 0). The default is 500 cases
/// (about 127,000 operations, 12 s) in a release build, which `.ci/run`
/// runs, and 80 in a debug build (`cargo test`), where the same work takes
/// seven times as long.
#[test]
fn random_call_sequences_keep_every_invariant() {
    let cases = env_u64("TETHER_FUZZ_CASES", if cfg!(debug_assertions) { 80 } else { 500 }) as u32;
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
    println!(
        "fuzz: seed {seed}, {cases} cases, {ran} operations in {:.1} s ({} refused, {} steps, {} bodies quarantined, \
         up to {} bodies and {} joints, {} meshes and heightfields added)",
        t0.elapsed().as_secs_f64(),
        REFUSED.load(Ordering::Relaxed),
        STEPS.load(Ordering::Relaxed),
        QUARANTINED.load(Ordering::Relaxed),
        MOST_BODIES.load(Ordering::Relaxed),
        MOST_JOINTS.load(Ordering::Relaxed),
        STATIC_GEOMETRY.load(Ordering::Relaxed),
    );
    if cases >= 500 {
        assert!(ran >= 100_000, "the seeded run should have at least 100,000 operations, ran {ran}");
    }
}

// Regressions: each failure the fuzzer found, shrunk, as it printed it.

fn plane(normal: Vec3) -> Op {
    Op::AddBody(Box::new(BodyDesc::fixed(Shape::Plane { normal }).friction(0.0)))
}

/// A tilted plane's normal was normalised again by restore, moving it by an
/// ulp, so the restored world stepped differently. Fixed in `Shape::checked`:
/// a unit normal is kept bit for bit.
#[test]
fn regression_tilted_plane_restores_bit_for_bit() {
    run_ops(&[plane(Vec3::new(0.850_393_06, 0.0, 0.012_102_205)), Op::Step(1.0 / 60.0)]);
}

/// A hull of three points (parry gives it a round-off volume of 2.4e-12 m³)
/// was accepted, and turned NaN on its first contact; the quarantine caught
/// it. Fixed in `Shape::checked`: fewer than four points, or a volume below a
/// millionth of the bounding box's, is refused as flat.
#[test]
fn regression_flat_hull_is_refused() {
    let points = vec![Vec3::ZERO, Vec3::new(0.0, 0.103_598_18, 0.0), Vec3::new(-0.089_422_58, 0.014_902_835, -0.139_857_53)];
    let hull = BodyDesc::dynamic(Shape::ConvexHull { points: points.clone() }).density(1.0);
    let mut w = World::new(WorldConfig::default()).unwrap();
    assert_eq!(w.add_body(&hull).unwrap_err().argument(), Some("points"));
    let mut flat = points;
    flat.push(Vec3::new(-0.044_711_29, 0.059_250_51, -0.069_928_77)); // the midpoint of the last two
    let hull = BodyDesc::dynamic(Shape::ConvexHull { points: flat }).density(1.0);
    assert_eq!(w.add_body(&hull).unwrap_err().argument(), Some("points"), "four coplanar points");
    run_ops(&[
        Op::AddBody(Box::new(hull)),
        Op::AddBody(Box::new(BodyDesc::fixed(Shape::Plane { normal: Vec3::new(0.0, 0.0, -0.439_239_05) }))),
        Op::Step(1.0 / 60.0),
    ]);
}

/// Runs `ops` and returns the quarantine events of its last step.
fn last_quarantine(ops: &[Op]) -> Vec<tether::Quarantine> {
    let mut h = Harness::new();
    for op in ops {
        h.run(op);
    }
    h.world.quarantined().to_vec()
}

/// A 2 mm tetrahedron of density 3.9 (5e-9 kg, inertia ~1e-15 kg·m²)
/// spinning at 6.9 rad/s turned NaN in its first step: the gyroscopic
/// Newton solve's Jacobian determinant (~1e-45) is a denormal, and its
/// inverse overflows. The quarantine puts the body back, at rest.
fn tiny_spinning_hull() -> Vec<Op> {
    let points = vec![
        Vec3::new(0.0, 0.0, 0.001_727_259),
        Vec3::ZERO,
        Vec3::new(0.0, -0.001_842_698_2, 0.0),
        Vec3::new(0.002_384_988_1, 0.0, 0.0),
    ];
    let hull = BodyDesc::dynamic(Shape::ConvexHull { points }).density(3.855_471_6).angular_velocity(Vec3::new(0.0, 0.0, 6.861_720_6));
    vec![Op::AddBody(Box::new(hull)), Op::Step(1.0 / 60.0)]
}

#[test]
fn regression_tiny_spinning_hull_is_quarantined_not_nan() {
    let q = last_quarantine(&tiny_spinning_hull());
    assert!(q.iter().all(|q| q.bodies.len() == 1), "{q:?}");
}

/// The solver itself should not blow up here (see
/// `regression_tiny_spinning_hull_is_quarantined_not_nan`): the gyroscopic
/// solve is homogeneous in the inertia, so scaling the tensor by 1/trace
/// before it would keep the determinant near 1. Un-ignore once solve/ does.
#[test]
fn solver_keeps_a_tiny_spinning_hull_finite() {
    assert_eq!(last_quarantine(&tiny_spinning_hull()), vec![]);
}

/// A 195 m capsule held by a distance joint to the world and another to a
/// fixed plane; teleporting the plane (3 m) made the next step reach more than
/// 1e5 m/s. The quarantine caught it; the state stays within limits.
#[test]
fn regression_teleported_fixed_body_with_joints_stays_within_limits() {
    let plane = BodyDesc::fixed(Shape::Plane { normal: Vec3::new(-0.354_976_95, 0.0, -0.217_600_33) })
        .position(Vec3::new(0.0, 0.0, 4.329_388))
        .friction(0.407_943_13);
    let capsule = BodyDesc::dynamic(Shape::Capsule { radius: 0.115_377_24, half_height: 97.368_31 })
        .position(Vec3::new(6.023_58, -3.128_709, 0.0))
        .rotation(Quat::from_xyzw(0.154_596_94, 0.0, 0.0, 0.590_597_45))
        .angular_velocity(Vec3::new(0.0, 5.865_580_6, 0.0))
        .mass(2162.144)
        .friction(0.875_775_4);
    let first = Pick(0);
    let last = Pick(32768);
    let joint = |a: Option<Pick>, b: Pick, la: Vec3, lb: Vec3, collide: bool| Op::AddJoint {
        ball: false,
        a,
        b,
        la,
        lb,
        length: None,
        spring: None,
        drive: 0.0,
        collide,
    };
    run_ops(&[
        Op::AddBody(Box::new(plane)),
        Op::AddBody(Box::new(capsule)),
        Op::Step(1.0 / 60.0),
        Op::SetVelocity(last, Vec3::ZERO),
        joint(None, first, Vec3::ZERO, Vec3::ZERO, false),
        joint(Some(first), last, Vec3::new(0.542_861_8, 1.741_146_7, -10.034_293), Vec3::new(0.0, 0.0, -1.240_158_4), true),
        Op::SetPosition(first, Vec3::new(0.0, -1.0, 7.235_229)),
        Op::Step(1.0 / 60.0),
    ]);
}

/// A ball joint between a 282 m sphere of 1.35e11 kg and a 1 kg sphere, their
/// centres coinciding: the direct joint solver (`direct_joints`, on by
/// default) turned both NaN in one step; the iterative one does not. The
/// quarantine puts the island back.
fn heavy_ball_joint() -> Vec<Op> {
    let sphere = |radius: f32| BodyDesc::dynamic(Shape::Sphere { radius });
    vec![
        Op::AddBody(Box::new(sphere(282.099_9).density(1_438.206_3))),
        Op::AddBody(Box::new(sphere(1.0).mass(1.0))),
        Op::AddJoint { ball: true, a: Some(Pick(0)), b: Pick(40000), la: Vec3::ZERO, lb: Vec3::ZERO, length: None, spring: None, drive: 0.0, collide: false },
        Op::Step(1.0 / 60.0),
    ]
}

#[test]
fn regression_heavy_ball_joint_is_quarantined_not_nan() {
    let q = last_quarantine(&heavy_ball_joint());
    assert!(q.iter().all(|q| q.bodies.len() == 2), "{q:?}");
}

#[test]
fn solver_keeps_a_heavy_ball_joint_finite() {
    assert_eq!(last_quarantine(&heavy_ball_joint()), vec![]);
}
