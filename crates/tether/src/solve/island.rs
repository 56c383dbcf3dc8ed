//! The direct joint solver: every joint of a tree-shaped island solved
//! together, exactly, in time linear in the island's size (Baraff's
//! "Linear-time dynamics using Lagrange multipliers", 1996).
//!
//! For velocities `v`, the joint impulses `λ` of an island must make every
//! row hold at once: `J (v + M⁻¹ Jᵀ λ) = −b`. Written as one symmetric
//! system over velocity changes `Δv` and `y = −λ`,
//!
//! ```text
//! ⎡ M  Jᵀ ⎤ ⎡Δv⎤   ⎡     0     ⎤
//! ⎣ J  0  ⎦ ⎣ y⎦ = ⎣ −(J v + b) ⎦
//! ```
//!
//! its sparsity is the graph whose nodes are bodies (6×6 blocks `M`) and
//! joints (1×1 or 3×3 zero blocks), with `J` blocks on the edges. When the
//! joints form a tree that graph is a tree, and block elimination from the
//! leaves to the root creates no fill-in: factoring and solving are `O(n)`.
//!
//! A joint node eliminated before any body would have a zero pivot, so every
//! joint must have a body below it in the elimination order. Joints to the
//! world (or to fixed bodies) are made the roots of their trees: the ground
//! they hang from is the root's parent, and since it does not move its
//! unknowns are simply zero. (Giving the ground a huge finite mass instead
//! was tried first: it puts `10⁹`-sized entries beside 10⁻³-sized inertias in
//! one pivot block and the solve loses all accuracy.) The world and all fixed
//! bodies count as one ground, so a second path to it closes a loop.
//!
//! Islands whose joints close a loop stay with the iterative solver, as do
//! islands with springs (a soft joint has nothing to solve exactly). Position drift is
//! corrected with the same bias as the iterative joints; the relax pass
//! projects the velocities onto `J v = 0` with the same factorisation.

// The block kernels index rows and columns of small dense matrices; index
// loops say that most plainly.
#![allow(clippy::needless_range_loop)]

use super::joint::{JointConstraint, Row};
use super::state::{SolverMass, SolverState};
use super::StepContext;
use crate::math::recip_or_zero;
use crate::{Quat, Vec3};

/// Most Newton steps of one position projection. Most substeps need one;
/// a fast whip or a large mass ratio needs more (see
/// [`JointForest::post_stabilize`]).
const NEWTON_STEPS: usize = 40;
/// Joint error, relative to the joint's size, below which the position
/// projection stops.
const NEWTON_TOLERANCE: f32 = 1e-6;

/// A small dense block, row-major, at most 6×6.
type Block = [f64; 36];

#[derive(Copy, Clone, Debug)]
enum NodeKind {
    /// A dynamic body (dense solver index).
    Body(u32),
    /// A joint (index into the joint constraints).
    Joint(u32),
}

#[derive(Clone, Debug)]
struct Node {
    kind: NodeKind,
    dim: usize,
    /// Position of the parent in `order`, or `usize::MAX` for a root.
    parent: usize,
    /// Cholesky factor (lower, row-major) of `sign · D`, `D` the
    /// Schur-complemented diagonal block: positive definite for bodies,
    /// negative definite for joints.
    chol: Block,
    /// +1 for bodies, −1 for joints.
    sign: f64,
    /// `H(node, parent)`, dim × parent dim.
    h_up: Block,
    /// `L = D⁻¹ H(node, parent)`.
    l: Block,
    /// Right-hand side, then the solution.
    x: [f64; 6],
}

/// The forest of tree joints, in elimination order.
#[derive(Default, Clone)]
pub(crate) struct JointForest {
    /// Nodes in post-order: every child before its parent.
    order: Vec<Node>,
    /// Per joint constraint: whether the forest solves it.
    pub(crate) in_forest: Vec<bool>,
    // Scratch for building the order and factoring.
    adjacency: Vec<Vec<usize>>,
    diag: Vec<Block>,
    /// The joint error the last position projection left: absolute (m)
    /// and relative to the joint's size.
    pub(crate) error: (f32, f32),
    /// Per tree: kinetic energy before the relax projection.
    energy: Vec<f64>,
    parent_of: Vec<usize>,
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let up = parent[parent[i as usize] as usize];
        parent[i as usize] = up;
        i = up;
    }
    i
}

impl JointForest {
    /// Chooses the tree joints and the elimination order. `dynamic[i]` says
    /// whether solver body `i` is dynamic.
    pub(crate) fn build(&mut self, joints: &[JointConstraint], dynamic: &[bool]) {
        self.order.clear();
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
        // Graph nodes: bodies 0..nb, then one per forest joint. Edges join a
        // joint to its dynamic bodies only.
        let nb = dynamic.len();
        self.adjacency.iter_mut().for_each(Vec::clear);
        let mut kinds: Vec<NodeKind> = (0..nb as u32).map(NodeKind::Body).collect();
        let mut roots = Vec::new();
        for (k, j) in joints.iter().enumerate() {
            if !self.in_forest[k] {
                continue;
            }
            let jn = kinds.len();
            kinds.push(NodeKind::Joint(k as u32));
            if self.adjacency.len() <= jn {
                self.adjacency.resize_with(jn + 1, Vec::new);
            }
            let grounded = !dynamic[j.a as usize] || !dynamic[j.b as usize];
            if grounded {
                roots.push(jn);
            }
            for end in [j.a as usize, j.b as usize] {
                if dynamic[end] {
                    self.adjacency[jn].push(end);
                    self.adjacency[end].push(jn);
                }
            }
        }
        let total = kinds.len();
        // Grounded joints root their trees; free-floating trees are rooted
        // at their first body.
        roots.extend((0..nb).filter(|&b| !self.adjacency[b].is_empty()));
        self.parent_of.clear();
        self.parent_of.resize(total, usize::MAX);
        let mut position = vec![usize::MAX; total];
        let mut visited = vec![false; total];
        let mut stack: Vec<(usize, usize)> = Vec::new();
        for root in roots {
            if visited[root] {
                continue;
            }
            visited[root] = true;
            stack.push((root, 0));
            while let Some(top) = stack.last_mut() {
                let (u, next) = *top;
                if let Some(&v) = self.adjacency[u].get(next) {
                    top.1 += 1;
                    if !visited[v] {
                        visited[v] = true;
                        self.parent_of[v] = u;
                        stack.push((v, 0));
                    }
                    continue;
                }
                stack.pop();
                // Post-order: a node is placed after all its children.
                position[u] = self.order.len();
                let dim = match kinds[u] {
                    NodeKind::Body(_) => 6,
                    NodeKind::Joint(k) => match joints[k as usize].row {
                        Row::Distance { .. } => 1,
                        Row::Ball { .. } => 3,
                    },
                };
                self.order.push(Node {
                    kind: kinds[u],
                    dim,
                    parent: self.parent_of[u],
                    chol: [0.0; 36],
                    sign: if matches!(kinds[u], NodeKind::Body(_)) { 1.0 } else { -1.0 },
                    h_up: [0.0; 36],
                    l: [0.0; 36],
                    x: [0.0; 6],
                });
            }
        }
        // Parents as positions in `order` (parents come later).
        for node in &mut self.order {
            if node.parent != usize::MAX {
                node.parent = position[node.parent];
            }
        }
    }

    /// Whether any joint is solved here.
    pub(crate) fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    /// Builds and factors the system for the current poses.
    pub(crate) fn factor(&mut self, joints: &[JointConstraint], bodies: &[SolverState], masses: &[SolverMass]) {
        // Diagonal blocks, accumulated into as children are eliminated.
        let diag = &mut self.diag;
        diag.clear();
        for n in &self.order {
            let mut d = [0.0; 36];
            if let NodeKind::Body(i) = n.kind {
                let b = &masses[i as usize];
                let m = f64::from(recip_or_zero(b.inv_mass));
                let inertia = b.inv_i.inverse();
                for k in 0..3 {
                    d[k * 6 + k] = m;
                    for c in 0..3 {
                        d[(3 + k) * 6 + 3 + c] = f64::from(inertia.col(c)[k]);
                    }
                }
            }
            diag.push(d);
        }
        for idx in 0..self.order.len() {
            let parent = self.order[idx].parent;
            let pd = if parent != usize::MAX {
                let h = coupling(&self.order[idx], &self.order[parent], joints, bodies);
                self.order[idx].h_up = h;
                self.order[parent].dim
            } else {
                0
            };
            // `parent` comes after `idx` in the order.
            let (head, tail) = diag.split_at_mut(idx + 1);
            let parent_diag = if pd > 0 { Some(&mut tail[parent - idx - 1]) } else { None };
            let n = &mut self.order[idx];
            dims!(n.dim, pd, eliminate(n, &head[idx], parent_diag));
        }
    }

    /// One Newton step `J Δx = −C(x)` along `M⁻¹ Jᵀ` of the current
    /// factorisation, unless every joint is already within `tolerance` of
    /// its size. Returns whether it moved anything.
    fn correct(&mut self, joints: &[JointConstraint], bodies: &mut [SolverState], elapsed: f32, tolerance: f32) -> bool {
        let mut worst = 0.0f32;
        let mut worst_abs = 0.0f32;
        for n in &mut self.order {
            n.x = [0.0; 6];
            if let NodeKind::Joint(k) = n.kind {
                let j = &joints[k as usize];
                let c = j.position_error(&bodies[j.a as usize], &bodies[j.b as usize], elapsed);
                let gap = Vec3::from(c).length();
                worst = worst.max(gap / j.size());
                worst_abs = worst_abs.max(gap);
                for r in 0..n.dim {
                    n.x[r] = -f64::from(c[r]);
                }
            }
        }
        self.error = (worst_abs, worst);
        if worst <= tolerance {
            return false;
        }
        self.back_substitute();
        for n in &self.order {
            if let NodeKind::Body(i) = n.kind {
                let b = &mut bodies[i as usize];
                let dx = Vec3::new(n.x[0] as f32, n.x[1] as f32, n.x[2] as f32);
                let turn = Vec3::new(n.x[3] as f32, n.x[4] as f32, n.x[5] as f32);
                b.dp += dx;
                b.dq = (Quat::from_scaled_axis(turn) * b.dq).normalize();
            }
        }
        true
    }

    /// Post-stabilisation (Cline and Pai, 2003): Newton steps onto the
    /// position manifold, each along the factorisation at the current
    /// poses, velocities untouched, so it adds no energy. It stops once
    /// every joint is within [`NEWTON_TOLERANCE`] of its size, after at most
    /// [`NEWTON_STEPS`] steps, and leaves the factorisation made at the final
    /// poses for the velocity solves that follow.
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
    pub(crate) fn post_stabilize(&mut self, joints: &[JointConstraint], bodies: &mut [SolverState], masses: &[SolverMass], elapsed: f32) {
        self.factor(joints, bodies, masses);
        for _ in 0..NEWTON_STEPS {
            if !self.correct(joints, bodies, elapsed, NEWTON_TOLERANCE) {
                return;
            }
            self.factor(joints, bodies, masses);
        }
    }

    /// Solves for the impulses that make every forest joint's velocity row
    /// hold (`J v = −b`, `b` the position bias when `use_bias`, minus any
    /// drive), and applies them.
    pub(crate) fn solve(
        &mut self,
        joints: &mut [JointConstraint],
        bodies: &mut [SolverState],
        masses: &[SolverMass],
        ctx: &StepContext,
        elapsed: f32,
        use_bias: bool,
        touching: &[bool],
    ) {
        // The relax pass restores the kinetic energy its projection takes
        // from each tree that touches nothing (see `restore_energy`).
        let restore = !use_bias;
        if restore {
            self.tree_energy(bodies, masses);
        }
        // Right-hand side: 0 for bodies and grounds, −(J v + b) for joints.
        for n in &mut self.order {
            n.x = [0.0; 6];
            if let NodeKind::Joint(k) = n.kind {
                let j = &joints[k as usize];
                let (a, b) = (&bodies[j.a as usize], &bodies[j.b as usize]);
                let rows = j.velocity_error(a, b, ctx, elapsed, use_bias);
                for r in 0..n.dim {
                    n.x[r] = -f64::from(rows[r]);
                }
            }
        }
        self.back_substitute();
        for n in &self.order {
            match n.kind {
                NodeKind::Body(i) => {
                    let b = &mut bodies[i as usize];
                    b.v += Vec3::new(n.x[0] as f32, n.x[1] as f32, n.x[2] as f32);
                    b.w += Vec3::new(n.x[3] as f32, n.x[4] as f32, n.x[5] as f32);
                }
                NodeKind::Joint(k) => {
                    let lambda = Vec3::new(-n.x[0] as f32, -n.x[1] as f32, -n.x[2] as f32);
                    joints[k as usize].add_impulse(lambda);
                }
            }
        }
        if restore {
            self.restore_energy(bodies, masses, touching);
        }
    }

    /// Each tree's kinetic energy `½ vᵀ M v` into `self.energy`. A tree is a
    /// run of the post-order ending at a root.
    fn tree_energy(&mut self, bodies: &[SolverState], masses: &[SolverMass]) {
        self.energy.clear();
        let mut e = 0.0;
        for n in &self.order {
            if let NodeKind::Body(i) = n.kind {
                e += kinetic_energy(&bodies[i as usize], &masses[i as usize]);
            }
            if n.parent == usize::MAX {
                self.energy.push(e);
                e = 0.0;
            }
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
    fn restore_energy(&mut self, bodies: &mut [SolverState], masses: &[SolverMass], touching: &[bool]) {
        let mut tree = 0;
        let mut start = 0;
        for end in 0..self.order.len() {
            if self.order[end].parent != usize::MAX {
                continue;
            }
            let nodes = &self.order[start..=end];
            let before = self.energy.get(tree).copied().unwrap_or(0.0);
            let mut after = 0.0;
            let mut touches = false;
            for n in nodes {
                if let NodeKind::Body(i) = n.kind {
                    after += kinetic_energy(&bodies[i as usize], &masses[i as usize]);
                    touches |= touching.get(i as usize).copied().unwrap_or(true);
                }
            }
            if !touches && after > 0.0 && after < before && before < 1.01 * after {
                let scale = (before / after).sqrt() as f32;
                for n in nodes {
                    if let NodeKind::Body(i) = n.kind {
                        let b = &mut bodies[i as usize];
                        b.v *= scale;
                        b.w *= scale;
                    }
                }
            }
            tree += 1;
            start = end + 1;
        }
    }

    /// Solves `H x = rhs` in place, the right-hand side given in each node's
    /// `x`, with the factorisation from [`JointForest::factor`].
    fn back_substitute(&mut self) {
        // Forward: y_parent −= H(c, p)ᵀ D_c⁻¹ y_c, keeping z_c = D_c⁻¹ y_c.
        for idx in 0..self.order.len() {
            let parent = self.order[idx].parent;
            let pd = if parent != usize::MAX { self.order[parent].dim } else { 0 };
            let n = &mut self.order[idx];
            let up = dims!(n.dim, pd, forward(n));
            if pd > 0 {
                let p = &mut self.order[parent];
                for r in 0..pd {
                    p.x[r] -= up[r];
                }
            }
        }
        // Backward: x_c = z_c − L_c x_parent, root first.
        for idx in (0..self.order.len()).rev() {
            let parent = self.order[idx].parent;
            if parent != usize::MAX {
                let px = self.order[parent].x;
                let pd = self.order[parent].dim;
                let n = &mut self.order[idx];
                dims!(n.dim, pd, backward(n, &px));
            }
        }
    }
}

/// `H(node, parent)`: the Jacobian block between a joint and one of its
/// bodies, oriented as (node dim × parent dim).
fn coupling(node: &Node, parent: &Node, joints: &[JointConstraint], bodies: &[SolverState]) -> Block {
    let (joint, body, joint_is_node) = match (node.kind, parent.kind) {
        (NodeKind::Joint(k), NodeKind::Body(i)) => (k, i, true),
        (NodeKind::Body(i), NodeKind::Joint(k)) => (k, i, false),
        _ => unreachable!("the graph is bipartite: joints link bodies"),
    };
    let j = &joints[joint as usize];
    let (ja, jb) = j.jacobian(&bodies[j.a as usize], &bodies[j.b as usize]);
    let block = if body == j.a { ja } else { jb };
    if joint_is_node {
        block
    } else {
        transpose(&block, parent.dim, 6)
    }
}

fn transpose(a: &Block, r: usize, c: usize) -> Block {
    let mut out = [0.0; 36];
    for i in 0..r {
        for j in 0..c {
            out[j * r + i] = a[i * c + j];
        }
    }
    out
}

/// `½ (m v² + ωᵀ I ω)` of one body.
fn kinetic_energy(b: &SolverState, m: &SolverMass) -> f64 {
    let lin = f64::from(recip_or_zero(m.inv_mass)) * f64::from(b.v.length_squared());
    let ang = f64::from(b.w.dot(m.inv_i.inverse() * b.w));
    0.5 * (lin + ang)
}

/// Calls a kernel with the node's and the parent's block sizes as
/// constants (0 for a root's missing parent), so each size pair gets its own
/// unrolled code: bodies are 6, ball joints 3, distance joints 1.
macro_rules! dims {
    ($n:expr, $p:expr, $f:ident($($arg:expr),*)) => {
        match ($n, $p) {
            (6, 1) => $f::<6, 1>($($arg),*),
            (6, 3) => $f::<6, 3>($($arg),*),
            (1, 6) => $f::<1, 6>($($arg),*),
            (3, 6) => $f::<3, 6>($($arg),*),
            (6, 0) => $f::<6, 0>($($arg),*),
            (3, 0) => $f::<3, 0>($($arg),*),
            (1, 0) => $f::<1, 0>($($arg),*),
            _ => unreachable!("node sizes are 1, 3 or 6 and alternate body/joint"),
        }
    };
}
use dims;

/// Eliminates one node: factors its diagonal block (times its sign, so the
/// factor is of a positive definite block), forms `L = D⁻¹ H(node, parent)`
/// and subtracts `H(node, parent)ᵀ L` from the parent's diagonal block.
fn eliminate<const N: usize, const P: usize>(n: &mut Node, diag: &Block, parent_diag: Option<&mut Block>) {
    let mut a = [0.0; 36];
    for k in 0..N * N {
        a[k] = n.sign * diag[k];
    }
    n.chol = cholesky::<N>(&a);
    let Some(pdiag) = parent_diag else { return };
    for c in 0..P {
        let mut col = [0.0; 6];
        for r in 0..N {
            col[r] = n.h_up[r * P + c];
        }
        chol_solve::<N>(&n.chol, &mut col);
        for r in 0..N {
            n.l[r * P + c] = n.sign * col[r];
        }
    }
    for i in 0..P {
        for j in 0..P {
            let mut v = 0.0;
            for r in 0..N {
                v += n.h_up[r * P + i] * n.l[r * P + j];
            }
            pdiag[i * P + j] -= v;
        }
    }
}

/// Forward substitution at one node: `z = D⁻¹ y` stored in `x`; returns the
/// parent's share `H(node, parent)ᵀ z`.
fn forward<const N: usize, const P: usize>(n: &mut Node) -> [f64; 6] {
    chol_solve::<N>(&n.chol, &mut n.x);
    for r in 0..N {
        n.x[r] *= n.sign;
    }
    let mut up = [0.0; 6];
    for c in 0..P {
        for r in 0..N {
            up[c] += n.h_up[r * P + c] * n.x[r];
        }
    }
    up
}

/// Back substitution at one node: `x −= L x_parent`.
fn backward<const N: usize, const P: usize>(n: &mut Node, px: &[f64; 6]) {
    for r in 0..N {
        let mut v = 0.0;
        for c in 0..P {
            v += n.l[r * P + c] * px[c];
        }
        n.x[r] -= v;
    }
}

/// Cholesky factor `L` (lower triangular, row-major, with `1/L_jj` stored on
/// the diagonal) with `A = L Lᵀ` of a
/// symmetric positive definite `N×N` block. A pivot that is not positive
/// (a degenerate joint, e.g. a distance joint whose anchors met) is replaced
/// by a tiny positive one relative to the block's scale, so the solve stays
/// finite and that row simply gets no impulse to speak of.
fn cholesky<const N: usize>(a: &Block) -> Block {
    let mut scale = 1e-300f64;
    for i in 0..N {
        scale = scale.max(a[i * N + i].abs());
    }
    let floor = 1e-12 * scale;
    let mut l = [0.0f64; 36];
    for j in 0..N {
        let mut d = a[j * N + j];
        for k in 0..j {
            d -= l[j * N + k] * l[j * N + k];
        }
        let d = if d > floor { d.sqrt() } else { floor.sqrt() };
        let inv = 1.0 / d;
        // The diagonal holds 1/L_jj: the solves then multiply, not divide.
        l[j * N + j] = inv;
        for i in j + 1..N {
            let mut v = a[i * N + j];
            for k in 0..j {
                v -= l[i * N + k] * l[j * N + k];
            }
            l[i * N + j] = v * inv;
        }
    }
    l
}

/// Solves `L Lᵀ x = b` in place (the first `N` entries of `b`), `l` as
/// [`cholesky`] returns it (reciprocals on the diagonal).
fn chol_solve<const N: usize>(l: &Block, b: &mut [f64; 6]) {
    for i in 0..N {
        let mut v = b[i];
        for k in 0..i {
            v -= l[i * N + k] * b[k];
        }
        b[i] = v * l[i * N + i];
    }
    for i in (0..N).rev() {
        let mut v = b[i];
        for k in i + 1..N {
            v -= l[k * N + i] * b[k];
        }
        b[i] = v * l[i * N + i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_known_system() {
        let mut a = [0.0; 36];
        a[..9].copy_from_slice(&[4.0, 1.0, 0.5, 1.0, 3.0, 1.0, 0.5, 1.0, 2.0]);
        let l = cholesky::<3>(&a);
        let x = [1.0, -2.0, 0.5];
        let mut b = [0.0; 6];
        for i in 0..3 {
            b[i] = (0..3).map(|j| a[i * 3 + j] * x[j]).sum();
        }
        chol_solve::<3>(&l, &mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-12, "{b:?}");
        }
    }
}
