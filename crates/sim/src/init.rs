//! Initial configurations.

use plugflow_core::{Particles, SimBox};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::scene::{Scene, Species, Walls};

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

/// The frozen wall `points` (at rest) and every mobile species at random in the channel between the surfaces,
/// with Maxwell–Boltzmann velocities and no net momentum. Ids run from 0 in the order the species are declared.
pub fn channel_fill(scene: &Scene, walls: &Walls, points: &[[f64; 3]]) -> Particles {
    let mut rng = ChaCha8Rng::seed_from_u64(scene.seed ^ 0x1a2b_3c4d_5e6f_7081);
    let c = &walls.channel;
    let l = scene.simbox.lengths();
    let mobile: u64 = scene
        .species
        .iter()
        .filter(|s| !s.frozen)
        .map(|s| s.count)
        .sum();
    let mut p = Particles::with_capacity(mobile as usize + points.len());
    let mut id = 0u32;
    for (k, s) in scene.species.iter().enumerate() {
        if s.frozen {
            for &r in points {
                p.push(id, k as u16, r, [0.0; 3]);
                id += 1;
            }
            continue;
        }
        let scale = (scene.kt / s.mass).sqrt();
        for _ in 0..s.count {
            let pos = loop {
                let r = [0, 1, 2].map(|a| scene.simbox.wrap(rng.random::<f64>() * l[a], a));
                if c.in_channel(r[0], r[1]) {
                    break r;
                }
            };
            let vel = [0, 1, 2].map(|_| scale * rng.sample::<f64, _>(StandardNormal));
            p.push(id, k as u16, pos, vel);
            id += 1;
        }
    }
    remove_momentum(&mut p, &scene.species);
    p
}

/// Subtracts the centre-of-mass velocity of the mobile particles (frozen ones stay at rest).
pub fn remove_momentum(p: &mut Particles, species: &[Species]) {
    let mut momentum = [0.0; 3];
    let mut mass = 0.0;
    for i in 0..p.len() {
        let s = &species[p.species[i] as usize];
        if s.frozen {
            continue;
        }
        mass += s.mass;
        for a in 0..3 {
            momentum[a] += s.mass * p.vel[a][i];
        }
    }
    for a in 0..3 {
        let v = momentum[a] / mass;
        for i in 0..p.len() {
            if !species[p.species[i] as usize].frozen {
                p.vel[a][i] -= v;
            }
        }
    }
}
