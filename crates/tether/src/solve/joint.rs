//! Joint constraints: the seed's distance constraint, ball joints (with
//! optional swing and twist limits), hinges, sliders and welds.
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
//! **Rows.** Every other kind is a set of 1-D rows of one form,
//! `Ċ = l·(v₂ − v₁) + a₁·ω₁ + a₂·ω₂` (a [`JointRow`]), in six slots:
//!
//! | kind | 0 1 2 | 3 4 5 |
//! |---|---|---|
//! | ball | `x₂ − x₁` along the world axes | swing limit, twist limit, — |
//! | hinge | `x₂ − x₁` | `b·t₁`, `b·t₂` (axes aligned), angle limit or motor |
//! | slider | `t₁·d`, `t₂·d`, translation limit or motor | relative rotation |
//! | fixed | `x₂ − x₁` | relative rotation |
//!
//! with `t₁, t₂` A's joint axes perpendicular to its main axis `a`, `b` B's
//! main axis and `d = x₂ − x₁`. A row along an axis `t` that turns with A
//! has `Ċ = t·(v₂ − v₁) + (r₂ × t)·ω₂ − ((r₁ + d) × t)·ω₁`; the alignment
//! row `b·t` has `Ċ = (b × t)·(ω₂ − ω₁)`; the relative rotation
//! `θ = log(q₂ q₁⁻¹)` of the two joint frames has `θ̇ ≈ ω₂ − ω₁`, exact at
//! `θ = 0` (the Newton projection converges on it all the same). A hinge's
//! angle and a ball's twist are the twist of B's joint frame relative to
//! A's about the main axis, `2 atan2(q_x, q_w)` of `q₁⁻¹ q₂`; the swing is
//! the angle between the main axes, with rate `n·(ω₂ − ω₁)` about
//! `n = a × b / |a × b|`.
//!
//! A limit row acts only where the joint would pass the limit within the
//! substep (`C + h Ċ < 0`, with `C` the distance inside the limit), and
//! then pushes only: speculatively, it lets the joint close the gap `C` in
//! this substep and no more (`b = C/h`). A motor row is the implicit spring
//! and damper of [`Motor`]: integrating `f = k(x* − x) +
//! c(v* − ẋ)` at the end of the substep gives, for the substep's impulse
//! `λ = h f`,
//!
//! ```text
//! (m_c⁻¹ + γ) λ = −(Ċ + β (x − x*) − c′ v*),
//! γ = 1/(h (h k + c)),   β = k/(h k + c),   c′ = c/(h k + c)
//! ```
//!
//! clamped to `|λ| ≤ h f_max`: a velocity motor is `k = 0, c = ∞` (the
//! seed's `b = −v*`), a servo `k = ∞`.
//!
//! Anchors are re-rotated every substep by the body's rotation so far, so the
//! Jacobian follows the bodies as they turn.

use super::contact::rotation_vector;
use super::island::dense_spd_solve;
use super::lane::Velocity;
use super::row::Row as Row1;
use super::state::{apply_impulse, SolverMass, SolverState};
use super::{Soft, StepContext};
use crate::body::Body;
use crate::joint::{Joint, JointKind, Motor, Softness};
use crate::math::{atan2, skew};
use crate::{BodyHandle, Mat3, Quat, Vec3};

/// What a joint's kind needs at solve time.
#[derive(Copy, Clone, Debug)]
pub(super) enum Row {
    Distance { length: f32, drive_rate: f32, spring: Option<Soft> },
    /// An unlimited ball joint: three locked rows, solved as one 3×3 block.
    Ball,
    /// Every other kind, as rows (see the module's table).
    Rows(RowSet),
}

/// The kind-specific data of a joint solved as rows.
#[derive(Copy, Clone, Debug)]
pub(super) enum RowSet {
    LimitedBall { swing: Option<f32>, twist: Option<(f32, f32)> },
    Hinge { limits: Option<(f32, f32)>, motor: Option<Motor> },
    Slider { limits: Option<(f32, f32)>, motor: Option<Motor> },
    Fixed,
}

/// What a row does.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub(crate) enum RowKind {
    /// Unused this substep: no impulse.
    #[default]
    Off,
    /// Holds `C = 0`.
    Locked,
    /// Keeps `C >= 0` (pushes only).
    Limit,
    /// A drive: the implicit spring and damper of the module docs.
    Motor { gamma: f32, beta: f32, target: f32, damping_share: f32, target_velocity: f32, max: f32, servo: bool },
}

/// One row at the current poses: `Ċ = lin·(v_B − v_A) + ang_a·ω_A + ang_b·ω_B`
/// and its position error `C` (for a limit, the distance inside it; for a
/// motor, the joint's position `x`).
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub(crate) struct JointRow {
    pub(crate) lin: Vec3,
    pub(crate) ang_a: Vec3,
    pub(crate) ang_b: Vec3,
    pub(crate) c: f32,
    pub(crate) kind: RowKind,
}

impl JointRow {
    /// `Ċ` for the two bodies' velocities.
    #[inline]
    pub(super) fn velocity(&self, a: &SolverState, b: &SolverState) -> f32 {
        let v = self.lin.as_dvec3().dot((b.v - a.v).as_dvec3())
            + self.ang_a.as_dvec3().dot(a.w.as_dvec3())
            + self.ang_b.as_dvec3().dot(b.w.as_dvec3());
        v as f32
    }

    /// The velocity target as `Ċ + b = −γ λ`: `(b, γ)`, with `b` the
    /// position bias (when `use_bias`) or a motor's terms.
    pub(super) fn bias(&self, ctx: &StepContext, use_bias: bool) -> (f32, f32) {
        match self.kind {
            RowKind::Off => (0.0, 0.0),
            RowKind::Locked => (if use_bias { ctx.joint_soft.bias_rate * self.c } else { 0.0 }, 0.0),
            RowKind::Limit => {
                if self.c > 0.0 {
                    (self.c * ctx.inv_h, 0.0)
                } else if use_bias {
                    (ctx.joint_soft.bias_rate * self.c, 0.0)
                } else {
                    (0.0, 0.0)
                }
            }
            RowKind::Motor { gamma, beta, target, damping_share, target_velocity, servo, .. } => {
                // A servo pulls toward its target at the joints' bias rate
                // in every pass: it is an actuator, meant to add energy, so
                // the relax pass keeps its velocity (dropping it, as for a
                // locked row's drift, stopped a torque-limited servo, whose
                // relax pass spent the torque undoing the motion).
                let error = self.c - target;
                let position = if servo { ctx.joint_soft.bias_rate * error } else { beta * error };
                (position - damping_share * target_velocity, gamma)
            }
        }
    }

    /// Bounds on the substep's total impulse of the row.
    pub(super) fn bounds(&self) -> (f32, f32) {
        match self.kind {
            RowKind::Limit => (0.0, f32::INFINITY),
            RowKind::Motor { max, .. } => (-max, max),
            _ => (f32::NEG_INFINITY, f32::INFINITY),
        }
    }

    /// Whether the row is unused (a test of the variant alone: the derived
    /// comparison with `RowKind::Off` compared the motors' fields too).
    #[inline]
    pub(crate) fn is_off(&self) -> bool {
        matches!(self.kind, RowKind::Off)
    }

    /// Whether the Newton projection holds this row: locked rows, and
    /// limits already passed.
    pub(super) fn projected(&self) -> bool {
        match self.kind {
            RowKind::Locked => true,
            RowKind::Limit => self.c < 0.0,
            _ => false,
        }
    }

    fn set(lin: Vec3, ang_a: Vec3, ang_b: Vec3, c: f32, kind: RowKind) -> JointRow {
        JointRow { lin, ang_a, ang_b, c, kind }
    }

    /// The row negated (a limit from above).
    fn negated(mut self) -> JointRow {
        self.lin = -self.lin;
        self.ang_a = -self.ang_a;
        self.ang_b = -self.ang_b;
        self
    }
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
    /// The joint frames, world frame, at the step start.
    frame_a: Quat,
    frame_b: Quat,
    pub(super) row: Row,
    /// The iterative solver's accumulated impulse per row slot.
    pub(super) impulse: [f32; 6],
    /// The impulse per row slot this substep (the direct solver's, for
    /// bounds and soft rows).
    pub(super) substep: [f32; 6],
    /// Linear and angular impulse on B over the step so far.
    pub(super) total: (Vec3, Vec3),
    /// See [`Self::size`].
    size: f32,
    /// What the iterative passes read of a distance or ball joint's poses,
    /// made by the first pass at them (see [`solve`]).
    poses: PoseTerms,
}

/// The terms of a distance or unlimited ball joint's iterative row that
/// depend only on the poses (and the inverse inertias, which turn with
/// them): made once per pose epoch (the solver bumps it whenever positions
/// move) and read by every pass until then, the relax passes of one substep
/// and the biased passes of the next. The values are those each pass
/// computed for itself before, so results are the same bit for bit.
#[derive(Copy, Clone, Debug)]
struct PoseTerms {
    /// The epoch they were made at (`u32::MAX`: not yet).
    epoch: u32,
    r_a: Vec3,
    r_b: Vec3,
    /// Distance: the axis and the anchors' distance (0 below 1e-6: no
    /// axis); ball: the separation `d` and its length.
    axis: Vec3,
    length: f32,
    /// Distance: the seed's row along the axis; the axis as the warm start
    /// takes it (`normalize_or_zero`, a reciprocal, not the division).
    row: Row1<f32>,
    unit: Vec3,
    /// Ball: the inverse of the point mass matrix.
    inverse: Mat3,
}

impl Default for PoseTerms {
    fn default() -> PoseTerms {
        PoseTerms { epoch: u32::MAX, r_a: Vec3::ZERO, r_b: Vec3::ZERO, axis: Vec3::ZERO, length: 0.0, row: Row1::default(), unit: Vec3::ZERO, inverse: Mat3::ZERO }
    }
}

/// `q` with a non-negative scalar part (the same rotation).
fn positive(q: Quat) -> Quat {
    if q.w < 0.0 {
        -q
    } else {
        q
    }
}

/// The twist about x of the rotation `q`: `2 atan2(q_x, q_w)`, in (−π, π].
fn twist_angle(q: Quat) -> f32 {
    let q = positive(q);
    2.0 * atan2(q.x, q.w)
}

/// The exact rate of [`twist_angle`] of `q = q_A⁻¹ q_B` (`q_A` the joint
/// frame of A): `ψ̇ = g·(ω_B − ω_A)` with `g` in world coordinates. With
/// `q̇ = ½ (0, ω′) q` for the relative spin `ω′` in A's frame,
/// `ψ̇ = 2 (q_w q̇_x − q_x q̇_w)/(q_w² + q_x²)`, which is linear in `ω′`:
/// `(1, (q_w q_z + q_x q_y)/D, (q_x q_z − q_w q_y)/D)` with `D = q_w² + q_x²`.
/// (The bisector of the two axes, tried first, is only right without swing:
/// the Newton projection of a 0.8 rad swing took 3 to 17 steps on it.)
fn twist_gradient(frame_a: Quat, q: Quat) -> Vec3 {
    let q = positive(q);
    let d = (q.w * q.w + q.x * q.x).max(1e-12);
    frame_a * Vec3::new(1.0, (q.w * q.z + q.x * q.y) / d, (q.x * q.z - q.w * q.y) / d)
}

/// The three locked rows `x_B − x_A = d` along the world axes, for anchors
/// `r_a`, `r_b` from the centres of mass.
///
/// Written in place, row by row: returned as an array, the rows went
/// through a 216-byte `memcpy` (2% of a 500-link chain's step).
fn point_rows(r_a: Vec3, r_b: Vec3, d: Vec3, rows: &mut [JointRow]) {
    for ((row, e), c) in rows.iter_mut().zip([Vec3::X, Vec3::Y, Vec3::Z]).zip([d.x, d.y, d.z]) {
        *row = JointRow { lin: e, ang_a: -r_a.cross(e), ang_b: r_b.cross(e), c, kind: RowKind::Locked };
    }
}

/// Distance inside a limit (rad, or m for a slider) within which it is a
/// row even while the joint is not moving toward it: a joint resting on its
/// limit, a hair inside it after the projection, would otherwise lose the
/// row for a substep and sink into it again (a rod resting on a hinge limit
/// alternated between rest and 0.02 m/s into it, step after step).
const LIMIT_MARGIN: f32 = 1e-3;

/// Whether a limit `c` inside (rate `c_rate`) is a row this substep: it is
/// passed, or will be within the substep, or is within [`LIMIT_MARGIN`].
fn reached(c: f32, c_rate: f32, h: f32) -> bool {
    c < LIMIT_MARGIN || c + h * c_rate < 0.0
}

/// A joint position `x` against a range: the row `ẋ` (`lin`, `ang_a`,
/// `ang_b` of `ẋ`) as a limit on the nearer side, if the joint would pass it
/// within the substep `h` at its current rate `rate`, else `None` (with
/// `h = 0`, always: for measuring). A range of zero width is a locked row.
fn limit_row(x: f32, (lo, hi): (f32, f32), row: JointRow, rate: f32, h: f32) -> Option<JointRow> {
    if hi - lo <= 1e-6 {
        return Some(JointRow { c: x - lo, kind: RowKind::Locked, ..row });
    }
    let (c, c_rate, upper) = if x - lo < hi - x { (x - lo, rate, false) } else { (hi - x, -rate, true) };
    if h > 0.0 && !reached(c, c_rate, h) {
        return None;
    }
    let r = JointRow { c, kind: RowKind::Limit, ..row };
    Some(if upper { r.negated() } else { r })
}

/// The motor row's kind for substep `h`.
fn motor_kind(m: &Motor, h: f32) -> RowKind {
    let (k, c) = (m.stiffness, m.damping);
    let max = m.max_force * h;
    if k.is_infinite() {
        return RowKind::Motor { gamma: 0.0, beta: 0.0, target: m.target_position, damping_share: 1.0, target_velocity: m.target_velocity, max, servo: true };
    }
    if c.is_infinite() {
        return RowKind::Motor { gamma: 0.0, beta: 0.0, target: 0.0, damping_share: 1.0, target_velocity: m.target_velocity, max, servo: false };
    }
    let denominator = h * k + c;
    RowKind::Motor {
        gamma: 1.0 / (h * denominator),
        beta: k / denominator,
        target: m.target_position,
        damping_share: c / denominator,
        target_velocity: m.target_velocity,
        max,
        servo: false,
    }
}

impl JointConstraint {
    /// Current anchors (re-rotated by each body's rotation so far) and the
    /// separation vector `d = x_b − x_a`.
    fn geometry(&self, a: &SolverState, b: &SolverState) -> (Vec3, Vec3, Vec3) {
        let r_a = a.dq * self.r_a;
        let r_b = b.dq * self.r_b;
        (r_a, r_b, self.delta_center + (b.dp - a.dp) + r_b - r_a)
    }

    /// The joint frames at the current poses.
    fn frames(&self, a: &SolverState, b: &SolverState) -> (Quat, Quat) {
        (a.dq * self.frame_a, b.dq * self.frame_b)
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

    /// The rate the rows' `C` is driven at (a distance joint's changing
    /// rest length; zero for every other kind).
    pub(super) fn drive_rate(&self, elapsed: f32) -> f32 {
        match self.row {
            Row::Distance { length, drive_rate, .. } => Self::rest_length(length, drive_rate, elapsed).1,
            _ => 0.0,
        }
    }

    /// How many 3-row groups the direct solver gives this joint.
    pub(super) fn groups(&self) -> usize {
        match self.row {
            Row::Distance { .. } | Row::Ball => 1,
            Row::Rows(_) => 2,
        }
    }

    /// The joint's position along its free axis: a hinge's angle (rad), a
    /// slider's translation (m), a limited ball's twist; with its rate.
    pub(super) fn coordinate(&self, a: &SolverState, b: &SolverState) -> Option<(f32, f32)> {
        let (fa, fb) = self.frames(a, b);
        let axis = fa * Vec3::X;
        match self.row {
            Row::Rows(RowSet::Hinge { .. } | RowSet::LimitedBall { .. }) => {
                Some((twist_angle(fa.inverse() * fb), axis.dot(b.w - a.w)))
            }
            Row::Rows(RowSet::Slider { .. }) => {
                let (r_a, r_b, d) = self.geometry(a, b);
                let rate = axis.dot(b.point_velocity(r_b) - a.point_velocity(r_a + d)) + d.dot(a.w.cross(axis));
                Some((axis.dot(d), rate))
            }
            _ => None,
        }
    }

    /// The rows of the joint at the current poses (slot layout in the
    /// module docs), for a substep of `h`. Limits that will not be reached
    /// within it are [`RowKind::Off`]; with `h = 0`, every limit is a row
    /// (its nearer side; [`JointRow::projected`] once passed), and there are
    /// no motor rows (for measuring and projecting).
    pub(super) fn rows(&self, a: &SolverState, b: &SolverState, h: f32, elapsed: f32) -> [JointRow; 6] {
        let mut rows = [JointRow::default(); 6];
        self.rows_into(a, b, h, elapsed, &mut rows);
        rows
    }

    /// [`Self::rows`] into `rows` (whatever it held before).
    pub(super) fn rows_into(&self, a: &SolverState, b: &SolverState, h: f32, elapsed: f32, rows: &mut [JointRow; 6]) {
        *rows = [JointRow::default(); 6];
        if let Some(first) = self.simple_rows(a, b, elapsed) {
            rows[..3].copy_from_slice(&first);
            return;
        }
        let (r_a, r_b, d) = self.geometry(a, b);
        let point_rows = |rows: &mut [JointRow; 6]| point_rows(r_a, r_b, d, &mut rows[..3]);
        match self.row {
            Row::Distance { .. } | Row::Ball => unreachable!("simple rows"),
            Row::Rows(set) => {
                let (fa, fb) = self.frames(a, b);
                // A's frame's axes, each turned where a row needs it.
                let (axis, t1, t2) = (|| fa * Vec3::X, || fa * Vec3::Y, || fa * Vec3::Z);
                let axis_b = fb * Vec3::X;
                // A row of the relative rotation `log(q_B q_A⁻¹)`.
                let rotation_rows = |rows: &mut [JointRow; 6]| {
                    let theta = rotation_vector(positive(fb * fa.inverse()));
                    for (k, e) in [Vec3::X, Vec3::Y, Vec3::Z].into_iter().enumerate() {
                        rows[3 + k] = JointRow::set(Vec3::ZERO, -e, e, theta[k], RowKind::Locked);
                    }
                };
                // A row along an axis `t` turning with A.
                let along = |t: Vec3, kind: RowKind| JointRow::set(t, -(r_a + d).cross(t), r_b.cross(t), t.dot(d), kind);
                let relative = fa.inverse() * fb;
                let g = twist_gradient(fa, relative);
                let twist_row = JointRow::set(Vec3::ZERO, -g, g, 0.0, RowKind::Off);
                match set {
                    RowSet::LimitedBall { swing, twist } => {
                        point_rows(rows);
                        if let Some(cone) = swing {
                            let axis = axis();
                            let n = axis.cross(axis_b);
                            let sin = n.length();
                            let angle = atan2(sin, axis.dot(axis_b));
                            if sin > 1e-6 {
                                let n = n / sin;
                                // C = cone − θ, Ċ = −n·(ω_B − ω_A).
                                let row = JointRow::set(Vec3::ZERO, n, -n, cone - angle, RowKind::Limit);
                                if h == 0.0 || reached(row.c, row.velocity(a, b), h) {
                                    rows[3] = row;
                                }
                            }
                        }
                        if let Some(range) = twist {
                            let row = twist_row;
                            let x = twist_angle(relative);
                            if let Some(r) = limit_row(x, range, row, row.velocity(a, b), h) {
                                rows[4] = r;
                            }
                        }
                    }
                    RowSet::Hinge { limits, motor } => {
                        point_rows(rows);
                        for (k, t) in [t1(), t2()].into_iter().enumerate() {
                            let n = axis_b.cross(t);
                            rows[3 + k] = JointRow::set(Vec3::ZERO, -n, n, axis_b.dot(t), RowKind::Locked);
                        }
                        rows[5] = Self::free_row(twist_angle(relative), twist_row, limits, motor, a, b, h);
                    }
                    RowSet::Slider { limits, motor } => {
                        rows[0] = along(t1(), RowKind::Locked);
                        rows[1] = along(t2(), RowKind::Locked);
                        let row = along(axis(), RowKind::Off);
                        rows[2] = Self::free_row(row.c, row, limits, motor, a, b, h);
                        rotation_rows(rows);
                    }
                    RowSet::Fixed => {
                        point_rows(rows);
                        rotation_rows(rows);
                    }
                }
            }
        }
    }

    /// The rows of a distance or unlimited ball joint (one 3-row group, no
    /// limits, the same for every purpose), as [`Self::rows`] gives them;
    /// `None` for the other kinds.
    #[inline]
    pub(super) fn simple_rows(&self, a: &SolverState, b: &SolverState, elapsed: f32) -> Option<[JointRow; 3]> {
        let mut rows = [JointRow::default(); 3];
        self.simple_rows_into(a, b, elapsed, &mut rows).then_some(rows)
    }

    /// [`Self::simple_rows`] into `rows`; false (and `rows` as it was) for
    /// the other kinds.
    #[inline]
    pub(super) fn simple_rows_into(&self, a: &SolverState, b: &SolverState, elapsed: f32, rows: &mut [JointRow; 3]) -> bool {
        if let Row::Rows(_) = self.row {
            return false;
        }
        let (r_a, r_b, d) = self.geometry(a, b);
        match self.row {
            Row::Distance { length, drive_rate, .. } => {
                let n = d.normalize_or_zero();
                let len = d.length();
                let c = if len < 1e-6 { 0.0 } else { len - Self::rest_length(length, drive_rate, elapsed).0 };
                rows[0] = JointRow { lin: n, ang_a: -r_a.cross(n), ang_b: r_b.cross(n), c, kind: RowKind::Locked };
                rows[1] = JointRow::default();
                rows[2] = JointRow::default();
            }
            Row::Ball => point_rows(r_a, r_b, d, rows),
            Row::Rows(_) => return false,
        }
        true
    }

    /// The row on a hinge's or slider's free axis: its limit where it
    /// would be passed this substep, else its motor, else nothing.
    fn free_row(x: f32, row: JointRow, limits: Option<(f32, f32)>, motor: Option<Motor>, a: &SolverState, b: &SolverState, h: f32) -> JointRow {
        if let Some(range) = limits {
            if let Some(r) = limit_row(x, range, row, row.velocity(a, b), h) {
                return r;
            }
        }
        match motor {
            Some(m) if h > 0.0 => JointRow { c: x, kind: motor_kind(&m, h), ..row },
            _ => row,
        }
    }

    /// A length to measure the joint's error against: the rest length of a
    /// distance joint, the anchors' lever arms otherwise (at least 1 mm).
    pub(super) fn size(&self) -> f32 {
        self.size
    }

    /// The error of a set of rows: linear (m, the rows with a linear part)
    /// and angular (rad), each the length of its rows' `C`, limits counting
    /// only where passed.
    pub(super) fn row_errors(rows: &[JointRow]) -> (f32, f32) {
        let (mut lin, mut ang) = (0.0f32, 0.0f32);
        for r in rows {
            let c = match r.kind {
                RowKind::Locked => r.c,
                RowKind::Limit => r.c.min(0.0),
                _ => 0.0,
            };
            if r.lin == Vec3::ZERO {
                ang += c * c;
            } else {
                lin += c * c;
            }
        }
        (lin.sqrt(), ang.sqrt())
    }

    /// [`Self::row_errors`] with the limits apart: the locked rows' linear
    /// (m) and angular (rad) error, and the largest distance past a limit
    /// (rad, or m for a slider's).
    pub(super) fn locked_and_limit_errors(rows: &[JointRow]) -> (f32, f32, f32) {
        let (mut lin, mut ang, mut limit) = (0.0f32, 0.0f32, 0.0f32);
        for r in rows {
            match r.kind {
                RowKind::Locked if r.lin == Vec3::ZERO => ang += r.c * r.c,
                RowKind::Locked => lin += r.c * r.c,
                RowKind::Limit => limit = limit.max(-r.c),
                _ => {}
            }
        }
        (lin.sqrt(), ang.sqrt(), limit)
    }

    /// Adds `λ` to the substep's impulse of one slot and to the step's
    /// totals on B.
    pub(super) fn add_slot_impulse(&mut self, slot: usize, row: &JointRow, lambda: f32) {
        if lambda == 0.0 || row.is_off() {
            return;
        }
        self.substep[slot] += lambda;
        self.add_total(row, lambda);
    }

    /// Adds a row's impulse to the step's totals on B: linear for rows with
    /// a linear part, angular for the others.
    fn add_total(&mut self, row: &JointRow, lambda: f32) {
        let l = f64::from(lambda);
        if row.lin == Vec3::ZERO {
            self.total.1 += (row.ang_b.as_dvec3() * l).as_vec3();
        } else {
            self.total.0 += (row.lin.as_dvec3() * l).as_vec3();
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
        let a = j.body_a.map(&resolve);
        let mut c = JointConstraint::new(j, a.map(|a| &bodies[a]), &bodies[b], ctx.h);
        (c.a, c.b) = (a.unwrap_or(world_body) as u32, b as u32);
        if ctx.warm_starting {
            c.impulse = j.impulse;
        }
        out.push(c);
    }
}

impl JointConstraint {
    /// The constraint of joint `j` between its bodies as they are (`a`
    /// `None` for the world), for substeps of `h`; solver indices 0 and
    /// no impulse yet.
    fn new(j: &Joint, a: Option<&Body>, b: &Body, h: f32) -> JointConstraint {
        let r_b = b.rotation * (j.local_anchor_b - b.local_com);
        let (r_a, center_a, rotation_a) = match a {
            Some(x) => (x.rotation * (j.local_anchor_a - x.local_com), x.center, x.rotation),
            None => (Vec3::ZERO, j.local_anchor_a, Quat::IDENTITY),
        };
        let row = match j.kind {
            JointKind::Distance { length, softness, drive_rate } => Row::Distance {
                length,
                drive_rate,
                spring: match softness {
                    Softness::Rigid => None,
                    Softness::Spring { hertz, damping_ratio } => Some(Soft::new(hertz, damping_ratio, h)),
                },
            },
            JointKind::Ball { swing: None, twist: None } => Row::Ball,
            JointKind::Ball { swing, twist } => Row::Rows(RowSet::LimitedBall { swing, twist }),
            JointKind::Hinge { limits, motor } => Row::Rows(RowSet::Hinge { limits, motor }),
            JointKind::Slider { limits, motor } => Row::Rows(RowSet::Slider { limits, motor }),
            JointKind::Fixed => Row::Rows(RowSet::Fixed),
        };
        let size = match row {
            Row::Distance { length, .. } => length,
            _ => r_a.length() + r_b.length(),
        };
        JointConstraint {
            a: 0,
            b: 0,
            size: size.max(1e-3),
            r_a,
            r_b,
            delta_center: b.center - center_a,
            frame_a: (rotation_a * j.frame_a).normalize(),
            frame_b: (b.rotation * j.frame_b).normalize(),
            row,
            impulse: [0.0; 6],
            substep: [0.0; 6],
            total: (Vec3::ZERO, Vec3::ZERO),
            poses: PoseTerms::default(),
        }
    }
}

impl JointConstraint {
    /// Makes [`PoseTerms`] at the current poses unless they are this
    /// `epoch`'s already (a distance or unlimited ball joint).
    #[inline(always)]
    fn update_poses(&mut self, a: &SolverState, b: &SolverState, ma: &SolverMass, mb: &SolverMass, epoch: u32) {
        if self.poses.epoch != epoch {
            self.make_poses(a, b, ma, mb, epoch);
        }
    }

    #[inline(never)]
    fn make_poses(&mut self, a: &SolverState, b: &SolverState, ma: &SolverMass, mb: &SolverMass, epoch: u32) {
        let (r_a, r_b, d) = self.geometry(a, b);
        let mut p = PoseTerms { epoch, r_a, r_b, ..PoseTerms::default() };
        if let Row::Distance { .. } = self.row {
            p.unit = d.normalize_or_zero();
            let len = d.length();
            if len >= 1e-6 {
                p.axis = d / len;
                p.length = len;
                p.row = Row1::new(p.axis.into(), r_a.into(), r_b.into(), ma.inv_mass, mb.inv_mass, &ma.inv_i.into(), &mb.inv_i.into());
            }
        } else {
            (p.axis, p.length) = (d, d.length());
            p.inverse = point_mass_matrix(ma, mb, r_a, r_b).inverse();
        }
        self.poses = p;
    }
}

/// `Jᵀλ` of one row applied to its two bodies.
#[inline]
fn apply_row(row: &JointRow, lambda: f32, a: &mut SolverState, b: &mut SolverState, ma: &SolverMass, mb: &SolverMass) {
    let l = f64::from(lambda);
    let lin = (row.lin.as_dvec3() * l).as_vec3();
    a.v -= lin * ma.inv_mass;
    b.v += lin * mb.inv_mass;
    a.w += ma.inv_i * (row.ang_a.as_dvec3() * l).as_vec3();
    b.w += mb.inv_i * (row.ang_b.as_dvec3() * l).as_vec3();
}

/// `J_i M⁻¹ J_kᵀ` of two rows of one joint.
#[inline]
fn coupling(ri: &JointRow, rk: &JointRow, ma: &SolverMass, mb: &SolverMass) -> f64 {
    let (ia, ib) = (ma.inv_i.as_dmat3(), mb.inv_i.as_dmat3());
    let (ri_lin, ri_a, ri_b) = (ri.lin.as_dvec3(), ri.ang_a.as_dvec3(), ri.ang_b.as_dvec3());
    ri_lin.dot(rk.lin.as_dvec3()) * f64::from(ma.inv_mass + mb.inv_mass)
        + ri_a.dot(ia * rk.ang_a.as_dvec3())
        + ri_b.dot(ib * rk.ang_b.as_dvec3())
}

/// Re-applies the accumulated impulses of the iterative joints. Joints the
/// direct solver takes are not warm started: its solve is exact from any
/// starting velocity, and an impulse applied along last substep's Jacobian
/// would leave a part the projection cannot remove.
pub(crate) fn warm_start(
    joints: &mut [JointConstraint],
    in_forest: &[bool],
    states: &mut [SolverState],
    masses: &[SolverMass],
    ctx: &StepContext,
    elapsed: f32,
    epoch: u32,
) {
    for (k, j) in joints.iter_mut().enumerate() {
        if in_forest.get(k).copied().unwrap_or(false) {
            continue;
        }
        let (ia, ib) = (j.a as usize, j.b as usize);
        let (ma, mb) = (&masses[ia], &masses[ib]);
        if !matches!(j.row, Row::Rows(_)) {
            // As in `solve`: velocities only, of the bodies an impulse moves.
            j.update_poses(&states[ia], &states[ib], ma, mb, epoch);
            let impulse = match j.row {
                Row::Distance { .. } => j.poses.unit * j.impulse[0],
                _ => Vec3::from_slice(&j.impulse[..3]),
            };
            j.total.0 += impulse;
            apply_pair(states, (ia, ma, j.poses.r_a), (ib, mb, j.poses.r_b), impulse);
            continue;
        }
        if j.impulse.iter().any(|&l| l != 0.0) {
            let (mut a, mut b) = (states[ia], states[ib]);
            let rows = j.rows(&a, &b, ctx.h, elapsed);
            let impulse = j.impulse;
            for (row, &l) in rows.iter().zip(&impulse) {
                if !row.is_off() && l != 0.0 {
                    apply_row(row, l, &mut a, &mut b, ma, mb);
                    j.add_total(row, l);
                }
            }
            write_back(states, masses, j, a, b);
        }
    }
}

/// The seed's velocity update for an impulse `p` on B (at its anchor offset)
/// and `−p` on A, each applied by [`apply_impulse`] to the state itself, and
/// only to a body an impulse may move.
#[inline]
fn apply_pair(states: &mut [SolverState], a: (usize, &SolverMass, Vec3), b: (usize, &SolverMass, Vec3), p: Vec3) {
    for ((i, m, r), p) in [(a, -p), (b, p)] {
        if m.inv_mass > 0.0 {
            apply_impulse(&mut states[i], m, p, r);
        }
    }
}

/// One pass over the joints the direct solver does not take
/// (`in_forest[k]` false). `elapsed` is the time from the step start to the
/// end of this substep (where a driven rest length has got to).
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve(
    joints: &mut [JointConstraint],
    in_forest: &[bool],
    states: &mut [SolverState],
    masses: &[SolverMass],
    ctx: &StepContext,
    elapsed: f32,
    use_bias: bool,
    epoch: u32,
    measure: bool,
) -> Errors {
    let mut errors = Errors::default();
    for (k, j) in joints.iter_mut().enumerate() {
        if in_forest.get(k).copied().unwrap_or(false) {
            continue;
        }
        let (ia, ib) = (j.a as usize, j.b as usize);
        let (ma, mb) = (&masses[ia], &masses[ib]);
        let j_size = j.size();
        if !matches!(j.row, Row::Rows(_)) {
            // A distance or ball joint reads only the bodies' velocities
            // here (its pose terms hold what it needs of the poses) and
            // writes back only them, to the bodies an impulse may move.
            j.update_poses(&states[ia], &states[ib], ma, mb, epoch);
            let PoseTerms { r_a, r_b, axis, length: len, row, inverse, .. } = j.poses;
            let (mut va, mut vb) = (velocity(&states[ia]), velocity(&states[ib]));
            match &mut j.row {
                Row::Distance { length, drive_rate, spring } => {
                    if len == 0.0 {
                        // No direction: the seed's Normalise() of a zero vector.
                        continue;
                    }
                    let n = axis;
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
                    let jv = row.velocity(n.into(), &va, &vb);
                    if measure {
                        errors.add(c.abs(), c.abs() / j_size, (jv + bias).abs());
                    }
                    let lambda = row.impulse(jv, bias, soft.mass_scale, soft.impulse_scale, j.impulse[0]);
                    j.impulse[0] += lambda;
                    j.total.0 += n * lambda;
                    row.apply(n.into(), ma.inv_mass, mb.inv_mass, &mut va, &mut vb, lambda);
                }
                Row::Ball => {
                    let d = axis;
                    let soft = if use_bias { ctx.joint_soft } else { Soft::RIGID };
                    let bias = d * soft.bias_rate;
                    let (v_a, w_a, v_b, w_b): (Vec3, Vec3, Vec3, Vec3) = (va.v.into(), va.w.into(), vb.v.into(), vb.w.into());
                    let dv = (v_b + w_b.cross(r_b)) - (v_a + w_a.cross(r_a));
                    if measure {
                        errors.add(len, len / j_size, (dv + bias).length());
                    }
                    let impulse = Vec3::from_slice(&j.impulse[..3]);
                    let lambda = -(inverse * (dv + bias)) * soft.mass_scale - impulse * soft.impulse_scale;
                    (impulse + lambda).write_to_slice(&mut j.impulse[..3]);
                    j.total.0 += lambda;
                    apply_pair(states, (ia, ma, r_a), (ib, mb, r_b), lambda);
                    continue;
                }
                Row::Rows(_) => unreachable!("rows joints take the general path"),
            }
            for (i, m, v) in [(ia, ma, va), (ib, mb, vb)] {
                if m.inv_mass > 0.0 {
                    (states[i].v, states[i].w) = (v.v.into(), v.w.into());
                }
            }
            continue;
        }
        let (mut a, mut b) = (states[ia], states[ib]);
        let rows = j.rows(&a, &b, ctx.h, elapsed);
        let (lin, ang) = JointConstraint::row_errors(&rows);
        let mut residual = 0.0f32;
        let mut lambda = [0.0f32; 6];
        // Limits and motors first, one at a time, clamped on the
        // accumulated impulse, so that the locked rows have the last
        // word (the other order let a limit's impulse open a hinge's
        // anchor by 2.7 cm).
        for i in 0..6 {
            let row = &rows[i];
            match row.kind {
                RowKind::Off => j.impulse[i] = 0.0,
                RowKind::Locked => {}
                RowKind::Limit | RowKind::Motor { .. } => {
                    let m = coupling(row, row, ma, mb) as f32;
                    let (bias, gamma) = row.bias(ctx, use_bias);
                    let e = row.velocity(&a, &b) + bias;
                    if row.kind == RowKind::Limit {
                        residual = residual.max((-e).max(0.0));
                    }
                    let delta = -(e + gamma * j.impulse[i]) / (m + gamma).max(f32::MIN_POSITIVE);
                    let (lo, hi) = row.bounds();
                    let total = (j.impulse[i] + delta).clamp(lo, hi);
                    lambda[i] = total - j.impulse[i];
                    apply_row(row, lambda[i], &mut a, &mut b, ma, mb);
                }
            }
        }
        // The locked rows together: λ = −K⁻¹(JV + b), softened.
        let soft = if use_bias { ctx.joint_soft } else { Soft::RIGID };
        let mut locked = [0usize; 6];
        let mut n = 0;
        for (k, row) in rows.iter().enumerate() {
            if row.kind == RowKind::Locked {
                locked[n] = k;
                n += 1;
            }
        }
        let locked = &locked[..n];
        if n > 0 {
            let mut kmat = [0.0f64; 36];
            let mut rhs = [0.0f64; 6];
            for (p, &i) in locked.iter().enumerate() {
                for (q, &k) in locked.iter().enumerate() {
                    kmat[p * n + q] = coupling(&rows[i], &rows[k], ma, mb);
                }
                let (bias, _) = rows[i].bias(ctx, use_bias);
                let e = rows[i].velocity(&a, &b) + bias;
                residual = residual.max(e.abs());
                rhs[p] = -f64::from(e);
            }
            dense_spd_solve(&mut kmat[..n * n], &mut rhs[..n], n);
            for (p, &i) in locked.iter().enumerate() {
                lambda[i] = rhs[p] as f32 * soft.mass_scale - j.impulse[i] * soft.impulse_scale;
                apply_row(&rows[i], lambda[i], &mut a, &mut b, ma, mb);
            }
        }
        for i in 0..6 {
            if !rows[i].is_off() {
                j.impulse[i] += lambda[i];
            }
        }
        for (row, &l) in rows.iter().zip(&lambda) {
            if l != 0.0 && !row.is_off() {
                j.add_total(row, l);
            }
        }
        errors.add(lin, (lin / j_size).max(ang), residual);
        write_back(states, masses, j, a, b);
    }
    errors
}

/// Stores a joint's two bodies after an impulse, skipping any body nothing
/// can push (fixed, kinematic, the world anchor), which an impulse must
/// never touch: `0 × ∞` is NaN, and a fixed body's state is shared.
#[inline]
pub(super) fn write_back(states: &mut [SolverState], masses: &[SolverMass], j: &JointConstraint, a: SolverState, b: SolverState) {
    if masses[j.a as usize].inv_mass > 0.0 {
        states[j.a as usize] = a;
    }
    if masses[j.b as usize].inv_mass > 0.0 {
        states[j.b as usize] = b;
    }
}

/// The largest errors a pass over joints met: position (m), position
/// relative to the joint's size (or the angle, rad, where larger), and
/// velocity (m/s), each before the pass corrected it.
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

/// Saves impulses and step totals, and advances driven rest lengths. A
/// joint the direct solver took keeps its last substep's impulse (what it
/// would be warm started with, should it become iterative).
pub(crate) fn store(constraints: &[JointConstraint], in_forest: &[bool], joints: &mut [Joint], ctx: &StepContext) {
    for (k, (c, j)) in constraints.iter().zip(joints).enumerate() {
        j.impulse = if in_forest.get(k).copied().unwrap_or(false) { c.substep } else { c.impulse };
        j.step_impulse = c.total;
        if let JointKind::Distance { length, drive_rate, .. } = &mut j.kind {
            *length = (*length + *drive_rate * ctx.dt).max(0.0);
        }
    }
}

/// No pivot (see [`pivots`]).
pub(crate) const NO_PIVOT: u32 = u32::MAX;

/// For each body held at one point to a body that does not move with the
/// solve (the world, a fixed or kinematic body) by its only joint, one with
/// a point constraint (ball, limited ball, hinge, fixed): that joint, as
/// `2 k` (the body is its B) or `2 k + 1` (its A), into `pivot_of` (per
/// body, [`NO_PIVOT`] for the others); see [`JointConstraint::pivot`].
/// `moving(i)` is whether body `i` is dynamic. It depends only on which
/// joints there are and which bodies are dynamic.
pub(crate) fn pivots(constraints: &[JointConstraint], bodies: usize, moving: impl Fn(u32) -> bool, pivot_of: &mut Vec<u32>, held: &mut Vec<u8>) {
    pivot_of.clear();
    pivot_of.resize(bodies, NO_PIVOT);
    held.clear();
    held.resize(bodies, 0);
    for (k, c) in constraints.iter().enumerate() {
        let point = matches!(c.row, Row::Ball | Row::Rows(RowSet::LimitedBall { .. } | RowSet::Hinge { .. } | RowSet::Fixed));
        for (body, other, end) in [(c.b, c.a, 0), (c.a, c.b, 1)] {
            if (body as usize) < bodies && moving(body) {
                held[body as usize] = held[body as usize].saturating_add(1);
                if point && !moving(other) {
                    pivot_of[body as usize] = 2 * k as u32 + end;
                }
            }
        }
    }
    for (p, &n) in pivot_of.iter_mut().zip(held.iter()) {
        if n != 1 {
            *p = NO_PIVOT;
        }
    }
}

impl JointConstraint {
    /// The offset of a [`pivots`] entry's anchor from its body's centre of
    /// mass, at the step's start (world axes).
    pub(crate) fn pivot(&self, code: u32) -> Vec3 {
        if code & 1 == 0 {
            self.r_b
        } else {
            self.r_a
        }
    }
}

/// Starts a substep: the direct solver's per-substep impulses from zero.
pub(crate) fn begin_substep(constraints: &mut [JointConstraint]) {
    for c in constraints {
        c.substep = [0.0; 6];
    }
}

/// A joint's free coordinate and rate at the poses of a finished step
/// (`body_a` `None` for the world), for the public accessors.
pub(crate) fn joint_coordinate(j: &Joint, a: Option<&Body>, b: &Body) -> Option<(f32, f32)> {
    let state = |body: Option<&Body>| match body {
        Some(x) => SolverState { v: x.linear_velocity, w: x.angular_velocity, dp: Vec3::ZERO, dq: Quat::IDENTITY },
        None => SolverState::REST,
    };
    JointConstraint::new(j, a, b, 0.0).coordinate(&state(a), &state(Some(b)))
}

/// The errors of a joint at the poses of a finished step: linear (m) and
/// angular (rad), as the solver measures them.
pub(crate) fn joint_errors(j: &Joint, a: Option<&Body>, b: &Body) -> (f32, f32) {
    let rest = SolverState::REST;
    JointConstraint::row_errors(&JointConstraint::new(j, a, b, 0.0).rows(&rest, &rest, 0.0, 0.0))
}
