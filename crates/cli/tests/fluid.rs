//! `analyze fluid` on recorded equilibrium fluids (issue 14's time-step chart), and what the splitting integrator
//! does to the fluid at a large time step.
//!
//! Setting: the standard DPD fluid (n = 3, a = 25, γ = 4.5, kT = 1) in a periodic 10³ box, 3 000 particles,
//! one frame per τ, means after the scene's 20 % equilibration.

mod common;
use common::plugflow_ok;

use std::path::{Path, PathBuf};

/// Records the fluid with `integrator` (a TOML inline table) at `dt` for `time` τ and analyses it.
fn recorded(
    root: &Path,
    name: &str,
    integrator: &str,
    dt: f64,
    time: f64,
) -> (serde_json::Value, serde_json::Value) {
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../pipelines/scenes/fluid.toml"
    );
    let run: PathBuf = root.join(name);
    let steps = (time / dt).round() as u64;
    let frame = (1.0 / dt).round() as u64;
    let s = |p: &Path| p.to_str().expect("path").to_string();
    plugflow_ok(&[
        "simulate",
        scene,
        "--out",
        &s(&run),
        "--quiet",
        "--threads",
        "2",
        "--set",
        "box.lengths=[10.0, 10.0, 10.0]",
        "--set",
        &format!("integrator={integrator}"),
        "--set",
        &format!("run.dt={dt}"),
        "--set",
        &format!("run.steps={steps}"),
        "--set",
        &format!("output.frame_interval={frame}"),
        "--set",
        &format!("output.thermo_interval={frame}"),
        "--set",
        "output.sample_interval=1",
        "--set",
        &format!("output.checkpoint_interval={steps}"),
    ]);
    plugflow_ok(&[
        "analyze",
        "fluid",
        &s(&run),
        "--bin",
        "0.05",
        "--out",
        &s(&run.join("analysis")),
    ]);
    let read = |p: PathBuf| {
        serde_json::from_str(&std::fs::read_to_string(p).expect("file")).expect("json")
    };
    (
        read(run.join("summary.json")),
        read(run.join("analysis/fluid.json")),
    )
}

/// Quantity: the configurational temperature ⟨|∇U|²⟩/⟨∇²U⟩ of the recorded positions, and g(r) at large r.
/// Reference: in a canonical ensemble kT_conf equals kT exactly (Rugh 1997), and g → 1 beyond the correlation
/// length. At Δt = 0.005 with Groot–Warren λ = 0.65 the integrator's own error is below 0.2 % in both
/// temperatures (docs/validation.md, "Large time steps"). Tolerance: 1 % for kT_conf, three times its block
/// error over 120 frames (≈ 0.3 %; a run of half the length measured 0.45 %); |g − 1| < 0.02 over r ∈ [2, 2.5],
/// where the bins' errors are ≈ 0.005.
/// A wrong Laplacian sign or factor, a missing pair end, or a wrong g(r) normalisation moves these by far more.
#[test]
fn the_configurational_temperature_of_an_equilibrium_fluid_is_the_thermostat_s() {
    let root = std::env::temp_dir().join(format!("plugflow-fluid-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (summary, fluid) = recorded(
        &root,
        "gw",
        r#"{ kind = "groot-warren", lambda = 0.65 }"#,
        0.005,
        150.0,
    );
    let kt = summary["temperature_mean"].as_f64().unwrap();
    let conf = fluid["kt_configurational"]["mean"].as_f64().unwrap();
    let conf_err = fluid["kt_configurational"]["err"].as_f64().unwrap();
    eprintln!(
        "Δt = 0.005, λ = 0.65: kT = {kt:.4}, kT_conf = {conf:.4} ± {conf_err:.4}, D = {}",
        fluid["diffusion"]["mean"]
    );
    assert!((kt - 1.0).abs() < 0.005, "kinetic kT = {kt}");
    assert!(
        conf_err < 0.004,
        "kT_conf error {conf_err}: the run is too short for the test"
    );
    assert!((conf - 1.0).abs() < 0.01, "kT_conf = {conf} ± {conf_err}");
    for b in fluid["rdf"].as_array().unwrap() {
        let (r, g) = (b["r"].as_f64().unwrap(), b["g"].as_f64().unwrap());
        if r >= 2.0 {
            assert!((g - 1.0).abs() < 0.02, "g({r}) = {g}");
        }
    }
    let d = fluid["diffusion"]["mean"].as_f64().unwrap();
    assert!(d > 0.0 && d.is_finite(), "D = {d}");
    let _ = std::fs::remove_dir_all(&root);
}

/// Quantity: kinetic kT and pressure of the fluid under the splitting integrator at Δt = 0.04, against kT = 1 and
/// the small-Δt pressure 23.66 (velocity Verlet at Δt = 0.0025 in this box, docs/validation.md). Measured
/// (pipelines/studies/timestep.sh fluid, 120 τ): kT 1.0046 ± 0.0017, p 23.657 ± 0.006; velocity Verlet at the same
/// Δt: kT 1.027, p 23.84 (+0.75 %). Tolerance: kT within 1 % (the issue's bound; the statistical error of 60 τ is
/// ≈ 0.2 %) and p within 0.4 % (velocity Verlet is outside it; the error of p over 60 τ is ≈ 0.04 %).
#[test]
fn the_splitting_integrator_holds_kt_and_pressure_at_dt_0_04() {
    let root = std::env::temp_dir().join(format!("plugflow-fluid-split-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&root);
    let (summary, _) = recorded(&root, "split", r#"{ kind = "shardlow" }"#, 0.04, 75.0);
    let kt = summary["temperature_mean"].as_f64().unwrap();
    let p = summary["pressure_mean"].as_f64().unwrap();
    eprintln!("Δt = 0.04, splitting: kT = {kt:.4}, p = {p:.3}");
    assert!((kt - 1.0).abs() < 0.01, "kT = {kt}");
    assert!((p - 23.66).abs() < 0.004 * 23.66, "p = {p}");
    let _ = std::fs::remove_dir_all(&root);
}
