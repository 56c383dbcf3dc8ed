//! Body descriptions (what a user asks for) and the body records the world
//! keeps: cold data (shape, material) beside the pose and velocity the solver
//! reads and writes.

use crate::math::limits::{MAX_DENSITY, MAX_MASS, MAX_SPEED};
use crate::math::{bounded_vec, coordinate, finite, non_negative, positive_at_most, unit_quat};
use crate::shape::Collider;
use crate::{CollisionFilter, Error, Mat3, Quat, Shape, Vec3};

/// How a body moves.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum BodyKind {
    /// Moved by forces, contacts and joints.
    Dynamic,
    /// Never moves; infinite mass.
    Fixed,
    /// Moves at the velocity the user sets, pushing dynamic bodies but never
    /// pushed back; infinite mass.
    Kinematic,
}

/// How a dynamic body's mass is given.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum MassSpec {
    /// Mass density in kg/m³; mass and inertia follow from the shape's volume.
    Density(f32),
    /// Total mass in kg; inertia is that of the shape at uniform density.
    Mass(f32),
}

/// Everything needed to create a body. Start from [`BodyDesc::dynamic`],
/// [`BodyDesc::fixed`] or [`BodyDesc::kinematic`] and chain the setters.
///
/// ```
/// use tether::{BodyDesc, Shape, Vec3};
/// let desc = BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.5) })
///     .position(Vec3::new(0.0, 3.0, 0.0))
///     .mass(2.0)
///     .friction(0.4);
/// assert_eq!(desc.position.y, 3.0);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct BodyDesc {
    /// Dynamic, fixed or kinematic.
    pub kind: BodyKind,
    /// The body's geometry in its local frame.
    pub shape: Shape,
    /// World position of the body origin, in metres.
    pub position: Vec3,
    /// World orientation; normalised when the body is added.
    pub rotation: Quat,
    /// Linear velocity of the centre of mass, m/s.
    pub linear_velocity: Vec3,
    /// Angular velocity, rad/s, world frame.
    pub angular_velocity: Vec3,
    /// Mass or density (dynamic bodies only; others have infinite mass).
    pub mass: MassSpec,
    /// Coulomb friction coefficient, >= 0; a pair uses the geometric mean.
    pub friction: f32,
    /// Coefficient of restitution in [0, 1]; a pair uses the larger.
    pub restitution: f32,
    /// Linear damping rate, 1/s, >= 0.
    pub linear_damping: f32,
    /// Angular damping rate, 1/s, >= 0.
    pub angular_damping: f32,
    /// Multiplier of the world's gravity for this body.
    pub gravity_scale: f32,
    /// The collision groups the body belongs to and collides with
    /// (default: every group, see [`CollisionFilter`]).
    pub filter: CollisionFilter,
    /// A sensor never pushes and is never pushed: it reports the bodies it
    /// overlaps as [`ContactEvent`](crate::ContactEvent)s with `sensor` set,
    /// and takes no part in contacts. A dynamic sensor still falls under
    /// gravity and follows its joints. Default false.
    pub sensor: bool,
}

impl BodyDesc {
    fn new(kind: BodyKind, shape: Shape) -> Self {
        BodyDesc {
            kind,
            shape,
            position: Vec3::ZERO,
            rotation: Quat::IDENTITY,
            linear_velocity: Vec3::ZERO,
            angular_velocity: Vec3::ZERO,
            mass: MassSpec::Density(1000.0),
            friction: 0.6,
            restitution: 0.0,
            linear_damping: 0.0,
            angular_damping: 0.0,
            gravity_scale: 1.0,
            filter: CollisionFilter::ALL,
            sensor: false,
        }
    }

    /// A dynamic body of density 1000 kg/m³ (water), friction 0.6.
    #[must_use]
    pub fn dynamic(shape: Shape) -> Self {
        Self::new(BodyKind::Dynamic, shape)
    }

    /// A body that never moves.
    #[must_use]
    pub fn fixed(shape: Shape) -> Self {
        Self::new(BodyKind::Fixed, shape)
    }

    /// A body moved only by the velocity it is given.
    #[must_use]
    pub fn kinematic(shape: Shape) -> Self {
        Self::new(BodyKind::Kinematic, shape)
    }

    /// Sets the position.
    #[must_use]
    pub fn position(mut self, position: Vec3) -> Self {
        self.position = position;
        self
    }

    /// Sets the orientation.
    #[must_use]
    pub fn rotation(mut self, rotation: Quat) -> Self {
        self.rotation = rotation;
        self
    }

    /// Sets the linear velocity.
    #[must_use]
    pub fn linear_velocity(mut self, v: Vec3) -> Self {
        self.linear_velocity = v;
        self
    }

    /// Sets the angular velocity.
    #[must_use]
    pub fn angular_velocity(mut self, w: Vec3) -> Self {
        self.angular_velocity = w;
        self
    }

    /// Gives the mass through a density.
    #[must_use]
    pub fn density(mut self, density: f32) -> Self {
        self.mass = MassSpec::Density(density);
        self
    }

    /// Gives the total mass.
    #[must_use]
    pub fn mass(mut self, mass: f32) -> Self {
        self.mass = MassSpec::Mass(mass);
        self
    }

    /// Sets the friction coefficient.
    #[must_use]
    pub fn friction(mut self, friction: f32) -> Self {
        self.friction = friction;
        self
    }

    /// Sets the coefficient of restitution.
    #[must_use]
    pub fn restitution(mut self, restitution: f32) -> Self {
        self.restitution = restitution;
        self
    }

    /// Sets the linear damping rate.
    #[must_use]
    pub fn linear_damping(mut self, rate: f32) -> Self {
        self.linear_damping = rate;
        self
    }

    /// Sets the angular damping rate.
    #[must_use]
    pub fn angular_damping(mut self, rate: f32) -> Self {
        self.angular_damping = rate;
        self
    }

    /// Sets the gravity multiplier.
    #[must_use]
    pub fn gravity_scale(mut self, scale: f32) -> Self {
        self.gravity_scale = scale;
        self
    }

    /// Sets the collision groups the body belongs to (`groups`) and collides
    /// with (`mask`); see [`CollisionFilter`].
    #[must_use]
    pub fn filter(mut self, groups: u32, mask: u32) -> Self {
        self.filter = CollisionFilter::new(groups, mask);
        self
    }

    /// Makes the body a sensor (see [`BodyDesc::sensor`]).
    #[must_use]
    pub fn sensor(mut self, sensor: bool) -> Self {
        self.sensor = sensor;
        self
    }
}

/// A copy of a body's state, as returned by [`World::body`](crate::World::body).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct BodyState {
    /// Dynamic, fixed or kinematic.
    pub kind: BodyKind,
    /// World position of the body origin.
    pub position: Vec3,
    /// World orientation.
    pub rotation: Quat,
    /// Linear velocity of the centre of mass.
    pub linear_velocity: Vec3,
    /// Angular velocity.
    pub angular_velocity: Vec3,
    /// Mass in kg; `f32::INFINITY` for fixed and kinematic bodies.
    pub mass: f32,
}

/// A body as the world stores it.
#[derive(Clone)]
pub(crate) struct Body {
    pub(crate) slot: u32,
    pub(crate) kind: BodyKind,
    pub(crate) shape: Shape,
    pub(crate) collider: Collider,
    /// World position of the centre of mass.
    pub(crate) center: Vec3,
    pub(crate) rotation: Quat,
    pub(crate) linear_velocity: Vec3,
    pub(crate) angular_velocity: Vec3,
    /// Centre of mass in the body frame.
    pub(crate) local_com: Vec3,
    pub(crate) inv_mass: f32,
    /// Inverse inertia tensor about the centre of mass, body frame.
    pub(crate) inv_inertia_local: Mat3,
    /// Inertia tensor about the centre of mass, body frame.
    pub(crate) inertia_local: Mat3,
    pub(crate) friction: f32,
    pub(crate) restitution: f32,
    pub(crate) linear_damping: f32,
    pub(crate) angular_damping: f32,
    pub(crate) gravity_scale: f32,
    /// The description the body was made from (material and mass spec), kept
    /// so a snapshot can rebuild it exactly.
    pub(crate) mass_spec: MassSpec,
    /// The generation of the body's slot: with `slot`, its handle.
    pub(crate) generation: u32,
    pub(crate) filter: CollisionFilter,
    pub(crate) sensor: bool,
    /// Force (N) and torque (N·m) about the centre of mass, world frame,
    /// applied for the next step only.
    pub(crate) force: Vec3,
    pub(crate) torque: Vec3,
    /// A kinematic body's pose for the end of the next step (origin, rotation).
    pub(crate) target: Option<(Vec3, Quat)>,
    /// How long the body has been slow enough to sleep, s.
    pub(crate) sleep_time: f32,
    /// Whether the body sleeps (dynamic bodies only; see `World::sleep`).
    pub(crate) asleep: bool,
    /// The sleeping island the body belongs to while asleep
    /// ([`NO_ISLAND`] while awake).
    pub(crate) island: u32,
}

/// The island of an awake body.
pub(crate) const NO_ISLAND: u32 = u32::MAX;

impl Body {
    /// Builds a body from a description, validating every field. Nothing is
    /// stored anywhere until this succeeds.
    pub(crate) fn from_desc(desc: &BodyDesc, slot: u32) -> Result<Body, Error> {
        let (shape, collider) = desc.shape.checked()?;
        let position = coordinate("position", desc.position)?;
        let rotation = unit_quat("rotation", desc.rotation)?;
        let linear_velocity = bounded_vec("linear_velocity", desc.linear_velocity, MAX_SPEED)?;
        let angular_velocity = bounded_vec("angular_velocity", desc.angular_velocity, MAX_SPEED)?;
        let friction = non_negative("friction", desc.friction)?;
        let restitution = non_negative("restitution", desc.restitution)?;
        if restitution > 1.0 {
            return Err(Error::invalid("restitution", format!("must be in [0, 1], got {restitution}")));
        }
        let linear_damping = non_negative("linear_damping", desc.linear_damping)?;
        let angular_damping = non_negative("angular_damping", desc.angular_damping)?;
        let gravity_scale = finite("gravity_scale", desc.gravity_scale)?;
        if shape.is_plane() && desc.kind != BodyKind::Fixed {
            return Err(Error::invalid("kind", "a plane is unbounded: only a fixed body may carry one"));
        }
        if !shape.has_volume() && desc.kind == BodyKind::Dynamic {
            return Err(Error::invalid(
                "kind",
                "a triangle mesh or heightfield has no volume, so no mass: only a fixed or kinematic body may carry one",
            ));
        }
        if desc.kind == BodyKind::Fixed && (linear_velocity != Vec3::ZERO || angular_velocity != Vec3::ZERO) {
            return Err(Error::invalid("linear_velocity", "a fixed body cannot move; use a kinematic body"));
        }
        let (local_com, inv_mass, inv_inertia_local, inertia_local) = match desc.kind {
            BodyKind::Dynamic => mass_properties(&collider, desc.mass)?,
            BodyKind::Fixed | BodyKind::Kinematic => {
                match desc.mass {
                    MassSpec::Density(d) => positive_at_most("density", d, MAX_DENSITY)?,
                    MassSpec::Mass(m) => positive_at_most("mass", m, MAX_MASS)?,
                };
                (Vec3::ZERO, 0.0, Mat3::ZERO, Mat3::ZERO)
            }
        };
        Ok(Body {
            slot,
            kind: desc.kind,
            shape,
            collider,
            center: position + rotation * local_com,
            rotation,
            linear_velocity,
            angular_velocity,
            local_com,
            inv_mass,
            inv_inertia_local,
            inertia_local,
            friction,
            restitution,
            linear_damping,
            angular_damping,
            gravity_scale,
            mass_spec: desc.mass,
            generation: 0,
            filter: desc.filter,
            sensor: desc.sensor,
            force: Vec3::ZERO,
            torque: Vec3::ZERO,
            target: None,
            sleep_time: 0.0,
            asleep: false,
            island: NO_ISLAND,
        })
    }

    /// World position of the body origin.
    pub(crate) fn position(&self) -> Vec3 {
        self.center - self.rotation * self.local_com
    }

    /// Inverse inertia in world axes: `R I⁻¹ Rᵀ`.
    pub(crate) fn inv_inertia_world(&self) -> Mat3 {
        world_inv_inertia(self.inv_inertia_local, self.rotation)
    }

    pub(crate) fn state(&self) -> BodyState {
        BodyState {
            kind: self.kind,
            position: self.position(),
            rotation: self.rotation,
            linear_velocity: self.linear_velocity,
            angular_velocity: self.angular_velocity,
            mass: if self.inv_mass > 0.0 { 1.0 / self.inv_mass } else { f32::INFINITY },
        }
    }

    pub(crate) fn is_dynamic(&self) -> bool {
        self.kind == BodyKind::Dynamic
    }

    /// A dynamic body that is not asleep: one the step integrates and solves.
    pub(crate) fn is_awake_dynamic(&self) -> bool {
        self.kind == BodyKind::Dynamic && !self.asleep
    }

    /// A kinematic body that moves this step (a velocity or a pose target).
    pub(crate) fn is_moving_kinematic(&self) -> bool {
        self.kind == BodyKind::Kinematic
            && (self.linear_velocity != Vec3::ZERO || self.angular_velocity != Vec3::ZERO || self.target.is_some())
    }

    /// A bound on the speed of every point of the body: `|v| + r |ω|`.
    pub(crate) fn point_speed_bound(&self) -> f32 {
        let spin = self.angular_velocity.length();
        self.linear_velocity.length() + if spin > 0.0 { spin * self.collider.bounding_radius } else { 0.0 }
    }
}

/// `R I⁻¹ Rᵀ` for a body-frame inverse inertia.
pub(crate) fn world_inv_inertia(inv_local: Mat3, rotation: Quat) -> Mat3 {
    // In glam's SIMD matrix: the same products, summed in the same order,
    // a column at a time.
    let r = glam::Mat3A::from_quat(rotation);
    Mat3::from(r * glam::Mat3A::from(inv_local) * r.transpose())
}

/// Centre of mass, inverse mass and body-frame inverse inertia and inertia
/// of a shape (parry integrates them), scaled to the requested mass or
/// density.
fn mass_properties(collider: &Collider, spec: MassSpec) -> Result<(Vec3, f32, Mat3, Mat3), Error> {
    let unit = collider.shape.mass_properties(1.0);
    let unit_mass = unit.mass();
    let density = match spec {
        MassSpec::Density(d) => positive_at_most("density", d, MAX_DENSITY)?,
        MassSpec::Mass(m) => positive_at_most("mass", m, MAX_MASS)? / unit_mass,
    };
    let props = collider.shape.mass_properties(density);
    let finite_inertia = props.inv_principal_inertia.is_finite() && props.inv_principal_inertia.min_element() > 0.0;
    if !(props.inv_mass.is_finite() && props.inv_mass > 0.0 && props.mass() <= MAX_MASS && finite_inertia) {
        return Err(Error::invalid(
            "mass",
            format!("the shape's mass at this density is out of range (0, {MAX_MASS:e}] kg or has no finite inertia"),
        ));
    }
    let frame = Mat3::from_quat(props.principal_inertia_local_frame);
    let inv_inertia_local = frame * Mat3::from_diagonal(props.inv_principal_inertia) * frame.transpose();
    let inertia_local = frame * Mat3::from_diagonal(props.principal_inertia()) * frame.transpose();
    Ok((props.local_com, props.inv_mass, inv_inertia_local, inertia_local))
}
