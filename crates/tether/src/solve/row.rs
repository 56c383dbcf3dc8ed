//! The seed's 1-D constraint row, written once for every 1-D constraint
//! (contact normals, friction, the distance joint) and for one constraint
//! or four at a time ([`Real`]).
//!
//! A row constrains the relative velocity of two anchor points along a unit
//! direction `d`, with anchors `r_A`, `r_B` from the centres of mass. As in
//! the seed (where `d` is the distance constraint's `abn`):
//!
//! ```text
//! J = (j1 j2 j3 j4) = (−d, −(r_A × d), d, r_B × d)
//! JV = d·(v_B − v_A) + (r_B × d)·ω_B − (r_A × d)·ω_A
//! m_c = m_A⁻¹ j1·j1 + j2·I_A⁻¹ j2 + m_B⁻¹ j3·j3 + j4·I_B⁻¹ j4
//! λ = −(JV + b) / m_c
//! v_A += m_A⁻¹ j1 λ,  ω_A += I_A⁻¹ j2 λ,  v_B += m_B⁻¹ j3 λ,  ω_B += I_B⁻¹ j4 λ
//! ```
//!
//! The row stores `r × d`, its image under the inverse inertia, and
//! `1/m_c`, computed once when the constraint is prepared; solving it is then
//! a few dot products. The inverse masses and `d` are shared by the rows of
//! a contact manifold and passed in.

use super::lane::{Real, Velocity, M3, V3};
use super::soft::Soft;

/// `1/x`, or zero where `x` is zero (lane-wise).
#[inline]
fn recip_or_zero<S: Real>(x: S) -> S {
    x.gt_select(S::splat(0.0), S::splat(1.0) / x, S::splat(0.0))
}

/// One 1-D row: the angular Jacobian entries and the constraint mass.
#[derive(Copy, Clone, Debug, Default)]
pub(crate) struct Row<S> {
    /// `r_A × d` (the seed's `−j2`).
    pub(crate) ang_a: V3<S>,
    /// `r_B × d` (the seed's `j4`).
    pub(crate) ang_b: V3<S>,
    /// `I_A⁻¹ (r_A × d)`.
    pub(crate) k_a: V3<S>,
    /// `I_B⁻¹ (r_B × d)`.
    pub(crate) k_b: V3<S>,
    /// `1 / m_c` (zero when no body can move along the row).
    pub(crate) mass: S,
}

impl<S: Real> Row<S> {
    /// The row along `d` for anchors `r_a`, `r_b`, inverse masses `inv_m*`
    /// and world inverse inertias `inv_i*`.
    #[inline]
    pub(crate) fn new(d: V3<S>, r_a: V3<S>, r_b: V3<S>, inv_ma: S, inv_mb: S, inv_ia: &M3<S>, inv_ib: &M3<S>) -> Row<S> {
        let ang_a = r_a.cross(d);
        let ang_b = r_b.cross(d);
        let k_a = inv_ia.mul(ang_a);
        let k_b = inv_ib.mul(ang_b);
        // m_c = m_A⁻¹ + j2·I_A⁻¹ j2 + m_B⁻¹ + j4·I_B⁻¹ j4 (|d| = 1).
        let m_c = inv_ma + ang_a.dot(k_a) + inv_mb + ang_b.dot(k_b);
        Row { ang_a, ang_b, k_a, k_b, mass: recip_or_zero(m_c) }
    }

    /// A purely angular row about `axis`: `JV = axis·(ω_B − ω_A)` (the
    /// twist of two bodies about a contact normal). Apply it with zero
    /// direction and inverse masses.
    #[inline]
    pub(crate) fn angular(axis: V3<S>, inv_ia: &M3<S>, inv_ib: &M3<S>) -> Row<S> {
        let k_a = inv_ia.mul(axis);
        let k_b = inv_ib.mul(axis);
        Row { ang_a: axis, ang_b: axis, k_a, k_b, mass: recip_or_zero(axis.dot(k_a) + axis.dot(k_b)) }
    }

    /// `JV`: the relative velocity of the anchors along `d`.
    #[inline]
    pub(crate) fn velocity(&self, d: V3<S>, a: &Velocity<S>, b: &Velocity<S>) -> S {
        d.dot(b.v - a.v) + self.ang_b.dot(b.w) - self.ang_a.dot(a.w)
    }

    /// `λ = −(JV + b)/m_c`, softened: `soft` scales the mass and adds the
    /// spring's share of the impulse `accumulated` so far (see [`Soft`]).
    #[inline]
    pub(crate) fn impulse(&self, jv: S, bias: S, mass_scale: S, impulse_scale: S, accumulated: S) -> S {
        -(self.mass * mass_scale * (jv + bias)) - impulse_scale * accumulated
    }

    /// The seed's velocity update for an impulse `λ` along `d`.
    #[inline]
    pub(crate) fn apply(&self, d: V3<S>, inv_ma: S, inv_mb: S, a: &mut Velocity<S>, b: &mut Velocity<S>, lambda: S) {
        a.v -= d.scale(lambda * inv_ma);
        a.w -= self.k_a.scale(lambda);
        b.v += d.scale(lambda * inv_mb);
        b.w += self.k_b.scale(lambda);
    }
}

impl<S: Real> Soft<S> {
    /// Packs one scalar softness per lane.
    pub(crate) fn pack(lane: impl Fn(usize) -> Soft) -> Soft<S> {
        let s: [Soft; 4] = std::array::from_fn(|i| if i < S::LANES { lane(i) } else { Soft::RIGID });
        Soft {
            bias_rate: S::from_fn(|i| s[i].bias_rate),
            mass_scale: S::from_fn(|i| s[i].mass_scale),
            impulse_scale: S::from_fn(|i| s[i].impulse_scale),
        }
    }
}
