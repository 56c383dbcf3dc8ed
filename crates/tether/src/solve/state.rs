//! The solver's body data, split by how hot it is.
//!
//! [`SolverState`] is all the inner loops read and write: velocity, angular
//! velocity, and the pose change since the step began. It is one 64-byte
//! cache line (asserted below), so gathering a body into a lane touches one
//! line. [`SolverMass`] holds inverse mass and inverse inertia: the contact
//! rows fold them in when they are prepared (`I⁻¹(r × n)` is stored in the
//! row), so only the joint solvers read it during a pass.
//!
//! Fixed bodies have no state of their own: a contact with one names the
//! static state after the bodies' with the [`READ_ONLY`](super::lane::READ_ONLY)
//! bit set, read as zero velocity and never written.

use crate::{Mat3, Quat, Vec3};

/// The hot part of a body during a step.
#[derive(Copy, Clone, Debug, PartialEq)]
#[repr(C, align(64))]
pub(crate) struct SolverState {
    pub(crate) v: Vec3,
    pub(crate) w: Vec3,
    /// Displacement of the centre of mass since the start of the step.
    pub(crate) dp: Vec3,
    /// Rotation since the start of the step.
    pub(crate) dq: Quat,
}

const _: () = assert!(std::mem::size_of::<SolverState>() == 64, "one cache line per body");

impl SolverState {
    /// A body at rest with no motion yet this step.
    pub(crate) const REST: SolverState = SolverState { v: Vec3::ZERO, w: Vec3::ZERO, dp: Vec3::ZERO, dq: Quat::IDENTITY };

    /// Velocity of the material point at offset `r` from the centre of mass.
    #[inline]
    pub(crate) fn point_velocity(&self, r: Vec3) -> Vec3 {
        self.v + self.w.cross(r)
    }
}

/// The cold part: what an impulse is divided by.
#[derive(Copy, Clone, Debug, PartialEq)]
pub(crate) struct SolverMass {
    /// Zero for fixed and kinematic bodies.
    pub(crate) inv_mass: f32,
    /// World inverse inertia at the current orientation (zero for fixed and
    /// kinematic bodies).
    pub(crate) inv_i: Mat3,
}

impl SolverMass {
    /// A body nothing can push.
    pub(crate) const IMMOVABLE: SolverMass = SolverMass { inv_mass: 0.0, inv_i: Mat3::ZERO };
}

/// The seed's velocity update `v += M⁻¹ Jᵀ λ` for an impulse `p` at offset
/// `r` from the centre of mass.
#[inline]
pub(crate) fn apply_impulse(s: &mut SolverState, m: &SolverMass, p: Vec3, r: Vec3) {
    s.v += p * m.inv_mass;
    s.w += m.inv_i * r.cross(p);
}
