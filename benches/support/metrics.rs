//! The error metrics, computed by this one piece of code from the poses and velocities an
//! engine reports (never by an engine about itself): penetration (parry contact queries on
//! the poses), joint violation, rest drift and jitter, energy drift, tunnelling, intrusion,
//! NaN and explosion flags.

use super::engine::BodyState;
use super::scene::{JointKind, MainMetric, Scene, ShapeDesc};
use glam::{DVec3, Mat3, Vec3};
use parry3d::math::Pose;
use parry3d::query;
use parry3d::shape::{
    Ball, Capsule, Cuboid, HalfSpace, HeightField, HeightFieldFlags, Shape, TriMesh, TriMeshFlags,
};
use parry3d::utils::Array2;
use std::collections::HashSet;

/// What the metrics need to know about a scene's bodies, built once per scene.
pub struct Geometry {
    descs: Vec<ShapeDesc>,
    shapes: Vec<Box<dyn Shape>>,
    is_plane: Vec<bool>,
    dynamic: Vec<bool>,
    /// Body-frame inertia tensor of each dynamic body (uniform density, the scene's mass).
    inertia: Vec<Mat3>,
    /// Pairs held by a joint: their overlap is not a contact error.
    jointed: HashSet<(usize, usize)>,
}

impl Geometry {
    /// Parry shapes and inertia tensors for `scene`.
    pub fn new(scene: &Scene) -> Self {
        let mut shapes: Vec<Box<dyn Shape>> = Vec::new();
        let mut inertia = Vec::new();
        for b in &scene.bodies {
            let shape: Box<dyn Shape> = match &b.shape {
                ShapeDesc::Sphere { radius } => Box::new(Ball::new(*radius)),
                ShapeDesc::Cuboid { half_extents } => Box::new(Cuboid::new(*half_extents)),
                ShapeDesc::Capsule {
                    radius,
                    half_height,
                } => Box::new(Capsule::new_y(*half_height, *radius)),
                ShapeDesc::Plane { normal } => Box::new(HalfSpace::new(normal.normalize())),
                ShapeDesc::TriMesh {
                    vertices,
                    triangles,
                } => Box::new(
                    TriMesh::with_flags(
                        vertices.clone(),
                        triangles.clone(),
                        TriMeshFlags::FIX_INTERNAL_EDGES_TWO_SIDED,
                    )
                    .expect("catalog meshes are valid"),
                ),
                ShapeDesc::HeightField {
                    heights,
                    rows,
                    cols,
                    scale,
                } => Box::new(HeightField::with_flags(
                    height_grid(heights, *rows, *cols),
                    *scale,
                    HeightFieldFlags::FIX_INTERNAL_EDGES,
                )),
            };
            let tensor = if b.is_dynamic() {
                let mp = shape.mass_properties(1.0);
                mp.reconstruct_inertia_matrix() * (b.mass / mp.mass())
            } else {
                Mat3::ZERO
            };
            shapes.push(shape);
            inertia.push(tensor);
        }
        let jointed = scene
            .joints
            .iter()
            .filter_map(|j| j.body_a.map(|a| (a.min(j.body_b), a.max(j.body_b))))
            .collect();
        Geometry {
            descs: scene.bodies.iter().map(|b| b.shape.clone()).collect(),
            shapes,
            is_plane: scene
                .bodies
                .iter()
                .map(|b| matches!(b.shape, ShapeDesc::Plane { .. }))
                .collect(),
            dynamic: scene.bodies.iter().map(|b| b.is_dynamic()).collect(),
            inertia,
            jointed,
        }
    }
}

/// A catalog heightfield's heights (row after row) as parry's column-major grid.
pub fn height_grid(heights: &[f32], rows: usize, cols: usize) -> Array2<f32> {
    Array2::from_fn(rows, cols, |i, j| heights[i * cols + j])
}

/// Penetration over all pairs of bodies at one set of poses.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Penetration {
    /// Deepest overlap (m), 0 if none.
    pub max: f32,
    /// Mean overlap over the pairs closer than the scene's touch tolerance (m).
    pub mean: f32,
    /// Number of such touching pairs.
    pub touching: usize,
}

fn pose(s: &BodyState) -> Pose {
    Pose::from_parts(s.position, s.rotation)
}

/// Signed distance between two bodies (negative = penetration depth), or `None` when they are
/// farther apart than `tol`. Planes are measured exactly from the other shape's support point,
/// cuboid pairs with [`cuboid_cuboid`] (parry's cuboid–cuboid query returns false depths of
/// metres between a 0.01 m and a 100 m box), every other pair with parry's contact query.
pub fn signed_distance(
    geo: &Geometry,
    i: usize,
    si: &BodyState,
    j: usize,
    sj: &BodyState,
    tol: f32,
) -> Option<f32> {
    if geo.is_plane[j] {
        return signed_distance(geo, j, sj, i, si, tol);
    }
    if let ShapeDesc::Plane { normal } = geo.descs[i] {
        let n = si.rotation * normal.normalize();
        let lowest = support(&geo.descs[j], sj, -n);
        return Some(n.dot(lowest - si.position));
    }
    if let (ShapeDesc::Cuboid { half_extents: hi }, ShapeDesc::Cuboid { half_extents: hj }) =
        (&geo.descs[i], &geo.descs[j])
    {
        return Some(cuboid_cuboid(*hi, si, *hj, sj));
    }
    // Balls and capsules exactly, from their cores: parry's general query
    // (GJK and EPA) put two nearly parallel capsules 1.7 mm deep 20 mm deep.
    if let (Some((pi, qi, ri)), Some((pj, qj, rj))) = (core(&geo.descs[i], si), core(&geo.descs[j], sj)) {
        return Some((segment_distance(pi, qi, pj, qj) - f64::from(ri + rj)) as f32);
    }
    match query::contact(&pose(si), &*geo.shapes[i], &pose(sj), &*geo.shapes[j], tol) {
        Ok(Some(c)) => Some(c.dist),
        _ => None,
    }
}

/// A ball's or a capsule's core (a segment, world frame, in f64) and radius.
fn core(shape: &ShapeDesc, s: &BodyState) -> Option<(DVec3, DVec3, f32)> {
    let (half, radius) = match *shape {
        ShapeDesc::Sphere { radius } => (0.0, radius),
        ShapeDesc::Capsule { radius, half_height } => (half_height, radius),
        _ => return None,
    };
    let axis = s.rotation * Vec3::Y * half;
    Some(((s.position - axis).as_dvec3(), (s.position + axis).as_dvec3(), radius))
}

/// Distance between segments `p1 q1` and `p2 q2` (Ericson, *Real-Time
/// Collision Detection*, 5.1.9: the closest parameters, clamped in turn).
pub fn segment_distance(p1: DVec3, q1: DVec3, p2: DVec3, q2: DVec3) -> f64 {
    let (d1, d2, r) = (q1 - p1, q2 - p2, p1 - p2);
    let (a, e, f) = (d1.length_squared(), d2.length_squared(), d2.dot(r));
    let (s, t) = if a <= 1e-18 && e <= 1e-18 {
        (0.0, 0.0)
    } else if a <= 1e-18 {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(r);
        if e <= 1e-18 {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let mut s = if denom > 1e-18 { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (p1 + d1 * s).distance(p2 + d2 * t)
}

/// The point of a shape farthest along `dir` (world frame).
fn support(shape: &ShapeDesc, s: &BodyState, dir: Vec3) -> Vec3 {
    let local = s.rotation.inverse() * dir;
    let p = match *shape {
        ShapeDesc::Sphere { radius } => local.normalize_or_zero() * radius,
        ShapeDesc::Cuboid { half_extents: h } => Vec3::new(
            h.x.copysign(local.x),
            h.y.copysign(local.y),
            h.z.copysign(local.z),
        ),
        ShapeDesc::Capsule {
            radius,
            half_height,
        } => Vec3::Y * half_height.copysign(local.y) + local.normalize_or_zero() * radius,
        // Planes, meshes and heightfields are fixed: never measured against one another.
        ShapeDesc::Plane { .. } | ShapeDesc::TriMesh { .. } | ShapeDesc::HeightField { .. } => {
            Vec3::ZERO
        }
    };
    s.position + s.rotation * p
}

/// Signed distance between two boxes by the separating-axis test in f64 over the 15 axes
/// (6 face normals, 9 edge cross products, near-parallel edge pairs skipped): when they
/// overlap, minus the smallest overlap (the exact penetration depth of two boxes); when apart,
/// the largest gap along an axis (a lower bound on their distance).
pub fn cuboid_cuboid(ha: Vec3, a: &BodyState, hb: Vec3, b: &BodyState) -> f32 {
    let axes = |q: glam::Quat| {
        let q = glam::DQuat::from_xyzw(q.x as f64, q.y as f64, q.z as f64, q.w as f64).normalize();
        [q * glam::DVec3::X, q * glam::DVec3::Y, q * glam::DVec3::Z]
    };
    let (ea, eb) = (axes(a.rotation), axes(b.rotation));
    let (ha, hb) = (ha.as_dvec3(), hb.as_dvec3());
    let d = b.position.as_dvec3() - a.position.as_dvec3();
    let gap = |l: glam::DVec3| {
        let ra = ha.x * ea[0].dot(l).abs() + ha.y * ea[1].dot(l).abs() + ha.z * ea[2].dot(l).abs();
        let rb = hb.x * eb[0].dot(l).abs() + hb.y * eb[1].dot(l).abs() + hb.z * eb[2].dot(l).abs();
        d.dot(l).abs() - ra - rb
    };
    let mut best = f64::NEG_INFINITY;
    for l in ea.iter().chain(eb.iter()) {
        best = best.max(gap(*l));
    }
    for u in &ea {
        for v in &eb {
            let c = u.cross(*v);
            let len = c.length();
            if len > 1e-6 {
                best = best.max(gap(c / len));
            }
        }
    }
    best as f32
}

/// Penetration of every pair that is not two fixed bodies and not held by a joint, found with a
/// sweep over x-sorted bounding boxes, measured with parry's contact query.
pub fn penetration(scene: &Scene, geo: &Geometry, states: &[BodyState]) -> Penetration {
    let tol = scene.touch_tolerance;
    let mut acc = Penetration::default();
    let mut sum = 0.0f64;
    let mut measure = |i: usize, j: usize, acc: &mut Penetration| {
        if !geo.dynamic[i] && !geo.dynamic[j] {
            return;
        }
        if geo.jointed.contains(&(i.min(j), i.max(j))) {
            return;
        }
        if let Some(dist) = signed_distance(geo, i, &states[i], j, &states[j], tol) {
            if dist < tol {
                let depth = (-dist).max(0.0);
                acc.max = acc.max.max(depth);
                acc.touching += 1;
                sum += depth as f64;
            }
        }
    };
    let mut boxes: Vec<(usize, Vec3, Vec3)> = (0..states.len())
        .filter(|&i| !geo.is_plane[i])
        .map(|i| {
            let aabb = geo.shapes[i].compute_aabb(&pose(&states[i]));
            (
                i,
                aabb.mins - Vec3::splat(tol),
                aabb.maxs + Vec3::splat(tol),
            )
        })
        .collect();
    boxes.sort_by(|a, b| a.1.x.total_cmp(&b.1.x));
    for (k, &(i, mins_i, maxs_i)) in boxes.iter().enumerate() {
        for &(j, mins_j, maxs_j) in &boxes[k + 1..] {
            if mins_j.x > maxs_i.x {
                break;
            }
            if mins_j.y <= maxs_i.y
                && mins_i.y <= maxs_j.y
                && mins_j.z <= maxs_i.z
                && mins_i.z <= maxs_j.z
            {
                measure(i, j, &mut acc);
            }
        }
    }
    for p in (0..states.len()).filter(|&p| geo.is_plane[p]) {
        for i in (0..states.len()).filter(|&i| !geo.is_plane[i]) {
            measure(p, i, &mut acc);
        }
    }
    if acc.touching > 0 {
        acc.mean = (sum / acc.touching as f64) as f32;
    }
    acc
}

/// Joint violations at one set of poses, each relative to the joint's link length: anchor
/// separation for ball joints, stretch beyond the length for distance joints. A hinge also
/// counts the angle (rad) between its two copies of the axis and a cone-limited ball the
/// swing past its cone, whichever is larger (an angle is an arc relative to its radius).
pub fn joint_violations<'a>(
    scene: &'a Scene,
    states: &'a [BodyState],
) -> impl Iterator<Item = f32> + 'a {
    scene.joints.iter().map(move |j| {
        let (pa, rot_a) = match j.body_a {
            None => (j.anchor_a, glam::Quat::IDENTITY),
            Some(a) => (states[a].position + states[a].rotation * j.anchor_a, states[a].rotation),
        };
        let b = &states[j.body_b];
        let pb = b.position + b.rotation * j.anchor_b;
        let d = pa.distance(pb);
        let err = match j.kind {
            JointKind::Ball => d,
            JointKind::Distance { length } => (d - length).max(0.0),
            JointKind::Hinge { .. } | JointKind::Cone { .. } => d,
        };
        // atan2 of the cross and dot products: `angle_between`'s acos cannot resolve angles
        // below about 5e-4 rad in f32.
        let between = |u: glam::Vec3, v: glam::Vec3| u.cross(v).length().atan2(u.dot(v));
        let angular = match j.kind {
            JointKind::Hinge { axis, .. } => between(rot_a * axis, b.rotation * axis),
            JointKind::Cone { axis, swing, .. } => (between(rot_a * axis, b.rotation * axis) - swing).max(0.0),
            _ => 0.0,
        };
        (err / j.ref_length).max(angular)
    })
}

/// A hinge's angle (rad) about its axis: the turn of B relative to A since the relative
/// rotation `rest` (`q_A⁻¹ q_B` at the start).
fn hinge_angle(axis: glam::Vec3, rest: glam::Quat, rot_a: glam::Quat, rot_b: glam::Quat) -> f32 {
    let mut q = rot_a.inverse() * rot_b * rest.inverse();
    if q.w < 0.0 {
        q = -q;
    }
    2.0 * glam::Vec3::new(q.x, q.y, q.z).dot(axis.normalize()).atan2(q.w)
}

/// Total mechanical energy (J): kinetic (linear and rotational) plus gravitational potential.
pub fn energy(scene: &Scene, geo: &Geometry, states: &[BodyState]) -> f64 {
    let mut e = 0.0f64;
    for (i, (b, s)) in scene.bodies.iter().zip(states).enumerate() {
        if !b.is_dynamic() {
            continue;
        }
        let local_w = s.rotation.inverse() * s.angular_velocity;
        let kinetic = 0.5 * b.mass * s.linear_velocity.length_squared()
            + 0.5 * local_w.dot(geo.inertia[i] * local_w);
        let potential = -b.mass * b.gravity_scale * scene.gravity.dot(s.position);
        e += kinetic as f64 + potential as f64;
    }
    e
}

/// Every metric of one run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Metrics {
    /// Steps actually taken (fewer than asked if the run stopped on NaN or an engine error).
    pub steps_run: usize,
    /// Deepest overlap at the final poses (m).
    pub max_penetration: f32,
    /// Mean overlap of touching pairs at the final poses (m).
    pub mean_penetration: f32,
    /// Deepest overlap over the sampled steps and the final poses (m).
    pub max_penetration_run: f32,
    /// Largest joint violation over the run (relative to link length).
    pub max_joint_violation: f32,
    /// Mean joint violation at the final poses (relative).
    pub mean_joint_violation: f32,
    /// Largest distance a body that should rest moved from its start, over the run (m).
    pub rest_drift: f32,
    /// Largest speed of a body that should rest, over the second half of the run (m/s).
    pub rest_jitter: f32,
    /// Largest |E(t) - E(0)| over the run divided by the scene's energy scale, where energy
    /// should be conserved.
    pub energy_drift: Option<f32>,
    /// Energy at the end relative to the start, same scale (negative = lost).
    pub energy_final: Option<f32>,
    /// Largest intrusion of the probe body into its wall (m).
    pub intrusion: Option<f32>,
    /// Some body left a region it must stay in (went through a wall, floor or slab).
    pub tunnelled: bool,
    /// Largest speed of any dynamic body over the run (m/s).
    pub max_speed: f32,
    /// `max_speed` went above the scene's bound.
    pub exploded: bool,
    /// A position or velocity became NaN or infinite.
    pub nan: bool,
    /// First time (s) the penetration fell below the scene's separation threshold.
    pub separation_time: Option<f32>,
    /// Mean measured swing period against the closed form, relative (period probe only).
    pub period_error: Option<f32>,
    /// Largest distance (rad) of a motorised hinge from its static equilibrium at the final
    /// poses (scenes with hold angles only).
    pub hold_error: Option<f32>,
    /// The engine returned an error (or panicked) and the run stopped.
    pub error: Option<String>,
}

impl Metrics {
    /// The value of one of the main metrics.
    pub fn value(&self, which: MainMetric) -> f32 {
        match which {
            MainMetric::Penetration => self.max_penetration,
            MainMetric::Drift => self.rest_drift,
            MainMetric::JointViolation => self.max_joint_violation,
            MainMetric::Intrusion => self.intrusion.unwrap_or(f32::NAN),
            MainMetric::MaxSpeed => self.max_speed,
            MainMetric::EnergyDrift => self.energy_drift.unwrap_or(f32::NAN),
            MainMetric::PeriodError => self.period_error.unwrap_or(f32::NAN),
            MainMetric::HoldError => self.hold_error.unwrap_or(f32::NAN),
            MainMetric::EnergyLoss => self.energy_final.map_or(f32::NAN, |e| -e),
        }
    }

    /// Anything that makes the run unusable: NaN, explosion, tunnelling or an engine error.
    pub fn failed(&self) -> bool {
        self.nan || self.exploded || self.tunnelled || self.error.is_some()
    }

    /// Short flag list, e.g. `NaN,exploded`, or empty.
    pub fn flags(&self) -> String {
        let mut f = Vec::new();
        if self.nan {
            f.push("NaN");
        }
        if self.exploded {
            f.push("exploded");
        }
        if self.tunnelled {
            f.push("tunnelled");
        }
        if self.error.is_some() {
            f.push("error");
        }
        f.join(",")
    }
}

/// Follows a run step by step and gathers its metrics.
pub struct Tracker<'a> {
    scene: &'a Scene,
    geo: &'a Geometry,
    start: Vec<glam::Vec3>,
    energy0: f64,
    /// Per joint: `q_A⁻¹ q_B` at the start.
    rest: Vec<glam::Quat>,
    /// The period probe's last x velocity and the times it crossed zero upward (s).
    last_vx: f32,
    crossings: Vec<f32>,
    m: Metrics,
}

fn finite(s: &BodyState) -> bool {
    s.position.is_finite()
        && s.rotation.is_finite()
        && s.linear_velocity.is_finite()
        && s.angular_velocity.is_finite()
}

impl<'a> Tracker<'a> {
    /// Starts tracking from the initial states (step 0).
    pub fn new(scene: &'a Scene, geo: &'a Geometry, initial: &[BodyState]) -> Self {
        let mut t = Tracker {
            scene,
            geo,
            start: initial.iter().map(|s| s.position).collect(),
            energy0: energy(scene, geo, initial),
            rest: scene
                .joints
                .iter()
                .map(|j| j.body_a.map_or(glam::Quat::IDENTITY, |a| initial[a].rotation).inverse() * initial[j.body_b].rotation)
                .collect(),
            last_vx: 0.0,
            crossings: Vec::new(),
            m: Metrics {
                energy_drift: scene.energy_scale.map(|_| 0.0),
                energy_final: scene.energy_scale.map(|_| 0.0),
                intrusion: scene.probe.as_ref().map(|_| 0.0),
                ..Metrics::default()
            },
        };
        t.observe(0, initial);
        t
    }

    /// Has the run gone NaN (no point in stepping on)?
    pub fn is_nan(&self) -> bool {
        self.m.nan
    }

    /// Records an engine error; the run stops there.
    pub fn engine_error(&mut self, message: String) {
        self.m.error = Some(message);
    }

    /// Looks at the states after `step` steps.
    pub fn observe(&mut self, step: usize, states: &[BodyState]) {
        let scene = self.scene;
        self.m.steps_run = step;
        if !states.iter().all(finite) {
            self.m.nan = true;
            return;
        }
        let second_half = step > scene.steps / 2;
        for (i, (b, s)) in scene.bodies.iter().zip(states).enumerate() {
            if !b.is_dynamic() {
                continue;
            }
            let speed = s.linear_velocity.length();
            self.m.max_speed = self.m.max_speed.max(speed);
            if b.rests {
                self.m.rest_drift = self.m.rest_drift.max(s.position.distance(self.start[i]));
                if second_half {
                    self.m.rest_jitter = self.m.rest_jitter.max(speed);
                }
            }
        }
        self.m.exploded |= self.m.max_speed > scene.explode_speed;
        for c in &scene.containment {
            let outside = |i: usize| (states[i].position - c.point).dot(c.normal) < 0.0;
            let hit = match &c.bodies {
                None => (0..states.len()).any(|i| scene.bodies[i].is_dynamic() && outside(i)),
                Some(list) => list.iter().any(|&i| outside(i)),
            };
            self.m.tunnelled |= hit;
        }
        if let Some(p) = &scene.probe {
            let depth = p.offset - (states[p.body].position - p.point).dot(p.normal);
            let v = self.m.intrusion.get_or_insert(0.0);
            *v = v.max(depth.max(0.0));
        }
        for v in joint_violations(scene, states) {
            self.m.max_joint_violation = self.m.max_joint_violation.max(v);
        }
        if let Some(p) = &scene.period {
            let vx = states[p.body].linear_velocity.x;
            if step > 0 && self.last_vx < 0.0 && vx >= 0.0 {
                // Linear interpolation of the crossing within the step.
                let t = (step as f32 - vx / (vx - self.last_vx)) * scene.dt;
                self.crossings.push(t);
            }
            self.last_vx = vx;
        }
        if let Some(scale) = scene.energy_scale {
            let rel = ((energy(scene, self.geo, states) - self.energy0) / scale as f64) as f32;
            self.m.energy_final = Some(rel);
            let d = self.m.energy_drift.get_or_insert(0.0);
            *d = d.max(rel.abs());
        }
        // `is_multiple_of` needs Rust 1.87; the workspace's rust-version is 1.85.
        #[allow(clippy::manual_is_multiple_of)]
        let sample = scene.penetration_every > 0 && step % scene.penetration_every == 0;
        if sample {
            let p = penetration(scene, self.geo, states);
            self.m.max_penetration_run = self.m.max_penetration_run.max(p.max);
            if let Some(threshold) = scene.separated_below {
                if self.m.separation_time.is_none() && p.max < threshold {
                    self.m.separation_time = Some(step as f32 * scene.dt);
                }
            }
        }
    }

    /// Final metrics from the last states.
    pub fn finish(mut self, states: &[BodyState]) -> Metrics {
        if !self.m.nan && states.iter().all(finite) {
            let p = penetration(self.scene, self.geo, states);
            self.m.max_penetration = p.max;
            self.m.mean_penetration = p.mean;
            self.m.max_penetration_run = self.m.max_penetration_run.max(p.max);
            if let Some(p) = &self.scene.period {
                self.m.period_error = Some(match (self.crossings.first(), self.crossings.last()) {
                    (Some(first), Some(last)) if self.crossings.len() >= 2 => {
                        let mean = (last - first) / (self.crossings.len() - 1) as f32;
                        (mean / p.expected - 1.0).abs()
                    }
                    _ => f32::NAN,
                });
            }
            if !self.scene.hold.is_empty() {
                let mut worst = 0.0f32;
                for (k, (j, &target)) in self.scene.joints.iter().zip(&self.scene.hold).enumerate() {
                    if let (JointKind::Hinge { axis, .. }, false) = (j.kind, target.is_nan()) {
                        let rot_a = j.body_a.map_or(glam::Quat::IDENTITY, |a| states[a].rotation);
                        let angle = hinge_angle(axis, self.rest[k], rot_a, states[j.body_b].rotation);
                        worst = worst.max((angle - target).abs());
                    }
                }
                self.m.hold_error = Some(worst);
            }
            let n = self.scene.joints.len();
            if n > 0 {
                self.m.mean_joint_violation =
                    joint_violations(self.scene, states).sum::<f32>() / n as f32;
            }
        } else {
            self.m.nan = true;
            self.m.max_penetration = f32::NAN;
            self.m.mean_penetration = f32::NAN;
        }
        self.m
    }
}
