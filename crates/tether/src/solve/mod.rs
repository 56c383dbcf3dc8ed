//! The constraint solver, run after the narrow phase. One step of length `dt`
//! is split into `substeps` of length `h` (soft-step substepping), and runs
//! these stages, each skipped when it has nothing to do:
//!
//! | stage | when | what |
//! |---|---|---|
//! | [`Stage::PrepareJoints`] | once | anchors, rest lengths, softness |
//! | [`Stage::PrepareContacts`] | once | anchors, constraint masses, friction and restitution data |
//! | [`Stage::IntegrateVelocities`] | each substep | gravity and damping |
//! | [`Stage::WarmStart`] | each substep | re-apply the impulses accumulated so far |
//! | [`Stage::Solve`] | each substep | `iterations` passes with the position-correcting bias |
//! | [`Stage::IntegratePositions`] | each substep | move bodies by `h · v` |
//! | [`Stage::Relax`] | each substep | `relax_iterations` passes without bias, removing the bias velocity |
//! | [`Stage::Restitution`] | once | bounce where contacts closed fast enough |
//! | [`Stage::StoreImpulses`] | once | keep the impulses for warm starting next step |
//!
//! A world without joints skips the joint work, a world without contacts the
//! contact work, and a world with neither only integrates. Every constraint
//! kind has the same verbs: prepare, warm start, solve (with or without bias),
//! store. A global solver for joint islands (exact for trees, in linear time)
//! is meant to slot in as another stage beside `Solve`, taking the islands'
//! joints out of the iterative pass.

mod contact;
mod graph;
mod island;
mod joint;
mod lane;
mod row;
mod soft;
mod stack;
mod state;

pub(crate) use island::KeptFactors;
pub(crate) use joint::{joint_coordinate, joint_errors, JointRow, RowKind};
pub(crate) use soft::Soft;

use crate::body::{world_inv_inertia, Body};
use crate::collide::narrow::ContactSet;
use crate::joint::Joint;
use crate::{BodyKind, Mat3, Quat, Vec3};
use glam::{Mat3A, Vec3A};
use state::{SolverMass, SolverState};
use std::time::{Duration, Instant};

/// The stages of a step, in order.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum Stage {
    /// Compute joint anchors and softness for the step.
    PrepareJoints,
    /// Compute contact anchors, constraint masses and restitution data.
    PrepareContacts,
    /// Apply gravity and damping to velocities.
    IntegrateVelocities,
    /// Apply the accumulated impulses.
    WarmStart,
    /// Solve every constraint with its bias.
    Solve,
    /// Integrate positions from velocities.
    IntegratePositions,
    /// Solve every constraint without position bias.
    Relax,
    /// Apply restitution.
    Restitution,
    /// Save impulses for the next step.
    StoreImpulses,
}

/// Settings of one step, derived from the world configuration.
#[derive(Copy, Clone, Debug)]
pub(crate) struct StepContext {
    pub(crate) dt: f32,
    pub(crate) h: f32,
    pub(crate) inv_h: f32,
    pub(crate) substeps: u32,
    /// Whether the step measures its stage times.
    pub(crate) profile: bool,
    pub(crate) iterations: u32,
    pub(crate) relax_iterations: u32,
    pub(crate) gravity: Vec3,
    /// Contacts between two movable bodies.
    pub(crate) contact_soft: Soft,
    /// Contacts against fixed or kinematic bodies: twice as stiff.
    pub(crate) static_soft: Soft,
    pub(crate) joint_soft: Soft,
    pub(crate) max_push: f32,
    pub(crate) restitution_threshold: f32,
    pub(crate) linear_slop: f32,
    pub(crate) warm_starting: bool,
    pub(crate) max_linear_speed: f32,
    pub(crate) direct_joints: bool,
}

/// Time spent in the solver's stages during the last step.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub(crate) struct SolverTimes {
    pub(crate) prepare: Duration,
    pub(crate) integrate: Duration,
    pub(crate) warm_start: Duration,
    pub(crate) solve: Duration,
    pub(crate) relax: Duration,
    pub(crate) restitution: Duration,
    pub(crate) store: Duration,
    /// The errors the step left, from work its passes already did.
    pub(crate) errors: SolverErrors,
    /// The direct joint solver's factorisations and Newton steps.
    pub(crate) factorizations: u32,
    pub(crate) newton_steps: u32,
}

/// How far from satisfied the constraints were at the end of a step.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub(crate) struct SolverErrors {
    /// Largest contact overlap after the last position update (m).
    pub(crate) penetration: f32,
    /// Largest joint error (m), and relative to the joint's size.
    pub(crate) joint: f32,
    pub(crate) joint_relative: f32,
    /// Largest velocity error a constraint row had before the last pass
    /// corrected it (m/s).
    pub(crate) velocity_residual: f32,
}

/// The solver's reusable buffers.
#[derive(Default, Clone)]
pub(crate) struct Solver {
    /// Hot state per body, plus one static body for world anchors.
    states: Vec<SolverState>,
    masses: Vec<SolverMass>,
    /// Per body: orientation at the step start, body-frame inverse inertia
    /// and inertia, and whether the inertia is the same about every axis.
    frames: Vec<Frame>,
    /// Per body: rotation vector since the step start (for contacts).
    theta: Vec<Vec3>,
    /// Per body: what preparing its contacts reads of it (see
    /// [`contact::ContactBody`]).
    contact_bodies: Vec<contact::ContactBody>,
    /// Per body, the joint that holds it at one point to the world (see
    /// `joint::pivots`), the topology it was found for, and scratch.
    pivot_of: Vec<u32>,
    pivot_version: Option<u64>,
    held: Vec<u8>,
    contacts: contact::ContactConstraints,
    joints: Vec<joint::JointConstraint>,
    forest: island::JointForest,
    dynamic: Vec<bool>,
    /// The topology version the forest was built for.
    forest_version: Option<u64>,
    /// Factorisations to make again once the forest is built, and the
    /// topology version they belong to (a world restored from a snapshot;
    /// joints as indices into the step's joints; see
    /// [`island::JointForest::adopt`]).
    pub(crate) restored: Option<(u64, KeptFactors)>,
    /// Bumped whenever positions move within a step: the iterative joints
    /// keep what they read of the poses while it holds (see `joint::solve`).
    pose_epoch: u32,
    /// Per solver body: whether it has a contact this step.
    touching: Vec<bool>,
    /// Per body: whether a joint holds it.
    jointed: Vec<bool>,
}

#[derive(Copy, Clone, Debug)]
struct Frame {
    rotation: Quat,
    inv_inertia: Mat3,
    /// The body-frame inertia over its trace (see [`unit_inertia`]).
    unit_inertia: Mat3A,
    /// Spheres and cubes: no gyroscopic torque, nothing to re-rotate.
    isotropic: bool,
}

/// Turn per substep (rad) below which the gyroscopic term is skipped.
const GYRO_NEGLIGIBLE: f32 = 1e-6;
/// Most Newton steps of [`gyroscopic`]'s midpoint equation...
const GYRO_NEWTON_STEPS: usize = 3;
/// ... which stops after a step smaller than this, relative to ω. Over ten
/// limited ragdolls' 10 s, half the terms stop after one step and the rest
/// after two (none took a third: three steps were always taken before).
const GYRO_CONVERGED: f32 = 1e-5;

/// The gyroscopic torque `−ω × Iω` of a spinning body, integrated with the
/// implicit midpoint rule: `I(ω₂ − ω₁) + h ω̄ × Iω̄ = 0`, `ω̄ = (ω₁ + ω₂)/2`,
/// solved by Newton's method. The midpoint rule keeps both `|Iω|` and
/// `ω·Iω` of Euler's equations; explicit Euler gains energy and blows up
/// for a spin about the intermediate axis, implicit Euler (tried first)
/// is stable but lost 6.6% of the energy over one and a half tumbles.
/// `w1` is in the body frame, `inertia` the body-frame tensor over its
/// trace ([`unit_inertia`]): the equation holds in any frame fixed over the
/// substep, and in the body's own the tensor needs no turning each substep.
fn gyroscopic(w1: Vec3A, inertia: &Mat3A, h: f32) -> Vec3A {
    let iw = inertia * w1;
    // Isotropic bodies (spheres, cubes) have no gyroscopic torque.
    if w1.cross(iw).length_squared() <= 1e-12 * iw.length_squared() * w1.length_squared() {
        return w1;
    }
    let mut w2 = w1;
    for _ in 0..GYRO_NEWTON_STEPS {
        let mid = 0.5 * (w1 + w2);
        let imid = inertia * mid;
        let residual = inertia * (w2 - w1) + mid.cross(imid) * h;
        // The Newton matrix `I + ½h ([ω̄] I − [Iω̄])`, column by column:
        // `I e_k + ½h (ω̄ × I e_k − Iω̄ × e_k)`.
        let column = |k: usize, e: Vec3A| inertia.col(k) + (mid.cross(inertia.col(k)) - imid.cross(e)) * (0.5 * h);
        let (x, y, z) = (column(0, Vec3A::X), column(1, Vec3A::Y), column(2, Vec3A::Z));
        // Cramer's rule: the inverse's rows are the columns' cross
        // products over the determinant.
        let (c0, c1, c2) = (y.cross(z), z.cross(x), x.cross(y));
        let det = z.dot(c2);
        if !(det.is_finite() && det.abs() > 0.0) {
            break;
        }
        let step = Vec3A::new(c0.dot(residual), c1.dot(residual), c2.dot(residual)) / det;
        w2 -= step;
        // The iteration converges quadratically: after a step this small
        // the next would be below f32's resolution of ω.
        if step.length_squared() <= GYRO_CONVERGED * GYRO_CONVERGED * w2.length_squared() {
            break;
        }
    }
    w2
}

/// A body-frame inertia tensor over its trace, for [`gyroscopic`]: the
/// equation is homogeneous in the inertia, and scaled to unit trace the
/// Newton matrix stays near 1 for a 2 mm hull of 5e-9 kg (its determinant
/// was a denormal, and its inverse overflowed). Zero for a tensor whose
/// trace is not a positive number (no gyroscopic term then).
fn unit_inertia(inertia: Mat3) -> Mat3A {
    let trace = inertia.x_axis.x + inertia.y_axis.y + inertia.z_axis.z;
    if trace.is_finite() && trace > 0.0 {
        Mat3A::from(inertia * (1.0 / trace))
    } else {
        Mat3A::ZERO
    }
}

/// Whether an inertia tensor is a multiple of the identity.
fn is_isotropic(m: Mat3) -> bool {
    let d = m.x_axis.x;
    m.y_axis.y == d && m.z_axis.z == d && m.x_axis.y == 0.0 && m.x_axis.z == 0.0 && m.y_axis.z == 0.0
        && m.y_axis.x == 0.0 && m.z_axis.x == 0.0 && m.z_axis.y == 0.0
}

/// The clock of a step's stage times, read only when the world profiles
/// (see [`World::set_profiling`](crate::World::set_profiling)): a clock read
/// costs some 30 ns, and a step reads it about thirty times, a sixth of a
/// one-pendulum step.
pub(crate) struct Laps(Option<Instant>);

impl Laps {
    /// Starts the clock, if `on`.
    pub(crate) fn start(on: bool) -> Laps {
        Laps(on.then(Instant::now))
    }

    /// Adds the time since the last lap (or the start) to `into`.
    pub(crate) fn lap(&mut self, into: &mut Duration) {
        if let Some(t) = &mut self.0 {
            let now = Instant::now();
            *into += now - *t;
            *t = now;
        }
    }
}

impl Solver {
    /// Advances `bodies` by one step, solving the contacts of `contact_set`
    /// and the `joints` (whose body handles `resolve` maps to dense indices).
    /// `sweeps[i]` bounds how far body `i` can move this step (the narrow
    /// phase's, empty if none was found): contacts farther apart than their
    /// bodies' sweeps allow cannot act (see `ContactConstraints::prepare`).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn step(
        &mut self,
        ctx: &StepContext,
        bodies: &mut [Body],
        sweeps: &[f32],
        contact_set: &mut ContactSet,
        joints: &mut [Joint],
        topology: u64,
        resolve: impl Fn(crate::BodyHandle) -> usize,
    ) -> SolverTimes {
        let mut times = SolverTimes::default();
        let mut t = Laps::start(ctx.profile);
        self.load(bodies);
        // The joints are prepared anew below, with no pose terms: epochs
        // need only differ within the step.
        self.pose_epoch = 0;
        let has_joints = !joints.is_empty();
        let has_contacts = !contact_set.manifolds.is_empty();
        // The world anchor of joints with no body A is this static body.
        let world_body = bodies.len();
        // Prepared even when empty: what the last step left here must never
        // be solved again (a body lifted off the floor stayed held up by the
        // floor's old contacts before this was so).
        joint::prepare(&mut self.joints, ctx, joints, bodies, &resolve, world_body);
        if !has_joints {
            self.forest_version = None;
        } else {
            // The forest depends only on which bodies are dynamic and which
            // joints exist: rebuilt when those change, not every step.
            let version = Some(topology).filter(|_| ctx.direct_joints);
            if version.is_none() {
                self.forest = island::JointForest::default();
            } else if self.forest_version != version {
                self.dynamic.clear();
                self.dynamic.extend(bodies.iter().map(Body::is_dynamic));
                self.dynamic.push(false);
                self.forest.build(&self.joints, &self.dynamic);
                if let Some((_, kept)) = self.restored.take().filter(|r| Some(r.0) == version) {
                    self.forest.adopt(&kept, &self.joints, self.states.len());
                }
            }
            self.forest_version = version;
        }
        self.restored = None;
        let direct = has_joints && !self.forest.is_empty();
        // The direct solver's factorisation follows the poses: made here,
        // and again each time positions move the Jacobian.
        if direct {
            self.forest.begin_step(&self.joints, &self.states, &self.masses, ctx);
        }
        // Bodies with joints: their contacts stay with the passes (the exact
        // contact solve of `stack` knows nothing of joints).
        self.jointed.clear();
        if has_joints {
            self.jointed.resize(self.states.len(), false);
        }
        for j in &self.joints {
            for body in [j.a, j.b] {
                if let Some(x) = self.jointed.get_mut(body as usize) {
                    *x = true;
                }
            }
        }
        self.contacts.prepare(ctx, contact_set, &self.contact_bodies, sweeps, &self.states, &self.masses, &self.jointed);
        if !has_joints {
            self.pivot_of.clear();
            self.pivot_version = None;
        } else if self.pivot_version != Some(topology) {
            joint::pivots(&self.joints, bodies.len(), |i| bodies.get(i as usize).is_some_and(Body::is_dynamic), &mut self.pivot_of, &mut self.held);
            self.pivot_version = Some(topology);
        }

        if direct {
            // Bodies with a contact, even one too far apart to be solved
            // this step. (Counting only the solved: the ragdolls took 8%
            // more instructions per step, more trees projected and
            // refactored in the relax pass, for no measured gain.)
            self.touching.clear();
            self.touching.resize(self.states.len(), false);
            for m in &contact_set.manifolds {
                self.touching[m.a as usize] = true;
                self.touching[m.b as usize] = true;
            }
            self.forest.mark_touching(&self.touching);
        }
        t.lap(&mut times.prepare);

        for substep in 0..ctx.substeps {
            self.integrate_velocities(ctx, bodies);
            t.lap(&mut times.integrate);
            let elapsed = ctx.h * (substep + 1) as f32;
            if has_joints {
                joint::begin_substep(&mut self.joints);
            }
            if ctx.warm_starting {
                if has_joints {
                    joint::warm_start(&mut self.joints, &self.forest.in_forest, &mut self.states, &self.masses, ctx, elapsed, self.pose_epoch);
                }
                if has_contacts {
                    self.contacts.warm_start(&mut self.states);
                }
                t.lap(&mut times.warm_start);
            }
            if has_contacts && substep == 0 {
                self.contacts.collide(&mut self.states, ctx);
            }
            for pass in 0..ctx.iterations {
                // The exact tree solve runs in every biased pass when
                // contacts act between them (only in the last one, it let
                // the contacts of a ragdoll pile open the joints more: 8.0
                // Newton steps per step instead of 4.7), once without
                // contacts (it is exact: again, it would change nothing).
                let tree_pass = direct && (has_contacts || pass + 1 == ctx.iterations);
                // The last of two or more passes solves the trees after the
                // contacts, so positions move along the joints: a contact
                // moves a jointed tree only as its joints let it, and the
                // projection after the position update has less to put
                // back. Measured on ten limited ragdolls (mean of six runs
                // nudged by 1 µm): 8.7% fewer instructions per step (fewer
                // Newton steps), the overlap 5.3 mm instead of 5.0, the car
                // on its hinges 0.5 mm instead of 0.8. With the trees after
                // the contacts in every pass the contacts lost their hold:
                // the ragdolls overlapped by 31 mm, the car's wheels the
                // ground by 11 mm.
                let trees_last = tree_pass && pass > 0 && pass + 1 == ctx.iterations;
                self.solve_pass(ctx, elapsed, true, tree_pass, has_contacts, false, trees_last);
            }
            t.lap(&mut times.solve);
            self.integrate_positions(ctx, has_joints);
            if direct {
                let last = substep + 1 == ctx.substeps;
                self.forest.post_stabilize(&self.joints, &mut self.states, &self.masses, ctx, elapsed, last);
                self.pose_epoch += 1;
            }
            if has_contacts {
                for (theta, s) in self.theta.iter_mut().zip(&self.states) {
                    *theta = contact::rotation_vector(s.dq);
                }
                self.contacts.update_separations(&self.states, &self.theta);
            }
            t.lap(&mut times.integrate);
            let last = substep + 1 == ctx.substeps;
            for pass in 0..ctx.relax_iterations {
                // The exact tree solve runs once, in the last relax pass
                // (before its contacts), for the trees that touch nothing
                // (see `JointForest::solve`): in every pass it measured no
                // better.
                let final_pass = pass + 1 == ctx.relax_iterations;
                let errors = self.solve_pass(ctx, elapsed, false, direct && final_pass, has_contacts, last && final_pass, false);
                if last && final_pass {
                    times.errors = errors;
                }
            }
            if has_contacts {
                self.contacts.end_substep(ctx.warm_starting);
            }
            t.lap(&mut times.relax);
        }

        if has_contacts {
            times.errors.penetration = self.contacts.max_penetration();
        }
        if direct {
            times.factorizations = self.forest.factorizations;
            times.newton_steps = self.forest.newton_steps;
            let (abs, rel) = self.forest.error;
            times.errors.joint = times.errors.joint.max(abs);
            times.errors.joint_relative = times.errors.joint_relative.max(rel);
        }
        if has_contacts {
            self.contacts.restitution(&mut self.states, ctx);
            t.lap(&mut times.restitution);
            self.contacts.store(contact_set, ctx.warm_starting);
        }
        if has_joints {
            joint::store(&self.joints, &self.forest.in_forest, joints, ctx);
        }
        self.write_back(bodies);
        t.lap(&mut times.store);
        times
    }

    /// What the next step may keep of the direct solver's factorisations
    /// (joints as indices into the last step's joints), if the forest they
    /// were made for is still the world's (`topology`).
    pub(crate) fn kept(&self, topology: u64) -> Option<KeptFactors> {
        (self.forest_version == Some(topology) && !self.forest.is_empty()).then(|| self.forest.kept(&self.joints))
    }

    /// Drops the direct solver's factorisations (the next step builds the
    /// forest again and factors every tree).
    pub(crate) fn forget_factors(&mut self) {
        self.forest_version = None;
        self.restored = None;
    }

    /// One pass over every constraint: iterative joints, the direct joint
    /// solve, then contacts, so contacts have the last word within a pass
    /// (the direct solve comes after the contacts where `trees_last`, see
    /// [`Self::step`]).
    ///
    /// Measured both ways. With the joints last in every pass, a contact
    /// could only move a jointed tree along its joints, but a pile of
    /// ragdolls overlapped the ground and each other by 5.8 cm (rapier:
    /// 0.9 cm); with the contacts last, 3.8 mm (the joints last in only the
    /// last biased pass is the balance the step keeps). The joints do not
    /// come apart either way: the Newton projection after each position
    /// update puts every tree back on its joints to 1e-6 of their size (1e-5
    /// in a small tree of even masses), so every chain of the catalog holds
    /// within 1e-4 of a link over 10 s in both orders. (Before that
    /// projection iterated to convergence, the contacts' last word tore
    /// folding chains.)
    #[allow(clippy::too_many_arguments)]
    fn solve_pass(&mut self, ctx: &StepContext, elapsed: f32, use_bias: bool, direct: bool, contacts: bool, measure: bool, trees_last: bool) -> SolverErrors {
        let mut errors = SolverErrors::default();
        if !self.joints.is_empty() {
            let e = joint::solve(&mut self.joints, &self.forest.in_forest, &mut self.states, &self.masses, ctx, elapsed, use_bias, self.pose_epoch, measure);
            errors.joint = e.position;
            errors.joint_relative = e.relative;
            errors.velocity_residual = e.velocity;
        }
        if direct && !trees_last {
            self.forest.solve(&mut self.joints, &mut self.states, &self.masses, ctx, elapsed, use_bias);
        }
        if contacts {
            let residual = self.contacts.solve(&mut self.states, ctx, use_bias, measure);
            errors.velocity_residual = errors.velocity_residual.max(residual);
        }
        if direct && trees_last {
            self.forest.solve(&mut self.joints, &mut self.states, &self.masses, ctx, elapsed, use_bias);
        }
        errors
    }

    /// Copies bodies into the solver's hot and cold arrays, plus one static
    /// body for world anchors.
    fn load(&mut self, bodies: &[Body]) {
        self.states.clear();
        self.masses.clear();
        self.frames.clear();
        self.contact_bodies.clear();
        let fixed = bodies.len() as u32 | lane::READ_ONLY;
        for (i, b) in bodies.iter().enumerate() {
            self.contact_bodies.push(contact::ContactBody::new(b, i as u32, fixed));
            let moving = b.kind != BodyKind::Fixed;
            self.states.push(SolverState {
                v: if moving { b.linear_velocity } else { Vec3::ZERO },
                w: if moving { b.angular_velocity } else { Vec3::ZERO },
                ..SolverState::REST
            });
            self.masses.push(if b.is_dynamic() {
                SolverMass { inv_mass: b.inv_mass, inv_i: b.inv_inertia_world() }
            } else {
                SolverMass::IMMOVABLE
            });
            self.frames.push(Frame {
                rotation: b.rotation,
                inv_inertia: b.inv_inertia_local,
                unit_inertia: unit_inertia(b.inertia_local),
                isotropic: is_isotropic(b.inertia_local),
            });
        }
        self.states.push(SolverState::REST);
        self.masses.push(SolverMass::IMMOVABLE);
        self.frames.push(Frame { rotation: Quat::IDENTITY, inv_inertia: Mat3::ZERO, unit_inertia: Mat3A::ZERO, isotropic: true });
        self.theta.clear();
        self.theta.resize(self.states.len(), Vec3::ZERO);
    }

    fn integrate_velocities(&mut self, ctx: &StepContext, bodies: &[Body]) {
        let h = ctx.h;
        for ((s, b), f) in self.states.iter_mut().zip(bodies).zip(&self.frames) {
            // Sleeping bodies are not integrated (the world hands the solver
            // no constraint of theirs).
            if !b.is_awake_dynamic() {
                continue;
            }
            let mut v = s.v + ctx.gravity * (b.gravity_scale * h);
            // Applied force and torque (world frame, about the centre of
            // mass): a = F/m, α = I⁻¹τ at the body's current orientation.
            if b.force != Vec3::ZERO {
                v += b.force * (b.inv_mass * h);
            }
            if b.torque != Vec3::ZERO {
                s.w += world_inv_inertia(f.inv_inertia, s.dq * f.rotation) * (b.torque * h);
            }
            // Implicit damping: v' = v / (1 + h c), stable for any rate.
            v *= 1.0 / (1.0 + h * b.linear_damping);
            // The gyroscopic change is of relative size h|ω|: nothing for
            // bodies about the same about every axis, and below f32's
            // resolution of a slow turn (a resting brick), so skipped there.
            let slow = s.w.length_squared() * h * h < GYRO_NEGLIGIBLE * GYRO_NEGLIGIBLE;
            let mut w = if f.isotropic || slow {
                s.w
            } else {
                let to_world = s.dq * f.rotation;
                let local = to_world.inverse() * Vec3A::from(s.w);
                // Only the change turns back to the world frame: turned in
                // and out whole, ω took the rounding of both turns each
                // substep, and a free tumbling box gained 1e-4 of its energy
                // in 6 s (3e-6 with the tensor turned instead).
                s.w + Vec3::from(to_world * (gyroscopic(local, &f.unit_inertia, h) - local))
            };
            w *= 1.0 / (1.0 + h * b.angular_damping);
            let speed = v.length();
            if speed > ctx.max_linear_speed {
                v *= ctx.max_linear_speed / speed;
            }
            s.v = v;
            s.w = w;
        }
    }

    /// Moves every body by its velocity over one substep. Rotation is the
    /// exact exponential map `q' = exp(½ h ω) q` of a constant ω, so free
    /// spin is integrated without error at any speed. The inverse inertia
    /// follows the rotation only where joints read it (contact rows use the
    /// step start's, folded in when they were prepared).
    ///
    /// A body held at one point to the world (or to a fixed or kinematic
    /// body) by its only joint (see `joint::pivots`) moves that point by
    /// its velocity and turns about it, its centre of mass on the arc: the
    /// same first-order motion as a step of its centre along its velocity,
    /// but one its joint holds. A hinged pendulum then needs no position
    /// projection (3.2 Newton steps a step before) and keeps the closed-form
    /// period to 3.6e-7 instead of 1.8e-5; instructions per run −16%.
    ///
    /// Tried and dropped: the same for every body of a tree hung from one
    /// point, walked outward from it, each joint's anchor moved with its
    /// velocity plus what the parent's anchor moved beyond its own (a
    /// distance joint's line turned at the rate the relative velocity turns
    /// it), so that `C' = C + h J v` for every joint. The Newton steps all
    /// but vanished (per step: 1:10⁴ bob 17.5 → 0.07, 100-link chain 4.3 →
    /// 1.0, 1,000-link chain 10.3 → 2.5, the dt = 0.1 s chain 24.7 → 1.6),
    /// but the 1:1000 and 1:10⁴ chains blew up (energy 117× and 60× their
    /// scale) and the 100-link chain's energy drifted 17% instead of 14%.
    /// The walk puts every joint's curvature on the bodies beyond it: the
    /// light links' fast jitter lifted the heavy bob, along the manifold,
    /// with no velocity to pay for it. The projection moves bodies along
    /// `M⁻¹ Jᵀ`, where a heavy body hardly moves; a single body hung from
    /// the world has nowhere else to put it, so there the two agree.
    /// Tried again for hung trees of ball joints whose masses are within 30×
    /// of each other only: Newton steps per step 100-link chain 4.3 → 1.0,
    /// 500-link 7.4 → 1.8, dt = 0.1 s 24.7 → 1.9, 1,000-link 10.3 → 2.5,
    /// but the energy drift (of its scale) grew from 0.14 to 0.17, 0.0085
    /// to 0.027, 0.17 to 2.1 (a gain) and 0.0025 to 0.17, and the chains
    /// folded into more contacts (the dt = 0.1 s chain 1,800 instead of
    /// 500, its step slower). With each walked body's velocity set to its
    /// walked motion, the drifts were the projection's again (0.0088, 0.18,
    /// 0.0039), but the 100-link chain blew up and the long ones stepped
    /// 40% slower.
    fn integrate_positions(&mut self, ctx: &StepContext, joints: bool) {
        self.pose_epoch += 1;
        let h = ctx.h;
        for (i, ((s, m), f)) in self.states.iter_mut().zip(&mut self.masses).zip(&self.frames).enumerate() {
            if s.v == Vec3::ZERO && s.w == Vec3::ZERO {
                continue;
            }
            let pivot = self.pivot_of.get(i).copied().unwrap_or(joint::NO_PIVOT);
            if pivot != joint::NO_PIVOT && s.w != Vec3::ZERO {
                // The pivot `r` from the centre of mass moves at its own
                // velocity; the centre follows it, `r` turned.
                let r0 = self.joints[pivot as usize / 2].pivot(pivot);
                let r = s.dq * r0;
                let turned = (Quat::from_scaled_axis(s.w * h) * s.dq).normalize();
                s.dp += (s.v + s.w.cross(r)) * h + r - turned * r0;
                s.dq = turned;
                if joints && m.inv_mass > 0.0 && !f.isotropic {
                    m.inv_i = world_inv_inertia(f.inv_inertia, s.dq * f.rotation);
                }
                continue;
            }
            s.dp += s.v * h;
            if s.w != Vec3::ZERO {
                s.dq = (Quat::from_scaled_axis(s.w * h) * s.dq).normalize();
                if joints && m.inv_mass > 0.0 && !f.isotropic {
                    m.inv_i = world_inv_inertia(f.inv_inertia, s.dq * f.rotation);
                }
            }
        }
    }

    fn write_back(&self, bodies: &mut [Body]) {
        for (b, s) in bodies.iter_mut().zip(&self.states) {
            if b.kind == BodyKind::Fixed || b.asleep {
                continue;
            }
            b.center += s.dp;
            b.rotation = (s.dq * b.rotation).normalize();
            if b.is_dynamic() {
                b.linear_velocity = s.v;
                b.angular_velocity = s.w;
            }
        }
    }
}
