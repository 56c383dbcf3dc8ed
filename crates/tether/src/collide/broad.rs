//! Broad phase: a uniform grid over the bodies' swept, inflated bounding
//! boxes, with the seed's AABB test on the pairs that share a cell. Planes
//! have no bounded box; they are tested against each body's box directly. The candidate list comes out sorted, so everything downstream
//! runs in the same order every time.

use super::aabb_overlap;
use crate::Vec3;

/// What a body does this step, as far as pairing goes.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub(crate) enum Activity {
    /// Does not move: a fixed body, or a kinematic one at rest.
    Static,
    /// A sleeping dynamic body: does not move until woken.
    Sleeping,
    /// A kinematic body that moves this step.
    Kinematic,
    /// A dynamic body that is awake.
    Awake,
}

/// Whether a pair must be tested this step: something in it may have moved
/// and the test can matter. An awake body is paired with everything; a
/// moving kinematic body with sleeping bodies (its touch wakes them) and,
/// when a sensor is involved, with anything (a trigger sees a kinematic
/// character). Pairs of bodies that do not move keep what they had.
#[inline]
pub(crate) fn pairable(a: Activity, b: Activity, sensor: bool) -> bool {
    use Activity::*;
    match (a, b) {
        (Awake, _) | (_, Awake) => true,
        (Kinematic, Sleeping) | (Sleeping, Kinematic) => true,
        (Kinematic, _) | (_, Kinematic) => sensor,
        _ => false,
    }
}

/// A body as the broad phase sees it: a box (seed form, centre and half
/// extents), or a plane (always static).
#[derive(Copy, Clone, Debug)]
pub(crate) enum Proxy {
    /// Axis-aligned box.
    Box { center: Vec3, half: Vec3, activity: Activity, sensor: bool },
    /// Half-space `normal·x < offset`.
    Plane { normal: Vec3, offset: f32, sensor: bool },
}

/// Reusable buffers, so a step allocates nothing once warmed up.
#[derive(Default, Clone)]
pub(crate) struct BroadPhase {
    /// (cell key, box index) for every cell a regular box overlaps.
    entries: Vec<(u64, u32)>,
    /// Boxes much larger than a cell (walls, the ground as a box), tested
    /// against every box directly.
    large: Vec<u32>,
    planes: Vec<u32>,
    sizes: Vec<f32>,
    is_large: Vec<bool>,
    /// Per box: the cell of its lower corner.
    low_cell: Vec<glam::IVec3>,
}

/// Cells per axis are numbered within ±2²⁰; a box outside that range is
/// treated as large.
const CELL_RANGE: f32 = (1 << 20) as f32;

fn cell_key(x: i32, y: i32, z: i32) -> u64 {
    let pack = |v: i32| u64::from((v + (1 << 20)) as u32 & 0x1F_FFFF);
    (pack(x) << 42) | (pack(y) << 21) | pack(z)
}

impl BroadPhase {
    /// Appends every pair `(i, j)`, `i < j`, whose proxies overlap and are
    /// [`pairable`], to `pairs`, sorted. Returns how many box pairs were
    /// tested.
    ///
    /// Boxes go into a uniform grid whose cell is twice the median box size:
    /// a typical box touches at most 8 cells and meets only its neighbours,
    /// so the cost is O(n log n) for the sort plus the number of close
    /// pairs. (A sweep along one axis, tried first, tested 77 000 pairs per
    /// step for 1000 balls in a pit: everything in the same x slab.) A pair
    /// sharing several cells is reported once, by the cell holding the
    /// lower corner of the two boxes' intersection.
    pub(crate) fn find_pairs(&mut self, proxies: &[Proxy], pairs: &mut Vec<(u32, u32)>) -> usize {
        pairs.clear();
        self.entries.clear();
        self.large.clear();
        self.planes.clear();
        self.sizes.clear();
        self.is_large.clear();
        self.is_large.resize(proxies.len(), false);
        self.low_cell.clear();
        self.low_cell.resize(proxies.len(), glam::IVec3::ZERO);
        for p in proxies {
            if let Proxy::Box { half, .. } = p {
                self.sizes.push(2.0 * half.max_element());
            }
        }
        let cell = if self.sizes.is_empty() {
            1.0
        } else {
            let mid = self.sizes.len() / 2;
            let (_, median, _) = self.sizes.select_nth_unstable_by(mid, f32::total_cmp);
            2.0 * median.max(1e-6)
        };
        let inv = 1.0 / cell;
        for (i, p) in proxies.iter().enumerate() {
            match *p {
                Proxy::Box { center, half, .. } => {
                    let lo = ((center - half) * inv).floor();
                    let hi = ((center + half) * inv).floor();
                    let span = hi - lo;
                    if span.max_element() > 3.0 || lo.min_element() < -CELL_RANGE || hi.max_element() >= CELL_RANGE {
                        self.large.push(i as u32);
                        self.is_large[i] = true;
                        continue;
                    }
                    let (lo, hi) = (lo.as_ivec3(), hi.as_ivec3());
                    self.low_cell[i] = lo;
                    for x in lo.x..=hi.x {
                        for y in lo.y..=hi.y {
                            for z in lo.z..=hi.z {
                                self.entries.push((cell_key(x, y, z), i as u32));
                            }
                        }
                    }
                }
                Proxy::Plane { .. } => self.planes.push(i as u32),
            }
        }
        // By cell only: the order within a cell does not matter, as the pair
        // list is sorted at the end.
        self.entries.sort_unstable_by_key(|e| e.0);
        let mut tested = 0;
        let mut start = 0;
        while start < self.entries.len() {
            let key = self.entries[start].0;
            let end = start + self.entries[start..].partition_point(|e| e.0 == key);
            let run = &self.entries[start..end];
            for (k, &(_, i)) in run.iter().enumerate() {
                let Proxy::Box { center: ca, half: ha, activity: ma, sensor: sa } = proxies[i as usize] else { continue };
                for &(_, j) in &run[k + 1..] {
                    let Proxy::Box { center: cb, half: hb, activity: mb, sensor: sb } = proxies[j as usize] else { continue };
                    if !pairable(ma, mb, sa || sb) {
                        continue;
                    }
                    // Only the cell holding the intersection's lower corner
                    // reports the pair (floor is monotonic, so that cell is
                    // the larger of the two boxes' lower-corner cells).
                    let corner = self.low_cell[i as usize].max(self.low_cell[j as usize]);
                    if cell_key(corner.x, corner.y, corner.z) != key {
                        continue;
                    }
                    tested += 1;
                    if aabb_overlap(ca, ha, cb, hb) {
                        pairs.push((i.min(j), i.max(j)));
                    }
                }
            }
            start = end;
        }
        for &l in &self.large {
            let Proxy::Box { center: ca, half: ha, activity: ma, sensor: sa } = proxies[l as usize] else { continue };
            for (j, p) in proxies.iter().enumerate() {
                let Proxy::Box { center: cb, half: hb, activity: mb, sensor: sb } = *p else { continue };
                let j = j as u32;
                // Large–large pairs once, from the earlier of the two.
                if j == l || !pairable(ma, mb, sa || sb) || (self.is_large[j as usize] && j < l) {
                    continue;
                }
                tested += 1;
                if aabb_overlap(ca, ha, cb, hb) {
                    pairs.push((l.min(j), l.max(j)));
                }
            }
        }
        for &p in &self.planes {
            let Proxy::Plane { normal, offset, sensor: sp } = proxies[p as usize] else { continue };
            for (i, proxy) in proxies.iter().enumerate() {
                if let Proxy::Box { center, half, activity, sensor } = proxy {
                    if !pairable(Activity::Static, *activity, sp || *sensor) {
                        continue;
                    }
                    tested += 1;
                    // Lowest point of the box along the normal, against the plane.
                    if normal.dot(*center) - normal.abs().dot(*half) < offset {
                        let i = i as u32;
                        pairs.push((p.min(i), p.max(i)));
                    }
                }
            }
        }
        pairs.sort_unstable();
        tested
    }
}
