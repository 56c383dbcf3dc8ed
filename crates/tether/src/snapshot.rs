//! Snapshots: the whole state of a world as bytes, and back. A restored world
//! steps on bit for bit like the original: poses, velocities, joints, and the
//! warm-starting impulses of the contact cache are stored exactly (f32 bit
//! patterns), and everything derived (colliders, masses, inertia) is rebuilt
//! by the same code from the same inputs.
//!
//! Format (little endian): a 28-byte header, magic `TETHERSN`, format
//! version (u32), payload length (u64), FNV-1a 64 checksum (u64) of the
//! version and the payload (of the payload alone before version 5); then
//! the payload: world identity, config, time, body slot table
//! (generation and dense index per slot, then the free list), bodies, joint
//! slot table, joints, contact manifolds and points, then (from version 4)
//! the sensor overlaps and the events waiting for the next step, then (from
//! version 6) what the direct joint solver's factorisations were made from.
//!
//! Version 4 added what the game-facing API keeps: the sleep settings, and
//! per body its collision filter, sensor flag, pending force and torque,
//! kinematic target and sleep state; per manifold whether it touched, per
//! point its impulse over the step; the sensor overlaps; the end events of
//! removals not yet reported. Sleeping islands are not stored: they are the
//! connected components of the sleeping bodies, rebuilt on restore.
//! Version 5 says per manifold whether its points were looked for within
//! the narrow phase's short reach (a pair moving too fast to keep them),
//! which decides whether the next step may keep them.
//! Version 6 adds the factorisations the next step may keep: a jointed
//! tree whose factorisation still fits its poses at a step's start is not
//! factored again, so a restored world must make the same one. Per node of
//! such a tree its joint, group of rows and the three rows as factored;
//! per moving body of it its inverse mass and world inverse inertia then.
//!
//! [`World::restore`] checks the header, then every value and index: a blob
//! is either a world that [`World::step`] could have produced, or refused
//! with [`Error::BadSnapshot`] naming what is wrong. (A kept factorisation
//! is checked for indices and finite values; one that does not fit the
//! poses is made again by the first step, as any that no longer fits.)
//! Versions 3, 4 and 5 are
//! read too (version 3 as a world without sleeping, filters or sensors,
//! whose contacts report no step impulse until it steps; 3 and 4 with every
//! manifold found within the whole margin, and all three with no kept
//! factorisation, as they were); older ones are
//! refused by name, version 1 (magic `TETHERS1`, no checksum) with that
//! reason.

use crate::body::Body;
use crate::collide::narrow::{Manifold, ManifoldPoint};
use crate::events::{ContactEvent, ContactEventKind};
use crate::handle::{Slot, Slots};
use crate::joint::{Joint, JointKind, Motor, Softness};
use crate::math::limits::{MAX_COORDINATE, MAX_FORCE, MAX_IMPULSE, MAX_SPEED};
use crate::solve::{JointRow, KeptFactors, RowKind};
use crate::world::{anchor_reach, body_out_of_bounds};
use crate::{BodyDesc, BodyHandle, BodyKind, CollisionFilter, Error, Mat3, MassSpec, Quat, Shape, Vec3, World, WorldConfig};

const MAGIC: &[u8; 8] = b"TETHERSN";
/// The first format's magic, which had no version field.
const MAGIC_V1: &[u8; 8] = b"TETHERS1";
/// The format this tether writes and reads. Bump it with every change of the
/// payload's layout or meaning. Version 3 added triangle meshes and
/// heightfields, each contact manifold's subshape, and the joint kinds
/// (hinge, slider, weld, limited ball: frames, limits, motors, per-row
/// impulses and the step's totals). Version 4 added the game-facing state
/// (see the module docs). Version 5 added, per manifold, whether its points
/// were looked for within the short reach of a pair moving too fast to keep
/// them (bit 1 of the byte that says whether it touched). Version 6 added
/// the joint factorisations the next step may keep.
pub(crate) const FORMAT_VERSION: u32 = 6;
/// The oldest version this tether still reads.
const OLDEST_READABLE: u32 = 3;const HEADER_LEN: usize = 8 + 4 + 8 + 8;

/// FNV-1a, 64 bits: catches every single-byte change and almost every other
/// corruption. Not a defence against deliberate forgery.
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    fnv1a_from(0xcbf2_9ce4_8422_2325, bytes)
}

/// FNV-1a continued from `hash` over `bytes`.
fn fnv1a_from(mut hash: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}

/// A snapshot's checksum: of the format version and the payload from
/// version 5 on (a changed version could name a layout that reads the same
/// bytes another way), of the payload alone before.
fn checksum(version: u32, payload: &[u8]) -> u64 {
    if version >= 5 {
        fnv1a_from(fnv1a(&version.to_le_bytes()), payload)
    } else {
        fnv1a(payload)
    }
}

fn bad(why: impl Into<String>) -> Error {
    Error::BadSnapshot(why.into())
}

struct Writer(Vec<u8>);

impl Writer {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }
    fn vec3(&mut self, v: Vec3) {
        v.to_array().iter().for_each(|&x| self.f32(x));
    }
    fn quat(&mut self, q: Quat) {
        q.to_array().iter().for_each(|&x| self.f32(x));
    }
    fn handle(&mut self, h: BodyHandle) {
        self.u32(h.index);
        self.u32(h.generation);
    }
    fn slots(&mut self, s: &Slots) {
        self.u32(s.slots.len() as u32);
        for slot in &s.slots {
            self.u32(slot.generation);
            self.u32(slot.dense.map_or(u32::MAX, |d| d));
        }
        self.u32(s.free.len() as u32);
        s.free.iter().for_each(|&f| self.u32(f));
    }
}

struct Reader<'a>(&'a [u8]);

fn truncated() -> Error {
    Error::BadSnapshot("truncated".into())
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], Error> {
        if self.0.len() < n {
            return Err(truncated());
        }
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Ok(head)
    }
    fn u8(&mut self) -> Result<u8, Error> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> Result<u32, Error> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().map_err(|_| truncated())?))
    }
    fn u64(&mut self) -> Result<u64, Error> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().map_err(|_| truncated())?))
    }
    fn f32(&mut self) -> Result<f32, Error> {
        Ok(f32::from_bits(self.u32()?))
    }
    fn vec3(&mut self) -> Result<Vec3, Error> {
        Ok(Vec3::new(self.f32()?, self.f32()?, self.f32()?))
    }
    fn quat(&mut self) -> Result<Quat, Error> {
        Ok(Quat::from_xyzw(self.f32()?, self.f32()?, self.f32()?, self.f32()?))
    }
    fn handle(&mut self, world: u32) -> Result<BodyHandle, Error> {
        Ok(BodyHandle { index: self.u32()?, generation: self.u32()?, world })
    }
    /// A length prefix, refused when it cannot fit in what is left (each
    /// element takes at least `min_size` bytes).
    fn len(&mut self, min_size: usize) -> Result<usize, Error> {
        let n = self.u32()? as usize;
        if n.saturating_mul(min_size) > self.0.len() {
            return Err(truncated());
        }
        Ok(n)
    }
    fn slots(&mut self) -> Result<Slots, Error> {
        let n = self.len(8)?;
        let mut slots = Vec::with_capacity(n);
        for _ in 0..n {
            let generation = self.u32()?;
            let dense = self.u32()?;
            slots.push(Slot { generation, dense: (dense != u32::MAX).then_some(dense) });
        }
        let n = self.len(4)?;
        let free = (0..n).map(|_| self.u32()).collect::<Result<_, _>>()?;
        Ok(Slots { slots, free })
    }
}

fn write_config(w: &mut Writer, c: &WorldConfig) {
    w.vec3(c.gravity);
    w.u32(c.substeps);
    w.u32(c.iterations);
    w.u32(c.relax_iterations);
    for v in [
        c.contact_hertz,
        c.contact_damping_ratio,
        c.joint_hertz,
        c.joint_damping_ratio,
        c.max_contact_push_speed,
        c.restitution_threshold,
        c.linear_slop,
        c.contact_margin,
        c.max_linear_speed,
    ] {
        w.f32(v);
    }
    w.u8(c.warm_starting as u8);
    w.u8(c.direct_joints as u8);
    w.u8(c.sleeping as u8);
    w.f32(c.sleep_speed);
    w.f32(c.sleep_time);
}

fn read_config(r: &mut Reader, version: u32) -> Result<WorldConfig, Error> {
    let mut c = WorldConfig {
        gravity: r.vec3()?,
        substeps: r.u32()?,
        iterations: r.u32()?,
        relax_iterations: r.u32()?,
        contact_hertz: r.f32()?,
        contact_damping_ratio: r.f32()?,
        joint_hertz: r.f32()?,
        joint_damping_ratio: r.f32()?,
        max_contact_push_speed: r.f32()?,
        restitution_threshold: r.f32()?,
        linear_slop: r.f32()?,
        contact_margin: r.f32()?,
        max_linear_speed: r.f32()?,
        warm_starting: r.u8()? != 0,
        direct_joints: r.u8()? != 0,
        ..WorldConfig::default()
    };
    if version >= 4 {
        c.sleeping = r.u8()? != 0;
        c.sleep_speed = r.f32()?;
        c.sleep_time = r.f32()?;
    } else {
        // Worlds of version 3 never slept: they go on as they would have.
        c.sleeping = false;
    }
    Ok(c)
}

fn write_body(w: &mut Writer, b: &Body) {
    w.u32(b.slot);
    w.u8(match b.kind {
        BodyKind::Dynamic => 0,
        BodyKind::Fixed => 1,
        BodyKind::Kinematic => 2,
    });
    match &b.shape {
        Shape::Sphere { radius } => {
            w.u8(0);
            w.f32(*radius);
        }
        Shape::Cuboid { half_extents } => {
            w.u8(1);
            w.vec3(*half_extents);
        }
        Shape::Plane { normal } => {
            w.u8(2);
            w.vec3(*normal);
        }
        Shape::Capsule { radius, half_height } => {
            w.u8(3);
            w.f32(*radius);
            w.f32(*half_height);
        }
        Shape::ConvexHull { points } => {
            w.u8(4);
            w.u32(points.len() as u32);
            points.iter().for_each(|&p| w.vec3(p));
        }
        Shape::TriMesh { vertices, triangles, two_sided } => {
            w.u8(5);
            w.u32(vertices.len() as u32);
            vertices.iter().for_each(|&p| w.vec3(p));
            w.u32(triangles.len() as u32);
            triangles.iter().flatten().for_each(|&i| w.u32(i));
            w.u8(*two_sided as u8);
        }
        Shape::HeightField { heights, rows, cols, scale } => {
            w.u8(6);
            w.u32(*rows as u32);
            w.u32(*cols as u32);
            w.u32(heights.len() as u32);
            heights.iter().for_each(|&h| w.f32(h));
            w.vec3(*scale);
        }
    }
    match b.mass_spec {
        MassSpec::Density(d) => {
            w.u8(0);
            w.f32(d);
        }
        MassSpec::Mass(m) => {
            w.u8(1);
            w.f32(m);
        }
    }
    w.vec3(b.center);
    w.quat(b.rotation);
    w.vec3(b.linear_velocity);
    w.vec3(b.angular_velocity);
    for v in [b.friction, b.restitution, b.linear_damping, b.angular_damping, b.gravity_scale] {
        w.f32(v);
    }
    w.u32(b.filter.groups);
    w.u32(b.filter.mask);
    w.u8(b.sensor as u8);
    w.vec3(b.force);
    w.vec3(b.torque);
    match b.target {
        Some((p, q)) => {
            w.u8(1);
            w.vec3(p);
            w.quat(q);
        }
        None => w.u8(0),
    }
    w.u8(b.asleep as u8);
    w.f32(b.sleep_time);
}

fn read_body(r: &mut Reader, version: u32) -> Result<Body, Error> {
    let slot = r.u32()?;
    let kind = match r.u8()? {
        0 => BodyKind::Dynamic,
        1 => BodyKind::Fixed,
        2 => BodyKind::Kinematic,
        k => return Err(Error::BadSnapshot(format!("unknown body kind {k}"))),
    };
    let shape = match r.u8()? {
        0 => Shape::Sphere { radius: r.f32()? },
        1 => Shape::Cuboid { half_extents: r.vec3()? },
        2 => Shape::Plane { normal: r.vec3()? },
        3 => Shape::Capsule { radius: r.f32()?, half_height: r.f32()? },
        4 => {
            let n = r.len(12)?;
            Shape::ConvexHull { points: (0..n).map(|_| r.vec3()).collect::<Result<_, _>>()? }
        }
        5 => {
            let n = r.len(12)?;
            let vertices = (0..n).map(|_| r.vec3()).collect::<Result<_, _>>()?;
            let n = r.len(12)?;
            let triangles = (0..n).map(|_| Ok([r.u32()?, r.u32()?, r.u32()?])).collect::<Result<_, Error>>()?;
            let two_sided = match r.u8()? {
                0 => false,
                1 => true,
                k => return Err(bad(format!("mesh sidedness {k} is neither 0 (one-sided) nor 1 (two-sided)"))),
            };
            Shape::TriMesh { vertices, triangles, two_sided }
        }
        6 => {
            let rows = r.u32()? as usize;
            let cols = r.u32()? as usize;
            let n = r.len(4)?;
            let heights = (0..n).map(|_| r.f32()).collect::<Result<_, _>>()?;
            Shape::HeightField { heights, rows, cols, scale: r.vec3()? }
        }
        k => return Err(Error::BadSnapshot(format!("unknown shape {k}"))),
    };
    let mass = match r.u8()? {
        0 => MassSpec::Density(r.f32()?),
        1 => MassSpec::Mass(r.f32()?),
        k => return Err(Error::BadSnapshot(format!("unknown mass kind {k}"))),
    };
    let center = r.vec3()?;
    let rotation = r.quat()?;
    let linear_velocity = r.vec3()?;
    let angular_velocity = r.vec3()?;
    let mut desc = BodyDesc::dynamic(shape);
    desc.kind = kind;
    desc.mass = mass;
    desc.rotation = rotation;
    desc.linear_velocity = linear_velocity;
    desc.angular_velocity = angular_velocity;
    desc.friction = r.f32()?;
    desc.restitution = r.f32()?;
    desc.linear_damping = r.f32()?;
    desc.angular_damping = r.f32()?;
    desc.gravity_scale = r.f32()?;
    let (mut force, mut torque, mut target, mut asleep, mut sleep_time) = (Vec3::ZERO, Vec3::ZERO, None, false, 0.0);
    if version >= 4 {
        desc.filter = CollisionFilter::new(r.u32()?, r.u32()?);
        desc.sensor = match r.u8()? {
            0 => false,
            1 => true,
            k => return Err(bad(format!("body in slot {slot}: sensor flag {k} is neither 0 nor 1"))),
        };
        force = r.vec3()?;
        torque = r.vec3()?;
        target = match r.u8()? {
            0 => None,
            1 => Some((r.vec3()?, r.quat()?)),
            k => return Err(bad(format!("body in slot {slot}: target tag {k} is neither 0 nor 1"))),
        };
        asleep = match r.u8()? {
            0 => false,
            1 => true,
            k => return Err(bad(format!("body in slot {slot}: sleep flag {k} is neither 0 nor 1"))),
        };
        sleep_time = r.f32()?;
    }
    // Rebuild derived data with the same code that made it, then restore
    // the exact state bits.
    let mut body = Body::from_desc(&desc, slot).map_err(|e| bad(format!("body in slot {slot}: {e}")))?;
    body.center = center;
    body.rotation = rotation;
    body.linear_velocity = linear_velocity;
    body.angular_velocity = angular_velocity;
    if let Some(reason) = body_out_of_bounds(&body) {
        return Err(bad(format!("body in slot {slot}: its pose or velocity is out of bounds ({reason:?})")));
    }
    let fail = |what: &str| Err(bad(format!("body in slot {slot}: {what}")));
    let force_ok = |v: Vec3| v.is_finite() && v.as_dvec3().length() <= f64::from(MAX_FORCE);
    if !(force_ok(force) && force_ok(torque)) {
        return fail("its pending force or torque is not finite and within the limits");
    }
    if kind != BodyKind::Dynamic && (force != Vec3::ZERO || torque != Vec3::ZERO) {
        return fail("only a dynamic body carries a force");
    }
    if let Some((p, q)) = target {
        let unit = q.is_finite() && (q.length() - 1.0).abs() <= 1e-3;
        if kind != BodyKind::Kinematic || !(p.is_finite() && p.abs().max_element() <= MAX_COORDINATE) || !unit {
            return fail("its next pose is not a kinematic body's pose within the limits");
        }
    }
    if asleep && (kind != BodyKind::Dynamic || linear_velocity != Vec3::ZERO || angular_velocity != Vec3::ZERO) {
        return fail("only a dynamic body at rest can sleep");
    }
    if !(sleep_time.is_finite() && sleep_time >= 0.0) {
        return fail("its rest time is not a finite number >= 0");
    }
    body.force = force;
    body.torque = torque;
    body.target = target;
    body.asleep = asleep;
    body.sleep_time = sleep_time;
    Ok(body)
}

fn write_range(w: &mut Writer, range: Option<(f32, f32)>) {
    match range {
        Some((lo, hi)) => {
            w.u8(1);
            w.f32(lo);
            w.f32(hi);
        }
        None => w.u8(0),
    }
}

fn read_range(r: &mut Reader) -> Result<Option<(f32, f32)>, Error> {
    Ok(match r.u8()? {
        0 => None,
        1 => Some((r.f32()?, r.f32()?)),
        k => return Err(bad(format!("joint range tag {k} is neither 0 (none) nor 1"))),
    })
}

fn write_motor(w: &mut Writer, motor: Option<Motor>) {
    match motor {
        Some(m) => {
            w.u8(1);
            for x in [m.target_position, m.target_velocity, m.stiffness, m.damping, m.max_force] {
                w.f32(x);
            }
        }
        None => w.u8(0),
    }
}

fn read_motor(r: &mut Reader) -> Result<Option<Motor>, Error> {
    Ok(match r.u8()? {
        0 => None,
        1 => Some(Motor {
            target_position: r.f32()?,
            target_velocity: r.f32()?,
            stiffness: r.f32()?,
            damping: r.f32()?,
            max_force: r.f32()?,
        }),
        k => return Err(bad(format!("joint motor tag {k} is neither 0 (none) nor 1"))),
    })
}

fn write_joint(w: &mut Writer, j: &Joint) {
    w.u32(j.slot);
    match j.body_a {
        Some(h) => {
            w.u8(1);
            w.handle(h);
        }
        None => w.u8(0),
    }
    w.handle(j.body_b);
    w.vec3(j.local_anchor_a);
    w.vec3(j.local_anchor_b);
    w.quat(j.frame_a);
    w.quat(j.frame_b);
    w.u8(j.collide_connected as u8);
    match j.kind {
        JointKind::Distance { length, softness, drive_rate } => {
            w.u8(0);
            w.f32(length);
            match softness {
                Softness::Rigid => w.u8(0),
                Softness::Spring { hertz, damping_ratio } => {
                    w.u8(1);
                    w.f32(hertz);
                    w.f32(damping_ratio);
                }
            }
            w.f32(drive_rate);
        }
        JointKind::Ball { swing, twist } => {
            w.u8(1);
            write_range(w, swing.map(|s| (s, s)));
            write_range(w, twist);
        }
        JointKind::Hinge { limits, motor } => {
            w.u8(2);
            write_range(w, limits);
            write_motor(w, motor);
        }
        JointKind::Slider { limits, motor } => {
            w.u8(3);
            write_range(w, limits);
            write_motor(w, motor);
        }
        JointKind::Fixed => w.u8(4),
    }
    j.impulse.iter().for_each(|&x| w.f32(x));
    w.vec3(j.step_impulse.0);
    w.vec3(j.step_impulse.1);
}

fn read_joint(r: &mut Reader, world: u32) -> Result<Joint, Error> {
    let slot = r.u32()?;
    let body_a = match r.u8()? {
        0 => None,
        1 => Some(r.handle(world)?),
        k => return Err(bad(format!("joint body A tag {k} is neither 0 (world) nor 1 (body)"))),
    };
    let body_b = r.handle(world)?;
    let local_anchor_a = r.vec3()?;
    let local_anchor_b = r.vec3()?;
    let frame_a = r.quat()?;
    let frame_b = r.quat()?;
    let collide_connected = r.u8()? != 0;
    let kind = match r.u8()? {
        0 => {
            let length = r.f32()?;
            let softness = match r.u8()? {
                0 => Softness::Rigid,
                1 => Softness::Spring { hertz: r.f32()?, damping_ratio: r.f32()? },
                k => return Err(bad(format!("unknown joint softness {k}"))),
            };
            JointKind::Distance { length, softness, drive_rate: r.f32()? }
        }
        1 => JointKind::Ball { swing: read_range(r)?.map(|(s, _)| s), twist: read_range(r)? },
        2 => JointKind::Hinge { limits: read_range(r)?, motor: read_motor(r)? },
        3 => JointKind::Slider { limits: read_range(r)?, motor: read_motor(r)? },
        4 => JointKind::Fixed,
        k => return Err(Error::BadSnapshot(format!("unknown joint kind {k}"))),
    };
    let mut impulse = [0.0; 6];
    for x in &mut impulse {
        *x = r.f32()?;
    }
    let step_impulse = (r.vec3()?, r.vec3()?);
    Ok(Joint { slot, body_a, body_b, local_anchor_a, local_anchor_b, frame_a, frame_b, collide_connected, kind, impulse, step_impulse })
}

/// A row's kind: 0 off (nothing follows), 1 locked, 2 limit, 3 motor.
fn write_row(w: &mut Writer, row: &JointRow) {
    let tag = match row.kind {
        RowKind::Off => 0,
        RowKind::Locked => 1,
        RowKind::Limit => 2,
        RowKind::Motor { .. } => 3,
    };
    w.u8(tag);
    if tag == 0 {
        return;
    }
    w.vec3(row.lin);
    w.vec3(row.ang_a);
    w.vec3(row.ang_b);
    w.f32(row.c);
    if let RowKind::Motor { gamma, beta, target, damping_share, target_velocity, max, servo } = row.kind {
        [gamma, beta, target, damping_share, target_velocity, max].into_iter().for_each(|x| w.f32(x));
        w.u8(u8::from(servo));
    }
}

fn read_row(r: &mut Reader, what: &dyn Fn() -> String) -> Result<JointRow, Error> {
    let tag = r.u8()?;
    if tag == 0 {
        return Ok(JointRow::default());
    }
    let (lin, ang_a, ang_b, c) = (r.vec3()?, r.vec3()?, r.vec3()?, r.f32()?);
    let values = lin.to_array().into_iter().chain(ang_a.to_array()).chain(ang_b.to_array()).chain([c]);
    // Finite is all a step guarantees (a limit's distance inside it is as
    // large as its range); a row that does not fit the poses is measured
    // stale and factored again by the first step.
    if values.into_iter().any(|x| !x.is_finite()) {
        return Err(bad(format!("{}: a Jacobian entry or error is not finite", what())));
    }
    let kind = match tag {
        1 => RowKind::Locked,
        2 => RowKind::Limit,
        3 => {
            let (gamma, beta, target, damping_share, target_velocity, max) = (r.f32()?, r.f32()?, r.f32()?, r.f32()?, r.f32()?, r.f32()?);
            let servo = match r.u8()? {
                0 => false,
                1 => true,
                k => return Err(bad(format!("{}: the motor's servo flag {k} is neither 0 nor 1", what()))),
            };
            // The compliance and the bound may be infinite (a motor without
            // a force limit), not negative.
            if [beta, target, damping_share, target_velocity].iter().any(|x| !x.is_finite()) || !(gamma >= 0.0 && max >= 0.0) {
                return Err(bad(format!("{}: a motor term is not finite, or its compliance or bound is negative or NaN", what())));
            }
            RowKind::Motor { gamma, beta, target, damping_share, target_velocity, max, servo }
        }
        k => return Err(bad(format!("{}: row kind {k} is not 0 to 3 (off, locked, limit, motor)", what()))),
    };
    Ok(JointRow { lin, ang_a, ang_b, c, kind })
}

/// The direct solver's factorisations the next step may keep (version 6):
/// per node its joint, group and three rows, then per moving body its index,
/// inverse mass and world inverse inertia as factored.
fn write_kept(w: &mut Writer, kept: &KeptFactors) {
    w.u32(kept.nodes.len() as u32);
    for (joint, group, rows) in &kept.nodes {
        w.u32(*joint);
        w.u8(*group);
        rows.iter().for_each(|row| write_row(w, row));
    }
    w.u32(kept.bodies.len() as u32);
    for &(body, inv_mass, inv_i) in &kept.bodies {
        w.u32(body);
        w.f32(inv_mass);
        inv_i.to_cols_array().into_iter().for_each(|x| w.f32(x));
    }
}

/// Whether some key comes more than once.
fn repeats<T: Ord>(keys: impl Iterator<Item = T>) -> bool {
    let mut keys: Vec<T> = keys.collect();
    keys.sort_unstable();
    keys.windows(2).any(|w| w[0] == w[1])
}

fn read_kept(r: &mut Reader, world: &World) -> Result<KeptFactors, Error> {
    let mut kept = KeptFactors::default();
    let n = r.len(8)?;
    for k in 0..n {
        let (joint, group) = (r.u32()?, r.u8()?);
        let what = || format!("kept factorisation node {k} (joint {joint}, rows {group})");
        if joint as usize >= world.joints.len() || group > 1 {
            return Err(bad(format!("{}: no such joint or group of rows ({} joints, groups 0 and 1)", what(), world.joints.len())));
        }
        let rows = [read_row(r, &what)?, read_row(r, &what)?, read_row(r, &what)?];
        kept.nodes.push((joint, group, rows));
    }
    if repeats(kept.nodes.iter().map(|n| (n.0, n.1))) {
        return Err(bad("a kept factorisation names a joint's rows twice"));
    }
    let n = r.len(44)?;
    for _ in 0..n {
        let body = r.u32()?;
        let inv_mass = r.f32()?;
        let mut inv_i = [0.0f32; 9];
        for x in &mut inv_i {
            *x = r.f32()?;
        }
        if !world.bodies.get(body as usize).is_some_and(Body::is_dynamic) {
            return Err(bad(format!("kept factorisation body {body} is not a dynamic body of the world")));
        }
        if !(inv_mass.is_finite() && inv_mass > 0.0) || inv_i.iter().any(|x| !x.is_finite()) {
            return Err(bad(format!("kept factorisation body {body}: its inverse mass is not finite and positive, or its inverse inertia not finite")));
        }
        kept.bodies.push((body, inv_mass, Mat3::from_cols_array(&inv_i)));
    }
    if repeats(kept.bodies.iter().map(|b| b.0)) {
        return Err(bad("a kept factorisation names a body twice"));
    }
    Ok(kept)
}

impl World {
    /// The world's complete state as bytes (see [`World::restore`]). A world
    /// and its copies give equal bytes for equal states: bodies and joints
    /// removed since the last step are left out exactly as the next step
    /// would drop them. The bytes include the world's identity (bytes 28..32),
    /// so two worlds built alike but separately differ there.
    pub fn snapshot(&self) -> Vec<u8> {
        if self.needs_compaction() {
            let mut compact = self.clone();
            compact.compact();
            return compact.snapshot();
        }
        let mut w = Writer(Vec::with_capacity(HEADER_LEN + 64 + self.bodies.len() * 96));
        w.0.extend_from_slice(MAGIC);
        w.u32(FORMAT_VERSION);
        w.u64(0); // payload length, filled in below
        w.u64(0); // checksum, filled in below
        w.u32(self.id);
        write_config(&mut w, &self.config);
        w.u64(self.time.to_bits());
        w.slots(&self.body_slots);
        w.u32(self.bodies.len() as u32);
        self.bodies.iter().for_each(|b| write_body(&mut w, b));
        w.slots(&self.joint_slots);
        w.u32(self.joints.len() as u32);
        self.joints.iter().for_each(|j| write_joint(&mut w, j));
        w.u32(self.contacts.manifolds.len() as u32);
        for m in &self.contacts.manifolds {
            w.u32(m.a);
            w.u32(m.b);
            w.vec3(m.normal);
            w.vec3(m.local_normal);
            w.vec3(m.rel_position);
            w.quat(m.rel_rotation);
            w.u32(m.first);
            w.u32(m.count);
            w.u32(m.subshape);
            w.u8(u8::from(m.touching) | (u8::from(m.short) << 1));
        }
        w.u32(self.contacts.points.len() as u32);
        for p in &self.contacts.points {
            w.vec3(p.point_a);
            w.vec3(p.point_b);
            w.f32(p.separation);
            w.u64(p.key);
            w.vec3(p.local_a);
            w.vec3(p.local_b);
            w.f32(p.normal_impulse);
            w.vec3(p.tangent_impulse);
            w.f32(p.step_impulse);
        }
        w.u32(self.overlaps.pairs.len() as u32);
        for &(a, b) in &self.overlaps.pairs {
            w.u32(a);
            w.u32(b);
        }
        w.u32(self.pending_events.len() as u32);
        for e in &self.pending_events {
            w.u8(match e.kind {
                ContactEventKind::Begin => 0,
                ContactEventKind::End => 1,
            });
            w.handle(e.body_a);
            w.handle(e.body_b);
            w.u8(e.sensor as u8);
            w.f32(e.impulse);
        }
        write_kept(&mut w, &self.kept_factors().unwrap_or_default());
        let mut bytes = w.0;
        let payload_len = (bytes.len() - HEADER_LEN) as u64;
        let checksum = checksum(FORMAT_VERSION, &bytes[HEADER_LEN..]);
        bytes[12..20].copy_from_slice(&payload_len.to_le_bytes());
        bytes[20..28].copy_from_slice(&checksum.to_le_bytes());
        bytes
    }

    /// Rebuilds a world from [`World::snapshot`] bytes. Stepping it gives
    /// bit-identical results to stepping the original, and it keeps the
    /// original's identity, so the original's handles name its bodies.
    ///
    /// Refused with [`Error::BadSnapshot`] naming the problem: a blob that is
    /// not a snapshot, of another format version, cut short or extended,
    /// whose checksum does not match, or whose values or indices are not a
    /// state a world can be in (out-of-range poses, velocities or impulses,
    /// slot tables, free lists or contact indices that disagree).
    pub fn restore(bytes: &[u8]) -> Result<World, Error> {
        let (version, payload) = check_header(bytes)?;
        let mut r = Reader(payload);
        let id = r.u32()?;
        let config = read_config(&mut r, version)?;
        config.validate().map_err(|e| bad(format!("config: {e}")))?;
        let time = f64::from_bits(r.u64()?);
        if !(time.is_finite() && time >= 0.0) {
            return Err(bad(format!("time {time} is not a finite number >= 0")));
        }
        let mut world = World::from_parts(id, config, time);
        world.body_slots = r.slots()?;
        let n = r.len(8)?;
        world.bodies = (0..n).map(|_| read_body(&mut r, version)).collect::<Result<_, _>>()?;
        world.joint_slots = r.slots()?;
        let n = r.len(8)?;
        world.joints = (0..n).map(|_| read_joint(&mut r, id)).collect::<Result<_, _>>()?;
        let v4 = version >= 4;
        let n = r.len(72)?;
        let mut touching = Vec::with_capacity(n);
        for _ in 0..n {
            let (a, b) = (r.u32()?, r.u32()?);
            let (normal, local_normal, rel_position, rel_rotation) = (r.vec3()?, r.vec3()?, r.vec3()?, r.quat()?);
            let (first, count, subshape) = (r.u32()?, r.u32()?, r.u32()?);
            // Bit 0: it touched (version 4 on; any non-zero in 4); bit 1: its
            // points were found within the short reach (5 on).
            let flags = if v4 { r.u8()? } else { 0 };
            if version >= 5 && flags > 3 {
                let k = world.contacts.manifolds.len();
                return Err(bad(format!("manifold {k}'s flags {flags} are not below 4 (1 touched, 2 short reach)")));
            }
            let short = version >= 5 && flags & 2 != 0;
            world.contacts.manifolds.push(Manifold {
                a,
                b,
                normal,
                local_normal,
                rel_position,
                rel_rotation,
                first,
                count,
                subshape,
                short,
                touching: false,
                was_touching: false,
            });
            touching.push(v4.then_some(if version >= 5 { flags & 1 != 0 } else { flags != 0 }));
        }
        let n = r.len(76)?;
        for _ in 0..n {
            world.contacts.points.push(ManifoldPoint {
                point_a: r.vec3()?,
                point_b: r.vec3()?,
                separation: r.f32()?,
                key: r.u64()?,
                local_a: r.vec3()?,
                local_b: r.vec3()?,
                normal_impulse: r.f32()?,
                tangent_impulse: r.vec3()?,
                step_impulse: if v4 { r.f32()? } else { 0.0 },
            });
        }
        if v4 {
            let n = r.len(8)?;
            world.overlaps.pairs = (0..n).map(|_| Ok((r.u32()?, r.u32()?))).collect::<Result<_, Error>>()?;
            let n = r.len(22)?;
            for _ in 0..n {
                let kind = match r.u8()? {
                    0 => ContactEventKind::Begin,
                    1 => ContactEventKind::End,
                    k => return Err(bad(format!("event kind {k} is neither 0 (begin) nor 1 (end)"))),
                };
                let body_a = r.handle(id)?;
                let body_b = r.handle(id)?;
                let sensor = r.u8()? != 0;
                let impulse = r.f32()?;
                if !(impulse.is_finite() && (0.0..=MAX_IMPULSE).contains(&impulse)) {
                    return Err(bad(format!("an event's impulse {impulse} is not in [0, {MAX_IMPULSE:e}]")));
                }
                world.pending_events.push(ContactEvent { kind, body_a, body_b, sensor, impulse });
            }
        }
        let kept = if version >= 6 { Some(read_kept(&mut r, &world)?) } else { None };
        if !r.0.is_empty() {
            let last = if version >= 6 { "kept factorisation" } else if v4 { "event" } else { "contact point" };
            return Err(bad(format!("{} bytes after the last {last}", r.0.len())));
        }
        check_slots("body", &world.body_slots, world.bodies.iter().map(|b| b.slot))?;
        check_slots("joint", &world.joint_slots, world.joints.iter().map(|j| j.slot))?;
        for b in &mut world.bodies {
            b.generation = world.body_slots.slots[b.slot as usize].generation;
        }
        world.check_joints()?;
        world.check_contacts()?;
        world.check_overlaps()?;
        for (k, t) in touching.into_iter().enumerate() {
            // Version 3 did not say: a point that overlapped or pushed touched.
            let m = world.contacts.manifolds[k];
            let t = t.unwrap_or_else(|| world.contacts.points_of(&m).iter().any(|p| p.separation <= 0.0 || p.normal_impulse > 0.0));
            world.contacts.manifolds[k].touching = t;
        }
        // A pair touches as a whole (a body on two triangles of a mesh).
        let manifolds = &mut world.contacts.manifolds;
        let mut start = 0;
        while start < manifolds.len() {
            let key = manifolds[start].key();
            let end = start + manifolds[start..].iter().take_while(|m| m.key() == key).count();
            let t = manifolds[start..end].iter().any(|m| m.touching);
            for m in &mut manifolds[start..end] {
                m.touching = t;
                m.was_touching = t;
            }
            start = end;
        }
        world.forces_pending = world.bodies.iter().any(|b| b.force != Vec3::ZERO || b.torque != Vec3::ZERO);
        let links: Vec<_> = world.joints.iter().map(|j| (j.slot, j.body_a, j.body_b, j.collide_connected)).collect();
        for (slot, body_a, body_b, collide_connected) in links {
            if let (Some(a), false) = (body_a, collide_connected) {
                *world.no_collide.entry((a.index.min(body_b.index), a.index.max(body_b.index))).or_insert(0) += 1;
            }
            let handle = world.joint_handle(slot);
            world.link_joint(handle, body_a, body_b);
        }
        world.rebuild_islands();
        if let Some(kept) = kept.filter(|k| !k.nodes.is_empty()) {
            world.set_restored_factors(kept);
        }
        Ok(world)
    }

    /// Refuses sensor overlaps the sensor pass could not have produced:
    /// sorted pairs of two distinct bodies.
    fn check_overlaps(&self) -> Result<(), Error> {
        let nb = self.bodies.len() as u32;
        let mut last = None;
        for (i, &(a, b)) in self.overlaps.pairs.iter().enumerate() {
            if !(a < b && b < nb) {
                return Err(bad(format!("sensor overlap {i}: bodies {a} and {b} are not two of the {nb} bodies in order")));
            }
            if last.is_some_and(|l| l >= (a, b)) {
                return Err(bad(format!("sensor overlap {i}: overlaps are not in order by body pair")));
            }
            // Neither may be a sensor now: a sensor made solid since the
            // last step ends its overlaps at the next.
            last = Some((a, b));
        }
        Ok(())
    }

    /// Refuses joints whose bodies are not in the snapshot or whose values
    /// [`World::add_joint`] or a step could not have produced.
    fn check_joints(&self) -> Result<(), Error> {
        for (i, j) in self.joints.iter().enumerate() {
            let fail = |what: String| Err(bad(format!("joint {i} (slot {}): {what}", j.slot)));
            let b = match self.dense(j.body_b) {
                Ok(b) => b,
                Err(_) => return fail(format!("body_b {:?} is not in the snapshot", j.body_b)),
            };
            let a = match j.body_a.map(|h| self.dense(h)).transpose() {
                Ok(a) => a,
                Err(_) => return fail(format!("body_a {:?} is not in the snapshot", j.body_a)),
            };
            if a == Some(b) {
                return fail("joins a body to itself".into());
            }
            if !self.bodies[b].is_dynamic() && a.is_none_or(|a| !self.bodies[a].is_dynamic()) {
                return fail("neither body is dynamic".into());
            }
            for (anchor, name) in [(j.local_anchor_a, "local_anchor_a"), (j.local_anchor_b, "local_anchor_b")] {
                if !(anchor.is_finite() && anchor.abs().max_element() <= MAX_COORDINATE) {
                    return fail(format!("{name} {anchor} is not a coordinate within ±{MAX_COORDINATE:e}"));
                }
            }
            let reach = a
                .map_or(Ok(()), |a| anchor_reach("local_anchor_a", &self.bodies[a], j.local_anchor_a))
                .and_then(|_| anchor_reach("local_anchor_b", &self.bodies[b], j.local_anchor_b));
            if let Err(e) = reach {
                return fail(e.to_string());
            }
            let impulse_ok = |x: f32| x.is_finite() && x.abs() <= MAX_IMPULSE;
            if let Some(x) = j.impulse.iter().find(|&&x| !impulse_ok(x)) {
                return fail(format!("impulse {x} is beyond ±{MAX_IMPULSE:e} N·s"));
            }
            for v in [j.step_impulse.0, j.step_impulse.1] {
                if !v.to_array().into_iter().all(impulse_ok) {
                    return fail(format!("step impulse {v} is beyond ±{MAX_IMPULSE:e} N·s"));
                }
            }
            for (q, name) in [(j.frame_a, "frame_a"), (j.frame_b, "frame_b")] {
                if !(q.is_finite() && (q.length() - 1.0).abs() < 1e-3) {
                    return fail(format!("{name} {q} is not a unit quaternion"));
                }
            }
            if let JointKind::Distance { length, drive_rate, .. } = j.kind {
                if !(length.is_finite() && length >= 0.0) {
                    return fail(format!("length {length} is not a finite number >= 0"));
                }
                if !(drive_rate.is_finite() && drive_rate.abs() <= MAX_SPEED) {
                    return fail(format!("drive rate {drive_rate} is beyond ±{MAX_SPEED:e} m/s"));
                }
            }
            if let Err(e) = j.kind.validate() {
                return fail(e.to_string());
            }
        }
        Ok(())
    }

    /// Refuses a contact cache whose indices or values the narrow phase
    /// could not have produced: manifolds between bodies that exist, in
    /// order by body pair (and, for a mesh or heightfield, by triangle),
    /// whose points tile the point list exactly.
    fn check_contacts(&self) -> Result<(), Error> {
        let nb = self.bodies.len() as u32;
        let mut next_point = 0u64;
        let mut last = None;
        for (i, m) in self.contacts.manifolds.iter().enumerate() {
            let fail = |what: String| Err(bad(format!("contact manifold {i}: {what}")));
            if m.a >= nb || m.b >= nb || m.a == m.b {
                return fail(format!("bodies {} and {} are not two of the {nb} bodies", m.a, m.b));
            }
            let pair = (m.a.min(m.b), m.a.max(m.b));
            if last.is_some_and(|last| last >= (pair, m.subshape)) {
                return fail("manifolds are not in order by body pair and triangle".into());
            }
            last = Some((pair, m.subshape));
            // Only a mesh or heightfield has triangles, and it is body A.
            let subshape_ok = match self.bodies[m.a as usize].shape.triangle_count() {
                Some(n) => (m.subshape as usize) < n,
                None => m.subshape == 0 && !self.bodies[m.b as usize].shape.is_composite(),
            };
            if !subshape_ok {
                return fail(format!("triangle {} is not one of body {}'s", m.subshape, m.a));
            }
            if u64::from(m.first) != next_point || m.count == 0 {
                return fail(format!("points {}..+{} do not follow the previous manifold's", m.first, m.count));
            }
            next_point += u64::from(m.count);
            if next_point > self.contacts.points.len() as u64 {
                return fail("points beyond the point list".into());
            }
            let unit = |v: Vec3| v.is_finite() && (v.length() - 1.0).abs() <= 1e-3;
            if !unit(m.normal) || !unit(m.local_normal) {
                return fail("normal is not a unit vector".into());
            }
            if !(m.rel_position.is_finite() && m.rel_position.abs().max_element() <= 4.0 * MAX_COORDINATE) {
                return fail("relative position is not finite and within range".into());
            }
            if !(m.rel_rotation.is_finite() && (m.rel_rotation.length() - 1.0).abs() <= 1e-3) {
                return fail("relative rotation is not a unit quaternion".into());
            }
        }
        if next_point != self.contacts.points.len() as u64 {
            return Err(bad(format!(
                "{} contact points belong to no manifold",
                self.contacts.points.len() as u64 - next_point
            )));
        }
        let impulse_ok = |x: f32| x.is_finite() && x.abs() <= MAX_IMPULSE;
        let range = 4.0 * MAX_COORDINATE;
        let near = |v: Vec3| v.is_finite() && v.abs().max_element() <= range;
        for (i, p) in self.contacts.points.iter().enumerate() {
            let ok = near(p.point_a)
                && near(p.point_b)
                && near(p.local_a)
                && near(p.local_b)
                && p.separation.is_finite()
                && p.separation.abs() <= range;
            if !ok {
                return Err(bad(format!("contact point {i}: a point or separation is not finite and within range")));
            }
            if !impulse_ok(p.normal_impulse)
                || !impulse_ok(p.step_impulse)
                || !p.tangent_impulse.to_array().into_iter().all(impulse_ok)
            {
                return Err(bad(format!("contact point {i}: impulse is not finite and within ±{MAX_IMPULSE:e} N·s")));
            }
        }
        Ok(())
    }
}

/// Checks the header and returns the format version and the payload.
fn check_header(bytes: &[u8]) -> Result<(u32, &[u8]), Error> {
    if bytes.len() < 8 {
        return Err(bad(format!("{} bytes are too short for a snapshot header", bytes.len())));
    }
    if &bytes[..8] == MAGIC_V1 {
        return Err(bad(format!(
            "format version 1 (an early tether without a checksum); this tether reads version {FORMAT_VERSION}"
        )));
    }
    if &bytes[..8] != MAGIC {
        return Err(bad("not a tether snapshot (its first 8 bytes are not the magic \"TETHERSN\")"));
    }
    if bytes.len() < HEADER_LEN {
        return Err(bad(format!("{} bytes are too short for a snapshot header", bytes.len())));
    }
    let u32_at = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().expect("4 bytes"));
    let u64_at = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"));
    let version = u32_at(8);
    if version > FORMAT_VERSION {
        return Err(bad(format!(
            "format version {version} was written by a newer tether; this one reads version {FORMAT_VERSION}"
        )));
    }
    if version < OLDEST_READABLE {
        return Err(bad(format!(
            "format version {version} is not readable; this tether reads versions {OLDEST_READABLE} to {FORMAT_VERSION}"
        )));
    }
    let payload = &bytes[HEADER_LEN..];
    let length = u64_at(12);
    if length != payload.len() as u64 {
        return Err(bad(format!("the header says {length} payload bytes, {} follow (cut short or extended)", payload.len())));
    }
    if checksum(version, payload) != u64_at(20) {
        return Err(bad("checksum mismatch: the bytes were changed after the snapshot was taken"));
    }
    Ok((version, payload))
}

/// Checks a slot table against the slots its objects claim, in dense order:
/// each object's slot points back at it, no other slot is occupied, and the
/// free list names each vacant slot exactly once.
fn check_slots(what: &str, slots: &Slots, owners: impl Iterator<Item = u32>) -> Result<(), Error> {
    let mut claimed = 0usize;
    for (i, slot) in owners.enumerate() {
        match slots.slots.get(slot as usize) {
            Some(s) if s.dense == Some(i as u32) => claimed += 1,
            Some(_) => return Err(bad(format!("{what} {i} claims slot {slot}, which does not point back at it"))),
            None => {
                return Err(bad(format!("{what} {i} claims slot {slot} of a table of {}", slots.slots.len())));
            }
        }
    }
    let occupied = slots.slots.iter().filter(|s| s.dense.is_some()).count();
    if occupied != claimed {
        return Err(bad(format!("{} {what} slots are occupied by no {what}", occupied - claimed)));
    }
    let mut listed = vec![false; slots.slots.len()];
    for (k, &f) in slots.free.iter().enumerate() {
        match slots.slots.get(f as usize) {
            None => {
                return Err(bad(format!(
                    "{what} free list entry {k} names slot {f} of a table of {}",
                    slots.slots.len()
                )))
            }
            Some(s) if s.dense.is_some() => {
                return Err(bad(format!("{what} free list entry {k} names slot {f}, which is occupied")))
            }
            Some(_) if listed[f as usize] => {
                return Err(bad(format!("{what} free list entry {k} names slot {f} a second time")))
            }
            Some(_) => listed[f as usize] = true,
        }
    }
    if slots.free.len() != slots.slots.len() - occupied {
        return Err(bad(format!(
            "{} vacant {what} slots are missing from the free list",
            slots.slots.len() - occupied - slots.free.len()
        )));
    }
    Ok(())
}
