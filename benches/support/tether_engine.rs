//! Builds a scene into a tether `World`: same bodies, masses, poses, velocities, materials
//! and joints as the scene says, with the chosen substeps and iterations, sleeping off.

use super::engine::{BodyState, Engine, Settings};
use super::scene::{JointKind, Motion, Scene, ShapeDesc, JOINTED_BODIES_COLLIDE};
use tether::{
    BallJointDesc, BodyDesc, BodyHandle, DistanceJointDesc, HingeJointDesc, JointDesc, Motor, Shape, World,
    WorldConfig,
};

/// tether's own defaults (`WorldConfig::default()`).
pub fn default_settings() -> Settings {
    let c = WorldConfig::default();
    Settings::Tether {
        substeps: c.substeps,
        iterations: c.iterations,
    }
}

/// A scene inside tether.
pub struct TetherEngine {
    world: World,
    handles: Vec<BodyHandle>,
    dt: f32,
}

fn shape_of(shape: &ShapeDesc) -> Shape {
    match shape {
        ShapeDesc::Sphere { radius } => Shape::Sphere { radius: *radius },
        ShapeDesc::Cuboid { half_extents } => Shape::Cuboid {
            half_extents: *half_extents,
        },
        ShapeDesc::Capsule {
            radius,
            half_height,
        } => Shape::Capsule {
            radius: *radius,
            half_height: *half_height,
        },
        ShapeDesc::Plane { normal } => Shape::Plane {
            normal: normal.normalize(),
        },
        ShapeDesc::TriMesh {
            vertices,
            triangles,
        } => Shape::TriMesh {
            vertices: vertices.clone(),
            triangles: triangles.clone(),
            two_sided: true,
        },
        ShapeDesc::HeightField {
            heights,
            rows,
            cols,
            scale,
        } => Shape::HeightField {
            heights: heights.clone(),
            rows: *rows,
            cols: *cols,
            scale: *scale,
        },
    }
}

impl TetherEngine {
    /// The tether world (for its per-stage statistics).
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The tether world, to change its settings (sleeping) or query it.
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// Handles of the scene's bodies, in scene order.
    pub fn handles(&self) -> &[BodyHandle] {
        &self.handles
    }

    /// Builds `scene` with the given tether settings (panics on rapier settings).
    pub fn new(scene: &Scene, settings: &Settings) -> Result<Self, String> {
        let Settings::Tether {
            substeps,
            iterations,
        } = *settings
        else {
            panic!("tether needs tether settings, got {settings:?}");
        };
        // Sleeping off, as in rapier (`can_sleep(false)`): the catalog times
        // and measures the solver on every body.
        let config = WorldConfig {
            gravity: scene.gravity,
            substeps,
            iterations,
            sleeping: false,
            ..WorldConfig::default()
        };
        let mut world = World::new(config).map_err(|e| format!("World::new: {e}"))?;
        let mut handles = Vec::with_capacity(scene.bodies.len());
        for (i, b) in scene.bodies.iter().enumerate() {
            let shape = shape_of(&b.shape);
            let mut desc = match b.motion {
                Motion::Fixed => BodyDesc::fixed(shape),
                Motion::Dynamic => BodyDesc::dynamic(shape).mass(b.mass),
            };
            desc = desc
                .position(b.position)
                .rotation(b.rotation)
                .friction(b.friction)
                .restitution(b.restitution);
            if b.is_dynamic() {
                desc = desc
                    .linear_velocity(b.linear_velocity)
                    .angular_velocity(b.angular_velocity)
                    .gravity_scale(b.gravity_scale);
            }
            handles.push(
                world
                    .add_body(&desc)
                    .map_err(|e| format!("add_body #{i}: {e}"))?,
            );
        }
        for (i, j) in scene.joints.iter().enumerate() {
            let a = j.body_a.map(|k| handles[k]);
            let b = handles[j.body_b];
            let desc: JointDesc = match j.kind {
                JointKind::Ball => {
                    let mut d = BallJointDesc::new(a, b, j.anchor_a, j.anchor_b);
                    d.collide_connected = JOINTED_BODIES_COLLIDE;
                    d.into()
                }
                JointKind::Distance { length } => {
                    let mut d = DistanceJointDesc::new(a, b, j.anchor_a, j.anchor_b);
                    d.length = Some(length);
                    d.collide_connected = JOINTED_BODIES_COLLIDE;
                    d.into()
                }
                JointKind::Hinge { axis, limit, motor } => {
                    let mut d = HingeJointDesc::new(a, b, j.anchor_a, j.anchor_b, axis, axis);
                    d.limits = limit.map(|l| (-l, l));
                    d.motor = motor.map(|m| Motor {
                        target_position: m.target,
                        target_velocity: m.target_velocity,
                        stiffness: m.stiffness,
                        damping: m.damping,
                        max_force: m.max_torque,
                    });
                    d.collide_connected = JOINTED_BODIES_COLLIDE;
                    d.into()
                }
                JointKind::Cone { axis, swing, twist } => {
                    let mut d = BallJointDesc::new(a, b, j.anchor_a, j.anchor_b).axis(axis).swing_limit(swing).twist_limits(-twist, twist);
                    d.collide_connected = JOINTED_BODIES_COLLIDE;
                    d.into()
                }
            };
            world
                .add_joint(desc)
                .map_err(|e| format!("add_joint #{i}: {e}"))?;
        }
        Ok(TetherEngine {
            world,
            handles,
            dt: scene.dt,
        })
    }
}

impl Engine for TetherEngine {
    fn step(&mut self) -> Result<(), String> {
        self.world.step(self.dt).map_err(|e| e.to_string())
    }

    fn read_states(&self, out: &mut Vec<BodyState>) {
        out.clear();
        out.extend(self.handles.iter().map(|&h| {
            let s = self.world.body(h).expect("a handle tether gave us is live");
            BodyState {
                position: s.position,
                rotation: s.rotation,
                linear_velocity: s.linear_velocity,
                angular_velocity: s.angular_velocity,
            }
        }));
    }
}
