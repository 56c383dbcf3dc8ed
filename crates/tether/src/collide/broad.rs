//! Broad phase: a uniform grid over the bodies' swept, inflated bounding
//! boxes, with the seed's AABB test on the pairs in neighbouring cells,
//! searched again only when a box leaves the larger box it was searched
//! with (the pairs found then are kept and tested each step). Planes have
//! no bounded box; they are tested against each body's box directly. The
//! candidate list comes out sorted, so everything downstream runs in the
//! same order every time.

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
    /// The regular boxes, each in the cell of its lower corner, sorted by
    /// cell; and per occupied cell its key and its boxes' range there.
    entries: Vec<Entry>,
    cells: Vec<(u64, u32, u32)>,
    /// Boxes much larger than a cell (walls, the ground as a box, fast
    /// bodies' swept boxes), tested against the grid's boxes in the slab of
    /// cells their x range reaches, and against each other along x.
    large: Vec<Entry>,
    sizes: Vec<f32>,
    /// Scratch of [`sort_pairs`] and of the entries' sort.
    sorted: Vec<(u32, u32)>,
    spare_entries: Vec<Entry>,
    /// The boxes the grid last searched, each inflated by [`INFLATE`] of
    /// its size (planes as they were), and the pairs of them that overlap
    /// and are [`pairable`], sorted: while every box stays inside its
    /// inflated one, with the same activity, no pair outside these can
    /// overlap, and the grid is not searched again (see
    /// [`BroadPhase::find_pairs`]).
    inflated: Vec<Proxy>,
    candidates: Vec<(u32, u32)>,
    /// The boxes that left their inflated ones this step, and per proxy
    /// whether it is one of them.
    left: Vec<u32>,
    moved: Vec<bool>,
}

/// A search is made again only when more than one box in this many has
/// left its inflated box; fewer are tested against every box on their own
/// (see [`BroadPhase::search_again`])...
const FEW_LEFT: usize = 8;
/// ... and at most this many: each is tested against every box, where the
/// search's cost per box is some dozens of pair tests whatever the count.
/// Instructions per run against a search whenever any box left: limited
/// ragdolls (111 boxes) −2.1%, 1,000 balls −1.7%, ragdoll pile −0.8%, mesh
/// bowl −0.5%, the 500-link chain (nearly every box leaves every step)
/// +0.04%; at most 62 instead of 24, the balls −1.3%.
const LEFT_MOST: usize = 24;

/// How much larger than a box, in its largest half extent, the box the grid
/// searches with is (see [`BroadPhase::find_pairs`]).
const INFLATE: f32 = 0.1;

/// `p` grown by [`INFLATE`] of its largest half extent (a plane as it is).
fn inflate(p: &Proxy) -> Proxy {
    match *p {
        Proxy::Box { center, half, activity, sensor } => {
            Proxy::Box { center, half: half + Vec3::splat(INFLATE * half.max_element()), activity, sensor }
        }
        plane => plane,
    }
}

/// Whether box `p` lies inside the inflated box `outer`, with the same
/// activity and sensor flag (planes always do: they are tested each step).
fn inside(p: &Proxy, outer: &Proxy) -> bool {
    match (*p, *outer) {
        (Proxy::Box { center, half, activity, sensor }, Proxy::Box { center: c, half: h, activity: a, sensor: s }) => {
            activity == a && sensor == s && (center - half).cmpge(c - h).all() && (center + half).cmple(c + h).all()
        }
        (Proxy::Plane { .. }, Proxy::Plane { .. }) => true,
        _ => false,
    }
}

/// Up to this many proxies the search tests every pair: the grid's sort,
/// cells and neighbour cursors cost more than the pairs themselves
/// (instructions: a cradle of 5 balls −7.4%, a chain of 10 links with a
/// bob −2.2%, 50 overlapping boxes −2.8%; at 128, a 100-link chain +1.7%).
const FEW: usize = 64;

/// Every pair `(i, j)`, `i < j`, of boxes that overlap and are
/// [`pairable`] into `pairs`, in order; returns how many were tested.
fn search_every_pair(proxies: &[Proxy], pairs: &mut Vec<(u32, u32)>) -> usize {
    let mut tested = 0;
    for (i, a) in proxies.iter().enumerate() {
        let Proxy::Box { center: ca, half: ha, activity: aa, sensor: sa } = *a else { continue };
        for (j, b) in proxies.iter().enumerate().skip(i + 1) {
            let Proxy::Box { center: cb, half: hb, activity: ab, sensor: sb } = *b else { continue };
            if !pairable(aa, ab, sa || sb) {
                continue;
            }
            tested += 1;
            if aabb_overlap(ca, ha, cb, hb) {
                pairs.push((i as u32, j as u32));
            }
        }
    }
    tested
}

/// Cells per axis are numbered within ±2²⁰; a box outside that range is
/// treated as large.
const CELL_RANGE: f32 = (1 << 20) as f32;

fn cell_key(x: i32, y: i32, z: i32) -> u64 {
    let pack = |v: i32| u64::from((v + (1 << 20)) as u32 & 0x1F_FFFF);
    (pack(x) << 42) | (pack(y) << 21) | pack(z)
}

/// Axis `k` (0: x, 1: y, 2: z) of a [`cell_key`], as it was packed (offset
/// to be non-negative).
fn cell_axis(key: u64, k: u32) -> u64 {
    (key >> (42 - 21 * k)) & 0x1F_FFFF
}

/// The 13 neighbours of a cell after it: half of the 26 around it, so that
/// each pair of neighbouring cells is visited once.
const FORWARD: [(i32, i32, i32); 13] = [
    (0, 0, 1),
    (0, 1, -1),
    (0, 1, 0),
    (0, 1, 1),
    (1, -1, -1),
    (1, -1, 0),
    (1, -1, 1),
    (1, 0, -1),
    (1, 0, 0),
    (1, 0, 1),
    (1, 1, -1),
    (1, 1, 0),
    (1, 1, 1),
];

/// A box in the grid: its cell's key (0 for a large box, in no cell), its
/// proxy's index, and what the pair test reads.
#[derive(Copy, Clone, Debug)]
struct Entry {
    key: u64,
    index: u32,
    center: Vec3,
    half: Vec3,
    activity: Activity,
    sensor: bool,
}

impl BroadPhase {
    /// Appends every pair `(i, j)`, `i < j`, whose proxies overlap and are
    /// [`pairable`], to `pairs`, sorted. Returns how many box pairs were
    /// tested.
    ///
    /// Boxes go into a uniform grid, each into the one cell of its lower
    /// corner. The cell is as large as the largest box no more than twice
    /// the median size (larger boxes, walls or the ground as a box, are
    /// tested against the boxes of the cells their x range reaches): two
    /// boxes that overlap then have lower corners at most one cell apart on
    /// each axis, so a cell's boxes meet those of its own cell and of the 13
    /// neighbours after it, each pair once. The cost is O(n log n) for the sort plus the boxes near each
    /// other. (A sweep along one axis, tried first, tested 77,000 pairs per
    /// step for 1000 balls in a pit: everything in the same x slab. Each box
    /// in every cell it touched, with cells of twice the median size, took
    /// 30% of that scene's step: a pair was met in up to eight cells.)
    ///
    /// The grid searches boxes inflated by [`INFLATE`] of their size and
    /// keeps the pairs it finds; each step then tests only those kept pairs
    /// against the current boxes, and searches again only when many boxes
    /// have left their inflated ones (or changed activity; a few are tested
    /// on their own, see [`Self::search_again`]). A pair of the current
    /// boxes that overlaps overlaps inflated, so the kept pairs hold all of
    /// them, and the pairs returned are the same as a search every step:
    /// only cheaper while bodies rest (a settled pile of 200 boxes in a
    /// mesh bowl spent 12% of its step here, searching).
    pub(crate) fn find_pairs(&mut self, proxies: &[Proxy], pairs: &mut Vec<(u32, u32)>) -> usize {
        let mut tested = 0;
        // The boxes that left their inflated ones, counted until there are
        // too many to test on their own.
        self.left.clear();
        let mut many = self.inflated.len() != proxies.len();
        if !many {
            for (i, (p, outer)) in proxies.iter().zip(&self.inflated).enumerate() {
                if !inside(p, outer) {
                    self.left.push(i as u32);
                    if self.left.len() > LEFT_MOST.min(proxies.len() / FEW_LEFT) {
                        many = true;
                        break;
                    }
                }
            }
        }
        if many {
            let mut inflated = std::mem::take(&mut self.inflated);
            inflated.clear();
            inflated.extend(proxies.iter().map(inflate));
            let mut candidates = std::mem::take(&mut self.candidates);
            tested += self.search(&inflated, &mut candidates);
            (self.inflated, self.candidates) = (inflated, candidates);
        } else if !self.left.is_empty() {
            tested += self.search_again(proxies);
        }
        pairs.clear();
        for &(i, j) in &self.candidates {
            let (Proxy::Box { center: ca, half: ha, .. }, Proxy::Box { center: cb, half: hb, .. }) = (proxies[i as usize], proxies[j as usize]) else {
                continue;
            };
            tested += 1;
            if aabb_overlap(ca, ha, cb, hb) {
                pairs.push((i, j));
            }
        }
        // Each plane's pairs come out sorted (its boxes in index order): one
        // plane's are merged into the sorted box pairs in a pass, more are
        // sorted with them.
        let boxes = pairs.len();
        let mut planes = 0;
        for (p, plane) in proxies.iter().enumerate() {
            let Proxy::Plane { normal, offset, sensor: sp } = *plane else { continue };
            planes += 1;
            for (i, proxy) in proxies.iter().enumerate() {
                if let Proxy::Box { center, half, activity, sensor } = proxy {
                    if !pairable(Activity::Static, *activity, sp || *sensor) {
                        continue;
                    }
                    tested += 1;
                    // Lowest point of the box along the normal, against the plane.
                    if normal.dot(*center) - normal.abs().dot(*half) < offset {
                        let (p, i) = (p as u32, i as u32);
                        pairs.push((p.min(i), p.max(i)));
                    }
                }
            }
        }
        if pairs.len() > boxes {
            if planes > 1 {
                sort_pairs(pairs, &mut self.sorted, proxies.len());
            } else if boxes > 0 {
                merge_sorted(pairs, boxes, &mut self.sorted);
            }
        }
        tested
    }

    /// The kept pairs brought up to date for the few boxes that left their
    /// inflated ones (`left`, in index order): each gets a new inflated box
    /// and is tested against every other, its old pairs dropped. The other
    /// boxes keep theirs, so the kept pairs are again every pair of
    /// inflated boxes that overlap and are [`pairable`], as a search would
    /// make them (from boxes inflated at other steps, which is all
    /// `find_pairs` needs). Returns how many pairs were tested.
    fn search_again(&mut self, proxies: &[Proxy]) -> usize {
        self.moved.clear();
        self.moved.resize(proxies.len(), false);
        for &i in &self.left {
            self.moved[i as usize] = true;
            self.inflated[i as usize] = inflate(&proxies[i as usize]);
        }
        let moved = &self.moved;
        self.candidates.retain(|&(i, j)| !moved[i as usize] && !moved[j as usize]);
        let kept = self.candidates.len();
        let mut tested = 0;
        for &i in &self.left {
            let Proxy::Box { center: ca, half: ha, activity: aa, sensor: sa } = self.inflated[i as usize] else { continue };
            for (j, other) in self.inflated.iter().enumerate() {
                // A pair of two boxes that left is tested from the first.
                if j == i as usize || (moved[j] && j < i as usize) {
                    continue;
                }
                let Proxy::Box { center: cb, half: hb, activity: ab, sensor: sb } = *other else { continue };
                if !pairable(aa, ab, sa || sb) {
                    continue;
                }
                tested += 1;
                if aabb_overlap(ca, ha, cb, hb) {
                    let j = j as u32;
                    self.candidates.push((i.min(j), i.max(j)));
                }
            }
        }
        if self.candidates.len() > kept {
            self.candidates[kept..].sort_unstable();
            merge_sorted(&mut self.candidates, kept, &mut self.sorted);
        }
        tested
    }

    /// The grid search: every pair of boxes of `proxies` that overlap and
    /// are [`pairable`] into `pairs`, sorted; returns how many were tested.
    /// A world of at most [`FEW`] proxies tests every pair instead (the
    /// same pairs in the same order).
    fn search(&mut self, proxies: &[Proxy], pairs: &mut Vec<(u32, u32)>) -> usize {
        pairs.clear();
        if proxies.len() <= FEW {
            return search_every_pair(proxies, pairs);
        }
        self.entries.clear();
        self.large.clear();
        self.sizes.clear();
        self.cells.clear();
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
            let limit = 2.0 * *median;
            self.sizes.iter().copied().filter(|&x| x <= limit).fold(0.0, f32::max).max(1e-6)
        };
        let inv = 1.0 / cell;
        for (i, p) in proxies.iter().enumerate() {
            match *p {
                Proxy::Box { center, half, activity, sensor } => {
                    let lo = ((center - half) * inv).floor();
                    if 2.0 * half.max_element() > cell || lo.min_element() < -CELL_RANGE || lo.max_element() >= CELL_RANGE {
                        self.large.push(Entry { key: 0, index: i as u32, center, half, activity, sensor });
                        continue;
                    }
                    let lo = lo.as_ivec3();
                    self.entries.push(Entry { key: cell_key(lo.x, lo.y, lo.z), index: i as u32, center, half, activity, sensor });
                }
                // Planes are tested against every box in `find_pairs`.
                Proxy::Plane { .. } => {}
            }
        }
        // By cell; within a cell by index, so the cells' runs are the same
        // whatever order the proxies came in (the pair list is sorted at the
        // end anyway). The entries were made in index order, so a stable
        // sort by cell gives that: a radix sort on the cells' coordinates
        // counted from the lowest occupied cell, which need far fewer bits
        // than the key (the comparison sort of 40-byte entries was a third
        // of the broad phase of 1,000 balls).
        if self.entries.len() < 64 {
            self.entries.sort_unstable_by_key(|e| (e.key, e.index));
        } else {
            let (mut lo, mut hi) = ([u64::MAX; 3], [0u64; 3]);
            for e in &self.entries {
                for k in 0..3 {
                    lo[k as usize] = lo[k as usize].min(cell_axis(e.key, k));
                    hi[k as usize] = hi[k as usize].max(cell_axis(e.key, k));
                }
            }
            let width = |k: usize| 64 - (hi[k] - lo[k]).leading_zeros();
            let (wy, wz) = (width(1), width(2));
            let compact = |e: &Entry| ((cell_axis(e.key, 0) - lo[0]) << (wy + wz)) | ((cell_axis(e.key, 1) - lo[1]) << wz) | (cell_axis(e.key, 2) - lo[2]);
            radix_sort(&mut self.entries, &mut self.spare_entries, width(0) + wy + wz, compact);
        }
        let mut start = 0;
        while start < self.entries.len() {
            let key = self.entries[start].key;
            let end = start + self.entries[start..].partition_point(|e| e.key == key);
            self.cells.push((key, start as u32, end as u32));
            start = end;
        }
        let mut tested = 0;
        let entries = &self.entries;
        let mut test = |a: &Entry, b: &Entry, pairs: &mut Vec<(u32, u32)>| {
            if !pairable(a.activity, b.activity, a.sensor || b.sensor) {
                return;
            }
            tested += 1;
            if aabb_overlap(a.center, a.half, b.center, b.half) {
                pairs.push((a.index.min(b.index), a.index.max(b.index)));
            }
        };
        // Keys add like the cells they pack (away from the grid's edge), so
        // each neighbour's key is the cell's plus a constant, and as the
        // cells go up so do their neighbours: one cursor per direction.
        let mut cursor = [0usize; 13];
        let cells = &self.cells;
        for &(key, first, end) in cells {
            let run = &entries[first as usize..end as usize];
            for (k, a) in run.iter().enumerate() {
                for b in &run[k + 1..] {
                    test(a, b, pairs);
                }
            }
            for (c, (dx, dy, dz)) in cursor.iter_mut().zip(FORWARD) {
                let other = (key as i64 + (i64::from(dx) << 42) + (i64::from(dy) << 21) + i64::from(dz)) as u64;
                while *c < cells.len() && cells[*c].0 < other {
                    *c += 1;
                }
                if *c == cells.len() || cells[*c].0 != other {
                    continue;
                }
                let (_, o_first, o_end) = cells[*c];
                for a in run {
                    for b in &entries[o_first as usize..o_end as usize] {
                        test(a, b, pairs);
                    }
                }
            }
        }
        // Each large box against the grid's boxes in the slab of cells its x
        // range reaches: a grid box that overlaps it has its lower corner's
        // cell within one of the large box's on x, and the entries, sorted
        // by key, list the cells x first, so the slab is one run of them.
        // (Tested against every box, the fast links of a 1,000-link chain,
        // their boxes grown by their sweeps, took 170,000 tests a step.)
        // (A cell of slack each side for round-off.)
        let x_part = |x: f32| {
            let cell = x.clamp(-CELL_RANGE, CELL_RANGE) as i32;
            u64::from((cell + (1 << 20)) as u32) << 42
        };
        for l in &self.large {
            let (lo, hi) = (l.center.x - l.half.x, l.center.x + l.half.x);
            let (from, to) = (x_part((lo * inv).floor() - 2.0), x_part((hi * inv).floor() + 2.0));
            let start = entries.partition_point(|e| e.key < from);
            let end = start + entries[start..].partition_point(|e| e.key < to);
            for e in &entries[start..end] {
                test(l, e, pairs);
            }
        }
        // Large against large: along x, each against those whose lower x is
        // within its range (sorted by lower x, ties by index; the range with
        // slack for round-off, as `aabb_overlap` computes it otherwise).
        let lower_x = |e: &Entry| e.center.x - e.half.x;
        self.large.sort_unstable_by(|p, q| lower_x(p).total_cmp(&lower_x(q)).then(p.index.cmp(&q.index)));
        for (k, a) in self.large.iter().enumerate() {
            for b in &self.large[k + 1..] {
                if lower_x(b) > a.center.x + a.half.x + 1e-5 * (a.center.x.abs() + a.half.x + b.center.x.abs() + b.half.x) {
                    break;
                }
                test(a, b, pairs);
            }
        }
        sort_pairs(pairs, &mut self.sorted, proxies.len());
        tested
    }
}

/// Merges `pairs[..split]` and `pairs[split..]`, each sorted, into one
/// sorted list (`scratch` reused).
fn merge_sorted(pairs: &mut Vec<(u32, u32)>, split: usize, scratch: &mut Vec<(u32, u32)>) {
    scratch.clear();
    let (mut i, mut j) = (0, split);
    while i < split && j < pairs.len() {
        if pairs[j] < pairs[i] {
            scratch.push(pairs[j]);
            j += 1;
        } else {
            scratch.push(pairs[i]);
            i += 1;
        }
    }
    scratch.extend_from_slice(&pairs[i..split]);
    scratch.extend_from_slice(&pairs[j..]);
    std::mem::swap(pairs, scratch);
}

/// Sorts `pairs` (distinct, every index below `n`) as `sort_unstable` would,
/// by a radix sort on `a · n + b`: two or three passes over the list for a
/// few thousand bodies, where the comparison sort took half the broad
/// phase of 200 boxes in a mesh bowl.
fn sort_pairs(pairs: &mut Vec<(u32, u32)>, scratch: &mut Vec<(u32, u32)>, n: usize) {
    if pairs.len() < 64 {
        pairs.sort_unstable();
        return;
    }
    let n = n as u64;
    radix_sort(pairs, scratch, 64 - (n * n).leading_zeros(), |&(a, b)| u64::from(a) * n + u64::from(b));
}

/// A stable least-significant-digit radix sort of `items` by `key`, whose
/// values fit in `bits` bits, in 8-bit digits (one pass over the list per
/// digit); `scratch` is reused.
fn radix_sort<T: Copy>(items: &mut Vec<T>, scratch: &mut Vec<T>, bits: u32, key: impl Fn(&T) -> u64) {
    const DIGIT: u32 = 8;
    let Some(&first) = items.first() else { return };
    scratch.clear();
    scratch.resize(items.len(), first);
    let mut shift = 0;
    while shift < bits {
        let mut counts = [0usize; 1 << DIGIT];
        let digit = |x: &T| ((key(x) >> shift) & ((1 << DIGIT) - 1)) as usize;
        for x in items.iter() {
            counts[digit(x)] += 1;
        }
        let mut at = 0;
        for c in counts.iter_mut() {
            (*c, at) = (at, at + *c);
        }
        for x in items.iter() {
            let d = digit(x);
            scratch[counts[d]] = *x;
            counts[d] += 1;
        }
        std::mem::swap(items, scratch);
        shift += DIGIT;
    }
}

#[cfg(test)]
mod tests {
    use super::{pairable, sort_pairs, Activity, BroadPhase, Proxy, FEW, LEFT_MOST};
    use crate::collide::aabb_overlap;
    use crate::Vec3;

    /// A small deterministic generator (xorshift64), enough for test inputs.
    fn xorshift(mut seed: u64) -> impl FnMut() -> u64 {
        move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        }
    }

    /// Uniform floats in [0, 1) from [`xorshift`].
    fn unit_floats(seed: u64) -> impl FnMut() -> f32 {
        let mut bits = xorshift(seed);
        move || (bits() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// The grid finds exactly the overlapping pairs a test of every pair
    /// finds, in order, for a few hundred boxes (enough for the radix sorts
    /// of entries and pairs) of mixed sizes on both sides of the origin,
    /// with a few much larger than the rest and two planes.
    #[test]
    fn grid_pairs_agree_with_a_test_of_every_pair() {
        let mut next = unit_floats(0x2545_F491_4F6C_DD1D);
        let mut proxies: Vec<Proxy> = (0..400)
            .map(|i| {
                let center = Vec3::new(next() * 12.0 - 6.0, next() * 6.0 - 3.0, next() * 12.0 - 6.0);
                let size = if i % 50 == 0 { 3.0 } else { 0.1 + 0.5 * next() };
                let activity = if i % 7 == 0 { Activity::Sleeping } else { Activity::Awake };
                Proxy::Box { center, half: Vec3::new(size, 0.5 * size, size), activity, sensor: false }
            })
            .collect();
        proxies.push(Proxy::Plane { normal: Vec3::Y, offset: -2.0, sensor: false });
        proxies.push(Proxy::Plane { normal: -Vec3::X, offset: -5.0, sensor: false });
        let expected = every_pair(&proxies);
        let mut pairs = Vec::new();
        BroadPhase::default().find_pairs(&proxies, &mut pairs);
        assert!(expected.len() > 500, "the boxes must overlap often ({} pairs)", expected.len());
        assert_eq!(pairs, expected);
    }

    /// With a third of the boxes large (a chain's fast links, their boxes
    /// grown by their sweeps) spread along x, some asleep, and two far
    /// outside the grid's range, the slabs of cells the large boxes reach
    /// and their sweep along x find exactly the pairs of a test of every
    /// pair (and a plane's, merged in).
    #[test]
    fn large_boxes_meet_exactly_the_boxes_they_overlap() {
        let mut next = unit_floats(0x6A09_E667_F3BC_C908);
        let mut proxies: Vec<Proxy> = (0..300)
            .map(|i| {
                let center = Vec3::new(next() * 40.0 - 20.0, next() * 3.0, next() * 2.0 - 1.0);
                let size = if i % 3 == 0 { 0.5 + 2.0 * next() } else { 0.1 + 0.2 * next() };
                let activity = if i % 11 == 0 { Activity::Sleeping } else { Activity::Awake };
                Proxy::Box { center, half: Vec3::new(size, 0.7 * size, size), activity, sensor: false }
            })
            .collect();
        for x in [4.0e6f32, 4.0e6 + 1.0] {
            proxies.push(Proxy::Box { center: Vec3::new(x, 0.0, 0.0), half: Vec3::splat(0.8), activity: Activity::Awake, sensor: false });
        }
        // One plane among the boxes: its pairs merged into theirs.
        proxies.insert(150, Proxy::Plane { normal: Vec3::Y, offset: 0.5, sensor: false });
        let expected = every_pair(&proxies);
        let mut pairs = Vec::new();
        BroadPhase::default().find_pairs(&proxies, &mut pairs);
        assert!(expected.len() > 300 && expected.contains(&(301, 302)), "the boxes must overlap often ({} pairs)", expected.len());
        assert!(expected.iter().filter(|p| p.0 == 150 || p.1 == 150).count() > 20, "the plane touches boxes on both sides of it");
        assert_eq!(pairs, expected);
    }

    /// On both sides of [`FEW`] proxies (the test of every pair below it,
    /// the grid above) the broad phase returns the pairs of a test of every
    /// pair, in order: boxes packed tightly enough to overlap often, some
    /// asleep, a plane among them.
    #[test]
    fn few_proxies_and_many_find_the_same_pairs() {
        let mut next = unit_floats(0xBB67_AE85_84CA_A73B);
        for count in [2, 9, FEW - 1, FEW, FEW + 1, 2 * FEW] {
            let mut proxies: Vec<Proxy> = (0..count - 1)
                .map(|i| {
                    let center = Vec3::new(next() * 3.0 - 1.5, next() * 2.0, next() * 3.0 - 1.5);
                    let size = 0.2 + 0.4 * next();
                    let activity = if i % 5 == 0 { Activity::Sleeping } else { Activity::Awake };
                    Proxy::Box { center, half: Vec3::splat(size), activity, sensor: false }
                })
                .collect();
            proxies.insert(count / 2, Proxy::Plane { normal: Vec3::Y, offset: 0.5, sensor: false });
            let expected = every_pair(&proxies);
            let mut pairs = Vec::new();
            BroadPhase::default().find_pairs(&proxies, &mut pairs);
            assert!(count < 9 || expected.len() > count, "{count} proxies: the boxes must overlap often ({} pairs)", expected.len());
            assert_eq!(pairs, expected, "{count} proxies");
        }
    }

    /// The pairs a test of every pair finds, sorted.
    fn every_pair(proxies: &[Proxy]) -> Vec<(u32, u32)> {
        let mut expected = Vec::new();
        for (i, p) in proxies.iter().enumerate() {
            for (j, q) in proxies.iter().enumerate().skip(i + 1) {
                let hit = match (*p, *q) {
                    (Proxy::Box { center: ca, half: ha, activity: a, .. }, Proxy::Box { center: cb, half: hb, activity: b, .. }) => {
                        pairable(a, b, false) && aabb_overlap(ca, ha, cb, hb)
                    }
                    (Proxy::Box { center, half, activity, .. }, Proxy::Plane { normal, offset, .. })
                    | (Proxy::Plane { normal, offset, .. }, Proxy::Box { center, half, activity, .. }) => {
                        pairable(Activity::Static, activity, false) && normal.dot(center) - normal.abs().dot(half) < offset
                    }
                    _ => false,
                };
                if hit {
                    expected.push((i as u32, j as u32));
                }
            }
        }
        expected
    }

    /// Stepped again and again, the broad phase keeps the pairs it found
    /// while the boxes move within their inflated boxes, tests again the
    /// few that leave them or change activity, and searches again when
    /// many do: every step's pairs are those of a test of every pair, and
    /// the steps where nothing or few left test fewer.
    #[test]
    fn kept_pairs_agree_with_a_test_of_every_pair_step_after_step() {
        let mut next = unit_floats(0xD1B5_4A32_D192_ED03);
        let mut proxies: Vec<Proxy> = (0..300)
            .map(|_| {
                let center = Vec3::new(next() * 8.0 - 4.0, next() * 4.0 - 2.0, next() * 8.0 - 4.0);
                let size = 0.1 + 0.4 * next();
                Proxy::Box { center, half: Vec3::splat(size), activity: Activity::Awake, sensor: false }
            })
            .collect();
        proxies.push(Proxy::Plane { normal: Vec3::Y, offset: -1.5, sensor: false });
        let mut broad = BroadPhase::default();
        let mut pairs = Vec::new();
        let searched = broad.find_pairs(&proxies, &mut pairs);
        assert_eq!(pairs, every_pair(&proxies));
        let mut fewer = 0;
        for step in 0..40 {
            // Most steps every box creeps (well within its inflated box);
            // every fifth one jumps, every seventh one falls asleep or wakes.
            for (k, p) in proxies.iter_mut().enumerate() {
                if let Proxy::Box { center, half, activity, .. } = p {
                    *center += (Vec3::new(next(), next(), next()) - 0.5) * (0.002 * half.x);
                    if step % 5 == 4 && k % 13 == step % 13 {
                        *center += Vec3::new(0.8, -0.3, 0.5);
                    }
                    if step % 7 == 6 && k % 17 == step % 17 {
                        *activity = if *activity == Activity::Awake { Activity::Sleeping } else { Activity::Awake };
                    }
                }
            }
            let tested = broad.find_pairs(&proxies, &mut pairs);
            assert_eq!(pairs, every_pair(&proxies), "step {step}");
            fewer += usize::from(tested < searched);
            // The 23 boxes that jumped are tested on their own, not searched
            // (unless others changed activity too: then more than
            // `LEFT_MOST` left).
            if step % 5 == 4 && step % 7 != 6 {
                assert!((1..=LEFT_MOST).contains(&broad.left.len()), "step {step}: {} boxes left", broad.left.len());
            }
        }
        assert!(fewer >= 20, "the creeping steps keep their pairs ({fewer} of 40 tested fewer)");
        // Then nearly every box jumps: a search again, the same pairs.
        for p in proxies.iter_mut() {
            if let Proxy::Box { center, .. } = p {
                *center += Vec3::new(next(), next(), next()) - 0.5;
            }
        }
        broad.find_pairs(&proxies, &mut pairs);
        assert_eq!(pairs, every_pair(&proxies));
    }

    /// The radix sort orders pairs as the comparison sort does, for lists
    /// short (sorted directly) and long, and for body counts whose keys
    /// take one digit or several.
    #[test]
    fn radix_sort_matches_the_comparison_sort() {
        let mut next = xorshift(0x9E37_79B9_7F4A_7C15);
        for (n, len) in [(10usize, 30usize), (16, 100), (300, 5000), (70_000, 20_000)] {
            let mut pairs: Vec<(u32, u32)> = (0..len)
                .map(|_| {
                    let (a, b) = ((next() % n as u64) as u32, (next() % n as u64) as u32);
                    (a.min(b), a.max(b))
                })
                .collect();
            let mut expected = pairs.clone();
            expected.sort_unstable();
            sort_pairs(&mut pairs, &mut Vec::new(), n);
            assert_eq!(pairs, expected, "{n} bodies, {len} pairs");
        }
    }
}
