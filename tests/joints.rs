//! Hinges, sliders, welds and limited ball joints: each holds what it locks,
//! keeps its limits, and its motor does what it says. Every tolerance is
//! stated where it is asserted; the long runs are 10 s.

use std::f32::consts::{FRAC_PI_2, PI};
use tether::{
    BallJointDesc, BodyDesc, BodyHandle, FixedJointDesc, HingeJointDesc, JointHandle, JointType, Motor, Quat, Shape,
    SliderJointDesc, Vec3, World, WorldConfig,
};

const DT: f32 = 1.0 / 60.0;
const G: f32 = 9.81;

// Sleeping off: these measure where joints and motors settle, and an island
// slower than the sleep speed would freeze short of it (a lightly damped
// spring motor stopped 0.017 rad from its target).
fn world() -> World {
    World::new(WorldConfig { sleeping: false, ..WorldConfig::default() }).unwrap()
}

fn zero_g() -> World {
    World::new(WorldConfig { gravity: Vec3::ZERO, sleeping: false, ..WorldConfig::default() }).unwrap()
}

fn rod(w: &mut World, half_length: f32, mass: f32, at: Vec3) -> BodyHandle {
    let shape = Shape::Cuboid { half_extents: Vec3::new(half_length, 0.05, 0.05) };
    w.add_body(&BodyDesc::dynamic(shape).mass(mass).position(at)).unwrap()
}

/// The largest linear (m) and angular (rad) violation over `seconds`.
fn run(w: &mut World, joints: &[JointHandle], seconds: f32, mut each: impl FnMut(&World, usize)) -> (f32, f32) {
    let (mut lin, mut ang) = (0.0f32, 0.0f32);
    for step in 0..(seconds / DT).round() as usize {
        w.step(DT).unwrap();
        for &j in joints {
            lin = lin.max(w.joint_violation(j).unwrap());
            ang = ang.max(w.joint_angular_violation(j).unwrap());
        }
        each(w, step);
    }
    (lin, ang)
}

/// A rod hinged at one end to the world about z, released horizontal: the
/// axis stays aligned within 1e-4 rad and the anchor within 1e-4 m for
/// 10 s, the motion stays in the hinge's plane, and the swing keeps its
/// energy (the top of the swing stays within 2% of horizontal).
#[test]
fn a_hinge_keeps_its_axis_and_anchor() {
    let mut w = world();
    let body = rod(&mut w, 0.5, 1.0, Vec3::new(0.5, 2.0, 0.0));
    let j = w
        .add_joint(HingeJointDesc::new(None, body, Vec3::new(0.0, 2.0, 0.0), Vec3::new(-0.5, 0.0, 0.0), Vec3::Z, Vec3::Z))
        .unwrap();
    assert_eq!(w.joint_type(j).unwrap(), JointType::Hinge);
    let mut highest_late = f32::MIN;
    let (lin, ang) = run(&mut w, &[j], 10.0, |w, step| {
        let b = w.body(body).unwrap();
        assert!(b.position.z.abs() < 1e-4, "left the hinge's plane: z = {}", b.position.z);
        if step > 480 {
            highest_late = highest_late.max(b.position.y);
        }
    });
    assert!(lin < 1e-4 && ang < 1e-4, "anchor {lin:e} m, axis {ang:e} rad");
    assert!(highest_late > 2.0 - 0.02 * 0.5, "the swing lost energy: top at {highest_late}");
}

/// A compound pendulum's small-swing period is `2π √(I_pivot / (m g d))`;
/// for a uniform rod of length L hinged at its end, `I_pivot = m L²/3`
/// (thin rod; the 0.1 m square section adds `m (0.1² )/12`) and `d = L/2`.
/// The measured period (between downward zero crossings of the angular
/// velocity) agrees within 0.5%, and the hinge angle (0 where the joint
/// was added, hanging) tracks the rod's within 1e-4 rad.
#[test]
fn a_hinged_pendulum_has_the_closed_form_period() {
    let mut w = world();
    let (half, m) = (0.5f32, 2.0f32);
    let body = rod(&mut w, half, m, Vec3::new(0.0, 2.0 - half, 0.0));
    // The rod hangs down from the pivot: turn it so its long axis is -y.
    w.set_rotation(body, Quat::from_rotation_z(FRAC_PI_2)).unwrap();
    let j = w
        .add_joint(HingeJointDesc::new(None, body, Vec3::new(0.0, 2.0, 0.0), Vec3::new(half, 0.0, 0.0), Vec3::Z, Vec3::Z))
        .unwrap();
    let amplitude = 0.05f32;
    // Swing out by `amplitude` about the pivot.
    let pivot = Vec3::new(0.0, 2.0, 0.0);
    let turn = Quat::from_rotation_z(amplitude);
    w.set_rotation(body, turn * Quat::from_rotation_z(FRAC_PI_2)).unwrap();
    w.set_position(body, pivot + turn * Vec3::new(0.0, -half, 0.0)).unwrap();
    let length = 2.0 * half;
    let inertia = m * length * length / 3.0 + m * (0.1f32 * 0.1) / 12.0;
    let expected = 2.0 * PI * (inertia / (m * G * half)).sqrt();
    let mut crossings = Vec::new();
    let mut last = (0.0f32, 0.0f32);
    let mut t = 0.0f32;
    for _ in 0..(10.0 / DT) as usize {
        w.step(DT).unwrap();
        t += DT;
        let (angle, rate) = w.joint_position(j).unwrap().unwrap();
        // The hinge angle is the rod's turn since the joint was added.
        let b = w.body(body).unwrap();
        let rod_angle = (b.position.x - pivot.x).atan2(pivot.y - b.position.y);
        assert!((angle - rod_angle).abs() < 1e-4, "angle {angle} vs the rod's {rod_angle}");
        if last.1 > 0.0 && rate <= 0.0 {
            crossings.push(t - DT * rate / (rate - last.1));
        }
        last = (angle, rate);
    }
    assert!(crossings.len() >= 5, "{crossings:?}");
    let periods: Vec<f32> = crossings.windows(2).map(|p| p[1] - p[0]).collect();
    let mean = periods.iter().sum::<f32>() / periods.len() as f32;
    assert!((mean / expected - 1.0).abs() < 5e-3, "period {mean} s, closed form {expected} s");
}

/// A hinge limited to ±0.5 rad, released at 0 with gravity pulling it far
/// past: the angle stays within the limits to 1e-3 rad for 10 s, and it
/// does reach them.
#[test]
fn hinge_limits_hold() {
    let mut w = world();
    let body = rod(&mut w, 0.5, 1.0, Vec3::new(0.5, 2.0, 0.0));
    let desc = HingeJointDesc::new(None, body, Vec3::new(0.0, 2.0, 0.0), Vec3::new(-0.5, 0.0, 0.0), Vec3::Z, Vec3::Z)
        .limits(-0.5, 0.5);
    let j = w.add_joint(desc).unwrap();
    let mut lowest = f32::MAX;
    let (lin, ang) = run(&mut w, &[j], 10.0, |w, _| {
        let (angle, _) = w.joint_position(j).unwrap().unwrap();
        assert!((-0.5 - 1e-3..=0.5 + 1e-3).contains(&angle), "angle {angle} outside ±0.5");
        lowest = lowest.min(angle);
    });
    assert!(lowest < -0.5 + 1e-2, "never reached the limit: lowest {lowest}");
    assert!(lin < 1e-4 && ang < 1e-3, "anchor {lin:e} m, axis and limit {ang:e} rad");
}

/// A rod that has fallen onto its hinge's lower limit rests there: every
/// step's hinge impulse is its weight `m g dt` (0.1%), it stays still, and
/// the step needs no Newton step. (A limit a hair inside after the
/// projection used to drop out of the rows for a substep: the rod
/// alternated between rest and 0.02 m/s into the limit, and its impulse
/// between 0.88 and 1.13 of its weight.)
#[test]
fn a_rod_rests_on_its_hinge_limit() {
    let mut w = world();
    let body = rod(&mut w, 0.5, 1.0, Vec3::new(0.5, 2.0, 0.0));
    let desc = HingeJointDesc::new(None, body, Vec3::new(0.0, 2.0, 0.0), Vec3::new(-0.5, 0.0, 0.0), Vec3::Z, Vec3::Z)
        .limits(-0.5, 0.5)
        .motor(Motor::velocity(0.0).max_force(0.5));
    let j = w.add_joint(desc).unwrap();
    run(&mut w, &[j], 10.0, |w, step| {
        if step < 120 {
            return;
        }
        let (impulse, _) = w.joint_impulse(j).unwrap();
        assert!((impulse.length() - G * DT).abs() < 1e-3 * G * DT, "step {step}: impulse {}", impulse.length());
        assert!(w.body(body).unwrap().linear_velocity.length() < 1e-4, "step {step}");
        assert_eq!(w.stats().joint_newton_steps, 0, "step {step}");
    });
    let (angle, _) = w.joint_position(j).unwrap().unwrap();
    assert!((angle + 0.5).abs() < 1e-3, "angle {angle}");
}

/// A wheel on a velocity motor reaches its target speed within 0.1% and
/// holds it; with a torque limit it accelerates no faster than
/// `τ_max / I` (1% margin) and reports at most `τ_max dt` of impulse.
#[test]
fn a_velocity_motor_reaches_its_speed_within_its_torque() {
    let mut w = zero_g();
    let wheel = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).mass(2.0)).unwrap();
    let inertia = 0.4 * 2.0 * 0.25;
    let j = w
        .add_joint(HingeJointDesc::new(None, wheel, Vec3::ZERO, Vec3::ZERO, Vec3::Z, Vec3::Z).motor(Motor::velocity(5.0)))
        .unwrap();
    for _ in 0..60 {
        w.step(DT).unwrap();
    }
    let (_, rate) = w.joint_position(j).unwrap().unwrap();
    assert!((rate - 5.0).abs() < 5e-3, "rate {rate}");
    assert!((w.body(wheel).unwrap().angular_velocity.z - 5.0).abs() < 5e-3);
    // Torque-limited: from rest toward 20 rad/s at 0.5 N·m.
    let max_torque = 0.5;
    w.set_joint_motor(j, Some(Motor::velocity(20.0).max_force(max_torque))).unwrap();
    let before = w.body(wheel).unwrap().angular_velocity.z;
    w.step(DT).unwrap();
    let after = w.body(wheel).unwrap().angular_velocity.z;
    let expected = max_torque * DT / inertia;
    assert!((after - before - expected).abs() < 0.01 * expected, "Δω {} vs τ dt / I = {expected}", after - before);
    let (_, angular) = w.joint_impulse(j).unwrap();
    assert!(angular.length() <= max_torque * DT * 1.001, "impulse {angular}");
}

/// A servo holds an arm at its target angle against gravity within 1e-3
/// rad; a spring motor (no gravity) settles at its target within 1e-3 rad
/// and oscillates at `√(k/I)` before it does.
#[test]
fn angle_motors_settle_at_their_target() {
    let mut w = world();
    let arm = rod(&mut w, 0.5, 1.0, Vec3::new(0.5, 2.0, 0.0));
    let j = w
        .add_joint(
            HingeJointDesc::new(None, arm, Vec3::new(0.0, 2.0, 0.0), Vec3::new(-0.5, 0.0, 0.0), Vec3::Z, Vec3::Z)
                .motor(Motor::position(0.6)),
        )
        .unwrap();
    let (lin, _) = run(&mut w, &[j], 10.0, |_, _| {});
    let (angle, rate) = w.joint_position(j).unwrap().unwrap();
    assert!((angle - 0.6).abs() < 1e-3 && rate.abs() < 1e-3, "servo at {angle} rad, {rate} rad/s");
    assert!(lin < 1e-4, "anchor {lin:e}");

    let mut w = zero_g();
    let wheel = w.add_body(&BodyDesc::dynamic(Shape::Sphere { radius: 0.5 }).mass(2.0)).unwrap();
    let inertia = 0.4f32 * 2.0 * 0.25;
    let (k, c) = (2.0f32, 0.2f32);
    let j = w
        .add_joint(HingeJointDesc::new(None, wheel, Vec3::ZERO, Vec3::ZERO, Vec3::Z, Vec3::Z).motor(Motor::position(1.0).spring(k, c)))
        .unwrap();
    // Damped angular frequency √(k/I − (c/2I)²): the first peak comes at
    // half its period.
    let omega = (k / inertia - (c / (2.0 * inertia)).powi(2)).sqrt();
    let mut peak = (0.0f32, 0.0f32);
    let mut t = 0.0;
    for _ in 0..(20.0 / DT) as usize {
        w.step(DT).unwrap();
        t += DT;
        let (angle, _) = w.joint_position(j).unwrap().unwrap();
        if t < PI / omega * 1.5 && angle > peak.1 {
            peak = (t, angle);
        }
    }
    assert!((peak.0 - PI / omega).abs() < 0.03 * PI / omega, "first peak at {} s, expected {} s", peak.0, PI / omega);
    let (angle, _) = w.joint_position(j).unwrap().unwrap();
    assert!((angle - 1.0).abs() < 1e-3, "settled at {angle}");
}

/// A 1 kg, 1 m beam welded to the world at one end carries a 1,000 kg
/// block welded at the other: both welds hold within 1e-3 m and 1e-3 rad
/// for 10 s, and the world weld's impulse per step is the load's
/// weight times dt (1%).
#[test]
fn a_weld_holds_a_thousand_times_its_weight() {
    let mut w = world();
    let beam = rod(&mut w, 0.5, 1.0, Vec3::new(0.5, 2.0, 0.0));
    let load = w
        .add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.1) }).mass(1000.0).position(Vec3::new(1.1, 2.0, 0.0)))
        .unwrap();
    let root = w.add_joint(FixedJointDesc::new(None, beam, Vec3::new(0.0, 2.0, 0.0), Vec3::new(-0.5, 0.0, 0.0))).unwrap();
    let tip = w.add_joint(FixedJointDesc::new(Some(beam), load, Vec3::new(0.5, 0.0, 0.0), Vec3::new(-0.1, 0.0, 0.0))).unwrap();
    let (lin, ang) = run(&mut w, &[root, tip], 10.0, |_, _| {});
    assert!(lin < 1e-3 && ang < 1e-3, "welds off by {lin:e} m, {ang:e} rad");
    let (linear, _) = w.joint_impulse(root).unwrap();
    let weight = 1001.0 * G * DT;
    assert!((linear.y - weight).abs() < 0.01 * weight, "the weld carries {} N·s per step, the weight is {weight}", linear.y);
}

/// A box on a slider along a 30° slope of the world: it stays on the line
/// (1e-4 m) without turning (1e-4 rad), slides down with `a = g sin 30°`
/// as the substepped integrator moves a body under constant acceleration
/// (after N substeps of h, `x = a h² N(N+1)/2`; 0.1%), and stops at its
/// far limit within 1e-3 m.
#[test]
fn a_slider_slides_along_its_axis_to_its_limit() {
    let mut w = world();
    let slope = Quat::from_rotation_z(-PI / 6.0);
    let axis = slope * Vec3::X;
    let start = Vec3::new(0.0, 5.0, 0.0);
    let body = w.add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.2) }).mass(3.0).position(start)).unwrap();
    let j = w.add_joint(SliderJointDesc::new(None, body, start, Vec3::ZERO, axis).limits(0.0, 2.0)).unwrap();
    let h = DT / w.config().substeps as f32;
    let (lin, ang) = run(&mut w, &[j], 10.0, |w, step| {
        let (x, _) = w.joint_position(j).unwrap().unwrap();
        assert!((-1e-3..=2.0 + 1e-3).contains(&x), "translation {x}");
        let n = ((step + 1) * w.config().substeps as usize) as f32;
        let expected = G * 0.5 * h * h * n * (n + 1.0) / 2.0;
        if expected < 1.5 {
            assert!((x - expected).abs() < 1e-3 * expected, "after {n} substeps: {x} m, expected {expected}");
        }
    });
    assert!(lin < 1e-4 && ang < 1e-4, "off the line by {lin:e} m, turned {ang:e} rad");
    let (x, v) = w.joint_position(j).unwrap().unwrap();
    assert!((x - 2.0).abs() < 1e-3 && v.abs() < 1e-2, "rests at {x} m moving {v} m/s");
}

/// A capsule limb on a ball joint with a 0.4 rad swing cone and ±0.3 rad
/// twist, spun and swung hard: the swing never passes the cone and the
/// twist never leaves its range, by more than 1e-3 rad, over 10 s.
#[test]
fn ball_joint_cone_and_twist_limits_hold() {
    let mut w = world();
    let limb = w
        .add_body(&BodyDesc::dynamic(Shape::Capsule { half_height: 0.3, radius: 0.08 }).position(Vec3::new(0.0, 1.6, 0.0)))
        .unwrap();
    // Anchor at the top of the limb: the default axis points from it to the
    // limb's centre, straight down.
    let desc = BallJointDesc::new(None, limb, Vec3::new(0.0, 2.0, 0.0), Vec3::new(0.0, 0.4, 0.0))
        .swing_limit(0.4)
        .twist_limits(-0.3, 0.3);
    let j = w.add_joint(desc).unwrap();
    w.set_linear_velocity(limb, Vec3::new(3.0, 0.0, 1.0)).unwrap();
    w.set_angular_velocity(limb, Vec3::new(0.0, 8.0, 0.0)).unwrap();
    let mut widest = 0.0f32;
    let (lin, ang) = run(&mut w, &[j], 10.0, |w, _| {
        let b = w.body(limb).unwrap();
        let axis = b.rotation * Vec3::NEG_Y;
        let swing = axis.angle_between(Vec3::NEG_Y);
        widest = widest.max(swing);
        assert!(swing < 0.4 + 1e-3, "swing {swing}");
    });
    assert!(widest > 0.39, "never reached the cone: {widest}");
    assert!(lin < 1e-4 && ang < 1e-3, "anchor {lin:e} m, limits passed by {ang:e} rad");
}

/// A hinged chain whose last link closes a loop back to the world (a
/// four-bar linkage) is solved by the iterative solver: it still holds
/// within 1% of a link.
#[test]
fn a_four_bar_linkage_holds_on_the_iterative_path() {
    let mut w = world();
    let left = rod(&mut w, 0.5, 1.0, Vec3::new(0.0, 1.5, 0.0));
    let right = rod(&mut w, 0.5, 1.0, Vec3::new(2.0, 1.5, 0.0));
    let top = rod(&mut w, 1.0, 1.0, Vec3::new(1.0, 2.0, 0.0));
    for b in [left, right] {
        w.set_rotation(b, Quat::from_rotation_z(FRAC_PI_2)).unwrap();
    }
    let hinge = |a: Option<BodyHandle>, b, la, lb| HingeJointDesc::new(a, b, la, lb, Vec3::Z, Vec3::Z);
    let joints = [
        w.add_joint(hinge(None, left, Vec3::new(0.0, 1.0, 0.0), Vec3::new(-0.5, 0.0, 0.0))).unwrap(),
        w.add_joint(hinge(None, right, Vec3::new(2.0, 1.0, 0.0), Vec3::new(-0.5, 0.0, 0.0))).unwrap(),
        w.add_joint(hinge(Some(left), top, Vec3::new(0.5, 0.0, 0.0), Vec3::new(-1.0, 0.0, 0.0))).unwrap(),
        w.add_joint(hinge(Some(right), top, Vec3::new(0.5, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0))).unwrap(),
    ];
    w.set_linear_velocity(top, Vec3::new(2.0, 0.0, 0.0)).unwrap();
    let (lin, ang) = run(&mut w, &joints, 10.0, |_, _| {});
    assert!(lin < 0.01 && ang < 0.01, "loop off by {lin} m, {ang} rad");
}

/// A world with every new joint kind restores from its snapshot and steps
/// on bit for bit.
#[test]
fn new_joints_survive_a_snapshot() {
    let mut w = world();
    let a = rod(&mut w, 0.5, 1.0, Vec3::new(0.5, 2.0, 0.0));
    let b = rod(&mut w, 0.5, 1.0, Vec3::new(1.5, 2.0, 0.0));
    let c = rod(&mut w, 0.5, 1.0, Vec3::new(2.5, 2.0, 0.0));
    let d = rod(&mut w, 0.5, 1.0, Vec3::new(3.5, 2.0, 0.0));
    let motor = Motor::position(0.3).spring(20.0, 1.0).max_force(50.0);
    w.add_joint(HingeJointDesc::new(None, a, Vec3::new(0.0, 2.0, 0.0), Vec3::new(-0.5, 0.0, 0.0), Vec3::Z, Vec3::Z).motor(motor))
        .unwrap();
    w.add_joint(SliderJointDesc::new(Some(a), b, Vec3::new(0.5, 0.0, 0.0), Vec3::new(-0.5, 0.0, 0.0), Vec3::X).limits(-0.1, 0.1))
        .unwrap();
    w.add_joint(BallJointDesc::new(Some(b), c, Vec3::new(0.5, 0.0, 0.0), Vec3::new(-0.5, 0.0, 0.0)).swing_limit(0.5)).unwrap();
    w.add_joint(FixedJointDesc::new(Some(c), d, Vec3::new(0.5, 0.0, 0.0), Vec3::new(-0.5, 0.0, 0.0))).unwrap();
    for _ in 0..30 {
        w.step(DT).unwrap();
    }
    let mut restored = World::restore(&w.snapshot()).unwrap();
    for _ in 0..60 {
        w.step(DT).unwrap();
        restored.step(DT).unwrap();
    }
    for h in [a, b, c, d] {
        assert_eq!(w.body(h).unwrap(), restored.body(h).unwrap());
    }
}

/// Bad joint parameters are refused, naming the argument, and add nothing.
#[test]
fn bad_joint_parameters_are_refused() {
    let mut w = world();
    let body = rod(&mut w, 0.5, 1.0, Vec3::ZERO);
    let hinge = HingeJointDesc::new(None, body, Vec3::ZERO, Vec3::ZERO, Vec3::Z, Vec3::Z);
    let refused = |w: &mut World, desc: tether::JointDesc, argument: &str| {
        let err = w.add_joint(desc).unwrap_err();
        assert!(err.to_string().contains(argument), "{err} should name {argument}");
        assert_eq!(w.joint_count(), 0);
    };
    refused(&mut w, HingeJointDesc { local_axis_a: Vec3::ZERO, ..hinge }.into(), "axis_a");
    refused(&mut w, hinge.limits(0.5, -0.5).into(), "limits");
    refused(&mut w, hinge.limits(-4.0, 0.0).into(), "limits");
    refused(&mut w, hinge.motor(Motor::velocity(f32::NAN)).into(), "motor_velocity");
    refused(&mut w, hinge.motor(Motor::velocity(1.0).max_force(-1.0)).into(), "motor_max_force");
    refused(&mut w, hinge.motor(Motor::position(1.0).spring(-1.0, 0.0)).into(), "motor_stiffness");
    refused(&mut w, hinge.motor(Motor::position(1.0).spring(0.0, 0.0)).into(), "motor_damping");
    refused(&mut w, BallJointDesc::new(None, body, Vec3::ZERO, Vec3::X).swing_limit(0.0).into(), "cone_limit");
    refused(&mut w, BallJointDesc::new(None, body, Vec3::ZERO, Vec3::X).twist_limits(1.0, 0.0).into(), "twist_limits");
    refused(&mut w, SliderJointDesc::new(None, body, Vec3::ZERO, Vec3::ZERO, Vec3::X).limits(1.0, 0.0).into(), "limits");
    let fixed = FixedJointDesc { local_rotation_a: Some(Quat::from_xyzw(0.0, 0.0, 0.0, 0.0)), ..FixedJointDesc::new(None, body, Vec3::ZERO, Vec3::ZERO) };
    refused(&mut w, fixed.into(), "rotation_a");
    // A motor on a weld, or an invalid one, changes nothing.
    let j = w.add_joint(FixedJointDesc::new(None, body, Vec3::ZERO, Vec3::ZERO)).unwrap();
    assert!(w.set_joint_motor(j, Some(Motor::velocity(1.0))).is_err());
    let h = w.add_joint(hinge).unwrap();
    assert!(w.set_joint_motor(h, Some(Motor::velocity(f32::INFINITY))).is_err());
    assert_eq!(w.joint_motor(h).unwrap(), None);
}

/// A torque-limited servo lifts a 10 kg, 1 m arm (its weight's torque at the hinge is
/// `m g L/2 cos θ`) to 0.6 rad within 2 s and then exerts exactly that torque (0.1%); one
/// limited below the weight's torque cannot hold and exerts its limit (0.1%), no more.
#[test]
fn a_torque_limited_servo_lifts_what_it_can_and_no_more() {
    let arm = |w: &mut World, max: f32| {
        let body = w
            .add_body(&BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::new(0.5, 0.05, 0.05) }).mass(10.0).position(Vec3::new(0.5, 2.0, 0.0)))
            .unwrap();
        let hinge = HingeJointDesc::new(None, body, Vec3::new(0.0, 2.0, 0.0), Vec3::new(-0.5, 0.0, 0.0), Vec3::Z, Vec3::Z)
            .motor(Motor::position(0.6).max_force(max));
        w.add_joint(hinge).unwrap()
    };
    let mut w = world();
    let j = arm(&mut w, 100.0);
    for _ in 0..120 {
        w.step(DT).unwrap();
    }
    let (angle, rate) = w.joint_position(j).unwrap().unwrap();
    assert!((angle - 0.6).abs() < 1e-3 && rate.abs() < 1e-3, "at {angle} rad, {rate} rad/s");
    let torque = w.joint_impulse(j).unwrap().1.length() / DT;
    let weight = 10.0 * G * 0.5 * 0.6f32.cos();
    assert!((torque - weight).abs() < 1e-3 * weight, "holds with {torque} N·m, the weight's torque is {weight}");

    let mut w = world();
    let j = arm(&mut w, 20.0);
    for _ in 0..60 {
        w.step(DT).unwrap();
    }
    let (angle, _) = w.joint_position(j).unwrap().unwrap();
    assert!(angle < 0.0, "a 20 N·m servo under a 49 N·m load still rose to {angle}");
    let torque = w.joint_impulse(j).unwrap().1.length() / DT;
    assert!((torque - 20.0).abs() < 0.02, "exerts {torque} N·m, its limit is 20");
}

/// The iterative solver (loops, or `direct_joints` off) solves every kind too, as soft
/// Gauss-Seidel does: a hinged rod with limits and a spring motor, a slider and a weld, 1 m
/// links swinging for 10 s, hold within 1% of a link and 1e-2 rad (measured: 2.7 mm and
/// 6.4e-3 rad; the direct solver holds such chains to 1e-6), and at rest the motor exerts
/// its spring's torque.
#[test]
fn the_iterative_solver_holds_every_kind() {
    let mut w = World::new(WorldConfig { direct_joints: false, ..WorldConfig::default() }).unwrap();
    let a = rod(&mut w, 0.5, 1.0, Vec3::new(0.5, 2.0, 0.0));
    let b = rod(&mut w, 0.5, 1.0, Vec3::new(1.5, 2.0, 0.0));
    let c = rod(&mut w, 0.5, 1.0, Vec3::new(2.5, 2.0, 0.0));
    let hinge = w
        .add_joint(
            HingeJointDesc::new(None, a, Vec3::new(0.0, 2.0, 0.0), Vec3::new(-0.5, 0.0, 0.0), Vec3::Z, Vec3::Z)
                .limits(-0.8, 0.8)
                .motor(Motor::position(0.3).spring(400.0, 40.0)),
        )
        .unwrap();
    let slider = w.add_joint(SliderJointDesc::new(Some(a), b, Vec3::new(0.5, 0.0, 0.0), Vec3::new(-0.5, 0.0, 0.0), Vec3::X).limits(0.0, 0.2)).unwrap();
    let weld = w.add_joint(FixedJointDesc::new(Some(b), c, Vec3::new(0.5, 0.0, 0.0), Vec3::new(-0.5, 0.0, 0.0))).unwrap();
    let (lin, ang) = run(&mut w, &[hinge, slider, weld], 10.0, |w, _| {
        let (angle, _) = w.joint_position(hinge).unwrap().unwrap();
        assert!((-0.8 - 1e-3..=0.8 + 1e-3).contains(&angle), "hinge at {angle}");
    });
    assert!(lin < 1e-2 && ang < 1e-2, "iterative joints off by {lin:e} m, {ang:e} rad");
    // At rest the spring's torque k (target − θ) is what the motor row exerts (1%).
    let (angle, rate) = w.joint_position(hinge).unwrap().unwrap();
    let torque = w.joint_impulse(hinge).unwrap().1.z / DT;
    let spring = 400.0 * (0.3 - angle);
    assert!(rate.abs() < 1e-3 && (torque - spring).abs() < 0.01 * spring, "at {angle} rad: torque {torque}, spring {spring}");
}

/// A cube or rod of `half_extents` and `mass`, hinged about z at the
/// middle of its -x face to the world, released with its centre on the x
/// axis and set turning about x at `spin` (across the hinge's axis): the
/// largest anchor (m) and axis (rad) violations over 10 s, and where it
/// ends.
fn hinged_and_spun_across(half_extents: Vec3, mass: f32, spin: f32) -> (f32, f32, Vec3) {
    let mut w = world();
    let half = half_extents.x;
    let shape = Shape::Cuboid { half_extents };
    let body = w.add_body(&BodyDesc::dynamic(shape).mass(mass).position(Vec3::new(half, 0.0, 0.0))).unwrap();
    let j = w
        .add_joint(HingeJointDesc::new(None, body, Vec3::ZERO, Vec3::new(-half, 0.0, 0.0), Vec3::Z, Vec3::Z))
        .unwrap();
    w.set_angular_velocity(body, Vec3::new(spin, 0.0, 0.0)).unwrap();
    let (lin, ang) = run(&mut w, &[j], 10.0, |_, _| {});
    (lin, ang, w.body(body).unwrap().position)
}

/// A hinge holds a huge, heavy body as it holds a small one: a 30 km cube
/// of 1e12 kg (inverse inertia 6.7e-21 per kg·m², a normal f32 far above
/// the subnormal range) hinged at one edge to the world, and set turning
/// about an axis across the hinge's, swings for 10 s with its axis within
/// 1e-4 rad and its anchor within 1e-4 of its size.
#[test]
fn a_hinge_holds_a_huge_heavy_body() {
    let half = 15_000.0f32;
    // Free, this spin would tilt it 0.02 rad off the hinge's axis in 10 s.
    let (lin, ang, position) = hinged_and_spun_across(Vec3::splat(half), 1e12, 0.002);
    assert!(position.is_finite() && position.length() < 2.0 * half, "left its hinge: {position:?}");
    assert!(lin < 1e-4 * 2.0 * half && ang < 1e-4, "anchor {lin:e} m (size {} m), axis {ang:e} rad", 2.0 * half);
}

/// A hinge holds a tiny, light body as it holds a large one: a 2 mm rod of
/// 1 mg hinged at one end to the world, released horizontal and set
/// turning across the hinge's axis, swings for 10 s with its axis within
/// 1e-4 rad and its anchor within 1e-4 of its length.
#[test]
fn a_hinge_holds_a_tiny_light_body() {
    let half = 1e-3f32;
    let (lin, ang, position) = hinged_and_spun_across(Vec3::new(half, 1e-4, 1e-4), 1e-6, 2.0);
    assert!(position.is_finite() && position.length() < 4.0 * half, "left its hinge: {position:?}");
    assert!(lin < 1e-4 * 2.0 * half && ang < 1e-4, "anchor {lin:e} m (length {} m), axis {ang:e} rad", 2.0 * half);
}

/// A chain of `links` rods of length `length` and `mass` each on ball
/// joints, hung from the world at one end and released horizontally: the
/// largest joint opening over `seconds`, relative to a link's length, and
/// whether every body stayed finite. The links do not collide with each
/// other (joined links never do; the others are filtered out), so the
/// chain's motion is the joints' alone.
fn hanging_chain(links: usize, length: f32, mass: f32, seconds: f32) -> (f32, bool) {
    let mut w = world();
    let half = 0.5 * length;
    let thin = 0.05 * length;
    let mut joints = Vec::new();
    let mut bodies = Vec::new();
    let mut previous = None;
    for i in 0..links {
        let at = Vec3::new(length * (i as f32 + 0.5), 0.0, 0.0);
        let desc = BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::new(half, thin, thin) }).mass(mass).position(at);
        let body = w.add_body(&desc.filter(1, 0)).unwrap();
        let (anchor_a, anchor_b) = match previous {
            None => (Vec3::ZERO, Vec3::new(-half, 0.0, 0.0)),
            Some(_) => (Vec3::new(half, 0.0, 0.0), Vec3::new(-half, 0.0, 0.0)),
        };
        joints.push(w.add_joint(BallJointDesc::new(previous, body, anchor_a, anchor_b)).unwrap());
        bodies.push(body);
        previous = Some(body);
    }
    let (lin, _) = run(&mut w, &joints, seconds, |_, _| {});
    let finite = bodies.iter().all(|&b| {
        let b = w.body(b).unwrap();
        b.position.is_finite() && b.linear_velocity.is_finite()
    });
    (lin / length, finite)
}

/// A chain holds at any scale: 20 links of 30 m and 1e9 kg each (a 600 m
/// chain whose free end whips past 100 m/s) and 20 links of 2 mm and 1 mg
/// each (a 4 cm chain: at 60 Hz a link turns through most of a radian per
/// substep when it whips) stay within 1e-3 of a link over 10 s, as the
/// catalog's 1 m chains do (both measured 2.1e-6 of a link: the solver's
/// tolerances are relative, so the two run alike).
#[test]
fn a_chain_holds_at_huge_and_tiny_scales() {
    for (length, mass) in [(30.0f32, 1e9f32), (2e-3, 1e-6)] {
        let (open, finite) = hanging_chain(20, length, mass, 10.0);
        assert!(finite, "a {length} m chain left the finite range");
        assert!(open < 1e-3, "a chain of {length} m links opened by {open:e} of a link");
    }
}

/// A body hung from the world by one ball joint turns about that point in
/// each position update, not about its centre of mass, so the joint holds
/// with no position projection at all. A rod released 1 rad out swings with
/// the large-amplitude period of a compound pendulum,
/// `T = 4 √(I_pivot / (m g d)) K(sin(θ₀/2))` (the complete elliptic
/// integral `K` by the arithmetic–geometric mean), to 1e-5 over 10 s: it
/// is 3.9e-6 off, of the order of semi-implicit Euler's own `(ωh)²/24`
/// ≈ 9e-6 at h = 1/240 s. (With the centre of mass moved along its
/// velocity and the pivot's drift projected back each substep, it was
/// 1.6e-5 off, and took 2,013 Newton steps.) Its pivot holds within 3e-6
/// of the 0.5 m arm throughout, the round-off of f32 positions 3 m from
/// the origin (it holds 1.0e-6; 1.0e-5 before, the projection's
/// tolerance), with no Newton step.
#[test]
fn a_body_hung_from_one_point_swings_about_it_with_the_elliptic_period() {
    let mut w = world();
    let (half, m, amplitude) = (0.5f32, 2.0f32, 1.0f32);
    let pivot = Vec3::new(0.0, 3.0, 0.0);
    let turn = Quat::from_rotation_z(amplitude);
    let body = rod(&mut w, half, m, pivot + turn * Vec3::new(0.0, -half, 0.0));
    w.set_rotation(body, turn * Quat::from_rotation_z(FRAC_PI_2)).unwrap();
    let j = w.add_joint(BallJointDesc::new(None, body, pivot, Vec3::new(half, 0.0, 0.0))).unwrap();
    let length = 2.0 * half;
    let inertia = f64::from(m * length * length / 3.0 + m * (0.1f32 * 0.1) / 12.0);
    let (mut a, mut g) = (1.0f64, (1.0 - (f64::from(amplitude) / 2.0).sin().powi(2)).sqrt());
    for _ in 0..30 {
        (a, g) = (0.5 * (a + g), (a * g).sqrt());
    }
    let k = std::f64::consts::PI / (2.0 * a);
    let expected = 4.0 * (inertia / f64::from(m * G * half)).sqrt() * k;
    let (mut crossings, mut last, mut newton, mut worst) = (Vec::new(), 0.0f32, 0u32, 0.0f32);
    for step in 0..(10.0 / DT) as usize {
        w.step(DT).unwrap();
        newton += w.stats().joint_newton_steps;
        worst = worst.max(w.joint_violation(j).unwrap() / half);
        let vx = w.body(body).unwrap().linear_velocity.x;
        if step > 0 && last < 0.0 && vx >= 0.0 {
            crossings.push((step as f64 - f64::from(vx / (vx - last))) * f64::from(DT));
        }
        last = vx;
    }
    assert!(crossings.len() >= 4, "{crossings:?}");
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    assert!((period / expected - 1.0).abs() < 1e-5, "period {period} s, closed form {expected} s ({:e} off)", period / expected - 1.0);
    assert!(worst < 3e-6, "the pivot opened by {worst:e} of the arm");
    assert_eq!(newton, 0, "the joint needed {newton} Newton steps of projection");
}

/// Joints removed and added between steps, while their bodies touch each other and the
/// ground: the narrow phase's joint groups (two linked bodies look for contact points by
/// their relative motion) follow each change. A chain of four capsules falls onto a plane
/// and rests on it, loses its joints, and gets them back: after each 1 s every capsule is
/// finite and rests on the plane, its core at least its radius up to the 1 mm slop plus
/// 1 mm.
#[test]
fn joints_removed_and_added_between_steps_keep_contacts_working() {
    let mut w = World::new(WorldConfig { sleeping: false, ..WorldConfig::default() }).unwrap();
    w.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y })).unwrap();
    let (radius, half_height) = (0.1, 0.2);
    let lying = Quat::from_rotation_z(FRAC_PI_2);
    let links: Vec<BodyHandle> = (0..4)
        .map(|i| {
            let at = Vec3::new(0.6 * i as f32, 0.5, 0.0);
            w.add_body(&BodyDesc::dynamic(Shape::Capsule { radius, half_height }).position(at).rotation(lying)).unwrap()
        })
        .collect();
    // Each link's local +y lies along world -x: its +y end meets the previous link's -y end.
    let link = |w: &mut World, k: usize| {
        w.add_joint(BallJointDesc::new(Some(links[k]), links[k + 1], Vec3::new(0.0, -0.3, 0.0), Vec3::new(0.0, 0.3, 0.0))).unwrap()
    };
    let settled = |w: &World, when: &str| {
        for &h in &links {
            let b = w.body(h).unwrap();
            assert!(b.position.is_finite() && b.linear_velocity.is_finite(), "{when}: not finite");
            // The capsule's lowest point: its core's lowest end less the radius.
            let axis = b.rotation * Vec3::Y * half_height;
            let lowest = b.position.y - axis.y.abs() - radius;
            assert!(lowest > -2e-3, "{when}: a capsule is {:.2e} m into the ground", -lowest);
        }
    };
    let joints: Vec<JointHandle> = (0..3).map(|k| link(&mut w, k)).collect();
    for _ in 0..60 {
        w.step(DT).unwrap();
    }
    settled(&w, "linked");
    for j in joints {
        w.remove_joint(j).unwrap();
    }
    for _ in 0..60 {
        w.step(DT).unwrap();
    }
    settled(&w, "unlinked");
    for k in 0..3 {
        link(&mut w, k);
    }
    for _ in 0..60 {
        w.step(DT).unwrap();
    }
    settled(&w, "linked again");
}
