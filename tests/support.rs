//! Helpers shared by the validation modules: scene loading from the repository, runs on a fixed thread pool,
//! and the peer reference numbers measured with LAMMPS (`data/reference/lammps-fluid.json`).

use std::path::{Path, PathBuf};

use plugflow_sim::run::{Quiet, RunSummary};
use plugflow_sim::{Engine, Scene};

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Loads `pipelines/scenes/<name>` with `--set`-style overrides.
pub fn scene(name: &str, overrides: &[&str]) -> Scene {
    let sets: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scene::load(&repo().join("pipelines/scenes").join(name), &sets)
        .unwrap_or_else(|e| panic!("{e}"))
}

/// Runs a scene on two threads (the CI machine's cores), calling `after_step` with the engine after every step.
pub fn run_observed(scene: &Scene, after_step: &mut (dyn FnMut(&Engine) + Send)) -> RunSummary {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("thread pool");
    pool.install(|| {
        let mut engine = Engine::new(scene).unwrap_or_else(|e| panic!("{e}"));
        plugflow_sim::run::run_with(&mut engine, scene, &mut Quiet, after_step)
            .unwrap_or_else(|e| panic!("{e}"))
    })
}

/// Runs a scene on two threads and returns its summary.
pub fn run(scene: &Scene) -> RunSummary {
    run_observed(scene, &mut |_| {})
}

/// Means and standard errors from the LAMMPS runs of `../shared/bench/lammps-fluid.in`.
#[derive(Debug)]
pub struct Reference {
    pub temperature: f64,
    pub temperature_stderr: f64,
    pub pressure: f64,
    pub pressure_stderr: f64,
}

/// The LAMMPS reference for the standard fluid at time step `dt` (see data/reference/README.md).
pub fn lammps_reference(dt: f64) -> Reference {
    let path = repo().join("data/reference/lammps-fluid.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let json: serde_json::Value = serde_json::from_str(&text).expect("reference JSON");
    let runs = json["runs"].as_array().expect("runs");
    let run = runs
        .iter()
        .find(|r| (r["dt"].as_f64().unwrap_or(f64::NAN) - dt).abs() < 1e-12)
        .unwrap_or_else(|| panic!("no LAMMPS reference at dt = {dt}"));
    let f = |k: &str| {
        run[k]
            .as_f64()
            .unwrap_or_else(|| panic!("reference field {k}"))
    };
    Reference {
        temperature: f("temperature_mean"),
        temperature_stderr: f("temperature_stderr"),
        pressure: f("pressure_mean"),
        pressure_stderr: f("pressure_stderr"),
    }
}
