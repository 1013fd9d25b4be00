//! Helpers shared by the validation modules: scene loading from the repository, runs on a fixed thread pool,
//! and the peer reference numbers measured with LAMMPS (`data/reference/lammps-fluid.json`).

use std::path::{Path, PathBuf};

use plugflow_sim::profile::SlabProfile;
use plugflow_sim::run::{Quiet, RunSummary, is_sample_step};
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
    lammps_reference_in("lammps-fluid.json", dt)
}

/// The reference at time step `dt` from `data/reference/<file>` (`lammps-fluid.json`: fix nve;
/// `lammps-shardlow.json`: fix shardlow + nve).
pub fn lammps_reference_in(file: &str, dt: f64) -> Reference {
    let path = repo().join("data/reference").join(file);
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

/// Least-squares polynomial of degree `degree` through the points (x, y): coefficients c with
/// y ≈ Σ_k c_k x^k, from an SVD of the Vandermonde matrix.
pub fn polyfit(x: &[f64], y: &[f64], degree: usize) -> Vec<f64> {
    plugflow_analysis::fit::polynomial("validation fit", x, y, degree)
        .unwrap_or_else(|e| panic!("least squares: {e}"))
        .coefficients
}

/// Mean and standard error of independent estimates (one per block).
pub fn mean_and_stderr(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let m = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// Shear viscosity of the standard fluid from `pipelines/scenes/reverse-poiseuille.toml`, measured once per test
/// binary (the viscosity validation asserts on it; the channel validation compares with it).
pub fn reverse_poiseuille_viscosity() -> ViscosityEstimate {
    static ONCE: std::sync::OnceLock<ViscosityEstimate> = std::sync::OnceLock::new();
    *ONCE.get_or_init(measure_reverse_poiseuille)
}

#[derive(Clone, Copy, Debug)]
pub struct ViscosityEstimate {
    /// From the profile of the whole sampling period.
    pub eta: f64,
    /// From the spread of five block estimates.
    pub stderr: f64,
}

/// In the lower half of the box the body force is +g, in the upper half −g; the steady profile is
/// v_x(y) = (ρg / 2η)·y·(d − y) on [0, d] and its mirror image on [d, 2d], d = L_y/2. Folding the halves,
/// u(y) = [v(y) − v(y + d)] / 2, and fitting u = A·y·(d − y) + B gives η = ρg / (2A).
fn measure_reverse_poiseuille() -> ViscosityEstimate {
    let s = scene("reverse-poiseuille.toml", &[]);
    let ly = s.simbox.lengths()[1];
    let (rho, g) = (3.0, 0.03);
    let blocks = profile_blocks(&s, 5, 0.5, &mut |_| {}).blocks;
    let eta_of = |prof: &SlabProfile| {
        let (y, vx): (Vec<f64>, Vec<f64>) = prof.rows(0, 1.0).iter().map(|r| (r.y, r.v[0])).unzip();
        plugflow_analysis::fit::reverse_poiseuille_viscosity(&y, &vx, ly, rho, g)
            .unwrap_or_else(|e| panic!("reverse Poiseuille: {e}"))
            .0
    };
    let per: Vec<f64> = blocks.iter().map(eta_of).collect();
    let (_, stderr) = mean_and_stderr(&per);
    let eta = eta_of(&merged(&blocks));
    eprintln!("reverse Poiseuille: η = {eta:.4} ± {stderr:.4} (blocks {per:.4?})");
    ViscosityEstimate { eta, stderr }
}

/// Slab profiles of a run, one per block of its sampling period, and its summary.
pub struct ProfileBlocks {
    pub blocks: Vec<SlabProfile>,
    pub summary: RunSummary,
}

/// Runs `scene` on two threads, sampling slab profiles of `width` on the run's sample steps into `blocks`
/// consecutive blocks, and calling `after_step` after every step.
pub fn profile_blocks(
    scene: &Scene,
    blocks: usize,
    width: f64,
    after_step: &mut (dyn FnMut(&Engine) + Send),
) -> ProfileBlocks {
    let empty = SlabProfile::new(scene.simbox.lengths(), width, scene.species.len());
    let mut profiles = vec![empty; blocks];
    let summary = run_observed(scene, &mut |e| {
        if let Some(b) = sample_block(scene, blocks, e.step_count()) {
            profiles[b].sample(e.particles());
        }
        after_step(e);
    });
    ProfileBlocks {
        blocks: profiles,
        summary,
    }
}

/// For a run of `scene` from step 0: which of `blocks` equal blocks of the sampling period `step` falls in, if it
/// is a sample step at all.
pub fn sample_block(scene: &Scene, blocks: usize, step: u64) -> Option<usize> {
    if !is_sample_step(scene, 0, step) {
        return None;
    }
    let start = (scene.output.equilibration_fraction * scene.steps as f64).ceil() as u64;
    let per_block = (scene.steps - start).div_ceil(blocks as u64);
    Some((((step - start - 1) / per_block) as usize).min(blocks - 1))
}

/// The profiles of all blocks as one.
pub fn merged(blocks: &[SlabProfile]) -> SlabProfile {
    let mut all = blocks[0].clone();
    for b in &blocks[1..] {
        all.merge(b);
    }
    all
}
