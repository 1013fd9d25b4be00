//! Channel flow of the pure DPD fluid between frozen-point walls (MODEL.md "Walls and channel").
//!
//! - Planar Poiseuille (`pipelines/scenes/channel-validation.toml`, h = 10, F_D = 0.03): the steady v_x(y) away
//!   from the walls fits a parabola whose curvature gives η = n·F_D / (−2·c₂), compared with the engine's own
//!   reverse-Poiseuille viscosity (no walls at all) within 5 % (the tolerance; the two block errors are
//!   ≈ 0.6 % each, though the planar run's true error is likelier 1–2 %: its halves differ by 3.6 %, see
//!   docs/validation.md; the interior density is checked to be the reverse-Poiseuille run's n = 3). The slip
//!   velocity, the velocity of the fluid in contact with the wall (its first 0.3 r_c) extrapolated to the
//!   surface, must be under 3 % of the centre-line velocity (the interior parabola extrapolated to the surface is
//!   reported too: it is higher, because the depleted layer behind the first fluid layer shears easily); the
//!   temperature (velocity
//!   variance about the local mean) flat across the channel within 2 %; and the force the fluid exerts on the
//!   walls must balance the body force (the exact momentum balance: wall shear stress = total body force over
//!   twice the wall area), within 4 block standard errors.
//! - The wall–fluid repulsion a: a scan over 5, 9.01, 15 and 25 measures the near-wall density oscillation and
//!   the slip (table in `reports/walls/wall-repulsion-scan.md` and docs/validation.md).
//! - Rough walls: the flux through each rough channel is below the planar one for the same body force
//!   (`reports/walls/rough-flux.md`).

use std::fmt::Write as _;
use std::sync::OnceLock;

use plugflow_sim::Scene;
use plugflow_sim::profile::{ProfileRow, SlabProfile};
use plugflow_validation::{
    mean_and_stderr, merged, polyfit, profile_blocks, repo, reverse_poiseuille_viscosity,
    sample_block, scene,
};

const BLOCKS: usize = 5;
/// Bin width of the profiles: fine enough to resolve the layering at the wall.
const WIDTH: f64 = 0.1;
/// The layer next to each surface whose velocity, extrapolated, gives the slip velocity: the first three bins,
/// the fluid in contact with the wall (the layering beyond it bends the profile; docs/validation.md "Walls").
const CONTACT: f64 = 0.3;

/// What a planar channel run gives.
#[derive(Clone, Debug)]
struct PlanarChannel {
    a_wall: f64,
    eta: f64,
    eta_stderr: f64,
    /// The fluid's velocity at the surfaces over the centre-line velocity.
    slip_ratio: f64,
    slip_stderr: f64,
    /// The interior parabola's value at the surfaces over the centre-line velocity (the hydrodynamic slip,
    /// which includes the easy shear of the depleted layer behind the first fluid layer), and the slip length
    /// it implies, δ = (h/4)·ratio.
    apparent_slip: f64,
    slip_length: f64,
    centre_velocity: f64,
    /// Interior density (the fit region) and the densest bin within one r_c of a surface.
    interior_density: f64,
    contact_density: f64,
    /// Depth of the first density minimum below the interior value, relative to it.
    first_minimum: f64,
    /// Per-bin temperatures in bins of 0.5, and their mean.
    temperatures: Vec<f64>,
    /// Mean force on the walls along x (pair forces on the wall points plus the bounce-back impulse per time),
    /// its block standard error, and the body force it balances.
    wall_force: (f64, f64),
    body_force: f64,
    bounce_rate: f64,
}

fn channel_scene(a_wall: f64, extra: &[&str]) -> Scene {
    let a = format!("pairs.1.a={a_wall}");
    let sets: Vec<&str> = std::iter::once(a.as_str())
        .chain(extra.iter().copied())
        .collect();
    scene("channel-validation.toml", &sets)
}

/// The parabola c₀ + c₁y + c₂y² of the profile's v_x over bins in [lo, hi].
fn parabola(rows: &[ProfileRow], lo: f64, hi: f64) -> Vec<f64> {
    let (y, v): (Vec<f64>, Vec<f64>) = rows
        .iter()
        .filter(|r| r.y > lo && r.y < hi)
        .map(|r| (r.y, r.v[0]))
        .unzip();
    polyfit(&y, &v, 2)
}

fn measure_planar(a_wall: f64, extra: &[&str]) -> PlanarChannel {
    let s = channel_scene(a_wall, extra);
    let c = s.walls.as_ref().expect("walls").channel;
    let f_d = 0.03;
    let (y0, y1) = (c.thickness, c.ly - c.thickness);
    // The fit leaves out one cutoff at each wall, where the density (and so the force per volume) oscillates.
    let (lo, hi) = (y0 + 1.0, y1 - 1.0);
    let wall = s.walls.as_ref().expect("walls").species as u16;
    let mut coarse = SlabProfile::new(s.simbox.lengths(), 0.5, s.species.len());
    // Per block and sample step: the pair force on the wall points along x and the bounce-back impulse so far.
    let mut wall_forces: Vec<Vec<(f64, f64)>> = vec![Vec::new(); BLOCKS];
    let run = profile_blocks(&s, BLOCKS, WIDTH, &mut |e| {
        if let Some(b) = sample_block(&s, BLOCKS, e.step_count()) {
            let p = e.particles();
            coarse.sample(p);
            let fx: f64 = (0..p.len())
                .filter(|&i| p.species[i] == wall)
                .map(|i| p.force[0][i])
                .sum();
            let impulse = e.wall_impulse();
            wall_forces[b].push((fx, impulse[0][0] + impulse[1][0]));
        }
    });
    let fluid_count = run.summary.species[0].particles as f64;
    let analyse = |prof: &SlabProfile| {
        let rows = prof.rows(0, 1.0);
        let interior: Vec<f64> = rows
            .iter()
            .filter(|r| r.y > lo && r.y < hi)
            .map(|r| r.density)
            .collect();
        let n = interior.iter().sum::<f64>() / interior.len() as f64;
        let k = parabola(&rows, lo, hi);
        let eta = n * f_d / (-2.0 * k[2]);
        let at = |y: f64| k[0] + k[1] * y + k[2] * y * y;
        let centre = at(-k[1] / (2.0 * k[2]));
        // The fluid's velocity at the surfaces: a straight line through the bins within CONTACT of each.
        let contact = |inside: &dyn Fn(f64) -> bool, surface: f64| {
            let (y, v): (Vec<f64>, Vec<f64>) = rows
                .iter()
                .filter(|r| inside(r.y))
                .map(|r| (r.y, r.v[0]))
                .unzip();
            let k = polyfit(&y, &v, 1);
            k[0] + k[1] * surface
        };
        let slip = 0.5
            * (contact(&|y| y > y0 && y < y0 + CONTACT, y0)
                + contact(&|y| y < y1 && y > y1 - CONTACT, y1));
        let apparent = 0.5 * (at(y0) + at(y1));
        (eta, slip / centre, centre, n, rows, apparent / centre)
    };
    let per: Vec<_> = run.blocks.iter().map(analyse).collect();
    let (eta, slip_ratio, centre, n, rows, apparent_slip) = analyse(&merged(&run.blocks));
    let (_, eta_stderr) = mean_and_stderr(&per.iter().map(|b| b.0).collect::<Vec<_>>());
    let (_, slip_stderr) = mean_and_stderr(&per.iter().map(|b| b.1).collect::<Vec<_>>());
    let near: Vec<&ProfileRow> = rows.iter().filter(|r| r.y > y0 && r.y < y0 + 1.0).collect();
    let contact = near.iter().map(|r| r.density).fold(0.0, f64::max);
    let minimum = near.iter().map(|r| r.density).fold(f64::INFINITY, f64::min);
    let interval = s.output.sample_interval as f64 * s.dt;
    let block_means: Vec<f64> = wall_forces
        .iter()
        .map(|f| {
            let pair = f.iter().map(|x| x.0).sum::<f64>() / f.len() as f64;
            let bounced = (f[f.len() - 1].1 - f[0].1) / ((f.len() - 1) as f64 * interval);
            pair + bounced
        })
        .collect();
    let temperatures = coarse
        .rows(0, 1.0)
        .into_iter()
        .filter(|r| r.y > y0 && r.y < y1)
        .map(|r| r.kt)
        .collect();
    PlanarChannel {
        a_wall,
        eta,
        eta_stderr,
        slip_ratio,
        slip_stderr,
        apparent_slip,
        slip_length: 0.25 * (y1 - y0) * apparent_slip,
        centre_velocity: centre,
        interior_density: n,
        contact_density: contact,
        first_minimum: (n - minimum) / n,
        temperatures,
        wall_force: mean_and_stderr(&block_means),
        body_force: fluid_count * f_d,
        bounce_rate: run.summary.species[0].bounce_backs_per_particle_step,
    }
}

/// The standard walls (a = 9.01), measured once and shared by the tests below.
fn standard_planar() -> &'static PlanarChannel {
    static ONCE: OnceLock<PlanarChannel> = OnceLock::new();
    ONCE.get_or_init(|| measure_planar(9.01, &[]))
}

#[test]
fn planar_poiseuille_flow_has_the_bulk_viscosity_no_slip_and_a_flat_temperature() {
    let m = standard_planar();
    let reference = reverse_poiseuille_viscosity();
    eprintln!("planar channel: {m:#?}");
    eprintln!(
        "η channel {:.4} ± {:.4} vs reverse Poiseuille {:.4} ± {:.4}",
        m.eta, m.eta_stderr, reference.eta, reference.stderr
    );
    assert!(
        m.eta_stderr < 0.02 * m.eta,
        "the run is too short: η stderr {:.4} is over 2 %",
        m.eta_stderr
    );
    let rel = (m.eta - reference.eta).abs() / reference.eta;
    assert!(
        rel < 0.05,
        "channel η = {:.4} differs from the reverse-Poiseuille η = {:.4} by {:.1} %",
        m.eta,
        reference.eta,
        100.0 * rel
    );
    eprintln!(
        "centre velocity {:.4}; slip: contact {:+.4} ± {:.4}, interior parabola {:+.4} (slip length {:.3})",
        m.centre_velocity, m.slip_ratio, m.slip_stderr, m.apparent_slip, m.slip_length
    );
    assert!(
        m.slip_ratio.abs() < 0.03,
        "slip velocity {:.4} of the centre-line velocity (± {:.4})",
        m.slip_ratio,
        m.slip_stderr
    );
    let mean = m.temperatures.iter().sum::<f64>() / m.temperatures.len() as f64;
    for (k, t) in m.temperatures.iter().enumerate() {
        assert!(
            (t / mean - 1.0).abs() < 0.02,
            "bin {k}: kT = {t:.4}, channel mean {mean:.4}: not flat within 2 %"
        );
    }
    // The comparison with reverse Poiseuille (n = 3) holds at equal density; see the scene's comment.
    assert!(
        (m.interior_density / 3.0 - 1.0).abs() < 0.01,
        "interior density {:.4}, not 3",
        m.interior_density
    );
    // At Δt = 0.01 the bulk fluid runs 0.5 % warm (temperature_and_pressure.rs); the channel may add shear heating.
    assert!((mean - 1.0).abs() < 0.02, "channel kT = {mean:.4}");
    // Steady state: the walls take up the whole body force (MODEL.md "Exact checks": the wall shear stress is the
    // total body force over twice the wall area). The fluid's mean acceleration is zero only on average, hence
    // a statistical tolerance.
    let (fw, fw_err) = m.wall_force;
    assert!(
        (fw - m.body_force).abs() < 4.0 * fw_err,
        "force on the walls {fw:.3} ± {fw_err:.3} does not balance the body force {:.3}",
        m.body_force
    );
}

#[test]
fn the_wall_repulsion_sets_the_near_wall_layering() {
    // The layering forms within a few τ and the bounce-back rate is the near-wall fluid's thermal crossing, so a
    // fifth of the standard run (95 τ from rest, the last 60 sampled) resolves both far beyond the differences
    // between the four walls (contact density 3.4 to 1.1 of the interior, bounce rates 4·10⁻³ to 1·10⁻³); the flow
    // is not developed in that time, so the scan reports no viscosity or slip (the standard run's are above).
    let short = ["run.steps=9500"];
    let scan: Vec<PlanarChannel> = [5.0, 9.01, 15.0, 25.0]
        .into_iter()
        .map(|a| measure_planar(a, &short))
        .collect();
    let mut table = String::from(
        "| wall–fluid a | interior density | contact density / interior | first minimum (depth) | \
         bounce-backs per fluid particle-step |\n\
         | --- | --- | --- | --- | --- |\n",
    );
    for m in &scan {
        let _ = writeln!(
            table,
            "| {} | {:.3} | {:.3} | {:.3} | {:.2e} |",
            m.a_wall,
            m.interior_density,
            m.contact_density / m.interior_density,
            m.first_minimum,
            m.bounce_rate
        );
    }
    eprintln!("{table}");
    write_report(
        "wall-repulsion-scan.md",
        &format!(
            "# Wall–fluid repulsion scan\n\nPlanar channel of `pipelines/scenes/channel-validation.toml` \
             (h = 10, F_D = 0.03, Δt = 0.01), 9 500 steps from rest, the last 6 000 sampled (the layering, not \
             the developed flow), profiles in bins of {WIDTH} r_c; contact density = the densest \
             bin within 1 r_c of a surface, over the interior density (the fit region); written by \
             `tests/validation/channel.rs`.\n\n{table}"
        ),
    );
    // A softer wall lets more fluid pile up against it and bounces more of it back.
    for w in scan.windows(2) {
        assert!(
            w[0].contact_density > w[1].contact_density,
            "contact density does not fall from a = {} to a = {}",
            w[0].a_wall,
            w[1].a_wall
        );
        assert!(
            w[0].bounce_rate > w[1].bounce_rate,
            "bounce-back rate does not fall from a = {} to a = {}",
            w[0].a_wall,
            w[1].a_wall
        );
    }
}

#[test]
fn rough_walls_carry_less_flux_than_planar_ones() {
    // 10 × 16 × 4 so that every topology fits two wavelengths of 5 and the ridges (A = 2.5) leave a gap of 9; 4
    // r_c deep (the flow does not vary along z, only the noise does). F_D = 0.02, the planar validation channel's
    // wall shear rate (≈ 0.5). The planar channel (h = 14) relaxes with τ_c = n·h²/(π²·η) ≈ 69 time units and
    // gets 5τ_c (35 000 steps) to reach its steady state; the rough ones, whose flowing gap is 9 (τ_c ≈ 29), 20 000
    // steps (7τ_c). Each is then sampled for 10 000 steps.
    let common = [
        "box.lengths=[10, 16, 4]",
        "walls.height=14",
        "body_force.force=[0.02, 0, 0]",
    ];
    let (n, eta, height) = (3.0, 0.86, 14.0);
    let relaxation = n * height * height / (std::f64::consts::PI.powi(2) * eta);
    let mut fluxes = Vec::new();
    for (name, steps, warm) in [
        ("channel-fluid.toml", 45_000, "0.7778"),
        ("channel-sinusoid.toml", 30_000, "0.6667"),
        ("channel-sawtooth.toml", 30_000, "0.6667"),
        ("channel-square.toml", 30_000, "0.6667"),
    ] {
        let steps = format!("run.steps={steps}");
        let warm = format!("output.equilibration_fraction={warm}");
        let sets: Vec<&str> = common
            .iter()
            .copied()
            .chain([steps.as_str(), warm.as_str()])
            .collect();
        let s = scene(name, &sets);
        let lx = s.simbox.lengths()[0];
        let mut blocks = [(0.0, 0u64); BLOCKS];
        let run = profile_blocks(&s, BLOCKS, 0.5, &mut |e| {
            if let Some(b) = sample_block(&s, BLOCKS, e.step_count()) {
                let p = e.particles();
                let px: f64 = (0..p.len())
                    .filter(|&i| p.species[i] == 0)
                    .map(|i| p.vel[0][i])
                    .sum();
                blocks[b].0 += px / lx;
                blocks[b].1 += 1;
            }
        });
        let per: Vec<f64> = blocks.iter().map(|(q, n)| q / *n as f64).collect();
        let (q, block_err) = mean_and_stderr(&per);
        // Blocks of 20 time units are shorter than the relaxation time, so their spread underrates the error of
        // the mean. The thermal bound does not: Σv_x fluctuates by √(N·kT/m) and decorrelates within τ_c (the
        // planar one, the longest), so over a window T the flux's error is at most √(N·kT/m · 2τ_c/T) / L_x.
        let particles = run.summary.species[0].particles;
        let window = (s.steps as f64 * (1.0 - s.output.equilibration_fraction)) * s.dt;
        let thermal = (particles as f64 * s.kt * 2.0 * relaxation / window).sqrt() / lx;
        let topology = s.walls.as_ref().expect("walls").channel.topology.name();
        fluxes.push((topology, q, block_err.max(thermal), particles));
    }
    let (_, planar, planar_err, _) = fluxes[0];
    let mut table = String::from(
        "| walls | fluid particles | flux (particles per time through a y–z section) | relative to planar |\n\
         | --- | --- | --- | --- |\n",
    );
    for &(t, q, err, n) in &fluxes {
        let _ = writeln!(
            table,
            "| {t} | {n} | {q:.2} ± {err:.2} | {:.3} |",
            q / planar
        );
    }
    eprintln!("{table}");
    write_report(
        "rough-flux.md",
        &format!(
            "# Flux through rough and planar channels\n\nPure fluid, 10 × 16 × 4 box, troughs at y = 1 and \
             y = 15, ridges A = 2.5 every λ = 5, F_D = 0.02, Δt = 0.01; planar 35 000 steps to its steady state, \
             rough 20 000, then 10 000 sampled; errors: the larger of {BLOCKS} blocks' and the thermal bound \
             √(N·kT·2τ_c/T)/L_x (τ_c = {relaxation:.0} time units). Written by `tests/validation/channel.rs`.\n\n{table}"
        ),
    );
    for &(t, q, err, _) in &fluxes[1..] {
        assert!(
            planar - q > 5.0 * (err * err + planar_err * planar_err).sqrt(),
            "{t}: flux {q:.2} ± {err:.2} is not clearly below the planar {planar:.2} ± {planar_err:.2}"
        );
    }
}

fn write_report(name: &str, text: &str) {
    let dir = repo().join("reports/walls");
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
}
