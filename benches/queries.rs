//! Scene queries: 10,000 rays against 10,000 bodies, tether and rapier's query pipeline side
//! by side, on the same bodies and the same rays.
//!
//! The bodies (half balls, half turned boxes, 0.2–1 m) are scattered through a 200 × 40 ×
//! 200 m block with a ground plane under it; the rays start at random points of the block
//! and go in random directions, up to 100 m, like a lidar sweep through a cluttered scene.
//! Both engines return the nearest hit with its normal: tether by one `World::cast_rays`
//! call, rapier by `QueryPipeline::cast_ray_and_get_normal` per ray. Each engine's tree is
//! built before timing (rapier's by a second of steps, tether's by a first query). The setup checks
//! that both find the same bodies at the same distances. Run with `cargo bench --bench queries`.

use criterion::{criterion_group, criterion_main, Criterion};
use rapier3d::prelude as rp;
use std::time::Duration;
use tether::{BodyDesc, QueryFilter, Quat, Shape, Vec3, World, WorldConfig};

const BODIES: usize = 10_000;
const RAYS: usize = 10_000;
const MAX_DISTANCE: f32 = 100.0;

/// A small deterministic generator.
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next()
    }
}

#[derive(Clone, Copy)]
enum Kind {
    Ball(f32),
    Block(Vec3),
}

struct Scene {
    bodies: Vec<(Kind, Vec3, Quat)>,
    origins: Vec<Vec3>,
    directions: Vec<Vec3>,
}

fn scene() -> Scene {
    let mut rng = Lcg(2024);
    let point = |rng: &mut Lcg| Vec3::new(rng.range(-100.0, 100.0), rng.range(0.0, 40.0), rng.range(-100.0, 100.0));
    let bodies = (0..BODIES)
        .map(|i| {
            let at = point(&mut rng);
            let q = Quat::from_euler(glam::EulerRot::XYZ, rng.range(0.0, 6.3), rng.range(0.0, 6.3), rng.range(0.0, 6.3));
            let kind = if i % 2 == 0 {
                Kind::Ball(rng.range(0.2, 1.0))
            } else {
                Kind::Block(Vec3::new(rng.range(0.1, 0.5), rng.range(0.1, 0.5), rng.range(0.1, 0.5)))
            };
            (kind, at, q)
        })
        .collect();
    let origins = (0..RAYS).map(|_| point(&mut rng)).collect();
    let directions = (0..RAYS)
        .map(|_| {
            let z = rng.range(-1.0, 1.0);
            let phi = rng.range(0.0, std::f32::consts::TAU);
            let r = (1.0 - z * z).sqrt();
            Vec3::new(r * phi.cos(), z, r * phi.sin())
        })
        .collect();
    Scene { bodies, origins, directions }
}

fn tether_world(s: &Scene) -> World {
    let mut w = World::new(WorldConfig::default()).expect("default settings");
    w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).expect("a plane");
    for &(kind, at, q) in &s.bodies {
        let shape = match kind {
            Kind::Ball(radius) => Shape::Sphere { radius },
            Kind::Block(half_extents) => Shape::Cuboid { half_extents },
        };
        w.add_body(&BodyDesc::fixed(shape).position(at).rotation(q)).expect("a body");
    }
    w
}

fn rapier_world(s: &Scene) -> rp::PhysicsWorld {
    let mut w = rp::PhysicsWorld::new();
    w.insert(rp::RigidBodyBuilder::fixed(), rp::ColliderBuilder::new(rp::SharedShape::halfspace(Vec3::Y)));
    for &(kind, at, q) in &s.bodies {
        let shape = match kind {
            Kind::Ball(r) => rp::SharedShape::ball(r),
            Kind::Block(h) => rp::SharedShape::cuboid(h.x, h.y, h.z),
        };
        w.insert(rp::RigidBodyBuilder::fixed().pose(rp::Pose::from_parts(at, q)), rp::ColliderBuilder::new(shape));
    }
    // A step puts every collider into the broad phase's tree, which the queries use; a
    // second of steps lets its incremental optimiser work on it.
    for _ in 0..60 {
        w.step();
    }
    w
}

fn tether_rays(w: &World, s: &Scene, out: &mut Vec<Option<tether::RayHit>>) -> usize {
    w.cast_rays(&s.origins, &s.directions, MAX_DISTANCE, &QueryFilter::default(), out).expect("valid rays");
    out.iter().filter(|h| h.is_some()).count()
}

fn rapier_rays(w: &rp::PhysicsWorld, s: &Scene, out: &mut Vec<Option<(rp::ColliderHandle, f32, Vec3)>>) -> usize {
    out.clear();
    let q = w.query_pipeline();
    for (&o, &d) in s.origins.iter().zip(&s.directions) {
        let ray = rp::Ray::new(o, d);
        out.push(q.cast_ray_and_get_normal(&ray, MAX_DISTANCE, true).map(|(h, i)| (h, i.time_of_impact, i.normal)));
    }
    out.iter().filter(|h| h.is_some()).count()
}

fn query_benches(c: &mut Criterion) {
    let s = scene();
    let tw = tether_world(&s);
    let rw = rapier_world(&s);
    let mut th = Vec::new();
    let mut rh = Vec::new();
    let hits = tether_rays(&tw, &s, &mut th);
    let rapier_hits = rapier_rays(&rw, &s, &mut rh);
    // Both engines see the same scene: the same hits at the same distances.
    assert_eq!(hits, rapier_hits, "tether and rapier disagree on which rays hit");
    let mut worst = 0.0f32;
    for (t, r) in th.iter().zip(&rh) {
        if let (Some(t), Some((h, toi, _))) = (t, r) {
            assert_eq!(t.body.index(), h.0.into_raw_parts().0, "the same body is hit");
            worst = worst.max((t.distance - toi).abs());
        }
    }
    // f32 at up to 100 m: both engines' grazing hits on small balls are off by about a
    // millimetre from the exact distance (each turns the ray into the shape's frame).
    assert!(worst < 2e-2, "distances differ by up to {worst} m");
    println!("{RAYS} rays against {BODIES} bodies: {hits} hit (both engines), distances agree within {worst:.1e} m");

    let mut group = c.benchmark_group("rays_10000_bodies_10000");
    group.bench_function("tether", |b| b.iter(|| tether_rays(&tw, &s, &mut th)));
    group.bench_function("rapier", |b| b.iter(|| rapier_rays(&rw, &s, &mut rh)));
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(4));
    targets = query_benches
}
criterion_main!(benches);
