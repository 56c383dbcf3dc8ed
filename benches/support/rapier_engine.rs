//! Builds a scene into a rapier3d 0.36.1 `PhysicsWorld`: same bodies, masses, poses,
//! velocities, materials and joints as the scene says; sleeping off; single-threaded
//! (rapier's `parallel` feature is not enabled).

use super::engine::{BodyState, Engine, Settings};
use super::scene::{JointKind, Motion, Scene, ShapeDesc, JOINTED_BODIES_COLLIDE};
use glam::{Quat, Vec3};
use rapier3d::prelude::*;

/// rapier's own defaults (`IntegrationParameters::default()`).
pub fn default_settings() -> Settings {
    let p = IntegrationParameters::default();
    Settings::Rapier {
        solver_iterations: p.num_solver_iterations,
        pgs_iterations: p.num_internal_pgs_iterations,
    }
}

/// A scene inside rapier.
pub struct RapierEngine {
    world: PhysicsWorld,
    handles: Vec<RigidBodyHandle>,
}

fn shape_of(shape: &ShapeDesc) -> SharedShape {
    match shape {
        ShapeDesc::Sphere { radius } => SharedShape::ball(*radius),
        ShapeDesc::Cuboid { half_extents: h } => SharedShape::cuboid(h.x, h.y, h.z),
        ShapeDesc::Capsule {
            radius,
            half_height,
        } => SharedShape::capsule_y(*half_height, *radius),
        ShapeDesc::Plane { normal } => SharedShape::halfspace(normal.normalize()),
        // rapier's own internal-edge fixing, as tether uses parry's.
        ShapeDesc::TriMesh {
            vertices,
            triangles,
        } => SharedShape::trimesh_with_flags(
            vertices.clone(),
            triangles.clone(),
            TriMeshFlags::FIX_INTERNAL_EDGES_TWO_SIDED,
        )
        .expect("catalog meshes are valid"),
        ShapeDesc::HeightField {
            heights,
            rows,
            cols,
            scale,
        } => SharedShape::heightfield_with_flags(
            super::metrics::height_grid(heights, *rows, *cols),
            *scale,
            HeightFieldFlags::FIX_INTERNAL_EDGES,
        ),
    }
}

impl RapierEngine {
    /// The rapier world (for its own stage counters).
    #[allow(dead_code)]
    pub fn world_mut(&mut self) -> &mut PhysicsWorld {
        &mut self.world
    }

    /// Builds `scene` with the given rapier settings (panics on tether settings).
    pub fn new(scene: &Scene, settings: &Settings) -> Self {
        let Settings::Rapier {
            solver_iterations,
            pgs_iterations,
        } = *settings
        else {
            panic!("rapier needs rapier settings, got {settings:?}");
        };
        let mut world = PhysicsWorld::new();
        world.gravity = scene.gravity;
        world.integration_parameters.dt = scene.dt;
        world.integration_parameters.num_solver_iterations = solver_iterations;
        world.integration_parameters.num_internal_pgs_iterations = pgs_iterations;

        let mut handles = Vec::with_capacity(scene.bodies.len());
        for b in &scene.bodies {
            let builder = match b.motion {
                Motion::Fixed => RigidBodyBuilder::fixed(),
                Motion::Dynamic => RigidBodyBuilder::dynamic(),
            };
            let body = builder
                .pose(Pose::from_parts(b.position, b.rotation))
                .linvel(b.linear_velocity)
                .angvel(b.angular_velocity)
                .gravity_scale(b.gravity_scale)
                .can_sleep(false)
                .ccd_enabled(b.ccd)
                .build();
            let mut collider = ColliderBuilder::new(shape_of(&b.shape))
                .friction(b.friction)
                .restitution(b.restitution);
            if b.is_dynamic() {
                collider = collider.mass(b.mass);
            }
            let (h, _) = world.insert(body, collider);
            handles.push(h);
        }
        // The world side of joints anchored to the world: a fixed body at the origin.
        let anchor = world.insert_body(RigidBodyBuilder::fixed());
        for j in &scene.joints {
            let a = j.body_a.map_or(anchor, |i| handles[i]);
            let b = handles[j.body_b];
            let joint: GenericJoint = match j.kind {
                JointKind::Ball => SphericalJointBuilder::new()
                    .local_anchor1(j.anchor_a)
                    .local_anchor2(j.anchor_b)
                    .contacts_enabled(JOINTED_BODIES_COLLIDE)
                    .build()
                    .into(),
                JointKind::Distance { length } => RopeJointBuilder::new(length)
                    .local_anchor1(j.anchor_a)
                    .local_anchor2(j.anchor_b)
                    .contacts_enabled(JOINTED_BODIES_COLLIDE)
                    .build()
                    .into(),
                JointKind::Hinge { axis, limit, motor } => {
                    let mut h = RevoluteJointBuilder::new(axis)
                        .local_anchor1(j.anchor_a)
                        .local_anchor2(j.anchor_b)
                        .contacts_enabled(JOINTED_BODIES_COLLIDE);
                    if let Some(l) = limit {
                        h = h.limits([-l, l]);
                    }
                    if let Some(m) = motor {
                        h = h
                            .motor_model(MotorModel::ForceBased)
                            .motor(m.target, m.target_velocity, m.stiffness, m.damping)
                            .motor_max_force(m.max_torque);
                    }
                    h.build().into()
                }
                JointKind::Cone { axis, swing, twist } => {
                    // Frames whose x axis is the twist axis.
                    let frame = Quat::from_rotation_arc(Vec3::X, axis.normalize());
                    SphericalJointBuilder::new()
                        .local_frame1(Pose::from_parts(j.anchor_a, frame))
                        .local_frame2(Pose::from_parts(j.anchor_b, frame))
                        .limits(JointAxis::AngX, [-twist, twist])
                        .limits(JointAxis::AngY, [-swing, swing])
                        .limits(JointAxis::AngZ, [-swing, swing])
                        .contacts_enabled(JOINTED_BODIES_COLLIDE)
                        .build()
                        .into()
                }
            };
            world.insert_impulse_joint(a, b, joint);
        }
        RapierEngine { world, handles }
    }
}

impl Engine for RapierEngine {
    fn step(&mut self) -> Result<(), String> {
        self.world.step();
        Ok(())
    }

    fn read_states(&self, out: &mut Vec<BodyState>) {
        out.clear();
        out.extend(self.handles.iter().map(|&h| {
            let rb = &self.world.bodies[h];
            let pose = rb.position();
            BodyState {
                position: pose.translation,
                rotation: pose.rotation,
                linear_velocity: rb.linvel(),
                angular_velocity: rb.angvel(),
            }
        }));
    }
}
