//! Temperature and pressure of the standard DPD fluid (n = 3, a = 25, γ = 4.5, kT = 1, 12 × 50 × 12) against the
//! thermostat and against LAMMPS on the same system (`data/reference/lammps-fluid.json`, three seeds per Δt, made
//! with `data/reference/make-lammps-reference.sh`).
//!
//! Velocity Verlet with the DPD forces evaluated at the half-kicked velocity heats the fluid by a time-step
//! artefact (Groot & Warren 1997, Fig. 3): at λ = 0.5, LAMMPS measures kT = 1.0052 ± 0.0002 at Δt = 0.01 and
//! 1.0282 ± 0.0003 at Δt = 0.04. Groot & Warren's λ = 0.65 cancels most of it.

use plugflow_sim::run::RunSummary;
use plugflow_validation::{Reference, lammps_reference, lammps_reference_in, run, scene};

fn report(label: &str, r: &RunSummary, lammps: Option<&Reference>) {
    eprint!(
        "{label}: kT = {:.5} ± {:.5}, p = {:.4} ± {:.4}",
        r.temperature_mean, r.temperature_stderr, r.pressure_mean, r.pressure_stderr
    );
    if let Some(l) = lammps {
        eprint!(
            "; LAMMPS kT = {:.5} ± {:.5}, p = {:.4} ± {:.4}",
            l.temperature, l.temperature_stderr, l.pressure, l.pressure_stderr
        );
    }
    eprintln!();
}

/// Same system, same integrator (λ = 0.5 is LAMMPS's `fix nve`): kT agrees with LAMMPS within three combined
/// standard errors (≈ 0.002: ours ≈ 7e-4 from 10 blocks, LAMMPS's 2e-4 from 3 seeds), and the pressure within
/// 1 % (the tolerance; the two statistical errors are 0.02 % each, so 1 % would catch any missing or
/// mis-signed virial term, which moves p by several units).
fn matches_lammps(dt: f64, steps: u64) -> RunSummary {
    let s = scene(
        "fluid.toml",
        &[&format!("run.dt={dt}"), &format!("run.steps={steps}")],
    );
    let r = run(&s);
    let lammps = lammps_reference(dt);
    report(&format!("λ = 0.5, Δt = {dt}"), &r, Some(&lammps));
    assert!(
        r.temperature_stderr < 1e-3,
        "run too short: kT stderr {}",
        r.temperature_stderr
    );
    let sigma = (r.temperature_stderr.powi(2) + lammps.temperature_stderr.powi(2)).sqrt();
    let diff = (r.temperature_mean - lammps.temperature).abs();
    assert!(
        diff < 3.0 * sigma,
        "kT = {} vs LAMMPS {}: {diff:.5} apart, more than 3σ = {:.5}",
        r.temperature_mean,
        lammps.temperature,
        3.0 * sigma
    );
    let rel = (r.pressure_mean - lammps.pressure).abs() / lammps.pressure;
    assert!(
        rel < 0.01,
        "p = {} vs LAMMPS {}: {:.2} % apart",
        r.pressure_mean,
        lammps.pressure,
        100.0 * rel
    );
    r
}

#[test]
fn velocity_verlet_temperature_and_pressure_match_lammps_at_dt_0_01() {
    let r = matches_lammps(0.01, 10_000);
    // MODEL.md: simulations of this exact fluid give p ≈ 23.7 (Groot & Warren's fit, 25.7, over-predicts).
    assert!(
        (r.pressure_mean - 23.7).abs() < 0.237,
        "p = {} is not within 1 % of 23.7",
        r.pressure_mean
    );
}

#[test]
fn velocity_verlet_temperature_rises_at_dt_0_04_as_in_lammps() {
    let r = matches_lammps(0.04, 3000);
    assert!(
        r.temperature_mean > 1.02,
        "kT = {}: the known rise to ≈ 1.028 is missing",
        r.temperature_mean
    );
}

/// kT within 0.5 % of the thermostat at Δt = 0.01 (the bound). Plain velocity Verlet (λ = 0.5) sits on
/// that bound in both codes (1.0052 in LAMMPS), so this is checked with Groot & Warren's λ = 0.65, which measures
/// 1.0006 ± 0.0006 here (6 000 steps; 12 000 gave 1.0004 ± 0.0005). The run's standard error is checked to be under 1e-3, so the 0.5 % bound is a statement
/// about the integrator, not about noise.
#[test]
fn groot_warren_lambda_0_65_holds_kt_within_half_a_percent_at_dt_0_01() {
    let s = scene("fluid.toml", &["integrator.lambda=0.65", "run.steps=6000"]);
    let r = run(&s);
    report("λ = 0.65, Δt = 0.01", &r, None);
    assert!(
        r.temperature_stderr < 1e-3,
        "run too short: kT stderr {}",
        r.temperature_stderr
    );
    assert!(
        (r.temperature_mean - 1.0).abs() < 0.005,
        "kT = {} is not within 0.5 % of 1",
        r.temperature_mean
    );
}

/// The splitting integrator against its peer: LAMMPS `fix shardlow` + `fix nve` (`pair_style dpd/fdt`, the same
/// fluid and box, three seeds, `data/reference/lammps-shardlow.json`) at Δt = 0.05, where both schemes hold the
/// temperature 1.4 % high (velocity Verlet: +4.2 %). Both are Shardlow's S1 splitting (LAMMPS sweeps before the
/// Verlet step, we after; LAMMPS's pair update is Shardlow's, ours the exact one), so kT must agree within three
/// combined standard errors (ours ≈ 6e-4 over 50 τ of 21 600 particles, LAMMPS's 8e-4) and the pressure within
/// 0.2 % (LAMMPS's seeds agree to 0.01 %; velocity Verlet's pressure is 1 % higher here, so a friction left in
/// the force pass or a missing virial term would show).
#[test]
fn the_splitting_integrator_matches_lammps_fix_shardlow_at_dt_0_05() {
    let s = scene(
        "fluid.toml",
        &[
            "integrator={ kind = \"shardlow\" }",
            "run.dt=0.05",
            "run.steps=1200",
        ],
    );
    let r = run(&s);
    let lammps = lammps_reference_in("lammps-shardlow.json", 0.05);
    report("splitting, Δt = 0.05", &r, Some(&lammps));
    assert!(
        r.temperature_stderr < 1.5e-3,
        "run too short: kT stderr {}",
        r.temperature_stderr
    );
    let sigma = (r.temperature_stderr.powi(2) + lammps.temperature_stderr.powi(2)).sqrt();
    let diff = (r.temperature_mean - lammps.temperature).abs();
    assert!(
        diff < 3.0 * sigma,
        "kT = {} vs LAMMPS fix shardlow {}: {diff:.5} apart, more than 3σ = {:.5}",
        r.temperature_mean,
        lammps.temperature,
        3.0 * sigma
    );
    let rel = (r.pressure_mean - lammps.pressure).abs() / lammps.pressure;
    assert!(
        rel < 0.002,
        "p = {} vs LAMMPS {}: {:.3} % apart",
        r.pressure_mean,
        lammps.pressure,
        100.0 * rel
    );
}

/// The splitting in the BAOAB order (the sweep between two half drifts, temperatures from the half-step
/// velocities; docs/model.md) at Δt = 0.05, where S1 runs 1.3 % hot here and in LAMMPS: kT within the 1 %
/// of the thermostat (measured on the 10³ box: 0.9941 ± 0.0014, so the bound sits four errors away; this run's
/// error ≈ 6e-4 over 60 τ of 21 600 particles), and the pressure within 0.5 % of LAMMPS's velocity Verlet at
/// Δt = 0.01 (whose own time-step error is +0.16 %; BAOAB measured −0.13 % from the Δt = 0.0025 reference).
#[test]
fn the_baoab_splitting_holds_kt_within_one_percent_at_dt_0_05() {
    let s = scene(
        "fluid.toml",
        &[
            "integrator={ kind = \"shardlow\", order = \"baoab\" }",
            "run.dt=0.05",
            "run.steps=1200",
        ],
    );
    let r = run(&s);
    let lammps = lammps_reference_in("lammps-fluid.json", 0.01);
    report("BAOAB splitting, Δt = 0.05", &r, Some(&lammps));
    assert!(
        r.temperature_stderr < 1.5e-3,
        "run too short: kT stderr {}",
        r.temperature_stderr
    );
    assert!(
        (r.temperature_mean - 1.0).abs() < 0.01,
        "kT = {} is not within 1 % of 1",
        r.temperature_mean
    );
    let rel = (r.pressure_mean - lammps.pressure).abs() / lammps.pressure;
    assert!(
        rel < 0.005,
        "p = {} vs LAMMPS velocity Verlet at Δt = 0.01 {}: {:.3} % apart",
        r.pressure_mean,
        lammps.pressure,
        100.0 * rel
    );
}
