//! Python bindings for tether: the extension module `tether._tether`, which
//! the `tether` package (python/tether) re-exports. Thin wrappers only: every
//! physical computation and every value check lives in the core crate; this
//! crate converts arguments, names them in errors, keeps Python ids and
//! World identities, and releases the GIL while stepping.
//!
//! Layout: `convert` (arguments and errors), `world` (`tether.World`),
//! `bodies` (its `add_*` methods and their shared options), `geometry`
//! (`add_mesh`, `add_heightfield`: static geometry), `batch` (its array
//! setters and flat state), `game` (forces on many bodies, scene queries,
//! events; `RayHit`, `Event`), `many` (`tether.step_many`), `objects`
//! (`Body`, `Constraint`, `Contact`), `snapshot` (the pickle format).

mod batch;
mod bodies;
mod convert;
mod game;
mod geometry;
mod many;
mod objects;
mod snapshot;
mod world;

use pyo3::prelude::*;

/// tether's Python extension module; import it as `tether`.
#[pymodule]
fn _tether(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<world::PyWorld>()?;
    m.add_class::<objects::PyBody>()?;
    m.add_class::<objects::PyConstraint>()?;
    m.add_class::<objects::PyContact>()?;
    m.add_class::<game::PyRayHit>()?;
    m.add_class::<game::PyEvent>()?;
    m.add_function(wrap_pyfunction!(many::step_many, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
