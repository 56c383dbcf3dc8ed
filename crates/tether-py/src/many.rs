//! `tether.step_many`: independent Worlds stepped in parallel on a rayon
//! thread pool, with the GIL released.
//!
//! Each World is one task and is stepped by one thread from start to end, by
//! the same `World::step` calls a lone `w.step(steps=..)` makes, so it ends
//! bit for bit where stepping it alone would (the core keeps no state outside
//! the World and uses no randomness).

use crate::convert::{self, integer, opt_real, value_error};
use crate::world::{check_dt, PyWorld, Stepper};
use pyo3::exceptions::{PyRuntimeError, PyTypeError};
use pyo3::prelude::*;
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// More threads than this is a mistake, not a machine.
const MAX_THREADS: i64 = 1024;

/// Pools by thread count, built on first use and kept: building one spawns
/// its threads, which would cost more than a step of a small World.
fn pool(threads: usize) -> PyResult<Arc<rayon::ThreadPool>> {
    static POOLS: OnceLock<Mutex<HashMap<usize, Arc<rayon::ThreadPool>>>> = OnceLock::new();
    let mut pools = POOLS.get_or_init(Default::default).lock().unwrap_or_else(|e| e.into_inner());
    if let Some(p) = pools.get(&threads) {
        return Ok(p.clone());
    }
    let built = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("tether-step-{i}"))
        .build()
        .map_err(|e| PyRuntimeError::new_err(format!("threads: could not start {threads} threads: {e}")))?;
    let built = Arc::new(built);
    pools.insert(threads, built.clone());
    Ok(built)
}

/// What went wrong with one World: the step that was refused and why, or a
/// panic inside the engine (a bug, reported rather than carried across the
/// FFI boundary).
enum Failure {
    Refused { done: u32, error: tether::Error },
    Panicked(String),
}

fn step_one(stepper: &mut Stepper<'_>, dt: f32, steps: u32) -> Result<(), Failure> {
    // As World.step does: every step's quarantines and events are kept.
    let run = std::panic::AssertUnwindSafe(|| stepper.run(dt, steps).map_err(|(done, error)| Failure::Refused { done, error }));
    std::panic::catch_unwind(run).unwrap_or_else(|panic| {
        let text = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        Err(Failure::Panicked(text))
    })
}

/// Steps every World in `worlds` (a sequence of tether.World) by `steps`
/// steps, in parallel Rust threads with the GIL released, and returns when
/// all are done.
///
/// Keyword-only: steps (default 1); dt, the step length for every World
/// (default: each World's own dt); threads, how many threads (default: one
/// per core, or RAYON_NUM_THREADS). Each World is stepped by one thread, by
/// the same calls World.step makes, so it ends bit for bit as if stepped
/// alone; Worlds share nothing, so any mix of sizes and settings is fine.
/// Threads pay off once a call holds a few milliseconds of work (64 Worlds
/// of 100 bodies: 1.9× on 2 cores); waking them costs tens of microseconds,
/// so a call on a few tiny Worlds is no faster than threads=1.
///
/// Raises ValueError naming the argument for a bad steps, dt or threads or
/// a World listed twice (TypeError for an item that is not a World), before
/// anything is stepped. If a World refuses a step (its own dt above the core's limit),
/// the others are still stepped to the end; the ValueError then names that
/// World's index (`worlds[i]`) and the step, and that World keeps the steps
/// it made before. While step_many runs, another Python thread touching one
/// of these Worlds gets RuntimeError.
///
/// Example:
///
///     worlds = [make_world(seed) for seed in range(64)]
///     tether.step_many(worlds, steps=100)
#[pyfunction]
#[pyo3(
    signature = (worlds, *, steps = None, dt = None, threads = None),
    text_signature = "(worlds, *, steps=1, dt=None, threads=None)"
)]
pub fn step_many(
    py: Python<'_>,
    worlds: Bound<'_, PyAny>,
    steps: Option<Bound<'_, PyAny>>,
    dt: Option<Bound<'_, PyAny>>,
    threads: Option<Bound<'_, PyAny>>,
) -> PyResult<()> {
    let steps = match steps.filter(|s| !s.is_none()) {
        Some(s) => convert::count(integer(&s, "steps")?, "steps")?,
        None => 1,
    };
    let dt = opt_real(dt.as_ref(), "dt")?.map(check_dt).transpose()?;
    if let Some(dt) = dt {
        // Checked here, not by each World's first step, so a bad dt changes nothing.
        let max = tether::limits::MAX_DT;
        if dt > max {
            return Err(value_error("dt", format!("must be at most {max} s, got {dt}")));
        }
    }
    let threads = match threads.filter(|t| !t.is_none()) {
        Some(t) => {
            let n = integer(&t, "threads")?;
            if !(1..=MAX_THREADS).contains(&n) {
                return Err(value_error("threads", format!("must be an integer in [1, {MAX_THREADS}], got {n}")));
            }
            Some(n as usize)
        }
        None => None,
    };

    let items = worlds
        .try_iter()
        .map_err(|_| PyTypeError::new_err("worlds: expected a sequence of tether.World"))?
        .collect::<PyResult<Vec<_>>>()?;
    let mut borrowed: Vec<PyRefMut<'_, PyWorld>> = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let world = item.cast::<PyWorld>().map_err(|_| {
            let ty = item.get_type().name().map(|n| n.to_string()).unwrap_or_default();
            PyTypeError::new_err(format!("worlds[{i}]: expected a tether.World, got {ty}"))
        })?;
        // A World listed twice is already borrowed here: only then look for
        // the earlier entry (a search per World would be quadratic).
        let w = world.try_borrow_mut().map_err(|_| match items[..i].iter().position(|earlier| earlier.is(item)) {
            Some(j) => value_error(&format!("worlds[{i}]"), format!("the same World as worlds[{j}]")),
            None => PyRuntimeError::new_err(format!("worlds[{i}]: World is busy: another thread is stepping it")),
        })?;
        borrowed.push(w);
    }

    let mut jobs: Vec<(Stepper<'_>, f32)> = borrowed
        .iter_mut()
        .map(|w| {
            let w = &mut **w;
            let dt = dt.unwrap_or(w.dt);
            (w.stepper(), dt)
        })
        .collect();
    // A lone World, or one thread, is stepped on this thread; threads=None
    // uses rayon's global pool (one thread per core, or RAYON_NUM_THREADS).
    let parallel = jobs.len() > 1 && threads != Some(1);
    let pool = match threads {
        Some(n) if parallel => Some(pool(n)?),
        _ => None,
    };
    let results: Vec<Result<(), Failure>> = py.detach(|| {
        let mut run = || -> Vec<Result<(), Failure>> {
            if parallel {
                jobs.par_iter_mut().map(|(stepper, dt)| step_one(stepper, *dt, steps)).collect()
            } else {
                jobs.iter_mut().map(|(stepper, dt)| step_one(stepper, *dt, steps)).collect()
            }
        };
        match &pool {
            Some(p) => p.install(run),
            None => run(),
        }
    });

    let failed: Vec<(usize, Failure)> =
        results.into_iter().enumerate().filter_map(|(i, r)| r.err().map(|f| (i, f))).collect();
    let Some((first, failure)) = failed.first() else {
        return Ok(());
    };
    let others = match failed.len() - 1 {
        0 => String::new(),
        _ => format!(
            " (worlds {} failed too)",
            failed[1..].iter().map(|(i, _)| i.to_string()).collect::<Vec<_>>().join(", ")
        ),
    };
    Err(match failure {
        Failure::Refused { done, error } => value_error(
            &format!("worlds[{first}]"),
            format!("step {done} of {steps} refused: {error}; the other worlds were stepped{others}"),
        ),
        Failure::Panicked(why) => PyRuntimeError::new_err(format!(
            "worlds[{first}]: the engine panicked (a bug in tether; that World's state is undefined): {why}{others}"
        )),
    })
}
