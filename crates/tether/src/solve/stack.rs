//! Exact normal impulses for small contact islands of very unequal masses:
//! a heavy box on a light one, a tower of 1, 10, 100 and 1,000 kg.
//!
//! Gauss–Seidel on contact rows converges at a rate set by the mass ratio:
//! a 1 kg box under a 100 kg one passes on only about 1% of the load per
//! pass. The soft contact of [`Soft`](super::Soft) hides this, but at a
//! price: its spring has the stiffness `m_c ω²` of each row's own constraint
//! mass, which the light body sets, while the heavy one sets the load, so a
//! 100 kg box sank 8 mm into a 1 kg one, and the 1:10:100:1,000 tower sank
//! 8 cm per box and toppled. Stiffening the spring with the load (so it
//! sinks no deeper than the slop) took the 100:1 pair to 4 mm, but the
//! passes then rang: its rest drift grew from 16 mm to 0.5 m.
//!
//! Here every normal row of such an island is solved together, exactly:
//! with `S = J M⁻¹ Jᵀ` over the island's normal rows (the seed's constraint
//! mass, for all of them at once), `λ` the impulses accumulated so far and
//! `b` each row's bias,
//!
//! ```text
//! S Δλ = −(J v + b),    λ + Δλ ≥ 0
//! ```
//!
//! by Cholesky with an active set: a row whose total would pull is held at
//! zero and the others solved again. The rows are rigid (no spring at
//! all), with the soft contact's bias rate as a Baumgarte correction of the
//! overlap beyond the slop: an exact solve does not ring, and a rigid row
//! does not sink under any load. Friction stays with the Gauss–Seidel
//! passes, which skip these normal rows.
//!
//! Only islands of at most [`MAX_ROWS`] points whose dynamic masses differ
//! by [`MASS_RATIO`] or more take this path; everything else keeps the
//! lanes, where the ratio does no harm.

use super::contact::{Block, Blocks};
use super::island::{dense_cholesky, dense_substitute, dot};
use super::lane::{Velocity, READ_ONLY};
use super::state::SolverState;
use super::StepContext;
use crate::math::{find_root as find, union_min};
use crate::Vec3;

/// Islands whose largest dynamic mass is at least this many times their
/// smallest are solved here.
pub(super) const MASS_RATIO: f32 = 10.0;
/// Most contact points of an island solved here (its dense factorisation
/// grows with the cube).
pub(super) const MAX_ROWS: usize = 32;
/// Velocity error (m/s) of every acting row below which a pass leaves an
/// island as it is: 10 µm per second.
const CONVERGED: f32 = 1e-5;
/// Relative compliance on the diagonal of `S` (see [`StackSolver::push`]).
const REGULARISATION: f64 = 1e-3;
/// Most rounds of the active set before whatever still pulls is clamped.
const ACTIVE_SET_ROUNDS: usize = 8;

/// One normal row: where its point is.
#[derive(Copy, Clone, Debug)]
struct StackRow {
    /// Its block in the scalar blocks, and its point there.
    block: u32,
    point: u32,
}

/// An island's rows, `rows[first..first + count]`, and its matrix,
/// `matrix[entry..entry + count²]` (row major).
#[derive(Copy, Clone, Debug)]
struct Island {
    first: u32,
    count: u32,
    entry: u32,
}

/// The exact islands of a step.
#[derive(Default, Clone)]
pub(super) struct StackSolver {
    islands: Vec<Island>,
    rows: Vec<StackRow>,
    /// Per island: `S` over its rows, and whether it is built yet.
    matrix: Vec<f64>,
    built: Vec<bool>,
    /// Per row: whether the last pass held it at zero; per island, whether
    /// `factor` (same offsets as `matrix`) holds the Cholesky factor of its
    /// free rows, and per row which were held then.
    held: Vec<bool>,
    factored: Vec<bool>,
    factored_held: Vec<bool>,
    factor: Vec<f64>,
    /// Scratch of a solve: the free rows and the held ones, their
    /// right-hand side, each row's right-hand side and change of impulse.
    free: Vec<usize>,
    held_rows: Vec<usize>,
    ends: Vec<(Vec3, [End; 2])>,
    /// Scratch of `push`: each block's rows, `start..end` in the island.
    spans: Vec<(usize, usize)>,
    reduced: Vec<f64>,
    rhs: Vec<f64>,
    delta: Vec<f64>,
}

/// A body of a row's block: its solver index, sign in the row, inverse
/// mass, and the row's angular part and its image under `I⁻¹`.
type End = (u32, f32, f32, Vec3, Vec3);

/// The two ends of a row.
fn ends(blk: &Block<f32>, p: &super::row::Row<f32>) -> [End; 2] {
    [(blk.a, -1.0, blk.inv_mass_a, p.ang_a.lane(0), p.k_a.lane(0)), (blk.b, 1.0, blk.inv_mass_b, p.ang_b.lane(0), p.k_b.lane(0))]
}

impl StackSolver {
    pub(super) fn clear(&mut self) {
        self.islands.clear();
        self.rows.clear();
        self.matrix.clear();
        self.held.clear();
        self.factored.clear();
        self.built.clear();
        self.factored_held.clear();
        // `factor` keeps its length: a factorisation copies in every entry
        // it reads before it reads it, so the last step's values do no
        // harm, and zeroing 8 KB per 32-point island each step was a
        // fifteenth of a heavy slab on four cubes' instructions.
    }

    pub(super) fn is_empty(&self) -> bool {
        self.islands.is_empty()
    }

    /// Adds one island made of the scalar blocks `blocks` (indices into
    /// `scalar`, already prepared). Its `S` is built by the first pass that
    /// solves it (see [`Self::build`]).
    pub(super) fn push(&mut self, scalar: &Blocks<f32>, blocks: &[u32]) {
        let first = self.rows.len();
        for &b in blocks {
            let blk = &scalar.blocks[b as usize];
            for point in blk.points() {
                if scalar.points[point].normal.mass > 0.0 {
                    self.rows.push(StackRow { block: b, point: point as u32 });
                }
            }
        }
        let count = self.rows.len() - first;
        let entry = self.matrix.len();
        self.matrix.resize(entry + count * count, 0.0);
        self.islands.push(Island { first: first as u32, count: count as u32, entry: entry as u32 });
        // Rows start free (they were pushing when last seen, or are new).
        self.held.resize(self.rows.len(), false);
        self.factored_held.resize(self.rows.len(), false);
        self.factored.push(false);
        self.built.push(false);
        if self.factor.len() < self.matrix.len() {
            self.factor.resize(self.matrix.len(), 0.0);
        }
    }

    /// Builds island `k`'s `S` from its rows. A step whose every pass finds
    /// an island converged (a stack at rest, warm started) needs none: of a
    /// heavy slab resting on four cubes, four steps in ten.
    fn build(&mut self, scalar: &Blocks<f32>, k: usize) {
        let island = self.islands[k];
        let (first, count, entry) = (island.first as usize, island.count as usize, island.entry as usize);
        self.built[k] = true;
        // Per row: its direction, and per end the body, its sign in the
        // row, its inverse mass, the angular part and its image under I⁻¹.
        self.ends.clear();
        for r in &self.rows[first..first + count] {
            let blk = &scalar.blocks[r.block as usize];
            self.ends.push((blk.normal.lane(0), ends(blk, &scalar.points[r.point as usize].normal)));
        }
        // Rows come block by block, and a block's rows share its bodies
        // and normal: block pairs with no moving body in common (a cube on
        // the ground and the next cube under the slab) couple no rows, and
        // the others through one or two bodies known once per pair.
        self.spans.clear();
        let mut i = 0;
        while i < count {
            let block = self.rows[first + i].block;
            let start = i;
            while i < count && self.rows[first + i].block == block {
                i += 1;
            }
            self.spans.push((start, i));
        }
        for (bi, &(si, ei_end)) in self.spans.iter().enumerate() {
            for &(sj, ej_end) in &self.spans[..=bi] {
                // The (end of i, end of j) pairs on a shared body, in the
                // order the sum below has always taken them.
                let (ends_i, ends_j) = (self.ends[si].1, self.ends[sj].1);
                let mut shared = [(0usize, 0usize); 4];
                let mut count_shared = 0;
                for (eu, &(u, ..)) in ends_i.iter().enumerate() {
                    if u & READ_ONLY != 0 {
                        continue;
                    }
                    for (ew, &(w, ..)) in ends_j.iter().enumerate() {
                        if w == u {
                            shared[count_shared] = (eu, ew);
                            count_shared += 1;
                        }
                    }
                }
                if count_shared == 0 {
                    continue;
                }
                for i in si..ei_end {
                    let (ni, ei) = &self.ends[i];
                    for j in sj..ej_end.min(i + 1) {
                        let (nj, ej) = &self.ends[j];
                        let mut s = 0.0f32;
                        for &(eu, ew) in &shared[..count_shared] {
                            let (_, sign_u, inv_m, ang, _) = &ei[eu];
                            let (_, sign_w, _, _, k) = &ej[ew];
                            s += sign_u * sign_w * (inv_m * ni.dot(*nj) + ang.dot(*k));
                        }
                        self.matrix[entry + i * count + j] = f64::from(s);
                        self.matrix[entry + j * count + i] = f64::from(s);
                    }
                }
            }
        }
        // Four coplanar points between two bodies are four rows with three
        // degrees of freedom: a little compliance on the diagonal spreads
        // the impulse over them instead of leaving it to round-off. It acts
        // on each pass's change only, so the accumulated impulse still
        // balances the load exactly: nothing sinks.
        for i in 0..count {
            self.matrix[entry + i * count + i] *= 1.0 + REGULARISATION;
        }
    }

    /// One pass over the exact islands' normal rows, biased or not (as
    /// [`Blocks::solve`] biases the others); returns the largest velocity
    /// error a pushing row had before it.
    pub(super) fn solve(&mut self, scalar: &mut Blocks<f32>, states: &mut [SolverState], ctx: &StepContext, use_bias: bool) -> f32 {
        let mut residual = 0.0f32;
        for k in 0..self.islands.len() {
            let island = self.islands[k];
            let (first, n) = (island.first as usize, island.count as usize);
            self.rhs.clear();
            // The largest error of a row that must act: one pushing, or one
            // approaching.
            let mut error = 0.0f32;
            // Velocities before any change: each block's bodies read once.
            let (mut last, mut va, mut vb) = (u32::MAX, Velocity::default(), Velocity::default());
            for r in &self.rows[first..first + n] {
                let blk = &scalar.blocks[r.block as usize];
                if r.block != last {
                    (last, va, vb) = (r.block, read(states, blk.a), read(states, blk.b));
                }
                let p = &scalar.points[r.point as usize];
                let s = p.current;
                let bias = if s > 0.0 {
                    // Apart: close the gap within the substep, no further.
                    s * ctx.inv_h
                } else if use_bias {
                    larger(blk.soft.bias_rate * smaller(s + blk.slop, 0.0), -ctx.max_push)
                } else {
                    0.0
                };
                let jv = p.normal.velocity(blk.normal, &va, &vb);
                // Selected, not branched on: rows pushing and rows not are
                // mixed in every island, and the branch was mispredicted.
                // (A row not pushing, `jv + bias ≥ 0`, offers `−(jv + bias)
                // ≤ 0`, which leaves the error as it is.)
                let e = jv + bias;
                let pushing = p.normal_impulse > 0.0;
                residual = larger(residual, if pushing { e.abs() } else { 0.0 });
                error = larger(error, if pushing { e.abs() } else { -e });
                self.rhs.push(-f64::from(jv + bias));
            }
            // Converged already (a stack at rest, its impulses warm
            // started): nothing to change.
            if error <= CONVERGED {
                continue;
            }
            if !self.built[k] {
                self.build(scalar, k);
            }
            self.solve_island(scalar, k);
            // Applied block by block (blocks share bodies: each writes its
            // bodies back before the next reads them).
            let mut i = 0;
            while i < n {
                let b = self.rows[first + i].block;
                let blk = scalar.blocks[b as usize];
                let (mut va, mut vb) = (read(states, blk.a), read(states, blk.b));
                while i < n && self.rows[first + i].block == b {
                    let lambda = self.delta[i] as f32;
                    let p = &mut scalar.points[self.rows[first + i].point as usize];
                    p.normal_impulse = (p.normal_impulse + lambda).max(0.0);
                    p.max_normal_impulse = p.max_normal_impulse.max(p.normal_impulse);
                    p.normal.apply(blk.normal, blk.inv_mass_a, blk.inv_mass_b, &mut va, &mut vb, lambda);
                    i += 1;
                }
                write(states, blk.a, &va);
                write(states, blk.b, &vb);
            }
        }
        residual
    }

    /// `S Δλ = rhs` over one island with `λ + Δλ ≥ 0`, into `delta`: an
    /// active set, starting from the rows the last pass held at zero. A
    /// free row whose total would pull is held; a held row the solution
    /// would leave approaching is freed. The factorisation of the free
    /// rows is kept while they stay the same (resting stacks: the whole
    /// step).
    fn solve_island(&mut self, scalar: &Blocks<f32>, k: usize) {
        let island = self.islands[k];
        let (first, n, entry) = (island.first as usize, island.count as usize, island.entry as usize);
        let impulse = |i: usize| f64::from(scalar.points[self.rows[first + i].point as usize].normal_impulse);
        let scale = self.rhs.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        self.delta.clear();
        self.delta.resize(n, 0.0);
        for round in 0..=ACTIVE_SET_ROUNDS {
            let held = &self.held[first..first + n];
            self.free.clear();
            self.free.extend((0..n).filter(|&i| !held[i]));
            self.held_rows.clear();
            self.held_rows.extend((0..n).filter(|&i| held[i]));
            if !self.factored[k] || self.factored_held[first..first + n] != *held {
                // The free rows' matrix, factored.
                let m = self.free.len();
                let f = &mut self.factor[entry..entry + m * m];
                for (r, &i) in self.free.iter().enumerate() {
                    for (c, &j) in self.free.iter().enumerate() {
                        f[r * m + c] = self.matrix[entry + i * n + j];
                    }
                }
                dense_cholesky(f, m);
                self.factored_held[first..first + n].copy_from_slice(held);
                self.factored[k] = true;
            }
            // The held rows' changes (to a total of zero) moved to the
            // free rows' right-hand side.
            let m = self.free.len();
            self.reduced.clear();
            for &i in &self.free {
                let mut r = self.rhs[i];
                for &j in &self.held_rows {
                    r += self.matrix[entry + i * n + j] * impulse(j);
                }
                self.reduced.push(r);
            }
            dense_substitute(&self.factor[entry..entry + m * m], &mut self.reduced, m);
            for i in 0..n {
                self.delta[i] = if self.held[first + i] { -impulse(i) } else { 0.0 };
            }
            for (&i, &x) in self.free.iter().zip(&self.reduced) {
                self.delta[i] = x;
            }
            if round == ACTIVE_SET_ROUNDS {
                for i in 0..n {
                    self.delta[i] = self.delta[i].max(-impulse(i));
                }
                break;
            }
            let mut changed = false;
            for i in 0..n {
                if self.held[first + i] {
                    // Its velocity error left by the others: approaching
                    // (negative) means it must push after all.
                    let w = dot(&self.matrix[entry + i * n..entry + (i + 1) * n], &self.delta) - self.rhs[i];
                    if w < -1e-6 * scale {
                        self.held[first + i] = false;
                        changed = true;
                    }
                } else if impulse(i) + self.delta[i] < 0.0 {
                    self.held[first + i] = true;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
    }
}

/// The larger of two numbers that are never NaN, by one comparison
/// (`f32::max`'s NaN handling was a fifth of this pass's time).
#[inline(always)]
fn larger(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// The smaller of two numbers that are never NaN (see [`larger`]).
#[inline(always)]
fn smaller(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// A body's velocity (a fixed body's is zero).
fn read(states: &[SolverState], index: u32) -> Velocity<f32> {
    <f32 as super::lane::Real>::gather(states, index)
}

/// Writes a velocity back (not to fixed or kinematic bodies).
fn write(states: &mut [SolverState], index: u32, v: &Velocity<f32>) {
    <f32 as super::lane::Real>::scatter(states, index, v);
}

/// Scratch of [`Selection::select`], kept from step to step.
#[derive(Default, Clone)]
pub(super) struct Selection {
    parent: Vec<u32>,
    light: Vec<f32>,
    heavy: Vec<f32>,
    points: Vec<usize>,
    joints: Vec<bool>,
}

impl Selection {
    /// Which manifolds `(a, b, points)` of a contact set belong to an island
    /// to solve exactly (into `out`, with the island's id into `island_of`):
    /// union-find over the dynamic bodies the manifolds join, then each
    /// island's mass ratio and point count. `mass(i)` is body `i`'s mass if
    /// it is dynamic; islands with a jointed body stay with the passes.
    pub(super) fn select(
        &mut self,
        bodies: usize,
        manifolds: impl Iterator<Item = (u32, u32, u32)> + Clone,
        mass: impl Fn(u32) -> Option<f32>,
        jointed: impl Fn(u32) -> bool,
        out: &mut Vec<bool>,
        island_of: &mut Vec<u32>,
    ) {
        let parent = &mut self.parent;
        parent.clear();
        parent.extend(0..bodies as u32);
        for (a, b, _) in manifolds.clone() {
            if mass(a).is_some() && mass(b).is_some() {
                union_min(parent, a, b);
            }
        }
        let reset = |v: &mut Vec<f32>, x: f32| {
            v.clear();
            v.resize(bodies, x);
        };
        reset(&mut self.light, f32::INFINITY);
        reset(&mut self.heavy, 0.0);
        self.points.clear();
        self.points.resize(bodies, 0);
        self.joints.clear();
        self.joints.resize(bodies, false);
        let root_of = |parent: &mut [u32], a: u32, b: u32| if mass(a).is_some() { find(parent, a) } else { find(parent, b) };
        for (a, b, count) in manifolds.clone() {
            let r = root_of(parent, a, b) as usize;
            self.points[r] += count as usize;
            for i in [a, b] {
                if let Some(m) = mass(i) {
                    self.light[r] = self.light[r].min(m);
                    self.heavy[r] = self.heavy[r].max(m);
                    self.joints[r] |= jointed(i);
                }
            }
        }
        out.clear();
        island_of.clear();
        for (a, b, _) in manifolds {
            let r = root_of(parent, a, b);
            let i = r as usize;
            out.push(self.points[i] <= MAX_ROWS && self.heavy[i] >= MASS_RATIO * self.light[i] && !self.joints[i]);
            island_of.push(r);
        }
    }
}
