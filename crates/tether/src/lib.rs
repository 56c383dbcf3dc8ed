//! tether: a 3D rigid-body physics engine whose contacts and joints are solved
//! as velocity constraints, the way the course material teaches them.
//!
//! A step of a [`World`] runs named stages, each skipped when it has nothing to
//! do:
//!
//! 1. **Broad phase**: a uniform grid over bounding boxes, with the seed's
//!    AABB test ([`collide::aabb_overlap`]), finds the pairs that may touch.
//! 2. **Narrow phase**: for each pair, the contact point `P`, normal `N` and
//!    penetration `p`. Sphere–sphere and sphere–plane use the seed's closed
//!    forms ([`collide::sphere_sphere`], [`collide::sphere_plane`]); other
//!    pairs use parry's multi-point manifolds. Static geometry
//!    ([`Shape::TriMesh`], [`Shape::HeightField`]) gets one manifold per
//!    triangle touched, its normals kept inside each triangle's edge cones
//!    so bodies roll across triangle edges without bumps.
//! 3. **Solve** ([`solve`]): each contact point and joint becomes a constraint
//!    with a Jacobian `J`, a constraint mass `m_c = J M⁻¹ Jᵀ`, and an impulse
//!    `λ = −(JV + b) / m_c` applied to both bodies' velocities. The bias `b`
//!    removes position error (soft constraints) or adds energy (a drive).
//!    Substepping integrates positions between solves. The joints of
//!    tree-shaped islands are solved together, exactly, by a direct solver.
//! 4. **Quarantine**: an island the step left non-finite or beyond
//!    [`limits`] is put back to where it was at the step's start, at rest,
//!    and reported ([`World::quarantined`]); the rest of the world keeps the
//!    step's result.
//! 5. **Sensors, events, sleep**: pairs with a sensor get an overlap test at
//!    the poses the step ended with; pairs that started or stopped touching
//!    become [`ContactEvent`]s ([`World::events`]); islands that rested long
//!    enough fall asleep, and are then not integrated, solved or tested
//!    until something wakes them ([`World::sleep`], [`WorldConfig::sleeping`]).
//!
//! Between steps a game or a controller pushes bodies
//! ([`World::apply_force`], [`World::apply_impulse`]), drives kinematic ones
//! ([`World::set_next_pose`]), filters pairs ([`CollisionFilter`]) and asks
//! the scene ([`World::cast_ray`], [`World::cast_rays`],
//! [`World::cast_sphere`], [`World::bodies_at`], [`World::bodies_in_box`],
//! answered from a bounding-volume tree).
//!
//! ```
//! use tether::{BodyDesc, Shape, Vec3, World, WorldConfig};
//!
//! let mut world = World::new(WorldConfig::default())?;
//! world.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y }))?;
//! let ball = world.add_body(
//!     &BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(Vec3::new(0.0, 2.0, 0.0)),
//! )?;
//! for _ in 0..180 {
//!     world.step(1.0 / 60.0)?;
//! }
//! let y = world.body(ball)?.position.y;
//! assert!((y - 0.5).abs() < 0.005, "resting on the plane, y = {y}");
//! # Ok::<(), tether::Error>(())
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]

mod body;
pub mod collide;
mod control;
mod error;
mod events;
mod handle;
mod joint;
mod math;
mod query;
mod shape;
mod sleep;
mod snapshot;
pub mod solve;
mod world;

pub use body::{BodyDesc, BodyKind, BodyState, MassSpec};
pub use collide::CollisionFilter;
pub use error::Error;
pub use events::{ContactEvent, ContactEventKind};
pub use handle::{BodyHandle, JointHandle};
pub use joint::{
    BallJointDesc, DistanceJointDesc, FixedJointDesc, HingeJointDesc, JointDesc, JointType, Motor, SliderJointDesc, Softness,
};
pub use math::{limits, Mat3, Quat, Vec3};
pub use query::{QueryFilter, RayHit};
pub use shape::Shape;
pub use world::{Contact, Quarantine, QuarantineReason, StageTimes, StepErrors, StepStats, World, WorldConfig};

/// The README's Rust example, compiled and run as a doctest so it stays true.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeDoctests;

/// The result type of every fallible call in tether.
pub type Result<T, E = Error> = std::result::Result<T, E>;
