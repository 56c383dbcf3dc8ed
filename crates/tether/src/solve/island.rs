//! The direct joint solver: every joint of a tree-shaped island solved
//! together, exactly, in time linear in the island's size.
//!
//! For velocities `v`, the joint impulses `λ` of an island must make every
//! row hold at once: `J (v + M⁻¹ Jᵀ λ) = −b`, that is
//!
//! ```text
//! S λ = −(J v + b),    S = J M⁻¹ Jᵀ,    Δv = M⁻¹ Jᵀ λ
//! ```
//!
//! with `S` the joint-space matrix: the seed's constraint mass `m_c`, for
//! every row of the island at once. Its block `S_jk` (3×3; a distance joint
//! has one row, padded with an identity) is non-zero only when joints `j`
//! and `k` share a body `u`: `S_jk = J_ju M_u⁻¹ J_kuᵀ`. Root each tree at a
//! body (its centre, see [`tree_centre`]; the joint to the ground, if any,
//! is a leaf) and eliminate the joints leaves first, each after all the
//! joints below its lower body. A joint's neighbours still to come are then
//! its siblings around its upper body eliminated after it and that body's
//! own joint toward the root, which are already neighbours of each other:
//! block Cholesky creates no fill-in outside these cliques, and factoring
//! and solving take `O(n)` for a tree whose bodies have boundedly many
//! joints (a chain: one 3×3 Cholesky, one 3×3 solve and one 3×3 update per
//! joint). Any order that eliminates a joint after those below it keeps
//! this; the order used goes by height (see [`by_height`]), so the
//! branches' eliminations interleave.
//!
//! Rooted at its ground joint, as it was before, a chain held at one end
//! was a single path, each joint's elimination and substitution waiting
//! on the one before it. Rooted in the middle and eliminated by height,
//! measured on the 1,000-link chain (per operation, same run): a
//! factorisation 123 µs instead of 133 (its Cholesky 54 instead of 72, the
//! blocks beside it a little slower, their bodies now read from both ends),
//! a substitution 17.4 µs instead of 34; on the 500-link chain 66 µs
//! instead of 71 and 10.3 µs instead of 18.3.
//!
//! Tried first (the previous version of this file): Baraff's 1996
//! formulation, the symmetric system over bodies and joints together
//! (`[M Jᵀ; J 0]`, 6×6 body blocks), eliminated along the tree. It is exact
//! and linear too, but eliminating a body costs a dense 6×6 Cholesky and a
//! 6×3 solve per joint; the joint-space factorisation is 4–5 times cheaper
//! per link, and the step of a 500-link chain spent 62% of its time there.
//! The ground is no unknown here at all: a joint to it simply has only one
//! body in its `S` block (a huge finite ground mass, tried before that, put
//! `10⁹`-sized entries beside `10⁻³` ones and lost all accuracy). All fixed
//! and kinematic bodies count as one ground, so a second path to it closes
//! a loop.
//!
//! The blocks are f32, in glam's 16-byte SIMD types (`Mat3A`, `Vec3A`): a
//! block product is three lane-wide multiply-adds per column instead of
//! 27 scalar ones. They were f64 before. The rows and their errors were f32
//! all along, so the projection converges as it did: the same number of
//! Newton steps to within 4% on every jointed scene of the catalog, the
//! 1:10⁴ bob's included. The joint errors moved both ways by up to a
//! half (the arm's hold error 1.5e-7 rad instead of 8.9e-8, the 500-link
//! chain's 3.4e-5 instead of 4.3e-5), the bob's energy drift 0.50%
//! instead of 0.51%. Steps measured 2–11% faster (median of five
//! interleaved runs: ten limited ragdolls 11%, the 1,000-link chain 9%).
//! The 500-link chain at rest carried subnormal velocities and block
//! entries, and stepped 38% slower in f32 than in f64 until velocities and
//! rows below 1e-20 were made zero where they enter (see [`flush`]), and
//! block entries below 1e-20 of their block's largest (see [`flush_cols`]:
//! relative, so a huge, heavy body's tiny inverse inertia is kept).
//!
//! A joint of more than three rows (hinge, slider, weld, limited ball) is
//! two nodes of three rows each, one after the other; they share both
//! bodies, so each is the other's neighbour, and the cliques are those of
//! all nodes of the joints around a body. Unused rows (a limit not
//! reached, a slot the kind lacks) are padded with a pivot of the block's
//! scale, no coupling and a zero right-hand side. Limits and motors are rows of the same solve,
//! with their bounds kept by an active set: a solve whose limit pulls or
//! whose motor exceeds its force holds those rows at their bound and
//! corrects the rest exactly through the same factorisation (at most
//! [`ACTIVE_SET_ROUNDS`] rounds; see [`JointForest::hold_bounds`]).
//!
//! Islands whose joints close a loop stay with the iterative solver, as do
//! islands with springs (a soft joint has nothing to solve exactly). The
//! biased pass corrects drift with the same bias as the iterative joints;
//! the position projection ([`JointForest::post_stabilize`]) and the relax
//! pass use the same factorisation, made again only when the bodies have
//! moved enough to change the Jacobian.

use super::joint::{JointConstraint, JointRow, Row, RowKind};
use super::state::{SolverMass, SolverState};
use super::StepContext;
use crate::math::{find_root as find, recip_or_zero};
use crate::{Mat3, Quat, Vec3};
use glam::{Mat3A, Vec3A};

/// The f32 types of bodies and rows as the SIMD (16-byte aligned) ones the
/// factorisation and its solves compute in, vectors (velocities, the rows'
/// axes and lever arms) with entries below 1e-20 made zero (see [`flush`]).
trait Simd {
    type Out;
    fn simd(self) -> Self::Out;
}

impl Simd for Vec3 {
    type Out = Vec3A;
    #[inline(always)]
    fn simd(self) -> Vec3A {
        flush(Vec3A::from(self))
    }
}

impl Simd for Mat3 {
    type Out = Mat3A;
    /// An inverse inertia as it is: a 30 km cube of 1e12 kg has 6.7e-21
    /// per kg·m², which an absolute floor made zero (its hinge then let it
    /// turn off the axis).
    #[inline(always)]
    fn simd(self) -> Mat3A {
        Mat3A::from(self)
    }
}

/// Most Newton steps of one position projection. Most substeps need one;
/// a fast whip or a large mass ratio needs more (see
/// [`JointForest::post_stabilize`]).
const NEWTON_STEPS: usize = 40;
/// Joint error, relative to the joint's size, below which the position
/// projection stops. Measured looser: at 2e-5 chains stepped 20% faster,
/// but a 1:1000 chain's energy drifted 6% instead of 0.4%, and at 1e-4 the
/// 1:10⁴ chain blew up.
const NEWTON_TOLERANCE: f32 = 1e-6;
/// Most halvings of a Newton step that raised the error.
const LINE_SEARCH: usize = 4;
/// Relative joint error below which a Newton step is taken whole.
const LINE_SEARCH_ABOVE: f32 = 1e-2;
/// Distance past a limit (rad, or m for a slider) below which the position
/// projection stops: a limit the projection passes comes into it one Newton
/// step late (it is an inequality), and holding limits to the locked rows'
/// 1e-6 took a ragdoll pile 2.5 steps per substep instead of 1.
const LIMIT_TOLERANCE: f32 = 1e-4;
/// Change of a row's Jacobian since the last factorisation (relative to
/// its joint's size) below which the factorisation is reused.
const REUSE: f32 = 1e-5;
/// The same for a tree whose bodies' masses are within [`EVEN_MASSES`] of
/// each other. Its joint-space matrix is well conditioned, so velocities
/// solved along a Jacobian that far off stay that close to exact (the next
/// substep's bias takes the rest), and the projection still holds every
/// joint to its tolerance. Measured against 1e-5: ragdolls with
/// limits 10% faster per step and the 100-link chain 15%, joint errors
/// 1.8e-6 and 1.1e-5 as before, the pendulum's period 1.8e-5 off instead
/// of 1.5e-5. (For every tree, 1e-3 doubled the 1:1000 chain's Newton
/// steps and raised its energy drift from 0.45% to 2.9%.)
const REUSE_EVEN: f32 = 1e-3;
/// The largest ratio of two body masses of a tree that [`REUSE_EVEN`]
/// holds for.
const EVEN_MASSES: f32 = 30.0;
/// Most joints of a tree of even masses whose position projection stops
/// at [`SMALL_TOLERANCE`] and takes its Newton steps along a factorisation
/// as old as [`REUSE_EVEN`] allows (a ragdoll, a robot arm, a car). A
/// joint's error adds up along the tree's paths, so a small tree's joints
/// may each keep more of it; and the joint-space matrix of a short path is
/// well conditioned, so a Newton step along a slightly old Jacobian still
/// converges at once. Long chains keep [`NEWTON_TOLERANCE`] and
/// [`REUSE`]: for the 500-link chain, a tolerance of 1e-5 made its
/// step 20% slower (it folded differently, into more contacts), and the
/// older factorisation in the Newton steps took the 1,000-link chain 12
/// Newton steps per step instead of 10.
const SMALL_TREE: usize = 16;
/// The position projection's tolerance for a small tree of even masses
/// (see [`SMALL_TREE`]), relative to the joint's size or in rad: a hinge
/// still keeps its axis within 1e-4 rad with ten times the margin.
const SMALL_TOLERANCE: f32 = 1e-5;
/// Most rounds of the active set of one velocity solve whose bounded rows
/// (limits, motors) left their bounds.
const ACTIVE_SET_ROUNDS: usize = 3;

/// One joint of the forest, in elimination order.
#[derive(Copy, Clone, Debug)]
struct Node {
    /// Index into the joint constraints.
    joint: u32,
    /// Which three rows of the joint: slots `3 group..3 group + 3`.
    group: u8,
    /// The tree it belongs to.
    tree: u32,
    /// The body toward the root (each tree is rooted at a body, its centre:
    /// see [`tree_centre`]).
    up: u32,
    /// The body away from the root (`None`: the joint holds its tree to the
    /// ground, a leaf).
    down: Option<u32>,
    /// Its neighbours still to come: `neighbours[first..first + count]`.
    first: u32,
    count: u32,
}

/// The Jacobian of one node at the current poses, one column per row
/// (`Jᵀ`), with `M⁻¹ Jᵀ` for each of its bodies (zero for a body that does
/// not move). The linear part is B's; A's is its negative.
#[derive(Copy, Clone, Debug, Default)]
struct Rows {
    lin: Mat3A,
    /// Per end (A, B): the angular part, and `I⁻¹` times it.
    ang: [Mat3A; 2],
    w_ang: [Mat3A; 2],
    /// Per end: the body's inverse mass and inverse inertia (as the
    /// solver had them when this was made).
    inv_mass: [f32; 2],
    inv_i: [Mat3; 2],
    /// Whether `lin` is the identity (three point rows).
    point: bool,
    /// Whether only the first row is used (a distance joint's node): then
    /// every block of `S` it is in has one row or column, and the
    /// factorisation and solves touch only that.
    single: bool,
}

impl Rows {
    /// `J_p W_q` through the body at end `ep` of this node and `eq` of
    /// `q`: the block of `S` they share (`angular`: neither has a linear
    /// part).
    #[inline]
    fn coupling(&self, ep: usize, q: &Rows, eq: usize, angular: bool) -> Mat3A {
        let c = if ep == eq { 1.0 } else { -1.0 } * q.inv_mass[eq];
        if self.single || q.single {
            return self.coupling_single(ep, q, eq, if angular { 0.0 } else { c });
        }
        let ang = self.ang[ep].transpose() * q.w_ang[eq];
        if angular {
            return ang;
        }
        // Point rows (a ball's, a hinge's first three) have the identity
        // for their linear part.
        match (self.point, q.point) {
            (true, true) => ang + Mat3A::from_diagonal(Vec3::splat(c)),
            (true, false) => ang + q.lin * c,
            (false, true) => ang + self.lin.transpose() * c,
            (false, false) => ang + self.lin.transpose() * q.lin * c,
        }
    }

    /// [`Self::coupling`] when either node uses only its first row: the
    /// block's only non-zero row (this one single), column (`q` single) or
    /// entry (both). `c` is the linear term's factor (0 for angular rows).
    fn coupling_single(&self, ep: usize, q: &Rows, eq: usize, c: f32) -> Mat3A {
        let lin = |r: &Rows, k: usize| if r.point { Vec3A::AXES[k] } else { r.lin.col(k) };
        let entry = |i: usize, j: usize| self.ang[ep].col(i).dot(q.w_ang[eq].col(j)) + c * lin(self, i).dot(lin(q, j));
        let mut m = Mat3A::ZERO;
        match (self.single, q.single) {
            (true, true) => m.x_axis.x = entry(0, 0),
            (true, false) => {
                for j in 0..3 {
                    m.col_mut(j).x = entry(0, j);
                }
            }
            _ => m.x_axis = Vec3A::new(entry(0, 0), entry(1, 0), entry(2, 0)),
        }
        m
    }
}

/// What the factorisations a next step may keep were made from (see
/// [`JointForest::kept`]); a snapshot stores it, so that a restored world
/// keeps them too.
#[derive(Clone, Debug, Default, PartialEq)]
pub(crate) struct KeptFactors {
    /// Per node of a kept tree: its joint (an index into the solver's
    /// joints), which three rows of it, and the rows as factored.
    pub(crate) nodes: Vec<(u32, u8, [JointRow; 3])>,
    /// Per moving body of a kept tree: its index, inverse mass and world
    /// inverse inertia as factored.
    pub(crate) bodies: Vec<(u32, f32, Mat3)>,
}

/// One tree's factorisation, against the last measure of its poses. Trees
/// share no body, so each is factored, measured and projected on its own: a
/// tree at rest keeps its factorisation while the one beside it moves.
#[derive(Copy, Clone, Debug, Default)]
struct TreeState {
    /// Whether a factorisation fits the forest's structure.
    factored: bool,
    /// Whether a bounded row appeared that it lacks (a limit that will be
    /// reached), or a motor's terms changed.
    grew: bool,
    /// The largest change of a row's Jacobian since it was made, relative
    /// to the joint's size (see [`TreeState::stale`]).
    drift: f32,
    /// The largest distance past a limit (rad, or m for a slider).
    limit_error: f32,
    /// Whether its factorisation holds a bounded row.
    bounded: bool,
    /// How much its rows' Jacobians may change before it is factored again
    /// for the velocity solves ([`REUSE`], or [`REUSE_EVEN`] for a tree of
    /// even masses).
    reuse: f32,
    /// The same for its Newton steps ([`REUSE`], or [`REUSE_EVEN`] for a
    /// small tree of even masses, see [`SMALL_TREE`]).
    newton_reuse: f32,
    /// The joint error at which its position projection stops
    /// ([`NEWTON_TOLERANCE`], or [`SMALL_TOLERANCE`]).
    tolerance: f32,
    /// Whether a body of it has a contact this step (see
    /// [`JointForest::mark_touching`]).
    touches: bool,
}

impl TreeState {
    /// Whether the factorisation no longer fits the poses, as the last
    /// [`JointForest::measure`] found them: a row's Jacobian changed by more
    /// than `tolerance` (relative to its joint's size) since it was made, or
    /// a limit it lacks is about to be reached. A body turning about the
    /// axis its joint leaves free (a wheel on its hinge, a ball anchored at
    /// its centre) changes nothing, and keeps the factorisation.
    fn stale(&self, tolerance: f32) -> bool {
        !self.factored || self.grew || beyond(self.drift, tolerance)
    }
}

/// The forest of tree joints and its factorisation.
#[derive(Default, Clone)]
pub(crate) struct JointForest {
    /// Joints in elimination order: every joint after those below it.
    order: Vec<Node>,
    /// Per node: the positions (in `order`) of its later neighbours.
    neighbours: Vec<u32>,
    /// For every pair `(p, q)`, `p < q`, of one node's later neighbours (in
    /// the order `neighbours` lists them): where `S_pq` sits among `p`'s.
    pairs: Vec<u32>,
    /// Per node: where its pairs start in `pairs`.
    pair_first: Vec<u32>,
    /// Per joint constraint: whether the forest solves it.
    pub(crate) in_forest: Vec<bool>,
    /// Trees: the bodies of each, `tree_bodies[tree_first[t]..tree_first[t + 1]]`.
    tree_bodies: Vec<u32>,
    tree_first: Vec<u32>,
    /// Per node: Jacobian rows at the poses of the last factorisation.
    rows: Vec<Rows>,
    /// Per node: its three rows as the last factorisation took them
    /// (a row it padded is [`RowKind::Off`]).
    row: Vec<[JointRow; 3]>,
    /// Per tree: its nodes, `tree_nodes[t]..tree_nodes[t + 1]` (trees are
    /// eliminated one after another).
    tree_nodes: Vec<u32>,
    /// Scratch of the active set: the rows held at a bound (tree, node,
    /// row, the value of `λ` there), and per such row `S⁻¹ e_row` over its
    /// tree's nodes.
    held: Vec<(u32, u32, u8, f32)>,
    columns: Vec<Vec<Vec3A>>,
    /// Scratch of the active set's sort and dense solves.
    held_order: Vec<usize>,
    held_sorted: Vec<(u32, u32, u8, f32)>,
    columns_sorted: Vec<Vec<Vec3A>>,
    dense: Vec<f64>,
    dense_rhs: Vec<f64>,
    /// Scratch: `x` before the active set's corrections.
    unbounded: Vec<Vec3A>,
    /// Per node: whether the last factorisation padded all three of its
    /// rows (a limited ball whose limits are far): its blocks are the
    /// identity and zeros, and the factorisation and solves skip it.
    empty: Vec<bool>,
    /// Per node: whether none of its rows has a linear part.
    angular: Vec<bool>,
    /// Per tree: what its last factorisation holds and what its last
    /// measure found against it.
    trees: Vec<TreeState>,

    /// Per node: the Cholesky factor of its pivot block.
    pivot: Vec<Mat3A>,
    /// Per neighbour slot: `S_jk`, then `L_jj⁻¹ S_jk` once factored.
    off: Vec<Mat3A>,
    /// Scratch: the right-hand side, then the solution, per node.
    x: Vec<Vec3A>,
    /// Factorisations made and Newton steps taken since the solver last
    /// zeroed them (each step does): per projection, those of the tree that
    /// needed the most.
    pub(crate) factorizations: u32,
    pub(crate) newton_steps: u32,
    /// The joint error the last position projection left: absolute (m)
    /// and relative to the joint's size.
    pub(crate) error: (f32, f32),
    /// Per tree: kinetic energy before the relax projection.
    energy: Vec<f64>,
    /// Per tree: whether the velocity solve under way solves it.
    active: Vec<bool>,
    /// Per node: its rows as the last measure found them (the next
    /// factorisation's).
    fresh: Vec<[JointRow; 3]>,
    /// Scratch: the poses of the tree bodies before a Newton step, and a
    /// second right-hand side for measuring after it.
    saved: Vec<(Vec3, Quat)>,
    spare: Vec<Vec3A>,
}

impl JointForest {
    /// Chooses the tree joints and the elimination order. `dynamic[i]` says
    /// whether solver body `i` is dynamic.
    pub(crate) fn build(&mut self, joints: &[JointConstraint], dynamic: &[bool]) {
        self.order.clear();
        self.neighbours.clear();
        self.pairs.clear();
        self.pair_first.clear();
        self.tree_bodies.clear();
        self.tree_first.clear();
        self.tree_nodes.clear();
        self.in_forest.clear();
        self.in_forest.resize(joints.len(), false);
        // Spanning forest, joints in insertion order; every non-dynamic body
        // is the one ground, set `ground`.
        let ground = dynamic.len() as u32;
        let mut sets: Vec<u32> = (0..=ground).collect();
        let node = |i: u32| if dynamic[i as usize] { i } else { ground };
        // Islands: dynamic bodies linked by joints (the ground links none).
        let mut islands: Vec<u32> = (0..=ground).collect();
        let mut looped = Vec::new();
        for (k, j) in joints.iter().enumerate() {
            if dynamic[j.a as usize] && dynamic[j.b as usize] {
                let (ra, rb) = (find(&mut islands, j.a), find(&mut islands, j.b));
                if ra != rb {
                    islands[ra as usize] = rb;
                }
            }
            if matches!(j.row, Row::Distance { spring: Some(_), .. }) {
                looped.push(k);
                continue;
            }
            let (ra, rb) = (find(&mut sets, node(j.a)), find(&mut sets, node(j.b)));
            if ra != rb {
                sets[ra as usize] = rb;
                self.in_forest[k] = true;
            } else {
                looped.push(k);
            }
        }
        // An island with a loop (or a spring) is left to the iterative
        // solver whole: solving its tree exactly and projecting positions
        // onto it while the loop joints lag behind was measured worse (a
        // 30×30 net stretched 34% of a link) than iterating everything.
        if !looped.is_empty() {
            let island_of = |islands: &mut Vec<u32>, j: &JointConstraint| {
                let body = if dynamic[j.a as usize] { j.a } else { j.b };
                find(islands, body)
            };
            let mut bad: Vec<u32> = looped.iter().map(|&k| island_of(&mut islands, &joints[k])).collect();
            bad.sort_unstable();
            for (k, j) in joints.iter().enumerate() {
                if self.in_forest[k] && bad.binary_search(&island_of(&mut islands, j)).is_ok() {
                    self.in_forest[k] = false;
                }
            }
        }
        if !self.in_forest.iter().any(|&f| f) {
            return;
        }
        // Each dynamic body's forest joints.
        let nb = dynamic.len();
        let mut adjacency: Vec<Vec<u32>> = vec![Vec::new(); nb];
        let mut grounded = Vec::new();
        for (k, j) in joints.iter().enumerate() {
            if !self.in_forest[k] {
                continue;
            }
            for end in [j.a, j.b] {
                if dynamic[end as usize] {
                    adjacency[end as usize].push(k as u32);
                }
            }
            if !dynamic[j.a as usize] || !dynamic[j.b as usize] {
                grounded.push(k as u32);
            }
        }
        let other = |k: u32, body: u32| other_end(joints, k, body);
        // Trees: each rooted at its centre body (see `tree_centre`), its
        // ground joint, if any, a leaf toward the ground. Depth-first over
        // bodies; a joint is placed once everything below its lower body is
        // (post-order), then the tree's joints are reordered by height (see
        // `by_height`).
        let mut visited = vec![false; nb];
        let mut position = vec![u32::MAX; joints.len()];
        let mut parent_joint = vec![u32::MAX; nb];
        // The trees in the order of their first body: grounded ones by their
        // ground joint, then floating ones by their lowest body.
        let starts: Vec<u32> = grounded
            .iter()
            .map(|&k| {
                let j = &joints[k as usize];
                if dynamic[j.a as usize] {
                    j.a
                } else {
                    j.b
                }
            })
            .chain((0..nb as u32).filter(|&b| !adjacency[b as usize].is_empty()))
            .collect();
        // (body, next adjacency index)
        let mut stack: Vec<(u32, usize)> = Vec::new();
        let mut height = vec![0u32; joints.len()];
        let mut scratch = CentreScratch::default();
        for start in starts {
            if visited[start as usize] {
                continue;
            }
            let root = tree_centre(start, joints, dynamic, &adjacency, &mut scratch);
            self.tree_first.push(self.tree_bodies.len() as u32);
            let tree_start = self.order.len();
            self.tree_nodes.push(tree_start as u32);
            let tree = self.tree_first.len() as u32 - 1;
            visited[root as usize] = true;
            stack.push((root, 0));
            while let Some(top) = stack.last_mut() {
                let (u, next) = *top;
                if let Some(&k) = adjacency[u as usize].get(next) {
                    top.1 += 1;
                    let v = other(k, u);
                    if k == parent_joint[u as usize] {
                        continue;
                    }
                    if !dynamic[v as usize] {
                        // The ground joint: a leaf, nothing below it
                        // (height 0).
                        for group in 0..joints[k as usize].groups() as u8 {
                            self.order.push(Node { joint: k, group, tree, up: u, down: None, first: 0, count: 0 });
                        }
                    } else if !visited[v as usize] {
                        visited[v as usize] = true;
                        parent_joint[v as usize] = k;
                        stack.push((v, 0));
                    }
                    continue;
                }
                stack.pop();
                self.tree_bodies.push(u);
                // Everything below `u` is placed: now its joint toward the root.
                let k = parent_joint[u as usize];
                if k != u32::MAX {
                    let up = stack.last().expect("a body with a joint toward the root has a body above it").0;
                    // One above the highest joint below `u`.
                    height[k as usize] = adjacency[u as usize]
                        .iter()
                        .filter(|&&c| c != k)
                        .map(|&c| height[c as usize] + 1)
                        .max()
                        .unwrap_or(0);
                    for group in 0..joints[k as usize].groups() as u8 {
                        self.order.push(Node { joint: k, group, tree, up, down: Some(u), first: 0, count: 0 });
                    }
                }
            }
            // Where each joint's nodes are, once in their final order.
            by_height(&mut self.order[tree_start..], &height);
            for (idx, n) in self.order.iter().enumerate().skip(tree_start) {
                if n.group == 0 {
                    position[n.joint as usize] = idx as u32;
                }
            }
        }
        self.tree_first.push(self.tree_bodies.len() as u32);
        self.tree_nodes.push(self.order.len() as u32);
        // Later neighbours: the joint's own later nodes, the later siblings
        // around the upper body, then that body's own joint toward the root.
        let nodes_of = |k: u32| {
            let p = position[k as usize];
            p..p + joints[k as usize].groups() as u32
        };
        let mut later: Vec<u32> = Vec::new();
        for idx in 0..self.order.len() {
            let first = self.neighbours.len() as u32;
            let n = self.order[idx];
            later.clear();
            later.extend(nodes_of(n.joint).filter(|&p| p as usize > idx));
            for &k in &adjacency[n.up as usize] {
                if position[k as usize] != u32::MAX && k != n.joint {
                    later.extend(nodes_of(k).filter(|&p| p as usize > idx));
                }
            }
            later.sort_unstable();
            self.neighbours.extend_from_slice(&later);
            self.order[idx].first = first;
            self.order[idx].count = self.neighbours.len() as u32 - first;
        }
        for idx in 0..self.order.len() {
            self.pair_first.push(self.pairs.len() as u32);
            let n = self.order[idx];
            let list = &self.neighbours[n.first as usize..(n.first + n.count) as usize];
            for (i, &p) in list.iter().enumerate() {
                for &q in &list[i + 1..] {
                    let pn = self.order[p as usize];
                    let of_p = &self.neighbours[pn.first as usize..(pn.first + pn.count) as usize];
                    let slot = of_p.iter().position(|&r| r == q).expect("the later neighbours of a joint form a clique");
                    self.pairs.push(pn.first + slot as u32);
                }
            }
        }
        self.pair_first.push(self.pairs.len() as u32);
        let n = self.order.len();
        self.rows.resize(n, Rows::default());
        self.row.resize(n, [JointRow::default(); 3]);
        self.fresh.resize(n, [JointRow::default(); 3]);
        self.trees.clear();
        self.trees.resize(self.tree_first.len().saturating_sub(1), TreeState::default());
        self.empty.resize(n, false);
        self.angular.resize(n, false);
        self.pivot.resize(n, Mat3A::ZERO);
        self.off.resize(self.neighbours.len(), Mat3A::ZERO);
        self.x.resize(n, Vec3A::ZERO);
    }

    /// Whether any joint is solved here.
    pub(crate) fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// At a step's start: measures every tree at the step's poses, and
    /// factors those whose factorisation no longer fits them (see
    /// [`TreeState::stale`]): a tree whose last factorisation was made at
    /// the end of the last step, or that has not moved since, keeps it.
    /// Measured on ten limited ragdolls (mean of four runs nudged by a few
    /// µm): 3.1% fewer instructions per step, the robot arm holding its
    /// pose 6% fewer; a moving chain gains nothing. A world restored from a snapshot
    /// goes on the same way: the snapshot carries what each kept
    /// factorisation was made from (see [`Self::kept`], [`Self::adopt`]).
    /// (Until it did, every step factored every tree anew, the price of
    /// that promise.)
    pub(crate) fn begin_step(&mut self, joints: &[JointConstraint], bodies: &[SolverState], masses: &[SolverMass], ctx: &StepContext) {
        self.newton_steps = 0;
        self.factorizations = 0;
        for t in 0..self.trees.len() {
            let (most, least) = self.bodies(t).iter().map(|&i| masses[i as usize].inv_mass).filter(|&m| m > 0.0).fold((0.0f32, f32::INFINITY), |(a, b), m| (a.max(m), b.min(m)));
            // Inverse masses: the lightest body's is the most.
            let even = most <= EVEN_MASSES * least;
            let joints_in_tree = self.order[self.nodes(t)].iter().filter(|n| n.group == 0).count();
            let small = even && joints_in_tree <= SMALL_TREE;
            let tree = &mut self.trees[t];
            tree.reuse = if even { REUSE_EVEN } else { REUSE };
            (tree.newton_reuse, tree.tolerance) = if small { (REUSE_EVEN, SMALL_TOLERANCE) } else { (REUSE, NEWTON_TOLERANCE) };
            self.measure(t, joints, bodies, ctx.h, 0.0);
            // Kept only while it fits to `REUSE`, even in a tree of even
            // masses: at `REUSE_EVEN` the car's factorisation aged over many
            // steps as its chassis pitched (a step's own substeps age it by
            // one step's motion at most), and its wheels sank into the
            // ground 0.39 mm on average instead of 0.26 (six nudged runs).
            // Kept at `REUSE_EVEN` only when made in the step before and
            // the tree touching nothing: the 100-link chain 3.6% fewer
            // instructions, the long chains 0.6-1.2%, but the car (whose
            // wheels leave the ground now and then) overlapped it by 0.80 mm
            // instead of 0.56 in one run: dropped.
            if self.trees[t].stale(REUSE) || self.masses_moved(t, joints, masses, REUSE) {
                self.refactor(t, joints, masses);
                self.factorizations = 1;
            }
        }
    }

    /// What the trees' factorisations were made from, for those a next
    /// step may keep (see [`Self::begin_step`]): per node its joint, group
    /// and rows, per moving body its inverse mass and world inverse
    /// inertia then. [`Self::adopt`] makes the same factorisations again.
    pub(crate) fn kept(&self, joints: &[JointConstraint]) -> KeptFactors {
        let mut kept = KeptFactors::default();
        for t in 0..self.trees.len() {
            let tree = &self.trees[t];
            // A tree that grew factors again whatever it holds. (A value
            // that is not finite sends the step's bodies out of bounds, and
            // the quarantine forgets every factorisation: never written.)
            let finite = |t: usize| {
                let nodes = self.nodes(t);
                self.row[nodes.clone()].iter().flatten().all(|r| r.lin.is_finite() && r.ang_a.is_finite() && r.ang_b.is_finite() && r.c.is_finite())
                    && self.rows[nodes].iter().all(|r| r.inv_mass.iter().all(|m| m.is_finite()) && r.inv_i.iter().all(Mat3::is_finite))
            };
            if !tree.factored || tree.grew || !finite(t) {
                continue;
            }
            let first = kept.bodies.len();
            for idx in self.nodes(t) {
                let (n, r) = (&self.order[idx], &self.rows[idx]);
                kept.nodes.push((n.joint, n.group, self.row[idx]));
                let j = &joints[n.joint as usize];
                for body in [n.down, Some(n.up)].into_iter().flatten() {
                    let end = usize::from(j.a != body);
                    kept.bodies.push((body, r.inv_mass[end], r.inv_i[end]));
                }
            }
            kept.bodies[first..].sort_unstable_by_key(|b| b.0);
            kept.bodies.dedup_by_key(|b| b.0);
        }
        kept
    }

    /// Makes again, from `kept`, the factorisation of every tree whose
    /// nodes and bodies it all holds, with the masses it holds (not the
    /// bodies' current ones); other trees stay unfactored. `body_count` is
    /// the solver's (the static body included). Called after [`Self::build`]
    /// in a world restored from a snapshot, so that it steps on as the
    /// original would have.
    pub(crate) fn adopt(&mut self, kept: &KeptFactors, joints: &[JointConstraint], body_count: usize) {
        // A kept body is a moving one (restore refuses any other): a mass
        // here says it was kept.
        let mut masses = vec![SolverMass::IMMOVABLE; body_count];
        for &(body, inv_mass, inv_i) in &kept.bodies {
            if let Some(m) = masses.get_mut(body as usize) {
                *m = SolverMass { inv_mass, inv_i };
            }
        }
        let mut nodes: Vec<_> = kept.nodes.iter().map(|&(joint, group, _)| (joint, group)).zip(0..).collect();
        nodes.sort_unstable();
        let find = |n: &Node| nodes.binary_search_by_key(&(n.joint, n.group), |x| x.0).ok().map(|k| nodes[k].1);
        for t in 0..self.trees.len() {
            let whole = self.nodes(t).all(|idx| find(&self.order[idx]).is_some()) && self.bodies(t).iter().all(|&b| masses[b as usize].inv_mass > 0.0);
            if !whole {
                continue;
            }
            for idx in self.nodes(t) {
                let k = find(&self.order[idx]).expect("checked above");
                self.fresh[idx] = kept.nodes[k].2;
            }
            self.refactor(t, joints, &masses);
        }
    }

    /// Marks the trees with a body that has a contact this step
    /// (`touching` per solver body): the relax pass solves only the others
    /// (see [`Self::solve`]).
    pub(crate) fn mark_touching(&mut self, touching: &[bool]) {
        for t in 0..self.trees.len() {
            self.trees[t].touches = self.bodies(t).iter().any(|&i| touching.get(i as usize).copied().unwrap_or(true));
        }
    }

    /// Tree `t`'s nodes, as positions in `order`.
    fn nodes(&self, t: usize) -> std::ops::Range<usize> {
        self.tree_nodes[t] as usize..self.tree_nodes[t + 1] as usize
    }

    /// Tree `t`'s bodies.
    fn bodies(&self, t: usize) -> &[u32] {
        &self.tree_bodies[self.tree_first[t] as usize..self.tree_first[t + 1] as usize]
    }

    /// Builds `S = J M⁻¹ Jᵀ` (plus the motors' compliance `γ` on the
    /// diagonal) with the rows the last [`Self::measure`] found (a substep's
    /// rows at the current poses) and factors it. One factorisation serves
    /// both the position projection and the velocity solves (see
    /// [`Self::post_stabilize`]); `x` gets the projection's right-hand side.
    fn refactor(&mut self, t: usize, joints: &[JointConstraint], masses: &[SolverMass]) {
        let nodes = self.nodes(t);
        let mut bounded = false;
        let mut gammas = [0.0f32; 3];
        // The factorisation's rows are the last measure's, copied in bulk;
        // or, where the tree is the whole forest (a chain), taken whole:
        // `fresh` is scratch that every measure writes anew (the copy was
        // 2% of the 1,000-link chain's step).
        if nodes.start == 0 && nodes.end == self.row.len() {
            std::mem::swap(&mut self.row, &mut self.fresh);
        } else {
            self.row[nodes.clone()].copy_from_slice(&self.fresh[nodes.clone()]);
        }
        for idx in nodes.clone() {
            let n = self.order[idx];
            let j = &joints[n.joint as usize];
            let row = &self.row[idx];
            self.x[idx] = projection_rhs(row);
            for (r, x) in row.iter().enumerate() {
                gammas[r] = 0.0;
                if let RowKind::Limit | RowKind::Motor { .. } = x.kind {
                    bounded = true;
                    if let RowKind::Motor { gamma, .. } = x.kind {
                        gammas[r] = gamma;
                    }
                }
            }
            let cols = |a: Vec3, b: Vec3, c: Vec3| Mat3A::from_cols(a.simd(), b.simd(), c.simd());
            let (ma, mb) = (&masses[j.a as usize], &masses[j.b as usize]);
            let r = &mut self.rows[idx];
            r.lin = cols(row[0].lin, row[1].lin, row[2].lin);
            r.ang = [cols(row[0].ang_a, row[1].ang_a, row[2].ang_a), cols(row[0].ang_b, row[1].ang_b, row[2].ang_b)];
            r.inv_mass = [ma.inv_mass, mb.inv_mass];
            r.inv_i = [ma.inv_i, mb.inv_i];
            let angular = row.iter().all(|x| x.lin == Vec3::ZERO);
            r.point = r.lin == Mat3A::IDENTITY;
            r.single = !row[0].is_off() && row[1].is_off() && row[2].is_off();
            let mut s = if r.single {
                // One row: its 1×1 block, the other two padded below.
                let first = |m: Mat3, a: Mat3A| Mat3A::from_cols(m.simd() * a.x_axis, Vec3A::ZERO, Vec3A::ZERO);
                r.w_ang = [first(ma.inv_i, r.ang[0]), first(mb.inv_i, r.ang[1])];
                let l = r.lin.x_axis;
                let s00 = r.ang[0].x_axis.dot(r.w_ang[0].x_axis)
                    + r.ang[1].x_axis.dot(r.w_ang[1].x_axis)
                    + l.dot(l) * (r.inv_mass[0] + r.inv_mass[1]);
                Mat3A::from_diagonal(Vec3::new(s00, 0.0, 0.0))
            } else {
                r.w_ang = [ma.inv_i.simd() * r.ang[0], mb.inv_i.simd() * r.ang[1]];
                let mut s = r.ang[0].transpose() * r.w_ang[0] + r.ang[1].transpose() * r.w_ang[1];
                if r.point {
                    s += Mat3A::from_diagonal(Vec3::splat(r.inv_mass[0] + r.inv_mass[1]));
                } else if !angular {
                    s += r.lin.transpose() * r.lin * (r.inv_mass[0] + r.inv_mass[1]);
                }
                s
            };
            self.empty[idx] = row.iter().all(JointRow::is_off);
            self.angular[idx] = angular;
            // A padded row's pivot is the largest of the used rows' (it has
            // no coupling and no right-hand side, so its value changes no
            // result, but the Cholesky floor is relative to the block: a
            // padding of 1 floored a 30 km, 1e12 kg body's alignment rows,
            // 6.7e-21, and its hinge let it turn off the axis).
            let used = row.iter().enumerate().filter(|(_, x)| !x.is_off()).map(|(k, _)| s.col(k)[k] + gammas[k]);
            // (A comparison, not `f32::max`: the same for a start of 0 and
            // pivots that are never NaN, without its NaN handling.)
            let pad = used.fold(0.0f32, |a, b| if b > a { b } else { a });
            let pad = if pad > 0.0 { pad } else { 1.0 };
            for (k, x) in row.iter().enumerate() {
                if x.is_off() {
                    s.col_mut(k)[k] = pad;
                } else {
                    s.col_mut(k)[k] += gammas[k];
                }
            }
            self.pivot[idx] = flush_cols(s);
        }
        self.trees[t] = TreeState { factored: true, grew: false, drift: 0.0, bounded, ..self.trees[t] };
        // S_jk for each later neighbour k (of the same tree): through the
        // upper body they share, or through both bodies for the joint's own
        // other node.
        for idx in nodes.clone() {
            let (n, r) = (&self.order[idx], &self.rows[idx]);
            let end_of = |k: usize, body: u32| usize::from(joints[self.order[k].joint as usize].a != body);
            for slot in n.first..n.first + n.count {
                let k = self.neighbours[slot as usize] as usize;
                let theirs = &self.rows[k];
                // Rows with no linear part (a hinge's alignment, limits about
                // axes) couple only through the angular blocks.
                let angular = self.angular[idx] || self.angular[k];
                self.off[slot as usize] = flush_cols(if self.empty[idx] || self.empty[k] {
                    Mat3A::ZERO
                } else if self.order[k].joint == n.joint {
                    r.coupling(0, theirs, 0, angular) + r.coupling(1, theirs, 1, angular)
                } else {
                    let u = n.up;
                    r.coupling(end_of(idx, u), theirs, end_of(k, u), angular)
                });
            }
        }
        // Block Cholesky, leaves first.
        for idx in nodes {
            if self.empty[idx] {
                continue;
            }
            let n = self.order[idx];
            let single = self.rows[idx].single;
            let l = flush_cols(if single { cholesky_first(&self.pivot[idx]) } else { cholesky(&self.pivot[idx]) });
            self.pivot[idx] = l;
            let slots = n.first as usize..(n.first + n.count) as usize;
            if single {
                // Every block of its row is that row alone: scaled by the
                // pivot, and each update an outer product.
                for slot in slots.clone() {
                    let o = &mut self.off[slot];
                    (o.x_axis.x, o.y_axis.x, o.z_axis.x) = (o.x_axis.x * l.x_axis.x, o.y_axis.x * l.x_axis.x, o.z_axis.x * l.x_axis.x);
                    *o = flush_cols(*o);
                }
                let outer = |a: Vec3A, b: Vec3A| Mat3A::from_cols(a * b.x, a * b.y, a * b.z);
                let mut pair = self.pair_first[idx] as usize;
                for (i, si) in slots.clone().enumerate() {
                    let bi = first_row(&self.off[si]);
                    let p = self.neighbours[si] as usize;
                    self.pivot[p] -= outer(bi, bi);
                    for sj in slots.clone().skip(i + 1) {
                        let target = self.pairs[pair] as usize;
                        let update = outer(bi, first_row(&self.off[sj]));
                        self.off[target] -= update;
                        pair += 1;
                    }
                }
                continue;
            }
            for slot in slots.clone() {
                self.off[slot] = flush_cols(forward_cols(&l, &self.off[slot]));
            }
            let mut pair = self.pair_first[idx] as usize;
            for (i, si) in slots.clone().enumerate() {
                let bi = self.off[si];
                let p = self.neighbours[si] as usize;
                self.pivot[p] -= bi.transpose() * bi;
                for sj in slots.clone().skip(i + 1) {
                    let target = self.pairs[pair] as usize;
                    let update = bi.transpose() * self.off[sj];
                    self.off[target] -= update;
                    pair += 1;
                }
            }
        }
    }

    /// Solves `S y = x` in place for the nodes `first..end`, which must be
    /// whole trees (no node of them has a neighbour outside), `x[k]` being
    /// node `first + k`'s.
    fn substitute(&self, x: &mut [Vec3A], first: usize, end: usize) {
        // The nodes' slices once, and each node's neighbours and blocks
        // side by side: no bounds check but `x`'s in the loops.
        let nodes = first..end;
        let (empty, order, pivot, rows) = (&self.empty[nodes.clone()], &self.order[nodes.clone()], &self.pivot[nodes.clone()], &self.rows[nodes]);
        let later = |n: &Node| {
            let slots = n.first as usize..(n.first + n.count) as usize;
            self.neighbours[slots.clone()].iter().map(move |&k| k as usize - first).zip(&self.off[slots])
        };
        for i in 0..order.len() {
            if empty[i] {
                continue;
            }
            let y = forward(&pivot[i], x[i]);
            x[i] = y;
            if rows[i].single {
                for (k, o) in later(&order[i]) {
                    x[k] -= first_row(o) * y.x;
                }
            } else {
                for (k, o) in later(&order[i]) {
                    x[k] -= o.transpose() * y;
                }
            }
        }
        for i in (0..order.len()).rev() {
            if empty[i] {
                continue;
            }
            let mut t = x[i];
            if rows[i].single {
                for (k, o) in later(&order[i]) {
                    t.x -= first_row(o).dot(x[k]);
                }
            } else {
                for (k, o) in later(&order[i]) {
                    t -= *o * x[k];
                }
            }
            x[i] = backward(&pivot[i], t);
        }
    }

    /// `M⁻¹ Jᵀ λ` for each joint's `λ` (times `scale`), added to each
    /// moving body through `apply(body, linear, angular)`.
    /// `lambda[k]` is node `nodes.start + k`'s.
    fn distribute(
        &self,
        nodes: std::ops::Range<usize>,
        joints: &[JointConstraint],
        lambda: &[Vec3A],
        scale: f32,
        mut apply: impl FnMut(u32, Vec3, Vec3),
    ) {
        for ((n, rows), &l) in self.order[nodes.clone()].iter().zip(&self.rows[nodes]).zip(lambda) {
            let j = &joints[n.joint as usize];
            let l = l * scale;
            for (end, body) in [(0, j.a), (1, j.b)] {
                if body == n.up || Some(body) == n.down {
                    let sign = if end == 0 { -1.0 } else { 1.0 };
                    let dv = if rows.point { l } else { rows.lin * l } * (sign * rows.inv_mass[end]);
                    apply(body, dv.into(), (rows.w_ang[end] * l).into());
                }
            }
        }
    }

    /// Tree `t`'s largest joint error at the current poses, absolute (m)
    /// and relative to the joint's size (or the angle, rad), of the locked
    /// rows; the largest distance past a limit into its `limit_error`. Each
    /// row of the factorisation takes its new `C` (the Jacobian stays the
    /// factorisation's), and `x` the `−C` of the rows the projection holds.
    fn measure(&mut self, t: usize, joints: &[JointConstraint], bodies: &[SolverState], h: f32, elapsed: f32) -> (f32, f32) {
        let mut error = JointError::default();
        let mut six = (u32::MAX, [JointRow::default(); 6]);
        // The largest change of a Jacobian entry, lane-wise (reduced once at
        // the end: the same maximum as row by row).
        let mut drift = Vec3A::ZERO;
        let mut grew = self.trees[t].grew;
        for idx in self.nodes(t) {
            if self.simple_node(self.order[idx].joint, idx, joints, bodies, elapsed, &mut error, &mut drift) {
                continue;
            }
            let n = &self.order[idx];
            let fresh = &mut self.fresh[idx];
            node_rows(n, joints, bodies, h, elapsed, &mut six, &mut error, fresh);
            for x in fresh.iter_mut().filter(|x| x.is_off()) {
                // A padded row: a pivot of its own, no coupling.
                *x = JointRow::default();
            }
            let size = joints[n.joint as usize].size();
            // A one-row node (a distance joint) padded then and now has
            // nothing to compare in its last two rows.
            let padded = |r: &[JointRow; 3]| r[1].is_off() && r[2].is_off();
            let used = if padded(&self.row[idx]) && padded(fresh) { 1 } else { 3 };
            for (stored, fresh) in self.row[idx].iter_mut().zip(fresh.iter()).take(used) {
                if std::mem::discriminant(&stored.kind) == std::mem::discriminant(&fresh.kind) {
                    // A motor whose terms changed (a new target or
                    // stiffness, another step length) changes its
                    // compliance on the diagonal.
                    grew |= stored.kind != fresh.kind && !matches!(stored.kind, RowKind::Limit);
                    stored.c = fresh.c;
                    // A row with a linear part has lever arms (m) in its
                    // angular parts; an angular row's are unit axes.
                    let lever = if stored.lin == Vec3::ZERO { 1.0 } else { size };
                    drift = drift.max(row_drift(stored, fresh, lever));
                } else if stored.is_off() {
                    grew = true;
                }
            }
            self.x[idx] = projection_rhs(&self.row[idx]);
        }
        let tree = &mut self.trees[t];
        (tree.drift, tree.grew, tree.limit_error) = (drift.max_element(), grew, error.limit);
        (error.abs, error.rel)
    }

    /// [`Self::measure`] of one node of a distance or unlimited ball joint
    /// (most of a chain's): its rows are locked (a distance joint's last two
    /// padded) now and when factored, so there is no kind to compare and no
    /// padding to clear, and its `−C` is the projection's right-hand side
    /// whole. Its fresh rows go straight into `fresh` (each copy of three
    /// rows was a tenth of a chain's measure); false for any other node (or
    /// one whose factorisation held other kinds: then the general measure
    /// decides). The same values as the general measure, bit for bit.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn simple_node(
        &mut self,
        joint: u32,
        idx: usize,
        joints: &[JointConstraint],
        bodies: &[SolverState],
        elapsed: f32,
        error: &mut JointError,
        drift: &mut Vec3A,
    ) -> bool {
        let j = &joints[joint as usize];
        let stored = &mut self.row[idx];
        let used = if stored[1].is_off() { 1 } else { 3 };
        let rows = &mut self.fresh[idx];
        if !stored[..used].iter().all(|r| r.kind == RowKind::Locked) || !j.simple_rows_into(&bodies[j.a as usize], &bodies[j.b as usize], elapsed, rows) {
            return false;
        }
        if (used == 1) != rows[1].is_off() {
            // (`rows` holds the fresh rows all the same.)
            return false;
        }
        error.add_gap(rows, j.size());
        let size = j.size();
        let mut rhs = [0.0f32; 3];
        for ((stored, fresh), rhs) in stored.iter_mut().zip(rows.iter()).zip(&mut rhs).take(used) {
            stored.c = fresh.c;
            *rhs = -fresh.c;
            // Every row has a linear part: its angular parts are lever arms.
            *drift = drift.max(row_drift(stored, fresh, size));
        }
        self.x[idx] = flush(Vec3A::from_array(rhs));
        true
    }

    /// One Newton step `J Δx = −C(x)` along `M⁻¹ Jᵀ` of the current
    /// factorisation, from the error `before` that [`Self::measure`] just
    /// found (and its `−C` in `x`). A step that would raise the largest
    /// error is halved until it does not (at most [`LINE_SEARCH`] times):
    /// far from the manifold the linearisation can overshoot, and a chain at
    /// dt = 0.1 s whose links move two lengths per substep tore without
    /// this.
    #[allow(clippy::too_many_arguments)]
    fn correct(&mut self, t: usize, joints: &[JointConstraint], bodies: &mut [SolverState], h: f32, elapsed: f32, before: (f32, f32)) {
        let nodes = self.nodes(t);
        let mut step = std::mem::take(&mut self.spare);
        step.clear();
        step.extend_from_slice(&self.x[nodes.clone()]);
        self.substitute(&mut step, nodes.start, nodes.end);
        // The poses to go back to, if a line search may halve the step.
        self.saved.clear();
        if before.1 >= LINE_SEARCH_ABOVE {
            let tree = &self.tree_bodies[self.tree_first[t] as usize..self.tree_first[t + 1] as usize];
            self.saved.extend(tree.iter().map(|&i| (bodies[i as usize].dp, bodies[i as usize].dq)));
        }
        let mut scale = 1.0;
        for attempt in 0..=LINE_SEARCH {
            self.distribute(nodes.clone(), joints, &step, scale, |body, dx, turn| {
                let b = &mut bodies[body as usize];
                b.dp += dx;
                // The turn by `(1, ½ turn)` normalised, not the exponential
                // map: the same to first order, all a Newton step needs
                // (the next measure takes the poses as they are), without
                // its sine and cosine.
                b.dq = (Quat::from_xyzw(0.5 * turn.x, 0.5 * turn.y, 0.5 * turn.z, 1.0) * b.dq).normalize();
            });
            // Close to the manifold the step is trusted.
            if attempt == LINE_SEARCH || before.1 < LINE_SEARCH_ABOVE {
                break;
            }
            let after = self.measure(t, joints, bodies, h, elapsed);
            if after.1 < before.1 {
                break;
            }
            self.restore_poses(t, bodies);
            scale *= 0.5;
        }
        self.spare = step;
    }

    /// Puts tree `t`'s bodies back where the last [`Self::correct`] found them.
    fn restore_poses(&self, t: usize, bodies: &mut [SolverState]) {
        for (&i, &(dp, dq)) in self.bodies(t).iter().zip(&self.saved) {
            bodies[i as usize].dp = dp;
            bodies[i as usize].dq = dq;
        }
    }

    /// Whether a body's inverse mass or world inverse inertia changed by
    /// more than `tolerance` (relative) since the factorisation was made: a
    /// body without symmetric inertia turning changes it, even about an
    /// axis that leaves its rows as they were.
    fn masses_moved(&self, t: usize, joints: &[JointConstraint], masses: &[SolverMass], tolerance: f32) -> bool {
        let nodes = self.nodes(t);
        self.order[nodes.clone()].iter().zip(&self.rows[nodes]).any(|(n, r)| {
            let j = &joints[n.joint as usize];
            [j.a, j.b].iter().zip(r.inv_i.iter().zip(&r.inv_mass)).any(|(&body, (&inv_i, &inv_mass))| {
                let m = &masses[body as usize];
                let (then, now) = (inv_i.simd(), m.inv_i.simd());
                // Not NaN-proof the way `f32::max` is: a change that is not
                // a number counts as moved.
                beyond(largest(now - then), tolerance * largest(then)) || m.inv_mass != inv_mass
            })
        })
    }

    /// Post-stabilisation (Cline and Pai, 2003): Newton steps onto the
    /// position manifold, each along the factorisation at the current
    /// poses, velocities untouched, so it adds no energy. It stops once
    /// every joint is within [`NEWTON_TOLERANCE`] of its size, after at most
    /// [`NEWTON_STEPS`] steps, and leaves a factorisation that fits the
    /// final poses for the velocity solves that follow.
    ///
    /// One factorisation serves both: it holds the substep's rows (locked
    /// rows, limits passed or about to be, motors with their compliance),
    /// and the projection's right-hand side is `−C` on the rows it holds
    /// and zero on the others, so a Newton step still solves the locked
    /// rows' linearisation exactly and leaves each motor's and free limit's
    /// coordinate where it is. (It used to have rows of its own, which took
    /// a second factorisation per substep wherever a joint had a limit or a
    /// motor.) A factorisation is made again only where [`TreeState::stale`]
    /// says the bodies moved: a tree at rest keeps the step's first.
    ///
    /// Each tree is projected on its own, and stops when it is within the
    /// tolerance, whatever the others still need. (When the whole forest
    /// stepped together, every tree took the Newton steps and the
    /// factorisations of the one furthest off: per-tree projection measured
    /// 4–6% faster on the ragdoll piles.) Tried
    /// and dropped: no factorisation after the last Newton step, the
    /// velocity solves then using the Jacobian from before it. A 100-link
    /// chain stepped 25% faster, but the 1:1000 chain's energy drifted 2%
    /// instead of 0.45% (the ill-conditioned joint-space matrix amplifies
    /// even that small change of the Jacobian), and it needed 7.3 Newton
    /// steps per step instead of 4.
    /// Also dropped: a first, quasi-Newton step along the factorisation from
    /// before the position update, kept only if it reached the tolerance
    /// (the poses put back otherwise). The 100-link chain took 6.7
    /// factorisations per step instead of 9.2, but the 1:1000 chain 12.4
    /// instead of 8.5: a step along the old Jacobian also slides the links
    /// along the manifold, and that changed the motion enough to need more
    /// Newton steps later.
    ///
    /// One step is enough while links turn little in a substep. The whip at
    /// the free end of a falling 500-link chain reaches 90 m/s, 0.75 rad of
    /// turn per substep: one step then left 0.3 links of error, which grew
    /// until the chain tore at 6 s. Ten steps held it to 7 s. With a large
    /// mass ratio the iteration converges slowly (the joint-space matrix is
    /// ill-conditioned, and the light links move far along its weak
    /// directions): 10 point links under a bob 10⁴ times heavier needed
    /// 10–30 steps in some substeps; capped at 10, the error left grew and
    /// the chain blew up at 4.2 s (at 16 substeps it had held, the
    /// clue that pointed here). With the cap at 40 every chain of the
    /// catalog holds within 1e-4 of a link for 10 s, the dt = 0.1 chain
    /// included. Tried and dropped: adding the joints' geometric stiffness
    /// `h² f/L (1 − n nᵀ)` to the bodies' blocks (Andrews et al. 2017), on
    /// the theory that the bob's tension makes the light links' sideways
    /// mode too fast for the substep; it delayed the 1:10⁴ blow-up to 8 s,
    /// but a projection in that altered metric is not energy-safe, and a
    /// folding 1,000-ball distance chain gained energy until it went NaN.
    ///
    /// The relax pass that follows removes, every substep, the radial
    /// velocity a curved path needs; `restore_energy` gives that energy
    /// back. Tried first: SHAKE's position step (project along the
    /// substep's starting Jacobian and change velocities by `Δx/h`) kept the
    /// pendulum's energy to 0.4%, but a chain holding a 1000× heavier ball
    /// gained energy until links moved at 200 m/s, even when each projection
    /// was refused if it raised the error or the kinetic energy. Projecting
    /// along the substep's starting factorisation (a quasi-Newton step that
    /// would save a factorisation per substep) made the same 1:1000 chain
    /// explode: the joint-space matrix of a large mass ratio is
    /// ill-conditioned, and the small change of the Jacobian over a substep
    /// is amplified by it.
    ///
    /// Also tried and dropped, in trees of even masses: a predictor, the
    /// position update given a share `M⁻¹ Jᵀ S⁻¹ (−½ h κ)` of velocity that
    /// the velocities never get (`κ` from the anchors' `ω × (ω × r)`), so
    /// that it lands on the joints to second order. On the 100-link chain
    /// the error after the update fell 20 times and the Newton steps from
    /// 4.3 to 2.4 per step, but instructions only 3.7% (each substep still
    /// factors once for its velocity solves); the ragdoll pile 3.9 to 1.8
    /// steps and 0.6% more instructions. Given only to trees of at most 200
    /// nodes whose curvature mattered, the limited ragdolls took 7% fewer
    /// instructions, but the share moves bodies along their joints past
    /// what their contacts allow: the car's wheels overlapped the ground by
    /// 1.1 mm instead of 0.56, the limited ragdolls by 5.2 mm instead of
    /// 4.4 (and their joints opened to 8.0e-5 instead of 2.3e-5), the
    /// dropped chain by 2.1 mm instead of 1.5. And the 1,000-link chain took 21.6
    /// steps instead of 10.4: after 2 s its share made the error larger in
    /// most substeps, `J M⁻¹ Jᵀ y` matching the right-hand side to only 10%
    /// (median) for that smooth pattern along 1,000 links in f32. Nor did a
    /// Newton step corrected for its own second-order remainder (the same
    /// `κ` of the step's turns) converge faster: 500-link chain 7.2 to 9.0
    /// steps per step, 1,000-link 10.4 to 14.2. There the error a step
    /// leaves is 2.8 times the square of its largest row drift in every
    /// step measured: a smooth error along a long chain takes a turn about
    /// a hundred times its size to remove.
    pub(crate) fn post_stabilize(
        &mut self,
        joints: &[JointConstraint],
        bodies: &mut [SolverState],
        masses: &[SolverMass],
        ctx: &StepContext,
        elapsed: f32,
        last: bool,
    ) {
        // The counters count what the busiest tree needed.
        let (mut factorizations, mut newton_steps) = (0, 0);
        self.error = (0.0, 0.0);
        for t in 0..self.trees.len() {
            let (mut f, mut n) = (0, 0);
            // After the step's last projection, the relax pass solves only
            // trees that touch nothing (see `solve`), and the next step
            // factors again every tree its poses have moved (see
            // `begin_step`): a tree that touches something needs a
            // factorisation then only for Newton steps.
            let solved_again = !last || !self.trees[t].touches;
            let mut error = self.measure(t, joints, bodies, ctx.h, elapsed);
            // The masses change only with the position update before this
            // (the inertia turns with its body); after a factorisation here
            // they are its own, so only the rows need checking again.
            let (stop, newton_reuse) = (self.trees[t].tolerance, self.trees[t].newton_reuse);
            let done = |error: (f32, f32), limit: f32| error.1 <= stop && limit <= LIMIT_TOLERANCE;
            // Newton steps along a factorisation from other poses converge
            // slowly in a long tree (see `SMALL_TREE`): they may take one as
            // old as the velocity solves only in a small one.
            let converged = done(error, self.trees[t].limit_error);
            let tolerance = if converged { self.trees[t].reuse } else { newton_reuse };
            if (solved_again || !converged) && (self.trees[t].stale(tolerance) || self.masses_moved(t, joints, masses, tolerance)) {
                self.refactor(t, joints, masses);
                f += 1;
            }
            for k in 0..NEWTON_STEPS {
                if done(error, self.trees[t].limit_error) {
                    break;
                }
                n += 1;
                self.correct(t, joints, bodies, ctx.h, elapsed, (error.0, error.1.max(self.trees[t].limit_error)));
                error = self.measure(t, joints, bodies, ctx.h, elapsed);
                if done(error, self.trees[t].limit_error) || k + 1 == NEWTON_STEPS {
                    break;
                }
                if self.trees[t].stale(newton_reuse) {
                    self.refactor(t, joints, masses);
                    f += 1;
                }
            }
            self.error = (self.error.0.max(error.0), self.error.1.max(error.1).max(self.trees[t].limit_error));
            if solved_again && self.trees[t].stale(self.trees[t].reuse) {
                self.refactor(t, joints, masses);
                f += 1;
            }
            factorizations = factorizations.max(f);
            newton_steps = newton_steps.max(n);
        }
        self.factorizations += factorizations;
        self.newton_steps += newton_steps;
    }

    /// Solves for the impulses that make every forest joint's velocity row
    /// hold (`J v = −b`, `b` the position bias when `use_bias`, minus any
    /// drive, and the motors' terms), and applies them. Bounded rows that
    /// leave their bounds are held at them and the rest solved again
    /// (see [`Self::hold_bounds`]).
    ///
    /// The relax pass (`use_bias` false) solves only the trees that touch
    /// nothing (see [`Self::mark_touching`]): it takes the bias velocity out of
    /// their motion and gives back the energy that projecting at the new
    /// poses took (see [`Self::restore_energy`]), which a swinging tree
    /// needs (without it, a hinged pendulum's period was 4.7e-3 off instead
    /// of 1.8e-5, and a chain under a heavy bob lost 5% of its energy
    /// instead of 0.5%). A tree a contact touches gets neither: the
    /// contacts of the relax pass have the last word on its velocities,
    /// and the next substep's biased solve puts them back on its joints,
    /// which can only take energy out. Measured on ten limited ragdolls
    /// (mean of four runs nudged by 1 µm): 2.3% fewer instructions per
    /// step, the joint error 1.9e-5 of a joint's size instead of 4.1e-5 and
    /// the overlap 5.0 mm instead of 5.7.
    pub(crate) fn solve(
        &mut self,
        joints: &mut [JointConstraint],
        bodies: &mut [SolverState],
        masses: &[SolverMass],
        ctx: &StepContext,
        elapsed: f32,
        use_bias: bool,
    ) {
        let restore = !use_bias;
        self.active.clear();
        self.active.extend(self.trees.iter().map(|tree| !(restore && tree.touches)));
        if !self.active.iter().any(|&a| a) {
            return;
        }
        if restore {
            self.tree_energy(bodies, masses);
        }
        let mut x = std::mem::take(&mut self.x);
        for t in 0..self.trees.len() {
            if self.active[t] {
                let nodes = self.nodes(t);
                self.velocity_rhs(nodes.clone(), &mut x, joints, bodies, ctx, elapsed, use_bias);
                self.substitute(&mut x[nodes.clone()], nodes.start, nodes.end);
            }
        }
        self.x = x;
        if self.trees.iter().zip(&self.active).any(|(t, &a)| a && t.bounded) {
            self.hold_bounds(joints);
        }
        for t in 0..self.trees.len() {
            if !self.active[t] {
                continue;
            }
            let nodes = self.nodes(t);
            self.distribute(nodes.clone(), joints, &self.x[nodes.clone()], 1.0, |body, dv, dw| {
                let b = &mut bodies[body as usize];
                b.v += dv;
                b.w += dw;
            });
            for idx in nodes {
                let (n, l) = (&self.order[idx], self.x[idx]);
                let j = &mut joints[n.joint as usize];
                for r in 0..3 {
                    j.add_slot_impulse(3 * n.group as usize + r, &self.row[idx][r], l[r]);
                }
            }
        }
        if restore {
            self.restore_energy(bodies, masses);
        }
    }

    /// `−(J v + b) − γ λ_substep` per node into `x`, with the rows of the
    /// factorisation (so that the solve is an exact projection in its
    /// metric) and their current `C`.
    ///
    /// Tried and dropped: a second-order term in the biased target of a
    /// ball joint's rows, `½ h C̈` from the anchors' `ω × (ω × r)` (or the
    /// exponential map's whole remainder), so that the position update
    /// itself lands on the joint to third order. The 500-link chain's
    /// Newton steps fell from 7.4 to 2.2 per step over 600 steps, but the
    /// 100-link chain's energy drift rose from 0.14 to 0.48 of its scale and
    /// the 500-link and 1:1000 chains blew up (with the exact remainder,
    /// every chain did, `restore_energy` on or off). Not found why; a term
    /// quadratic in the links' spin, fed back through the impulse it asks
    /// for, is the suspect.
    #[allow(clippy::too_many_arguments)]
    fn velocity_rhs(
        &self,
        nodes: std::ops::Range<usize>,
        x: &mut [Vec3A],
        joints: &[JointConstraint],
        bodies: &[SolverState],
        ctx: &StepContext,
        elapsed: f32,
        use_bias: bool,
    ) {
        for idx in nodes {
            let n = &self.order[idx];
            let j = &joints[n.joint as usize];
            let (a, b) = (&bodies[j.a as usize], &bodies[j.b as usize]);
            let drive = j.drive_rate(elapsed);
            // `JointRow::velocity` of the three rows at once: the
            // factorisation's Jacobian, a row per column, transposed onto
            // the bodies' velocities (the same products, summed in the same
            // order, as a dot product per row).
            let (dv, wa, wb) = ((b.v - a.v).simd(), a.w.simd(), b.w.simd());
            let rows = &self.rows[idx];
            let linear = if rows.point { dv } else { rows.lin.transpose() * dv };
            let velocity = linear + rows.ang[0].transpose() * wa + rows.ang[1].transpose() * wb;
            let mut e = [0.0f32; 3];
            for (r, (row, e)) in self.row[idx].iter().zip(&mut e).enumerate() {
                if row.is_off() {
                    continue;
                }
                let velocity = velocity[r];
                let (bias, gamma) = row.bias(ctx, use_bias);
                let drive = if r == 0 { drive } else { 0.0 };
                *e = -(velocity + bias + gamma * j.substep[3 * n.group as usize + r] - drive);
            }
            x[idx] = flush(Vec3A::from_array(e));
        }
    }

    /// The active set of the bounded rows (limits, motors), on the
    /// substep's total impulse `λ_substep + x`: a row whose solution leaves
    /// its bounds is held at the bound and the rest solved again, exactly,
    /// without refactoring: with `E` the held rows and `t` their values,
    /// `x' = x + Z μ`, `Z = S⁻¹ E`, `(Eᵀ Z) μ = t − Eᵀ x` (one substitution
    /// per held row, over its tree only, and a small dense solve per tree).
    /// A held row stays held; after [`ACTIVE_SET_ROUNDS`] rounds whatever
    /// still leaves its bounds is clamped.
    fn hold_bounds(&mut self, joints: &[JointConstraint]) {
        self.held.clear();
        self.unbounded.clear();
        self.unbounded.extend_from_slice(&self.x);
        for round in 0..=ACTIVE_SET_ROUNDS {
            let before = self.held.len();
            // Only trees whose factorisation holds a bounded row have one.
            for t in 0..self.trees.len() {
                if !(self.active[t] && self.trees[t].bounded) {
                    continue;
                }
                for idx in self.nodes(t) {
                    let n = self.order[idx];
                    for r in 0..3 {
                        let row = &self.row[idx][r];
                        if !matches!(row.kind, RowKind::Limit | RowKind::Motor { .. }) {
                            continue;
                        }
                        let done = joints[n.joint as usize].substep[3 * n.group as usize + r];
                        let (lo, hi) = row.bounds();
                        let total = done + self.x[idx][r];
                        if (lo..=hi).contains(&total) {
                            continue;
                        }
                        let target = total.clamp(lo, hi) - done;
                        if round == ACTIVE_SET_ROUNDS {
                            self.x[idx][r] = target;
                        } else if !self.held.iter().any(|&(_, i, k, _)| i as usize == idx && k as usize == r) {
                            self.held.push((n.tree, idx as u32, r as u8, target));
                        }
                    }
                }
            }
            if self.held.len() == before || round == ACTIVE_SET_ROUNDS {
                return;
            }
            for h in before..self.held.len() {
                let (t, idx, r, _) = self.held[h];
                let (first, end) = (self.tree_nodes[t as usize] as usize, self.tree_nodes[t as usize + 1] as usize);
                let mut z = if h < self.columns.len() { std::mem::take(&mut self.columns[h]) } else { Vec::new() };
                z.clear();
                z.resize(end - first, Vec3A::ZERO);
                z[idx as usize - first][r as usize] = 1.0;
                self.substitute(&mut z, first, end);
                if h < self.columns.len() {
                    self.columns[h] = z;
                } else {
                    self.columns.push(z);
                }
            }
            // Each tree's held rows together, for `apply_held` (a row is held
            // once, so the keys are distinct and any sort gives this order),
            // in scratch kept from step to step.
            let mut order = std::mem::take(&mut self.held_order);
            order.clear();
            order.extend(0..self.held.len());
            order.sort_unstable_by_key(|&h| (self.held[h].0, self.held[h].1, self.held[h].2));
            let mut held = std::mem::take(&mut self.held_sorted);
            held.clear();
            held.extend(order.iter().map(|&h| self.held[h]));
            let mut columns = std::mem::take(&mut self.columns_sorted);
            columns.clear();
            columns.extend(order.iter().map(|&h| std::mem::take(&mut self.columns[h])));
            self.held_sorted = std::mem::replace(&mut self.held, held);
            self.columns_sorted = std::mem::replace(&mut self.columns, columns);
            self.held_order = order;
            self.x.copy_from_slice(&self.unbounded);
            self.apply_held();
        }
    }

    /// `x = x_unbounded + Z μ` with `μ` from each tree's `(Eᵀ Z) μ = t − Eᵀ x`.
    fn apply_held(&mut self) {
        let mut start = 0;
        while start < self.held.len() {
            let tree = self.held[start].0;
            let end = start + self.held[start..].iter().take_while(|h| h.0 == tree).count();
            let m = end - start;
            let first = self.tree_nodes[tree as usize] as usize;
            let at = |z: &[Vec3A], h: &(u32, u32, u8, f32)| z[h.1 as usize - first][h.2 as usize];
            let (mut g, mut rhs) = (std::mem::take(&mut self.dense), std::mem::take(&mut self.dense_rhs));
            g.clear();
            g.resize(m * m, 0.0);
            rhs.clear();
            rhs.resize(m, 0.0);
            for p in 0..m {
                let hp = self.held[start + p];
                for q in 0..m {
                    g[p * m + q] = f64::from(at(&self.columns[start + q], &hp));
                }
                rhs[p] = f64::from(hp.3 - self.x[hp.1 as usize][hp.2 as usize]);
            }
            dense_spd_solve(&mut g, &mut rhs, m);
            for (q, &mu) in rhs.iter().enumerate() {
                for (k, z) in self.columns[start + q].iter().enumerate() {
                    self.x[first + k] += *z * mu as f32;
                }
            }
            (self.dense, self.dense_rhs) = (g, rhs);
            start = end;
        }
    }

    /// Each tree's kinetic energy `½ vᵀ M v` into `self.energy`: of the
    /// trees the relax pass solves (all touch nothing) whose energy
    /// `restore_energy` may give back, those where no limit or motor acts;
    /// zero for the others.
    fn tree_energy(&mut self, bodies: &[SolverState], masses: &[SolverMass]) {
        self.energy.clear();
        for t in 0..self.trees.len() {
            let energy = if !self.active[t] || self.trees[t].bounded {
                0.0
            } else {
                self.bodies(t).iter().map(|&i| kinetic_energy(&bodies[i as usize], &masses[i as usize])).sum()
            };
            self.energy.push(energy);
        }
    }

    /// Velocity projection at successive poses is dissipative: the path of
    /// a swinging joint curves, and each projection removes the velocity
    /// component normal to the new tangent space, a fraction `(hω)²` of the
    /// kinetic energy per substep (a 2 m pendulum released at 90° lost 12%
    /// of its energy in 10 s). Since `J v = 0` is linear, scaling a tree's
    /// velocities by `√(E_before / E_after)` keeps every joint satisfied and
    /// gives the energy back, like turning the velocity instead of
    /// shortening it. Only for trees that touch nothing (a projection after
    /// a contact impulse is a real inelastic exchange) and only when the
    /// loss is below 1% (larger ones are not curvature but an inconsistent
    /// velocity being made consistent, which must lose energy).
    fn restore_energy(&mut self, bodies: &mut [SolverState], masses: &[SolverMass]) {
        for (t, &before) in self.energy.iter().enumerate() {
            // Zero for trees that touch something or are driven.
            if before == 0.0 {
                continue;
            }
            let tree = self.bodies(t);
            let after: f64 = tree.iter().map(|&i| kinetic_energy(&bodies[i as usize], &masses[i as usize])).sum();
            if after > 0.0 && after < before && before < 1.01 * after {
                let scale = (before / after).sqrt() as f32;
                for &i in tree {
                    let b = &mut bodies[i as usize];
                    b.v *= scale;
                    b.w *= scale;
                }
            }
        }
    }
}

/// The body of joint `k` at the other end from `body`.
fn other_end(joints: &[JointConstraint], k: u32, body: u32) -> u32 {
    let j = &joints[k as usize];
    if j.a == body {
        j.b
    } else {
        j.a
    }
}

/// Scratch of [`tree_centre`]: per body its distance from where a search
/// started (`u32::MAX` when not reached) and the body before it, and the
/// search's queue.
#[derive(Default)]
struct CentreScratch {
    distance: Vec<u32>,
    before: Vec<u32>,
    queue: Vec<u32>,
}

/// The body in the middle of the longest path of `start`'s tree (the
/// forest joints in `adjacency`), counted in joints, a ground joint being
/// one more joint to a leaf beyond its body.
///
/// Rooted there, the tree's branches are as short as they can be, and
/// joints of equal height in different branches are eliminated side by
/// side (see [`by_height`]). A chain held at one end, rooted there, is one
/// path from its free end: each joint's factorisation waited on the one
/// below it (the 3×3 Cholesky's square roots and divisions, about half of
/// a 500-link chain's factorisation). Rooted in its middle it is two
/// paths, whose joints alternate.
fn tree_centre(start: u32, joints: &[JointConstraint], dynamic: &[bool], adjacency: &[Vec<u32>], s: &mut CentreScratch) -> u32 {
    let nb = adjacency.len();
    if s.distance.len() != nb {
        s.distance.clear();
        s.distance.resize(nb, u32::MAX);
        s.before.clear();
        s.before.resize(nb, u32::MAX);
    }
    let other = |k: u32, body: u32| other_end(joints, k, body);
    // Breadth first from `from`, at distance `d0`: the farthest end, as
    // its body, whether it is the ground beyond that body, and its
    // distance. The distances stay set for the walk back.
    let farthest = |from: u32, d0: u32, s: &mut CentreScratch| {
        s.queue.clear();
        s.queue.push(from);
        s.distance[from as usize] = d0;
        s.before[from as usize] = u32::MAX;
        let mut best = (from, false, d0);
        let mut i = 0;
        while let Some(&u) = s.queue.get(i) {
            i += 1;
            let d = s.distance[u as usize];
            if d > best.2 {
                best = (u, false, d);
            }
            for &k in &adjacency[u as usize] {
                let v = other(k, u);
                if !dynamic[v as usize] {
                    if d + 1 > best.2 {
                        best = (u, true, d + 1);
                    }
                } else if s.distance[v as usize] == u32::MAX {
                    s.distance[v as usize] = d + 1;
                    s.before[v as usize] = u;
                    s.queue.push(v);
                }
            }
        }
        best
    };
    let clear = |s: &mut CentreScratch| {
        for &b in &s.queue {
            s.distance[b as usize] = u32::MAX;
        }
    };
    let (end, through_ground, _) = farthest(start, 0, s);
    clear(s);
    // From that end (the ground beyond it at distance 0), to the other.
    let first = u32::from(through_ground);
    let (mut body, _, length) = farthest(end, first, s);
    // Back from the far end to the middle, never past the first body.
    let middle = (length / 2).max(first);
    while s.distance[body as usize] > middle {
        body = s.before[body as usize];
    }
    clear(s);
    body
}

/// Orders one tree's nodes by the height of their joints (leaves 0, a
/// joint one above the highest below its lower body), keeping the
/// depth-first order among equals: every joint still comes after those
/// below it, and joints of equal height, in different branches, come one
/// after another, so the eliminations and substitutions of different
/// branches interleave instead of each waiting on the last.
fn by_height(nodes: &mut [Node], height: &[u32]) {
    nodes.sort_by_key(|n| height[n.joint as usize]);
}

/// The joint errors [`JointForest::measure`] reports.
#[derive(Copy, Clone, Debug, Default)]
struct JointError {
    /// Locked rows: the largest error (m, or rad for angular rows) ...
    abs: f32,
    /// ... and relative to the joint's size.
    rel: f32,
    /// The largest distance past a limit.
    limit: f32,
}

impl JointError {
    /// Adds a distance or unlimited ball joint's error: the length of its
    /// rows' `C` (`size`: the joint's).
    #[inline]
    fn add_gap(&mut self, rows: &[JointRow; 3], size: f32) {
        let gap = Vec3::new(rows[0].c, rows[1].c, rows[2].c).length();
        self.rel = self.rel.max(gap / size);
        self.abs = self.abs.max(gap);
    }
}

/// Node `n`'s three rows at the current poses, for a substep of `h`, with
/// the joint's error added to `error` at its first node (`six` keeps the
/// six rows of the last joint made, so its second node reuses them), into
/// `out`.
#[allow(clippy::too_many_arguments)]
fn node_rows(
    n: &Node,
    joints: &[JointConstraint],
    bodies: &[SolverState],
    h: f32,
    elapsed: f32,
    six: &mut (u32, [JointRow; 6]),
    error: &mut JointError,
    out: &mut [JointRow; 3],
) {
    let j = &joints[n.joint as usize];
    let (a, b) = (&bodies[j.a as usize], &bodies[j.b as usize]);
    if j.simple_rows_into(a, b, elapsed, out) {
        error.add_gap(out, j.size());
        return;
    }
    if six.0 != n.joint {
        six.0 = n.joint;
        j.rows_into(a, b, h, elapsed, &mut six.1);
        let (lin, ang, limit) = JointConstraint::locked_and_limit_errors(&six.1);
        error.rel = error.rel.max(lin / j.size()).max(ang);
        error.abs = error.abs.max(lin);
        error.limit = error.limit.max(limit);
    }
    let g = 3 * n.group as usize;
    out.copy_from_slice(&six.1[g..g + 3]);
}

/// How far a row's Jacobian moved from `stored` to `fresh`, entry by entry
/// (lane-wise), its angular parts divided by `lever` (the joint's size for a
/// row with a linear part, whose angular parts are lever arms; 1 for an
/// angular row's unit axes).
#[inline(always)]
fn row_drift(stored: &JointRow, fresh: &JointRow, lever: f32) -> Vec3A {
    let far = |a: Vec3, b: Vec3| (a.simd() - b.simd()).abs();
    let angular = far(stored.ang_a, fresh.ang_a).max(far(stored.ang_b, fresh.ang_b));
    far(stored.lin, fresh.lin).max(angular / lever)
}

/// Whether `x` is past `limit`, or either is not a number (a drift or a
/// change that is not a number counts as moved).
#[inline(always)]
fn beyond(x: f32, limit: f32) -> bool {
    !matches!(x.partial_cmp(&limit), Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal))
}

/// The largest entry of a block in size (lane-wise maxima; a NaN entry may
/// make it NaN).
#[inline(always)]
fn largest(m: Mat3A) -> f32 {
    m.x_axis.abs().max(m.y_axis.abs()).max(m.z_axis.abs()).max_element()
}

/// The first row of a block: a one-row node's part of it.
#[inline(always)]
fn first_row(m: &Mat3A) -> Vec3A {
    Vec3A::new(m.x_axis.x, m.y_axis.x, m.z_axis.x)
}

/// The position projection's right-hand side for one node: `−C` of the
/// rows it holds (locked rows and limits passed), zero for the others
/// (a motor or a limit not yet passed keeps its coordinate).
fn projection_rhs(row: &[JointRow; 3]) -> Vec3A {
    let c = |r: &JointRow| if r.projected() { -r.c } else { 0.0 };
    flush(Vec3A::new(c(&row[0]), c(&row[1]), c(&row[2])))
}

/// Below this (absolute for vectors, relative to its block's largest entry
/// for a block) an entry is made zero (see [`flush`], [`flush_cols`]).
const NEGLIGIBLE: f32 = 1e-20;

/// `v` with entries smaller than `floor` in size made zero.
#[inline(always)]
fn zero_below(v: Vec3A, floor: f32) -> Vec3A {
    Vec3A::select(v.abs().cmplt(Vec3A::splat(floor)), Vec3A::ZERO, v)
}

/// A block with the entries below [`NEGLIGIBLE`] of its largest made zero:
/// noise at f32's precision, whose products would be subnormal. Relative,
/// so a block of a huge, heavy body (entries of 1e-21, all of them real)
/// keeps every entry.
#[inline(always)]
fn flush_cols(m: Mat3A) -> Mat3A {
    let floor = NEGLIGIBLE * largest(m);
    Mat3A::from_cols(zero_below(m.x_axis, floor), zero_below(m.y_axis, floor), zero_below(m.z_axis, floor))
}

/// `v` with entries below [`NEGLIGIBLE`] in size made zero. A body at rest
/// on its joints keeps a relative velocity that shrinks by a factor each
/// substep, and after some seconds it reaches f32's subnormal range, where
/// every operation on it is many times slower.
#[inline(always)]
fn flush(v: Vec3A) -> Vec3A {
    zero_below(v, NEGLIGIBLE)
}

/// Solves `G μ = b` for a symmetric positive definite `m × m` `G` (row
/// major) by Cholesky, in place; a pivot that is not positive gets a tiny
/// one.
pub(super) fn dense_spd_solve(g: &mut [f64], b: &mut [f64], m: usize) {
    dense_cholesky(g, m);
    dense_substitute(g, b, m);
}

/// The lower Cholesky factor of a symmetric positive definite `m × m` `G`
/// (row major), in place (its lower triangle), its diagonal stored
/// inverted (`1/L_ii`, so that the solves multiply: an f64 division takes
/// the time of several multiplications); a pivot that is not positive gets
/// a tiny one.
pub(super) fn dense_cholesky(g: &mut [f64], m: usize) {
    let scale = (0..m).map(|i| g[i * m + i].abs()).fold(1e-300, f64::max);
    let floor = 1e-12 * scale;
    for j in 0..m {
        let (done, rest) = g.split_at_mut((j + 1) * m);
        let row_j = &mut done[j * m..];
        let d = row_j[j] - dot(&row_j[..j], &row_j[..j]);
        let l = if d > floor { d.sqrt() } else { floor.sqrt() };
        let inv_l = 1.0 / l;
        row_j[j] = inv_l;
        let row_j = &row_j[..j];
        for row_i in rest.chunks_exact_mut(m) {
            row_i[j] = (row_i[j] - dot(&row_i[..j], row_j)) * inv_l;
        }
    }
}

/// `a · b` with four running sums (a single sum waits on each
/// multiply-add before the next: the dense factorisation of a 32-point
/// contact island was bound by that latency).
#[inline]
pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    let mut s = [0.0f64; 4];
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            s[k] += x[k] * y[k];
        }
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

/// Solves `L Lᵀ μ = b` in place for a factor from [`dense_cholesky`].
pub(super) fn dense_substitute(g: &[f64], b: &mut [f64], m: usize) {
    for i in 0..m {
        let row = &g[i * m..i * m + i];
        b[i] = (b[i] - dot(row, &b[..i])) * g[i * m + i];
    }
    for i in (0..m).rev() {
        let mut s = b[i];
        for p in i + 1..m {
            s -= g[p * m + i] * b[p];
        }
        b[i] = s * g[i * m + i];
    }
}

/// `½ (m v² + ωᵀ I ω)` of one body.
fn kinetic_energy(b: &SolverState, m: &SolverMass) -> f64 {
    let lin = f64::from(recip_or_zero(m.inv_mass)) * f64::from(b.v.length_squared());
    let ang = f64::from(b.w.dot(m.inv_i.inverse() * b.w));
    0.5 * (lin + ang)
}

/// The lower Cholesky factor `L` of a symmetric positive definite 3×3 `A`
/// (`A = L Lᵀ`), stored with its diagonal inverted (`1/L_ii`), so that the
/// solves multiply rather than divide. A pivot that is not positive (a
/// degenerate joint, e.g. a distance joint whose anchors met) is replaced
/// by a tiny positive one relative to the block's scale, so the solve stays
/// finite and that row simply gets no impulse to speak of.
fn cholesky(a: &Mat3A) -> Mat3A {
    let (c0, c1, c2) = (a.x_axis, a.y_axis, a.z_axis);
    let scale = c0.x.abs().max(c1.y.abs()).max(c2.z.abs());
    let floor = (1e-12 * scale).max(f32::MIN_POSITIVE);
    // `√d / d`: the root and the reciprocal at once, not one after the
    // other (a tree's factorisation is a chain of these, each waiting on
    // the one before: medians of 9 to 15 alternating runs, the 1:1000
    // chain 1-7% faster, the 100-link chain 2-3%, the 1:10⁴ bob 1-3%). An
    // infinite pivot gives 0, as `1/√d` did.
    let inv_pivot = |d: f32| {
        let d = if d > floor { d } else { floor };
        if d < f32::INFINITY {
            d.sqrt() * (1.0 / d)
        } else {
            0.0
        }
    };
    let i00 = inv_pivot(c0.x);
    let l10 = c0.y * i00;
    let l20 = c0.z * i00;
    let i11 = inv_pivot(c1.y - l10 * l10);
    let l21 = (c1.z - l20 * l10) * i11;
    let i22 = inv_pivot(c2.z - l20 * l20 - l21 * l21);
    Mat3A::from_cols(Vec3A::new(i00, l10, l20), Vec3A::new(0.0, i11, l21), Vec3A::new(0.0, 0.0, i22))
}

/// [`cholesky`] of a pivot whose second and third rows are padding (a
/// pivot of their own there, zeros beside it): the same factor, with one
/// root (the padding's own factor is never read: its rows carry nothing).
fn cholesky_first(a: &Mat3A) -> Mat3A {
    let d = a.x_axis.x;
    let floor = (1e-12 * d.abs()).max(f32::MIN_POSITIVE);
    Mat3A::from_diagonal(Vec3::new(1.0 / if d > floor { d } else { floor }.sqrt(), 1.0, 1.0))
}

/// `L⁻¹ b` for a factor from [`cholesky`].
#[inline]
fn forward(l: &Mat3A, b: Vec3A) -> Vec3A {
    let (c0, c1, c2) = (l.x_axis, l.y_axis, l.z_axis);
    let x = b.x * c0.x;
    let y = (b.y - c0.y * x) * c1.y;
    let z = (b.z - c0.z * x - c1.z * y) * c2.z;
    Vec3A::new(x, y, z)
}

/// `L⁻ᵀ y` for a factor from [`cholesky`].
#[inline]
fn backward(l: &Mat3A, y: Vec3A) -> Vec3A {
    let (c0, c1, c2) = (l.x_axis, l.y_axis, l.z_axis);
    let z = y.z * c2.z;
    let yy = (y.y - c1.z * z) * c1.y;
    let x = (y.x - c0.y * yy - c0.z * z) * c0.x;
    Vec3A::new(x, yy, z)
}

/// `L⁻¹ A`, column by column.
#[inline]
fn forward_cols(l: &Mat3A, a: &Mat3A) -> Mat3A {
    Mat3A::from_cols(forward(l, a.x_axis), forward(l, a.y_axis), forward(l, a.z_axis))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_known_system() {
        let a = Mat3A::from_cols(Vec3A::new(4.0, 1.0, 0.5), Vec3A::new(1.0, 3.0, 1.0), Vec3A::new(0.5, 1.0, 2.0));
        let x = Vec3A::new(1.0, -2.0, 0.5);
        let stored = cholesky(&a);
        let mut l = stored;
        for k in 0..3 {
            l.col_mut(k)[k] = 1.0 / stored.col(k)[k];
        }
        // f32: entries up to 4 and a condition number of about 4 allow a
        // few units in the last place (1.2e-7 relative) and no more.
        assert!((l * l.transpose() - a).to_cols_array().iter().all(|e| e.abs() < 2e-6));
        let solved = backward(&stored, forward(&stored, a * x));
        assert!((solved - x).length() < 2e-6, "{solved:?}");
    }
}
