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

use super::joint::{JointConstraint, Row};
use super::{SolverBody, StepContext};
use crate::math::recip_or_zero;
use crate::{Quat, Vec3};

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
    /// `D⁻¹`, the inverse of the Schur-complemented diagonal block.
    d_inv: Block,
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
    // Scratch for building the order.
    adjacency: Vec<Vec<usize>>,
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
                    d_inv: [0.0; 36],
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
    pub(crate) fn factor(&mut self, joints: &[JointConstraint], bodies: &[SolverBody]) {
        // Diagonal blocks, accumulated into as children are eliminated.
        let mut diag: Vec<Block> = Vec::with_capacity(self.order.len());
        for n in &self.order {
            let mut d = [0.0; 36];
            match n.kind {
                NodeKind::Body(i) => {
                    let b = &bodies[i as usize];
                    let m = f64::from(recip_or_zero(b.inv_mass));
                    let inertia = inverse(&to_block(b.inv_i), 3).unwrap_or([0.0; 36]);
                    for k in 0..3 {
                        d[k * 6 + k] = m;
                        for c in 0..3 {
                            d[(3 + k) * 6 + 3 + c] = inertia[k * 3 + c];
                        }
                    }
                }
                NodeKind::Joint(_) => {}
            }
            diag.push(d);
        }
        for idx in 0..self.order.len() {
            let parent = self.order[idx].parent;
            // H(node, parent).
            if parent != usize::MAX {
                let h = coupling(&self.order[idx], &self.order[parent], joints, bodies);
                self.order[idx].h_up = h;
            }
            let n = &mut self.order[idx];
            n.d_inv = inverse(&diag[idx], n.dim).unwrap_or([0.0; 36]);
            if parent != usize::MAX {
                let pd = self.order[parent].dim;
                let n = &mut self.order[idx];
                n.l = mul(&n.d_inv, &n.h_up, n.dim, n.dim, pd);
                // D_parent −= H(node, parent)ᵀ L.
                let update = mul_tn(&n.h_up, &n.l, n.dim, pd, pd);
                for (d, u) in diag[parent].iter_mut().zip(update.iter()).take(pd * pd) {
                    *d -= u;
                }
            }
        }
    }

    /// Post-stabilisation (Cline and Pai, 2003): moves the bodies by the
    /// smallest mass-weighted displacement `Δx` with `J Δx = −C`, one Newton
    /// step onto the joints' position manifold. It uses the current
    /// factorisation (the displacement is small, so `J` barely changes) and
    /// leaves velocities alone, so it adds no energy.
    pub(crate) fn project_positions(&mut self, joints: &[JointConstraint], bodies: &mut [SolverBody], elapsed: f32) {
        for n in &mut self.order {
            n.x = [0.0; 6];
            if let NodeKind::Joint(k) = n.kind {
                let j = &joints[k as usize];
                let c = j.position_error(&bodies[j.a as usize], &bodies[j.b as usize], elapsed);
                for r in 0..n.dim {
                    n.x[r] = -f64::from(c[r]);
                }
            }
        }
        self.back_substitute();
        for n in &self.order {
            if let NodeKind::Body(i) = n.kind {
                let b = &mut bodies[i as usize];
                b.dp += Vec3::new(n.x[0] as f32, n.x[1] as f32, n.x[2] as f32);
                let turn = Vec3::new(n.x[3] as f32, n.x[4] as f32, n.x[5] as f32);
                b.dq = (Quat::from_scaled_axis(turn) * b.dq).normalize();
            }
        }
    }

    /// Solves for the impulses that make every forest joint's velocity row
    /// hold (`J v = −b`, `b` the position bias when `use_bias`, minus any
    /// drive), and applies them.
    pub(crate) fn solve(
        &mut self,
        joints: &mut [JointConstraint],
        bodies: &mut [SolverBody],
        ctx: &StepContext,
        elapsed: f32,
        use_bias: bool,
    ) {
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
    }

    /// Solves `H x = rhs` in place, the right-hand side given in each node's
    /// `x`, with the factorisation from [`JointForest::factor`].
    fn back_substitute(&mut self) {
        // Forward: y_parent −= H(c, p)ᵀ D_c⁻¹ y_c, keeping z_c = D_c⁻¹ y_c.
        for idx in 0..self.order.len() {
            let n = &self.order[idx];
            let z = mul_vec(&n.d_inv, &n.x, n.dim, n.dim);
            let parent = n.parent;
            if parent != usize::MAX {
                let pd = self.order[parent].dim;
                let up = mul_t_vec(&n.h_up, &z, n.dim, pd);
                let p = &mut self.order[parent];
                for r in 0..pd {
                    p.x[r] -= up[r];
                }
            }
            self.order[idx].x = z;
        }
        // Backward: x_c = z_c − L_c x_parent, root first.
        for idx in (0..self.order.len()).rev() {
            let parent = self.order[idx].parent;
            if parent != usize::MAX {
                let px = self.order[parent].x;
                let pd = self.order[parent].dim;
                let n = &mut self.order[idx];
                let lx = mul_vec(&n.l, &px, n.dim, pd);
                for r in 0..n.dim {
                    n.x[r] -= lx[r];
                }
            }
        }
    }
}

/// `H(node, parent)`: the Jacobian block between a joint and one of its
/// bodies, oriented as (node dim × parent dim).
fn coupling(node: &Node, parent: &Node, joints: &[JointConstraint], bodies: &[SolverBody]) -> Block {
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

fn to_block(m: crate::Mat3) -> Block {
    let mut b = [0.0; 36];
    for r in 0..3 {
        for c in 0..3 {
            b[r * 3 + c] = f64::from(m.col(c)[r]);
        }
    }
    b
}

/// `A (r×k) · B (k×c)`.
fn mul(a: &Block, b: &Block, r: usize, k: usize, c: usize) -> Block {
    let mut out = [0.0; 36];
    for i in 0..r {
        for t in 0..k {
            let x = a[i * k + t];
            if x != 0.0 {
                for j in 0..c {
                    out[i * c + j] += x * b[t * c + j];
                }
            }
        }
    }
    out
}

/// `Aᵀ B` for `A (k×r)`, `B (k×c)`.
fn mul_tn(a: &Block, b: &Block, k: usize, r: usize, c: usize) -> Block {
    let mut out = [0.0; 36];
    for t in 0..k {
        for i in 0..r {
            let x = a[t * r + i];
            if x != 0.0 {
                for j in 0..c {
                    out[i * c + j] += x * b[t * c + j];
                }
            }
        }
    }
    out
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

fn mul_vec(a: &Block, x: &[f64; 6], r: usize, c: usize) -> [f64; 6] {
    let mut out = [0.0; 6];
    for i in 0..r {
        out[i] = (0..c).map(|j| a[i * c + j] * x[j]).sum();
    }
    out
}

/// `Aᵀ x` for `A (r×c)`.
fn mul_t_vec(a: &Block, x: &[f64; 6], r: usize, c: usize) -> [f64; 6] {
    let mut out = [0.0; 6];
    for j in 0..c {
        out[j] = (0..r).map(|i| a[i * c + j] * x[i]).sum();
    }
    out
}

/// Inverse of an `n×n` block by Gauss–Jordan elimination with partial
/// pivoting; `None` when singular.
fn inverse(a: &Block, n: usize) -> Option<Block> {
    let mut m = [0.0f64; 72];
    for i in 0..n {
        for j in 0..n {
            m[i * 2 * n + j] = a[i * n + j];
        }
        m[i * 2 * n + n + i] = 1.0;
    }
    let w = 2 * n;
    for col in 0..n {
        let pivot = (col..n).max_by(|&x, &y| m[x * w + col].abs().total_cmp(&m[y * w + col].abs()))?;
        if m[pivot * w + col].abs() < 1e-300 {
            return None;
        }
        if pivot != col {
            for j in 0..w {
                m.swap(pivot * w + j, col * w + j);
            }
        }
        let inv = 1.0 / m[col * w + col];
        for j in 0..w {
            m[col * w + j] *= inv;
        }
        for row in 0..n {
            if row != col {
                let f = m[row * w + col];
                if f != 0.0 {
                    for j in 0..w {
                        m[row * w + j] -= f * m[col * w + j];
                    }
                }
            }
        }
    }
    let mut out = [0.0; 36];
    for i in 0..n {
        for j in 0..n {
            out[i * n + j] = m[i * w + n + j];
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_of_a_known_matrix() {
        let a: Block = {
            let mut b = [0.0; 36];
            b[..9].copy_from_slice(&[4.0, 1.0, 0.0, 1.0, 3.0, 1.0, 0.0, 1.0, 2.0]);
            b
        };
        let inv = inverse(&a, 3).unwrap();
        let id = mul(&a, &inv, 3, 3, 3);
        for i in 0..3 {
            for j in 0..3 {
                assert!((id[i * 3 + j] - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
    }
}
