//! The common face of both engines: their solver settings, building a scene into either
//! one, stepping it, and reading back every body's pose and velocity in scene order.

use super::scene::Scene;
use glam::{Quat, Vec3};

/// Which engine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EngineKind {
    /// This project's engine.
    Tether,
    /// rapier3d 0.36.1.
    Rapier,
}

impl EngineKind {
    /// Both engines, in table order.
    pub const ALL: [EngineKind; 2] = [EngineKind::Tether, EngineKind::Rapier];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            EngineKind::Tether => "tether",
            EngineKind::Rapier => "rapier",
        }
    }
}

/// Solver settings of one engine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Settings {
    /// tether: `WorldConfig::substeps` and `WorldConfig::iterations` (velocity iterations per substep).
    Tether { substeps: u32, iterations: u32 },
    /// rapier: `IntegrationParameters::num_solver_iterations` (each one is a substep of its soft
    /// TGS solver) and `num_internal_pgs_iterations` (PGS sweeps inside each).
    Rapier {
        solver_iterations: usize,
        pgs_iterations: usize,
    },
}

impl Settings {
    /// The engine's own defaults.
    pub fn default_for(kind: EngineKind) -> Settings {
        match kind {
            EngineKind::Tether => super::tether_engine::default_settings(),
            EngineKind::Rapier => super::rapier_engine::default_settings(),
        }
    }

    /// Which engine these settings are for.
    pub fn kind(&self) -> EngineKind {
        match self {
            Settings::Tether { .. } => EngineKind::Tether,
            Settings::Rapier { .. } => EngineKind::Rapier,
        }
    }

    /// Short label, e.g. `substeps=4 iterations=1`.
    pub fn label(&self) -> String {
        match *self {
            Settings::Tether {
                substeps,
                iterations,
            } => format!("substeps={substeps} iterations={iterations}"),
            Settings::Rapier {
                solver_iterations,
                pgs_iterations,
            } => {
                format!("solver_iterations={solver_iterations} pgs_iterations={pgs_iterations}")
            }
        }
    }

    /// The two numbers, for the CSV (`a`, `b`).
    pub fn numbers(&self) -> (usize, usize) {
        match *self {
            Settings::Tether {
                substeps,
                iterations,
            } => (substeps as usize, iterations as usize),
            Settings::Rapier {
                solver_iterations,
                pgs_iterations,
            } => (solver_iterations, pgs_iterations),
        }
    }

    /// Are these the engine's defaults?
    pub fn is_default(&self) -> bool {
        *self == Settings::default_for(self.kind())
    }
}

/// Pose and velocity of one body, as an engine reports it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyState {
    /// Centre of mass (= body origin in every scene).
    pub position: Vec3,
    /// Orientation.
    pub rotation: Quat,
    /// Linear velocity.
    pub linear_velocity: Vec3,
    /// Angular velocity, world frame.
    pub angular_velocity: Vec3,
}

/// A scene built into one engine.
pub trait Engine {
    /// Advance one step of the scene's `dt`. An error means the engine refused to go on.
    fn step(&mut self) -> Result<(), String>;
    /// Every body's state, in scene order, into `out` (cleared first).
    fn read_states(&self, out: &mut Vec<BodyState>);
}

/// Builds `scene` into the engine chosen by `settings`.
pub fn build(scene: &Scene, settings: &Settings) -> Result<Box<dyn Engine>, String> {
    match *settings {
        Settings::Tether { .. } => Ok(Box::new(super::tether_engine::TetherEngine::new(
            scene, settings,
        )?)),
        Settings::Rapier { .. } => Ok(Box::new(super::rapier_engine::RapierEngine::new(
            scene, settings,
        ))),
    }
}
