//! The suspension model at rest: equipartition between the solvent and the colloids, and the diffusion of a
//! colloid in the solvent against Stokes–Einstein.

use plugflow_validation::{
    mean_and_stderr, polyfit, reverse_poiseuille_viscosity, run, run_observed, scene,
};

/// Quantity: the temperature of each species in an equilibrium suspension at φ = 0.40
/// (`suspension-equilibrium.toml`). Reference: kT = 1, the thermostat (equipartition). Tolerance: 2 % (the
/// issue's), against a block standard error that the test requires below 0.5 %, so a 2 % deviation is a real
/// one (the fluid's own Δt error at Δt = 0.005 is 0.1 %, docs/validation.md).
#[test]
fn both_species_of_an_equilibrium_suspension_hold_the_thermostat_temperature() {
    let s = scene("suspension-equilibrium.toml", &[]);
    let summary = run(&s);
    for sp in &summary.species {
        let t = sp.temperature.expect("mobile species have a temperature");
        eprintln!(
            "φ = 0.40 equilibrium: kT({}) = {:.4} ± {:.4} ({} particles)",
            sp.name, t.mean, t.stderr, sp.particles
        );
        assert!(
            t.stderr < 0.005,
            "{}: error bar {} too large to judge 2 %",
            sp.name,
            t.stderr
        );
        assert!(
            (t.mean - 1.0).abs() < 0.02,
            "{}: kT = {} ± {}",
            sp.name,
            t.mean,
            t.stderr
        );
    }
}

/// Quantity: the diffusion coefficient D of a single colloid (R = 1.25) in the solvent (`colloid-diffusion.toml`,
/// 12³ box, 600 τ), from its mean-square displacement over lags of 3–12 τ, past the velocity relaxation time
/// m/ζ ≈ 1 τ. (Several colloids would aggregate; see the scene.)
///
/// Reference: Stokes–Einstein with the solvent viscosity measured by reverse Poiseuille flow (η = 0.86) and
/// Hasimoto's finite-box correction for a periodic box of side L, D = kT/(6πηR_h)·(1 − 2.837·R_h/L +
/// 4.19·(R_h/L)³). The ratio to stick flow at R_h = R and the hydrodynamic radius R_h that D implies are
/// reported (docs/validation.md). A DPD colloid's R_h is not R: the solvent is coupled to it over the shell of
/// its DPD range, R < r < R + r_c, so R_h must lie between the slip radius at the surface (⅔·R, Stokes'
/// 4πηR) and stick at the shell's outer edge (R + r_c). Tolerance: that bracket, widened by two standard errors
/// of R_h (from the spread of the estimates of D over ten stretches of the run).
#[test]
fn a_colloid_diffuses_with_a_hydrodynamic_radius_within_its_coupling_shell() {
    let s = scene("colloid-diffusion.toml", &[]);
    let colloid = s
        .species
        .iter()
        .position(|sp| sp.radius > 0.0)
        .expect("colloids") as u16;
    let l = s.simbox.lengths();
    let every = 10u64;
    let equilibrated = (s.output.equilibration_fraction * s.steps as f64) as u64;
    // Unwrapped positions of each colloid (by id) every `every` steps after equilibration.
    let mut last: std::collections::BTreeMap<u32, [f64; 3]> = Default::default();
    let mut paths: std::collections::BTreeMap<u32, Vec<[f64; 3]>> = Default::default();
    run_observed(&s, &mut |e| {
        if e.step_count() < equilibrated || !e.step_count().is_multiple_of(every) {
            return;
        }
        let p = e.particles();
        for i in 0..p.len() {
            if p.species[i] != colloid {
                continue;
            }
            let r = [p.pos[0][i], p.pos[1][i], p.pos[2][i]];
            let path = paths.entry(p.id[i]).or_default();
            let next = match (last.get(&p.id[i]), path.last()) {
                (Some(prev), Some(at)) => std::array::from_fn(|a| {
                    let d = r[a] - prev[a];
                    at[a] + d - l[a] * (d / l[a]).round()
                }),
                _ => r,
            };
            last.insert(p.id[i], r);
            path.push(next);
        }
    });
    let dt = s.dt * every as f64;
    let lags: Vec<usize> = (3..=12).map(|t| (t as f64 / dt).round() as usize).collect();
    let d_per_colloid: Vec<f64> = paths
        .values()
        .map(|path| diffusion(path, &lags, dt))
        .collect();
    // The error bar: the spread of the estimates from ten consecutive stretches of the trajectory.
    let d_per_stretch: Vec<f64> = paths
        .values()
        .flat_map(|path| {
            let len = path.len() / 10;
            (0..10).map(move |b| path[b * len..(b + 1) * len].to_vec())
        })
        .map(|stretch| diffusion(&stretch, &lags, dt))
        .collect();
    let (_, d_err) = mean_and_stderr(&d_per_stretch);
    let d = d_per_colloid.iter().sum::<f64>() / d_per_colloid.len() as f64;
    let eta = reverse_poiseuille_viscosity().eta;
    let (r, box_l) = (1.25, l[0]);
    let hasimoto = 1.0 - 2.837 * r / box_l + 4.19 * (r / box_l).powi(3);
    let pi = std::f64::consts::PI;
    let stick = s.kt / (6.0 * pi * eta * r) * hasimoto;
    let slip = s.kt / (4.0 * pi * eta * r) * hasimoto;
    // The radius at which stick Stokes–Einstein, with the same correction, gives D (fixed-point iteration).
    let radius_for = |d: f64| {
        let mut r_h = r;
        for _ in 0..50 {
            r_h = s.kt / (6.0 * pi * eta * d)
                * (1.0 - 2.837 * r_h / box_l + 4.19 * (r_h / box_l).powi(3));
        }
        r_h
    };
    let r_h = radius_for(d);
    let r_h_err = 0.5 * (radius_for(d - d_err) - radius_for(d + d_err));
    eprintln!(
        "colloid diffusion: D = {d:.5} ± {d_err:.5} ({} colloid); Stokes–Einstein at R = {r}, η = {eta:.3}, \
         Hasimoto factor {hasimoto:.3}: stick {stick:.5} (ratio {:.3}), slip {slip:.5} (ratio {:.3}); \
         hydrodynamic radius (stick) {r_h:.3} ± {r_h_err:.3}",
        d_per_colloid.len(),
        d / stick,
        d / slip
    );
    // The bracket is 1.4 r_c wide; an error bar of a fifth of R resolves where in it R_h lies.
    assert!(
        r_h_err < 0.2 * r,
        "error bar {r_h_err} on R_h too large to judge"
    );
    let (lo, hi) = (2.0 / 3.0 * r, r + 1.0);
    assert!(
        r_h > lo - 2.0 * r_h_err && r_h < hi + 2.0 * r_h_err,
        "R_h = {r_h} ± {r_h_err} outside [{lo}, {hi}]"
    );
}

/// D from the slope of MSD(t) = 6·D·t + c over the `lags` (in samples of `dt`), each MSD averaged over every time
/// origin of the unwrapped `path`.
fn diffusion(path: &[[f64; 3]], lags: &[usize], dt: f64) -> f64 {
    let msd: Vec<f64> = lags
        .iter()
        .map(|&k| {
            let n = path.len() - k;
            (0..n)
                .map(|o| {
                    (0..3)
                        .map(|a| (path[o + k][a] - path[o][a]).powi(2))
                        .sum::<f64>()
                })
                .sum::<f64>()
                / n as f64
        })
        .collect();
    let t: Vec<f64> = lags.iter().map(|&k| k as f64 * dt).collect();
    polyfit(&t, &msd, 1)[1] / 6.0
}
