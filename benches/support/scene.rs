//! The scene catalog: every benchmark scene described once, as engine-neutral data.
//!
//! A [`Scene`] lists bodies (shape, mass, pose, velocity, material, fixed or dynamic) and
//! joints (ball, distance, hinge or cone-limited ball, with their anchors), plus what the metrics need to judge a run:
//! which bodies should stay at rest, which regions bodies must never leave (tunnelling),
//! the speed above which the scene counts as exploded, and which error is the scene's main one.
//! The builders in `rapier_engine.rs` and `tether_engine.rs` turn the same data into each engine.

use glam::{Quat, Vec3};
use std::f32::consts::{FRAC_PI_2, PI};

/// Standard gravity used by every scene that has gravity (m/s²).
pub const GRAVITY: Vec3 = Vec3::new(0.0, -9.81, 0.0);
/// Default step length (s): 60 Hz, rapier's default.
pub const DT: f32 = 1.0 / 60.0;
/// Friction coefficient given to every body, in both engines.
pub const FRICTION: f32 = 0.5;
/// Density used where a scene derives masses from volumes (kg/m³).
pub const DENSITY: f32 = 1000.0;
/// Whether two bodies held by a joint also collide. Both builders use it (tether:
/// `collide_connected`, rapier: `contacts_enabled`), so both engines solve the same problem.
pub const JOINTED_BODIES_COLLIDE: bool = false;

/// Every scene of the catalog, in report order.
pub const SCENE_NAMES: &[&str] = &[
    "balls",
    "pyramid",
    "stack",
    "wall",
    "chain",
    "joint_grid",
    "ragdoll_pile",
    "mass_ratio",
    "heavy_on_light",
    "fast_projectile",
    "deep_overlap",
    "long_chain",
    "big_dt",
    "tiny_and_huge",
    "chain_1000",
    "heavy_bob",
    "distance_chain",
    "heavy_tower",
    "heavy_pair",
    "free_spin",
    "cradle",
    "tiny_spheres",
    "hinge_pendulum",
    "robot_arm",
    "ragdoll_limits",
    "mesh_bowl",
    "terrain",
    "car",
    "chain_drop",
];

/// Larger versions of catalog scenes, only for the growth pairs: too big for the sweep over
/// settings and for the fast tests that iterate [`SCENE_NAMES`], so kept apart. The report runs
/// them at each engine's default settings only.
pub const GROWTH_SCENES: &[&str] = &["pyramid_820", "pyramid_2016", "balls_8000"];

/// Growth pairs (smaller scene, larger scene): how the step time grows with the body count.
/// Full sizes: pyramid 210 → 820 and 210 → 2,016 boxes, balls 1,000 → 8,000, chain 100 → 1,000 links.
pub const GROWTH_PAIRS: &[(&str, &str)] = &[
    ("pyramid", "pyramid_820"),
    ("pyramid", "pyramid_2016"),
    ("balls", "balls_8000"),
    ("chain", "chain_1000"),
];

/// Which size of a scene to build.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Size {
    /// The sizes the benchmarks and the report use (at least those asked for in the issue).
    Full,
    /// A few bodies and steps, for the fast tests.
    Small,
}

/// A collision shape, in the body's local frame.
#[derive(Clone, Debug, PartialEq)]
pub enum ShapeDesc {
    /// A ball.
    Sphere { radius: f32 },
    /// A box.
    Cuboid { half_extents: Vec3 },
    /// A capsule whose axis is the local Y axis (segment from -half_height to +half_height).
    Capsule { radius: f32, half_height: f32 },
    /// The half-space below a plane through the body origin; `normal` points out of the solid.
    /// Only for fixed bodies.
    Plane { normal: Vec3 },
    /// A triangle mesh (vertices in the body frame, index triples), two-sided, with the
    /// engines' internal-edge fixing on. Only for fixed bodies.
    TriMesh {
        vertices: Vec<Vec3>,
        triangles: Vec<[u32; 3]>,
    },
    /// A heightfield: `rows × cols` heights row after row (row along z, column along x),
    /// spanning `scale.x` by `scale.z` metres centred on the body origin, heights times
    /// `scale.y`; internal-edge fixing on. Only for fixed bodies.
    HeightField {
        heights: Vec<f32>,
        rows: usize,
        cols: usize,
        scale: Vec3,
    },
}

impl ShapeDesc {
    /// Volume in m³ (infinite for a plane).
    pub fn volume(&self) -> f32 {
        match *self {
            ShapeDesc::Sphere { radius } => 4.0 / 3.0 * PI * radius.powi(3),
            ShapeDesc::Cuboid { half_extents: h } => 8.0 * h.x * h.y * h.z,
            ShapeDesc::Capsule {
                radius,
                half_height,
            } => PI * radius * radius * (2.0 * half_height) + 4.0 / 3.0 * PI * radius.powi(3),
            ShapeDesc::Plane { .. } | ShapeDesc::TriMesh { .. } | ShapeDesc::HeightField { .. } => {
                f32::INFINITY
            }
        }
    }

    /// A length that says how big the shape is: its smallest half-size.
    pub fn small_size(&self) -> f32 {
        match *self {
            ShapeDesc::Sphere { radius } => radius,
            ShapeDesc::Cuboid { half_extents: h } => h.min_element(),
            ShapeDesc::Capsule { radius, .. } => radius,
            ShapeDesc::Plane { .. } | ShapeDesc::TriMesh { .. } | ShapeDesc::HeightField { .. } => {
                f32::INFINITY
            }
        }
    }
}

/// Whether a body moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Motion {
    /// Never moves; infinite mass.
    Fixed,
    /// Moved by gravity, contacts and joints.
    Dynamic,
}

/// One rigid body of a scene.
#[derive(Clone, Debug)]
pub struct BodySpec {
    /// Collision shape (its mass properties follow from a uniform density).
    pub shape: ShapeDesc,
    /// Fixed or dynamic.
    pub motion: Motion,
    /// Total mass in kg (ignored for fixed bodies).
    pub mass: f32,
    /// World position of the body origin (= centre of mass).
    pub position: Vec3,
    /// World orientation.
    pub rotation: Quat,
    /// Initial linear velocity (m/s).
    pub linear_velocity: Vec3,
    /// Initial angular velocity (rad/s, world frame).
    pub angular_velocity: Vec3,
    /// Friction coefficient.
    pub friction: f32,
    /// Restitution coefficient.
    pub restitution: f32,
    /// Multiplier of the scene gravity for this body.
    pub gravity_scale: f32,
    /// Ask the engine for continuous collision detection on this body, where it has it.
    pub ccd: bool,
    /// The body should stay where it starts (counts in the rest drift and jitter metrics).
    pub rests: bool,
}

impl BodySpec {
    /// A dynamic body at `position`, identity rotation, at rest, default material.
    pub fn dynamic(shape: ShapeDesc, mass: f32, position: Vec3) -> Self {
        BodySpec {
            shape,
            motion: Motion::Dynamic,
            mass,
            position,
            rotation: Quat::IDENTITY,
            linear_velocity: Vec3::ZERO,
            angular_velocity: Vec3::ZERO,
            friction: FRICTION,
            restitution: 0.0,
            gravity_scale: 1.0,
            ccd: false,
            rests: false,
        }
    }

    /// A dynamic body whose mass is `DENSITY` times its volume.
    pub fn dense(shape: ShapeDesc, position: Vec3) -> Self {
        let mass = DENSITY * shape.volume();
        Self::dynamic(shape, mass, position)
    }

    /// A fixed body.
    pub fn fixed(shape: ShapeDesc, position: Vec3) -> Self {
        BodySpec {
            motion: Motion::Fixed,
            mass: 0.0,
            ..Self::dynamic(shape, 0.0, position)
        }
    }

    /// The ground: a fixed half-space below y = 0.
    pub fn ground() -> Self {
        Self::fixed(ShapeDesc::Plane { normal: Vec3::Y }, Vec3::ZERO)
    }

    /// Same body, with another rotation.
    pub fn rotated(mut self, rotation: Quat) -> Self {
        self.rotation = rotation;
        self
    }

    /// Same body, marked as one that should stay at rest.
    pub fn resting(mut self) -> Self {
        self.rests = true;
        self
    }

    /// Is it dynamic?
    pub fn is_dynamic(&self) -> bool {
        self.motion == Motion::Dynamic
    }
}

/// What a joint holds together.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum JointKind {
    /// The two anchor points coincide (rapier: `SphericalJoint`).
    Ball,
    /// The anchor points stay `length` apart (rapier has no two-sided twin: `RopeJoint` with
    /// that maximum length is used, so only stretching is compared).
    Distance { length: f32 },
    /// A revolute joint about `axis`, the same vector in both bodies' frames (as rapier's
    /// `RevoluteJoint` takes it; the bodies start equally oriented), optionally limited to a
    /// symmetric range (rad, so that the two engines' sign conventions cannot differ) and
    /// driven by a spring motor.
    Hinge { axis: Vec3, limit: Option<f32>, motor: Option<SpringMotor> },
    /// A ball joint whose twist `axis` (the same in both frames) stays within `swing` rad of
    /// the other body's copy, and whose twist about it stays within ±`twist`. rapier: a
    /// `SphericalJoint` with frames whose x axis is `axis`, limits ±twist on `AngX` and ±swing
    /// on `AngY` and `AngZ` (a box around the cone, up to √2 × swing at its corners).
    Cone { axis: Vec3, swing: f32, twist: f32 },
}

/// A motor: torque `stiffness (target − θ) + damping (target_velocity − θ̇)`, at most
/// `max_torque` (rapier: `motor` with `MotorModel::ForceBased`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpringMotor {
    /// Target angle (rad) from the pose the joint starts in.
    pub target: f32,
    /// Target angular velocity (rad/s).
    pub target_velocity: f32,
    /// N·m/rad.
    pub stiffness: f32,
    /// N·m·s/rad.
    pub damping: f32,
    /// N·m.
    pub max_torque: f32,
}

/// A body whose swing period is measured: the time between its x velocity's crossings from
/// negative to positive, against the closed form `expected` (s).
#[derive(Clone, Debug)]
pub struct PeriodProbe {
    /// The body.
    pub body: usize,
    /// The closed-form period (s).
    pub expected: f32,
}

/// One joint of a scene.
#[derive(Clone, Debug)]
pub struct JointSpec {
    /// Ball or distance.
    pub kind: JointKind,
    /// Index of the first body, or `None` for the world.
    pub body_a: Option<usize>,
    /// Index of the second body.
    pub body_b: usize,
    /// Anchor in body A's frame (a world point when `body_a` is `None`).
    pub anchor_a: Vec3,
    /// Anchor in body B's frame.
    pub anchor_b: Vec3,
    /// The length a violation is measured against (the link length).
    pub ref_length: f32,
}

/// A region that some bodies' centres must never leave: `dot(x - point, normal) >= 0`.
/// Leaving it means the body went through something (tunnelled).
#[derive(Clone, Debug)]
pub struct Containment {
    /// Bodies concerned: `None` = every dynamic body.
    pub bodies: Option<Vec<usize>>,
    /// A point on the boundary plane.
    pub point: Vec3,
    /// Inward normal.
    pub normal: Vec3,
}

/// How far one body's surface goes past a wall face, tracked every step:
/// `max(0, offset - dot(x - point, normal))` where `normal` points out of the wall.
#[derive(Clone, Debug)]
pub struct IntrusionProbe {
    /// The body tracked.
    pub body: usize,
    /// A point on the wall's front face.
    pub point: Vec3,
    /// Outward normal of that face.
    pub normal: Vec3,
    /// The body's extent along the normal (its radius).
    pub offset: f32,
}

/// The error a scene is judged by first (in the default table and on the plots).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MainMetric {
    /// Largest penetration depth between any two bodies at the final poses (m).
    Penetration,
    /// Largest distance a resting body moved from where it started (m).
    Drift,
    /// Largest joint violation over the run, relative to the link length.
    JointViolation,
    /// Largest intrusion of the probe body into the wall over the run (m).
    Intrusion,
    /// Largest body speed over the run (m/s).
    MaxSpeed,
    /// Largest |E(t) − E(0)| over the run, relative to the scene's energy scale.
    EnergyDrift,
    /// Relative error of the measured swing period against the closed form.
    PeriodError,
    /// Largest distance (rad) of a motorised hinge from the static equilibrium its motor and
    /// gravity give, at the final poses.
    HoldError,
    /// Energy lost by the end of the run, relative to the scene's energy scale.
    EnergyLoss,
}

impl MainMetric {
    /// Name with unit, for tables and plot axes.
    pub fn label(self) -> &'static str {
        match self {
            MainMetric::Penetration => "max penetration (m)",
            MainMetric::Drift => "rest drift (m)",
            MainMetric::JointViolation => "max joint violation (rel.)",
            MainMetric::Intrusion => "projectile intrusion (m)",
            MainMetric::MaxSpeed => "max speed (m/s)",
            MainMetric::EnergyDrift => "energy drift (rel.)",
            MainMetric::PeriodError => "period error (rel.)",
            MainMetric::HoldError => "hold error (rad)",
            MainMetric::EnergyLoss => "energy lost (rel.)",
        }
    }
}

/// A complete scene.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Catalog name.
    pub name: &'static str,
    /// Step length (s).
    pub dt: f32,
    /// Gravity (m/s²).
    pub gravity: Vec3,
    /// Steps in one run.
    pub steps: usize,
    /// Bodies, indexed by position.
    pub bodies: Vec<BodySpec>,
    /// Joints.
    pub joints: Vec<JointSpec>,
    /// A body faster than this (m/s) means the scene exploded.
    pub explode_speed: f32,
    /// The error the scene is judged by first.
    pub main: MainMetric,
    /// Regions bodies must stay in.
    pub containment: Vec<Containment>,
    /// Intrusion probe (fast projectile only).
    pub probe: Option<IntrusionProbe>,
    /// Period probe (the hinged pendulum only).
    pub period: Option<PeriodProbe>,
    /// Per joint: the angle (rad) its motor should hold at static equilibrium, for
    /// [`MainMetric::HoldError`] (`NaN` where there is none).
    pub hold: Vec<f32>,
    /// Total mechanical energy should be conserved; drift is reported relative to this scale (J).
    pub energy_scale: Option<f32>,
    /// Pairs closer than this (m) count as touching in the mean penetration.
    pub touch_tolerance: f32,
    /// Compute the penetration every this many steps (0 = only on the final poses).
    pub penetration_every: usize,
    /// Penetration below which the bodies count as separated (deep_overlap's separation time).
    pub separated_below: Option<f32>,
    /// Steps after which the scene counts as settled, for the "settled" benchmark.
    pub settle_steps: usize,
    /// First and one-past-last step of the "moving" benchmark window.
    pub moving_window: (usize, usize),
    /// What the scene is, for the report.
    pub description: String,
}

impl Scene {
    fn new(name: &'static str, steps: usize, main: MainMetric) -> Self {
        Scene {
            name,
            dt: DT,
            gravity: GRAVITY,
            steps,
            bodies: Vec::new(),
            joints: Vec::new(),
            explode_speed: 50.0,
            main,
            containment: Vec::new(),
            probe: None,
            period: None,
            hold: Vec::new(),
            energy_scale: None,
            touch_tolerance: 0.005,
            penetration_every: 0,
            separated_below: None,
            settle_steps: steps,
            moving_window: (5, 5 + steps / 4),
            description: String::new(),
        }
    }

    /// Number of dynamic bodies.
    pub fn dynamic_count(&self) -> usize {
        self.bodies.iter().filter(|b| b.is_dynamic()).count()
    }

    /// Add a body, returning its index.
    pub fn push(&mut self, body: BodySpec) -> usize {
        self.bodies.push(body);
        self.bodies.len() - 1
    }

    /// Every dynamic body centre stays above the ground plane y = 0.
    fn keep_above_ground(&mut self) {
        self.containment.push(Containment {
            bodies: None,
            point: Vec3::ZERO,
            normal: Vec3::Y,
        });
    }
}

/// Builds the catalog scene `name`, its dynamic bodies moved by up to 3 µm where `SCENE_NUDGE=k`
/// is set (a seed, see the report's docs).
pub fn scene(name: &str, size: Size) -> Scene {
    let mut s = scene_inner(name, size);
    if let Some(k) = std::env::var("SCENE_NUDGE").ok().and_then(|v| v.parse::<u32>().ok()) {
        nudge(&mut s, k);
    }
    s
}

/// Moves every dynamic body of `scene` by up to 3 µm along (1, 0, −1), by an amount that
/// seed `k` and the body's index choose: runs of a chaotic scene that differ only by the
/// seed take other paths, and their mean is what a change did, not the path one run took.
pub fn nudge(scene: &mut Scene, k: u32) {
    for (i, b) in scene.bodies.iter_mut().enumerate() {
        if b.motion == Motion::Dynamic {
            let n = 1e-6 * (((i as u32).wrapping_mul(2_654_435_761).wrapping_add(k) % 7) as f32 - 3.0);
            b.position += Vec3::new(n, 0.0, -n);
        }
    }
}

/// The catalog scene `name`, as built.
fn scene_inner(name: &str, size: Size) -> Scene {
    let full = size == Size::Full;
    match name {
        "balls" => balls(
            "balls",
            if full { 10 } else { 4 },
            if full { 360 } else { 150 },
        ),
        "balls_8000" => balls(
            "balls_8000",
            if full { 20 } else { 8 },
            if full { 360 } else { 150 },
        ),
        "pyramid" => pyramid(
            "pyramid",
            if full { 20 } else { 5 },
            if full { 300 } else { 120 },
        ),
        "pyramid_820" => pyramid(
            "pyramid_820",
            if full { 40 } else { 10 },
            if full { 300 } else { 120 },
        ),
        "pyramid_2016" => pyramid(
            "pyramid_2016",
            if full { 63 } else { 16 },
            if full { 300 } else { 120 },
        ),
        "stack" => stack(if full { 20 } else { 5 }, if full { 300 } else { 120 }),
        "wall" => wall(
            if full { (20, 10) } else { (5, 4) },
            if full { 300 } else { 120 },
        ),
        "chain" => chain(
            "chain",
            if full { 100 } else { 10 },
            DT,
            if full { 600 } else { 60 },
        ),
        "joint_grid" => joint_grid(if full { 30 } else { 6 }, if full { 180 } else { 60 }),
        "ragdoll_pile" => ragdoll_pile(if full { 10 } else { 2 }, if full { 240 } else { 90 }),
        "mass_ratio" => mass_ratio(if full { 600 } else { 90 }),
        "heavy_on_light" => heavy_on_light(if full { 300 } else { 90 }),
        "fast_projectile" => fast_projectile(60),
        "deep_overlap" => deep_overlap(if full { 50 } else { 10 }, if full { 180 } else { 90 }),
        "long_chain" => chain(
            "long_chain",
            if full { 500 } else { 50 },
            DT,
            if full { 600 } else { 30 },
        ),
        "big_dt" => chain(
            "big_dt",
            if full { 100 } else { 10 },
            0.1,
            if full { 100 } else { 10 },
        ),
        "tiny_and_huge" => tiny_and_huge(if full { 5 } else { 3 }, if full { 180 } else { 60 }),
        "chain_1000" => chain(
            "chain_1000",
            if full { 1000 } else { 20 },
            DT,
            if full { 600 } else { 30 },
        ),
        "heavy_bob" => heavy_bob(if full { 600 } else { 90 }),
        "distance_chain" => distance_chain(if full { 1000 } else { 30 }, if full { 600 } else { 60 }),
        "heavy_tower" => heavy_tower(if full { 600 } else { 120 }),
        "heavy_pair" => heavy_pair(if full { 300 } else { 90 }),
        "free_spin" => free_spin(if full { 120 } else { 30 }),
        "cradle" => cradle(if full { 120 } else { 60 }),
        "tiny_spheres" => tiny_spheres(if full { 5 } else { 2 }, if full { 300 } else { 90 }),
        "hinge_pendulum" => hinge_pendulum(if full { 600 } else { 150 }),
        "robot_arm" => robot_arm(if full { 600 } else { 120 }),
        "ragdoll_limits" => ragdoll_limits(if full { 10 } else { 2 }, if full { 600 } else { 90 }),
        "mesh_bowl" => mesh_bowl(if full { 8 } else { 1 }, if full { 600 } else { 150 }),
        "terrain" => terrain(if full { 5 } else { 2 }, if full { 600 } else { 150 }),
        "car" => car(if full { 600 } else { 120 }),
        "chain_drop" => chain_drop(if full { 40 } else { 8 }, if full { 600 } else { 120 }),
        other => panic!("no scene named {other:?}"),
    }
}

/// Every scene of the catalog at one size (without the [`GROWTH_SCENES`]).
pub fn catalog(size: Size) -> Vec<Scene> {
    SCENE_NAMES.iter().map(|n| scene(n, size)).collect()
}

/// The complete elliptic integral of the first kind `K(k)`, by the arithmetic-geometric mean:
/// `K = π / (2 AGM(1, √(1 − k²)))`.
fn elliptic_k(k: f64) -> f64 {
    let (mut a, mut b) = (1.0f64, (1.0 - k * k).sqrt());
    for _ in 0..30 {
        (a, b) = (0.5 * (a + b), (a * b).sqrt());
    }
    std::f64::consts::PI / (2.0 * a)
}

/// A 0.1 m, 1 kg ball on a hinge 1 m above it (a rigid pendulum about z), released 1 rad from
/// the vertical: its period is `4 √(I / (m g L)) K(sin(θ₀/2))` with `I = m L² + 2/5 m r²`.
fn hinge_pendulum(steps: usize) -> Scene {
    let mut s = Scene::new("hinge_pendulum", steps, MainMetric::PeriodError);
    let (radius, mass, length, amplitude) = (0.1f32, 1.0f32, 1.0f32, 1.0f32);
    let pivot = Vec3::new(0.0, 3.0, 0.0);
    let at = pivot + length * Vec3::new(amplitude.sin(), -amplitude.cos(), 0.0);
    let ball = s.push(BodySpec::dynamic(ShapeDesc::Sphere { radius }, mass, at));
    s.joints.push(JointSpec {
        kind: JointKind::Hinge { axis: Vec3::Z, limit: None, motor: None },
        body_a: None,
        body_b: ball,
        anchor_a: pivot,
        anchor_b: pivot - at,
        ref_length: length,
    });
    let g = f64::from(GRAVITY.length());
    let (m, l, r) = (f64::from(mass), f64::from(length), f64::from(radius));
    let inertia = m * l * l + 0.4 * m * r * r;
    let expected = 4.0 * (inertia / (m * g * l)).sqrt() * elliptic_k((f64::from(amplitude) / 2.0).sin());
    s.period = Some(PeriodProbe { body: ball, expected: expected as f32 });
    s.energy_scale = Some(mass * GRAVITY.length() * length);
    s.explode_speed = 20.0;
    s.description = format!(
        "a {radius} m, {mass} kg ball on a hinge {length} m above it, released {amplitude} rad from the vertical; \
         closed-form period {expected:.4} s"
    );
    s
}

/// Six capsule links (0.5 m, 1 kg) standing up from a base: a yaw hinge about y, then five
/// pitch hinges about z, each on a spring motor (2,000 N·m/rad, 150 N·m·s/rad) toward a
/// target pose. Gravity bends it: the static equilibrium `k (θᵢ − targetᵢ) = τᵢ(θ)` (gravity's
/// torque about each pitch axis of the links beyond it) is solved here by fixed-point
/// iteration, and the hold error is how far each hinge ends from it.
fn robot_arm(steps: usize) -> Scene {
    let mut s = Scene::new("robot_arm", steps, MainMetric::HoldError);
    let (n, length, mass) = (6usize, 0.5f32, 1.0f32);
    let (stiffness, damping) = (2000.0f32, 150.0f32);
    let targets = [0.5f32, 0.4, -0.3, 0.5, -0.4, 0.3];
    let base = Vec3::new(0.0, 0.5, 0.0);
    for (i, &target) in targets.iter().enumerate() {
        let centre = base + Vec3::Y * (length * (i as f32 + 0.5));
        let b = s.push(BodySpec::dynamic(ShapeDesc::Capsule { radius: 0.05, half_height: length / 2.0 - 0.05 }, mass, centre));
        let axis = if i == 0 { Vec3::Y } else { Vec3::Z };
        let motor = SpringMotor { target, target_velocity: 0.0, stiffness, damping, max_torque: 1000.0 };
        let (body_a, anchor_a) = if i == 0 { (None, base) } else { (Some(b - 1), Vec3::Y * (length / 2.0)) };
        s.joints.push(JointSpec {
            kind: JointKind::Hinge { axis, limit: None, motor: Some(motor) },
            body_a,
            body_b: b,
            anchor_a,
            anchor_b: -Vec3::Y * (length / 2.0),
            ref_length: length,
        });
    }
    // Static equilibrium of the pitch joints in the arm's vertical plane: link j at absolute
    // angle φⱼ = Σ_{i<=j} θᵢ from the vertical points along (−sin φ, cos φ); gravity's torque
    // about joint i is −m g Σ_{j>=i} (x of link j's centre − x of joint i).
    let g = f64::from(GRAVITY.length());
    let mut theta: Vec<f64> = targets[1..].iter().map(|&t| f64::from(t)).collect();
    for _ in 0..200 {
        let mut joints_x = vec![0.0f64; n - 1];
        let mut centres_x = vec![0.0f64; n - 1];
        let (mut x, mut phi) = (0.0f64, 0.0f64);
        for k in 0..n - 1 {
            phi += theta[k];
            joints_x[k] = x;
            centres_x[k] = x - 0.5 * f64::from(length) * phi.sin();
            x -= f64::from(length) * phi.sin();
        }
        let next: Vec<f64> = (0..n - 1)
            .map(|i| {
                let torque: f64 = (i..n - 1).map(|j| -f64::from(mass) * g * (centres_x[j] - joints_x[i])).sum();
                f64::from(targets[i + 1]) + torque / f64::from(stiffness)
            })
            .collect();
        theta = next;
    }
    s.hold = std::iter::once(targets[0]).chain(theta.iter().map(|&t| t as f32)).collect();
    s.explode_speed = 30.0;
    s.moving_window = (1, 61);
    s.description = format!(
        "{n} capsule links ({length} m, {mass} kg) on hinges (a yaw base, then five pitch joints) with spring motors \
         ({stiffness} N·m/rad, {damping} N·m·s/rad) toward a pose; error: distance from the static equilibrium under gravity"
    );
    s
}

/// Like [`ragdoll_pile`], with limits: hinge knees and elbows (±1.2 rad about the body's
/// lateral axis) and cone-limited shoulders and hips (0.8 rad swing, ±0.5 rad twist about the
/// limb), dropped lying down in a pile for 10 s.
fn ragdoll_limits(count: usize, steps: usize) -> Scene {
    let mut s = Scene::new("ragdoll_limits", steps, MainMetric::JointViolation);
    s.push(BodySpec::ground());
    let (parts, joints) = ragdoll_parts();
    let middle = Vec3::new(0.0, 0.9, 0.0);
    for k in 0..count {
        let turn = Quat::from_rotation_y(k as f32 * 0.37 * PI) * Quat::from_rotation_x(FRAC_PI_2);
        let base = Vec3::new(0.0, 0.3 + 0.45 * k as f32, 0.0);
        let first = s.bodies.len();
        for (shape, centre) in &parts {
            let p = base + turn * (*centre - middle);
            s.push(BodySpec::dense(shape.clone(), p).rotated(turn));
        }
        for &(a, b, point) in &joints {
            let kind = match b {
                // Elbows and knees.
                5 | 6 | 9 | 10 => JointKind::Hinge { axis: Vec3::X, limit: Some(1.2), motor: None },
                // Shoulders and hips: the limb hangs down from the joint.
                3 | 4 | 7 | 8 => JointKind::Cone { axis: Vec3::NEG_Y, swing: 0.8, twist: 0.5 },
                _ => JointKind::Ball,
            };
            s.joints.push(JointSpec {
                kind,
                body_a: Some(first + a),
                body_b: first + b,
                anchor_a: point - parts[a].1,
                anchor_b: point - parts[b].1,
                ref_length: (parts[a].1 - parts[b].1).length(),
            });
        }
    }
    s.keep_above_ground();
    s.explode_speed = 30.0;
    s.moving_window = (5, 65);
    s.description = format!(
        "{count} ragdolls of 11 parts with hinge knees and elbows (±1.2 rad) and cone-limited shoulders and hips \
         (0.8 rad swing, ±0.5 rad twist), dropped lying down in a pile onto the ground, 10 s"
    );
    s
}

/// The car's ground: gentle bumps, 0.15 m high, about 8 m apart.
fn car_ground(x: f32, z: f32) -> f32 {
    0.15 * (0.8 * x).sin() * (0.5 * z).cos()
}

/// A 300 kg car (a 2.4 × 0.4 × 1.2 m box) on four 15 kg, 0.4 m wheels, each on a hinge
/// about the car's lateral axis driven by a velocity motor (10 rad/s, 500 N·m·s/rad, at
/// most 150 N·m), set down on a bumpy 60 × 20 m heightfield (121 × 41 points): it drives
/// 36 m in 10 s (rapier's: 35 m). Error: the hinges' violation under the load of the bumps.
fn car(steps: usize) -> Scene {
    let mut s = Scene::new("car", steps, MainMetric::JointViolation);
    let (nx, nz, sx, sz) = (121usize, 41usize, 60.0f32, 20.0f32);
    let mut heights = Vec::with_capacity(nx * nz);
    for i in 0..nz {
        for j in 0..nx {
            let x = (j as f32 / (nx - 1) as f32 - 0.5) * sx;
            let z = (i as f32 / (nz - 1) as f32 - 0.5) * sz;
            heights.push(car_ground(x, z));
        }
    }
    s.push(BodySpec::fixed(ShapeDesc::HeightField { heights, rows: nz, cols: nx, scale: Vec3::new(sx, 1.0, sz) }, Vec3::ZERO));
    let radius = 0.4;
    let start = Vec3::new(-25.0, 0.15 + radius + 0.35 + 0.05, 0.0);
    let chassis = s.push(BodySpec::dynamic(ShapeDesc::Cuboid { half_extents: Vec3::new(1.2, 0.2, 0.6) }, 300.0, start));
    for (dx, dz) in [(0.9f32, 0.8f32), (0.9, -0.8), (-0.9, 0.8), (-0.9, -0.8)] {
        let offset = Vec3::new(dx, -0.35, dz);
        let wheel = s.push(BodySpec::dynamic(ShapeDesc::Sphere { radius }, 15.0, start + offset));
        // Forward along +x rolls a wheel about −z.
        let motor = SpringMotor { target: 0.0, target_velocity: -10.0, stiffness: 0.0, damping: 500.0, max_torque: 150.0 };
        s.joints.push(JointSpec {
            kind: JointKind::Hinge { axis: Vec3::Z, limit: None, motor: Some(motor) },
            body_a: Some(chassis),
            body_b: wheel,
            anchor_a: offset,
            anchor_b: Vec3::ZERO,
            ref_length: radius,
        });
    }
    s.containment.push(Containment { bodies: None, point: Vec3::new(0.0, -0.3, 0.0), normal: Vec3::Y });
    s.explode_speed = 30.0;
    s.moving_window = (5, 65);
    s.description = "a 300 kg car on four 0.4 m wheels, hinges with velocity motors (10 rad/s, 500 N·m·s/rad, 150 N·m), driving along +x across a bumpy 60 × 20 m heightfield (121 × 41 points) for 10 s".to_string();
    s
}

/// A small deterministic generator (xorshift) for the jitter of loose grids.
pub struct Jitter(u64);

impl Jitter {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Jitter(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// Uniform in [-1, 1).
    pub fn next(&mut self) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }

    /// A vector with components uniform in [-scale, scale).
    pub fn vec3(&mut self, scale: f32) -> Vec3 {
        Vec3::new(self.next(), self.next(), self.next()) * scale
    }
}

/// `n³` balls dropped as a loose grid into a pit with four box walls.
fn balls(name: &'static str, n: usize, steps: usize) -> Scene {
    let mut s = Scene::new(name, steps, MainMetric::Penetration);
    let radius = 0.25;
    let spacing = 0.6;
    let inner = n as f32 * spacing / 2.0 + 0.5; // inner half-width of the pit
    let thick = 0.25; // wall half-thickness
    let top = 1.0 + n as f32 * spacing + 1.0;
    s.push(BodySpec::ground());
    for (axis, side) in [(0usize, 1.0f32), (0, -1.0), (2, 1.0), (2, -1.0)] {
        let mut half = Vec3::new(inner + 2.0 * thick, top / 2.0, inner + 2.0 * thick);
        half[axis] = thick;
        let mut centre = Vec3::new(0.0, top / 2.0, 0.0);
        centre[axis] = side * (inner + thick);
        s.push(BodySpec::fixed(
            ShapeDesc::Cuboid { half_extents: half },
            centre,
        ));
    }
    let mut jitter = Jitter::new(1);
    let start = -(n as f32 - 1.0) / 2.0 * spacing;
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let p = Vec3::new(
                    start + i as f32 * spacing,
                    1.0 + j as f32 * spacing,
                    start + k as f32 * spacing,
                ) + jitter.vec3(0.04);
                s.push(BodySpec::dense(ShapeDesc::Sphere { radius }, p));
            }
        }
    }
    s.keep_above_ground();
    for (axis, side) in [
        (Vec3::X, 1.0f32),
        (Vec3::X, -1.0),
        (Vec3::Z, 1.0),
        (Vec3::Z, -1.0),
    ] {
        // Centres must stay on the inner side of each wall's outer face.
        s.containment.push(Containment {
            bodies: None,
            point: axis * side * (inner + 2.0 * thick),
            normal: -axis * side,
        });
    }
    s.explode_speed = 30.0;
    s.settle_steps = steps * 2 / 3;
    s.moving_window = (30, 90);
    s.description = format!(
        "{} spheres r={radius} m in a loose grid (spacing {spacing} m, jitter ±4 cm) dropped into a {:.1} m wide pit",
        n * n * n,
        2.0 * inner
    );
    s
}

/// A pyramid of 1 m boxes with `base` boxes in the bottom row (base·(base+1)/2 boxes).
fn pyramid(name: &'static str, base: usize, steps: usize) -> Scene {
    let mut s = Scene::new(name, steps, MainMetric::Drift);
    s.push(BodySpec::ground());
    let half = Vec3::splat(0.5);
    let gap = 0.01;
    for row in 0..base {
        let count = base - row;
        for i in 0..count {
            let x = (i as f32 - (count as f32 - 1.0) / 2.0) * (1.0 + gap);
            let y = 0.5 + row as f32;
            s.push(
                BodySpec::dense(
                    ShapeDesc::Cuboid { half_extents: half },
                    Vec3::new(x, y, 0.0),
                )
                .resting(),
            );
        }
    }
    s.keep_above_ground();
    s.explode_speed = 10.0;
    s.description = format!(
        "{} boxes of 1 m in a 2D pyramid, base {base}, rows touching, 1 cm gaps in a row",
        base * (base + 1) / 2
    );
    s
}

/// A tower of `n` 1 m boxes standing on the ground, each touching the next.
fn stack(n: usize, steps: usize) -> Scene {
    let mut s = Scene::new("stack", steps, MainMetric::Drift);
    s.push(BodySpec::ground());
    for i in 0..n {
        let p = Vec3::new(0.0, 0.5 + i as f32, 0.0);
        s.push(
            BodySpec::dense(
                ShapeDesc::Cuboid {
                    half_extents: Vec3::splat(0.5),
                },
                p,
            )
            .resting(),
        );
    }
    s.keep_above_ground();
    s.explode_speed = 10.0;
    s.description = format!("a tower of {n} boxes of 1 m, touching");
    s
}

/// A staggered brick wall, `width` bricks per row and `height` rows; odd rows shifted by half a brick.
fn wall((width, height): (usize, usize), steps: usize) -> Scene {
    let mut s = Scene::new("wall", steps, MainMetric::Drift);
    s.push(BodySpec::ground());
    let half = Vec3::new(0.5, 0.25, 0.25);
    let gap = 0.01;
    let pitch = 1.0 + gap;
    let column = |i: usize| (i as f32 - (width as f32 - 1.0) / 2.0) * pitch;
    for row in 0..height {
        let y = 0.25 + 0.5 * row as f32;
        let brick = |s: &mut Scene, x: f32, half: Vec3| {
            s.push(
                BodySpec::dense(
                    ShapeDesc::Cuboid { half_extents: half },
                    Vec3::new(x, y, 0.0),
                )
                .resting(),
            );
        };
        if row % 2 == 0 {
            for i in 0..width {
                brick(&mut s, column(i), half);
            }
        } else {
            // Shifted by half a brick, with a half brick at each end so nothing overhangs.
            let half_brick = Vec3::new(0.25, half.y, half.z);
            brick(&mut s, column(0) - 0.25, half_brick);
            for i in 0..width - 1 {
                brick(&mut s, column(i) + pitch / 2.0, half);
            }
            brick(&mut s, column(width - 1) + 0.25, half_brick);
        }
    }
    s.keep_above_ground();
    s.explode_speed = 10.0;
    s.description = format!(
        "{width} bricks wide × {height} rows, staggered (odd rows {} bricks and two half bricks), bricks 1 × 0.5 × 0.5 m, 1 cm gaps in a row, {} bodies",
        width - 1,
        s.bodies.len() - 1
    );
    s
}

/// Capsule link used by the chains: radius, half-height, joint spacing and mass.
const LINK_RADIUS: f32 = 0.05;
const LINK_HALF_HEIGHT: f32 = 0.15;
const LINK_LENGTH: f32 = 0.5;
const LINK_MASS: f32 = 1.0;

fn link_shape() -> ShapeDesc {
    ShapeDesc::Capsule {
        radius: LINK_RADIUS,
        half_height: LINK_HALF_HEIGHT,
    }
}

/// `n` capsule links joined by ball joints, hanging from a fixed point, released horizontally.
///
/// The joints sit 5 cm beyond each capsule tip, so neighbouring links only touch when the chain
/// folds sharply (by more than about 120°).
fn chain(name: &'static str, n: usize, dt: f32, steps: usize) -> Scene {
    let mut s = Scene::new(name, steps, MainMetric::JointViolation);
    s.dt = dt;
    let pivot = Vec3::new(0.0, n as f32 * LINK_LENGTH + 1.0, 0.0);
    // Local +Y along world +X.
    let along_x = Quat::from_rotation_z(-FRAC_PI_2);
    let half = LINK_LENGTH / 2.0;
    for i in 0..n {
        let p = pivot + Vec3::X * (LINK_LENGTH * (i as f32 + 0.5));
        let b = s.push(BodySpec::dynamic(link_shape(), LINK_MASS, p).rotated(along_x));
        let (body_a, anchor_a) = if i == 0 {
            (None, pivot)
        } else {
            (Some(b - 1), Vec3::Y * half)
        };
        s.joints.push(JointSpec {
            kind: JointKind::Ball,
            body_a,
            body_b: b,
            anchor_a,
            anchor_b: -Vec3::Y * half,
            ref_length: LINK_LENGTH,
        });
    }
    let length = n as f32 * LINK_LENGTH;
    s.energy_scale = Some(n as f32 * LINK_MASS * GRAVITY.length() * length);
    // Free fall from the chain's length gives sqrt(2 g L); the whip at the free end goes faster.
    s.explode_speed = 4.0 * (2.0 * GRAVITY.length() * length).sqrt();
    s.settle_steps = steps;
    s.moving_window = (1, steps.min(60));
    s.description = format!(
        "{n} capsule links (r {LINK_RADIUS} m, {LINK_LENGTH} m apart, {LINK_MASS} kg) on ball joints, hanging from a fixed point, released horizontally, dt = {dt:.4} s; no ground"
    );
    s
}

/// `n` capsule links on ball joints in a straight line tilted 0.2 rad from the vertical, the
/// lowest tip 1 m above the ground, dropped end first: the top links land at up to
/// `√(2 g h)` (20 m/s for 40 links, a third of a link a step) onto the links that landed
/// before them, which the joints tie to them. Every step's deepest overlap is sampled.
fn chain_drop(n: usize, steps: usize) -> Scene {
    let mut s = Scene::new("chain_drop", steps, MainMetric::Penetration);
    s.push(BodySpec::ground());
    let tilt = Quat::from_rotation_z(-0.2);
    let along = tilt * Vec3::Y;
    let half = LINK_LENGTH / 2.0;
    // The lowest link's centre, its lower tip (half-height plus radius below it) 1 m up.
    let first = Vec3::Y * 1.0 + along * (LINK_HALF_HEIGHT + LINK_RADIUS);
    for i in 0..n {
        let b = s.push(BodySpec::dynamic(link_shape(), LINK_MASS, first + along * (LINK_LENGTH * i as f32)).rotated(tilt));
        if i > 0 {
            s.joints.push(JointSpec {
                kind: JointKind::Ball,
                body_a: Some(b - 1),
                body_b: b,
                anchor_a: Vec3::Y * half,
                anchor_b: -Vec3::Y * half,
                ref_length: LINK_LENGTH,
            });
        }
    }
    s.keep_above_ground();
    s.penetration_every = 1;
    let height = 1.0 + n as f32 * LINK_LENGTH;
    s.explode_speed = 4.0 * (2.0 * GRAVITY.length() * height).sqrt();
    s.settle_steps = steps;
    s.moving_window = (1, steps.min(60));
    s.description = format!(
        "{n} capsule links (r {LINK_RADIUS} m, {LINK_LENGTH} m apart, {LINK_MASS} kg) on ball joints, a straight line 0.2 rad off the vertical dropped end first from 1 m onto the ground, piling up"
    );
    s
}

/// An `n × n` net of small balls joined by distance constraints, pinned at two corners.
fn joint_grid(n: usize, steps: usize) -> Scene {
    let mut s = Scene::new("joint_grid", steps, MainMetric::JointViolation);
    let spacing = 0.25;
    let radius = 0.05;
    let mass = 0.1;
    let height = 2.0 * n as f32 * spacing + 2.0;
    let start = -(n as f32 - 1.0) / 2.0 * spacing;
    let index = |i: usize, j: usize| i * n + j;
    for i in 0..n {
        for j in 0..n {
            let p = Vec3::new(
                start + i as f32 * spacing,
                height,
                start + j as f32 * spacing,
            );
            s.push(BodySpec::dynamic(ShapeDesc::Sphere { radius }, mass, p));
        }
    }
    for i in 0..n {
        for j in 0..n {
            let here = index(i, j);
            for (di, dj) in [(1usize, 0usize), (0, 1)] {
                if i + di < n && j + dj < n {
                    s.joints.push(JointSpec {
                        kind: JointKind::Distance { length: spacing },
                        body_a: Some(here),
                        body_b: index(i + di, j + dj),
                        anchor_a: Vec3::ZERO,
                        anchor_b: Vec3::ZERO,
                        ref_length: spacing,
                    });
                }
            }
        }
    }
    for corner in [index(0, 0), index(n - 1, 0)] {
        s.joints.push(JointSpec {
            kind: JointKind::Ball,
            body_a: None,
            body_b: corner,
            anchor_a: s.bodies[corner].position,
            anchor_b: Vec3::ZERO,
            ref_length: spacing,
        });
    }
    let side = (n - 1) as f32 * spacing;
    s.energy_scale = Some((n * n) as f32 * mass * GRAVITY.length() * side);
    s.explode_speed = 4.0 * (2.0 * GRAVITY.length() * side * 1.5).sqrt();
    s.moving_window = (1, steps.min(60));
    s.description = format!(
        "{n}×{n} balls (r {radius} m, {mass} kg) {spacing} m apart joined by {} distance constraints (rapier: rope joints of that length), two corners pinned by ball joints to the world; no ground",
        2 * n * (n - 1)
    );
    s
}

/// A ragdoll part: its shape and its centre in the standing frame.
type Part = (ShapeDesc, Vec3);
/// A ragdoll joint: parent part, child part, joint point in the standing frame.
type PartJoint = (usize, usize, Vec3);

/// One ragdoll's parts in its standing frame (feet near y = 0), and its joints.
fn ragdoll_parts() -> (Vec<Part>, Vec<PartJoint>) {
    let cap = |radius, half_height| ShapeDesc::Capsule {
        radius,
        half_height,
    };
    let cube = |x, y, z| ShapeDesc::Cuboid {
        half_extents: Vec3::new(x, y, z),
    };
    let parts = vec![
        (cube(0.15, 0.1, 0.1), Vec3::new(0.0, 1.05, 0.0)), // 0 pelvis
        (cube(0.18, 0.2, 0.1), Vec3::new(0.0, 1.4, 0.0)),  // 1 torso
        (ShapeDesc::Sphere { radius: 0.1 }, Vec3::new(0.0, 1.75, 0.0)), // 2 head
        (cap(0.05, 0.12), Vec3::new(0.28, 1.4, 0.0)),      // 3 upper arm R
        (cap(0.05, 0.12), Vec3::new(-0.28, 1.4, 0.0)),     // 4 upper arm L
        (cap(0.045, 0.12), Vec3::new(0.28, 1.02, 0.0)),    // 5 forearm R
        (cap(0.045, 0.12), Vec3::new(-0.28, 1.02, 0.0)),   // 6 forearm L
        (cap(0.06, 0.16), Vec3::new(0.09, 0.71, 0.0)),     // 7 thigh R
        (cap(0.06, 0.16), Vec3::new(-0.09, 0.71, 0.0)),    // 8 thigh L
        (cap(0.05, 0.16), Vec3::new(0.09, 0.25, 0.0)),     // 9 shin R
        (cap(0.05, 0.16), Vec3::new(-0.09, 0.25, 0.0)),    // 10 shin L
    ];
    // (parent, child, joint point in the standing frame), each in a gap between the two parts.
    let joints = vec![
        (0, 1, Vec3::new(0.0, 1.175, 0.0)),
        (1, 2, Vec3::new(0.0, 1.625, 0.0)),
        (1, 3, Vec3::new(0.28, 1.59, 0.0)),
        (1, 4, Vec3::new(-0.28, 1.59, 0.0)),
        (3, 5, Vec3::new(0.28, 1.2075, 0.0)),
        (4, 6, Vec3::new(-0.28, 1.2075, 0.0)),
        (0, 7, Vec3::new(0.09, 0.94, 0.0)),
        (0, 8, Vec3::new(-0.09, 0.94, 0.0)),
        (7, 9, Vec3::new(0.09, 0.475, 0.0)),
        (8, 10, Vec3::new(-0.09, 0.475, 0.0)),
    ];
    (parts, joints)
}

/// `count` ragdolls (11 parts, 10 ball joints each) dropped lying down onto each other.
fn ragdoll_pile(count: usize, steps: usize) -> Scene {
    let mut s = Scene::new("ragdoll_pile", steps, MainMetric::JointViolation);
    s.push(BodySpec::ground());
    let (parts, joints) = ragdoll_parts();
    let middle = Vec3::new(0.0, 0.9, 0.0);
    for k in 0..count {
        // Lie on the back (standing Y axis along world Z), then turn about the vertical.
        let turn = Quat::from_rotation_y(k as f32 * 0.37 * PI) * Quat::from_rotation_x(FRAC_PI_2);
        let base = Vec3::new(0.0, 0.3 + 0.45 * k as f32, 0.0);
        let first = s.bodies.len();
        for (shape, centre) in &parts {
            let p = base + turn * (*centre - middle);
            s.push(BodySpec::dense(shape.clone(), p).rotated(turn));
        }
        for &(a, b, point) in &joints {
            s.joints.push(JointSpec {
                kind: JointKind::Ball,
                body_a: Some(first + a),
                body_b: first + b,
                anchor_a: point - parts[a].1,
                anchor_b: point - parts[b].1,
                ref_length: (parts[a].1 - parts[b].1).length(),
            });
        }
    }
    s.keep_above_ground();
    s.explode_speed = 30.0;
    s.moving_window = (5, 65);
    s.description = format!(
        "{count} ragdolls of 11 parts (boxes, sphere, capsules) and 10 ball joints each, dropped lying down in a pile onto the ground"
    );
    s
}

/// A 1000 kg ball hanging from a chain of ten 1 kg links, released 30° from the vertical.
fn mass_ratio(steps: usize) -> Scene {
    let mut s = Scene::new("mass_ratio", steps, MainMetric::JointViolation);
    let n = 10;
    let ball_radius = 0.5;
    let ball_mass = 1000.0;
    let pivot = Vec3::new(0.0, n as f32 * LINK_LENGTH + 2.0 * ball_radius + 2.0, 0.0);
    let tilt = Quat::from_rotation_z(PI / 6.0);
    let half = LINK_LENGTH / 2.0;
    for i in 0..n {
        let p = pivot + tilt * (-Vec3::Y * (LINK_LENGTH * (i as f32 + 0.5)));
        let b = s.push(BodySpec::dynamic(link_shape(), LINK_MASS, p).rotated(tilt));
        let (body_a, anchor_a) = if i == 0 {
            (None, pivot)
        } else {
            (Some(b - 1), -Vec3::Y * half)
        };
        s.joints.push(JointSpec {
            kind: JointKind::Ball,
            body_a,
            body_b: b,
            anchor_a,
            anchor_b: Vec3::Y * half,
            ref_length: LINK_LENGTH,
        });
    }
    let hook = ball_radius + 0.05;
    let end = pivot + tilt * (-Vec3::Y * (LINK_LENGTH * n as f32));
    let ball = s.push(
        BodySpec::dynamic(
            ShapeDesc::Sphere {
                radius: ball_radius,
            },
            ball_mass,
            end + tilt * (-Vec3::Y * hook),
        )
        .rotated(tilt),
    );
    s.joints.push(JointSpec {
        kind: JointKind::Ball,
        body_a: Some(ball - 1),
        body_b: ball,
        anchor_a: -Vec3::Y * half,
        anchor_b: Vec3::Y * hook,
        ref_length: LINK_LENGTH,
    });
    let drop = (n as f32 * LINK_LENGTH + hook) * (1.0 - (PI / 6.0).cos());
    s.energy_scale = Some(ball_mass * GRAVITY.length() * drop);
    s.explode_speed = 20.0;
    s.moving_window = (1, 61);
    s.description = format!(
        "a {ball_mass} kg ball (r {ball_radius} m) on a chain of {n} capsule links of {LINK_MASS} kg (ratio 1:1000), ball joints, released from rest 30° off the vertical; no ground"
    );
    s
}

/// A 1000 kg slab resting on four 1 kg cubes standing on the ground.
fn heavy_on_light(steps: usize) -> Scene {
    let mut s = Scene::new("heavy_on_light", steps, MainMetric::Penetration);
    s.push(BodySpec::ground());
    let small = 0.25;
    for (x, z) in [(-0.6, -0.6), (0.6, -0.6), (-0.6, 0.6), (0.6, 0.6)] {
        let p = Vec3::new(x, small, z);
        s.push(
            BodySpec::dynamic(
                ShapeDesc::Cuboid {
                    half_extents: Vec3::splat(small),
                },
                1.0,
                p,
            )
            .resting(),
        );
    }
    let slab = Vec3::new(1.0, 0.25, 1.0);
    s.push(
        BodySpec::dynamic(
            ShapeDesc::Cuboid { half_extents: slab },
            1000.0,
            Vec3::new(0.0, 2.0 * small + slab.y, 0.0),
        )
        .resting(),
    );
    s.keep_above_ground();
    s.explode_speed = 10.0;
    s.description =
        "a 1000 kg slab (2 × 0.5 × 2 m) resting on four 1 kg cubes of 0.5 m (ratio 1000:1), all touching at start".into();
    s
}

/// A 0.1 m ball at 300 m/s flying at a fixed wall 0.1 m thick (no gravity).
fn fast_projectile(steps: usize) -> Scene {
    let mut s = Scene::new("fast_projectile", steps, MainMetric::Intrusion);
    let radius = 0.1;
    let wall_x = 7.3;
    let thick = 0.05;
    s.push(BodySpec::fixed(
        ShapeDesc::Cuboid {
            half_extents: Vec3::new(thick, 1.0, 1.0),
        },
        Vec3::new(wall_x, 1.0, 0.0),
    ));
    let mut ball = BodySpec::dynamic(ShapeDesc::Sphere { radius }, 1.0, Vec3::new(0.0, 1.0, 0.0));
    ball.linear_velocity = Vec3::new(300.0, 0.0, 0.0);
    ball.gravity_scale = 0.0;
    ball.ccd = true;
    let b = s.push(ball);
    s.containment.push(Containment {
        bodies: Some(vec![b]),
        point: Vec3::new(wall_x + thick, 0.0, 0.0),
        normal: -Vec3::X,
    });
    s.probe = Some(IntrusionProbe {
        body: b,
        point: Vec3::new(wall_x - thick, 0.0, 0.0),
        normal: -Vec3::X,
        offset: radius,
    });
    s.penetration_every = 1;
    s.explode_speed = 310.0;
    s.settle_steps = 10;
    s.moving_window = (0, 2);
    s.description = format!(
        "a ball r {radius} m, 1 kg, at 300 m/s (5 m per step) towards a fixed wall {} m thick {wall_x} m away; no gravity on the ball; rapier: CCD enabled on the ball",
        2.0 * thick
    );
    s
}

/// `n` balls spawned at (almost) one point, no gravity: how fast do they fly apart?
fn deep_overlap(n: usize, steps: usize) -> Scene {
    let mut s = Scene::new("deep_overlap", steps, MainMetric::MaxSpeed);
    s.gravity = Vec3::ZERO;
    let radius = 0.5;
    let mut jitter = Jitter::new(7);
    for _ in 0..n {
        s.push(BodySpec::dynamic(
            ShapeDesc::Sphere { radius },
            1.0,
            jitter.vec3(0.001),
        ));
    }
    s.penetration_every = 1;
    s.separated_below = Some(0.01 * radius);
    s.explode_speed = 50.0;
    s.moving_window = (0, steps.min(60));
    s.description = format!(
        "{n} balls r {radius} m, 1 kg, spawned within 1 mm of one point, no gravity, no ground"
    );
    s
}

/// A 100 m slab on the ground with 0.01 m balls and cubes on top.
fn tiny_and_huge(n: usize, steps: usize) -> Scene {
    let mut s = Scene::new("tiny_and_huge", steps, MainMetric::Penetration);
    s.push(BodySpec::ground());
    let slab = Vec3::new(50.0, 1.0, 50.0);
    s.push(
        BodySpec::dense(
            ShapeDesc::Cuboid { half_extents: slab },
            Vec3::new(0.0, slab.y, 0.0),
        )
        .resting(),
    );
    let top = 2.0 * slab.y;
    let tiny = 0.005;
    let spacing = 0.05;
    let mut small = Vec::new();
    for i in 0..n {
        for j in 0..n {
            let x = (i as f32 - (n as f32 - 1.0) / 2.0) * spacing;
            let z = (j as f32 - (n as f32 - 1.0) / 2.0) * spacing;
            // A cube resting on the slab and a ball dropped from 2 cm next to it.
            small.push(
                s.push(
                    BodySpec::dense(
                        ShapeDesc::Cuboid {
                            half_extents: Vec3::splat(tiny),
                        },
                        Vec3::new(x, top + tiny, z),
                    )
                    .resting(),
                ),
            );
            small.push(s.push(BodySpec::dense(
                ShapeDesc::Sphere { radius: tiny },
                Vec3::new(x + spacing / 2.0, top + tiny + 0.02, z),
            )));
        }
    }
    s.keep_above_ground();
    s.containment.push(Containment {
        bodies: Some(small),
        point: Vec3::new(0.0, top, 0.0),
        normal: Vec3::Y,
    });
    s.touch_tolerance = 0.0005;
    s.explode_speed = 10.0;
    s.description = format!(
        "a dynamic 100 × 2 × 100 m slab ({:.0e} kg) on the ground with {} cubes and {} balls of 0.01 m on top (balls dropped from 2 cm)",
        DENSITY * 8.0 * slab.x * slab.y * slab.z,
        n * n,
        n * n
    );
    s
}

/// A point mass on a chain of the seed's distance constraints: 10 light links of 1 kg, 0.5 m
/// apart, ending in a bob 10⁴ times heavier, released horizontally. No ground.
fn heavy_bob(steps: usize) -> Scene {
    let mut s = Scene::new("heavy_bob", steps, MainMetric::JointViolation);
    let n = 11;
    let spacing = 0.5;
    let pivot = Vec3::new(0.0, n as f32 * spacing + 2.0, 0.0);
    for i in 0..n {
        let heavy = i == n - 1;
        let (radius, mass) = if heavy { (0.2, 1.0e4) } else { (0.02, 1.0) };
        let b = s.push(BodySpec::dynamic(ShapeDesc::Sphere { radius }, mass, pivot + Vec3::X * (spacing * (i + 1) as f32)));
        s.joints.push(JointSpec {
            kind: JointKind::Distance { length: spacing },
            body_a: if i == 0 { None } else { Some(b - 1) },
            body_b: b,
            anchor_a: if i == 0 { pivot } else { Vec3::ZERO },
            anchor_b: Vec3::ZERO,
            ref_length: spacing,
        });
    }
    let length = n as f32 * spacing;
    s.energy_scale = Some(1.0e4 * GRAVITY.length() * length);
    s.explode_speed = 4.0 * (2.0 * GRAVITY.length() * length).sqrt();
    s.moving_window = (1, 61);
    s.description = format!(
        "{} point links (1 kg, {spacing} m apart) on distance constraints ending in a 10⁴ kg bob (ratio 1:10⁴), released horizontally; no ground",
        n - 1
    );
    s
}

/// The seed's distance constraint in bulk: `n` small balls of 0.1 kg, 0.125 m apart (exact in
/// f32, so the joints start exact 100 m out), hanging from a fixed point and released
/// horizontally. Balls that are not neighbours collide when the chain folds.
fn distance_chain(n: usize, steps: usize) -> Scene {
    let mut s = Scene::new("distance_chain", steps, MainMetric::JointViolation);
    let spacing = 0.125;
    let pivot = Vec3::new(0.0, n as f32 * spacing + 1.0, 0.0);
    for i in 0..n {
        let b = s.push(BodySpec::dynamic(ShapeDesc::Sphere { radius: 0.02 }, 0.1, pivot + Vec3::X * (spacing * (i + 1) as f32)));
        s.joints.push(JointSpec {
            kind: JointKind::Distance { length: spacing },
            body_a: if i == 0 { None } else { Some(b - 1) },
            body_b: b,
            anchor_a: if i == 0 { pivot } else { Vec3::ZERO },
            anchor_b: Vec3::ZERO,
            ref_length: spacing,
        });
    }
    let length = n as f32 * spacing;
    s.energy_scale = Some(n as f32 * 0.1 * GRAVITY.length() * length);
    s.explode_speed = 4.0 * (2.0 * GRAVITY.length() * length).sqrt();
    s.moving_window = (1, steps.min(60));
    s.description = format!("{n} balls (r 0.02 m, 0.1 kg) {spacing} m apart on the seed's distance constraints, released horizontally; no ground");
    s
}

/// Four 1 m boxes of 1, 10, 100 and 1000 kg from the bottom up, resting on the ground.
fn heavy_tower(steps: usize) -> Scene {
    let mut s = Scene::new("heavy_tower", steps, MainMetric::Drift);
    s.push(BodySpec::ground());
    for (i, mass) in [1.0, 10.0, 100.0, 1000.0].into_iter().enumerate() {
        let cube = ShapeDesc::Cuboid { half_extents: Vec3::splat(0.5) };
        s.push(BodySpec::dynamic(cube, mass, Vec3::new(0.0, 0.5 + i as f32, 0.0)).resting());
    }
    s.keep_above_ground();
    s.explode_speed = 10.0;
    s.description = "a tower of four 1 m boxes of 1, 10, 100 and 1000 kg from the bottom up (ratio 1:1000)".into();
    s
}

/// A 100 kg box resting on a 1 kg box on the ground.
fn heavy_pair(steps: usize) -> Scene {
    let mut s = Scene::new("heavy_pair", steps, MainMetric::Penetration);
    s.push(BodySpec::ground());
    let cube = ShapeDesc::Cuboid { half_extents: Vec3::splat(0.5) };
    s.push(BodySpec::dynamic(cube.clone(), 1.0, Vec3::new(0.0, 0.5, 0.0)).resting());
    s.push(BodySpec::dynamic(cube, 100.0, Vec3::new(0.0, 1.5, 0.0)).resting());
    s.keep_above_ground();
    s.explode_speed = 10.0;
    s.description = "a 100 kg box of 1 m resting on a 1 kg box (ratio 1:100)".into();
    s
}

/// A box spinning at 1000 rad/s about its axis of largest inertia, no gravity: its kinetic
/// energy (so its spin) must not change.
fn free_spin(steps: usize) -> Scene {
    let mut s = Scene::new("free_spin", steps, MainMetric::EnergyDrift);
    s.gravity = Vec3::ZERO;
    let shape = ShapeDesc::Cuboid { half_extents: Vec3::new(0.4, 0.1, 0.2) };
    let mut b = BodySpec::dynamic(shape, 1.0, Vec3::new(0.0, 2.0, 0.0));
    let spin = 1000.0;
    b.angular_velocity = Vec3::new(0.0, spin, 0.0);
    // I_yy of a box: m (x² + z²) / 3 with half extents x, z.
    let inertia = (0.4f32 * 0.4 + 0.2 * 0.2) / 3.0;
    s.energy_scale = Some(0.5 * inertia * spin * spin);
    s.push(b);
    s.explode_speed = 1.0;
    s.description = format!("a 0.8 × 0.2 × 0.4 m box of 1 kg spinning at {spin} rad/s about its axis of largest inertia; no gravity");
    s
}

/// Newton's cradle without strings: four touching balls in a row and a fifth striking them at
/// 2 m/s, restitution 1, no gravity. The energy must pass down the row and leave with the last.
fn cradle(steps: usize) -> Scene {
    let mut s = Scene::new("cradle", steps, MainMetric::EnergyLoss);
    s.gravity = Vec3::ZERO;
    let r = 0.1;
    let mut striker = BodySpec::dynamic(ShapeDesc::Sphere { radius: r }, 1.0, Vec3::new(-0.1, 1.0, 0.0));
    striker.linear_velocity = Vec3::new(2.0, 0.0, 0.0);
    striker.restitution = 1.0;
    striker.friction = 0.0;
    s.push(striker);
    for i in 1..5 {
        let mut b = BodySpec::dynamic(ShapeDesc::Sphere { radius: r }, 1.0, Vec3::new(0.1 + 2.0 * r * i as f32, 1.0, 0.0));
        b.restitution = 1.0;
        b.friction = 0.0;
        s.push(b);
    }
    s.energy_scale = Some(0.5 * 1.0 * 2.0 * 2.0);
    s.explode_speed = 5.0;
    s.description = "five balls of 0.1 m in a row, the first striking the other four (touching) at 2 m/s, restitution 1; no gravity".into();
    s
}

/// `n × n` balls of 5 mm radius resting on the ground.
fn tiny_spheres(n: usize, steps: usize) -> Scene {
    let mut s = Scene::new("tiny_spheres", steps, MainMetric::Penetration);
    s.push(BodySpec::ground());
    let r = 0.005;
    for i in 0..n {
        for j in 0..n {
            let p = Vec3::new(4.0 * r * i as f32, r, 4.0 * r * j as f32);
            s.push(BodySpec::dense(ShapeDesc::Sphere { radius: r }, p).resting());
        }
    }
    s.keep_above_ground();
    s.explode_speed = 1.0;
    s.description = format!("{} balls of 5 mm radius resting on the ground", n * n);
    s
}

/// A hemispherical bowl of radius `radius` whose bottom is at the body origin (its rim at
/// `y = radius`), of triangles of about one size: ring `k` of `rings` (at polar angle
/// `k/rings · 90°` from the bottom) has `6k` vertices, and each band between two rings is
/// zipped into `12k − 6` triangles, `6 rings²` in all, wound counter-clockwise seen from
/// inside. (A latitude–longitude bowl would end in a fan of slivers at the bottom, each box
/// there touching dozens of them.)
pub fn bowl_mesh(radius: f32, rings: u32) -> ShapeDesc {
    let mut vertices = vec![Vec3::ZERO];
    let mut start = vec![0u32];
    for ring in 1..=rings {
        start.push(vertices.len() as u32);
        let polar = ring as f32 / rings as f32 * FRAC_PI_2;
        for k in 0..6 * ring {
            let azimuth = k as f32 / (6 * ring) as f32 * 2.0 * PI;
            let dir = Vec3::new(
                polar.sin() * azimuth.cos(),
                -polar.cos(),
                polar.sin() * azimuth.sin(),
            );
            vertices.push(Vec3::Y * radius + dir * radius);
        }
    }
    let mut triangles = Vec::new();
    for ring in 1..=rings {
        // Zip ring − 1 (n_in vertices, 1 at the bottom) to ring (n_out), in azimuth order.
        let (n_in, n_out) = (if ring == 1 { 1 } else { 6 * (ring - 1) }, 6 * ring);
        let (base_in, base_out) = (start[ring as usize - 1], start[ring as usize]);
        let (mut i, mut o) = (0u32, 0u32);
        while i < n_in || o < n_out {
            let inner = |k: u32| base_in + k % n_in;
            let outer = |k: u32| base_out + k % n_out;
            // Advance along whichever ring's next vertex comes first in azimuth.
            let advance_outer = i == n_in || (o < n_out && (o + 1) * n_in <= (i + 1) * n_out);
            if advance_outer || ring == 1 {
                triangles.push([inner(i), outer(o + 1), outer(o)]);
                o += 1;
                if ring == 1 && o == n_out {
                    break;
                }
            } else {
                triangles.push([inner(i), inner(i + 1), outer(o)]);
                i += 1;
            }
        }
    }
    ShapeDesc::TriMesh {
        vertices,
        triangles,
    }
}

/// `25 · layers` boxes of 0.4 m poured (a loose, jittered column of 5 × 5 boxes per layer,
/// each turned at random) into a hemispherical triangle-mesh bowl of radius 3 m: 1,536
/// triangles of about 0.3 m ([`bowl_mesh`] with 16 rings). The boxes fall up to 6 m and settle in a heap; the scene is judged
/// by the heap's overlap at the end, and no box may go through the bowl.
fn mesh_bowl(layers: usize, steps: usize) -> Scene {
    let mut s = Scene::new("mesh_bowl", steps, MainMetric::Penetration);
    let radius = 3.0;
    s.push(BodySpec::fixed(bowl_mesh(radius, 16), Vec3::ZERO));
    let half = Vec3::splat(0.2);
    let mut jitter = Jitter::new(11);
    for layer in 0..layers {
        for i in 0..5 {
            for j in 0..5 {
                // 0.72 m apart: more than a box's diagonal, however it is turned.
                let p = Vec3::new(
                    (i as f32 - 2.0) * 0.72,
                    1.4 + layer as f32 * 0.75,
                    (j as f32 - 2.0) * 0.72,
                ) + jitter.vec3(0.01);
                let axis = jitter.vec3(1.0).normalize_or(Vec3::Y);
                let turn = Quat::from_axis_angle(axis, jitter.next() * PI);
                s.push(BodySpec::dense(ShapeDesc::Cuboid { half_extents: half }, p).rotated(turn));
            }
        }
    }
    // The bowl's bottom is at y = 0: a centre below it went through.
    s.keep_above_ground();
    s.explode_speed = 30.0;
    s.settle_steps = steps * 2 / 3;
    s.moving_window = (30, 90);
    s.description = format!(
        "{} boxes of 0.4 m, turned at random, poured in a loose column into a fixed hemispherical triangle-mesh bowl of radius {radius} m (1,536 triangles of about 0.3 m)",
        25 * layers
    );
    s
}

/// The terrain of the [`terrain`] scene, `y = h(x, z)`: a round basin whose sides rise as
/// 0.02 r² (31° at r = 15 m, 8 m high at the middle of each edge, higher than any body
/// starts, so nothing rolls off), with bumps of ±0.3 m.
fn terrain_height(x: f32, z: f32) -> f32 {
    0.02 * (x * x + z * z) + 0.3 * (0.5 * x).sin() * (0.4 * z).cos()
}

/// Spheres and boxes (`2 · rows²` of each) set down on two opposite slopes of a bumpy 40 m
/// heightfield basin (65 × 65 grid points, 8,192 triangles): the balls roll down across the
/// cells and rock in the basin, the boxes slide down until the slope is below their friction
/// angle. (The motorised car on a heightfield is [`car`].)
fn terrain(rows: usize, steps: usize) -> Scene {
    let mut s = Scene::new("terrain", steps, MainMetric::Penetration);
    let (n, size) = (65, 40.0);
    let coord = |k: usize| (k as f32 / (n - 1) as f32 - 0.5) * size;
    let mut heights = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            heights.push(terrain_height(coord(j), coord(i)));
        }
    }
    s.push(BodySpec::fixed(
        ShapeDesc::HeightField {
            heights,
            rows: n,
            cols: n,
            scale: Vec3::new(size, 1.0, size),
        },
        Vec3::ZERO,
    ));
    let mut jitter = Jitter::new(5);
    let spacing = 1.5;
    for side in [-1.0f32, 1.0] {
        for i in 0..rows {
            for j in 0..2 * rows {
                let x = side * (12.0 + i as f32 * spacing) + jitter.next() * 0.2;
                let z = (j as f32 - (2 * rows) as f32 / 2.0 + 0.5) * spacing + jitter.next() * 0.2;
                let ball = (i + j) % 2 == 0;
                let (shape, extent) = if ball {
                    (ShapeDesc::Sphere { radius: 0.3 }, 0.3)
                } else {
                    (
                        ShapeDesc::Cuboid {
                            half_extents: Vec3::new(0.3, 0.2, 0.25),
                        },
                        0.37,
                    )
                };
                // Above the surface near (x, z): the grid's flat triangles lie above the
                // curved h between grid points by at most a few millimetres.
                let ground = [
                    (-0.5f32, -0.5f32),
                    (-0.5, 0.5),
                    (0.5, -0.5),
                    (0.5, 0.5),
                    (0.0, 0.0),
                ]
                .iter()
                .map(|&(dx, dz)| terrain_height(x + dx, z + dz))
                .fold(f32::MIN, f32::max);
                let mut b = BodySpec::dense(shape, Vec3::new(x, ground + extent + 0.05, z));
                if !ball {
                    b = b.rotated(Quat::from_rotation_y(jitter.next()));
                }
                s.push(b);
            }
        }
    }
    // The basin's lowest point is 0.3 m below y = 0: a centre below that went through.
    s.containment.push(Containment {
        bodies: None,
        point: Vec3::new(0.0, -0.3, 0.0),
        normal: Vec3::Y,
    });
    s.explode_speed = 30.0;
    s.moving_window = (5, 65);
    s.description = format!(
        "{} balls (r 0.3 m) and {} boxes (0.6 × 0.4 × 0.5 m) set down on two opposite slopes (up to 31°) of a bumpy 40 m heightfield basin of 65 × 65 points, rolling and sliding down",
        2 * rows * rows,
        2 * rows * rows
    );
    s
}
