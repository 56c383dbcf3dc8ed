//! Scene queries: ray casts, sphere casts, point and box overlaps, answered
//! from a bounding-volume hierarchy (parry's [`Bvh`]) over the bodies' boxes,
//! never by a scan of every body. Planes (unbounded) are kept beside the
//! tree and tested directly.
//!
//! The tree is built by the first query and kept in step with the bodies
//! from then on: a step, an add, a removal or a teleport marks the bodies it
//! moved, and the next query refits their leaves (a leaf is the body's box
//! grown by a margin, so a body that moves less than that since its leaf was
//! fitted costs nothing) before answering. A world that is never queried
//! never pays for the tree. Results do not depend on the tree's shape: a
//! hit at exactly the same distance on two bodies goes to the one added
//! first, and lists come in add order.

use crate::body::Body;
use crate::math::{coordinate, size, unit_vec};
use crate::{BodyHandle, Error, Shape, Vec3, World};
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::Pose;
use parry3d::partitioning::{Bvh, BvhBuildStrategy, BvhWorkspace};
use parry3d::query::{Ray, RayCast, ShapeCastOptions};
use parry3d::shape::Ball;
use std::cell::Cell;
use std::sync::{Mutex, PoisonError};

/// The first surface a ray or a moving sphere meets.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RayHit {
    /// The body hit.
    pub body: BodyHandle,
    /// The point hit, world frame: on the body's surface (for a sphere cast,
    /// where the sphere first touches it).
    pub point: Vec3,
    /// The body's outward surface normal there, unit length. A ray that
    /// starts inside a body hits it at distance 0 with the normal against the
    /// ray's direction.
    pub normal: Vec3,
    /// How far along the (normalised) direction the ray travelled, or the
    /// sphere's centre, m.
    pub distance: f32,
}

/// Which bodies a query sees.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct QueryFilter<'a> {
    /// A body is seen when its groups meet this mask
    /// (`groups & mask != 0`; see [`CollisionFilter`](crate::CollisionFilter)).
    /// Default: every bit.
    pub mask: u32,
    /// Bodies never seen (a character's own body, say). Each must be a live
    /// body of the world queried.
    pub exclude: &'a [BodyHandle],
    /// Whether sensors are left out. Default false: queries see sensors.
    pub exclude_sensors: bool,
}

impl Default for QueryFilter<'_> {
    fn default() -> Self {
        QueryFilter { mask: u32::MAX, exclude: &[], exclude_sensors: false }
    }
}

impl<'a> QueryFilter<'a> {
    /// Sees every body.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Sees only bodies whose groups meet `mask`.
    #[must_use]
    pub fn mask(mut self, mask: u32) -> Self {
        self.mask = mask;
        self
    }

    /// Never sees these bodies.
    #[must_use]
    pub fn exclude(mut self, bodies: &'a [BodyHandle]) -> Self {
        self.exclude = bodies;
        self
    }

    /// Leaves sensors out.
    #[must_use]
    pub fn exclude_sensors(mut self) -> Self {
        self.exclude_sensors = true;
        self
    }

    fn sees(&self, world: &World, b: &Body) -> bool {
        b.filter.seen_by(self.mask)
            && !(self.exclude_sensors && b.sensor)
            && !self.exclude.iter().any(|h| h.index == b.slot && h.generation == b.generation && h.world == world.id)
    }
}

/// How a body slot is indexed.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default)]
enum Indexed {
    #[default]
    No,
    Leaf,
    Plane,
}

/// The query tree and what it needs to stay in step. Leaves are keyed by
/// body slot.
#[derive(Clone, Default)]
pub(crate) struct QueryIndex {
    /// Whether the tree was built (by the first query).
    active: bool,
    bvh: Bvh,
    workspace: BvhWorkspace,
    /// Per slot.
    indexed: Vec<Indexed>,
    /// Slots of plane bodies.
    planes: Vec<u32>,
    /// Slots changed since the last query, once each.
    dirty: Vec<u32>,
    is_dirty: Vec<bool>,
}

/// The margin a leaf's box is grown by: a tenth of the body's size, within
/// [1 mm, 1 m].
fn leaf_margin(b: &Body) -> f32 {
    (0.1 * b.collider.bounding_radius).clamp(1e-3, 1.0)
}

fn tight_aabb(b: &Body) -> Aabb {
    b.collider.aabb(b.position(), b.rotation)
}

fn pose(b: &Body) -> Pose {
    Pose::from_parts(b.position(), b.rotation)
}

/// How far along `dir` a ball of `radius` at `origin` travels before it
/// touches the half-space `n·x < d`: zero if it already does, `None` if it
/// does not close on it (a radius of zero is a ray).
fn plane_reach(n: Vec3, d: f32, origin: Vec3, radius: f32, dir: Vec3) -> Option<f32> {
    let height = n.dot(origin) - d;
    if height <= radius {
        return Some(0.0);
    }
    let closing = -n.dot(dir);
    (closing > 0.0).then(|| (height - radius) / closing)
}

/// A plane body's world normal and offset (`n·x = d`, solid below).
fn plane_of(b: &Body) -> Option<(Vec3, f32)> {
    match &b.shape {
        Shape::Plane { normal } => {
            let n = b.rotation * *normal;
            Some((n, n.dot(b.center)))
        }
        _ => None,
    }
}

impl QueryIndex {
    /// Records that the body in `slot` was added, removed or moved.
    pub(crate) fn moved(&mut self, slot: u32) {
        if !self.active {
            return;
        }
        let s = slot as usize;
        if self.is_dirty.len() <= s {
            self.is_dirty.resize(s + 1, false);
        }
        if !self.is_dirty[s] {
            self.is_dirty[s] = true;
            self.dirty.push(slot);
        }
    }

    /// Whether the tree is maintained (a query was made).
    pub(crate) fn is_active(&self) -> bool {
        self.active
    }

    fn set(&mut self, slot: u32, how: Indexed) {
        let s = slot as usize;
        if self.indexed.len() <= s {
            self.indexed.resize(s + 1, Indexed::No);
        }
        self.indexed[s] = how;
    }

    /// Brings the tree up to date with the world.
    fn sync(&mut self, world: &World) {
        if !self.active {
            // The first query builds the whole tree at once (binned SAH),
            // a better tree than one leaf at a time.
            self.active = true;
            self.dirty.clear();
            self.is_dirty.clear();
            self.is_dirty.resize(world.body_slots.slots.len(), false);
            self.indexed.clear();
            self.planes.clear();
            let mut leaves = Vec::with_capacity(world.bodies.len());
            for (i, b) in world.bodies.iter().enumerate() {
                if !world.body_alive(i) {
                    continue;
                }
                if b.shape.is_plane() {
                    self.planes.push(b.slot);
                    self.set(b.slot, Indexed::Plane);
                } else {
                    leaves.push((b.slot as usize, tight_aabb(b).loosened(leaf_margin(b))));
                    self.set(b.slot, Indexed::Leaf);
                }
            }
            if leaves.len() > 2 {
                self.bvh = Bvh::from_iter(BvhBuildStrategy::Binned, leaves);
            } else {
                // parry's bulk build of one or two leaves assumes their keys
                // are 0 and 1 (it indexes its leaf table by position).
                self.bvh = Bvh::new();
                for (slot, aabb) in leaves {
                    self.bvh.insert(aabb, slot as u32);
                }
            }
            return;
        }
        if self.dirty.is_empty() {
            return;
        }
        let live = |slot: u32| -> Option<&Body> {
            let d = world.body_slots.slots.get(slot as usize)?.dense? as usize;
            Some(&world.bodies[d]).filter(|b| b.slot == slot)
        };
        // Structural changes first, then in-place updates and one refit.
        let dirty = std::mem::take(&mut self.dirty);
        let mut refit = false;
        for &slot in &dirty {
            let now = self.indexed.get(slot as usize).copied().unwrap_or_default();
            let body = live(slot);
            let want = match body {
                None => Indexed::No,
                Some(b) if b.shape.is_plane() => Indexed::Plane,
                Some(_) => Indexed::Leaf,
            };
            if now == want {
                continue;
            }
            match now {
                Indexed::Leaf => self.bvh.remove(slot),
                Indexed::Plane => self.planes.retain(|&p| p != slot),
                Indexed::No => {}
            }
            match (want, body) {
                (Indexed::Leaf, Some(b)) => self.bvh.insert(tight_aabb(b).loosened(leaf_margin(b)), slot),
                (Indexed::Plane, _) => self.planes.push(slot),
                _ => {}
            }
            self.set(slot, want);
        }
        for &slot in &dirty {
            self.is_dirty[slot as usize] = false;
            if self.indexed.get(slot as usize) != Some(&Indexed::Leaf) {
                continue;
            }
            let b = live(slot).expect("indexed leaves are live bodies");
            let status = self.bvh.update_partially_if_present(tight_aabb(b), slot, leaf_margin(b));
            refit |= status == Some(parry3d::partitioning::BvhLeafUpdateStatus::UpdatedInPlace);
        }
        if refit {
            self.bvh.refit(&mut self.workspace);
            // Leaves that moved far leave a loose tree: rebuild a part of it
            // each time (parry rotates through the tree).
            self.bvh.optimize_incremental(&mut self.workspace);
        }
        self.dirty = dirty;
        self.dirty.clear();
    }
}

/// The query index behind a lock, so queries can take `&World` and still
/// bring the tree up to date (a query from another thread waits for it).
#[derive(Default)]
pub(crate) struct QueryCache(Mutex<QueryIndex>);

impl Clone for QueryCache {
    fn clone(&self) -> Self {
        QueryCache(Mutex::new(self.0.lock().unwrap_or_else(PoisonError::into_inner).clone()))
    }
}

impl QueryCache {
    /// The index, without locking (the world is held mutably).
    pub(crate) fn get_mut(&mut self) -> &mut QueryIndex {
        self.0.get_mut().unwrap_or_else(PoisonError::into_inner)
    }
}

/// A ray that starts inside a shape is hit at distance 0, against its
/// direction.
fn hit_normal(normal: Vec3, dir: Vec3) -> Vec3 {
    let n = normal.normalize_or_zero();
    if n == Vec3::ZERO {
        -dir
    } else {
        n
    }
}

/// The best hit so far, with the tie rule: at equal distance, the body
/// added first (lower dense index).
#[derive(Copy, Clone)]
struct Best {
    distance: f32,
    dense: u32,
    point: Vec3,
    normal: Vec3,
}

impl Best {
    const NONE: Best = Best { distance: f32::INFINITY, dense: u32::MAX, point: Vec3::ZERO, normal: Vec3::ZERO };

    fn offer(cell: &Cell<Best>, candidate: Best) {
        let best = cell.get();
        if candidate.distance < best.distance || (candidate.distance == best.distance && candidate.dense < best.dense) {
            cell.set(candidate);
        }
    }
}

fn check_distance(max_distance: f32) -> Result<f32, Error> {
    if max_distance.is_nan() || max_distance < 0.0 {
        return Err(Error::invalid("max_distance", format!("must be >= 0 (inf for no limit), got {max_distance}")));
    }
    Ok(max_distance)
}

impl World {
    fn check_filter(&self, filter: &QueryFilter) -> Result<(), Error> {
        for &h in filter.exclude {
            self.dense(h)?;
        }
        Ok(())
    }

    /// Runs `f` on the query index brought up to date.
    fn with_index<R>(&self, f: impl FnOnce(&QueryIndex) -> R) -> R {
        let mut index = self.query.0.lock().unwrap_or_else(PoisonError::into_inner);
        index.sync(self);
        f(&index)
    }

    fn body_in_slot(&self, slot: u32) -> (u32, &Body) {
        let d = self.body_slots.slots[slot as usize].dense.expect("indexed slots are live");
        (d, &self.bodies[d as usize])
    }

    /// The first body a ray from `origin` along `direction` hits within
    /// `max_distance` (`f32::INFINITY` for no limit), or `None`.
    ///
    /// `direction` need not be unit length (it is normalised; distances are
    /// in metres along it) but must be finite and non-zero. Shapes are
    /// solid: a ray that starts inside a body hits it at distance 0. Costs
    /// O(log n) for n bodies in a typical scene.
    ///
    /// ```
    /// use tether::{BodyDesc, QueryFilter, Shape, Vec3, World, WorldConfig};
    /// let mut world = World::new(WorldConfig::default())?;
    /// let ball = world.add_body(&BodyDesc::fixed(Shape::Sphere { radius: 1.0 }).position(Vec3::new(0.0, 0.0, 5.0)))?;
    /// let hit = world.cast_ray(Vec3::ZERO, Vec3::Z, f32::INFINITY, &QueryFilter::default())?.unwrap();
    /// assert_eq!(hit.body, ball);
    /// assert!((hit.distance - 4.0).abs() < 1e-5 && (hit.normal - (-Vec3::Z)).length() < 1e-5);
    /// # Ok::<(), tether::Error>(())
    /// ```
    pub fn cast_ray(&self, origin: Vec3, direction: Vec3, max_distance: f32, filter: &QueryFilter) -> Result<Option<RayHit>, Error> {
        let origin = coordinate("origin", origin)?;
        let dir = unit_vec("direction", direction)?;
        let max_distance = check_distance(max_distance)?;
        self.check_filter(filter)?;
        Ok(self.with_index(|index| self.ray(index, origin, dir, max_distance, filter)))
    }

    /// Casts many rays at once (one lock, one tree update): ray `i` goes
    /// from `origins[i]` along `directions[i]`, and `out[i]` (cleared and
    /// refilled) is what [`World::cast_ray`] would return for it. Every ray
    /// is checked before any is cast; the error names the first bad one.
    pub fn cast_rays(
        &self,
        origins: &[Vec3],
        directions: &[Vec3],
        max_distance: f32,
        filter: &QueryFilter,
        out: &mut Vec<Option<RayHit>>,
    ) -> Result<(), Error> {
        if origins.len() != directions.len() {
            return Err(Error::invalid(
                "directions",
                format!("{} directions for {} origins: one each", directions.len(), origins.len()),
            ));
        }
        let mut units = Vec::with_capacity(directions.len());
        for (i, (&o, &d)) in origins.iter().zip(directions).enumerate() {
            coordinate("origins", o).map_err(|e| Error::invalid("origins", format!("ray {i}: {e}")))?;
            units.push(unit_vec("directions", d).map_err(|e| Error::invalid("directions", format!("ray {i}: {e}")))?);
        }
        let max_distance = check_distance(max_distance)?;
        self.check_filter(filter)?;
        out.clear();
        self.with_index(|index| {
            out.extend(origins.iter().zip(&units).map(|(&o, &d)| self.ray(index, o, d, max_distance, filter)));
        });
        Ok(())
    }

    fn ray(&self, index: &QueryIndex, origin: Vec3, dir: Vec3, max_distance: f32, filter: &QueryFilter) -> Option<RayHit> {
        let best = Cell::new(Best::NONE);
        for &slot in &index.planes {
            let (dense, b) = self.body_in_slot(slot);
            if !filter.sees(self, b) {
                continue;
            }
            let (n, d) = plane_of(b).expect("planes hold planes");
            let Some(distance) = plane_reach(n, d, origin, 0.0, dir) else { continue };
            // From inside the half-space the ray is against its own direction.
            let normal = if distance == 0.0 { -dir } else { n };
            if distance <= max_distance {
                Best::offer(&best, Best { distance, dense, point: origin + dir * distance, normal });
            }
        }
        let ray = Ray::new(origin, dir);
        let limit = best.get().distance.min(max_distance);
        index.bvh.cast_ray(&ray, limit, |slot, so_far| {
            let (dense, b) = self.body_in_slot(slot);
            if !filter.sees(self, b) {
                return None;
            }
            let hit = b.collider.shape.cast_ray_and_get_normal(&pose(b), &ray, so_far.min(limit), true)?;
            let distance = hit.time_of_impact;
            Best::offer(&best, Best { distance, dense, point: origin + dir * distance, normal: hit_normal(hit.normal, dir) });
            Some(distance)
        });
        let b = best.get();
        (b.dense != u32::MAX).then(|| RayHit { body: self.handle_of(b.dense as usize), point: b.point, normal: b.normal, distance: b.distance })
    }

    /// The first body a sphere of `radius` moving from `origin` along
    /// `direction` touches within `max_distance` of travel, or `None`. A
    /// sphere that overlaps a body where it starts hits it at distance 0.
    pub fn cast_sphere(
        &self,
        origin: Vec3,
        radius: f32,
        direction: Vec3,
        max_distance: f32,
        filter: &QueryFilter,
    ) -> Result<Option<RayHit>, Error> {
        let origin = coordinate("origin", origin)?;
        let radius = size("radius", radius)?;
        let dir = unit_vec("direction", direction)?;
        let max_distance = check_distance(max_distance)?;
        self.check_filter(filter)?;
        Ok(self.with_index(|index| self.sphere(index, origin, radius, dir, max_distance, filter)))
    }

    fn sphere(&self, index: &QueryIndex, origin: Vec3, radius: f32, dir: Vec3, max_distance: f32, filter: &QueryFilter) -> Option<RayHit> {
        let best = Cell::new(Best::NONE);
        for &slot in &index.planes {
            let (dense, b) = self.body_in_slot(slot);
            if !filter.sees(self, b) {
                continue;
            }
            let (n, d) = plane_of(b).expect("planes hold planes");
            let Some(distance) = plane_reach(n, d, origin, radius, dir) else { continue };
            if distance <= max_distance {
                let centre = origin + dir * distance;
                let point = centre - n * (n.dot(centre) - d);
                Best::offer(&best, Best { distance, dense, point, normal: n });
            }
        }
        let ray = Ray::new(origin, dir);
        let ball = Ball::new(radius);
        let start = Pose::from_translation(origin);
        let limit = best.get().distance.min(max_distance);
        index.bvh.find_best(
            limit,
            // A node is reached when the ray meets its box grown by the radius.
            |node, so_far| node.aabb().loosened(radius).cast_local_ray(&ray, so_far, true).unwrap_or(f32::MAX),
            |slot, so_far| {
                let (dense, b) = self.body_in_slot(slot);
                if !filter.sees(self, b) {
                    return None;
                }
                let options = ShapeCastOptions {
                    max_time_of_impact: so_far.min(limit),
                    target_distance: 0.0,
                    stop_at_penetration: true,
                    compute_impact_geometry_on_penetration: true,
                };
                let body_pose = pose(b);
                let hit = parry3d::query::cast_shapes(&start, dir, &ball, &body_pose, Vec3::ZERO, b.collider.shape.as_ref(), options)
                    .ok()??;
                let distance = hit.time_of_impact;
                let point = body_pose.transform_point(hit.witness2);
                let normal = hit_normal(body_pose.rotation * hit.normal2, dir);
                Best::offer(&best, Best { distance, dense, point, normal });
                Some(distance)
            },
        );
        let b = best.get();
        (b.dense != u32::MAX).then(|| RayHit { body: self.handle_of(b.dense as usize), point: b.point, normal: b.normal, distance: b.distance })
    }

    /// The bodies whose shapes contain `point` (on the surface counts), in
    /// the order they were added.
    pub fn bodies_at(&self, point: Vec3, filter: &QueryFilter) -> Result<Vec<BodyHandle>, Error> {
        let p = coordinate("point", point)?;
        self.check_filter(filter)?;
        let mut found: Vec<u32> = self.with_index(|index| {
            let mut found = Vec::new();
            for &slot in &index.planes {
                let (dense, b) = self.body_in_slot(slot);
                let (n, d) = plane_of(b).expect("planes hold planes");
                if filter.sees(self, b) && n.dot(p) <= d {
                    found.push(dense);
                }
            }
            for slot in index.bvh.leaves(|node| node.aabb().contains_local_point(p)) {
                let (dense, b) = self.body_in_slot(slot);
                if filter.sees(self, b) && b.collider.shape.contains_point(&pose(b), p) {
                    found.push(dense);
                }
            }
            found
        });
        found.sort_unstable();
        Ok(found.into_iter().map(|d| self.handle_of(d as usize)).collect())
    }

    /// The bodies whose bounding boxes overlap the box from `lo` to `hi`
    /// (a plane: whose solid side meets it), in the order they were added.
    /// Bounding boxes are conservative: test the shapes for exact overlap.
    pub fn bodies_in_box(&self, lo: Vec3, hi: Vec3, filter: &QueryFilter) -> Result<Vec<BodyHandle>, Error> {
        let lo = coordinate("lo", lo)?;
        let hi = coordinate("hi", hi)?;
        if lo.cmpgt(hi).any() {
            return Err(Error::invalid("hi", format!("must be >= lo on every axis, got lo {lo} and hi {hi}")));
        }
        self.check_filter(filter)?;
        let query = Aabb::new(lo, hi);
        let (center, half) = (query.center(), query.half_extents());
        let mut found: Vec<u32> = self.with_index(|index| {
            let mut found = Vec::new();
            for &slot in &index.planes {
                let (dense, b) = self.body_in_slot(slot);
                let (n, d) = plane_of(b).expect("planes hold planes");
                if filter.sees(self, b) && n.dot(center) - n.abs().dot(half) <= d {
                    found.push(dense);
                }
            }
            for slot in index.bvh.intersect_aabb(&query) {
                let (dense, b) = self.body_in_slot(slot);
                if filter.sees(self, b) && tight_aabb(b).intersects(&query) {
                    found.push(dense);
                }
            }
            found
        });
        found.sort_unstable();
        Ok(found.into_iter().map(|d| self.handle_of(d as usize)).collect())
    }

    /// Records that a body's box changed, for the query tree.
    pub(crate) fn query_moved(&mut self, slot: u32) {
        self.query.get_mut().moved(slot);
    }
}
