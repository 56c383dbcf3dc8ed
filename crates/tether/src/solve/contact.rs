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
use crate::{Quat, Vec3};

/// One constraint row (the normal or a tangent `d`) of a contact point,
/// with what the solver needs precomputed once per step: the angular
/// Jacobian entries `r_A × d`, `r_B × d` (the seed's `j2`, `j4` up to sign),
/// their images under the inverse inertia, and the constraint mass. The
/// inertia is that of the step's start; within one step a body turns too
/// little for it to matter, and the rows then cost a few dot products
/// instead of cross products and matrix products.
#[derive(Copy, Clone, Debug, Default)]
struct Row {
    ang_a: Vec3,
    ang_b: Vec3,
    inv_i_ang_a: Vec3,
    inv_i_ang_b: Vec3,
    /// `1 / m_c`.
    mass: f32,
}

impl Row {
    fn new(a: &SolverBody, b: &SolverBody, r_a: Vec3, r_b: Vec3, d: Vec3) -> Row {
        let ang_a = r_a.cross(d);
        let ang_b = r_b.cross(d);
        let inv_i_ang_a = a.inv_i * ang_a;
        let inv_i_ang_b = b.inv_i * ang_b;
        // m_c = m_A⁻¹ + j2·I_A⁻¹ j2 + m_B⁻¹ + j4·I_B⁻¹ j4.
        let m_c = a.inv_mass + ang_a.dot(inv_i_ang_a) + b.inv_mass + ang_b.dot(inv_i_ang_b);
        Row { ang_a, ang_b, inv_i_ang_a, inv_i_ang_b, mass: recip_or_zero(m_c) }
    }

    /// `JV`: the relative velocity of the contact point along `d`.
    #[inline]
    fn velocity(&self, a: &SolverBody, b: &SolverBody, d: Vec3) -> f32 {
        d.dot(b.v - a.v) + self.ang_b.dot(b.w) - self.ang_a.dot(a.w)
    }

    /// The seed's velocity update for an impulse `λ` along `d`.
    #[inline]
    fn apply(&self, a: &mut SolverBody, b: &mut SolverBody, d: Vec3, lambda: f32) {
        a.v -= d * (lambda * a.inv_mass);
        a.w -= self.inv_i_ang_a * lambda;
        b.v += d * (lambda * b.inv_mass);
        b.w += self.inv_i_ang_b * lambda;
    }
}

#[derive(Copy, Clone, Debug)]
struct PointConstraint {
    normal: Row,
    tangent: [Row; 2],
    /// Separation at detection time.
    separation: f32,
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

/// The small rotation `θ` with `q ≈ exp(θ/2)`, for `q` near the identity.
#[inline]
fn rotation_vector(q: Quat) -> Vec3 {
    let v = Vec3::new(q.x, q.y, q.z) * 2.0;
    if q.w < 0.0 {
        -v
    } else {
        v
    }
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
                let normal = Row::new(sa, sb, r_a, r_b, n);
                let (ti1, ti2) = if ctx.warm_starting {
                    (p.tangent_impulse.dot(tangents[0]), p.tangent_impulse.dot(tangents[1]))
                } else {
                    (0.0, 0.0)
                };
                self.points.push(PointConstraint {
                    relative_velocity: normal.velocity(sa, sb, n),
                    normal,
                    tangent: [Row::new(sa, sb, r_a, r_b, tangents[0]), Row::new(sa, sb, r_a, r_b, tangents[1])],
                    separation: p.separation,
                    normal_impulse: if ctx.warm_starting { p.normal_impulse } else { 0.0 },
                    tangent_impulse: [ti1, ti2],
                    max_normal_impulse: 0.0,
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
                p.normal.apply(&mut a, &mut b, m.normal, p.normal_impulse);
                p.tangent[0].apply(&mut a, &mut b, m.tangents[0], p.tangent_impulse[0]);
                p.tangent[1].apply(&mut a, &mut b, m.tangents[1], p.tangent_impulse[1]);
            }
            write_pair(bodies, m.a, m.b, a, b);
        }
    }

    pub(crate) fn solve(&mut self, bodies: &mut [SolverBody], ctx: &StepContext, use_bias: bool) {
        for m in &self.manifolds {
            let (mut a, mut b) = (bodies[m.a as usize], bodies[m.b as usize]);
            let n = m.normal;
            // Motion of B relative to A since the step start, to first
            // order: the separation changes by n·Δp + θ_B·(r_B × n) −
            // θ_A·(r_A × n).
            let dp = n.dot(b.dp - a.dp);
            let (theta_a, theta_b) = (rotation_vector(a.dq), rotation_vector(b.dq));
            let points = &mut self.points[m.first as usize..(m.first + m.count) as usize];
            for p in points.iter_mut() {
                let s = p.separation + dp + theta_b.dot(p.normal.ang_b) - theta_a.dot(p.normal.ang_a);
                let (bias, soft) = if s > 0.0 {
                    (s * ctx.inv_h, Soft::RIGID)
                } else if use_bias {
                    ((m.soft.bias_rate * (s + m.slop).min(0.0)).max(-ctx.max_push), m.soft)
                } else {
                    (0.0, Soft::RIGID)
                };
                let vn = p.normal.velocity(&a, &b, n);
                let lambda = -p.normal.mass * soft.mass_scale * (vn + bias) - soft.impulse_scale * p.normal_impulse;
                let total = (p.normal_impulse + lambda).max(0.0);
                let lambda = total - p.normal_impulse;
                p.normal_impulse = total;
                p.max_normal_impulse = p.max_normal_impulse.max(total);
                p.normal.apply(&mut a, &mut b, n, lambda);
            }
            // Friction, within the disc |λ_t| <= μ λ_n.
            for p in points.iter_mut() {
                let old = p.tangent_impulse;
                let mut new = [
                    old[0] - p.tangent[0].mass * p.tangent[0].velocity(&a, &b, m.tangents[0]),
                    old[1] - p.tangent[1].mass * p.tangent[1].velocity(&a, &b, m.tangents[1]),
                ];
                let limit = m.friction * p.normal_impulse;
                let len2 = new[0] * new[0] + new[1] * new[1];
                if len2 > limit * limit {
                    let scale = limit / len2.sqrt();
                    new = [new[0] * scale, new[1] * scale];
                }
                p.tangent_impulse = new;
                p.tangent[0].apply(&mut a, &mut b, m.tangents[0], new[0] - old[0]);
                p.tangent[1].apply(&mut a, &mut b, m.tangents[1], new[1] - old[1]);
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
                let vn = p.normal.velocity(&a, &b, m.normal);
                let lambda = -p.normal.mass * (vn + m.restitution * p.relative_velocity);
                let total = (p.normal_impulse + lambda).max(0.0);
                let lambda = total - p.normal_impulse;
                p.normal_impulse = total;
                p.normal.apply(&mut a, &mut b, m.normal, lambda);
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
