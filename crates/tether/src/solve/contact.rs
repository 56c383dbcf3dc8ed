//! Contact constraints: non-penetration with clamped accumulated impulses,
//! Coulomb friction in the tangent plane, restitution, and speculative
//! contacts for points not yet touching.
//!
//! For a contact point with normal `n` (from A to B) and anchors `r_A`, `r_B`
//! from each centre of mass, the separation `C = (x_B + r_B − x_A − r_A)·n`
//! must stay ≥ 0. Differentiating, exactly as the seed does for its distance
//! constraint, gives the Jacobian of a [`Row`] along `n`:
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
//!
//! **Layout.** Manifolds are coloured ([`super::graph`]) so that no two of a
//! colour share a body that moves. Each colour is packed four manifolds to a
//! [`Block`] of `f32x4` lanes (structure of arrays: lane `i` is manifold
//! `i`), and solved with the same generic code as the overflow colour, whose
//! blocks hold one manifold in `f32`. A block's points are its lanes' points
//! side by side: point `k` of the block is point `k` of each lane's manifold,
//! or an empty row (mass zero, so no impulse) where that manifold has fewer.

use super::graph::{Colouring, OVERFLOW};
use super::stack::{Selection, StackSolver, MASS_RATIO};
use super::lane::{BodyIndex, Real, Velocity, M3, READ_ONLY, V3};
use super::row::Row;
use super::state::{SolverMass, SolverState};
use super::{Soft, StepContext};
use crate::body::Body;
use crate::collide::narrow::ContactSet;
use crate::math::{find_root, tangent_basis, union_min};
use crate::{BodyKind, Mat3, Quat, Vec3};
use wide::f32x4;

/// Most passes of the collision stage.
const COLLISION_PASSES: usize = 16;

/// The contact manifolds of one lane type, and the points they share.
#[derive(Clone, Debug)]
pub(super) struct Blocks<S: Real> {
    /// Whether any block has restitution.
    bouncy: bool,
    pub(super) blocks: Vec<Block<S>>,
    /// Per block, its friction (apart: only the relax passes, the warm
    /// start and the store read it).
    friction: Vec<Friction<S>>,
    pub(super) points: Vec<Point<S>>,
    /// Per block and lane: the manifold's index in the step's contact set
    /// (`u32::MAX` for an empty lane).
    source: Vec<[u32; 4]>,
}

impl<S: Real> Default for Blocks<S> {
    fn default() -> Self {
        Blocks { bouncy: false, blocks: Vec::new(), friction: Vec::new(), points: Vec::new(), source: Vec::new() }
    }
}

/// One manifold per lane: what its points share. Its friction is a
/// [`Friction`] beside it.
///
/// Every pass reads this; the biased passes (half of them) read nothing
/// else of the manifold but its points. Together with the friction, a
/// block of four lanes was 1 KB, of which the biased passes read a fifth,
/// and a pile too large for the cache streamed the rest through it all
/// the same.
#[derive(Copy, Clone, Debug)]
pub(super) struct Block<S: Real> {
    pub(super) a: S::Index,
    pub(super) b: S::Index,
    pub(super) normal: V3<S>,
    pub(super) inv_mass_a: S,
    pub(super) inv_mass_b: S,
    restitution: S,
    pub(super) slop: S,
    pub(super) soft: Soft<S>,
    /// Whether any lane has restitution.
    bouncy: bool,
    /// Whether [`StackSolver`] solves its normal rows (then the passes
    /// here solve only its friction).
    exact: bool,
    first: u32,
    count: u32,
}

/// A block's friction, one manifold per lane.
///
/// Friction acts at the manifold's centre, not at each point: two tangent
/// rows through the centroid of the points and one twist row about the
/// normal, each limited by `μ` times the manifold's total normal impulse
/// (the twist by `μ` times that and the points' mean distance from the
/// centre). Three rows instead of two per point, solved in the relax pass
/// only, where the normal impulses have converged most.
#[derive(Copy, Clone, Debug)]
struct Friction<S: Real> {
    tangents: [V3<S>; 2],
    friction: S,
    tangent: [Row<S>; 2],
    twist: Row<S>,
    tangent_impulse: [S; 2],
    twist_impulse: S,
    /// Mean distance of the points from their centroid (m).
    twist_radius: S,
    /// Whether any lane has a twist radius.
    twists: bool,
}

impl<S: Real> Block<S> {
    /// Where the block's points are in its `Blocks::points`.
    #[inline]
    pub(super) fn points(&self) -> std::ops::Range<usize> {
        self.first as usize..(self.first + self.count) as usize
    }
}

/// Point `k` of each lane's manifold.
#[derive(Copy, Clone, Debug, Default)]
pub(super) struct Point<S> {
    pub(super) normal: Row<S>,
    /// Separation at detection time.
    separation: S,
    /// Separation now, updated after each position integration.
    pub(super) current: S,
    pub(super) normal_impulse: S,
    pub(super) max_normal_impulse: S,
    /// Normal velocity at the step start (for restitution).
    relative_velocity: S,
    /// The normal impulse applied over the whole step so far, N·s: each
    /// substep's accumulated impulse (warm start included), the collision
    /// stage's and restitution's.
    step_impulse: S,
}

/// How much farther apart than their bodies' sweeps allow a manifold's
/// points may be and still be solved: slack for what a sweep leaves out,
/// a body pushed by another within the step moving faster than it did.
/// Manifolds are left out only in groups of bodies joined by manifolds
/// that each move at most this much in the step: one body pushed by
/// another there moves about twice that at most, within the slack plus
/// the sweeps. In a group with a faster body (a box falling onto a pile,
/// a ball thrown into a row of others), every manifold is solved, as a
/// push can travel from body to body through the gaps within the step.
const FAR_SLACK: f32 = 0.005;

/// The colour of a manifold left out of the solve (after [`OVERFLOW`]).
const SKIPPED: u8 = OVERFLOW + 1;

/// All contact constraints of a step.
#[derive(Default, Clone)]
pub(crate) struct ContactConstraints {
    wide: Blocks<f32x4>,
    overflow: Blocks<f32>,
    colours: Vec<u8>,
    order: Vec<u32>,
    /// Scratch of the sort into `order`: where each bucket starts.
    buckets: Vec<u32>,
    /// Per manifold: whether it is solved; and how many are (the first of
    /// `order`, the others after them).
    solved: Vec<bool>,
    live: usize,
    /// Scratch of `prepare`: the groups of dynamic bodies manifolds join
    /// (union-find parents), and per group root whether a body of it moves
    /// fast.
    groups: Vec<u32>,
    fast: Vec<bool>,
    colouring: Colouring,
    /// Islands of large mass ratios, solved exactly (their manifolds are
    /// scalar blocks with `exact` set), and per manifold whether it is in
    /// one, and the island's id.
    stack: StackSolver,
    selection: Selection,
    exact: Vec<bool>,
    island: Vec<u32>,
    /// Per manifold and per point, what building blocks reads of them,
    /// made in the contact set's order (see [`Digest`]).
    digests: Vec<Digest>,
    point_digests: Vec<PointDigest>,
}

/// What building a block reads of one manifold, made in one pass over the
/// contact set in its own order. Blocks take manifolds colour by colour, a
/// sparse sweep over the whole set for each colour; of a manifold's 100
/// bytes and its points' 80 each, these 64 and 20 are what they read (the
/// first read of a manifold's points was the hottest instruction of
/// preparing the 2,016-box pyramid).
#[derive(Copy, Clone, Debug, Default)]
struct Digest {
    a: u32,
    b: u32,
    normal: Vec3,
    /// The centroid of the points, their mean distance from it, and the
    /// warm-start friction (each point holds its share) and twist.
    centroid: Vec3,
    radius: f32,
    friction_impulse: Vec3,
    twist_impulse: f32,
    /// Its points in `point_digests`.
    first: u32,
    count: u32,
}

/// The digest of manifold `m` of `set`, its points appended to `points`.
#[inline]
fn digest(ctx: &StepContext, set: &ContactSet, m: &crate::collide::narrow::Manifold, points: &mut Vec<PointDigest>) -> Digest {
    let of_m = set.points_of(m);
    let first = points.len();
    let warm = ctx.warm_starting;
    let mut sum = Vec3::ZERO;
    let (mut friction_impulse, mut twist_impulse) = (Vec3::ZERO, 0.0f32);
    for p in of_m {
        let mid = 0.5 * (p.point_a + p.point_b);
        sum += mid;
        points.push(PointDigest { mid, separation: p.separation, impulse: if warm { p.normal_impulse } else { 0.0 } });
        if warm {
            let along = p.tangent_impulse.dot(m.normal);
            twist_impulse += along;
            friction_impulse += p.tangent_impulse - m.normal * along;
        }
    }
    let n = of_m.len() as f32;
    let centroid = sum / n;
    let mut spread = 0.0f32;
    for p in &points[first..] {
        spread += p.mid.distance(centroid);
    }
    let radius = spread / n;
    Digest { a: m.a, b: m.b, normal: m.normal, centroid, radius, friction_impulse, twist_impulse, first: first as u32, count: m.count }
}

/// What building a block reads of one point (see [`Digest`]).
#[derive(Copy, Clone, Debug, Default)]
struct PointDigest {
    /// Halfway between the two bodies' points.
    mid: Vec3,
    separation: f32,
    /// The warm-start normal impulse.
    impulse: f32,
}

/// The small rotation `θ` with `q = exp(θ/2)`.
#[inline]
pub(crate) fn rotation_vector(q: Quat) -> Vec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let s = Vec3::new(q.x, q.y, q.z);
    let sin_half = s.length();
    if sin_half < 1e-4 {
        // 2 asin(x)/x = 2 + x²/3 + …: the first order is exact to 1e-8 here.
        return s * 2.0;
    }
    s * (2.0 * sin_half.atan2(q.w) / sin_half)
}

/// What preparing contacts reads of a body, one small record per body in
/// body order, made while the solver loads the bodies: a manifold's two
/// bodies are read in colour order, far apart in memory, and each was three
/// cache lines of a `Body` (the body's kind alone, the first read, was 8% of
/// preparing 8,000 balls).
#[derive(Copy, Clone, Debug)]
pub(crate) struct ContactBody {
    center: Vec3,
    /// The collider's bounding radius.
    radius: f32,
    friction: f32,
    restitution: f32,
    /// Its index in the solver: fixed bodies name the static state
    /// `fixed`, kinematic bodies are read but never written.
    index: BodyIndex,
    dynamic: bool,
}

impl ContactBody {
    /// Body `dense` of the world's bodies; `fixed` names the static state.
    pub(crate) fn new(b: &Body, dense: u32, fixed: BodyIndex) -> ContactBody {
        let index = match b.kind {
            BodyKind::Fixed => fixed,
            BodyKind::Kinematic => dense | READ_ONLY,
            BodyKind::Dynamic => dense,
        };
        ContactBody {
            center: b.center,
            radius: b.collider.bounding_radius,
            friction: b.friction,
            restitution: b.restitution,
            index,
            dynamic: b.is_dynamic(),
        }
    }

    fn is_dynamic(&self) -> bool {
        self.dynamic
    }
}

impl ContactConstraints {
    /// Colours the manifolds, then builds the rows of every contact point
    /// straight into lanes.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn prepare(
        &mut self,
        ctx: &StepContext,
        set: &ContactSet,
        bodies: &[ContactBody],
        sweeps: &[f32],
        states: &[SolverState],
        masses: &[SolverMass],
        jointed: &[bool],
    ) {
        // Only a world whose dynamic masses differ that much can have such
        // an island (most have none, and skip the search).
        let (light, heavy) = masses
            .iter()
            .filter(|m| m.inv_mass > 0.0)
            .fold((f32::INFINITY, 0.0f32), |(l, h), m| (l.min(1.0 / m.inv_mass), h.max(1.0 / m.inv_mass)));
        self.exact.clear();
        if heavy >= MASS_RATIO * light {
            self.selection.select(
                bodies.len(),
                set.manifolds.iter().map(|m| (m.a, m.b, m.count)),
                |i| bodies[i as usize].is_dynamic().then(|| 1.0 / masses[i as usize].inv_mass),
                |i| jointed.get(i as usize).copied().unwrap_or(false),
                &mut self.exact,
                &mut self.island,
            );
        }
        // A manifold whose every point is farther apart than its bodies can
        // close this step (their sweeps), plus `FAR_SLACK`, cannot act, and
        // is left out of the solve, but only among bodies that all move
        // slowly (see `FAR_SLACK`). (The narrow phase finds points up to the
        // contact margin beyond the sweeps, so that points stay usable for
        // several steps; of the points it found, 38% of the mesh bowl's and
        // 32% of the pyramid's, the side faces of neighbouring boxes, were
        // more than 5 mm apart, and 0.3% of those were ever pushed.)
        let sweep = |i: u32| sweeps.get(i as usize).copied().unwrap_or(f32::INFINITY);
        self.solved.clear();
        self.digests.clear();
        self.point_digests.clear();
        for (i, m) in set.manifolds.iter().enumerate() {
            let keep = FAR_SLACK + sweep(m.a) + sweep(m.b);
            let near = set.points_of(m).iter().any(|p| p.separation <= keep);
            let solved = near || self.exact.get(i).copied().unwrap_or(false);
            self.solved.push(solved);
            // (A manifold left out has none, unless a fast body of its
            // group brings it back below.)
            self.digests.push(if solved { digest(ctx, set, m, &mut self.point_digests) } else { Digest::default() });
        }
        if self.solved.iter().any(|&s| !s) {
            // The groups, and those with a fast body: all of theirs solved.
            let groups = &mut self.groups;
            groups.clear();
            groups.extend(0..bodies.len() as u32);
            for m in &set.manifolds {
                if bodies[m.a as usize].is_dynamic() && bodies[m.b as usize].is_dynamic() {
                    union_min(groups, m.a, m.b);
                }
            }
            self.fast.clear();
            self.fast.resize(bodies.len(), false);
            for i in 0..bodies.len() as u32 {
                if bodies[i as usize].is_dynamic() && sweep(i) > FAR_SLACK {
                    let root = find_root(groups, i);
                    self.fast[root as usize] = true;
                }
            }
            for ((m, solved), d) in set.manifolds.iter().zip(&mut self.solved).zip(&mut self.digests) {
                if !*solved {
                    let mut fast = |i: u32| bodies[i as usize].is_dynamic() && self.fast[find_root(groups, i) as usize];
                    *solved = fast(m.a) || fast(m.b);
                    if *solved {
                        *d = digest(ctx, set, m, &mut self.point_digests);
                    }
                }
            }
        }
        let dynamic = |i: u32| bodies[i as usize].is_dynamic().then_some(i);
        let solved = &self.solved;
        self.colouring.colour(
            bodies.len(),
            set.manifolds.iter().zip(solved).map(|(m, &s)| if s { (dynamic(m.a), dynamic(m.b)) } else { (None, None) }),
            &mut self.colours,
        );
        for (c, &s) in self.colours.iter_mut().zip(solved) {
            if !s {
                *c = SKIPPED;
            }
        }
        // The exact islands' manifolds are solved one at a time (scalar).
        for (c, &exact) in self.colours.iter_mut().zip(&self.exact) {
            if exact {
                *c = OVERFLOW;
            }
        }
        // Manifolds by colour, and within a colour by their number of
        // points, most first: a block solves as many rows as its largest
        // lane has points, so lanes of alike manifolds waste fewer. (Within
        // a colour no two share a moving body, so the order changes no
        // result; the overflow, solved one manifold after another, keeps
        // the contact set's order.) The skipped come last.
        // A counting sort, stable, so by manifold index within a bucket:
        // the order of the comparison sort by (colour, points, index), in
        // linear time (the comparison sort took 5% of a step of 200 boxes
        // in a mesh bowl).
        let colours = &self.colours;
        let manifolds = &set.manifolds;
        let most = manifolds.iter().map(|m| m.count).max().unwrap_or(0) as usize;
        let bucket = |i: usize| {
            let c = colours[i] as usize;
            c * (most + 1) + if c >= OVERFLOW as usize { 0 } else { most - manifolds[i].count as usize }
        };
        self.buckets.clear();
        self.buckets.resize((SKIPPED as usize + 1) * (most + 1) + 1, 0);
        for i in 0..manifolds.len() {
            self.buckets[bucket(i) + 1] += 1;
        }
        for k in 1..self.buckets.len() {
            self.buckets[k] += self.buckets[k - 1];
        }
        self.order.clear();
        self.order.resize(manifolds.len(), 0);
        for i in 0..manifolds.len() {
            let at = &mut self.buckets[bucket(i)];
            self.order[*at as usize] = i as u32;
            *at += 1;
        }
        self.live = solved.iter().filter(|&&s| s).count();
        let live = &self.order[..self.live];
        let split = live.partition_point(|&i| colours[i as usize] != OVERFLOW);
        let (coloured, rest) = live.split_at(split);
        let input = Input { ctx, digests: &self.digests, points: &self.point_digests, bodies, states, masses };
        self.wide.clear();
        for run in coloured.chunk_by(|&i, &j| colours[i as usize] == colours[j as usize]) {
            for lanes in run.chunks(4) {
                self.wide.push(&input, lanes);
            }
        }
        self.overflow.clear();
        for &i in rest {
            self.overflow.push(&input, &[i]);
        }
        self.stack.clear();
        if self.exact.iter().any(|&e| e) {
            // Each island's blocks together, islands in order of their id.
            let mut members: Vec<(u32, u32)> = rest
                .iter()
                .enumerate()
                .filter(|&(_, &m)| self.exact[m as usize])
                .map(|(k, &m)| (self.island[m as usize], k as u32))
                .collect();
            members.sort_unstable();
            for run in members.chunk_by(|x, y| x.0 == y.0) {
                let blocks: Vec<u32> = run.iter().map(|&(_, k)| k).collect();
                for &k in &blocks {
                    self.overflow.blocks[k as usize].exact = true;
                }
                self.stack.push(&self.overflow, &blocks);
            }
        }
    }

    /// Re-applies the impulses accumulated so far.
    pub(crate) fn warm_start(&self, states: &mut [SolverState]) {
        self.wide.warm_start(states);
        self.overflow.warm_start(states);
    }

    /// The separation of every point at the current poses, to first order in
    /// the motion since the step start: it changes by `n·Δp + θ_B·(r_B × n)
    /// − θ_A·(r_A × n)`. `theta` holds each body's rotation vector.
    pub(crate) fn update_separations(&mut self, states: &[SolverState], theta: &[Vec3]) {
        self.wide.update_separations(states, theta);
        self.overflow.update_separations(states, theta);
    }

    /// One pass over every contact, with the position bias or without
    /// (relax, which solves friction too). With `measure`, returns the
    /// largest normal velocity error a pushing point had before this pass
    /// corrected it (m/s): how far the pass before it was from converged
    /// (zero otherwise, for the stack solver's islands aside).
    pub(crate) fn solve(&mut self, states: &mut [SolverState], ctx: &StepContext, use_bias: bool, measure: bool) -> f32 {
        let exact = if self.stack.is_empty() { 0.0 } else { self.stack.solve(&mut self.overflow, states, ctx, use_bias) };
        let a = self.wide.solve(states, ctx, use_bias, measure);
        a.max(self.overflow.solve(states, ctx, use_bias, measure)).max(exact)
    }

    /// Collisions, before the first substep's solve (after its gravity):
    /// every point that closes within the step faster than the restitution
    /// threshold gets the impulse that reverses its normal velocity times
    /// `e`, point after point, pass after pass, until none is left
    /// approaching (at most [`COLLISION_PASSES`]).
    ///
    /// Resolving impacts one contact at a time, with each contact's velocity
    /// as the impacts before it left it, is how a collision travels through
    /// touching bodies (Guendelman, Bridson and Fedkiw 2003 separate
    /// collisions from contacts the same way). Measured on a cradle of five
    /// balls at `e = 1`: restitution applied after the solve, from each
    /// point's approach speed at the step start, kept 48% of the energy (the
    /// resting balls never "approached", so they took the impact
    /// inelastically; rapier keeps 70%); resolved here, first.
    /// Bodies closing over the step bounce at its start, up to one step
    /// before they touch. (Tried: a collision stage in every substep, over
    /// the substep's closing; the cradle then gained 122% of its energy.)
    pub(crate) fn collide(&mut self, states: &mut [SolverState], ctx: &StepContext) {
        if !self.wide.bouncy && !self.overflow.bouncy {
            return;
        }
        for _ in 0..COLLISION_PASSES {
            let hit = self.wide.collide(states, ctx) | self.overflow.collide(states, ctx);
            if !hit {
                break;
            }
        }
    }

    /// Where a point approached faster than the threshold and was pushed
    /// apart, set its normal velocity to `−e` times the approach velocity.
    pub(crate) fn restitution(&mut self, states: &mut [SolverState], ctx: &StepContext) {
        self.wide.restitution(states, ctx);
        self.overflow.restitution(states, ctx);
    }

    /// Ends a substep: adds the impulse each point applied in it to the
    /// step's total. With warm starting, a substep re-applies the impulse
    /// accumulated so far and adds its own passes' changes, so it applies
    /// the accumulated impulse as it stands at its end; without, the
    /// substeps' impulses telescope to the last one's, added by `store`.
    pub(crate) fn end_substep(&mut self, warm_starting: bool) {
        if warm_starting {
            self.wide.end_substep();
            self.overflow.end_substep();
        }
    }

    /// Copies accumulated impulses back to the contact set (the warm-start
    /// cache of the next step), with each point's impulse over the step.
    pub(crate) fn store(&self, set: &mut ContactSet, warm_starting: bool) {
        self.wide.store(set, warm_starting);
        self.overflow.store(set, warm_starting);
        // The manifolds left out applied nothing.
        for &m in &self.order[self.live..] {
            let m = set.manifolds[m as usize];
            for q in &mut set.points[m.first as usize..(m.first + m.count) as usize] {
                (q.normal_impulse, q.tangent_impulse, q.step_impulse) = (0.0, Vec3::ZERO, 0.0);
            }
        }
    }

    /// The largest overlap (m, ≥ 0) at the current poses, to first order.
    pub(crate) fn max_penetration(&self) -> f32 {
        self.wide.max_penetration().max(self.overflow.max_penetration())
    }
}

/// What preparing a block reads.
struct Input<'a> {
    ctx: &'a StepContext,
    digests: &'a [Digest],
    points: &'a [PointDigest],
    bodies: &'a [ContactBody],
    states: &'a [SolverState],
    masses: &'a [SolverMass],
}

impl<S: Real> Blocks<S> {
    fn clear(&mut self) {
        self.bouncy = false;
        self.blocks.clear();
        self.friction.clear();
        self.points.clear();
        self.source.clear();
    }

    /// Builds one block from the manifolds `lanes` (indices into the
    /// contact set, at most one per lane).
    fn push(&mut self, input: &Input, lanes: &[u32]) {
        let Input { ctx, digests, points, bodies, states, masses } = *input;
        // Each lane's values in plain arrays, looked up once, then packed
        // into lanes (the lanes built value by value through each lane's
        // optional manifold were half of `prepare`). An empty lane keeps
        // the neutral values: the static state after the bodies', no mass,
        // the normal x, no points.
        let fixed = bodies.len() as u32 | READ_ONLY;
        let mut index = [[fixed; 2]; 4];
        let mut inv_mass = [[0.0f32; 2]; 4];
        let mut inv_i = [[Mat3::ZERO; 2]; 4];
        let mut centers = [[Vec3::ZERO; 2]; 4];
        let mut normals = [Vec3::X; 4];
        let mut spans = [(0u32, 0u32); 4];
        // The centroid of the points, their mean distance from it, and the
        // warm-start friction (each point holds its share).
        let mut centroid = [Vec3::ZERO; 4];
        let mut radius = [0.0f32; 4];
        let mut friction_impulse = [Vec3::ZERO; 4];
        let mut twist_impulse = [0.0f32; 4];
        let mut slop = [ctx.linear_slop; 4];
        let mut soft = [ctx.static_soft; 4];
        let mut restitution = [0.0f32; 4];
        let mut friction = [0.0f32; 4];
        for (i, &k) in lanes.iter().enumerate().take(S::LANES) {
            let m = &digests[k as usize];
            let (x, y) = (&bodies[m.a as usize], &bodies[m.b as usize]);
            index[i] = [x.index, y.index];
            let (mx, my) = (&masses[m.a as usize], &masses[m.b as usize]);
            inv_mass[i] = [mx.inv_mass, my.inv_mass];
            inv_i[i] = [mx.inv_i, my.inv_i];
            centers[i] = [x.center, y.center];
            normals[i] = m.normal;
            spans[i] = (m.first, m.count);
            centroid[i] = m.centroid;
            radius[i] = m.radius;
            friction_impulse[i] = m.friction_impulse;
            twist_impulse[i] = m.twist_impulse;
            // Allow a little overlap before correcting it (resting contacts
            // then keep touching instead of alternating), scaled down for
            // small bodies so the slop stays a small fraction of their size.
            slop[i] = ctx.linear_slop.min(0.02 * x.radius.min(y.radius));
            if x.is_dynamic() && y.is_dynamic() {
                soft[i] = ctx.contact_soft;
            }
            restitution[i] = x.restitution.max(y.restitution);
            friction[i] = (x.friction * y.friction).sqrt();
        }
        let bases: [(Vec3, Vec3); 4] = normals.map(tangent_basis);
        let a = S::index_from_fn(|i| index[i][0]);
        let b = S::index_from_fn(|i| index[i][1]);
        let (va, vb) = (S::gather(states, a), S::gather(states, b));
        let inv_ma = S::from_fn(|i| inv_mass[i][0]);
        let inv_mb = S::from_fn(|i| inv_mass[i][1]);
        let inv_ia = M3::from_fn(|i| inv_i[i][0]);
        let inv_ib = M3::from_fn(|i| inv_i[i][1]);
        let n = V3::from_fn(|i| normals[i]);
        let t = [V3::from_fn(|i| bases[i].0), V3::from_fn(|i| bases[i].1)];
        let count = spans.iter().map(|s| s.1).max().unwrap_or(0);
        let first = self.points.len() as u32;
        let r_a = V3::from_fn(|i| centroid[i] - centers[i][0]);
        let r_b = V3::from_fn(|i| centroid[i] - centers[i][1]);
        for k in 0..count {
            // Point `k` of each lane's manifold; lanes with fewer points
            // have an empty row (mass zero).
            let mut mids = [Vec3::ZERO; 4];
            let mut present = [0.0f32; 4];
            let mut separation = [0.0f32; 4];
            let mut impulse = [0.0f32; 4];
            for (i, &(at, len)) in spans.iter().enumerate().take(S::LANES) {
                if k < len {
                    let p = &points[(at + k) as usize];
                    mids[i] = p.mid;
                    present[i] = 1.0;
                    separation[i] = p.separation;
                    impulse[i] = p.impulse;
                }
            }
            let r_a = V3::from_fn(|i| mids[i] - centers[i][0]);
            let r_b = V3::from_fn(|i| mids[i] - centers[i][1]);
            let mut normal = Row::new(n, r_a, r_b, inv_ma, inv_mb, &inv_ia, &inv_ib);
            normal.mass = normal.mass * S::from_fn(|i| present[i]);
            let separation = S::from_fn(|i| separation[i]);
            self.points.push(Point {
                relative_velocity: normal.velocity(n, &va, &vb),
                normal,
                separation,
                current: separation,
                normal_impulse: S::from_fn(|i| impulse[i]),
                max_normal_impulse: S::splat(0.0),
                step_impulse: S::splat(0.0),
            });
        }
        self.blocks.push(Block {
            a,
            b,
            normal: n,
            inv_mass_a: inv_ma,
            inv_mass_b: inv_mb,
            restitution: S::from_fn(|i| restitution[i]),
            slop: S::from_fn(|i| slop[i]),
            soft: Soft::pack(|i| soft[i]),
            bouncy: restitution.iter().any(|&e| e > 0.0),
            exact: false,
            first,
            count,
        });
        self.friction.push(Friction {
            tangents: t,
            friction: S::from_fn(|i| friction[i]),
            tangent: [
                Row::new(t[0], r_a, r_b, inv_ma, inv_mb, &inv_ia, &inv_ib),
                Row::new(t[1], r_a, r_b, inv_ma, inv_mb, &inv_ia, &inv_ib),
            ],
            twist: Row::angular(n, &inv_ia, &inv_ib),
            tangent_impulse: [
                S::from_fn(|i| friction_impulse[i].dot(bases[i].0)),
                S::from_fn(|i| friction_impulse[i].dot(bases[i].1)),
            ],
            // No twist to warm start where the points have no spread.
            twist_impulse: S::from_fn(|i| if radius[i] > 0.0 { twist_impulse[i] } else { 0.0 }),
            twist_radius: S::from_fn(|i| radius[i]),
            twists: radius.iter().any(|&r| r > 0.0),
        });
        let mut source = [u32::MAX; 4];
        source[..lanes.len()].copy_from_slice(lanes);
        self.source.push(source);
        self.bouncy |= self.blocks.last().is_some_and(|b| b.bouncy);
    }

    fn end_substep(&mut self) {
        for p in &mut self.points {
            p.step_impulse += p.normal_impulse;
        }
    }

    fn warm_start(&self, states: &mut [SolverState]) {
        let zero = S::splat(0.0);
        let none = V3::default();
        for (blk, f) in self.blocks.iter().zip(&self.friction) {
            let (mut va, mut vb) = (S::gather(states, blk.a), S::gather(states, blk.b));
            for p in &self.points[blk.points()] {
                p.normal.apply(blk.normal, blk.inv_mass_a, blk.inv_mass_b, &mut va, &mut vb, p.normal_impulse);
            }
            for k in 0..2 {
                f.tangent[k].apply(f.tangents[k], blk.inv_mass_a, blk.inv_mass_b, &mut va, &mut vb, f.tangent_impulse[k]);
            }
            f.twist.apply(none, zero, zero, &mut va, &mut vb, f.twist_impulse);
            S::scatter(states, blk.a, &va);
            S::scatter(states, blk.b, &vb);
        }
    }

    fn update_separations(&mut self, states: &[SolverState], theta: &[Vec3]) {
        let motion = |i: BodyIndex| {
            let i = (i & !READ_ONLY) as usize;
            (states[i].dp, theta[i])
        };
        for blk in &self.blocks {
            let (a, b) = (S::index_lanes(blk.a), S::index_lanes(blk.b));
            let dp = V3::<S>::from_fn(|i| motion(b[i]).0 - motion(a[i]).0);
            let theta_a = V3::<S>::from_fn(|i| motion(a[i]).1);
            let theta_b = V3::<S>::from_fn(|i| motion(b[i]).1);
            let shift = blk.normal.dot(dp);
            let range = blk.points();
            for p in &mut self.points[range] {
                p.current = p.separation + shift + theta_b.dot(p.normal.ang_b) - theta_a.dot(p.normal.ang_a);
            }
        }
    }

    fn solve(&mut self, states: &mut [SolverState], ctx: &StepContext, use_bias: bool, measure: bool) -> f32 {
        // Each case its own loop, the flags' branches folded away.
        match (use_bias, measure) {
            (true, false) => self.pass::<true, false>(states, ctx),
            (true, true) => self.pass::<true, true>(states, ctx),
            (false, false) => self.pass::<false, false>(states, ctx),
            (false, true) => self.pass::<false, true>(states, ctx),
        }
    }

    /// One pass: biased (`BIASED`) or relaxing with friction, measuring the
    /// residual (`MEASURE`) or not.
    fn pass<const BIASED: bool, const MEASURE: bool>(&mut self, states: &mut [SolverState], ctx: &StepContext) -> f32 {
        let (use_bias, friction) = (BIASED, !BIASED);
        let mut residual = S::splat(0.0);
        let zero = S::splat(0.0);
        let one = S::splat(1.0);
        let inv_h = S::splat(ctx.inv_h);
        let max_push = S::splat(-ctx.max_push);
        for blk_index in 0..self.blocks.len() {
            let blk = self.blocks[blk_index];
            let (mut va, mut vb) = (S::gather(states, blk.a), S::gather(states, blk.b));
            let n = blk.normal;
            let range = blk.points();
            let points = &mut self.points[if blk.exact { 0..0 } else { range }];
            for p in points.iter_mut() {
                let s = p.current;
                // Apart: close the gap within the substep, rigidly. Overlapping:
                // the soft bias beyond the slop (biased pass) or none (relax).
                let (soft_bias, mass_scale, impulse_scale) = if use_bias {
                    ((blk.soft.bias_rate * (s + blk.slop).min(zero)).max(max_push), blk.soft.mass_scale, blk.soft.impulse_scale)
                } else {
                    (zero, one, zero)
                };
                let bias = s.gt_select(zero, s * inv_h, soft_bias);
                let mass_scale = s.gt_select(zero, one, mass_scale);
                let impulse_scale = s.gt_select(zero, zero, impulse_scale);
                let vn = p.normal.velocity(n, &va, &vb);
                let lambda = p.normal.impulse(vn, bias, mass_scale, impulse_scale, p.normal_impulse);
                let total = (p.normal_impulse + lambda).max(zero);
                let lambda = total - p.normal_impulse;
                p.normal_impulse = total;
                p.max_normal_impulse = p.max_normal_impulse.max(total);
                if MEASURE {
                    residual = residual.max(total.gt_select(zero, (vn + bias).abs(), zero));
                }
                p.normal.apply(n, blk.inv_mass_a, blk.inv_mass_b, &mut va, &mut vb, lambda);
            }
            if friction {
                self.friction(blk_index, blk.inv_mass_a, blk.inv_mass_b, &mut va, &mut vb);
            }
            S::scatter(states, blk.a, &va);
            S::scatter(states, blk.b, &vb);
        }
        residual.reduce_max()
    }

    /// The manifold's friction: the tangent impulse at the centre within
    /// the disc `|λ_t| ≤ μ Σλ_n`, the twist within `μ ρ Σλ_n`.
    #[inline(always)]
    fn friction(&mut self, index: usize, inv_mass_a: S, inv_mass_b: S, va: &mut Velocity<S>, vb: &mut Velocity<S>) {
        let zero = S::splat(0.0);
        let one = S::splat(1.0);
        let mut total = zero;
        for p in &self.points[self.blocks[index].points()] {
            total += p.normal_impulse;
        }
        let f = &mut self.friction[index];
        let limit = f.friction * total;
        let old = f.tangent_impulse;
        let t = f.tangents;
        let new0 = old[0] - f.tangent[0].mass * f.tangent[0].velocity(t[0], va, vb);
        let new1 = old[1] - f.tangent[1].mass * f.tangent[1].velocity(t[1], va, vb);
        let len2 = new0 * new0 + new1 * new1;
        let scale = len2.gt_select(limit * limit, limit / len2.sqrt(), one);
        let new = [new0 * scale, new1 * scale];
        f.tangent_impulse = new;
        for k in 0..2 {
            f.tangent[k].apply(t[k], inv_mass_a, inv_mass_b, va, vb, new[k] - old[k]);
        }
        // One-point manifolds (a ball on anything) have no twist to resist.
        if !f.twists {
            return;
        }
        let none = V3::default();
        let twist_limit = limit * f.twist_radius;
        let old = f.twist_impulse;
        let new = (old - f.twist.mass * f.twist.velocity(none, va, vb)).min(twist_limit).max(-twist_limit);
        f.twist_impulse = new;
        f.twist.apply(none, zero, zero, va, vb, new - old);
    }

    /// One collision pass (see [`ContactConstraints::collide`]); whether it
    /// applied any impulse.
    fn collide(&mut self, states: &mut [SolverState], ctx: &StepContext) -> bool {
        let zero = S::splat(0.0);
        let one = S::splat(1.0);
        let threshold = S::splat(-ctx.restitution_threshold);
        let dt = S::splat(ctx.dt);
        let mut hit = false;
        for blk in &self.blocks {
            if !blk.bouncy {
                continue;
            }
            let (mut va, mut vb) = (S::gather(states, blk.a), S::gather(states, blk.b));
            let mut moved = false;
            for p in &mut self.points[blk.points()] {
                let vn = p.normal.velocity(blk.normal, &va, &vb);
                // Closing within the step, fast, on a bouncy pair.
                let closes = zero.gt_select(p.separation + vn * dt, one, zero);
                let fast = threshold.gt_select(vn, closes, zero);
                let bouncy = blk.restitution.gt_select(zero, fast, zero);
                let lambda = -(p.normal.mass * (one + blk.restitution) * vn) * bouncy;
                if (0..S::LANES).all(|i| lambda.lane(i) <= 0.0) {
                    continue;
                }
                moved = true;
                p.normal.apply(blk.normal, blk.inv_mass_a, blk.inv_mass_b, &mut va, &mut vb, lambda);
                p.step_impulse += lambda;
                // It separates now: no restitution again at the step's end.
                p.relative_velocity = bouncy.gt_select(zero, -(blk.restitution * vn), p.relative_velocity);
            }
            if moved {
                hit = true;
                S::scatter(states, blk.a, &va);
                S::scatter(states, blk.b, &vb);
            }
        }
        hit
    }

    fn restitution(&mut self, states: &mut [SolverState], ctx: &StepContext) {
        let warm = if ctx.warm_starting { S::splat(1.0) } else { S::splat(0.0) };
        let zero = S::splat(0.0);
        let threshold = S::splat(-ctx.restitution_threshold);
        for blk in &self.blocks {
            if !blk.bouncy {
                continue;
            }
            let (mut va, mut vb) = (S::gather(states, blk.a), S::gather(states, blk.b));
            let range = blk.points();
            for p in &mut self.points[range] {
                // Only where the point approached fast and was pushed, on a
                // bouncy pair (a lane of a pair without restitution, in a
                // block with one that has it, is left as the solve left it).
                let pushed = p.max_normal_impulse.gt_select(zero, S::splat(1.0), zero);
                let fast = threshold.gt_select(p.relative_velocity, pushed, zero);
                let fast = blk.restitution.gt_select(zero, fast, zero);
                let vn = p.normal.velocity(blk.normal, &va, &vb);
                let lambda = -(p.normal.mass * (vn + blk.restitution * p.relative_velocity)) * fast;
                let total = (p.normal_impulse + lambda).max(zero);
                let lambda = total - p.normal_impulse;
                p.normal_impulse = total;
                // Without warm starting `store` adds the final accumulated
                // impulse, which holds this change already.
                p.step_impulse += lambda * warm;
                p.normal.apply(blk.normal, blk.inv_mass_a, blk.inv_mass_b, &mut va, &mut vb, lambda);
            }
            S::scatter(states, blk.a, &va);
            S::scatter(states, blk.b, &vb);
        }
    }

    /// Saves the impulses into the contact set. Each point keeps its
    /// normal impulse, and an equal share of the manifold's friction: the
    /// tangent impulse in the plane, the twist impulse (N·m·s) along the
    /// normal, so the next step's manifold can sum them back up.
    fn store(&self, set: &mut ContactSet, warm_starting: bool) {
        for ((blk, f), source) in self.blocks.iter().zip(&self.friction).zip(&self.source) {
            for (lane, &m) in source.iter().enumerate().take(S::LANES) {
                if m == u32::MAX {
                    continue;
                }
                let manifold = set.manifolds[m as usize];
                let share = 1.0 / manifold.count as f32;
                let (t1, t2, n) = (f.tangents[0].lane(lane), f.tangents[1].lane(lane), blk.normal.lane(lane));
                let friction = (t1 * f.tangent_impulse[0].lane(lane) + t2 * f.tangent_impulse[1].lane(lane)
                    + n * f.twist_impulse.lane(lane))
                    * share;
                let points = &mut set.points[manifold.first as usize..(manifold.first + manifold.count) as usize];
                for (q, p) in points.iter_mut().zip(&self.points[blk.points()]) {
                    q.normal_impulse = p.normal_impulse.lane(lane);
                    q.tangent_impulse = friction;
                    let last = if warm_starting { 0.0 } else { q.normal_impulse };
                    q.step_impulse = p.step_impulse.lane(lane) + last;
                }
            }
        }
    }

    fn max_penetration(&self) -> f32 {
        let mut worst = 0.0f32;
        for blk in &self.blocks {
            for p in &self.points[blk.points()] {
                for i in 0..S::LANES {
                    if p.normal.mass.lane(i) > 0.0 {
                        worst = worst.max(-p.current.lane(i));
                    }
                }
            }
        }
        worst
    }
}
