//! Joint constraints: the seed's distance constraint and a ball joint.
//!
//! **Distance.** With world anchors `x₁ = p₁ + r₁`, `x₂ = p₂ + r₂`,
//! `d = x₂ − x₁` and `n = d/|d|`, the constraint `C = |d| − L` has
//! `Ċ = n·(v₂ + ω₂ × r₂ − v₁ − ω₁ × r₁) = JV` with
//!
//! ```text
//! j1 = −n    j2 = −(r₁ × n)    j3 = n    j4 = r₂ × n
//! ```
//!
//! (the seed's rows; its ½(d² − L²) form gives the same rows scaled by
//! `|d|`, which changes λ but not the impulse `Jᵀλ`). The constraint mass is
//! `m_c = m₁⁻¹ j1·j1 + j2·I₁⁻¹ j2 + m₂⁻¹ j3·j3 + j4·I₂⁻¹ j4`, the impulse
//! `λ = −(JV + b)/m_c`, and the velocity update `v₁ += m₁⁻¹ j1 λ`,
//! `ω₁ += I₁⁻¹ j2 λ`, `v₂ += m₂⁻¹ j3 λ`, `ω₂ += I₂⁻¹ j4 λ`.
//!
//! The bias `b` has two parts. A soft position correction `bias_rate · C`
//! (see [`Soft`]; it removes energy: drift is damped out, never pumped in),
//! and the seed's energy-adding drive: with a rest length that changes at
//! `L̇ = drive_rate`, the velocity constraint becomes `JV = L̇`, i.e.
//! `b = −drive_rate`. The relax pass drops the position part and keeps the
//! drive.
//!
//! **Ball.** `C = x₂ − x₁` (three rows). Writing `[r]` for the cross-product
//! matrix, `J = (−1, [r₁], 1, −[r₂])`, and the constraint mass is the 3×3
//! `K = (m₁⁻¹ + m₂⁻¹) 1 − [r₁] I₁⁻¹ [r₁] − [r₂] I₂⁻¹ [r₂]`; `λ = −K⁻¹(JV + b)`.
//!
//! Anchors are re-rotated every substep by the body's rotation so far, so the
//! Jacobian follows the bodies as they turn.

use super::lane::Velocity;
use super::row::Row as Row1;
use super::state::{apply_impulse, SolverMass, SolverState};
use super::{Soft, StepContext};
use crate::body::Body;
use crate::joint::{Joint, JointKind, Softness};
use crate::math::skew;
use crate::{BodyHandle, Mat3, Vec3};
use glam::{DMat3, DVec3};

#[derive(Copy, Clone, Debug)]
pub(super) enum Row {
    Distance { length: f32, drive_rate: f32, spring: Option<Soft>, impulse: f32 },
    Ball { impulse: Vec3 },
}

/// A joint ready for solving.
#[derive(Copy, Clone, Debug)]
pub(crate) struct JointConstraint {
    pub(super) a: u32,
    pub(super) b: u32,
    /// Anchors relative to the centres of mass, world frame, step start.
    r_a: Vec3,
    r_b: Vec3,
    /// `center_b − center_a` at the step start.
    delta_center: Vec3,
    pub(super) row: Row,
}

impl JointConstraint {
    /// Current anchors (re-rotated by each body's rotation so far) and the
    /// separation vector `d = x_b − x_a`.
    fn geometry(&self, a: &SolverState, b: &SolverState) -> (Vec3, Vec3, Vec3) {
        let r_a = a.dq * self.r_a;
        let r_b = b.dq * self.r_b;
        (r_a, r_b, self.delta_center + (b.dp - a.dp) + r_b - r_a)
    }

    /// The rest length at `elapsed` into the step and its rate of change
    /// (a driven length stops at zero).
    fn rest_length(length: f32, drive_rate: f32, elapsed: f32) -> (f32, f32) {
        let l = length + drive_rate * elapsed;
        if l > 0.0 {
            (l, drive_rate)
        } else {
            (0.0, 0.0)
        }
    }

    /// `JV + b` per row (1 row for distance, 3 for ball): what the direct
    /// solver drives to zero. `b` is the position bias when `use_bias`,
    /// minus any drive rate.
    pub(super) fn velocity_error(
        &self,
        a: &SolverState,
        b: &SolverState,
        ctx: &StepContext,
        elapsed: f32,
        use_bias: bool,
    ) -> [f32; 3] {
        let (r_a, r_b, d) = self.geometry(a, b);
        let dv = b.point_velocity(r_b) - a.point_velocity(r_a);
        let bias_rate = if use_bias { ctx.joint_soft.bias_rate } else { 0.0 };
        match self.row {
            Row::Distance { length, drive_rate, .. } => {
                let len = d.length();
                if len < 1e-6 {
                    return [0.0; 3];
                }
                let (rest, rate) = Self::rest_length(length, drive_rate, elapsed);
                [(d / len).dot(dv) + bias_rate * (len - rest) - rate, 0.0, 0.0]
            }
            Row::Ball { .. } => (dv + d * bias_rate).to_array(),
        }
    }

    /// A length to measure the joint's error against: the rest length of a
    /// distance joint, the anchors' lever arms of a ball joint (at least
    /// 1 mm).
    pub(super) fn size(&self) -> f32 {
        let size = match self.row {
            Row::Distance { length, .. } => length,
            Row::Ball { .. } => self.r_a.length() + self.r_b.length(),
        };
        size.max(1e-3)
    }

    /// The position error `C` per row: `|d| − L` for distance, `d` for ball.
    pub(super) fn position_error(&self, a: &SolverState, b: &SolverState, elapsed: f32) -> [f32; 3] {
        let (_, _, d) = self.geometry(a, b);
        match self.row {
            Row::Distance { length, drive_rate, .. } => {
                let len = d.length();
                if len < 1e-6 {
                    return [0.0; 3];
                }
                [len - Self::rest_length(length, drive_rate, elapsed).0, 0.0, 0.0]
            }
            Row::Ball { .. } => d.to_array(),
        }
    }

    /// The Jacobian, transposed: for each body its linear and angular
    /// blocks `Jᵀ` (3×3, column `k` = row `k` of `J`; a distance joint has one
    /// row, and zero columns 1 and 2), as `[(lin_a, ang_a), (lin_b, ang_b)]`.
    pub(super) fn jacobian_t(&self, a: &SolverState, b: &SolverState) -> [(DMat3, DMat3); 2] {
        let (r_a, r_b, d) = self.geometry(a, b);
        let (r_a, r_b) = (r_a.as_dvec3(), r_b.as_dvec3());
        match self.row {
            Row::Distance { .. } => {
                let n = d.normalize_or_zero().as_dvec3();
                let col0 = |v: DVec3| DMat3::from_cols(v, DVec3::ZERO, DVec3::ZERO);
                [(col0(-n), col0(-r_a.cross(n))), (col0(n), col0(r_b.cross(n)))]
            }
            Row::Ball { .. } => {
                // Row k: e_k·(v_b + ω_b × r_b − v_a − ω_a × r_a), and
                // e_k·(ω × r) = (r × e_k)·ω: the angular block of Jᵀ is [r]×.
                let skew = |r: DVec3| DMat3::from_cols(r.cross(DVec3::X), r.cross(DVec3::Y), r.cross(DVec3::Z));
                [(-DMat3::IDENTITY, -skew(r_a)), (DMat3::IDENTITY, skew(r_b))]
            }
        }
    }

    /// The number of rows: 1 for distance, 3 for ball.
    pub(super) fn rows(&self) -> usize {
        match self.row {
            Row::Distance { .. } => 1,
            Row::Ball { .. } => 3,
        }
    }

    /// Adds to the accumulated impulse (first component only for distance).
    pub(super) fn add_impulse(&mut self, lambda: Vec3) {
        match &mut self.row {
            Row::Distance { impulse, .. } => *impulse += lambda.x,
            Row::Ball { impulse } => *impulse += lambda,
        }
    }
}

pub(crate) fn prepare(
    out: &mut Vec<JointConstraint>,
    ctx: &StepContext,
    joints: &[Joint],
    bodies: &[Body],
    resolve: &impl Fn(BodyHandle) -> usize,
    world_body: usize,
) {
    out.clear();
    for j in joints {
        let b = resolve(j.body_b);
        let bb = &bodies[b];
        let r_b = bb.rotation * (j.local_anchor_b - bb.local_com);
        let (a, r_a, center_a) = match j.body_a {
            Some(h) => {
                let a = resolve(h);
                let ba = &bodies[a];
                (a, ba.rotation * (j.local_anchor_a - ba.local_com), ba.center)
            }
            None => (world_body, Vec3::ZERO, j.local_anchor_a),
        };
        let row = match j.kind {
            JointKind::Distance { length, softness, drive_rate, impulse } => Row::Distance {
                length,
                drive_rate,
                spring: match softness {
                    Softness::Rigid => None,
                    Softness::Spring { hertz, damping_ratio } => Some(Soft::new(hertz, damping_ratio, ctx.h)),
                },
                impulse: if ctx.warm_starting { impulse } else { 0.0 },
            },
            JointKind::Ball { impulse } => Row::Ball { impulse: if ctx.warm_starting { impulse } else { Vec3::ZERO } },
        };
        out.push(JointConstraint { a: a as u32, b: b as u32, r_a, r_b, delta_center: bb.center - center_a, row });
    }
}

/// Re-applies the accumulated impulses of the iterative joints. Joints the
/// direct solver takes are not warm started: its solve is exact from any
/// starting velocity, and an impulse applied along last substep's Jacobian
/// would leave a part the projection cannot remove.
pub(crate) fn warm_start(joints: &[JointConstraint], in_forest: &[bool], states: &mut [SolverState], masses: &[SolverMass]) {
    for (k, j) in joints.iter().enumerate() {
        if in_forest.get(k).copied().unwrap_or(false) {
            continue;
        }
        let (mut a, mut b) = (states[j.a as usize], states[j.b as usize]);
        let (r_a, r_b, d) = j.geometry(&a, &b);
        let impulse = match j.row {
            Row::Distance { impulse, .. } => d.normalize_or_zero() * impulse,
            Row::Ball { impulse } => impulse,
        };
        apply_impulse(&mut a, &masses[j.a as usize], -impulse, r_a);
        apply_impulse(&mut b, &masses[j.b as usize], impulse, r_b);
        write_back(states, masses, j, a, b);
    }
}

/// One pass over the joints the direct solver does not take
/// (`in_forest[k]` false). `elapsed` is the time from the step start to the
/// end of this substep (where a driven rest length has got to).
pub(crate) fn solve(
    joints: &mut [JointConstraint],
    in_forest: &[bool],
    states: &mut [SolverState],
    masses: &[SolverMass],
    ctx: &StepContext,
    elapsed: f32,
    use_bias: bool,
) -> Errors {
    let mut errors = Errors::default();
    for (k, j) in joints.iter_mut().enumerate() {
        if in_forest.get(k).copied().unwrap_or(false) {
            continue;
        }
        let (mut a, mut b) = (states[j.a as usize], states[j.b as usize]);
        let (ma, mb) = (&masses[j.a as usize], &masses[j.b as usize]);
        let j_size = j.size();
        let (r_a, r_b, d) = j.geometry(&a, &b);
        let dv = b.point_velocity(r_b) - a.point_velocity(r_a);
        match &mut j.row {
            Row::Distance { length, drive_rate, spring, impulse } => {
                let len = d.length();
                if len < 1e-6 {
                    // No direction: the seed's Normalise() of a zero vector.
                    continue;
                }
                let n = d / len;
                let (rest, rate) = JointConstraint::rest_length(*length, *drive_rate, elapsed);
                let c = len - rest;
                let soft = match spring {
                    Some(s) => *s,
                    None if use_bias => ctx.joint_soft,
                    None => Soft::RIGID,
                };
                let position_bias = if spring.is_some() || use_bias { soft.bias_rate * c } else { 0.0 };
                let bias = position_bias - rate;
                // The seed's row along n: λ = −(JV + b)/m_c, softened (see `Soft`).
                let row = Row1::new(n.into(), r_a.into(), r_b.into(), ma.inv_mass, mb.inv_mass, &ma.inv_i.into(), &mb.inv_i.into());
                let (mut va, mut vb) = (velocity(&a), velocity(&b));
                let jv = row.velocity(n.into(), &va, &vb);
                errors.add(c.abs(), c.abs() / j_size, (jv + bias).abs());
                let lambda = row.impulse(jv, bias, soft.mass_scale, soft.impulse_scale, *impulse);
                *impulse += lambda;
                row.apply(n.into(), ma.inv_mass, mb.inv_mass, &mut va, &mut vb, lambda);
                (a.v, a.w, b.v, b.w) = (va.v.into(), va.w.into(), vb.v.into(), vb.w.into());
            }
            Row::Ball { impulse } => {
                let soft = if use_bias { ctx.joint_soft } else { Soft::RIGID };
                let bias = d * soft.bias_rate;
                errors.add(d.length(), d.length() / j_size, (dv + bias).length());
                let k = point_mass_matrix(ma, mb, r_a, r_b);
                let lambda = -(k.inverse() * (dv + bias)) * soft.mass_scale - *impulse * soft.impulse_scale;
                *impulse += lambda;
                apply_impulse(&mut a, ma, -lambda, r_a);
                apply_impulse(&mut b, mb, lambda, r_b);
            }
        }
        write_back(states, masses, j, a, b);
    }
    errors
}

/// Stores a joint's two bodies after an impulse, skipping any body nothing
/// can push (fixed, kinematic, the world anchor), which an impulse must
/// never touch: `0 × ∞` is NaN, and a fixed body's state is shared.
#[inline]
fn write_back(states: &mut [SolverState], masses: &[SolverMass], j: &JointConstraint, a: SolverState, b: SolverState) {
    if masses[j.a as usize].inv_mass > 0.0 {
        states[j.a as usize] = a;
    }
    if masses[j.b as usize].inv_mass > 0.0 {
        states[j.b as usize] = b;
    }
}

/// The largest errors a pass over joints met: position (m), position
/// relative to the joint's size, and velocity (m/s), each before the pass
/// corrected it.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub(crate) struct Errors {
    pub(crate) position: f32,
    pub(crate) relative: f32,
    pub(crate) velocity: f32,
}

impl Errors {
    pub(crate) fn add(&mut self, position: f32, relative: f32, velocity: f32) {
        self.position = self.position.max(position);
        self.relative = self.relative.max(relative);
        self.velocity = self.velocity.max(velocity);
    }
}

fn velocity(s: &SolverState) -> Velocity<f32> {
    Velocity { v: s.v.into(), w: s.w.into() }
}

/// `K = (m₁⁻¹ + m₂⁻¹) 1 − [r₁] I₁⁻¹ [r₁] − [r₂] I₂⁻¹ [r₂]`, never singular
/// while one body is dynamic (both inverse masses zero is refused earlier).
fn point_mass_matrix(a: &SolverMass, b: &SolverMass, r_a: Vec3, r_b: Vec3) -> Mat3 {
    let ca = skew(r_a);
    let cb = skew(r_b);
    Mat3::from_diagonal(Vec3::splat(a.inv_mass + b.inv_mass)) - ca * a.inv_i * ca - cb * b.inv_i * cb
}

/// Saves impulses and advances driven rest lengths.
pub(crate) fn store(constraints: &[JointConstraint], joints: &mut [Joint], ctx: &StepContext) {
    for (c, j) in constraints.iter().zip(joints) {
        match (&c.row, &mut j.kind) {
            (Row::Distance { impulse, .. }, JointKind::Distance { impulse: saved, length, drive_rate, .. }) => {
                *saved = *impulse;
                *length = (*length + *drive_rate * ctx.dt).max(0.0);
            }
            (Row::Ball { impulse }, JointKind::Ball { impulse: saved }) => *saved = *impulse,
            _ => unreachable!("constraints are prepared from these joints, in order"),
        }
    }
}
