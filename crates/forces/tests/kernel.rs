//! The pair-force kernel against the DPD formula applied by hand: forces are antisymmetric to the bit, agree with
//! `Dpd::evaluate` for pairs across a periodic boundary, vanish beyond the range, and do not depend on the order
//! in which particles are stored.

use plugflow_core::{NeighborList, Particles, SimBox};
use plugflow_forces::{Gather, PairForces, PairNoise, PairTable, pair::Dpd};

const SEED: u64 = 99;
const STEP: u64 = 12;
const DT: f64 = 0.01;

fn table() -> PairTable {
    let mut t = PairTable::new(1);
    t.set_dpd(0, 0, Dpd::new(25.0, 4.5, 1.0, 1.0), 0.0);
    t
}

/// Forces (indexed by id) on `p` from the kernel, and the total virial.
fn kernel_forces(mut p: Particles) -> (Vec<[f64; 3]>, f64) {
    let simbox = SimBox::new([5.0, 5.0, 5.0]).expect("box");
    let mut list = NeighborList::new(&simbox, 1.0, 0.3).expect("list");
    list.build(&simbox, &mut p);
    let mut pf = PairForces::new();
    let vel = p.vel.clone();
    pf.compute(
        &table(),
        &list,
        &p,
        &vel,
        PairNoise::for_step(SEED, STEP),
        1.0 / DT.sqrt(),
    );
    let mut force: [Vec<f64>; 3] = Default::default();
    for f in force.iter_mut() {
        f.resize(p.len(), 0.0);
    }
    pf.result().gather(&list, &mut force, Gather::Overwrite);
    let mut by_id = vec![[0.0; 3]; p.len()];
    for i in 0..p.len() {
        by_id[p.id[i] as usize] = [force[0][i], force[1][i], force[2][i]];
    }
    (by_id, pf.result().virial())
}

#[test]
fn a_pair_across_the_boundary_gets_the_dpd_force_and_its_exact_opposite() {
    // Particle 0 at x = 0.1, particle 1 at x = 4.7: through the periodic face they are 0.4 apart, with some y and z.
    let (a, b) = ([0.1, 2.0, 2.0], [4.7, 2.2, 1.9]);
    let (va, vb) = ([0.3, -0.2, 0.5], [-0.1, 0.4, 0.0]);
    let mut p = Particles::default();
    p.push(0, 0, a, va);
    p.push(1, 0, b, vb);
    let (f, virial) = kernel_forces(p);
    for ax in 0..3 {
        assert_eq!(f[0][ax], -f[1][ax], "antisymmetry, axis {ax}");
    }
    // By hand: r_01 = a − (b − L x̂).
    let d = [a[0] - (b[0] - 5.0), a[1] - b[1], a[2] - b[2]];
    let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let rdv = (0..3).map(|k| d[k] * (va[k] - vb[k])).sum::<f64>() / r;
    let theta = PairNoise::for_step(SEED, STEP).theta(0, 1) / DT.sqrt();
    let mag = Dpd::new(25.0, 4.5, 1.0, 1.0).evaluate(r, rdv, theta);
    for ax in 0..3 {
        let expected = mag * d[ax] / r;
        assert!(
            (f[0][ax] - expected).abs() < 1e-12,
            "axis {ax}: {} vs {expected}",
            f[0][ax]
        );
    }
    assert!((virial - mag * r).abs() < 1e-12);
}

#[test]
fn pairs_beyond_the_cutoff_feel_nothing() {
    let mut p = Particles::default();
    p.push(0, 0, [1.0, 1.0, 1.0], [1.0, 0.0, 0.0]);
    p.push(1, 0, [2.0 + 1e-9, 1.0, 1.0], [-1.0, 0.0, 0.0]);
    let (f, virial) = kernel_forces(p);
    assert_eq!(f, vec![[0.0; 3]; 2]);
    assert_eq!(virial, 0.0);
}

#[test]
fn forces_do_not_depend_on_storage_order() {
    // Eight particles in a cluster; stored in two different orders, each particle's force is the same bits.
    let pts: Vec<[f64; 3]> = (0..8)
        .map(|k| {
            let k = k as f64;
            [
                2.0 + 0.31 * (k * 1.7).sin(),
                2.0 + 0.29 * (k * 2.3).cos(),
                2.0 + 0.05 * k,
            ]
        })
        .collect();
    let vel = |k: usize| [0.1 * k as f64, -0.05 * k as f64, 0.02];
    let mut forward = Particles::default();
    let mut backward = Particles::default();
    for k in 0..8 {
        forward.push(k as u32, 0, pts[k], vel(k));
    }
    for k in (0..8).rev() {
        backward.push(k as u32, 0, pts[k], vel(k));
    }
    let (f1, _) = kernel_forces(forward);
    let (f2, _) = kernel_forces(backward);
    let total: f64 = f1.iter().map(|f| f[0].abs()).sum();
    assert!(total > 1.0, "the cluster must interact");
    // Sums are taken in list order, which follows the cell sort, not the input order, so they agree exactly.
    assert_eq!(f1, f2);
}
