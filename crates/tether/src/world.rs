//! The [`World`]: owns every body, joint and contact, and runs the step:
//! broad phase, narrow phase, solver. Users hold small `Copy` handles.

use crate::body::Body;
use crate::collide::broad::{BroadPhase, Proxy};
use crate::collide::narrow::{ContactSet, NarrowPhase};
use crate::handle::Slots;
use crate::joint::{Joint, JointKind};
use crate::math::limits::{MAX_DT, MAX_GRAVITY, MAX_SPEED};
use crate::math::{bounded_vec, coordinate, non_negative, positive_at_most, unit_quat};
use crate::solve::{Soft, Solver, StepContext};
use crate::{BodyDesc, BodyHandle, BodyKind, BodyState, Error, JointDesc, JointHandle, Quat, Shape, Vec3};
use std::collections::HashMap;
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
    /// Solver passes with bias per substep (≥ 1). Default 1.
    pub iterations: u32,
    /// Passes without bias per substep, after positions move. Default 3:
    /// they converge the contact velocities of loaded piles. With 1, the
    /// boxes of a 210-box pyramid kept bobbing at 0.24 m/s and a 1000 kg
    /// slab on 1 kg cubes sank 3.9 cm; with 3, 1.2 mm/s and 2.2 cm, for
    /// about 35% more time per step in contact-heavy scenes (the direct
    /// joint solve runs only in the first).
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
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            gravity: Vec3::new(0.0, -9.81, 0.0),
            substeps: 4,
            iterations: 1,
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
    /// Normal impulse the solver applied at this point during the step, N·s.
    pub normal_impulse: f32,
}

/// Time spent in each stage of the last step. Stages that had nothing to do
/// took no time.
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
    /// Bounding-box pairs the broad phase tested.
    pub pairs_tested: usize,
    /// Pairs whose boxes overlapped (narrow-phase candidates).
    pub pairs: usize,
    /// Pairs with at least one contact point.
    pub manifolds: usize,
    /// Contact points.
    pub contacts: usize,
    /// Joints.
    pub joints: usize,
    /// Substeps the step took (more than configured while jointed bodies
    /// spin fast, see [`WorldConfig::substeps`]).
    pub substeps: u32,
    /// The step's own error figures, from work the solver already does
    /// (no extra pass): watch them to see error against run time in any
    /// scene.
    pub errors: StepErrors,
    /// Where the time went.
    pub times: StageTimes,
}

/// A physics world. See the [crate docs](crate) for an example.
#[derive(Clone)]
pub struct World {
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
    pub(crate) no_collide: HashMap<(u32, u32), u32>,
    /// Bumped whenever bodies, joints or the settings change, so cached
    /// structure (the direct solver's forest) is rebuilt.
    topology: u64,
    scratch: Scratch,
    stats: StepStats,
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
    next_contacts: ContactSet,
}

fn pair_key(a: u32, b: u32) -> (u32, u32) {
    (a.min(b), a.max(b))
}

impl World {
    /// An empty world.
    pub fn new(config: WorldConfig) -> Result<World, Error> {
        config.validate()?;
        Ok(World {
            config,
            time: 0.0,
            bodies: Vec::new(),
            body_slots: Slots::default(),
            joints: Vec::new(),
            joint_slots: Slots::default(),
            contacts: ContactSet::default(),
            no_collide: HashMap::new(),
            topology: 0,
            scratch: Scratch::default(),
            stats: StepStats::default(),
        })
    }

    /// The settings.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// Replaces the settings (validated first).
    pub fn set_config(&mut self, config: WorldConfig) -> Result<(), Error> {
        config.validate()?;
        self.config = config;
        self.topology += 1;
        Ok(())
    }

    /// Simulated time so far, seconds.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Counts and timings of the last step.
    pub fn stats(&self) -> &StepStats {
        &self.stats
    }

    /// Adds a body. Every field of `desc` is checked first; on error nothing
    /// changes.
    pub fn add_body(&mut self, desc: &BodyDesc) -> Result<BodyHandle, Error> {
        let slot_hint = self.body_slots.free.last().copied().unwrap_or(self.body_slots.slots.len() as u32);
        let body = Body::from_desc(desc, slot_hint)?;
        let (index, generation) = self.body_slots.insert(self.bodies.len() as u32);
        debug_assert_eq!(index, slot_hint);
        self.bodies.push(body);
        self.topology += 1;
        Ok(BodyHandle { index, generation })
    }

    /// Removes a body and every joint attached to it.
    pub fn remove_body(&mut self, handle: BodyHandle) -> Result<(), Error> {
        let dense = self.dense(handle)?;
        let attached: Vec<JointHandle> = self
            .joints
            .iter()
            .filter(|j| j.body_b == handle || j.body_a == Some(handle))
            .map(|j| self.joint_handle(j.slot))
            .collect();
        for j in attached {
            self.remove_joint(j)?;
        }
        self.bodies.remove(dense);
        self.body_slots.remove(handle.index);
        for (i, b) in self.bodies.iter().enumerate().skip(dense) {
            self.body_slots.relocate(b.slot, i as u32);
        }
        self.contacts.forget_body(dense as u32);
        self.topology += 1;
        Ok(())
    }

    /// Whether the handle names a body of this world.
    pub fn contains_body(&self, handle: BodyHandle) -> bool {
        self.dense(handle).is_ok()
    }

    /// Number of bodies.
    pub fn body_count(&self) -> usize {
        self.bodies.len()
    }

    /// Handles of all bodies, in the order they were added.
    pub fn body_handles(&self) -> impl Iterator<Item = BodyHandle> + '_ {
        self.bodies.iter().map(|b| self.body_handle(b.slot))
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
    pub fn set_position(&mut self, handle: BodyHandle, position: Vec3) -> Result<(), Error> {
        let p = coordinate("position", position)?;
        let dense = self.dense(handle)?;
        let b = &mut self.bodies[dense];
        b.center = p + b.rotation * b.local_com;
        Ok(())
    }

    /// Sets the body's orientation about its origin.
    pub fn set_rotation(&mut self, handle: BodyHandle, rotation: Quat) -> Result<(), Error> {
        let q = unit_quat("rotation", rotation)?;
        let dense = self.dense(handle)?;
        let b = &mut self.bodies[dense];
        let origin = b.position();
        b.rotation = q;
        b.center = origin + q * b.local_com;
        Ok(())
    }

    /// Sets the linear velocity (dynamic and kinematic bodies).
    pub fn set_linear_velocity(&mut self, handle: BodyHandle, v: Vec3) -> Result<(), Error> {
        let v = bounded_vec("linear_velocity", v, MAX_SPEED)?;
        let b = self.movable(handle, "linear_velocity")?;
        b.linear_velocity = v;
        Ok(())
    }

    /// Sets the angular velocity (dynamic and kinematic bodies).
    pub fn set_angular_velocity(&mut self, handle: BodyHandle, w: Vec3) -> Result<(), Error> {
        let w = bounded_vec("angular_velocity", w, MAX_SPEED)?;
        let b = self.movable(handle, "angular_velocity")?;
        b.angular_velocity = w;
        Ok(())
    }

    fn movable(&mut self, handle: BodyHandle, argument: &'static str) -> Result<&mut Body, Error> {
        let dense = self.dense(handle)?;
        let b = &mut self.bodies[dense];
        if b.kind == BodyKind::Fixed {
            return Err(Error::invalid(argument, "a fixed body cannot move; use a kinematic body"));
        }
        Ok(b)
    }

    /// Adds a joint. Its bodies must exist, differ, and at least one must be
    /// dynamic.
    pub fn add_joint(&mut self, desc: impl Into<JointDesc>) -> Result<JointHandle, Error> {
        let desc = desc.into();
        let (body_a, body_b) = desc.bodies();
        let b = self.dense(body_b)?;
        let a = body_a.map(|h| self.dense(h)).transpose()?;
        let (la, lb) = match &desc {
            JointDesc::Distance(d) => (d.local_anchor_a, d.local_anchor_b),
            JointDesc::Ball(d) => (d.local_anchor_a, d.local_anchor_b),
        };
        let origin = |i: usize, local: Vec3| {
            let body = &self.bodies[i];
            body.position() + body.rotation * local
        };
        let world_a = a.map_or(la, |a| origin(a, la));
        let world_b = origin(b, lb);
        if !self.bodies[b].is_dynamic() && a.is_none_or(|a| !self.bodies[a].is_dynamic()) {
            return Err(Error::invalid("body_b", "at least one of the joint's bodies must be dynamic"));
        }
        let slot_hint = self.joint_slots.free.last().copied().unwrap_or(self.joint_slots.slots.len() as u32);
        let joint = Joint::from_desc(&desc, slot_hint, (world_a, world_b))?;
        let (index, generation) = self.joint_slots.insert(self.joints.len() as u32);
        if let (Some(ha), false) = (body_a, joint.collide_connected) {
            *self.no_collide.entry(pair_key(ha.index, body_b.index)).or_insert(0) += 1;
        }
        self.joints.push(joint);
        self.topology += 1;
        Ok(JointHandle { index, generation })
    }

    /// Removes a joint.
    pub fn remove_joint(&mut self, handle: JointHandle) -> Result<(), Error> {
        let dense = self.joint_dense(handle)?;
        let joint = self.joints.remove(dense);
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
        for (i, j) in self.joints.iter().enumerate().skip(dense) {
            self.joint_slots.relocate(j.slot, i as u32);
        }
        self.topology += 1;
        Ok(())
    }

    /// Whether the handle names a joint of this world.
    pub fn contains_joint(&self, handle: JointHandle) -> bool {
        self.joint_slots.get(handle.index, handle.generation).is_some()
    }

    /// Number of joints.
    pub fn joint_count(&self) -> usize {
        self.joints.len()
    }

    /// Handles of all joints, in the order they were added.
    pub fn joint_handles(&self) -> impl Iterator<Item = JointHandle> + '_ {
        self.joints.iter().map(|j| self.joint_handle(j.slot))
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
    /// for a distance joint, the anchors' separation for a ball joint.
    pub fn joint_violation(&self, handle: JointHandle) -> Result<f32, Error> {
        let (a, b) = self.joint_anchors(handle)?;
        let gap = (b - a).length();
        Ok(match self.joint_length(handle)? {
            Some(length) => (gap - length).abs(),
            None => gap,
        })
    }

    /// The rest length of a distance joint (it changes when driven).
    pub fn joint_length(&self, handle: JointHandle) -> Result<Option<f32>, Error> {
        Ok(match self.joints[self.joint_dense(handle)?].kind {
            JointKind::Distance { length, .. } => Some(length),
            JointKind::Ball { .. } => None,
        })
    }

    /// The contact points of the last step, one per point of each manifold,
    /// in a fixed order (by body pair).
    pub fn contacts(&self) -> Vec<Contact> {
        let mut out = Vec::with_capacity(self.contacts.points.len());
        for m in &self.contacts.manifolds {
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
                    normal_impulse: p.normal_impulse,
                });
            }
        }
        out
    }

    /// Advances the world by `dt` seconds.
    pub fn step(&mut self, dt: f32) -> Result<(), Error> {
        positive_at_most("dt", dt, MAX_DT)?;
        let start = Instant::now();
        let mut stats = StepStats {
            bodies: self.bodies.len(),
            dynamic_bodies: self.bodies.iter().filter(|b| b.is_dynamic()).count(),
            joints: self.joints.len(),
            ..StepStats::default()
        };
        let ctx = self.context(dt);
        stats.substeps = ctx.substeps;
        self.detect_contacts(&ctx, &mut stats);
        if stats.dynamic_bodies > 0 {
            let slots = &self.body_slots;
            let topology = self.topology;
            let times = self.scratch.solver.step(&ctx, &mut self.bodies, &mut self.contacts, &mut self.joints, topology, |h| {
                slots.get(h.index, h.generation).expect("joints of removed bodies are removed with them")
            });
            let t = &mut stats.times;
            t.prepare = times.prepare;
            t.integrate = times.integrate;
            t.warm_start = times.warm_start;
            t.solve = times.solve;
            t.relax = times.relax;
            t.restitution = times.restitution;
            t.store = times.store;
            let e = times.errors;
            stats.errors = StepErrors {
                max_penetration: e.penetration,
                max_joint_violation: e.joint,
                max_joint_violation_relative: e.joint_relative,
                max_velocity_residual: e.velocity_residual,
            };
        }
        self.time += f64::from(dt);
        stats.times.total = start.elapsed();
        self.stats = stats;
        Ok(())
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

    /// Broad and narrow phase. Skipped entirely when no dynamic body has a
    /// shape that could touch another.
    fn detect_contacts(&mut self, ctx: &StepContext, stats: &mut StepStats) {
        let s = &mut self.scratch;
        if stats.dynamic_bodies == 0 || self.bodies.len() < 2 {
            self.contacts.manifolds.clear();
            self.contacts.points.clear();
            return;
        }
        let t0 = Instant::now();
        let dt = ctx.dt;
        let margin = self.config.contact_margin;
        s.proxies.clear();
        s.sweeps.clear();
        for b in &self.bodies {
            // How far any point of the body can move this step: a bound on
            // the distance at which a contact must exist now so it cannot be
            // missed (speculative contacts).
            let mut sweep = 0.0;
            if b.kind != BodyKind::Fixed {
                let speed = b.linear_velocity.length() + ctx.gravity.length() * b.gravity_scale.abs() * dt;
                let spin = b.angular_velocity.length();
                sweep = speed * dt + if spin > 0.0 { spin * b.collider.bounding_radius * dt } else { 0.0 };
            }
            s.sweeps.push(sweep);
            s.proxies.push(match &b.shape {
                Shape::Plane { normal } => {
                    let n = b.rotation * *normal;
                    Proxy::Plane { normal: n, offset: n.dot(b.center) + margin }
                }
                _ => {
                    let aabb = b.collider.aabb(b.position(), b.rotation);
                    let grow = Vec3::splat(0.5 * margin + sweep);
                    Proxy::Box {
                        center: aabb.center(),
                        half: aabb.half_extents() + grow,
                        movable: b.is_dynamic(),
                    }
                }
            });
        }
        stats.pairs_tested = s.broad.find_pairs(&s.proxies, &mut s.pairs);
        if !self.no_collide.is_empty() {
            let bodies = &self.bodies;
            let no_collide = &self.no_collide;
            s.pairs.retain(|&(i, j)| {
                !no_collide.contains_key(&pair_key(bodies[i as usize].slot, bodies[j as usize].slot))
            });
        }
        stats.pairs = s.pairs.len();
        let t1 = Instant::now();
        stats.times.broad_phase = t1 - t0;
        if s.pairs.is_empty() {
            self.contacts.manifolds.clear();
            self.contacts.points.clear();
            return;
        }
        s.narrow.collide(&self.bodies, &s.pairs, &s.sweeps, margin, &self.contacts, &mut s.next_contacts);
        std::mem::swap(&mut self.contacts, &mut s.next_contacts);
        stats.manifolds = self.contacts.manifolds.len();
        stats.contacts = self.contacts.points.len();
        stats.times.narrow_phase = t1.elapsed();
    }

    pub(crate) fn dense(&self, handle: BodyHandle) -> Result<usize, Error> {
        self.body_slots.get(handle.index, handle.generation).ok_or(Error::StaleBody(handle))
    }

    fn joint_dense(&self, handle: JointHandle) -> Result<usize, Error> {
        self.joint_slots.get(handle.index, handle.generation).ok_or(Error::StaleJoint(handle))
    }

    pub(crate) fn body_handle(&self, slot: u32) -> BodyHandle {
        BodyHandle { index: slot, generation: self.body_slots.slots[slot as usize].generation }
    }

    pub(crate) fn joint_handle(&self, slot: u32) -> JointHandle {
        JointHandle { index: slot, generation: self.joint_slots.slots[slot as usize].generation }
    }

    pub(crate) fn from_parts(config: WorldConfig, time: f64) -> World {
        World { time, ..World::new(config).expect("snapshot configs are validated") }
    }
}
