//! The seed's analytic collision tests, checked against its formulas, and
//! the contact data a world reports for the same configurations.

use tether::collide::{aabb_overlap, sphere_plane, sphere_sphere};
use tether::{BodyDesc, Shape, Vec3, World, WorldConfig};

/// A small deterministic generator (xorshift64*), enough for test inputs.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 40) as f32) / (1u64 << 24) as f32
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.next()
    }
    fn vec(&mut self, lo: f32, hi: f32) -> Vec3 {
        Vec3::new(self.range(lo, hi), self.range(lo, hi), self.range(lo, hi))
    }
}

fn close(a: Vec3, b: Vec3, tol: f32) -> bool {
    (a - b).length() <= tol
}

/// p = r1 + r2 − d, N = (S2 − S1)/d, P = S2 − N(r2 − p), on random pairs.
#[test]
fn sphere_sphere_matches_seed_formulas() {
    let mut rng = Rng(7);
    let mut hits = 0;
    for _ in 0..2000 {
        let (s1, s2) = (rng.vec(-2.0, 2.0), rng.vec(-2.0, 2.0));
        let (r1, r2) = (rng.range(0.1, 1.5), rng.range(0.1, 1.5));
        let d = (s2 - s1).length();
        match sphere_sphere(s1, r1, s2, r2, 0.0) {
            Some(c) => {
                hits += 1;
                assert!(d < r1 + r2);
                let n = (s2 - s1) / d;
                let p = r1 + r2 - d;
                assert!((c.depth - p).abs() < 1e-5);
                assert!(close(c.normal, n, 1e-5));
                assert!(close(c.point, s2 - n * (r2 - p), 1e-5));
                // P lies on sphere 1's surface, and P − N p on sphere 2's.
                assert!(((c.point - s1).length() - r1).abs() < 1e-4);
                assert!(((c.point - c.normal * c.depth - s2).length() - r2).abs() < 1e-4);
            }
            None => assert!(d >= r1 + r2),
        }
    }
    assert!(hits > 200 && hits < 1800, "the sample must exercise both outcomes ({hits} hits)");
}

/// p = r − (N·S − D), P = S − N(r − p), on random planes and spheres.
#[test]
fn sphere_plane_matches_seed_formulas() {
    let mut rng = Rng(11);
    let mut hits = 0;
    for _ in 0..2000 {
        let n = rng.vec(-1.0, 1.0).normalize();
        let d = rng.range(-1.0, 1.0);
        let s = rng.vec(-2.0, 2.0);
        let r = rng.range(0.1, 1.0);
        match sphere_plane(s, r, n, d, 0.0) {
            Some(c) => {
                hits += 1;
                assert!(n.dot(s) - d < r);
                let p = r - (n.dot(s) - d);
                assert!((c.depth - p).abs() < 1e-5);
                assert_eq!(c.normal, n);
                assert!(close(c.point, s - n * (r - p), 1e-5));
                // P is on the plane.
                assert!((n.dot(c.point) - d).abs() < 1e-4);
            }
            None => assert!(n.dot(s) - d >= r),
        }
    }
    assert!(hits > 500, "{hits} hits");
}

/// The seed's centre/half-extent test against a brute-force check in
/// min/max form: two boxes overlap iff their intersection box is non-empty.
#[test]
fn aabb_test_agrees_with_brute_force() {
    let mut rng = Rng(3);
    let (mut yes, mut no) = (0, 0);
    for _ in 0..20_000 {
        let (ca, cb) = (rng.vec(-3.0, 3.0), rng.vec(-3.0, 3.0));
        let (ha, hb) = (rng.vec(0.05, 2.0), rng.vec(0.05, 2.0));
        let lo = (ca - ha).max(cb - hb);
        let hi = (ca + ha).min(cb + hb);
        let brute = lo.x < hi.x && lo.y < hi.y && lo.z < hi.z;
        assert_eq!(aabb_overlap(ca, ha, cb, hb), brute, "{ca} {ha} {cb} {hb}");
        if brute {
            yes += 1
        } else {
            no += 1
        }
    }
    assert!(yes > 1000 && no > 1000, "{yes} overlapping, {no} apart");
}

/// A world reports the seed's contact data for a sphere–sphere and a
/// sphere–plane configuration (before any step moves them).
#[test]
fn world_contacts_carry_seed_data() {
    let config = WorldConfig { gravity: Vec3::ZERO, ..WorldConfig::default() };
    let mut world = World::new(config).unwrap();
    let plane = world.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    let s1 = world
        .add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).position(Vec3::new(0.0, 0.45, 0.0)))
        .unwrap();
    let s2 = world
        .add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.3 }).position(Vec3::new(0.7, 0.45, 0.0)))
        .unwrap();
    world.step(1e-4).unwrap();
    let contacts = world.contacts();
    let find = |a, b| contacts.iter().find(|c| c.body_a == a && c.body_b == b).copied();
    let pc = find(plane, s1).expect("plane–sphere contact, the plane as body A");
    assert!((pc.depth - 0.05).abs() < 1e-5, "{pc:?}");
    assert!(close(pc.normal, Vec3::Y, 1e-6));
    assert!(close(pc.point, Vec3::ZERO, 1e-5));
    let sc = find(s1, s2).expect("sphere–sphere contact");
    assert!((sc.depth - 0.1).abs() < 1e-5, "{sc:?}");
    assert!(close(sc.normal, Vec3::X, 1e-6));
    assert!(close(sc.point, Vec3::new(0.5, 0.45, 0.0), 1e-5));
}

/// The narrow phase keeps, from step to step, what shows a pair of convex
/// shapes apart (a separating axis, a face of a box, an empty region of a
/// mesh) and skips parry for it while that still holds. Those shortcuts
/// must find exactly what a full search finds: a world restored from its
/// snapshot has none of them, so a world restored every step must step bit
/// for bit as the one that keeps them. Capsules, boxes, balls and a hull,
/// thrown into a heap on a mesh floor, pass near each other without
/// touching in many pairs.
#[test]
fn kept_separations_find_what_a_full_search_finds() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let floor: Vec<Vec3> = [(-4.0, -4.0), (4.0, -4.0), (4.0, 4.0), (-4.0, 4.0)].iter().map(|&(x, z)| Vec3::new(x, 0.0, z)).collect();
    w.add_body(&BodyDesc::fixed(Shape::TriMesh { vertices: floor, triangles: vec![[0, 2, 1], [0, 3, 2]], two_sided: true })).unwrap();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let hull = vec![Vec3::new(0.2, 0.0, 0.0), Vec3::new(-0.1, 0.15, 0.0), Vec3::new(-0.1, -0.15, 0.1), Vec3::new(0.0, 0.0, -0.2), Vec3::new(0.05, 0.1, 0.15)];
    for k in 0..40 {
        let shape = match k % 4 {
            0 => Shape::Capsule { radius: 0.08, half_height: 0.2 },
            1 => Shape::Cuboid { half_extents: Vec3::new(0.2, 0.1, 0.15) },
            2 => Shape::Sphere { radius: 0.12 },
            _ => Shape::ConvexHull { points: hull.clone() },
        };
        let at = Vec3::new(rng.range(-1.0, 1.0), 0.4 + 0.25 * k as f32, rng.range(-1.0, 1.0));
        let turn = tether::Quat::from_scaled_axis(rng.vec(-2.0, 2.0));
        let spin = rng.vec(-3.0, 3.0);
        w.add_body(&BodyDesc::dynamic(shape).position(at).rotation(turn).angular_velocity(spin)).unwrap();
    }
    let mut restored = World::restore(&w.snapshot()).unwrap();
    let mut apart = 0;
    for i in 0..240 {
        w.step(1.0 / 60.0).unwrap();
        restored.step(1.0 / 60.0).unwrap();
        assert_eq!(w.snapshot(), restored.snapshot(), "step {i}");
        // Candidate pairs the narrow phase found no point for.
        apart += w.stats().pairs.saturating_sub(w.stats().manifolds);
        restored = World::restore(&restored.snapshot()).unwrap();
    }
    assert!(apart > 2000, "the heap had few pairs near but apart ({apart}): the test tests nothing");
}
