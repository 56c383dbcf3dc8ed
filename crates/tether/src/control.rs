//! What a game or a controller does to bodies between steps: forces,
//! torques and impulses, kinematic pose targets, collision filters and
//! sensors. Every call checks its input first and changes nothing when it
//! refuses; every call that changes how a body moves or what it touches
//! wakes what it affects (see [`sleep`](crate::World::sleep)).
//!
//! Everything is in the world frame. A force or torque acts over the next
//! step only (the step integrates `v += F/m · h` and `ω += I⁻¹τ · h` in each
//! substep, with gravity) and is cleared after it; an impulse changes the
//! velocity at once: `Δv = J/m`, `Δω = I⁻¹ (r × J)` with `r` from the centre
//! of mass to the point.

use crate::body::Body;
use crate::math::limits::{MAX_FORCE, MAX_IMPULSE, MAX_SPEED};
use crate::math::{coordinate, unit_quat};
use crate::{BodyHandle, BodyKind, CollisionFilter, Error, Quat, Vec3, World};

/// Refuses bodies that forces and impulses cannot move.
fn pushable(b: &Body, argument: &'static str) -> Result<(), Error> {
    match b.kind {
        BodyKind::Dynamic => Ok(()),
        BodyKind::Fixed => Err(Error::invalid(argument, "a fixed body cannot be pushed")),
        BodyKind::Kinematic => Err(Error::invalid(
            argument,
            "a kinematic body is not moved by forces: set its velocity or its next pose",
        )),
    }
}

/// A vector's length in f64 (forces near the limit overflow an f32 length).
fn length(v: Vec3) -> f64 {
    v.as_dvec3().length()
}

/// Checks a force-like vector: finite, of magnitude at most `max`.
fn bounded(argument: &'static str, v: Vec3, max: f32) -> Result<Vec3, Error> {
    if !(v.is_finite() && length(v) <= f64::from(max)) {
        return Err(Error::invalid(argument, format!("must be finite with magnitude at most {max:e}, got {v}")));
    }
    Ok(v)
}

/// The rotation vector `θ` (axis times angle, |θ| ≤ π) of a unit quaternion.
fn rotation_vector(q: Quat) -> Vec3 {
    let q = if q.w < 0.0 { -q } else { q };
    q.to_scaled_axis()
}

impl World {
    /// Adds a force (N, world frame) acting at `point` (a world point; `None`
    /// for the centre of mass) during the next step only. A force off the
    /// centre of mass adds the torque `(point − c) × force`. Forces add up
    /// until the step, which clears them. Refused for fixed and kinematic
    /// bodies, for a non-finite force or point, and when the body's total
    /// force or torque would exceed [`limits::MAX_FORCE`](crate::limits::MAX_FORCE).
    /// A non-zero force wakes the body's island and keeps it awake.
    ///
    /// ```
    /// use tether::{BodyDesc, Shape, Vec3, World, WorldConfig};
    /// let mut world = World::new(WorldConfig { gravity: Vec3::ZERO, ..WorldConfig::default() })?;
    /// let ball = world.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).mass(2.0))?;
    /// world.apply_force(ball, Vec3::new(4.0, 0.0, 0.0), None)?;
    /// world.step(0.5)?;
    /// // v = F t / m = 4 · 0.5 / 2
    /// assert!((world.body(ball)?.linear_velocity.x - 1.0).abs() < 1e-6);
    /// # Ok::<(), tether::Error>(())
    /// ```
    pub fn apply_force(&mut self, handle: BodyHandle, force: Vec3, point: Option<Vec3>) -> Result<(), Error> {
        let force = bounded("force", force, MAX_FORCE)?;
        let point = point.map(|p| coordinate("point", p)).transpose()?;
        let i = self.dense(handle)?;
        let b = &self.bodies[i];
        pushable(b, "force")?;
        let torque = point.map_or(Vec3::ZERO, |p| (p - b.center).cross(force));
        let (total_force, total_torque) = (b.force + force, b.torque + torque);
        if !(total_force.is_finite() && total_torque.is_finite() && length(total_force) <= f64::from(MAX_FORCE) && length(total_torque) <= f64::from(MAX_FORCE)) {
            return Err(Error::invalid(
                "force",
                format!("the body's total force and torque this step must stay within {MAX_FORCE:e}"),
            ));
        }
        if force != Vec3::ZERO {
            self.wake_dense(i);
            let b = &mut self.bodies[i];
            b.force = total_force;
            b.torque = total_torque;
            self.forces_pending = true;
        }
        Ok(())
    }

    /// Adds a torque (N·m, world frame) acting during the next step only.
    /// The same rules as [`World::apply_force`].
    pub fn apply_torque(&mut self, handle: BodyHandle, torque: Vec3) -> Result<(), Error> {
        let torque = bounded("torque", torque, MAX_FORCE)?;
        let i = self.dense(handle)?;
        let b = &self.bodies[i];
        pushable(b, "torque")?;
        let total = b.torque + torque;
        if !(total.is_finite() && length(total) <= f64::from(MAX_FORCE)) {
            return Err(Error::invalid("torque", format!("the body's total torque this step must stay within {MAX_FORCE:e}")));
        }
        if torque != Vec3::ZERO {
            self.wake_dense(i);
            self.bodies[i].torque = total;
            self.forces_pending = true;
        }
        Ok(())
    }

    /// The force and torque applied since the last step (world frame, the
    /// torque about the centre of mass), which the next step will use.
    pub fn applied_force(&self, handle: BodyHandle) -> Result<(Vec3, Vec3), Error> {
        let b = &self.bodies[self.dense(handle)?];
        Ok((b.force, b.torque))
    }

    /// Applies an impulse (N·s, world frame) at `point` (a world point;
    /// `None` for the centre of mass): the velocity changes at once by
    /// `J/m` and the angular velocity by `I⁻¹ ((point − c) × J)`. Refused for
    /// fixed and kinematic bodies, for a non-finite impulse or point, and
    /// when the result would exceed [`limits::MAX_SPEED`](crate::limits::MAX_SPEED).
    /// A non-zero impulse wakes the body's island.
    pub fn apply_impulse(&mut self, handle: BodyHandle, impulse: Vec3, point: Option<Vec3>) -> Result<(), Error> {
        let impulse = bounded("impulse", impulse, MAX_IMPULSE)?;
        let point = point.map(|p| coordinate("point", p)).transpose()?;
        let i = self.dense(handle)?;
        let b = &self.bodies[i];
        pushable(b, "impulse")?;
        let v = b.linear_velocity + impulse * b.inv_mass;
        let w = match point {
            Some(p) => b.angular_velocity + b.inv_inertia_world() * (p - b.center).cross(impulse),
            None => b.angular_velocity,
        };
        self.set_pushed_velocity(i, v, w, "impulse")
    }

    /// Applies an angular impulse (N·m·s, world frame): the angular velocity
    /// changes at once by `I⁻¹ L`. The same rules as [`World::apply_impulse`].
    pub fn apply_angular_impulse(&mut self, handle: BodyHandle, impulse: Vec3) -> Result<(), Error> {
        let impulse = bounded("impulse", impulse, MAX_IMPULSE)?;
        let i = self.dense(handle)?;
        let b = &self.bodies[i];
        pushable(b, "impulse")?;
        let w = b.angular_velocity + b.inv_inertia_world() * impulse;
        self.set_pushed_velocity(i, b.linear_velocity, w, "impulse")
    }

    /// Writes an impulse's result, if it is within the limits.
    fn set_pushed_velocity(&mut self, i: usize, v: Vec3, w: Vec3, argument: &'static str) -> Result<(), Error> {
        if !(v.is_finite() && w.is_finite() && v.length() <= MAX_SPEED && w.length() <= MAX_SPEED) {
            return Err(Error::invalid(
                argument,
                format!("it would give the body a velocity of {v} m/s and {w} rad/s, beyond ±{MAX_SPEED:e}"),
            ));
        }
        let b = &self.bodies[i];
        if v != b.linear_velocity || w != b.angular_velocity {
            self.wake_dense(i);
            let b = &mut self.bodies[i];
            b.linear_velocity = v;
            b.angular_velocity = w;
            b.sleep_time = 0.0;
        }
        Ok(())
    }

    /// Gives a kinematic body the pose (origin `position`, and `rotation`, or
    /// its current rotation when `None`) it must reach at the end of the
    /// next step. That step moves it there at the linear and angular
    /// velocity that takes it there in `dt`, pushing what it meets on the
    /// way, and leaves it there at rest (call this every step to drive it
    /// along a path). A target further than
    /// [`limits::MAX_SPEED`](crate::limits::MAX_SPEED) × `dt` is reached by a
    /// teleport instead, pushing nothing. Refused for dynamic and fixed
    /// bodies.
    pub fn set_next_pose(&mut self, handle: BodyHandle, position: Vec3, rotation: Option<Quat>) -> Result<(), Error> {
        let position = coordinate("position", position)?;
        let rotation = rotation.map(|q| unit_quat("rotation", q)).transpose()?;
        let i = self.dense(handle)?;
        let b = &mut self.bodies[i];
        if b.kind != BodyKind::Kinematic {
            return Err(Error::invalid(
                "position",
                "only a kinematic body takes a next pose (teleport others with set_position)",
            ));
        }
        b.target = Some((position, rotation.unwrap_or(b.rotation)));
        Ok(())
    }

    /// The pose a kinematic body was told to reach in the next step, if any.
    pub fn next_pose(&self, handle: BodyHandle) -> Result<Option<(Vec3, Quat)>, Error> {
        Ok(self.bodies[self.dense(handle)?].target)
    }

    /// The body's collision groups and mask.
    pub fn collision_filter(&self, handle: BodyHandle) -> Result<CollisionFilter, Error> {
        Ok(self.bodies[self.dense(handle)?].filter)
    }

    /// Changes the body's collision groups and mask. Pairs it no longer
    /// collides with stop touching at the next step (with end events); the
    /// body and what it touches wake.
    pub fn set_collision_filter(&mut self, handle: BodyHandle, filter: CollisionFilter) -> Result<(), Error> {
        let i = self.dense(handle)?;
        if self.bodies[i].filter != filter {
            self.bodies[i].filter = filter;
            self.wake_dense(i);
            self.wake_touching(i);
        }
        Ok(())
    }

    /// Whether the body is a sensor (see [`BodyDesc::sensor`](crate::BodyDesc::sensor)).
    pub fn is_sensor(&self, handle: BodyHandle) -> Result<bool, Error> {
        Ok(self.bodies[self.dense(handle)?].sensor)
    }

    /// Makes the body a sensor or a solid body. Its contacts end (or its
    /// overlaps end) at the next step, with events; the body and what it
    /// touches wake.
    pub fn set_sensor(&mut self, handle: BodyHandle, sensor: bool) -> Result<(), Error> {
        let i = self.dense(handle)?;
        if self.bodies[i].sensor != sensor {
            self.bodies[i].sensor = sensor;
            self.wake_dense(i);
            self.wake_touching(i);
        }
        Ok(())
    }

    /// At the step's start: each kinematic target becomes the velocity that
    /// reaches it in `dt` (or a teleport, when that is too fast).
    pub(crate) fn apply_targets(&mut self, dt: f32) {
        for i in 0..self.bodies.len() {
            let b = &mut self.bodies[i];
            let Some((position, rotation)) = b.target else { continue };
            let center = position + rotation * b.local_com;
            let v = (center - b.center) / dt;
            let w = rotation_vector(rotation * b.rotation.inverse()) / dt;
            if v.is_finite() && w.is_finite() && v.length() <= MAX_SPEED && w.length() <= MAX_SPEED {
                b.linear_velocity = v;
                b.angular_velocity = w;
            } else {
                b.center = center;
                b.rotation = rotation;
                b.linear_velocity = Vec3::ZERO;
                b.angular_velocity = Vec3::ZERO;
                b.target = None;
                let slot = b.slot;
                self.wake_touching(i);
                self.query_moved(slot);
            }
        }
    }

    /// Moves the kinematic bodies by their velocities when the solver does
    /// not run (no dynamic body awake), by the same substeps and the same
    /// arithmetic as the solver's position integration.
    pub(crate) fn move_kinematic(&mut self, dt: f32, substeps: u32) {
        let h = dt / substeps as f32;
        for b in &mut self.bodies {
            if !b.is_moving_kinematic() {
                continue;
            }
            let (mut dp, mut dq) = (Vec3::ZERO, Quat::IDENTITY);
            for _ in 0..substeps {
                dp += b.linear_velocity * h;
                if b.angular_velocity != Vec3::ZERO {
                    dq = (Quat::from_scaled_axis(b.angular_velocity * h) * dq).normalize();
                }
            }
            b.center += dp;
            b.rotation = (dq * b.rotation).normalize();
        }
    }

    /// At the step's end: kinematic bodies with a target sit exactly on it,
    /// at rest.
    pub(crate) fn finish_targets(&mut self) {
        for b in &mut self.bodies {
            if let Some((position, rotation)) = b.target.take() {
                b.center = position + rotation * b.local_com;
                b.rotation = rotation;
                b.linear_velocity = Vec3::ZERO;
                b.angular_velocity = Vec3::ZERO;
            }
        }
    }

    /// After the step: forces and torques are used up.
    pub(crate) fn clear_forces(&mut self) {
        if self.forces_pending {
            for b in &mut self.bodies {
                b.force = Vec3::ZERO;
                b.torque = Vec3::ZERO;
            }
            self.forces_pending = false;
        }
    }
}
