//! Shear viscosity of the standard DPD fluid from reverse-Poiseuille flow
//! (`pipelines/scenes/reverse-poiseuille.toml`).
//!
//! In the lower half of the box the body force is +g, in the upper half −g; the steady profile is
//! v_x(y) = (ρg / 2η)·y·(d − y) on [0, d] and its mirror image on [d, 2d], d = L_y/2. Folding the halves,
//! u(y) = [v(y) − v(y + d)] / 2, and fitting u = A·y·(d − y) + B gives η = ρg / (2A).
//!
//! Reference: MODEL.md, "reverse-Poiseuille measurements of this fluid give about 0.86" (kinetic theory, Eq. 8 of
//! the paper, gives 0.957, which neglects the conservative force's contribution and overestimates).
//! Tolerance 3 % (the issue's); the run's statistical error, from five blocks, is ≈ 0.5 % and is checked to be under 1 %.

use plugflow_validation::{run_observed, scene};

const BINS: usize = 40;

#[test]
fn reverse_poiseuille_viscosity_is_0_86() {
    let s = scene("reverse-poiseuille.toml", &[]);
    let ly = s.simbox.lengths()[1];
    let (rho, g) = (3.0, 0.03);
    let start = (s.output.equilibration_fraction * s.steps as f64) as u64;
    let blocks = 5;
    let per_block = (s.steps - start) / blocks;
    // Per block: Σ v_x and counts per bin, sampled every 10 steps.
    let mut sums = vec![[0.0f64; BINS]; blocks as usize];
    let mut counts = vec![[0u64; BINS]; blocks as usize];
    run_observed(&s, &mut |e| {
        let step = e.step_count();
        if step <= start || step % 10 != 0 {
            return;
        }
        let b = (((step - start - 1) / per_block) as usize).min(blocks as usize - 1);
        let p = e.particles();
        for i in 0..p.len() {
            let y = p.pos[1][i].rem_euclid(ly);
            let k = ((y / ly * BINS as f64) as usize).min(BINS - 1);
            sums[b][k] += p.vel[0][i];
            counts[b][k] += 1;
        }
    });
    let eta_of = |sum: &[f64; BINS], count: &[u64; BINS]| {
        let v: Vec<f64> = (0..BINS).map(|k| sum[k] / count[k] as f64).collect();
        let half = BINS / 2;
        let d = 0.5 * ly;
        let w = ly / BINS as f64;
        // Least squares of u = A·q + B with q = y(d − y).
        let (mut sq, mut su, mut sqq, mut squ) = (0.0, 0.0, 0.0, 0.0);
        for k in 0..half {
            let y = (k as f64 + 0.5) * w;
            let q = y * (d - y);
            let u = 0.5 * (v[k] - v[k + half]);
            sq += q;
            su += u;
            sqq += q * q;
            squ += q * u;
        }
        let n = half as f64;
        let a = (n * squ - sq * su) / (n * sqq - sq * sq);
        rho * g / (2.0 * a)
    };
    let per: Vec<f64> = (0..blocks as usize)
        .map(|b| eta_of(&sums[b], &counts[b]))
        .collect();
    let mut total_sum = [0.0; BINS];
    let mut total_count = [0u64; BINS];
    for b in 0..blocks as usize {
        for k in 0..BINS {
            total_sum[k] += sums[b][k];
            total_count[k] += counts[b][k];
        }
    }
    let eta = eta_of(&total_sum, &total_count);
    let m = per.iter().sum::<f64>() / per.len() as f64;
    let stderr = (per.iter().map(|x| (x - m).powi(2)).sum::<f64>()
        / (per.len() * (per.len() - 1)) as f64)
        .sqrt();
    eprintln!("reverse Poiseuille: η = {eta:.4} ± {stderr:.4} (blocks {per:.4?})");
    assert!(
        stderr < 0.01 * eta,
        "the run is too short: η stderr {stderr} is over 1 %"
    );
    assert!(
        (eta - 0.86).abs() < 0.03 * 0.86,
        "η = {eta:.4} is not within 3 % of 0.86"
    );
}
