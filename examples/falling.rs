//! Spheres and boxes falling on a plane beside a hanging pendulum chain.
//! Prints, every 30 steps, the largest penetration, the largest joint
//! violation and how long the step took.
//!
//! Run with `cargo run --release --example falling`.

use std::time::Instant;
use tether::{BallJointDesc, BodyDesc, BodyHandle, JointHandle, Quat, Shape, Vec3, World, WorldConfig};

fn main() -> Result<(), tether::Error> {
    let mut world = World::new(WorldConfig::default())?;
    world.add_body(&BodyDesc::fixed(Shape::Plane { normal: Vec3::Y }))?;

    // A loose grid of spheres and boxes, 2 m up and higher.
    for i in 0..5 {
        for k in 0..5 {
            let p = Vec3::new(i as f32 * 1.2 - 2.4, 2.0 + (i + k) as f32 * 0.4, k as f32 * 1.2 - 2.4);
            let desc = if (i + k) % 2 == 0 {
                BodyDesc::dynamic(Shape::Sphere { radius: 0.4 })
            } else {
                BodyDesc::dynamic(Shape::Cuboid { half_extents: Vec3::splat(0.35) })
                    .rotation(Quat::from_rotation_y(0.3 * i as f32))
            };
            world.add_body(&desc.position(p))?;
        }
    }

    // A chain of ten capsules hanging from a fixed point, started horizontal.
    let anchor = Vec3::new(6.0, 8.0, 0.0);
    let (half, radius) = (0.25, 0.1);
    let link = 2.0 * half + 2.0 * radius;
    let mut joints: Vec<JointHandle> = Vec::new();
    let mut previous: Option<BodyHandle> = None;
    for i in 0..10 {
        let center = anchor + Vec3::X * (link * (i as f32 + 0.5));
        let body = world.add_body(
            &BodyDesc::dynamic(Shape::Capsule { radius, half_height: half })
                .position(center)
                .rotation(Quat::from_rotation_z(std::f32::consts::FRAC_PI_2))
                .mass(1.0),
        )?;
        // The capsule's axis is its local y, turned onto world x.
        let top = Vec3::new(0.0, 0.5 * link, 0.0);
        let joint = match previous {
            None => BallJointDesc::new(None, body, anchor, top),
            Some(p) => BallJointDesc::new(Some(p), body, -top, top),
        };
        joints.push(world.add_joint(joint)?);
        previous = Some(body);
    }

    let dt = 1.0 / 60.0;
    println!("{:>6} {:>14} {:>16} {:>10}", "step", "max depth (m)", "max joint gap (m)", "step (us)");
    for step in 1..=300 {
        let t = Instant::now();
        world.step(dt)?;
        let elapsed = t.elapsed();
        if step % 30 == 0 {
            let depth = world.contacts().iter().map(|c| c.depth).fold(0.0f32, f32::max);
            let mut gap = 0.0f32;
            for &j in &joints {
                gap = gap.max(world.joint_violation(j)?);
            }
            println!("{step:>6} {depth:>14.5} {gap:>16.6} {:>10}", elapsed.as_micros());
        }
    }
    let s = world.stats();
    println!(
        "last step: {} bodies, {} pairs tested, {} contacts, {} joints, {:?} total",
        s.bodies, s.pairs_tested, s.contacts, s.joints, s.times.total
    );
    Ok(())
}
