//! Contact constraints: non-penetration with clamped accumulated impulses,
//! Coulomb friction in the tangent plane, restitution, and speculative
//! contacts for points not yet touching.
//!
//! For a contact point with normal `n` (from A to B) and anchors `r_A`, `r_B`
//! from each centre of mass, the separation `C = (x_B + r_B − x_A − r_A)·n`
//! must stay ≥ 0. Differentiating, exactly as the seed does for its distance
//! constraint, gives the Jacobian rows
//!
//! ```text
//! j1 = −n    j2 = −(r_A × n)    j3 = n    j4 = r_B × n
//! ```
//!
//! the constraint mass `m_c = m_A⁻¹ + j2·I_A⁻¹ j2 + m_B⁻¹ + j4·I_B⁻¹ j4`, and
//! `λ = −(JV + b)/m_c`. The accumulated `λ` is clamped at ≥ 0 (contacts push,
//! never pull). Friction rows use the tangents `t1`, `t2` in place of `n`,
//! and the friction impulse is clamped to the disc of radius `μ λ_n`.
//!
//! Bias `b`: a point still apart (`s > 0`) gets `b = s/h`, so the bodies may
//! close the gap within the substep but no further (a speculative contact:
//! no tunnelling, no bounce from a contact that never touched). A point
//! overlapping by more than the slop gets the soft bias of [`Soft`], capped
//! at `max_contact_push_speed` so deep overlaps are pushed apart at a bounded
//! speed instead of exploding. The relax pass solves with `b = 0`, removing
//! the velocity the bias added, so position correction does not turn into
//! kinetic energy.

use super::{Soft, SolverBody, StepContext};
use crate::body::Body;
use crate::collide::narrow::ContactSet;
use crate::math::{recip_or_zero, tangent_basis};
use crate::Vec3;

#[derive(Copy, Clone, Debug)]
struct PointConstraint {
    r_a: Vec3,
    r_b: Vec3,
    /// Separation at the step start minus the anchors' offset along the
    /// normal: adding the anchors' current offset gives the current
    /// separation.
    adjusted_separation: f32,
    normal_mass: f32,
    tangent_mass: [f32; 2],
    normal_impulse: f32,
    tangent_impulse: [f32; 2],
    max_normal_impulse: f32,
    /// Normal velocity at the step start (for restitution).
    relative_velocity: f32,
}

#[derive(Copy, Clone, Debug)]
struct ManifoldConstraint {
    a: u32,
    b: u32,
    normal: Vec3,
    tangents: [Vec3; 2],
    friction: f32,
    restitution: f32,
    slop: f32,
    soft: Soft,
    first: u32,
    count: u32,
}

/// All contact constraints of a step.
#[derive(Default, Clone)]
pub(crate) struct ContactConstraints {
    manifolds: Vec<ManifoldConstraint>,
    points: Vec<PointConstraint>,
}

/// `m_c` for one row with direction `n`.
#[inline]
fn constraint_mass(a: &SolverBody, b: &SolverBody, r_a: Vec3, r_b: Vec3, n: Vec3) -> f32 {
    let j2 = r_a.cross(n);
    let j4 = r_b.cross(n);
    a.inv_mass + j2.dot(a.inv_i * j2) + b.inv_mass + j4.dot(b.inv_i * j4)
}

impl ContactConstraints {
    pub(crate) fn prepare(&mut self, ctx: &StepContext, set: &ContactSet, bodies: &[Body], solver: &[SolverBody]) {
        self.manifolds.clear();
        self.points.clear();
        for m in &set.manifolds {
            let (ba, bb) = (&bodies[m.a as usize], &bodies[m.b as usize]);
            let (sa, sb) = (&solver[m.a as usize], &solver[m.b as usize]);
            let n = m.normal;
            let tangents = {
                let (t1, t2) = tangent_basis(n);
                [t1, t2]
            };
            // Allow a little overlap before correcting it (resting contacts
            // then keep touching instead of alternating), scaled down for
            // tiny bodies so the slop stays a small fraction of their size.
            let size = ba.collider.bounding_radius.min(bb.collider.bounding_radius);
            let slop = ctx.linear_slop.min(0.1 * size);
            let both_move = ba.is_dynamic() && bb.is_dynamic();
            let first = self.points.len() as u32;
            for p in set.points_of(m) {
                let mid = 0.5 * (p.point_a + p.point_b);
                let r_a = mid - ba.center;
                let r_b = mid - bb.center;
                let vn = n.dot(sb.point_velocity(r_b) - sa.point_velocity(r_a));
                let (ti1, ti2) = if ctx.warm_starting {
                    (p.tangent_impulse.dot(tangents[0]), p.tangent_impulse.dot(tangents[1]))
                } else {
                    (0.0, 0.0)
                };
                self.points.push(PointConstraint {
                    r_a,
                    r_b,
                    adjusted_separation: p.separation - (r_b - r_a).dot(n),
                    normal_mass: recip_or_zero(constraint_mass(sa, sb, r_a, r_b, n)),
                    tangent_mass: [
                        recip_or_zero(constraint_mass(sa, sb, r_a, r_b, tangents[0])),
                        recip_or_zero(constraint_mass(sa, sb, r_a, r_b, tangents[1])),
                    ],
                    normal_impulse: if ctx.warm_starting { p.normal_impulse } else { 0.0 },
                    tangent_impulse: [ti1, ti2],
                    max_normal_impulse: 0.0,
                    relative_velocity: vn,
                });
            }
            self.manifolds.push(ManifoldConstraint {
                a: m.a,
                b: m.b,
                normal: n,
                tangents,
                friction: (ba.friction * bb.friction).sqrt(),
                restitution: ba.restitution.max(bb.restitution),
                slop,
                soft: if both_move { ctx.contact_soft } else { ctx.static_soft },
                first,
                count: m.count,
            });
        }
    }

    pub(crate) fn warm_start(&self, bodies: &mut [SolverBody]) {
        for m in &self.manifolds {
            let (mut a, mut b) = (bodies[m.a as usize], bodies[m.b as usize]);
            for p in &self.points[m.first as usize..(m.first + m.count) as usize] {
                let impulse = m.normal * p.normal_impulse
                    + m.tangents[0] * p.tangent_impulse[0]
                    + m.tangents[1] * p.tangent_impulse[1];
                a.apply(-impulse, p.r_a);
                b.apply(impulse, p.r_b);
            }
            write_pair(bodies, m.a, m.b, a, b);
        }
    }

    pub(crate) fn solve(&mut self, bodies: &mut [SolverBody], ctx: &StepContext, use_bias: bool) {
        for m in &self.manifolds {
            let (mut a, mut b) = (bodies[m.a as usize], bodies[m.b as usize]);
            let n = m.normal;
            // Displacement of B relative to A since the step start.
            let dp = b.dp - a.dp;
            let points = &mut self.points[m.first as usize..(m.first + m.count) as usize];
            for p in points.iter_mut() {
                // Current separation, anchors carried by each body's rotation.
                let d = dp + (b.dq * p.r_b) - (a.dq * p.r_a);
                let s = d.dot(n) + p.adjusted_separation;
                let (bias, soft) = if s > 0.0 {
                    (s * ctx.inv_h, Soft::RIGID)
                } else if use_bias {
                    ((m.soft.bias_rate * (s + m.slop).min(0.0)).max(-ctx.max_push), m.soft)
                } else {
                    (0.0, Soft::RIGID)
                };
                let vn = n.dot(b.point_velocity(p.r_b) - a.point_velocity(p.r_a));
                let lambda = -p.normal_mass * soft.mass_scale * (vn + bias) - soft.impulse_scale * p.normal_impulse;
                let total = (p.normal_impulse + lambda).max(0.0);
                let lambda = total - p.normal_impulse;
                p.normal_impulse = total;
                p.max_normal_impulse = p.max_normal_impulse.max(total);
                let impulse = n * lambda;
                a.apply(-impulse, p.r_a);
                b.apply(impulse, p.r_b);
            }
            // Friction, within the disc |λ_t| <= μ λ_n.
            for p in points.iter_mut() {
                let vt = b.point_velocity(p.r_b) - a.point_velocity(p.r_a);
                let old = p.tangent_impulse;
                let mut new = [
                    old[0] - p.tangent_mass[0] * vt.dot(m.tangents[0]),
                    old[1] - p.tangent_mass[1] * vt.dot(m.tangents[1]),
                ];
                let limit = m.friction * p.normal_impulse;
                let len2 = new[0] * new[0] + new[1] * new[1];
                if len2 > limit * limit {
                    let scale = limit / len2.sqrt();
                    new = [new[0] * scale, new[1] * scale];
                }
                p.tangent_impulse = new;
                let impulse = m.tangents[0] * (new[0] - old[0]) + m.tangents[1] * (new[1] - old[1]);
                a.apply(-impulse, p.r_a);
                b.apply(impulse, p.r_b);
            }
            write_pair(bodies, m.a, m.b, a, b);
        }
    }

    /// Where a point approached faster than the threshold and was pushed
    /// apart, set its normal velocity to `−e` times the approach velocity.
    pub(crate) fn restitution(&mut self, bodies: &mut [SolverBody], ctx: &StepContext) {
        for m in &self.manifolds {
            if m.restitution == 0.0 {
                continue;
            }
            let (mut a, mut b) = (bodies[m.a as usize], bodies[m.b as usize]);
            for p in &mut self.points[m.first as usize..(m.first + m.count) as usize] {
                if p.relative_velocity > -ctx.restitution_threshold || p.max_normal_impulse == 0.0 {
                    continue;
                }
                let vn = m.normal.dot(b.point_velocity(p.r_b) - a.point_velocity(p.r_a));
                let lambda = -p.normal_mass * (vn + m.restitution * p.relative_velocity);
                let total = (p.normal_impulse + lambda).max(0.0);
                let lambda = total - p.normal_impulse;
                p.normal_impulse = total;
                let impulse = m.normal * lambda;
                a.apply(-impulse, p.r_a);
                b.apply(impulse, p.r_b);
            }
            write_pair(bodies, m.a, m.b, a, b);
        }
    }

    /// Copies accumulated impulses back to the contact set (the warm-start
    /// cache of the next step).
    pub(crate) fn store(&self, set: &mut ContactSet) {
        for (m, c) in set.manifolds.iter().zip(&self.manifolds) {
            let points = &mut set.points[m.first as usize..(m.first + m.count) as usize];
            for (p, q) in points.iter_mut().zip(&self.points[c.first as usize..]) {
                p.normal_impulse = q.normal_impulse;
                p.tangent_impulse = c.tangents[0] * q.tangent_impulse[0] + c.tangents[1] * q.tangent_impulse[1];
            }
        }
    }
}

/// Writes back a pair of bodies loaded by value. Fixed and kinematic bodies
/// are never changed by an impulse (their inverse mass is zero), so writing
/// them back is harmless.
#[inline]
fn write_pair(bodies: &mut [SolverBody], a: u32, b: u32, va: SolverBody, vb: SolverBody) {
    bodies[a as usize] = va;
    bodies[b as usize] = vb;
}
