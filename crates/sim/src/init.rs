//! Initial configurations.

use plugflow_core::{Particles, SimBox};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::scene::Species;

/// Places every species' particles uniformly at random in the box (as LAMMPS `create_atoms random` does; the
/// soft DPD core resolves overlaps within a few steps) and draws Maxwell–Boltzmann velocities at `kt`, with the
/// total momentum then removed. Ids run from 0 in the order the species are declared.
pub fn random_fill(simbox: &SimBox, species: &[Species], kt: f64, seed: u64) -> Particles {
    // A stream of its own, so that the placement does not share numbers with the pair noise.
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x1a2b_3c4d_5e6f_7081);
    let total: u64 = species.iter().map(|s| s.count).sum();
    let mut p = Particles::with_capacity(total as usize);
    let l = simbox.lengths();
    let mut id = 0u32;
    for (k, s) in species.iter().enumerate() {
        let scale = (kt / s.mass).sqrt();
        for _ in 0..s.count {
            let pos = [0, 1, 2].map(|a| simbox.wrap(rng.random::<f64>() * l[a], a));
            let vel = [0, 1, 2].map(|_| scale * rng.sample::<f64, _>(StandardNormal));
            p.push(id, k as u16, pos, vel);
            id += 1;
        }
    }
    remove_momentum(&mut p, species);
    p
}

/// Subtracts the centre-of-mass velocity.
pub fn remove_momentum(p: &mut Particles, species: &[Species]) {
    let mut momentum = [0.0; 3];
    let mut mass = 0.0;
    for i in 0..p.len() {
        let m = species[p.species[i] as usize].mass;
        mass += m;
        for a in 0..3 {
            momentum[a] += m * p.vel[a][i];
        }
    }
    for a in 0..3 {
        let v = momentum[a] / mass;
        p.vel[a].iter_mut().for_each(|x| *x -= v);
    }
}
