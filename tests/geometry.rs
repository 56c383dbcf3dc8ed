//! Static geometry: triangle meshes and heightfields. Balls roll across
//! triangle seams without bumps and down tessellated slopes at the closed-form
//! rate, rest on terrain at the height its data gives, boxes, capsules and
//! hulls settle on a mesh as on a plane, kinematic meshes carry what rests on
//! them, and bad meshes and heightfields are refused with nothing changed.

use tether::{BodyDesc, BodyHandle, BodyKind, Quat, Shape, Vec3, World, WorldConfig};

const DT: f32 = 1.0 / 60.0;
const G: f32 = 9.81;

/// A flat square grid mesh in the x–z plane at y = 0: `n × n` quads of
/// `cell` metres, two triangles each, wound counter-clockwise seen from
/// above. `soup` repeats every triangle's vertices (no shared indices), as a
/// mesh exported triangle by triangle does.
fn grid(n: u32, cell: f32, soup: bool) -> Shape {
    let half = n as f32 * cell / 2.0;
    let at = |i: u32, j: u32| Vec3::new(i as f32 * cell - half, 0.0, j as f32 * cell - half);
    let index = |i: u32, j: u32| i * (n + 1) + j;
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    if !soup {
        for i in 0..=n {
            for j in 0..=n {
                vertices.push(at(i, j));
            }
        }
    }
    for i in 0..n {
        for j in 0..n {
            // Counter-clockwise seen from +y.
            for tri in [[(i, j), (i, j + 1), (i + 1, j + 1)], [(i, j), (i + 1, j + 1), (i + 1, j)]] {
                if soup {
                    let base = vertices.len() as u32;
                    vertices.extend(tri.iter().map(|&(a, b)| at(a, b)));
                    triangles.push([base, base + 1, base + 2]);
                } else {
                    triangles.push(tri.map(|(a, b)| index(a, b)));
                }
            }
        }
    }
    Shape::TriMesh { vertices, triangles, two_sided: true }
}

/// A heightfield over `size × size` metres with `n × n` grid points whose
/// surface is `y = f(x, z)` at every grid point (scale.y = 1).
fn terrain(n: usize, size: f32, f: impl Fn(f32, f32) -> f32) -> Shape {
    let coord = |k: usize| (k as f32 / (n - 1) as f32 - 0.5) * size;
    let mut heights = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            heights.push(f(coord(j), coord(i)));
        }
    }
    Shape::HeightField { heights, rows: n, cols: n, scale: Vec3::new(size, 1.0, size) }
}

fn world_with(ground: &BodyDesc) -> World {
    // Sleeping off: these measure rest heights to 0.1 mm, and a ball slower
    // than the sleep speed may sleep before it has sunk its slop.
    let mut w = World::new(WorldConfig { sleeping: false, ..WorldConfig::default() }).unwrap();
    w.add_body(ground).unwrap();
    w
}

fn steps(w: &mut World, n: usize) {
    for _ in 0..n {
        w.step(DT).unwrap();
    }
}

/// What a ball of radius `r` rolling over flat ground did: the largest
/// |vertical velocity| and |height − rest height| while rolling, and where
/// it ended.
#[derive(Debug)]
struct Roll {
    max_vy: f32,
    max_dy: f32,
    end: Vec3,
}

/// Lets a ball of radius `r` settle on `ground` (flat, top at y = 0) for a
/// second, then sets it rolling without slipping at `speed` along `dir` for
/// a second.
fn roll(ground: &BodyDesc, r: f32, dir: Vec3, speed: f32) -> Roll {
    let mut w = world_with(ground);
    // Off every grid line, so the ball crosses edges and diagonals.
    let start = -dir * 4.0 + Vec3::new(0.013, r, 0.027);
    let ball = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: r }).position(start)).unwrap();
    steps(&mut w, 60);
    let rest = w.body(ball).unwrap().position.y;
    // The contact point's velocity v + ω × (−r ŷ) is zero for ω = (ŷ × v) / r.
    let v = dir * speed;
    w.set_linear_velocity(ball, v).unwrap();
    w.set_angular_velocity(ball, Vec3::Y.cross(v) / r).unwrap();
    let mut out = Roll { max_vy: 0.0, max_dy: 0.0, end: Vec3::ZERO };
    for _ in 0..60 {
        w.step(DT).unwrap();
        let s = w.body(ball).unwrap();
        out.max_vy = out.max_vy.max(s.linear_velocity.y.abs());
        out.max_dy = out.max_dy.max((s.position.y - rest).abs());
        out.end = s.position;
    }
    out
}

/// The test: a ball rolling across the edges between triangles gets
/// no vertical velocity. Measured with parry's internal-edge fixing off (the
/// same meshes, contacts from each triangle as a lone triangle): a 0.25 m
/// ball rolling at 2 m/s over 1 m cells jumped at up to 0.47 m/s, at 6 m/s
/// up to 2.7 m/s (it left the ground by up to 0.39 m). With it, the largest
/// vertical speed is 2e-7 m/s and the ball rolls exactly as on a plane.
#[test]
fn a_ball_rolls_across_mesh_seams_without_a_vertical_velocity_jump() {
    let r = 0.25;
    let plane = BodyDesc::fixed(Shape::Plane { normal: Vec3::Y });
    let grounds = [
        ("mesh of 1 m cells", BodyDesc::fixed(grid(8, 1.0, false))),
        ("triangle soup of 1 m cells", BodyDesc::fixed(grid(8, 1.0, true))),
        ("mesh of 0.25 m cells", BodyDesc::fixed(grid(32, 0.25, false))),
        ("one-sided mesh", BodyDesc::fixed(match grid(8, 1.0, false) {
            Shape::TriMesh { vertices, triangles, .. } => Shape::TriMesh { vertices, triangles, two_sided: false },
            _ => unreachable!(),
        })),
        ("flat heightfield", BodyDesc::fixed(terrain(17, 8.0, |_, _| 0.0))),
    ];
    for dir in [Vec3::X, Vec3::new(1.0, 0.0, 1.0).normalize(), Vec3::new(1.0, 0.0, 0.3).normalize()] {
        for speed in [0.5, 2.0, 6.0] {
            let reference = roll(&plane, r, dir, speed);
            for (name, ground) in &grounds {
                let got = roll(ground, r, dir, speed);
                let what = format!("{name}, rolling along {dir} at {speed} m/s: {got:?} (on a plane: {reference:?})");
                assert!(got.max_vy < 1e-4, "vertical velocity jump: {what}");
                assert!(got.max_dy < 1e-4, "the ball left its rest height: {what}");
                assert!(got.end.distance(reference.end) < 1e-3, "it rolled differently from on a plane: {what}");
            }
        }
    }
}

/// A ball on a tessellated incline (a heightfield and a mesh, both exactly
/// planar) rolls down at the rate of a solid ball rolling without slipping,
/// a = (5/7) g sin θ, with no velocity into or out of the slope.
#[test]
fn a_ball_rolls_down_a_tessellated_slope_at_five_sevenths_g_sin_theta() {
    let slope = 0.2f32; // rise over run along x
    let theta = slope.atan();
    let expected = 5.0 / 7.0 * G * theta.sin();
    let field = terrain(41, 40.0, |x, _| -slope * x);
    let mesh = {
        let Shape::TriMesh { mut vertices, triangles, .. } = grid(20, 2.0, false) else { unreachable!() };
        for v in &mut vertices {
            v.y = -slope * v.x;
        }
        Shape::TriMesh { vertices, triangles, two_sided: true }
    };
    let normal = Vec3::new(slope, 1.0, 0.0).normalize();
    for (name, shape) in [("heightfield", field), ("mesh", mesh)] {
        let r = 0.3;
        let mut w = world_with(&BodyDesc::fixed(shape));
        // Start on the surface near the top, a little off the grid lines.
        let on_surface = Vec3::new(-15.0, 15.0 * slope, 0.37) + normal * r;
        let ball = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: r }).position(on_surface)).unwrap();
        steps(&mut w, 30);
        let v0 = w.body(ball).unwrap().linear_velocity;
        let mut max_normal_speed = 0.0f32;
        for _ in 0..120 {
            w.step(DT).unwrap();
            max_normal_speed = max_normal_speed.max(w.body(ball).unwrap().linear_velocity.dot(normal).abs());
        }
        let v1 = w.body(ball).unwrap().linear_velocity;
        let a = (v1 - v0).length() / (120.0 * DT);
        assert!((a / expected - 1.0).abs() < 0.01, "{name}: a = {a} m/s², expected (5/7) g sin θ = {expected}");
        assert!(max_normal_speed < 1e-3, "{name}: a velocity of {max_normal_speed} m/s along the slope's normal");
    }
}

/// Rests a ball of radius `r` dropped from just above `at` on `ground` for
/// three seconds; returns its final position and speed.
fn rest_ball(ground: &BodyDesc, r: f32, at: Vec3) -> (Vec3, f32) {
    let mut w = world_with(ground);
    let ball = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: r }).position(at)).unwrap();
    steps(&mut w, 180);
    let s = w.body(ball).unwrap();
    (s.position, s.linear_velocity.length())
}

/// The test: a ball resting on a heightfield rests at the height
/// its data give, on a flat plateau of bumpy terrain (h·scale.y + r) and in
/// a V-shaped groove (the centre r / cos θ above the groove's bottom line),
/// with the heightfield moved and turned by its body's pose. The tolerance
/// is what a ball on a plane sinks (the 1 mm contact slop) over cos θ, plus
/// 0.1 mm.
#[test]
fn a_ball_rests_on_a_heightfield_at_the_height_of_its_data() {
    let r = 0.5;
    let (on_plane, _) = rest_ball(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y }), r, Vec3::new(0.0, r + 0.01, 0.0));
    let sink = r - on_plane.y;
    assert!(sink > 0.0 && sink < 1.5e-3, "a ball on a plane sinks by the slop, got {sink}");

    // Bumpy terrain with a flat plateau at 2.5 m around (1, ·, -1), given in
    // units of scale.y = 0.5.
    let n = 33;
    let size = 16.0;
    let coord = |k: usize| (k as f32 / (n - 1) as f32 - 0.5) * size;
    let mut heights = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let (x, z) = (coord(j), coord(i));
            let plateau = (x - 1.0).abs() <= 1.5 && (z + 1.0).abs() <= 1.5;
            heights.push(if plateau { 5.0 } else { 4.0 + (0.9 * x).sin() * (0.7 * z).cos() });
        }
    }
    let field = Shape::HeightField { heights, rows: n, cols: n, scale: Vec3::new(size, 0.5, size) };
    let origin = Vec3::new(3.0, 1.0, -2.0);
    let turn = Quat::from_rotation_y(0.4);
    let ground = BodyDesc::fixed(field).position(origin).rotation(turn);
    let local = Vec3::new(1.2, 2.5 + r + 0.02, -0.9);
    let (p, speed) = rest_ball(&ground, r, origin + turn * local);
    let expected = origin.y + 2.5 + r;
    assert!(speed < 1e-3, "plateau: the ball still moves at {speed} m/s");
    assert!((p.y - (expected - sink)).abs() < 1e-4, "plateau: y = {}, expected {expected} less the slop's {sink}", p.y);

    // A groove along z: y = k |x|, so each side is tilted by θ = atan k and
    // the centre rests at r √(1 + k²) above the bottom line.
    let k = 0.5f32;
    let cos = 1.0 / (1.0 + k * k).sqrt();
    let groove = BodyDesc::fixed(terrain(21, 10.0, |x, _| k * x.abs())).position(origin).rotation(turn);
    let local = Vec3::new(0.0, r / cos + 0.02, 0.3);
    let (p, speed) = rest_ball(&groove, r, origin + turn * local);
    let expected = origin.y + r / cos;
    assert!(speed < 1e-3, "groove: the ball still moves at {speed} m/s");
    assert!(
        (p.y - (expected - sink / cos)).abs() < 1e-4,
        "groove: y = {}, expected {expected} less the slop's {}",
        p.y,
        sink / cos
    );
    let across = (turn.inverse() * (p - origin)).x;
    assert!(across.abs() < 1e-4, "groove: the ball rests {across} m off the bottom line");
}

/// Drops a body on `ground` (flat, top at y = 0) and lets it settle for
/// four seconds; returns its pose and its largest speed over the last second.
fn settle(ground: &BodyDesc, body: &BodyDesc) -> (Vec3, Quat, f32) {
    let mut w = world_with(ground);
    let h = w.add_body(body).unwrap();
    steps(&mut w, 180);
    let mut speed = 0.0f32;
    for _ in 0..60 {
        w.step(DT).unwrap();
        let s = w.body(h).unwrap();
        speed = speed.max(s.linear_velocity.length()).max(s.angular_velocity.length());
    }
    let s = w.body(h).unwrap();
    (s.position, s.rotation, speed)
}

/// Boxes, capsules and hulls dropped a little tilted onto a mesh or a
/// heightfield come to rest in the pose they take on a plane.
#[test]
fn boxes_capsules_and_hulls_settle_on_a_mesh_as_on_a_plane() {
    let tetra = Shape::ConvexHull {
        points: vec![Vec3::new(0.0, 0.6, 0.0), Vec3::new(0.5, -0.3, 0.4), Vec3::new(-0.5, -0.3, 0.4), Vec3::new(0.0, -0.3, -0.5)],
    };
    let bodies = [
        ("box", Shape::Cuboid { half_extents: Vec3::new(0.4, 0.25, 0.3) }),
        ("capsule", Shape::Capsule { radius: 0.2, half_height: 0.4 }),
        ("hull", tetra),
        ("ball", Shape::Sphere { radius: 0.3 }),
    ];
    let plane = BodyDesc::fixed(Shape::Plane { normal: Vec3::Y });
    let grounds = [
        ("mesh", BodyDesc::fixed(grid(10, 1.0, false))),
        ("fine mesh", BodyDesc::fixed(grid(40, 0.25, true))),
        ("heightfield", BodyDesc::fixed(terrain(21, 10.0, |_, _| 0.0))),
    ];
    for (what, shape) in bodies {
        // Just above the ground (lowest point 2 to 5 cm up), tilted by
        // 0.1 rad from a stable pose (the capsule lying down).
        let (rest, lowest) = match &shape {
            Shape::ConvexHull { .. } => (Quat::IDENTITY, 0.3),
            Shape::Cuboid { half_extents } => (Quat::IDENTITY, half_extents.y),
            Shape::Capsule { radius, .. } => (Quat::from_rotation_z(std::f32::consts::FRAC_PI_2), *radius),
            Shape::Sphere { radius } => (Quat::IDENTITY, *radius),
            _ => unreachable!(),
        };
        let drop = BodyDesc::dynamic(shape)
            .position(Vec3::new(0.31, lowest + 0.05, -0.17))
            .rotation(Quat::from_rotation_x(0.1) * Quat::from_rotation_z(0.1) * rest);
        let (p0, q0, _) = settle(&plane, &drop);
        for (name, ground) in &grounds {
            let (p, q, speed) = settle(ground, &drop);
            assert!(speed < 5e-3, "{what} on the {name} still moves at {speed}");
            // It settles where and as it does on a plane, to within 1 cm and
            // 0.01 rad (the path there differs by round-off). A capsule lying
            // down is in neutral equilibrium across its axis (it rolls that
            // way freely), so how far it rolled before stopping depends on
            // the path: only its place along its axis and its height count.
            let offset = match what {
                "capsule" => {
                    let roll = (q0 * Vec3::Y).cross(Vec3::Y).normalize();
                    let d = p - p0;
                    d - roll * d.dot(roll)
                }
                _ => p - p0,
            };
            assert!(offset.length() < 0.01, "{what} on the {name}: at {p}, on a plane at {p0}");
            // A ball may rest turned any way, a capsule turned about its axis.
            let turned = match what {
                "ball" => 0.0,
                "capsule" => (q * Vec3::Y).angle_between(q0 * Vec3::Y),
                _ => q.angle_between(q0),
            };
            assert!(turned < 0.01, "{what} on the {name}: turned {turned} rad from its pose on a plane");
            // Its lowest point is on the surface, within the slop.
            assert!((p.y - p0.y).abs() < 2e-3, "{what} on the {name}: y {} against {} on a plane", p.y, p0.y);
        }
    }
}

/// A hemispherical bowl of radius `radius` around the origin (bottom at
/// y = −radius), open at the top, as a mesh of `n` rings and `4n` segments,
/// wound counter-clockwise seen from inside.
fn bowl(radius: f32, n: u32) -> Shape {
    let segments = 4 * n;
    let mut vertices = vec![Vec3::new(0.0, -radius, 0.0)];
    for ring in 1..=n {
        let polar = ring as f32 / n as f32 * std::f32::consts::FRAC_PI_2;
        for s in 0..segments {
            let azimuth = s as f32 / segments as f32 * std::f32::consts::TAU;
            vertices.push(Vec3::new(polar.sin() * azimuth.cos(), -polar.cos(), polar.sin() * azimuth.sin()) * radius);
        }
    }
    let at = |ring: u32, s: u32| 1 + (ring - 1) * segments + s % segments;
    let mut triangles = Vec::new();
    for s in 0..segments {
        triangles.push([0, at(1, s + 1), at(1, s)]);
    }
    for ring in 1..n {
        for s in 0..segments {
            triangles.push([at(ring, s), at(ring, s + 1), at(ring + 1, s + 1)]);
            triangles.push([at(ring, s), at(ring + 1, s + 1), at(ring + 1, s)]);
        }
    }
    Shape::TriMesh { vertices, triangles, two_sided: false }
}

/// The principal moments of inertia per unit mass (body axes) of a shape
/// that rolls, a ball (`2/5 r²`) or a capsule (axis y): its cylinder's and
/// its two hemispheres' (centres `half_height` from its centre), shared by
/// volume. `None` for shapes that cannot roll.
fn rolling_moments(shape: &Shape) -> Option<Vec3> {
    match *shape {
        Shape::Sphere { radius: r } => Some(Vec3::splat(0.4 * r * r)),
        Shape::Capsule { radius: r, half_height: a } => {
            let (cylinder, caps) = (std::f32::consts::PI * r * r * 2.0 * a, 4.0 / 3.0 * std::f32::consts::PI * r * r * r);
            let (fc, fs) = (cylinder / (cylinder + caps), caps / (cylinder + caps));
            let axis = fc * r * r / 2.0 + fs * 0.4 * r * r;
            let across = fc * (r * r / 4.0 + (2.0 * a) * (2.0 * a) / 12.0) + fs * (0.4 * r * r + a * a + 0.75 * a * r);
            Some(Vec3::new(across, axis, across))
        }
        _ => None,
    }
}

/// A mixed load poured into a mesh bowl stays inside it (every centre at
/// least its own size inside the sphere the bowl lies on) and comes to rest,
/// but for the balls and capsules, which roll on and must not gain energy.
#[test]
fn bodies_poured_into_a_mesh_bowl_stay_inside_and_come_to_rest() {
    let radius = 3.0;
    let mut w = world_with(&BodyDesc::fixed(bowl(radius, 12)));
    let shapes = [
        Shape::Cuboid { half_extents: Vec3::new(0.2, 0.15, 0.25) },
        Shape::Sphere { radius: 0.2 },
        Shape::Capsule { radius: 0.12, half_height: 0.2 },
        Shape::ConvexHull {
            points: vec![Vec3::new(0.0, 0.3, 0.0), Vec3::new(0.25, -0.15, 0.2), Vec3::new(-0.25, -0.15, 0.2), Vec3::new(0.0, -0.15, -0.25)],
        },
    ];
    // The distance from each shape's origin to its nearest face: how close
    // to the bowl its centre can come.
    let inner = [0.15, 0.2, 0.12, 0.078];
    let mut bodies: Vec<(BodyHandle, f32)> = Vec::new();
    for k in 0..40 {
        let shape = shapes[k % 4].clone();
        let at = Vec3::new((k % 5) as f32 * 0.6 - 1.2, 0.5 + (k / 10) as f32 * 0.7, ((k / 5) % 2) as f32 * 0.6 - 0.3);
        let turn = Quat::from_rotation_y(k as f32) * Quat::from_rotation_x(0.3 * k as f32);
        bodies.push((w.add_body(&BodyDesc::dynamic(shape).position(at).rotation(turn)).unwrap(), inner[k % 4]));
    }
    // The bowl's flat triangles lie up to 1.5 cm inside its sphere; allow
    // 1 cm of overlap on top.
    let sag = 0.015 + 0.01;
    // Balls and capsules roll (a capsule about its axis, as a cylinder
    // would); the boxes and hulls cannot. A roller's energy (g = 9.81 down
    // y) takes its principal moments of inertia per unit mass (see
    // `rolling_moments`).
    let energy = |w: &World, h: BodyHandle, moments: Vec3| {
        let b = w.body(h).unwrap();
        let spin = b.rotation.inverse() * b.angular_velocity;
        0.5 * b.mass * (b.linear_velocity.length_squared() + spin.dot(moments * spin)) + b.mass * 9.81 * b.position.y
    };
    let rolls = |k: usize| rolling_moments(&shapes[k % 4]);
    let rollers: Vec<(usize, BodyHandle, Vec3)> = bodies.iter().enumerate().filter_map(|(k, &(h, _))| rolls(k).map(|m| (k, h, m))).collect();
    let mut halfway = Vec::new();
    for step in 0..600 {
        w.step(DT).unwrap();
        for &(h, inner) in &bodies {
            // Below the rim, a centre stays inside the bowl's surface.
            let p = w.body(h).unwrap().position;
            let inside = p.y > 0.0 || p.length() < radius - inner + sag;
            assert!(inside, "step {step}: a body went through the bowl, at {p} ({} m from its centre)", p.length());
        }
        if step == 299 {
            halfway = rollers.iter().map(|&(_, h, m)| energy(&w, h, m)).collect();
        }
    }
    // What cannot roll comes to rest. A roller rolls on between the facets'
    // creases without loss (some balls still rocked at 4-9 cm/s after 10 s,
    // as they would in a smooth bowl for ever, and a capsule at 15 cm/s on
    // its axis): it must not gain energy.
    let fastest = bodies.iter().enumerate().filter(|(k, _)| rolls(*k).is_none()).map(|(_, &(h, _))| w.body(h).unwrap().linear_velocity.length()).fold(0.0, f32::max);
    assert!(fastest < 0.05, "after 10 s the fastest body that cannot roll still moves at {fastest} m/s");
    for (&(k, h, m), &before) in rollers.iter().zip(&halfway) {
        let (now, scale) = (energy(&w, h, m), w.body(h).unwrap().mass * 9.81 * 0.2);
        assert!(now <= before + 1e-3 * scale, "a roller (body {k}) gained energy from 5 s to 10 s: {before} J to {now} J");
    }
    assert!(w.stats().errors.max_penetration < 0.01, "overlap {}", w.stats().errors.max_penetration);
}

/// A kinematic mesh is a moving platform: a box resting on it travels with
/// it (friction), and a turning one turns what rests on it.
#[test]
fn a_kinematic_mesh_carries_what_rests_on_it() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    let platform = w.add_body(&BodyDesc::kinematic(grid(4, 1.0, false))).unwrap();
    assert_eq!(w.body(platform).unwrap().mass, f32::INFINITY);
    assert_eq!(w.body(platform).unwrap().kind, BodyKind::Kinematic);
    let cube = w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.25) }).position(Vec3::new(0.3, 0.26, 0.2))).unwrap();
    steps(&mut w, 60);
    let v = Vec3::new(0.5, 0.0, 0.0);
    w.set_linear_velocity(platform, v).unwrap();
    steps(&mut w, 120);
    let s = w.body(cube).unwrap();
    assert!(s.linear_velocity.distance(v) < 1e-3, "the box moves at {} on a platform moving at {v}", s.linear_velocity);
    let moved = w.body(platform).unwrap().position.x;
    assert!((moved - 1.0).abs() < 1e-4, "the platform moved {moved} m in 2 s");
    // It slid while friction (μ = 0.6) brought it up to speed: by v²/(2μg).
    let slid = v.x * v.x / (2.0 * 0.6 * G);
    let lag = 0.3 + moved - s.position.x;
    assert!((lag - slid).abs() < 2e-3, "the box lags the platform by {lag} m, expected {slid}");
    // Turning about the vertical through the platform's origin.
    w.set_linear_velocity(platform, Vec3::ZERO).unwrap();
    w.set_angular_velocity(platform, Vec3::new(0.0, 0.5, 0.0)).unwrap();
    steps(&mut w, 120);
    let s = w.body(cube).unwrap();
    let arm = s.position - w.body(platform).unwrap().position;
    let carried = Vec3::new(0.0, 0.5, 0.0).cross(Vec3::new(arm.x, 0.0, arm.z));
    assert!(s.linear_velocity.distance(carried) < 0.01, "the box moves at {}, the platform under it at {carried}", s.linear_velocity);
    assert!((s.angular_velocity.y - 0.5).abs() < 0.01, "the box turns at {}", s.angular_velocity);
}

/// A one-sided mesh ignores contacts from behind its triangles (a one-way
/// platform); a two-sided one holds bodies on either side.
#[test]
fn a_one_sided_mesh_lets_bodies_through_from_behind() {
    // The grid faces +y; a ceiling made of it, seen from below, is its back.
    for (two_sided, holds) in [(true, true), (false, false)] {
        let Shape::TriMesh { vertices, triangles, .. } = grid(4, 1.0, false) else { unreachable!() };
        let mut w = World::new(WorldConfig { gravity: Vec3::new(0.0, 9.81, 0.0), ..WorldConfig::default() }).unwrap();
        w.add_body(&BodyDesc::fixed(Shape::TriMesh { vertices, triangles, two_sided })).unwrap();
        let ball = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.25 }).position(Vec3::new(0.1, -1.0, 0.2))).unwrap();
        steps(&mut w, 120);
        let y = w.body(ball).unwrap().position.y;
        if holds {
            assert!((y + 0.25).abs() < 2e-3, "a two-sided mesh holds the ball below it, at y = {y}");
        } else {
            assert!(y > 1.0, "a one-sided mesh lets the ball through from behind, at y = {y}");
        }
    }
}

/// Meshes and heightfields go through snapshots, and a restored world goes
/// on bit for bit; a refused mesh changes nothing.
#[test]
fn worlds_with_static_geometry_snapshot_and_continue_bit_for_bit() {
    let mut w = World::new(WorldConfig::default()).unwrap();
    w.add_body(&BodyDesc::fixed(bowl(3.0, 8)).position(Vec3::new(0.0, 3.0, 0.0))).unwrap();
    w.add_body(&BodyDesc::fixed(terrain(9, 20.0, |x, z| 0.1 * x - 0.05 * z)).position(Vec3::new(12.0, 0.0, 0.0))).unwrap();
    w.add_body(&BodyDesc::kinematic(grid(2, 1.0, true)).position(Vec3::new(-6.0, 0.0, 0.0)).angular_velocity(Vec3::Y)).unwrap();
    for k in 0..12 {
        let shape = if k % 2 == 0 { Shape::Sphere { radius: 0.2 } } else { Shape::Cuboid { half_extents: Vec3::splat(0.2) } };
        let x = [0.0, 12.0, -6.0][k % 3];
        w.add_body(&BodyDesc::dynamic(shape).position(Vec3::new(x + 0.1 * k as f32, 2.0 + 0.5 * k as f32, 0.1))).unwrap();
    }
    steps(&mut w, 90);
    assert!(w.stats().manifolds > 12, "bodies touch the geometry: {:?}", w.stats());
    let blob = w.snapshot();
    let mut restored = World::restore(&blob).unwrap();
    assert_eq!(restored.snapshot(), blob);
    assert_eq!(restored.shape(w.body_handles().next().unwrap()).unwrap(), w.shape(w.body_handles().next().unwrap()).unwrap());
    for _ in 0..60 {
        w.step(DT).unwrap();
        restored.step(DT).unwrap();
    }
    assert!(w.snapshot() == restored.snapshot(), "the restored world stepped differently");
    let before = w.snapshot();
    let bad = Shape::TriMesh { vertices: vec![Vec3::ZERO, Vec3::X, Vec3::Z], triangles: vec![[0, 1, 3]], two_sided: true };
    assert!(w.add_body(&BodyDesc::fixed(bad)).is_err());
    assert!(w.add_body(&BodyDesc::dynamic(grid(1, 1.0, false))).is_err());
    assert!(w.snapshot() == before, "a refused mesh changed the world");
}

/// The argument a refused shape is named by, and the reason.
fn refusal(desc: &BodyDesc) -> (&'static str, String) {
    let mut w = World::new(WorldConfig::default()).unwrap();
    w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 1.0 })).unwrap();
    let before = w.snapshot();
    let err = w.add_body(desc).expect_err("refused");
    assert!(w.snapshot() == before, "a refused body changed the world");
    (err.argument().expect("an invalid argument"), err.to_string())
}

/// The test: bad meshes (out-of-range indices, degenerate triangles,
/// non-finite values) and bad heightfields are refused by name, and a
/// mesh or heightfield cannot be dynamic.
#[test]
fn bad_meshes_and_heightfields_are_refused_by_name() {
    let square = vec![Vec3::ZERO, Vec3::new(0.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(1.0, 0.0, 0.0)];
    let mesh = |vertices: Vec<Vec3>, triangles: Vec<[u32; 3]>| BodyDesc::fixed(Shape::TriMesh { vertices, triangles, two_sided: true });
    let good = mesh(square.clone(), vec![[0, 1, 2], [0, 2, 3]]);
    World::new(WorldConfig::default()).unwrap().add_body(&good).unwrap();
    let mut nan = square.clone();
    nan[2].y = f32::NAN;
    let mut far = square.clone();
    far[1].x = 1e6;
    let mut collinear = square.clone();
    collinear[1] = Vec3::new(0.5, 0.0, 0.5);
    let mut sliver = square.clone();
    sliver[1] = Vec3::new(0.5, 0.0, 0.5 + 1e-7);
    let cases = [
        (mesh(square.clone(), vec![[0, 1, 4]]), "triangles", "refers to vertex 4"),
        (mesh(square.clone(), vec![[0, 1, 2], [3, 2, u32::MAX]]), "triangles", "triangle 1"),
        (mesh(square.clone(), vec![[0, 1, 1]]), "triangles", "degenerate"),
        (mesh(collinear, vec![[0, 1, 2]]), "triangles", "degenerate"),
        (mesh(sliver, vec![[0, 1, 2]]), "triangles", "degenerate"),
        (mesh(vec![Vec3::ZERO, Vec3::X, Vec3::X, Vec3::Z], vec![[0, 1, 3], [0, 2, 1]]), "triangles", "triangle 1"),
        (mesh(nan, vec![[0, 1, 2]]), "vertices", "vertex 2"),
        (mesh(far, vec![[0, 1, 2]]), "vertices", "vertex 1"),
        (mesh(Vec::new(), vec![[0, 1, 2]]), "vertices", "none"),
        (mesh(square.clone(), Vec::new()), "triangles", "none"),
        (BodyDesc::dynamic(Shape::TriMesh { vertices: square.clone(), triangles: vec![[0, 1, 2]], two_sided: true }), "kind", "no volume"),
    ];
    for (desc, argument, reason) in &cases {
        let (got, why) = refusal(desc);
        assert_eq!(got, *argument, "{why}");
        assert!(why.contains(reason), "expected {reason:?} in {why:?}");
    }
    let field = |heights: Vec<f32>, rows: usize, cols: usize, scale: Vec3| BodyDesc::fixed(Shape::HeightField { heights, rows, cols, scale });
    World::new(WorldConfig::default()).unwrap().add_body(&field(vec![0.0; 6], 2, 3, Vec3::ONE)).unwrap();
    let cases = [
        (field(vec![0.0; 3], 1, 3, Vec3::ONE), "rows"),
        (field(vec![0.0; 2], 2, 1, Vec3::ONE), "cols"),
        (field(vec![0.0; 5], 2, 3, Vec3::ONE), "heights"),
        (field(vec![0.0; 4], usize::MAX, 2, Vec3::ONE), "heights"),
        (field(vec![0.0, 1.0, f32::INFINITY, 0.0], 2, 2, Vec3::ONE), "heights"),
        (field(vec![0.0, 1.0, 2e5, 0.0], 2, 2, Vec3::ONE), "heights"),
        (field(vec![0.0; 4], 2, 2, Vec3::new(1.0, 0.0, 1.0)), "scale"),
        (field(vec![0.0; 4], 2, 2, Vec3::new(-1.0, 1.0, 1.0)), "scale"),
        (field(vec![0.0; 4], 2, 2, Vec3::new(1.0, 1.0, f32::NAN)), "scale"),
        (BodyDesc::dynamic(Shape::HeightField { heights: vec![0.0; 4], rows: 2, cols: 2, scale: Vec3::ONE }), "kind"),
    ];
    for (desc, argument) in &cases {
        let (got, why) = refusal(desc);
        assert_eq!(got, *argument, "{why}");
    }
}



/// A box lying across many triangles of a flat mesh has the contact a plane
/// gives it: one manifold of four points (its corners), not one per triangle
/// with the points along every shared edge repeated.
#[test]
fn a_box_on_a_flat_mesh_has_one_manifold_of_four_points() {
    for ground in [BodyDesc::fixed(grid(40, 0.25, false)), BodyDesc::fixed(terrain(41, 10.0, |_, _| 0.0))] {
        let mut w = world_with(&ground);
        let cube = w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::new(0.6, 0.2, 0.45) }).position(Vec3::new(0.1, 0.2, 0.07)).rotation(Quat::from_rotation_y(0.3))).unwrap();
        steps(&mut w, 30);
        assert_eq!(w.stats().manifolds, 1, "{:?}", w.stats());
        assert_eq!(w.contacts().len(), 4);
        for c in w.contacts() {
            let corner = w.body(cube).unwrap().rotation.inverse() * (c.point - w.body(cube).unwrap().position);
            assert!((corner.x.abs() - 0.6).abs() < 1e-3 && (corner.z.abs() - 0.45).abs() < 1e-3, "not at a corner: {corner}");
        }
    }
}
