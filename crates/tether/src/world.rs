//! The [`World`]: owns every body, joint and contact, and runs the step:
//! broad phase, narrow phase, solver, then the quarantine check that keeps
//! every body finite and within [`limits`](crate::limits). Users hold small
//! `Copy` handles.
//!
//! Removal is lazy: a removed body's or joint's slot is freed at once (its
//! handle is refused from then on), but its dense entry stays until the next
//! step, snapshot or until half the entries are dead, when one O(n) pass
//! compacts the arrays in order. Removing k of n bodies one by one is O(n + k),
//! and the survivors keep the order they were added in.

use crate::body::Body;
use crate::collide::broad::{pairable, Activity, BroadPhase, Proxy};
use crate::collide::narrow::{motion_of, relative_sweep, sweep_of, ContactSet, Manifold, Motion, NarrowPhase};
use crate::collide::sensor::Overlaps;
use crate::events::{ContactEvent, ContactEventKind, RawEvent};
use crate::handle::{fresh_world_id, Slots};
use crate::joint::{Joint, JointKind, JointPlacement};
use crate::query::QueryCache;
use crate::sleep::Islands;
use crate::math::limits::{MAX_ANCHOR_REACH, MAX_COORDINATE, MAX_DT, MAX_GRAVITY, MAX_IMPULSE, MAX_SPEED};
use crate::math::{bounded_vec, coordinate, find_root, non_negative, positive_at_most, union_min, unit_quat};
use crate::solve::{KeptFactors, Laps, Soft, Solver, StepContext};
use crate::{BodyDesc, BodyHandle, BodyKind, BodyState, Error, JointDesc, JointHandle, JointType, Motor, Quat, Shape, Softness, Vec3};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::time::{Duration, Instant};

/// Upper bound of substeps and solver passes.
const MAX_PASSES: u32 = 1024;

/// Largest turn (rad) of a jointed body in one substep before the step
/// takes more substeps. The joint projection linearises each body's motion
/// over a substep: a chain stepped at dt = 0.1 s with 4 substeps whips its
/// links through 2.5 rad per substep and the projection cannot recover
/// (it tore by 24 links at 3.5 s); at 0.5 rad it holds.
const MAX_JOINT_TURN: f32 = 0.5;
/// At most this many times the configured substeps.
const MAX_SUBSTEP_FACTOR: u32 = 8;

/// World settings. `WorldConfig::default()` is what the benchmarks call
/// tether's defaults; each value below says why it is what it is.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct WorldConfig {
    /// Gravitational acceleration, m/s². Default `(0, −9.81, 0)`.
    pub gravity: Vec3,
    /// Substeps per step (≥ 1). Each substep integrates, solves and relaxes;
    /// substeps cut joint stretch and stack sag faster than iterations do.
    /// A step takes more (up to 8 times as many) while a jointed body spins
    /// fast enough to turn by more than 0.5 rad in one; [`StepStats::substeps`]
    /// tells. Default 4.
    pub substeps: u32,
    /// Solver passes with bias per substep (≥ 1): the velocities the
    /// positions move with. Default 2. With 1 (and 3 relax passes), a
    /// 40-row pyramid of 820 boxes never came to rest: one pass left the
    /// impulses through its 40 rows too far from converged when positions
    /// moved, its top box slid off at 0.5 m/s and it spread by 0.4 m in 5 s;
    /// with 2 its boxes are below 1.2 mm/s from 6 s on and it falls asleep
    /// after 1.5 s.
    pub iterations: u32,
    /// Passes without bias per substep, after positions move (friction is
    /// solved in these only; the exact tree solve of joints runs in the
    /// last). Default 2, chosen by measurement with the lane-wide contact
    /// solver and 2 biased passes: the boxes of a resting 210-box pyramid
    /// move at up to 2.4 mm/s (3.0 with 1 pass; 4.6 with the 1 biased and
    /// 3 relax passes of before), a 205-brick wall at 0.6 mm/s (8.1 with 1
    /// pass; 3.2 before). A biased pass has no friction rows, so 2 + 2
    /// passes cost less than 1 + 3.
    pub relax_iterations: u32,
    /// Stiffness of contact position correction, Hz (capped at a quarter of
    /// the substep rate). Default 60, the cap at 4 substeps of 1/60 s: a soft
    /// contact is a spring whose overlap grows with the load it carries, and
    /// at 30 Hz a tower of 20 one-metre boxes sank 13 cm (11 mm at its
    /// bottom contact) and toppled within 10 s; at 60 Hz it sinks 4.6 cm.
    pub contact_hertz: f32,
    /// Damping ratio of contact correction. Default 10 (overdamped: no
    /// bounce from correcting overlap).
    pub contact_damping_ratio: f32,
    /// Stiffness of rigid joints' position correction, Hz (capped at a
    /// quarter of the substep rate). Default 60.
    pub joint_hertz: f32,
    /// Damping ratio of joint correction. Default 5.
    pub joint_damping_ratio: f32,
    /// Largest speed at which overlap is pushed apart, m/s. Default 3.
    pub max_contact_push_speed: f32,
    /// Approach speed below which contacts do not bounce, m/s. Default 1.
    pub restitution_threshold: f32,
    /// Overlap allowed before it is corrected, m (scaled down for tiny
    /// bodies). Default 0.001.
    pub linear_slop: f32,
    /// Distance at which contact points are created before shapes touch
    /// (speculative contacts), added to how far bodies move in a step, m.
    /// Default 0.02.
    pub contact_margin: f32,
    /// Start each step from the last step's impulses. Default true.
    pub warm_starting: bool,
    /// Speed limit for dynamic bodies, m/s, guarding against runaway
    /// values. Default 1000.
    pub max_linear_speed: f32,
    /// Solve the joints of each tree-shaped island together and exactly (a
    /// direct, linear-time solver) instead of one at a time. Islands whose
    /// joints close a loop, or that hold a spring, stay iterative. Default
    /// true: long chains and large mass ratios then hold together.
    pub direct_joints: bool,
    /// Let islands at rest fall asleep (see [`World::sleep`]): a settled
    /// pile then costs almost nothing per step. Default true. The benchmark
    /// report turns it off in both engines, to time the solver.
    pub sleeping: bool,
    /// Speed below which a body counts as resting, m/s: every point of it,
    /// `|v| + r|ω|` with `r` its bounding radius. Default 0.05 (Box2D's
    /// value; Jolt uses 0.03).
    pub sleep_speed: f32,
    /// How long every body of an island must rest before it falls asleep,
    /// s. Default 0.5.
    pub sleep_time: f32,
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            gravity: Vec3::new(0.0, -9.81, 0.0),
            substeps: 4,
            iterations: 2,
            relax_iterations: 2,
            contact_hertz: 60.0,
            contact_damping_ratio: 10.0,
            joint_hertz: 60.0,
            joint_damping_ratio: 5.0,
            max_contact_push_speed: 3.0,
            restitution_threshold: 1.0,
            linear_slop: 0.001,
            contact_margin: 0.02,
            warm_starting: true,
            max_linear_speed: 1000.0,
            direct_joints: true,
            sleeping: true,
            sleep_speed: 0.05,
            sleep_time: 0.5,
        }
    }
}

impl WorldConfig {
    pub(crate) fn validate(&self) -> Result<(), Error> {
        bounded_vec("gravity", self.gravity, MAX_GRAVITY)?;
        // The upper bounds only refuse values no scene needs, which would
        // make a step take practically forever.
        if !(1..=MAX_PASSES).contains(&self.substeps) {
            return Err(Error::invalid("substeps", format!("must be in 1..={MAX_PASSES}, got {}", self.substeps)));
        }
        if !(1..=MAX_PASSES).contains(&self.iterations) {
            return Err(Error::invalid("iterations", format!("must be in 1..={MAX_PASSES}, got {}", self.iterations)));
        }
        if self.relax_iterations > MAX_PASSES {
            return Err(Error::invalid("relax_iterations", format!("must be at most {MAX_PASSES}")));
        }
        non_negative("contact_hertz", self.contact_hertz)?;
        non_negative("contact_damping_ratio", self.contact_damping_ratio)?;
        non_negative("joint_hertz", self.joint_hertz)?;
        non_negative("joint_damping_ratio", self.joint_damping_ratio)?;
        non_negative("max_contact_push_speed", self.max_contact_push_speed)?;
        non_negative("restitution_threshold", self.restitution_threshold)?;
        non_negative("linear_slop", self.linear_slop)?;
        non_negative("contact_margin", self.contact_margin)?;
        positive_at_most("max_linear_speed", self.max_linear_speed, MAX_SPEED)?;
        for (name, v) in [("contact_hertz", self.contact_hertz), ("joint_hertz", self.joint_hertz)] {
            if v > 1e6 {
                return Err(Error::invalid(name, "must be at most 1e6"));
            }
        }
        for (name, v) in [
            ("contact_damping_ratio", self.contact_damping_ratio),
            ("joint_damping_ratio", self.joint_damping_ratio),
            ("max_contact_push_speed", self.max_contact_push_speed),
            ("restitution_threshold", self.restitution_threshold),
        ] {
            if v > MAX_SPEED {
                return Err(Error::invalid(name, format!("must be at most {MAX_SPEED:e}")));
            }
        }
        non_negative("sleep_speed", self.sleep_speed)?;
        non_negative("sleep_time", self.sleep_time)?;
        if self.sleep_speed > MAX_SPEED {
            return Err(Error::invalid("sleep_speed", format!("must be at most {MAX_SPEED:e}")));
        }
        if self.sleep_time > 1e9 {
            return Err(Error::invalid("sleep_time", "must be at most 1e9 s"));
        }
        for (name, v) in [("linear_slop", self.linear_slop), ("contact_margin", self.contact_margin)] {
            if v > 1.0 {
                return Err(Error::invalid(name, "must be at most 1 m"));
            }
        }
        Ok(())
    }
}

/// A contact point found by the last step's narrow phase, before that step
/// moved the bodies.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Contact {
    /// The first body; the normal points away from it.
    pub body_a: BodyHandle,
    /// The second body.
    pub body_b: BodyHandle,
    /// Contact point `P`, on A's surface, world frame.
    pub point: Vec3,
    /// Unit normal `N` from A to B: the direction B must move to separate.
    pub normal: Vec3,
    /// Penetration depth `p`: positive when overlapping, slightly negative
    /// for points within [`WorldConfig::contact_margin`] of touching.
    pub depth: f32,
    /// Normal impulse this point applied over the whole step, N·s: the sum
    /// over every substep (and the collision and restitution stages), so a
    /// body of mass m resting on the ground under gravity g carries
    /// `m g dt` over its points. A sleeping pile keeps the impulses of its
    /// last awake step.
    pub normal_impulse: f32,
}

/// Time spent in each stage of the last step. Stages that had nothing to do
/// took no time. Only `total` is measured unless the world profiles
/// ([`World::set_profiling`]); the others are zero then.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct StageTimes {
    /// Building bounding boxes and finding candidate pairs.
    pub broad_phase: Duration,
    /// Computing contact manifolds.
    pub narrow_phase: Duration,
    /// Preparing contact and joint constraints.
    pub prepare: Duration,
    /// Integrating velocities and positions (all substeps).
    pub integrate: Duration,
    /// Warm starting (all substeps).
    pub warm_start: Duration,
    /// Biased solver passes (all substeps).
    pub solve: Duration,
    /// Relax passes (all substeps).
    pub relax: Duration,
    /// Restitution.
    pub restitution: Duration,
    /// Storing impulses and writing bodies back.
    pub store: Duration,
    /// Sensor overlap tests (after the solve).
    pub sensors: Duration,
    /// Finding begin and end events.
    pub events: Duration,
    /// Rest timers and islands falling asleep.
    pub sleep: Duration,
    /// The whole step.
    pub total: Duration,
}

/// How far from satisfied a step left its constraints. Zero where a world
/// has no constraint of that kind.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct StepErrors {
    /// Largest overlap of two touching shapes after the step's last position
    /// update, m (to first order in the step's motion; it includes the
    /// allowed [`linear_slop`](WorldConfig::linear_slop)).
    pub max_penetration: f32,
    /// Largest joint violation, m: the gap between a ball joint's anchors,
    /// the stretch of a distance joint. Tree joints report what the
    /// position projection left; other joints what the last pass found.
    pub max_joint_violation: f32,
    /// The same, relative to the joint's size (a distance joint's length,
    /// the lever arms of a ball joint's anchors, at least 1 mm).
    pub max_joint_violation_relative: f32,
    /// Largest velocity error, m/s, that a pushing contact or an iterative
    /// joint row had before the step's last pass corrected it: how far the
    /// iterative solve was from converged. The exact tree solve leaves none.
    pub max_velocity_residual: f32,
}

/// Counts and timings of the last step.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct StepStats {
    /// Bodies in the world.
    pub bodies: usize,
    /// Dynamic bodies.
    pub dynamic_bodies: usize,
    /// Dynamic bodies the step integrated and solved (awake at its end,
    /// plus those that fell asleep at its end).
    pub awake_bodies: usize,
    /// Dynamic bodies asleep after the step.
    pub sleeping_bodies: usize,
    /// Sleeping islands woken during the step (by an awake or kinematic
    /// body touching them).
    pub islands_woken: usize,
    /// Islands that fell asleep at the step's end.
    pub islands_slept: usize,
    /// Bounding-box pairs the broad phase tested (0 when nothing could have
    /// moved: every dynamic body asleep and no kinematic body moving, when
    /// the broad and narrow phases are skipped).
    pub pairs_tested: usize,
    /// Pairs whose boxes overlapped (narrow-phase candidates).
    pub pairs: usize,
    /// Contact manifolds: one per touching pair of convex shapes, one per
    /// triangle touched for a triangle mesh or heightfield.
    pub manifolds: usize,
    /// Contact points.
    pub contacts: usize,
    /// Contact manifolds the solver worked on (those of awake bodies).
    pub solved_manifolds: usize,
    /// Broad-phase pairs with a sensor in them, tested for overlap.
    pub sensor_pairs: usize,
    /// Sensor overlaps after the step.
    pub overlaps: usize,
    /// Begin and end events of the step ([`World::events`]).
    pub events: usize,
    /// Joints.
    pub joints: usize,
    /// Substeps the step took (more than configured while jointed bodies
    /// spin fast, see [`WorldConfig::substeps`]).
    pub substeps: u32,
    /// Factorisations of the direct joint solver's joint-space matrix in
    /// the step: at its start, after each substep's position update and
    /// after each Newton step of its projection, but only where the
    /// Jacobian (or a body's mass or inertia, or a motor) changed since the
    /// last: a jointed tree at rest, or a wheel spinning on its axle, keeps
    /// its first from step to step (0 a step). Each tree is factored on its
    /// own; this counts those of the tree that needed the most in each
    /// substep, and 1 at the step's start if any tree was factored there. 0
    /// without tree-shaped jointed islands.
    pub joint_factorizations: u32,
    /// Newton steps of the direct joint solver's position projection in the
    /// step (usually about one per substep; more for fast or stiff trees),
    /// counted like [`StepStats::joint_factorizations`]: each substep adds
    /// those of the tree that needed the most.
    pub joint_newton_steps: u32,
    /// The step's own error figures, from work the solver already does
    /// (no extra pass): watch them to see error against run time in any
    /// scene.
    pub errors: StepErrors,
    /// Bodies the quarantine put back to where they were at the step's start
    /// (see [`World::quarantined`]); 0 in a healthy step.
    pub quarantined: usize,
    /// Where the time went (stage by stage only while the world profiles,
    /// see [`World::set_profiling`]).
    pub times: StageTimes,
}

/// What a step left out of bounds, making the quarantine step in.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum QuarantineReason {
    /// A pose or velocity was NaN or infinite.
    NonFinite,
    /// The body's origin left ±[`limits::MAX_COORDINATE`](crate::limits::MAX_COORDINATE).
    PositionOutOfRange,
    /// A linear or angular speed exceeded [`limits::MAX_SPEED`](crate::limits::MAX_SPEED).
    SpeedOutOfRange,
    /// A contact's or joint's impulse was not finite or exceeded
    /// [`limits::MAX_IMPULSE`](crate::limits::MAX_IMPULSE).
    ImpulseOutOfRange,
}

/// One island a step put back: a step left `cause` non-finite or beyond
/// [`limits`](crate::limits), so every body linked to it by contacts and
/// joints (its island; fixed and kinematic bodies do not link islands) was
/// returned to its pose at the step's start with zero velocities, and the
/// island's contact and joint impulses were zeroed. Other islands keep the
/// step's result.
#[derive(Clone, Debug, PartialEq)]
pub struct Quarantine {
    /// The first body of the island found out of bounds.
    pub cause: BodyHandle,
    /// What was wrong with it.
    pub reason: QuarantineReason,
    /// Every body of the island, `cause` included, in dense order.
    pub bodies: Vec<BodyHandle>,
}

/// A physics world. See the [crate docs](crate) for an example.
///
/// A world has an identity that its handles carry: a handle of another world
/// is refused ([`Error::ForeignBody`], [`Error::ForeignJoint`]). A clone, and
/// a world restored from a snapshot, keep the identity (they hold the same
/// bodies under the same handles).
#[derive(Clone)]
pub struct World {
    pub(crate) id: u32,
    pub(crate) config: WorldConfig,
    pub(crate) time: f64,
    pub(crate) bodies: Vec<Body>,
    pub(crate) body_slots: Slots,
    pub(crate) joints: Vec<Joint>,
    pub(crate) joint_slots: Slots,
    /// The last step's manifolds: reported by [`World::contacts`] and used to
    /// warm start the next step.
    pub(crate) contacts: ContactSet,
    /// Body slot pairs that joints keep from colliding, with how many joints
    /// do so.
    pub(crate) no_collide: HashMap<(u32, u32), u32, BuildHasherDefault<PairHasher>>,
    /// Per body slot: the joints attached to the body.
    pub(crate) body_joints: HashMap<u32, Vec<JointHandle>>,
    /// Dead entries in `bodies` and `joints` waiting for [`World::compact`].
    removed_bodies: usize,
    removed_joints: usize,
    /// The quarantine events of the last step.
    quarantined: Vec<Quarantine>,
    /// Pairs with a sensor in them that overlap.
    pub(crate) overlaps: Overlaps,
    /// The events of the last step.
    pub(crate) events: Vec<ContactEvent>,
    /// Events of removals since the last step, reported by the next.
    pub(crate) pending_events: Vec<ContactEvent>,
    /// The sleeping islands.
    pub(crate) islands: Islands,
    /// Islands woken since the last step began.
    pub(crate) stats_woken: usize,
    /// Whether some body carries a force or torque for the next step.
    pub(crate) forces_pending: bool,
    /// The scene-query tree.
    pub(crate) query: QueryCache,
    /// Test-only: runs on the bodies after the solver, before the
    /// quarantine check, to force a failure.
    #[cfg(test)]
    pub(crate) fault: Option<fn(&mut [Body])>,
    /// Bumped whenever bodies, joints, sleep or the settings change, so
    /// cached structure (the direct solver's forest) is rebuilt.
    pub(crate) topology: u64,
    scratch: Scratch,
    stats: StepStats,
    /// Whether steps measure their stage times (see [`World::set_profiling`]).
    profiling: bool,
}

/// Buffers reused from step to step.
#[derive(Clone, Default)]
struct Scratch {
    broad: BroadPhase,
    narrow: NarrowPhase,
    solver: Solver,
    proxies: Vec<Proxy>,
    pairs: Vec<(u32, u32)>,
    sweeps: Vec<f32>,
    /// Per body: how it moves this step (see `narrow::Motion`).
    motions: Vec<Motion>,
    /// Per body: the smallest index of the dynamic bodies joints link it
    /// to (see `World::joint_groups`), for the topology it was found for;
    /// empty in a world without joints.
    joint_groups: Vec<u32>,
    joint_groups_version: Option<u64>,
    /// Per pair: how far its bodies can close this step (see
    /// `World::pair_sweeps`).
    pair_sweeps: Vec<f32>,
    next_contacts: ContactSet,
    /// Poses at the step's start, for the quarantine.
    start_poses: Vec<(Vec3, Quat)>,
    /// Joint states at the step's start, for the quarantine.
    start_joints: Vec<JointKind>,
    /// Per body: what it does this step.
    activity: Vec<Activity>,
    /// Broad-phase pairs with a sensor in them.
    sensor_pairs: Vec<(u32, u32)>,
    next_overlaps: Overlaps,
    /// Old contact pairs that stopped touching this step.
    ended: Vec<(u32, u32)>,
    /// The step's events, before handles.
    raw_events: Vec<RawEvent>,
    /// Sensor pairs that began and ended overlapping.
    begun_overlaps: Vec<(u32, u32)>,
    ended_overlaps: Vec<(u32, u32)>,
    /// The manifolds and joints of awake bodies, when some sleep, and
    /// where they came from.
    solve_contacts: ContactSet,
    solve_manifolds: Vec<u32>,
    solve_joints: Vec<Joint>,
    solve_joint_index: Vec<u32>,
}

fn pair_key(a: u32, b: u32) -> (u32, u32) {
    (a.min(b), a.max(b))
}

/// A hash of body slot pairs for the broad phase's look-up of pairs that
/// joints keep apart, once per candidate pair and step: a multiply and a
/// rotate per slot instead of SipHash (whose keys guard maps filled from
/// outside, which this is not). Nothing iterates the map, so its order
/// cannot reach a result.
#[derive(Default, Clone, Copy)]
pub(crate) struct PairHasher(u64);

impl Hasher for PairHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }

    fn write_u32(&mut self, x: u32) {
        self.write_u64(u64::from(x));
    }

    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(26) ^ x).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    }
}

/// What a body does this step, for pairing.
fn activity(b: &Body) -> Activity {
    match b.kind {
        BodyKind::Fixed => Activity::Static,
        BodyKind::Kinematic if b.is_moving_kinematic() => Activity::Kinematic,
        BodyKind::Kinematic => Activity::Static,
        BodyKind::Dynamic if b.asleep => Activity::Sleeping,
        BodyKind::Dynamic => Activity::Awake,
    }
}

impl World {
    /// An empty world.
    pub fn new(config: WorldConfig) -> Result<World, Error> {
        config.validate()?;
        Ok(World {
            id: fresh_world_id(),
            config,
            time: 0.0,
            bodies: Vec::new(),
            body_slots: Slots::default(),
            joints: Vec::new(),
            joint_slots: Slots::default(),
            contacts: ContactSet::default(),
            no_collide: HashMap::default(),
            body_joints: HashMap::new(),
            removed_bodies: 0,
            removed_joints: 0,
            quarantined: Vec::new(),
            overlaps: Overlaps::default(),
            events: Vec::new(),
            pending_events: Vec::new(),
            islands: Islands::default(),
            stats_woken: 0,
            forces_pending: false,
            query: QueryCache::default(),
            #[cfg(test)]
            fault: None,
            topology: 0,
            scratch: Scratch::default(),
            stats: StepStats::default(),
            profiling: false,
        })
    }

    /// The settings.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// Replaces the settings (validated first). Turning sleeping off wakes
    /// every sleeping body.
    pub fn set_config(&mut self, config: WorldConfig) -> Result<(), Error> {
        config.validate()?;
        if !config.sleeping {
            self.wake_all();
        }
        self.config = config;
        self.topology += 1;
        Ok(())
    }

    /// Simulated time so far, seconds.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Whether each step measures the time of its stages into
    /// [`StepStats::times`]. Off by default: reading the clock costs some
    /// 30 ns, and a step reads it about thirty times, which is a sixth of
    /// the step of a single pendulum (rapier's counters are off by default
    /// for the same reason). [`StageTimes::total`] is measured either way.
    /// Not part of the settings or of a snapshot: it is how the world is
    /// watched, not what it does, and changes no result.
    pub fn set_profiling(&mut self, on: bool) {
        self.profiling = on;
    }

    /// Whether steps measure their stage times (see [`World::set_profiling`]).
    pub fn profiling(&self) -> bool {
        self.profiling
    }

    /// Counts and timings of the last step (the stage times only while
    /// [`World::profiling`]).
    pub fn stats(&self) -> &StepStats {
        &self.stats
    }

    /// The islands the last step put back because it left a body non-finite
    /// or beyond [`limits`](crate::limits) (see [`Quarantine`]); empty after
    /// a healthy step. [`StepStats::quarantined`] counts their bodies.
    pub fn quarantined(&self) -> &[Quarantine] {
        &self.quarantined
    }

    /// This world's identity, carried by its handles
    /// ([`BodyHandle::world`]).
    pub fn id(&self) -> u32 {
        self.id
    }

    /// Adds a body. Every field of `desc` is checked first; on error nothing
    /// changes.
    pub fn add_body(&mut self, desc: &BodyDesc) -> Result<BodyHandle, Error> {
        let slot_hint = self.body_slots.free.last().copied().unwrap_or(self.body_slots.slots.len() as u32);
        let mut body = Body::from_desc(desc, slot_hint)?;
        let (index, generation) = self.body_slots.insert(self.bodies.len() as u32);
        debug_assert_eq!(index, slot_hint);
        body.generation = generation;
        self.bodies.push(body);
        self.topology += 1;
        self.query_moved(index);
        Ok(BodyHandle { index, generation, world: self.id })
    }

    /// Removes a body and every joint attached to it. O(1) plus the body's
    /// joints (amortised: see the module docs on lazy removal).
    ///
    /// Its touching pairs end (with end events at the next step); what it
    /// touched wakes, and so does its own island if it slept.
    pub fn remove_body(&mut self, handle: BodyHandle) -> Result<(), Error> {
        let i = self.dense(handle)?;
        self.wake_dense(i);
        self.wake_touching(i);
        for j in self.body_joints.remove(&handle.index).unwrap_or_default() {
            self.remove_joint(j)?;
        }
        self.body_slots.remove(handle.index);
        self.query_moved(handle.index);
        self.removed_bodies += 1;
        self.topology += 1;
        if self.removed_bodies > self.bodies.len() / 2 {
            self.compact_bodies();
        }
        Ok(())
    }

    /// Whether dense entry `i` of `bodies` is live (not removed and waiting
    /// for compaction).
    pub(crate) fn body_alive(&self, i: usize) -> bool {
        self.body_slots.slots[self.bodies[i].slot as usize].dense == Some(i as u32)
    }

    fn joint_alive(&self, i: usize) -> bool {
        self.joint_slots.slots[self.joints[i].slot as usize].dense == Some(i as u32)
    }

    /// Drops the entries of removed bodies and joints now, keeping the
    /// survivors' order, and renumbers the contact cache: O(bodies + joints +
    /// contact points). Never needed: removal is O(1) and leaves its entry
    /// for the next step (or snapshot, or the removal that makes half the
    /// entries dead) to drop; this only does that work at a time of the
    /// caller's choosing. Changes nothing observable.
    pub fn compact(&mut self) {
        self.compact_bodies();
        self.compact_joints();
    }

    fn compact_bodies(&mut self) {
        if self.removed_bodies > 0 {
            let mut map = vec![u32::MAX; self.bodies.len()];
            let mut kept = 0u32;
            for (i, entry) in map.iter_mut().enumerate() {
                if self.body_alive(i) {
                    *entry = kept;
                    kept += 1;
                }
            }
            // One pass over the contact cache: the survivors' manifolds are
            // renumbered, and the touching pairs of a removed body end now,
            // reported by the next step (named while the removed entries are
            // still there).
            let old = std::mem::take(&mut self.contacts);
            let mut contacts = ContactSet::default();
            contacts.manifolds.reserve(old.manifolds.len());
            contacts.points.reserve(old.points.len());
            let mut ended_last = None;
            for m in &old.manifolds {
                let (a, b) = (map[m.a as usize], map[m.b as usize]);
                if a == u32::MAX || b == u32::MAX {
                    // Once per pair (a body on a mesh has a manifold per triangle).
                    if m.touching && ended_last != Some(m.key()) {
                        ended_last = Some(m.key());
                        let e = RawEvent { a: m.a, b: m.b, kind: ContactEventKind::End, sensor: false, impulse: 0.0 };
                        let event = self.event(&e);
                        self.pending_events.push(event);
                    }
                    continue;
                }
                let first = contacts.points.len() as u32;
                contacts.points.extend_from_slice(old.points_of(m));
                contacts.manifolds.push(Manifold { a, b, first, ..*m });
            }
            self.contacts = contacts;
            let mut dropped = Vec::new();
            self.overlaps.renumber(&map, &mut dropped);
            for (a, b) in dropped {
                let event = self.event(&RawEvent { a, b, kind: ContactEventKind::End, sensor: true, impulse: 0.0 });
                self.pending_events.push(event);
            }
            let slots = &mut self.body_slots;
            let mut i = 0;
            self.bodies.retain(|b| {
                let alive = map[i] != u32::MAX;
                if alive {
                    slots.relocate(b.slot, map[i]);
                }
                i += 1;
                alive
            });
            self.removed_bodies = 0;
        }
    }

    fn compact_joints(&mut self) {
        if self.removed_joints > 0 {
            let slots = &mut self.joint_slots;
            let mut i = 0;
            let mut kept = 0u32;
            self.joints.retain(|j| {
                let alive = slots.slots[j.slot as usize].dense == Some(i as u32);
                if alive {
                    slots.relocate(j.slot, kept);
                    kept += 1;
                }
                i += 1;
                alive
            });
            self.removed_joints = 0;
        }
    }

    /// Whether removed entries wait for [`World::compact`].
    pub(crate) fn needs_compaction(&self) -> bool {
        self.removed_bodies > 0 || self.removed_joints > 0
    }

    /// Whether the handle names a body of this world.
    pub fn contains_body(&self, handle: BodyHandle) -> bool {
        self.dense(handle).is_ok()
    }

    /// Number of bodies.
    pub fn body_count(&self) -> usize {
        self.bodies.len() - self.removed_bodies
    }

    /// Handles of all bodies, in the order they were added.
    pub fn body_handles(&self) -> impl Iterator<Item = BodyHandle> + '_ {
        (0..self.bodies.len()).filter(|&i| self.body_alive(i)).map(|i| self.body_handle(self.bodies[i].slot))
    }

    /// The joints attached to a body, in no particular order.
    pub fn body_joints(&self, handle: BodyHandle) -> Result<impl Iterator<Item = JointHandle> + '_, Error> {
        self.dense(handle)?;
        Ok(self.body_joints.get(&handle.index).into_iter().flatten().copied())
    }

    /// A copy of the body's state.
    pub fn body(&self, handle: BodyHandle) -> Result<BodyState, Error> {
        Ok(self.bodies[self.dense(handle)?].state())
    }

    /// The body's shape (planes with their normal normalised).
    pub fn shape(&self, handle: BodyHandle) -> Result<&Shape, Error> {
        Ok(&self.bodies[self.dense(handle)?].shape)
    }

    /// The body's friction coefficient and restitution.
    pub fn material(&self, handle: BodyHandle) -> Result<(f32, f32), Error> {
        let b = &self.bodies[self.dense(handle)?];
        Ok((b.friction, b.restitution))
    }

    /// Moves the body's origin to `position` (a teleport: velocities kept).
    ///
    /// Wakes the body's island (a fixed or kinematic body: what touches it).
    pub fn set_position(&mut self, handle: BodyHandle, position: Vec3) -> Result<(), Error> {
        let p = coordinate("position", position)?;
        let dense = self.dense(handle)?;
        self.posed(dense);
        let b = &mut self.bodies[dense];
        b.center = p + b.rotation * b.local_com;
        Ok(())
    }

    /// Sets the body's orientation about its origin. Wakes as
    /// [`World::set_position`] does.
    pub fn set_rotation(&mut self, handle: BodyHandle, rotation: Quat) -> Result<(), Error> {
        let q = unit_quat("rotation", rotation)?;
        let dense = self.dense(handle)?;
        self.posed(dense);
        let b = &mut self.bodies[dense];
        let origin = b.position();
        b.rotation = q;
        b.center = origin + q * b.local_com;
        Ok(())
    }

    /// A body is about to be teleported: wake what it affects and mark it
    /// for the query tree.
    fn posed(&mut self, dense: usize) {
        self.wake_dense(dense);
        if !self.bodies[dense].is_dynamic() {
            self.wake_touching(dense);
        }
        self.bodies[dense].sleep_time = 0.0;
        let slot = self.bodies[dense].slot;
        self.query_moved(slot);
    }

    /// Sets the linear velocity (dynamic and kinematic bodies). Wakes the
    /// body's island.
    pub fn set_linear_velocity(&mut self, handle: BodyHandle, v: Vec3) -> Result<(), Error> {
        let v = bounded_vec("linear_velocity", v, MAX_SPEED)?;
        let b = self.movable(handle, "linear_velocity")?;
        b.linear_velocity = v;
        Ok(())
    }

    /// Sets the angular velocity (dynamic and kinematic bodies). Wakes the
    /// body's island.
    pub fn set_angular_velocity(&mut self, handle: BodyHandle, w: Vec3) -> Result<(), Error> {
        let w = bounded_vec("angular_velocity", w, MAX_SPEED)?;
        let b = self.movable(handle, "angular_velocity")?;
        b.angular_velocity = w;
        Ok(())
    }

    /// A body whose velocity may be set, woken.
    fn movable(&mut self, handle: BodyHandle, argument: &'static str) -> Result<&mut Body, Error> {
        let dense = self.dense(handle)?;
        if self.bodies[dense].kind == BodyKind::Fixed {
            return Err(Error::invalid(argument, "a fixed body cannot move; use a kinematic body"));
        }
        self.wake_dense(dense);
        let b = &mut self.bodies[dense];
        b.sleep_time = 0.0;
        Ok(b)
    }

    /// Adds a joint. Its bodies must exist, differ, and at least one must be
    /// dynamic. An anchor on a dynamic or kinematic body must lie within
    /// [`limits::MAX_ANCHOR_REACH`](crate::limits::MAX_ANCHOR_REACH) times the
    /// body's bounding radius of its origin.
    pub fn add_joint(&mut self, desc: impl Into<JointDesc>) -> Result<JointHandle, Error> {
        let desc = desc.into();
        let (body_a, body_b) = desc.bodies();
        let b = self.dense(body_b)?;
        let a = body_a.map(|h| self.dense(h)).transpose()?;
        let (la, lb) = desc.anchors();
        let origin = |i: usize, local: Vec3| {
            let body = &self.bodies[i];
            body.position() + body.rotation * local
        };
        let placement = JointPlacement {
            rotation_a: a.map_or(Quat::IDENTITY, |a| self.bodies[a].rotation),
            rotation_b: self.bodies[b].rotation,
            anchor_a: a.map_or(la, |a| origin(a, la)),
            anchor_b: origin(b, lb),
            center_b: self.bodies[b].center,
        };
        if !self.bodies[b].is_dynamic() && a.is_none_or(|a| !self.bodies[a].is_dynamic()) {
            return Err(Error::invalid("body_b", "at least one of the joint's bodies must be dynamic"));
        }
        let slot_hint = self.joint_slots.free.last().copied().unwrap_or(self.joint_slots.slots.len() as u32);
        let joint = Joint::from_desc(&desc, slot_hint, &placement)?;
        if let Some(a) = a {
            anchor_reach("local_anchor_a", &self.bodies[a], la)?;
        }
        anchor_reach("local_anchor_b", &self.bodies[b], lb)?;
        let (index, generation) = self.joint_slots.insert(self.joints.len() as u32);
        if let (Some(ha), false) = (body_a, joint.collide_connected) {
            *self.no_collide.entry(pair_key(ha.index, body_b.index)).or_insert(0) += 1;
        }
        self.joints.push(joint);
        self.topology += 1;
        let handle = JointHandle { index, generation, world: self.id };
        self.link_joint(handle, body_a, body_b);
        // A new joint links islands: both sides wake.
        self.wake_dense(b);
        if let Some(a) = a {
            self.wake_dense(a);
        }
        Ok(handle)
    }

    /// Records a joint in its bodies' joint lists.
    pub(crate) fn link_joint(&mut self, handle: JointHandle, body_a: Option<BodyHandle>, body_b: BodyHandle) {
        for body in body_a.into_iter().chain([body_b]) {
            self.body_joints.entry(body.index).or_default().push(handle);
        }
    }

    /// Removes a joint. O(1) plus its bodies' joint counts (amortised).
    ///
    /// The joint's bodies wake.
    pub fn remove_joint(&mut self, handle: JointHandle) -> Result<(), Error> {
        let dense = self.joint_dense(handle)?;
        let joint = self.joints[dense];
        for body in joint.body_a.into_iter().chain([joint.body_b]) {
            if let Some(i) = self.body_slots.get(body.index, body.generation) {
                self.wake_dense(i);
            }
        }
        for body in joint.body_a.into_iter().chain([joint.body_b]) {
            if let Some(list) = self.body_joints.get_mut(&body.index) {
                list.retain(|&j| j != handle);
                if list.is_empty() {
                    self.body_joints.remove(&body.index);
                }
            }
        }
        if let (Some(a), false) = (joint.body_a, joint.collide_connected) {
            let key = pair_key(a.index, joint.body_b.index);
            if let Some(n) = self.no_collide.get_mut(&key) {
                *n -= 1;
                if *n == 0 {
                    self.no_collide.remove(&key);
                }
            }
        }
        self.joint_slots.remove(handle.index);
        self.removed_joints += 1;
        self.topology += 1;
        if self.removed_joints > self.joints.len() / 2 {
            self.compact_joints();
        }
        Ok(())
    }

    /// Whether the handle names a joint of this world.
    pub fn contains_joint(&self, handle: JointHandle) -> bool {
        self.joint_dense(handle).is_ok()
    }

    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.joints.len() - self.removed_joints
    }

    /// Handles of all joints, in the order they were added.
    pub fn joint_handles(&self) -> impl Iterator<Item = JointHandle> + '_ {
        (0..self.joints.len()).filter(|&i| self.joint_alive(i)).map(|i| self.joint_handle(self.joints[i].slot))
    }

    /// The bodies a joint connects: `(body_a, body_b)`, `body_a` being
    /// `None` for a joint to a world point.
    pub fn joint_bodies(&self, handle: JointHandle) -> Result<(Option<BodyHandle>, BodyHandle), Error> {
        let j = &self.joints[self.joint_dense(handle)?];
        Ok((j.body_a, j.body_b))
    }

    /// The world positions of a joint's two anchors.
    pub fn joint_anchors(&self, handle: JointHandle) -> Result<(Vec3, Vec3), Error> {
        let j = &self.joints[self.joint_dense(handle)?];
        let anchor = |h: BodyHandle, local: Vec3| -> Result<Vec3, Error> {
            let b = &self.bodies[self.dense(h)?];
            Ok(b.position() + b.rotation * local)
        };
        let a = match j.body_a {
            Some(h) => anchor(h, j.local_anchor_a)?,
            None => j.local_anchor_a,
        };
        Ok((a, anchor(j.body_b, j.local_anchor_b)?))
    }

    /// How far a joint is from satisfied, in metres: `|distance − length|`
    /// for a distance joint, the anchors' separation for a ball, hinge or
    /// weld, the anchor's distance from the axis for a slider (and how far
    /// past a translation limit it is). Angular errors are
    /// [`World::joint_angular_violation`].
    pub fn joint_violation(&self, handle: JointHandle) -> Result<f32, Error> {
        let j = &self.joints[self.joint_dense(handle)?];
        if let JointKind::Distance { .. } | JointKind::Ball { swing: None, twist: None } = j.kind {
            let (a, b) = self.joint_anchors(handle)?;
            let gap = (b - a).length();
            return Ok(match self.joint_length(handle)? {
                Some(length) => (gap - length).abs(),
                None => gap,
            });
        }
        Ok(self.joint_errors(j)?.0)
    }

    /// How far a joint's rotation is from satisfied, in radians: the
    /// misalignment of a hinge's axes, the relative turn of a slider or a
    /// weld, and how far past an angle limit (swing, twist, hinge) it is.
    /// Zero for distance and unlimited ball joints, which leave rotation
    /// free.
    pub fn joint_angular_violation(&self, handle: JointHandle) -> Result<f32, Error> {
        let j = &self.joints[self.joint_dense(handle)?];
        Ok(self.joint_errors(j)?.1)
    }

    fn joint_errors(&self, j: &Joint) -> Result<(f32, f32), Error> {
        let a = j.body_a.map(|h| self.dense(h)).transpose()?.map(|i| &self.bodies[i]);
        let b = &self.bodies[self.dense(j.body_b)?];
        Ok(crate::solve::joint_errors(j, a, b))
    }

    /// The kind of a joint.
    pub fn joint_type(&self, handle: JointHandle) -> Result<JointType, Error> {
        Ok(self.joints[self.joint_dense(handle)?].kind.joint_type())
    }

    /// A hinge's angle (rad) and angular velocity (rad/s) of B relative to
    /// A about the axis, or a slider's translation (m) and velocity (m/s)
    /// of B's anchor along it; the angle is measured from the pose at which
    /// the joint was added, in (−π, π]. `None` for the other kinds.
    pub fn joint_position(&self, handle: JointHandle) -> Result<Option<(f32, f32)>, Error> {
        let j = &self.joints[self.joint_dense(handle)?];
        if !matches!(j.kind, JointKind::Hinge { .. } | JointKind::Slider { .. }) {
            return Ok(None);
        }
        let a = j.body_a.map(|h| self.dense(h)).transpose()?.map(|i| &self.bodies[i]);
        let b = &self.bodies[self.dense(j.body_b)?];
        Ok(crate::solve::joint_coordinate(j, a, b))
    }

    /// What the joint exerted on body B over the last step (A got the
    /// opposite): its linear impulse (N·s), and the angular impulse of its
    /// rotational rows (N·m·s; a hinge's torque about the off axes, a
    /// motor's or a limit's about the free one), world frame. Divide by the
    /// step's `dt` for the mean force and torque, e.g. to break a joint
    /// that is pulled too hard.
    pub fn joint_impulse(&self, handle: JointHandle) -> Result<(Vec3, Vec3), Error> {
        Ok(self.joints[self.joint_dense(handle)?].step_impulse)
    }

    /// The motor of a hinge or slider.
    pub fn joint_motor(&self, handle: JointHandle) -> Result<Option<Motor>, Error> {
        Ok(match self.joints[self.joint_dense(handle)?].kind {
            JointKind::Hinge { motor, .. } | JointKind::Slider { motor, .. } => motor,
            _ => None,
        })
    }

    /// Sets or removes (`None`) the motor of a hinge or slider, from the
    /// next step on: how a game turns a wheel or moves an arm. Any other
    /// kind of joint, or an invalid motor, is refused and nothing changes.
    /// The joint's bodies wake.
    pub fn set_joint_motor(&mut self, handle: JointHandle, motor: Option<Motor>) -> Result<(), Error> {
        let dense = self.joint_dense(handle)?;
        if let Some(m) = &motor {
            JointKind::Hinge { limits: None, motor: Some(*m) }.validate()?;
        }
        let had = match &mut self.joints[dense].kind {
            JointKind::Hinge { motor: slot, .. } | JointKind::Slider { motor: slot, .. } => std::mem::replace(slot, motor),
            _ => return Err(Error::invalid("motor", "only hinges and sliders have motors")),
        };
        // A motor added or removed changes which rows the direct solver
        // plans for; a new target does not.
        if had.is_some() != motor.is_some() {
            self.topology += 1;
        }
        // A motor drives its bodies: they wake.
        let joint = self.joints[dense];
        for body in joint.body_a.into_iter().chain([joint.body_b]) {
            if let Some(i) = self.body_slots.get(body.index, body.generation) {
                self.wake_dense(i);
            }
        }
        Ok(())
    }

    /// The rest length of a distance joint (it changes when driven).
    pub fn joint_length(&self, handle: JointHandle) -> Result<Option<f32>, Error> {
        Ok(match self.joints[self.joint_dense(handle)?].kind {
            JointKind::Distance { length, .. } => Some(length),
            _ => None,
        })
    }

    /// The contact points of the last step, one per point of each manifold,
    /// in a fixed order (by body pair).
    pub fn contacts(&self) -> Vec<Contact> {
        let mut out = Vec::with_capacity(self.contacts.points.len());
        for m in &self.contacts.manifolds {
            if !self.body_alive(m.a as usize) || !self.body_alive(m.b as usize) {
                continue;
            }
            let body_a = self.body_handle(self.bodies[m.a as usize].slot);
            let body_b = self.body_handle(self.bodies[m.b as usize].slot);
            for p in self.contacts.points_of(m) {
                if p.separation > self.config.contact_margin {
                    continue;
                }
                out.push(Contact {
                    body_a,
                    body_b,
                    point: p.point_a,
                    normal: m.normal,
                    depth: -p.separation,
                    normal_impulse: p.step_impulse,
                });
            }
        }
        out
    }

    /// Advances the world by `dt` seconds.
    ///
    /// Afterwards every body is finite and within [`limits`](crate::limits):
    /// an island the step left otherwise is put back to where it was at the
    /// step's start, at rest, and reported by [`World::quarantined`]. The
    /// step's begin and end events are in [`World::events`]; forces applied
    /// before it are used up.
    pub fn step(&mut self, dt: f32) -> Result<(), Error> {
        positive_at_most("dt", dt, MAX_DT)?;
        let start = Instant::now();
        self.compact();
        self.quarantined.clear();
        self.events.clear();
        self.events.append(&mut self.pending_events);
        self.stats_woken = 0;
        self.apply_targets(dt);
        let mut stats = StepStats {
            bodies: self.bodies.len(),
            dynamic_bodies: self.bodies.iter().filter(|b| b.is_dynamic()).count(),
            joints: self.joints.len(),
            ..StepStats::default()
        };
        let ctx = self.context(dt);
        stats.substeps = ctx.substeps;
        let s = &mut self.scratch;
        s.activity.clear();
        s.activity.extend(self.bodies.iter().map(activity));
        self.detect_contacts(&ctx, &mut stats);
        stats.manifolds = self.contacts.manifolds.len();
        stats.contacts = self.contacts.points.len();
        stats.awake_bodies = self.bodies.iter().filter(|b| b.is_awake_dynamic()).count();
        if stats.awake_bodies > 0 {
            self.solve(&ctx, &mut stats);
        } else {
            self.move_kinematic(ctx.dt, ctx.substeps);
        }
        self.finish_targets();
        let mut clock = Laps::start(self.profiling);
        self.sense();
        clock.lap(&mut stats.times.sensors);
        self.find_events();
        clock.lap(&mut stats.times.events);
        if self.config.sleeping {
            let activity = std::mem::take(&mut self.scratch.activity);
            stats.islands_slept = self.update_sleep(dt, &activity);
            self.scratch.activity = activity;
        }
        self.clear_forces();
        if self.query.get_mut().is_active() {
            // The query tree refits what moved at the next query.
            for i in 0..self.bodies.len() {
                let b = &self.bodies[i];
                if b.is_awake_dynamic() || self.scratch.activity[i] == Activity::Kinematic {
                    let slot = b.slot;
                    self.query.get_mut().moved(slot);
                }
            }
        }
        clock.lap(&mut stats.times.sleep);
        stats.sleeping_bodies = self.islands.sleeping;
        stats.islands_woken = self.stats_woken;
        stats.sensor_pairs = self.scratch.sensor_pairs.len();
        stats.overlaps = self.overlaps.pairs.len();
        stats.events = self.events.len();
        self.time += f64::from(dt);
        stats.times.total = start.elapsed();
        self.stats = stats;
        Ok(())
    }

    /// The solver on the awake bodies (their contacts and joints only, when
    /// some bodies sleep), then the quarantine check.
    fn solve(&mut self, ctx: &StepContext, stats: &mut StepStats) {
        self.scratch.start_poses.clear();
        self.scratch.start_poses.extend(self.bodies.iter().map(|b| (b.center, b.rotation)));
        self.scratch.start_joints.clear();
        self.scratch.start_joints.extend(self.joints.iter().map(|j| j.kind));
        let bodies = &self.bodies;
        let slots = &self.body_slots;
        let awake = |i: u32| bodies[i as usize].is_awake_dynamic();
        let joint_awake = |j: &Joint| {
            j.body_a.into_iter().chain([j.body_b]).any(|h| slots.get(h.index, h.generation).is_some_and(|i| awake(i as u32)))
        };
        let s = &mut self.scratch;
        // With something asleep, the solver gets the manifolds and joints
        // of the awake bodies only (their indices are kept, to copy back).
        let some_asleep = self.islands.sleeping > 0;
        s.solve_manifolds.clear();
        s.solve_joint_index.clear();
        if some_asleep {
            s.solve_contacts.manifolds.clear();
            s.solve_contacts.points.clear();
            for (k, m) in self.contacts.manifolds.iter().enumerate() {
                if awake(m.a) || awake(m.b) {
                    s.solve_manifolds.push(k as u32);
                    s.solve_contacts.push_from(&self.contacts, m);
                }
            }
            s.solve_joints.clear();
            for (k, j) in self.joints.iter().enumerate() {
                if joint_awake(j) {
                    s.solve_joint_index.push(k as u32);
                    s.solve_joints.push(*j);
                }
            }
        }
        if let (true, Some((_, kept))) = (some_asleep, &mut s.solver.restored) {
            // A restored world's factorisations name the world's joints;
            // this step solves the awake ones (`solve_joint_index` ascends).
            let index = &s.solve_joint_index;
            kept.nodes.retain_mut(|n| index.binary_search(&n.0).map(|k| n.0 = k as u32).is_ok());
        }
        stats.solved_manifolds = if some_asleep { s.solve_manifolds.len() } else { self.contacts.manifolds.len() };
        let topology = self.topology;
        let resolve = |h: BodyHandle| slots.get(h.index, h.generation).expect("joints of removed bodies are removed with them");
        let times = if some_asleep {
            s.solver.step(ctx, &mut self.bodies, &s.sweeps, &mut s.solve_contacts, &mut s.solve_joints, topology, resolve)
        } else {
            s.solver.step(ctx, &mut self.bodies, &s.sweeps, &mut self.contacts, &mut self.joints, topology, resolve)
        };
        if some_asleep {
            for (k, &m) in s.solve_manifolds.iter().enumerate() {
                let solved = s.solve_contacts.manifolds[k];
                let full = self.contacts.manifolds[m as usize];
                let from = &s.solve_contacts.points[solved.first as usize..(solved.first + solved.count) as usize];
                self.contacts.points[full.first as usize..(full.first + full.count) as usize].copy_from_slice(from);
            }
            for (k, &j) in s.solve_joint_index.iter().enumerate() {
                self.joints[j as usize].kind = s.solve_joints[k].kind;
            }
        }
        let t = &mut stats.times;
        t.prepare = times.prepare;
        t.integrate = times.integrate;
        t.warm_start = times.warm_start;
        t.solve = times.solve;
        t.relax = times.relax;
        t.restitution = times.restitution;
        t.store = times.store;
        stats.joint_factorizations = times.factorizations;
        stats.joint_newton_steps = times.newton_steps;
        let e = times.errors;
        stats.errors = StepErrors {
            max_penetration: e.penetration,
            max_joint_violation: e.joint,
            max_joint_violation_relative: e.joint_relative,
            max_velocity_residual: e.velocity_residual,
        };
        #[cfg(test)]
        if let Some(fault) = self.fault {
            fault(&mut self.bodies);
        }
        stats.quarantined = self.quarantine();
    }

    /// Sensor overlaps at the poses the step ended with, and their events.
    fn sense(&mut self) {
        let s = &mut self.scratch;
        s.begun_overlaps.clear();
        s.ended_overlaps.clear();
        if s.sensor_pairs.is_empty() && self.overlaps.pairs.is_empty() {
            return;
        }
        let activity = &s.activity;
        let bodies = &self.bodies;
        // Pairs that were not tested (nothing in them moved) keep what they
        // had, while they are still a sensor pair the filters allow.
        let carry = |a: u32, b: u32| {
            let (x, y) = (&bodies[a as usize], &bodies[b as usize]);
            !pairable(activity[a as usize], activity[b as usize], true)
                && (x.sensor || y.sensor)
                && x.filter.interacts_with(y.filter)
        };
        self.overlaps.update(&self.bodies, &s.sensor_pairs, carry, &mut s.next_overlaps, &mut s.begun_overlaps, &mut s.ended_overlaps);
        std::mem::swap(&mut self.overlaps, &mut s.next_overlaps);
        let raw = &mut s.raw_events;
        for &(a, b) in &s.begun_overlaps {
            raw.push(RawEvent { a, b, kind: ContactEventKind::Begin, sensor: true, impulse: 0.0 });
        }
        for &(a, b) in &s.ended_overlaps {
            raw.push(RawEvent { a, b, kind: ContactEventKind::End, sensor: true, impulse: 0.0 });
        }
    }

    /// The touching state of every solved manifold, and the step's events:
    /// pairs that started or stopped touching, and old pairs that ended.
    fn find_events(&mut self) {
        let s = &mut self.scratch;
        let raw = &mut s.raw_events;
        for &(a, b) in &s.ended {
            raw.push(RawEvent { a, b, kind: ContactEventKind::End, sensor: false, impulse: 0.0 });
        }
        // By pair: a pair (a body on several triangles of a mesh, say)
        // touches when any of its manifolds does.
        let bodies = &self.bodies;
        let contacts = &mut self.contacts;
        let mut start = 0;
        while start < contacts.manifolds.len() {
            let m = contacts.manifolds[start];
            let end = start + contacts.manifolds[start..].iter().take_while(|x| x.key() == m.key()).count();
            // Pairs of bodies that did not move keep their state.
            if bodies[m.a as usize].is_awake_dynamic() || bodies[m.b as usize].is_awake_dynamic() {
                let pair = &contacts.manifolds[start..end];
                let touching = contacts.touched(pair);
                if touching != m.was_touching {
                    let kind = if touching { ContactEventKind::Begin } else { ContactEventKind::End };
                    let impulse = if touching { contacts.largest_impulse(pair) } else { 0.0 };
                    raw.push(RawEvent { a: m.a, b: m.b, kind, sensor: false, impulse });
                }
                for x in &mut contacts.manifolds[start..end] {
                    x.touching = touching;
                    x.was_touching = touching;
                }
            }
            start = end;
        }
        let mut raw = std::mem::take(&mut self.scratch.raw_events);
        self.report_events(&mut raw);
        raw.clear();
        self.scratch.raw_events = raw;
    }

    /// The substeps this step takes: the configured number, or more where a
    /// jointed body would turn by more than [`MAX_JOINT_TURN`] in one.
    fn substeps(&self, dt: f32) -> u32 {
        let c = &self.config;
        let mut spin = 0.0f32;
        for j in &self.joints {
            for h in [Some(j.body_b), j.body_a].into_iter().flatten() {
                if let Some(i) = self.body_slots.get(h.index, h.generation) {
                    spin = spin.max(self.bodies[i].angular_velocity.length());
                }
            }
        }
        let needed = (spin * dt / MAX_JOINT_TURN).ceil();
        if needed.is_finite() && needed > c.substeps as f32 {
            (needed as u32).min(c.substeps * MAX_SUBSTEP_FACTOR)
        } else {
            c.substeps
        }
    }

    /// Finds the bodies, contacts and joints the step left non-finite or
    /// beyond the limits, and puts their islands back to the step's start at
    /// rest (see [`Quarantine`]). Returns how many bodies it put back. The
    /// check is O(bodies + contact points + joints); the rest runs only when
    /// something is wrong.
    fn quarantine(&mut self) -> usize {
        let mut bad: Vec<(usize, QuarantineReason)> = Vec::new();
        for (i, b) in self.bodies.iter().enumerate() {
            if let Some(reason) = body_out_of_bounds(b) {
                bad.push((i, reason));
            }
        }
        let impulse_ok = |x: f32| x.is_finite() && x.abs() <= MAX_IMPULSE;
        let vec_ok = |v: Vec3| v.is_finite() && v.abs().max_element() <= MAX_IMPULSE;
        for m in &self.contacts.manifolds {
            let bad_point = |p: &crate::collide::narrow::ManifoldPoint| {
                !impulse_ok(p.normal_impulse) || !impulse_ok(p.step_impulse) || !vec_ok(p.tangent_impulse)
            };
            if self.contacts.points_of(m).iter().any(bad_point) {
                for i in [m.a, m.b] {
                    if self.bodies[i as usize].is_dynamic() {
                        bad.push((i as usize, QuarantineReason::ImpulseOutOfRange));
                    }
                }
            }
        }
        for j in &self.joints {
            let length_ok = match j.kind {
                JointKind::Distance { length, .. } => length.is_finite(),
                _ => true,
            };
            let ok = length_ok
                && j.impulse.iter().all(|&x| impulse_ok(x))
                && vec_ok(j.step_impulse.0)
                && vec_ok(j.step_impulse.1);
            if !ok {
                for h in j.body_a.into_iter().chain([j.body_b]) {
                    let i = self.dense(h).expect("joints of removed bodies are removed with them");
                    if self.bodies[i].is_dynamic() {
                        bad.push((i, QuarantineReason::ImpulseOutOfRange));
                    }
                }
            }
        }
        if bad.is_empty() {
            return 0;
        }
        // The direct solver's factorisations are of poses the bodies no
        // longer have (and may hold what sent them out of bounds).
        self.scratch.solver.forget_factors();
        // Islands: dynamic bodies linked by this step's contacts and joints.
        let n = self.bodies.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        let link = |parent: &mut Vec<u32>, a: usize, b: usize| {
            if self.bodies[a].is_dynamic() && self.bodies[b].is_dynamic() {
                union_min(parent, a as u32, b as u32);
            }
        };
        for m in &self.contacts.manifolds {
            link(&mut parent, m.a as usize, m.b as usize);
        }
        for j in &self.joints {
            if let Some(a) = j.body_a {
                let (a, b) = (self.dense(a).expect("live"), self.dense(j.body_b).expect("live"));
                link(&mut parent, a, b);
            }
        }
        // One event per island, in the order its first bad body was found.
        let mut cause_of_root: HashMap<u32, usize> = HashMap::new();
        let mut events: Vec<Quarantine> = Vec::new();
        for &(i, reason) in &bad {
            let r = find_root(&mut parent, i as u32);
            cause_of_root.entry(r).or_insert_with(|| {
                events.push(Quarantine { cause: self.body_handle(self.bodies[i].slot), reason, bodies: Vec::new() });
                events.len() - 1
            });
        }
        let mut in_quarantine = vec![false; n];
        for (i, quarantined) in in_quarantine.iter_mut().enumerate() {
            let r = find_root(&mut parent, i as u32);
            if let Some(&e) = cause_of_root.get(&r) {
                *quarantined = true;
                events[e].bodies.push(self.body_handle(self.bodies[i].slot));
                let b = &mut self.bodies[i];
                (b.center, b.rotation) = self.scratch.start_poses[i];
                b.linear_velocity = Vec3::ZERO;
                b.angular_velocity = Vec3::ZERO;
            }
        }
        for m in &self.contacts.manifolds {
            if in_quarantine[m.a as usize] || in_quarantine[m.b as usize] {
                for p in &mut self.contacts.points[m.first as usize..(m.first + m.count) as usize] {
                    p.normal_impulse = 0.0;
                    p.tangent_impulse = Vec3::ZERO;
                    p.step_impulse = 0.0;
                }
            }
        }
        for (k, j) in self.joints.iter_mut().enumerate() {
            let touches = j.body_a.into_iter().chain([j.body_b]).any(|h| {
                self.body_slots.get(h.index, h.generation).is_some_and(|i| in_quarantine[i])
            });
            if touches {
                j.kind = self.scratch.start_joints[k];
                j.impulse = [0.0; 6];
                j.step_impulse = (Vec3::ZERO, Vec3::ZERO);
            }
        }
        let count = events.iter().map(|e| e.bodies.len()).sum();
        self.quarantined = events;
        count
    }

    fn context(&self, dt: f32) -> StepContext {
        let c = &self.config;
        let substeps = self.substeps(dt);
        let h = dt / substeps as f32;
        // Stiffer than a quarter of the substep rate rings or goes unstable.
        let max_hertz = 0.25 / h;
        let contact_hertz = c.contact_hertz.min(max_hertz);
        StepContext {
            dt,
            h,
            inv_h: 1.0 / h,
            substeps,
            profile: self.profiling,
            iterations: c.iterations,
            relax_iterations: c.relax_iterations,
            gravity: c.gravity,
            contact_soft: Soft::new(contact_hertz, c.contact_damping_ratio, h),
            static_soft: Soft::new((2.0 * contact_hertz).min(max_hertz), c.contact_damping_ratio, h),
            joint_soft: Soft::new(c.joint_hertz.min(max_hertz), c.joint_damping_ratio, h),
            max_push: c.max_contact_push_speed,
            restitution_threshold: c.restitution_threshold,
            linear_slop: c.linear_slop,
            warm_starting: c.warm_starting,
            max_linear_speed: c.max_linear_speed,
            direct_joints: c.direct_joints,
        }
    }

    /// Broad and narrow phase, for the pairs something may have moved in
    /// (see [`pairable`]); pairs of bodies that did not move keep their
    /// manifolds. Skipped entirely when nothing moves: every dynamic body
    /// asleep (or none) and no kinematic body moving. Sleeping islands an
    /// awake or kinematic body now touches wake.
    fn detect_contacts(&mut self, ctx: &StepContext, stats: &mut StepStats) {
        let s = &mut self.scratch;
        s.pairs.clear();
        s.sensor_pairs.clear();
        s.ended.clear();
        // Read by the solver (see `Solver::step`): none is known when no
        // body moves.
        s.sweeps.clear();
        s.motions.clear();
        let moving = s.activity.iter().any(|a| matches!(a, Activity::Awake | Activity::Kinematic));
        if !moving || self.bodies.len() < 2 {
            return;
        }
        let mut clock = Laps::start(ctx.profile);
        let dt = ctx.dt;
        let margin = self.config.contact_margin;
        s.proxies.clear();
        let jointed = !self.joints.is_empty();
        for (b, &activity) in self.bodies.iter().zip(&s.activity) {
            // How far any point of the body can move this step: a bound on
            // the distance at which a contact must exist now so it cannot be
            // missed (speculative contacts).
            let sweep = sweep_of(b, ctx.gravity, dt);
            s.sweeps.push(sweep);
            // (Read only for bodies joints link.)
            if jointed {
                s.motions.push(motion_of(b, ctx.gravity, dt));
            }
            s.proxies.push(match &b.shape {
                Shape::Plane { normal } => {
                    let n = b.rotation * *normal;
                    Proxy::Plane { normal: n, offset: n.dot(b.center) + margin, sensor: b.sensor }
                }
                _ => {
                    let aabb = b.collider.aabb(b.position(), b.rotation);
                    let grow = Vec3::splat(0.5 * margin + sweep);
                    Proxy::Box { center: aabb.center(), half: aabb.half_extents() + grow, activity, sensor: b.sensor }
                }
            });
        }
        stats.pairs_tested = s.broad.find_pairs(&s.proxies, &mut s.pairs);
        let bodies = &self.bodies;
        let no_collide = &self.no_collide;
        s.pairs.retain(|&(i, j)| {
            let (a, b) = (&bodies[i as usize], &bodies[j as usize]);
            a.filter.interacts_with(b.filter) && (no_collide.is_empty() || !no_collide.contains_key(&pair_key(a.slot, b.slot)))
        });
        // Pairs with a sensor get an overlap test after the solve instead.
        if bodies.iter().any(|b| b.sensor) {
            let sensor_pairs = &mut s.sensor_pairs;
            s.pairs.retain(|&(i, j)| {
                let sensor = bodies[i as usize].sensor || bodies[j as usize].sensor;
                if sensor {
                    sensor_pairs.push((i, j));
                }
                !sensor
            });
        }
        if jointed {
            if s.joint_groups_version != Some(self.topology) {
                Self::joint_groups(bodies, &self.joints, &self.body_slots, &mut s.joint_groups);
                s.joint_groups_version = Some(self.topology);
            }
        } else {
            // (The last joint may have gone since they were found.)
            s.joint_groups.clear();
            s.joint_groups_version = None;
        }
        Self::pair_sweeps(bodies, s, dt);
        stats.pairs = s.pairs.len();
        clock.lap(&mut stats.times.broad_phase);
        if s.pairs.is_empty() && self.contacts.manifolds.is_empty() {
            return;
        }
        // Old manifolds of bodies that did not move are kept as they are.
        let activity = &s.activity;
        let carry = |m: &Manifold| {
            let (a, b) = (&bodies[m.a as usize], &bodies[m.b as usize]);
            !pairable(activity[m.a as usize], activity[m.b as usize], false)
                && !a.sensor
                && !b.sensor
                && a.filter.interacts_with(b.filter)
        };
        s.narrow.collide(bodies, &s.pairs, &s.pair_sweeps, margin, dt, &self.contacts, carry, self.topology, &mut s.next_contacts, &mut s.ended);
        std::mem::swap(&mut self.contacts, &mut s.next_contacts);
        stats.manifolds = self.contacts.manifolds.len();
        stats.contacts = self.contacts.points.len();
        clock.lap(&mut stats.times.narrow_phase);
        // A sleeping island that an awake or moving kinematic body touches
        // wakes, to be solved in this step.
        if self.islands.sleeping > 0 {
            let mut woken = Vec::new();
            for m in &self.contacts.manifolds {
                for (x, y) in [(m.a, m.b), (m.b, m.a)] {
                    let touched_by = self.scratch.activity[y as usize];
                    if self.bodies[x as usize].asleep && matches!(touched_by, Activity::Awake | Activity::Kinematic) {
                        woken.push(x as usize);
                    }
                }
            }
            for i in woken {
                self.wake_dense(i);
            }
        }
    }

    /// How far each pair's bodies can close this step, into `s.pair_sweeps`
    /// (one per pair): the sum of their sweeps, or for two bodies joints
    /// link their relative sweep where that is smaller (see
    /// `narrow::relative_sweep`). A linked pair whose boxes, without the
    /// sweeps that paired them, are farther apart than that along an axis
    /// can have no point within reach, and is dropped (of the 1,000-link
    /// chain's 2,700 pairs a step, nearly all).
    fn pair_sweeps(bodies: &[Body], s: &mut Scratch, dt: f32) {
        let (proxies, sweeps, motions, groups, out) = (&s.proxies, &s.sweeps, &s.motions, &s.joint_groups, &mut s.pair_sweeps);
        out.clear();
        s.pairs.retain(|&(i, j)| {
            let (i, j) = (i as usize, j as usize);
            let sum = sweeps[i] + sweeps[j];
            let linked = !groups.is_empty() && groups[i] == groups[j];
            let (true, Proxy::Box { center: ca, half: ha, .. }, Proxy::Box { center: cb, half: hb, .. }) = (linked, &proxies[i], &proxies[j]) else {
                out.push(sum);
                return true;
            };
            let reach = sum.min(relative_sweep(&bodies[i], &motions[i], &bodies[j], &motions[j], dt));
            // Each box less its sweep is the body's grown by half the
            // margin (to rounding, which the slack covers).
            let gap = (*ca - *cb).abs() - (*ha - Vec3::splat(sweeps[i])) - (*hb - Vec3::splat(sweeps[j]));
            let near = gap.max_element() <= reach + 1e-5 * (*ha + *hb).max_element();
            if near {
                out.push(reach);
            }
            near
        });
    }

    /// Per body, the smallest dense index of the dynamic bodies that joints
    /// between dynamic bodies link it to (itself if none), into `groups`;
    /// empty when there are no joints. The narrow phase bounds how far two
    /// bodies of one group close by their relative motion (see
    /// `narrow::relative_sweep`): the joints carry a push from one to the
    /// others within the step, so a link stopped by a contact does not
    /// leave the next one moving on into it at its old speed. Only joints
    /// that hold their anchors together link: not a slider (free along its
    /// axis) or a distance spring (which gives).
    fn joint_groups(bodies: &[Body], joints: &[Joint], slots: &Slots, groups: &mut Vec<u32>) {
        groups.clear();
        if joints.is_empty() {
            return;
        }
        groups.extend(0..bodies.len() as u32);
        for j in joints {
            if matches!(j.kind, JointKind::Slider { .. } | JointKind::Distance { softness: Softness::Spring { .. }, .. }) {
                continue;
            }
            let a = j.body_a.and_then(|h| slots.get(h.index, h.generation));
            let b = slots.get(j.body_b.index, j.body_b.generation);
            if let (Some(a), Some(b)) = (a, b) {
                if bodies[a].is_dynamic() && bodies[b].is_dynamic() {
                    union_min(groups, a as u32, b as u32);
                }
            }
        }
        for i in 0..bodies.len() as u32 {
            groups[i as usize] = find_root(groups, i);
        }
    }

    pub(crate) fn dense(&self, handle: BodyHandle) -> Result<usize, Error> {
        if handle.world != self.id {
            return Err(Error::ForeignBody(handle));
        }
        self.body_slots.get(handle.index, handle.generation).ok_or(Error::StaleBody(handle))
    }

    fn joint_dense(&self, handle: JointHandle) -> Result<usize, Error> {
        if handle.world != self.id {
            return Err(Error::ForeignJoint(handle));
        }
        self.joint_slots.get(handle.index, handle.generation).ok_or(Error::StaleJoint(handle))
    }

    pub(crate) fn body_handle(&self, slot: u32) -> BodyHandle {
        BodyHandle { index: slot, generation: self.body_slots.slots[slot as usize].generation, world: self.id }
    }

    pub(crate) fn joint_handle(&self, slot: u32) -> JointHandle {
        JointHandle { index: slot, generation: self.joint_slots.slots[slot as usize].generation, world: self.id }
    }

    /// What the next step may keep of the direct solver's factorisations,
    /// joints as indices into the world's (see
    /// [`crate::solve::KeptFactors`]): the last step's, while the forest it
    /// solved is still the world's, or those a restored world will make
    /// again. For [`World::snapshot`].
    pub(crate) fn kept_factors(&self) -> Option<KeptFactors> {
        let s = &self.scratch;
        if let Some((version, kept)) = &s.solver.restored {
            return (*version == self.topology).then(|| kept.clone());
        }
        let mut kept = s.solver.kept(self.topology)?;
        if !s.solve_joint_index.is_empty() {
            for n in &mut kept.nodes {
                n.0 = s.solve_joint_index[n.0 as usize];
            }
        }
        Some(kept)
    }

    /// Hands a restored world's stored factorisations to its solver (see
    /// [`World::kept_factors`]), for the current topology.
    pub(crate) fn set_restored_factors(&mut self, kept: KeptFactors) {
        self.scratch.solver.restored = Some((self.topology, kept));
    }

    pub(crate) fn from_parts(id: u32, config: WorldConfig, time: f64) -> World {
        World { id, time, ..World::new(config).expect("snapshot configs are validated") }
    }
}

/// Why a body is out of bounds, if it is: the rule a step's result must meet
/// and a snapshot's bodies are checked against.
pub(crate) fn body_out_of_bounds(b: &Body) -> Option<QuarantineReason> {
    let finite = b.center.is_finite()
        && b.rotation.is_finite()
        && (b.rotation.length() - 1.0).abs() <= 1e-3
        && b.linear_velocity.is_finite()
        && b.angular_velocity.is_finite();
    if !finite {
        Some(QuarantineReason::NonFinite)
    } else if b.position().abs().max_element() > MAX_COORDINATE || !b.position().is_finite() {
        Some(QuarantineReason::PositionOutOfRange)
    } else if b.linear_velocity.length() > MAX_SPEED || b.angular_velocity.length() > MAX_SPEED {
        Some(QuarantineReason::SpeedOutOfRange)
    } else {
        None
    }
}

/// Checks that a joint anchor on a dynamic or kinematic body is within
/// [`MAX_ANCHOR_REACH`] of its bounding radius (fixed bodies do not turn, so
/// their anchors are only coordinates).
pub(crate) fn anchor_reach(argument: &'static str, body: &Body, local: Vec3) -> Result<(), Error> {
    let reach = MAX_ANCHOR_REACH * body.collider.bounding_radius;
    if body.kind != BodyKind::Fixed && local.length() > reach {
        return Err(Error::invalid(
            argument,
            format!(
                "an anchor must lie within {MAX_ANCHOR_REACH} times the body's bounding radius ({reach:e} m) of its \
                 origin, got {local} ({:e} m)",
                local.length()
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BallJointDesc, Shape};

    /// Two islands side by side on a floor: a chain of three balls joined by
    /// ball joints (dense 1..=3) and a lone ball (dense 4), far apart.
    fn two_islands() -> (World, Vec<BodyHandle>) {
        let mut w = World::new(WorldConfig::default()).unwrap();
        let floor = w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
        let ball = |x: f32| BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(Vec3::new(x, 0.5, 0.0));
        let chain: Vec<BodyHandle> = (0..3).map(|i| w.add_body(&ball(i as f32)).unwrap()).collect();
        for pair in chain.windows(2) {
            w.add_joint(BallJointDesc::new(Some(pair[0]), pair[1], Vec3::new(0.5, 0.0, 0.0), Vec3::new(-0.5, 0.0, 0.0)))
                .unwrap();
        }
        let lone = w.add_body(&ball(20.0)).unwrap();
        w.set_linear_velocity(lone, Vec3::new(1.0, 0.0, 0.0)).unwrap();
        for _ in 0..10 {
            w.step(1.0 / 60.0).unwrap();
        }
        let mut bodies = vec![floor];
        bodies.extend(chain);
        bodies.push(lone);
        (w, bodies)
    }

    #[test]
    fn a_blown_up_island_is_put_back_and_its_neighbours_are_not() {
        let (mut w, bodies) = two_islands();
        let before: Vec<BodyState> = bodies.iter().map(|&h| w.body(h).unwrap()).collect();
        let mut healthy = w.clone();
        healthy.step(1.0 / 60.0).unwrap();
        // The middle ball of the chain turns NaN inside the step.
        w.fault = Some(|bodies| bodies[2].linear_velocity = Vec3::NAN);
        w.step(1.0 / 60.0).unwrap();
        assert_eq!(w.stats().quarantined, 3);
        let q = w.quarantined();
        assert_eq!(q.len(), 1);
        assert_eq!(q[0].cause, bodies[2]);
        assert_eq!(q[0].reason, QuarantineReason::NonFinite);
        assert_eq!(q[0].bodies, bodies[1..4].to_vec());
        for (i, &h) in bodies[1..4].iter().enumerate() {
            let s = w.body(h).unwrap();
            assert_eq!((s.position, s.rotation), (before[i + 1].position, before[i + 1].rotation));
            assert_eq!((s.linear_velocity, s.angular_velocity), (Vec3::ZERO, Vec3::ZERO));
        }
        // The lone ball and the floor stepped as if nothing happened.
        for &h in [bodies[0], bodies[4]].iter() {
            assert_eq!(w.body(h).unwrap(), healthy.body(h).unwrap());
        }
        // The joints of the island lost their impulses, not their length.
        for j in w.joint_handles().collect::<Vec<_>>() {
            assert_eq!(w.joints[w.joint_dense(j).unwrap()].impulse, [0.0; 6]);
        }
        // The direct solver's factorisations were of poses the island no
        // longer has: forgotten, so the next step factors the chain anew.
        assert!(w.kept_factors().is_none());
        // The state is one restore accepts, and the next healthy step clears
        // the report, in the restored world as in this one.
        let mut restored = World::restore(&w.snapshot()).unwrap();
        w.fault = None;
        w.step(1.0 / 60.0).unwrap();
        restored.step(1.0 / 60.0).unwrap();
        assert!(w.quarantined().is_empty());
        assert_eq!(w.stats().quarantined, 0);
        assert!(w.stats().joint_factorizations >= 1);
        assert_eq!(w.snapshot(), restored.snapshot());
        assert!(w.kept_factors().is_some(), "a healthy step keeps them again");
    }

    #[test]
    fn every_kind_of_bad_result_is_caught() {
        type Fault = fn(&mut [Body]);
        let cases: [(Fault, QuarantineReason); 4] = [
            (|b| b[4].center.x = f32::INFINITY, QuarantineReason::NonFinite),
            (|b| b[4].center.x = 2.0e7, QuarantineReason::PositionOutOfRange),
            (|b| b[4].angular_velocity = Vec3::new(0.0, 2.0e5, 0.0), QuarantineReason::SpeedOutOfRange),
            (|b| b[4].rotation = Quat::from_xyzw(0.0, 0.0, 0.0, 2.0), QuarantineReason::NonFinite),
        ];
        for (fault, reason) in cases {
            let (mut w, bodies) = two_islands();
            w.fault = Some(fault);
            w.step(1.0 / 60.0).unwrap();
            assert_eq!(w.quarantined().len(), 1);
            assert_eq!(w.quarantined()[0].reason, reason);
            assert_eq!(w.quarantined()[0].bodies, vec![bodies[4]]);
            assert_eq!(w.stats().quarantined, 1);
        }
    }

    /// Removal is lazy and O(1): entries stay until the next step (or until
    /// half are dead), the survivors keep their order, and the contact cache
    /// is renumbered to match.
    #[test]
    fn removal_is_lazy_and_keeps_order_and_contacts() {
        let mut w = World::new(WorldConfig::default()).unwrap();
        w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
        let balls: Vec<BodyHandle> = (0..100)
            .map(|i| w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(Vec3::new(2.0 * i as f32, 0.5, 0.0))).unwrap())
            .collect();
        for pair in balls.chunks(2).take(10) {
            w.add_joint(BallJointDesc::new(Some(pair[0]), pair[1], Vec3::new(1.0, 0.0, 0.0), Vec3::new(-1.0, 0.0, 0.0))).unwrap();
        }
        w.step(1.0 / 60.0).unwrap();
        assert_eq!(w.contacts().len(), 100);
        let removed: Vec<BodyHandle> = balls.iter().copied().step_by(3).collect();
        for &h in &removed {
            w.remove_body(h).unwrap();
        }
        assert_eq!(w.bodies.len(), 101, "no entry moved yet");
        assert_eq!(w.body_count(), 101 - removed.len());
        assert_eq!(w.joint_count(), 3, "joints of removed bodies went with them");
        let survivors: Vec<BodyHandle> = w.body_handles().skip(1).collect();
        let expected: Vec<BodyHandle> = balls.iter().copied().filter(|h| !removed.contains(h)).collect();
        assert_eq!(survivors, expected, "add order kept");
        assert_eq!(w.contacts().len(), 100 - removed.len(), "no contact of a removed body is reported");
        let before: Vec<_> = w.contacts();
        w.compact();
        assert_eq!(w.bodies.len(), 101 - removed.len());
        assert_eq!(w.contacts(), before, "compaction changes nothing observable");
        assert_eq!(w.body_handles().skip(1).collect::<Vec<_>>(), expected);
        w.step(1.0 / 60.0).unwrap();
        assert_eq!(w.contacts().len(), 100 - removed.len());
        // Removing more than half compacts on the way.
        for &h in expected.iter().take(60) {
            w.remove_body(h).unwrap();
        }
        assert!(w.bodies.len() < 101 - removed.len());
        assert_eq!(w.body_count(), 101 - removed.len() - 60);
    }

    #[test]
    fn an_impulse_out_of_range_quarantines_its_island() {
        let (mut w, bodies) = two_islands();
        // A warm-start impulse beyond the limits (only a blow-up or a
        // corrupt snapshot makes one; restore refuses it): the step that
        // starts from it ends with the chain put back and the lone ball
        // moving on. (Iterative joints: the direct solver starts every
        // substep from zero, so it never applies a stored impulse.)
        w.config.direct_joints = false;
        w.joints[0].impulse = [1e25; 6];
        let mut healthy = w.clone();
        healthy.joints[0].impulse = [0.0; 6];
        healthy.step(1.0 / 60.0).unwrap();
        w.step(1.0 / 60.0).unwrap();
        assert_eq!(w.quarantined().len(), 1, "{:?}", w.quarantined());
        assert_eq!(w.quarantined()[0].bodies, bodies[1..4].to_vec());
        assert_eq!(w.body(bodies[4]).unwrap(), healthy.body(bodies[4]).unwrap());
        World::restore(&w.snapshot()).unwrap();
    }
}
