//! Snapshots: the whole state of a world as bytes, and back. A restored world
//! steps on bit for bit like the original: poses, velocities, joints, and the
//! warm-starting impulses of the contact cache are stored exactly (f32 bit
//! patterns), and everything derived (colliders, masses, inertia) is rebuilt
//! by the same code from the same inputs.
//!
//! Format (little endian): magic `TETHERS1`, config, time, body slot table,
//! bodies, joint slot table, joints, contact manifolds and points.

use crate::body::Body;
use crate::collide::narrow::{Manifold, ManifoldPoint};
use crate::handle::{Slot, Slots};
use crate::joint::{Joint, JointKind, Softness};
use crate::{BodyDesc, BodyHandle, BodyKind, Error, MassSpec, Quat, Shape, Vec3, World, WorldConfig};

const MAGIC: &[u8; 8] = b"TETHERS1";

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
    fn handle(&mut self) -> Result<BodyHandle, Error> {
        Ok(BodyHandle { index: self.u32()?, generation: self.u32()? })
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
}

fn read_config(r: &mut Reader) -> Result<WorldConfig, Error> {
    Ok(WorldConfig {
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
    })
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
}

fn read_body(r: &mut Reader) -> Result<Body, Error> {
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
    // Rebuild derived data with the same code that made it, then restore
    // the exact state bits.
    let mut body = Body::from_desc(&desc, slot).map_err(|e| Error::BadSnapshot(format!("body: {e}")))?;
    if !center.is_finite() || !rotation.is_finite() || (rotation.length() - 1.0).abs() > 1e-3 {
        return Err(Error::BadSnapshot("body pose is not finite and unit".into()));
    }
    body.center = center;
    body.rotation = rotation;
    body.linear_velocity = linear_velocity;
    body.angular_velocity = angular_velocity;
    Ok(body)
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
    w.u8(j.collide_connected as u8);
    match j.kind {
        JointKind::Distance { length, softness, drive_rate, impulse } => {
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
            w.f32(impulse);
        }
        JointKind::Ball { impulse } => {
            w.u8(1);
            w.vec3(impulse);
        }
    }
}

fn read_joint(r: &mut Reader) -> Result<Joint, Error> {
    let slot = r.u32()?;
    let body_a = match r.u8()? {
        0 => None,
        _ => Some(r.handle()?),
    };
    let body_b = r.handle()?;
    let local_anchor_a = r.vec3()?;
    let local_anchor_b = r.vec3()?;
    let collide_connected = r.u8()? != 0;
    let kind = match r.u8()? {
        0 => {
            let length = r.f32()?;
            let softness = match r.u8()? {
                0 => Softness::Rigid,
                _ => Softness::Spring { hertz: r.f32()?, damping_ratio: r.f32()? },
            };
            JointKind::Distance { length, softness, drive_rate: r.f32()?, impulse: r.f32()? }
        }
        1 => JointKind::Ball { impulse: r.vec3()? },
        k => return Err(Error::BadSnapshot(format!("unknown joint kind {k}"))),
    };
    Ok(Joint { slot, body_a, body_b, local_anchor_a, local_anchor_b, collide_connected, kind })
}

impl World {
    /// The world's complete state as bytes (see [`World::restore`]).
    pub fn snapshot(&self) -> Vec<u8> {
        let mut w = Writer(Vec::with_capacity(64 + self.bodies.len() * 96));
        w.0.extend_from_slice(MAGIC);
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
        }
        w.0
    }

    /// Rebuilds a world from [`World::snapshot`] bytes. Stepping it gives
    /// bit-identical results to stepping the original.
    pub fn restore(bytes: &[u8]) -> Result<World, Error> {
        let mut r = Reader(bytes);
        if r.take(MAGIC.len())? != MAGIC {
            return Err(Error::BadSnapshot("not a tether snapshot".into()));
        }
        let config = read_config(&mut r)?;
        config.validate().map_err(|e| Error::BadSnapshot(format!("config: {e}")))?;
        let time = f64::from_bits(r.u64()?);
        let mut world = World::from_parts(config, time);
        world.body_slots = r.slots()?;
        let n = r.len(8)?;
        world.bodies = (0..n).map(|_| read_body(&mut r)).collect::<Result<_, _>>()?;
        world.joint_slots = r.slots()?;
        let n = r.len(8)?;
        world.joints = (0..n).map(|_| read_joint(&mut r)).collect::<Result<_, _>>()?;
        let n = r.len(68)?;
        for _ in 0..n {
            world.contacts.manifolds.push(Manifold {
                a: r.u32()?,
                b: r.u32()?,
                normal: r.vec3()?,
                local_normal: r.vec3()?,
                rel_position: r.vec3()?,
                rel_rotation: r.quat()?,
                first: r.u32()?,
                count: r.u32()?,
            });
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
            });
        }
        let finite = world.contacts.points.iter().all(|p| {
            p.point_a.is_finite() && p.point_b.is_finite() && p.separation.is_finite() && p.local_a.is_finite() && p.local_b.is_finite()
                && p.normal_impulse.is_finite() && p.tangent_impulse.is_finite()
        }) && world.contacts.manifolds.iter().all(|m| {
            m.normal.is_normalized() && m.local_normal.is_normalized() && m.rel_position.is_finite()
                && m.rel_rotation.is_normalized()
        })
            && world.joints.iter().all(|j| match j.kind {
                JointKind::Distance { length, drive_rate, impulse, .. } => {
                    length.is_finite() && length >= 0.0 && drive_rate.is_finite() && impulse.is_finite()
                }
                JointKind::Ball { impulse } => impulse.is_finite(),
            } && j.local_anchor_a.is_finite() && j.local_anchor_b.is_finite());
        if !finite || !time.is_finite() {
            return Err(Error::BadSnapshot("non-finite or malformed state".into()));
        }
        if !r.0.is_empty() {
            return Err(Error::BadSnapshot("trailing bytes".into()));
        }
        world.check_consistency()?;
        for j in &world.joints {
            if let (Some(a), false) = (j.body_a, j.collide_connected) {
                *world.no_collide.entry((a.index.min(j.body_b.index), a.index.max(j.body_b.index))).or_insert(0) += 1;
            }
        }
        Ok(world)
    }

    /// Refuses a decoded snapshot whose tables disagree, so a corrupt blob
    /// can never make a later call index out of bounds.
    fn check_consistency(&self) -> Result<(), Error> {
        let bad = |what: &str| Err(Error::BadSnapshot(format!("inconsistent {what}")));
        for (i, b) in self.bodies.iter().enumerate() {
            match self.body_slots.slots.get(b.slot as usize) {
                Some(s) if s.dense == Some(i as u32) => {}
                _ => return bad("body slots"),
            }
        }
        if self.body_slots.slots.iter().filter(|s| s.dense.is_some()).count() != self.bodies.len() {
            return bad("body slots");
        }
        for (i, j) in self.joints.iter().enumerate() {
            match self.joint_slots.slots.get(j.slot as usize) {
                Some(s) if s.dense == Some(i as u32) => {}
                _ => return bad("joint slots"),
            }
            if !self.contains_body(j.body_b) || j.body_a.is_some_and(|a| !self.contains_body(a)) {
                return bad("joint bodies");
            }
            let dynamic = |h: BodyHandle| self.dense(h).is_ok_and(|i| self.bodies[i].is_dynamic());
            if !dynamic(j.body_b) && !j.body_a.is_some_and(dynamic) {
                return bad("joint bodies");
            }
            if let JointKind::Distance { softness: Softness::Spring { hertz, damping_ratio }, .. } = j.kind {
                if !(hertz.is_finite() && hertz > 0.0 && damping_ratio.is_finite() && damping_ratio >= 0.0) {
                    return bad("joint spring");
                }
            }
        }
        if self.joint_slots.slots.iter().filter(|s| s.dense.is_some()).count() != self.joints.len() {
            return bad("joint slots");
        }
        let (nb, np) = (self.bodies.len() as u32, self.contacts.points.len() as u64);
        for m in &self.contacts.manifolds {
            if m.a >= nb || m.b >= nb || u64::from(m.first) + u64::from(m.count) > np {
                return bad("contacts");
            }
        }
        Ok(())
    }
}
