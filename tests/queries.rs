//! Scene queries against closed forms and against a brute-force answer:
//! ray casts hit the nearest surface at the right distance with the right
//! normal, sphere casts stop where the sphere first touches, overlaps list
//! what contains a point or meets a box, and the tree follows the bodies as
//! they move, are added and are removed.

use tether::{BodyDesc, BodyHandle, CollisionFilter, QueryFilter, Quat, Shape, Vec3, World, WorldConfig};

const ALL: QueryFilter<'static> = QueryFilter { mask: u32::MAX, exclude: &[], exclude_sensors: false };

fn world() -> World {
    World::new(WorldConfig { gravity: Vec3::ZERO, ..WorldConfig::default() }).unwrap()
}

fn fixed(w: &mut World, shape: Shape, at: Vec3) -> BodyHandle {
    w.add_body(&BodyDesc::fixed(shape).position(at)).unwrap()
}

fn near(a: Vec3, b: Vec3) -> bool {
    (a - b).length() < 1e-4
}

#[test]
fn a_ray_hits_a_sphere_at_d_minus_r_with_the_outward_normal() {
    let mut w = world();
    let s = fixed(&mut w, Shape::Sphere { radius: 1.5 }, Vec3::new(3.0, 4.0, 0.0));
    // From the origin towards the centre: distance |c| − r = 5 − 1.5.
    let hit = w.cast_ray(Vec3::ZERO, Vec3::new(0.6, 0.8, 0.0) * 7.0, f32::INFINITY, &ALL).unwrap().unwrap();
    assert_eq!(hit.body, s);
    assert!((hit.distance - 3.5).abs() < 1e-5, "{}", hit.distance);
    assert!(near(hit.normal, Vec3::new(-0.6, -0.8, 0.0)));
    assert!(near(hit.point, Vec3::new(0.6, 0.8, 0.0) * 3.5));
    // Off-centre by b: distance = √(d² − b²)... along x at height y = 4 − 1.2 (b = 1.2 from the centre).
    let hit = w.cast_ray(Vec3::new(-10.0, 2.8, 0.0), Vec3::X, f32::INFINITY, &ALL).unwrap().unwrap();
    let expected = 13.0 - (1.5f32 * 1.5 - 1.2 * 1.2).sqrt();
    assert!((hit.distance - expected).abs() < 1e-4, "{} vs {expected}", hit.distance);
    let n = (hit.point - Vec3::new(3.0, 4.0, 0.0)) / 1.5;
    assert!(near(hit.normal, n));
    // Too short, pointing away, or beside it: a miss.
    assert_eq!(w.cast_ray(Vec3::ZERO, Vec3::new(0.6, 0.8, 0.0), 3.4, &ALL).unwrap(), None);
    assert_eq!(w.cast_ray(Vec3::ZERO, Vec3::new(-0.6, -0.8, 0.0), f32::INFINITY, &ALL).unwrap(), None);
    assert_eq!(w.cast_ray(Vec3::new(-10.0, 5.6, 0.0), Vec3::X, f32::INFINITY, &ALL).unwrap(), None);
}

#[test]
fn a_ray_hits_a_turned_box_on_its_face() {
    let mut w = world();
    // A 2 × 2 × 2 box turned 30° about z: its −x face has normal (−cos 30°, −sin 30°, 0) and lies
    // 1 from the centre; a ray along +x from (−5, 0, 0) meets it at x = −1/cos 30°.
    let angle = 30f32.to_radians();
    let b = w
        .add_body(&BodyDesc::fixed(Shape::Cuboid { half_extents: Vec3::ONE }).rotation(Quat::from_rotation_z(angle)))
        .unwrap();
    let hit = w.cast_ray(Vec3::new(-5.0, 0.0, 0.0), Vec3::X, f32::INFINITY, &ALL).unwrap().unwrap();
    assert_eq!(hit.body, b);
    assert!((hit.distance - (5.0 - 1.0 / angle.cos())).abs() < 1e-5, "{}", hit.distance);
    assert!(near(hit.normal, Vec3::new(-angle.cos(), -angle.sin(), 0.0)), "{:?}", hit.normal);
}

#[test]
fn a_ray_hits_a_plane_at_its_height_over_the_cosine() {
    let mut w = world();
    let n = Vec3::new(0.0, 1.0, 1.0).normalize();
    let p = fixed(&mut w, Shape::Plane { normal: n }, n * 2.0);
    let dir = Vec3::new(0.3, -1.0, -0.2).normalize();
    let origin = Vec3::new(1.0, 10.0, 3.0);
    let height = n.dot(origin) - 2.0;
    let hit = w.cast_ray(origin, dir, f32::INFINITY, &ALL).unwrap().unwrap();
    assert_eq!(hit.body, p);
    assert!((hit.distance - height / -n.dot(dir)).abs() < 1e-4);
    assert!(near(hit.normal, n));
    assert!((n.dot(hit.point) - 2.0).abs() < 1e-4, "the point is on the plane");
    // From below (inside the solid): distance 0, against the ray.
    let inside = w.cast_ray(Vec3::new(0.0, -5.0, 0.0), Vec3::Y, f32::INFINITY, &ALL).unwrap().unwrap();
    assert_eq!((inside.distance, inside.normal), (0.0, -Vec3::Y));
}

#[test]
fn the_nearest_of_several_is_hit_and_filters_choose_what_is_seen() {
    let mut w = world();
    let far = w.add_body(&BodyDesc::fixed(Shape::Sphere { radius: 0.5 }).position(Vec3::new(10.0, 0.0, 0.0)).filter(0b01, u32::MAX)).unwrap();
    let near_one = w.add_body(&BodyDesc::fixed(Shape::Sphere { radius: 0.5 }).position(Vec3::new(5.0, 0.0, 0.0)).filter(0b10, u32::MAX)).unwrap();
    let sensor = w.add_body(&BodyDesc::kinematic(Shape::Cuboid { half_extents: Vec3::splat(0.5) }).position(Vec3::new(2.0, 0.0, 0.0)).sensor(true)).unwrap();
    let cast = |f: &QueryFilter| w.cast_ray(Vec3::ZERO, Vec3::X, 100.0, f).unwrap().map(|h| (h.body, h.distance));
    assert_eq!(cast(&ALL), Some((sensor, 1.5)), "queries see sensors");
    assert_eq!(cast(&QueryFilter::new().exclude_sensors()), Some((near_one, 4.5)));
    assert_eq!(cast(&QueryFilter::new().exclude(&[sensor])), Some((near_one, 4.5)));
    assert_eq!(cast(&QueryFilter::new().exclude(&[sensor, near_one])), Some((far, 9.5)));
    assert_eq!(cast(&QueryFilter::new().exclude_sensors().mask(0b01)), Some((far, 9.5)));
    assert_eq!(cast(&QueryFilter::new().mask(0)), None);
    // The sensor's groups are every bit; change them and the mask leaves it out.
    w.set_collision_filter(sensor, CollisionFilter::new(0b100, u32::MAX)).unwrap();
    let f = QueryFilter::new().mask(0b11);
    assert_eq!(w.cast_ray(Vec3::ZERO, Vec3::X, 100.0, &f).unwrap().map(|h| h.body), Some(near_one));
}

#[test]
fn bad_rays_and_filters_are_refused() {
    let mut w = world();
    let b = fixed(&mut w, Shape::Sphere { radius: 1.0 }, Vec3::ZERO);
    for d in [Vec3::ZERO, Vec3::NAN, Vec3::new(f32::INFINITY, 0.0, 0.0)] {
        assert_eq!(w.cast_ray(Vec3::X * 5.0, d, 1.0, &ALL).unwrap_err().argument(), Some("direction"));
        assert_eq!(w.cast_sphere(Vec3::X * 5.0, 0.5, d, 1.0, &ALL).unwrap_err().argument(), Some("direction"));
    }
    assert_eq!(w.cast_ray(Vec3::NAN, Vec3::X, 1.0, &ALL).unwrap_err().argument(), Some("origin"));
    for m in [f32::NAN, -1.0] {
        assert_eq!(w.cast_ray(Vec3::ZERO, Vec3::X, m, &ALL).unwrap_err().argument(), Some("max_distance"));
    }
    assert_eq!(w.cast_sphere(Vec3::ZERO, 0.0, Vec3::X, 1.0, &ALL).unwrap_err().argument(), Some("radius"));
    assert_eq!(w.bodies_in_box(Vec3::ONE, Vec3::ZERO, &ALL).unwrap_err().argument(), Some("hi"));
    assert_eq!(w.bodies_at(Vec3::splat(f32::INFINITY), &ALL).unwrap_err().argument(), Some("point"));
    let mut out = Vec::new();
    let err = w.cast_rays(&[Vec3::ZERO, Vec3::ZERO], &[Vec3::X, Vec3::ZERO], 1.0, &ALL, &mut out).unwrap_err();
    assert_eq!(err.argument(), Some("directions"));
    assert!(err.to_string().contains("ray 1"), "{err}");
    assert!(w.cast_rays(&[Vec3::ZERO], &[], 1.0, &ALL, &mut out).is_err());
    w.remove_body(b).unwrap();
    assert_eq!(w.cast_ray(Vec3::ZERO, Vec3::X, 1.0, &QueryFilter::new().exclude(&[b])), Err(tether::Error::StaleBody(b)));
}

#[test]
fn a_sphere_cast_stops_where_the_sphere_first_touches() {
    let mut w = world();
    let ball = fixed(&mut w, Shape::Sphere { radius: 1.0 }, Vec3::new(10.0, 0.0, 0.0));
    let floor = fixed(&mut w, Shape::Plane { normal: Vec3::Y }, Vec3::new(0.0, -3.0, 0.0));
    // Head on: the centres meet at 1 + 0.5, after 10 − 1.5.
    let hit = w.cast_sphere(Vec3::ZERO, 0.5, Vec3::X, f32::INFINITY, &ALL).unwrap().unwrap();
    assert_eq!(hit.body, ball);
    assert!((hit.distance - 8.5).abs() < 1e-3, "{}", hit.distance);
    assert!(near(hit.point, Vec3::new(9.0, 0.0, 0.0)) || (hit.point - Vec3::new(9.0, 0.0, 0.0)).length() < 1e-3, "{:?}", hit.point);
    assert!((hit.normal - (-Vec3::X)).length() < 1e-3);
    // Grazing at offset 1.2 < 1.5: touches where |c(t) − C| = 1.5.
    let hit = w.cast_sphere(Vec3::new(0.0, 1.2, 0.0), 0.5, Vec3::X, f32::INFINITY, &ALL).unwrap().unwrap();
    assert!((hit.distance - (10.0 - (1.5f32 * 1.5 - 1.2 * 1.2).sqrt())).abs() < 1e-3, "{}", hit.distance);
    // Down onto the floor at 45°: the centre stops 0.5 above the plane.
    let dir = Vec3::new(1.0, -1.0, 0.0).normalize();
    let hit = w.cast_sphere(Vec3::new(-20.0, 0.0, 0.0), 0.5, dir, f32::INFINITY, &ALL).unwrap().unwrap();
    assert_eq!(hit.body, floor);
    assert!((hit.distance - 2.5 * 2f32.sqrt()).abs() < 1e-4);
    assert!(near(hit.normal, Vec3::Y) && (hit.point.y + 3.0).abs() < 1e-4);
    // Starting in overlap: distance 0.
    let hit = w.cast_sphere(Vec3::new(10.5, 0.0, 0.0), 0.5, Vec3::Y, f32::INFINITY, &ALL).unwrap().unwrap();
    assert_eq!((hit.body, hit.distance), (ball, 0.0));
    // A ray (no radius) would pass where the sphere touches.
    assert_eq!(w.cast_ray(Vec3::new(0.0, 1.2, 0.0), Vec3::X, f32::INFINITY, &ALL).unwrap().map(|h| h.body), None);
}

#[test]
fn overlap_queries_list_what_contains_a_point_or_meets_a_box_in_add_order() {
    let mut w = world();
    let floor = fixed(&mut w, Shape::Plane { normal: Vec3::Y }, Vec3::ZERO);
    let a = fixed(&mut w, Shape::Cuboid { half_extents: Vec3::new(1.0, 0.5, 1.0) }, Vec3::new(0.0, 0.5, 0.0));
    let b = fixed(&mut w, Shape::Sphere { radius: 1.0 }, Vec3::new(1.5, 0.5, 0.0));
    let c = fixed(&mut w, Shape::Capsule { radius: 0.2, half_height: 1.0 }, Vec3::new(10.0, 2.0, 0.0));
    assert_eq!(w.bodies_at(Vec3::new(0.8, 0.4, 0.0), &ALL).unwrap(), vec![a, b]);
    assert_eq!(w.bodies_at(Vec3::new(0.2, -0.1, 0.0), &ALL).unwrap(), vec![floor]);
    assert_eq!(w.bodies_at(Vec3::new(10.0, 2.9, 0.0), &ALL).unwrap(), vec![c]);
    assert_eq!(w.bodies_at(Vec3::new(10.3, 2.0, 0.0), &ALL).unwrap(), vec![], "beside the capsule");
    assert_eq!(w.bodies_at(Vec3::new(0.8, 0.4, 0.0), &QueryFilter::new().exclude(&[a])).unwrap(), vec![b]);
    assert_eq!(w.bodies_in_box(Vec3::new(0.9, 1.2, -0.1), Vec3::new(1.1, 1.4, 0.1), &ALL).unwrap(), vec![b]);
    assert_eq!(w.bodies_in_box(Vec3::new(-5.0, 0.2, -5.0), Vec3::new(5.0, 5.0, 5.0), &ALL).unwrap(), vec![a, b]);
    assert_eq!(w.bodies_in_box(Vec3::new(-5.0, -1.0, -5.0), Vec3::new(20.0, 5.0, 5.0), &ALL).unwrap(), vec![floor, a, b, c]);
    // Boxes, not shapes: the sphere's box corner near (2.4, 1.4) is outside the sphere.
    assert_eq!(w.bodies_in_box(Vec3::new(2.35, 1.35, 0.0), Vec3::new(2.45, 1.45, 0.0), &ALL).unwrap(), vec![b]);
    assert_eq!(w.bodies_at(Vec3::new(2.4, 1.4, 0.0), &ALL).unwrap(), vec![]);
}

/// Analytic ray–sphere and ray–box (slab) distances for the brute force.
fn ray_sphere(o: Vec3, d: Vec3, c: Vec3, r: f32) -> Option<f32> {
    let oc = o - c;
    let b = oc.dot(d);
    let q = oc.length_squared() - r * r;
    if q <= 0.0 {
        return Some(0.0);
    }
    let disc = b * b - q;
    (disc >= 0.0 && b < 0.0).then(|| -b - disc.sqrt())
}

fn ray_box(o: Vec3, d: Vec3, c: Vec3, h: Vec3) -> Option<f32> {
    let (lo, hi) = (c - h, c + h);
    let mut t0 = 0.0f32;
    let mut t1 = f32::INFINITY;
    for k in 0..3 {
        if d[k].abs() < 1e-12 {
            if o[k] < lo[k] || o[k] > hi[k] {
                return None;
            }
        } else {
            let (a, b) = ((lo[k] - o[k]) / d[k], (hi[k] - o[k]) / d[k]);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
    }
    (t0 <= t1).then_some(t0)
}

/// A small deterministic generator.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
    fn vec(&mut self, s: f32) -> Vec3 {
        Vec3::new(self.next() - 0.5, self.next() - 0.5, self.next() - 0.5) * 2.0 * s
    }
}

#[test]
fn rays_agree_with_a_brute_force_scan_while_bodies_move_come_and_go() {
    let mut w = World::new(WorldConfig { gravity: Vec3::new(0.0, -2.0, 0.0), ..WorldConfig::default() }).unwrap();
    let mut rng = Lcg(7);
    #[derive(Clone, Copy)]
    enum Kind {
        Ball(f32),
        Block(Vec3),
    }
    let mut bodies: Vec<(BodyHandle, Kind)> = Vec::new();
    let add = |w: &mut World, rng: &mut Lcg| {
        let at = rng.vec(20.0);
        let v = rng.vec(3.0);
        if rng.next() < 0.5 {
            let r = 0.2 + rng.next();
            (w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: r }).position(at).linear_velocity(v)).unwrap(), Kind::Ball(r))
        } else {
            let h = Vec3::new(0.2 + rng.next(), 0.2 + rng.next(), 0.2 + rng.next());
            // Boxes keep their axes (no spin): the slab test is exact.
            (w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: h }).position(at).linear_velocity(v)).unwrap(), Kind::Block(h))
        }
    };
    for _ in 0..200 {
        let b = add(&mut w, &mut rng);
        bodies.push(b);
    }
    let mut checked = 0;
    for round in 0..6 {
        for _ in 0..100 {
            // Most rays aim near a body, the rest anywhere.
            let o = rng.vec(30.0);
            let k = (rng.next() * bodies.len() as f32) as usize % bodies.len();
            let aim = w.body(bodies[k].0).unwrap().position + rng.vec(1.5);
            let d = if rng.next() < 0.8 { (aim - o).normalize() } else { rng.vec(1.0).normalize() };
            let got = w.cast_ray(o, d, 60.0, &ALL).unwrap();
            let mut best: Option<(f32, BodyHandle)> = None;
            for &(h, kind) in &bodies {
                let c = w.body(h).unwrap().position;
                let t = match kind {
                    Kind::Ball(r) => ray_sphere(o, d, c, r),
                    Kind::Block(hh) => {
                        // Bodies that touched may have turned: test those by the engine itself.
                        if w.body(h).unwrap().rotation.angle_between(Quat::IDENTITY) > 1e-4 {
                            continue;
                        }
                        ray_box(o, d, c, hh)
                    }
                };
                if let Some(t) = t.filter(|&t| t <= 60.0) {
                    if best.is_none_or(|(bt, _)| t < bt) {
                        best = Some((t, h));
                    }
                }
            }
            match (got, best) {
                (None, None) => {}
                (Some(hit), Some((t, h))) => {
                    if hit.body == h {
                        // f32 at up to 60 m, and grazing hits amplify it.
                        assert!((hit.distance - t).abs() < 1e-3 + 2e-4 * t, "round {round}: {} vs {t}", hit.distance);
                        checked += 1;
                    } else {
                        // The engine found something nearer: a turned box the scan skipped.
                        assert!(hit.distance <= t + 1e-3 + 2e-4 * t, "round {round}: missed the nearer body");
                    }
                }
                (Some(hit), None) => {
                    let turned = bodies.iter().any(|&(h, _)| h == hit.body && w.body(h).unwrap().rotation.angle_between(Quat::IDENTITY) > 1e-4);
                    assert!(turned, "round {round}: a hit where the scan found none: {hit:?}");
                }
                (None, Some((t, h))) => panic!("round {round}: missed {h:?} at {t}"),
            }
        }
        // Move everything, remove some, add some.
        for _ in 0..20 {
            w.step(1.0 / 30.0).unwrap();
        }
        for _ in 0..15 {
            let k = (rng.next() * bodies.len() as f32) as usize % bodies.len();
            let (h, _) = bodies.swap_remove(k);
            w.remove_body(h).unwrap();
        }
        for _ in 0..15 {
            let b = add(&mut w, &mut rng);
            bodies.push(b);
        }
        let (h, _) = bodies[0];
        w.set_position(h, rng.vec(5.0)).unwrap();
    }
    assert!(checked > 150, "only {checked} rays hit a body both ways");
}

#[test]
fn a_batch_of_rays_answers_as_single_rays_do() {
    let mut w = world();
    let mut rng = Lcg(3);
    for _ in 0..50 {
        let at = rng.vec(10.0);
        w.add_body(&BodyDesc::fixed(Shape::Sphere { radius: 0.5 + rng.next() }).position(at)).unwrap();
    }
    let origins: Vec<Vec3> = (0..300).map(|_| rng.vec(15.0)).collect();
    let dirs: Vec<Vec3> = (0..300).map(|_| rng.vec(1.0)).collect();
    let mut out = Vec::new();
    w.cast_rays(&origins, &dirs, 40.0, &ALL, &mut out).unwrap();
    assert_eq!(out.len(), 300);
    for i in 0..300 {
        assert_eq!(out[i], w.cast_ray(origins[i], dirs[i], 40.0, &ALL).unwrap(), "ray {i}");
    }
    assert!(out.iter().filter(|h| h.is_some()).count() > 30);
}

#[test]
fn equal_distances_go_to_the_body_added_first() {
    let mut w = world();
    let first = fixed(&mut w, Shape::Sphere { radius: 1.0 }, Vec3::new(5.0, 0.0, 0.0));
    let second = fixed(&mut w, Shape::Sphere { radius: 1.0 }, Vec3::new(5.0, 0.0, 0.0));
    for _ in 0..3 {
        assert_eq!(w.cast_ray(Vec3::ZERO, Vec3::X, 10.0, &ALL).unwrap().unwrap().body, first);
        assert_eq!(w.bodies_at(Vec3::new(5.0, 0.0, 0.0), &ALL).unwrap(), vec![first, second]);
        // A restored copy builds its tree afresh and answers the same.
        w = World::restore(&w.snapshot()).unwrap();
    }
}

#[test]
fn small_worlds_are_queried_as_large_ones() {
    // The tree is built by the first query: with none, one, two or three bodies, in slots
    // other than the first (a plane and a removed body hold those).
    for n in 0..4 {
        let mut w = world();
        fixed(&mut w, Shape::Plane { normal: Vec3::Y }, Vec3::new(0.0, -10.0, 0.0));
        let gone = fixed(&mut w, Shape::Sphere { radius: 1.0 }, Vec3::ZERO);
        w.remove_body(gone).unwrap();
        let balls: Vec<BodyHandle> = (0..n).map(|i| fixed(&mut w, Shape::Sphere { radius: 0.5 }, Vec3::new(3.0 * (i + 1) as f32, 0.0, 0.0))).collect();
        let hit = w.cast_ray(Vec3::ZERO, Vec3::X, f32::INFINITY, &ALL).unwrap();
        assert_eq!(hit.map(|h| h.body), balls.first().copied(), "{n} balls");
        for (i, &b) in balls.iter().enumerate() {
            assert_eq!(w.bodies_at(Vec3::new(3.0 * (i + 1) as f32, 0.0, 0.0), &ALL).unwrap(), vec![b]);
        }
    }
}
