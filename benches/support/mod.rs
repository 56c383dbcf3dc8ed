//! Shared bench support: the scene catalog, the builders into tether and rapier, the
//! common engine interface and the error metrics, used by the benches, the report and the tests.
#![allow(dead_code, unused_imports)]

pub mod engine;
pub mod metrics;
pub mod rapier_engine;
pub mod run;
pub mod scene;
pub mod tether_engine;

pub use engine::{build, BodyState, Engine, EngineKind, Settings};
pub use metrics::{Geometry, Metrics, Tracker};
pub use run::{run, RunOutput};
pub use scene::{
    catalog, scene, MainMetric, Scene, Size, GROWTH_PAIRS, GROWTH_SCENES, SCENE_NAMES,
};
