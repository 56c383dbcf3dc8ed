//! Scalar and lane-wide arithmetic behind one trait, so each constraint
//! formula is written once and runs on one constraint (`f32`) or on four at
//! a time (`f32x4`, through the safe `wide` crate).
//!
//! [`Real`] is the number type and [`V3`] a vector of them: `V3<f32>` is one
//! vector, `V3<f32x4>` four vectors in structure-of-arrays form (all x, then
//! all y, then all z). The lane type also says how to gather body velocities
//! into lanes and scatter them back ([`Real::gather`], [`Real::scatter`]).

use super::state::SolverState;
use crate::{Mat3, Vec3};
use std::ops::{Add, AddAssign, Div, Mul, Neg, Sub, SubAssign};
use wide::f32x4;

/// Index of a body in the solver's state array. A body that is read but
/// never written has [`READ_ONLY`] set: a kinematic body, or a fixed one,
/// which names the one static state at the end of the array (always at
/// rest), so reading never branches.
pub(crate) type BodyIndex = u32;
/// Set on the index of a body that is never pushed.
pub(crate) const READ_ONLY: BodyIndex = 1 << 31;

/// A number, or a lane of numbers, the constraint rows compute with.
pub(crate) trait Real:
    Copy
    + Default
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
{
    /// How many constraints one value carries.
    const LANES: usize;
    /// One body index per lane.
    type Index: Copy + Default + std::fmt::Debug;

    /// Every lane equal to `x`.
    fn splat(x: f32) -> Self;
    /// Lane `i` set to `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> f32) -> Self;
    /// The value of lane `i`.
    fn lane(self, i: usize) -> f32;
    /// Lane-wise maximum.
    fn max(self, o: Self) -> Self;
    /// Lane-wise minimum.
    fn min(self, o: Self) -> Self;
    /// Lane-wise square root.
    fn sqrt(self) -> Self;
    /// Lane-wise absolute value.
    fn abs(self) -> Self;
    /// The largest lane.
    fn reduce_max(self) -> f32;
    /// Lane-wise `if self > o { a } else { b }`.
    fn gt_select(self, o: Self, a: Self, b: Self) -> Self;

    /// An index per lane from `f(i)`.
    fn index_from_fn(f: impl FnMut(usize) -> BodyIndex) -> Self::Index;
    /// The indices as four lanes (a scalar's lanes 1 to 3 repeat lane 0).
    fn index_lanes(index: Self::Index) -> [BodyIndex; 4];
    /// The velocities of the bodies `index` names.
    fn gather(states: &[SolverState], index: Self::Index) -> Velocity<Self>;
    /// Writes velocities back, skipping fixed and read-only bodies.
    fn scatter(states: &mut [SolverState], index: Self::Index, vel: &Velocity<Self>);
}

#[inline(always)]
fn read(states: &[SolverState], index: BodyIndex) -> (Vec3, Vec3) {
    let s = &states[(index & !READ_ONLY) as usize];
    (s.v, s.w)
}

#[inline(always)]
fn writable(index: BodyIndex) -> bool {
    index & READ_ONLY == 0
}

impl Real for f32 {
    const LANES: usize = 1;
    type Index = BodyIndex;

    #[inline]
    fn splat(x: f32) -> Self {
        x
    }
    #[inline]
    fn from_fn(mut f: impl FnMut(usize) -> f32) -> Self {
        f(0)
    }
    #[inline]
    fn lane(self, _: usize) -> f32 {
        self
    }
    /// One comparison, as the lanes' `maxps` takes it (`o` where either
    /// is NaN), not `f32::max`'s NaN handling: the scalar rows then give
    /// what one lane of four would.
    #[inline]
    fn max(self, o: Self) -> Self {
        if self > o {
            self
        } else {
            o
        }
    }
    /// One comparison, as `minps` takes it (see [`Self::max`]).
    #[inline]
    fn min(self, o: Self) -> Self {
        if self < o {
            self
        } else {
            o
        }
    }
    #[inline]
    fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
    #[inline]
    fn abs(self) -> Self {
        f32::abs(self)
    }
    #[inline]
    fn reduce_max(self) -> f32 {
        self
    }
    #[inline]
    fn gt_select(self, o: Self, a: Self, b: Self) -> Self {
        if self > o {
            a
        } else {
            b
        }
    }
    #[inline]
    fn index_from_fn(mut f: impl FnMut(usize) -> BodyIndex) -> BodyIndex {
        f(0)
    }
    #[inline]
    fn index_lanes(index: BodyIndex) -> [BodyIndex; 4] {
        [index; 4]
    }
    #[inline]
    fn gather(states: &[SolverState], index: BodyIndex) -> Velocity<f32> {
        let (v, w) = read(states, index);
        Velocity { v: V3::from(v), w: V3::from(w) }
    }
    #[inline]
    fn scatter(states: &mut [SolverState], index: BodyIndex, vel: &Velocity<f32>) {
        if writable(index) {
            let s = &mut states[index as usize];
            s.v = vel.v.into();
            s.w = vel.w.into();
        }
    }
}

impl Real for f32x4 {
    const LANES: usize = 4;
    type Index = [BodyIndex; 4];

    #[inline]
    fn splat(x: f32) -> Self {
        f32x4::splat(x)
    }
    #[inline]
    fn from_fn(mut f: impl FnMut(usize) -> f32) -> Self {
        f32x4::new([f(0), f(1), f(2), f(3)])
    }
    #[inline]
    fn lane(self, i: usize) -> f32 {
        self.as_array()[i]
    }
    // `fast_max` and `fast_min` are one instruction each; `max` and `min`
    // also test for NaN, which the solver never holds (bad input is
    // refused), and agree with them for every other input.
    #[inline]
    fn max(self, o: Self) -> Self {
        f32x4::fast_max(self, o)
    }
    #[inline]
    fn min(self, o: Self) -> Self {
        f32x4::fast_min(self, o)
    }
    #[inline]
    fn sqrt(self) -> Self {
        f32x4::sqrt(self)
    }
    #[inline]
    fn abs(self) -> Self {
        f32x4::abs(self)
    }
    #[inline]
    fn reduce_max(self) -> f32 {
        let a = self.to_array();
        a[0].max(a[1]).max(a[2].max(a[3]))
    }
    #[inline]
    fn gt_select(self, o: Self, a: Self, b: Self) -> Self {
        self.simd_gt(o).select(a, b)
    }
    #[inline]
    fn index_from_fn(f: impl FnMut(usize) -> BodyIndex) -> [BodyIndex; 4] {
        std::array::from_fn(f)
    }
    #[inline]
    fn index_lanes(index: [BodyIndex; 4]) -> [BodyIndex; 4] {
        index
    }
    #[inline]
    fn gather(states: &[SolverState], index: [BodyIndex; 4]) -> Velocity<f32x4> {
        // Two runs of four floats per body (v and w lie side by side),
        // transposed into lanes: four loads and a shuffle each, where
        // filling the six lanes float by float took 22% of a contact pass.
        let body = |k: usize| &states[(index[k] & !READ_ONLY) as usize];
        let low = |s: &SolverState| f32x4::new([s.v.x, s.v.y, s.v.z, s.w.x]);
        let high = |s: &SolverState| f32x4::new([s.w.y, s.w.z, s.dp.x, s.dp.y]);
        let (b0, b1, b2, b3) = (body(0), body(1), body(2), body(3));
        let [vx, vy, vz, wx] = f32x4::transpose([low(b0), low(b1), low(b2), low(b3)]);
        let [wy, wz, _, _] = f32x4::transpose([high(b0), high(b1), high(b2), high(b3)]);
        Velocity { v: V3 { x: vx, y: vy, z: vz }, w: V3 { x: wx, y: wy, z: wz } }
    }
    #[inline]
    fn scatter(states: &mut [SolverState], index: [BodyIndex; 4], vel: &Velocity<f32x4>) {
        let (vx, vy, vz) = (vel.v.x.as_array(), vel.v.y.as_array(), vel.v.z.as_array());
        let (wx, wy, wz) = (vel.w.x.as_array(), vel.w.y.as_array(), vel.w.z.as_array());
        for (k, &i) in index.iter().enumerate() {
            if writable(i) {
                let s = &mut states[i as usize];
                s.v = Vec3::new(vx[k], vy[k], vz[k]);
                s.w = Vec3::new(wx[k], wy[k], wz[k]);
            }
        }
    }
}

/// A 3-vector of [`Real`]s.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub(crate) struct V3<S> {
    pub(crate) x: S,
    pub(crate) y: S,
    pub(crate) z: S,
}

impl<S: Real> V3<S> {
    /// Lane `i` of each component from `f(i)`.
    #[inline]
    pub(crate) fn from_fn(mut f: impl FnMut(usize) -> Vec3) -> Self {
        let mut lanes = [Vec3::ZERO; 4];
        for (i, l) in lanes.iter_mut().enumerate().take(S::LANES) {
            *l = f(i);
        }
        V3 { x: S::from_fn(|i| lanes[i].x), y: S::from_fn(|i| lanes[i].y), z: S::from_fn(|i| lanes[i].z) }
    }

    /// Lane `i` as a glam vector.
    #[inline]
    pub(crate) fn lane(&self, i: usize) -> Vec3 {
        Vec3::new(self.x.lane(i), self.y.lane(i), self.z.lane(i))
    }

    #[inline]
    pub(crate) fn dot(self, o: Self) -> S {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    #[inline]
    pub(crate) fn cross(self, o: Self) -> Self {
        V3 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }

    #[inline]
    pub(crate) fn scale(self, s: S) -> Self {
        V3 { x: self.x * s, y: self.y * s, z: self.z * s }
    }
}

impl<S: Real> Add for V3<S> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        V3 { x: self.x + o.x, y: self.y + o.y, z: self.z + o.z }
    }
}

impl<S: Real> Sub for V3<S> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        V3 { x: self.x - o.x, y: self.y - o.y, z: self.z - o.z }
    }
}

impl<S: Real> AddAssign for V3<S> {
    #[inline]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<S: Real> SubAssign for V3<S> {
    #[inline]
    fn sub_assign(&mut self, o: Self) {
        *self = *self - o;
    }
}

impl From<Vec3> for V3<f32> {
    #[inline]
    fn from(v: Vec3) -> Self {
        V3 { x: v.x, y: v.y, z: v.z }
    }
}

impl From<V3<f32>> for Vec3 {
    #[inline]
    fn from(v: V3<f32>) -> Self {
        Vec3::new(v.x, v.y, v.z)
    }
}

/// Linear and angular velocity of one body per lane.
#[derive(Copy, Clone, Debug, Default)]
pub(crate) struct Velocity<S> {
    pub(crate) v: V3<S>,
    pub(crate) w: V3<S>,
}

/// A 3×3 matrix of [`Real`]s, by columns.
#[derive(Copy, Clone, Debug, Default)]
pub(crate) struct M3<S> {
    cols: [V3<S>; 3],
}

impl<S: Real> M3<S> {
    /// Lane `i` from `f(i)`.
    #[inline]
    pub(crate) fn from_fn(mut f: impl FnMut(usize) -> Mat3) -> Self {
        let mut lanes = [Mat3::ZERO; 4];
        for (i, l) in lanes.iter_mut().enumerate().take(S::LANES) {
            *l = f(i);
        }
        M3 { cols: std::array::from_fn(|c| V3::from_fn(|i| lanes[i].col(c))) }
    }

    /// `M v`.
    #[inline]
    pub(crate) fn mul(&self, v: V3<S>) -> V3<S> {
        self.cols[0].scale(v.x) + self.cols[1].scale(v.y) + self.cols[2].scale(v.z)
    }
}

impl From<Mat3> for M3<f32> {
    #[inline]
    fn from(m: Mat3) -> Self {
        M3 { cols: [m.x_axis.into(), m.y_axis.into(), m.z_axis.into()] }
    }
}
