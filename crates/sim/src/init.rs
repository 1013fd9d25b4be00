//! Initial configurations.

use plugflow_core::Particles;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use crate::SimError;
use crate::packing::{Packing, PackingRequest, pack};
use crate::scene::{Scene, Species};

/// The initial configuration of a scene: the frozen wall `points` (at rest, if the scene has walls), the colloids
/// of a finite-size species at the centres of a disordered packing ([`crate::packing`]), and every point species
/// uniformly at random in the free volume (between the surfaces, outside every colloid), with Maxwell–Boltzmann
/// velocities at kT and no net momentum. Ids run from 0 in the order the species are declared.
///
/// Without walls, points are placed as LAMMPS `create_atoms random` does; the soft DPD core resolves overlaps within
/// a few steps.
pub fn fill(scene: &Scene, points: &[[f64; 3]]) -> Result<(Particles, Option<Packing>), SimError> {
    let mut rng = ChaCha8Rng::seed_from_u64(scene.seed ^ 0x1a2b_3c4d_5e6f_7081);
    let channel = scene.walls.as_ref().map(|w| w.channel);
    let l = scene.simbox.lengths();
    let packing = match scene.species.iter().find(|s| s.radius > 0.0) {
        None => None,
        Some(s) => Some(
            pack(&PackingRequest {
                simbox: scene.simbox,
                channel,
                radius: s.radius,
                count: s.count as usize,
                seed: scene.seed,
                max_iterations: PACKING_ITERATIONS,
            })
            .map_err(|e| SimError::Packing(e, scene.path.clone()))?,
        ),
    };
    let centres: &[[f64; 3]] = packing.as_ref().map_or(&[], |p| &p.centres);
    let radius = scene.species.iter().map(|s| s.radius).fold(0.0, f64::max);
    // A point may not start inside a colloid. The test is a plain scan: a few million distances for the paper's
    // suspensions, milliseconds once per run.
    let outside_colloids = |r: &[f64; 3]| {
        centres.iter().all(|c| {
            let d2: f64 = (0..3)
                .map(|a| scene.simbox.minimum_image(r[a] - c[a], a).powi(2))
                .sum();
            d2 > radius * radius
        })
    };
    let total = scene.particle_count() as usize + points.len();
    let mut p = Particles::with_capacity(total);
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
        for n in 0..s.count as usize {
            let pos = if s.radius > 0.0 {
                centres.get(n).copied().unwrap_or_default()
            } else {
                loop {
                    let r = [0, 1, 2].map(|a| scene.simbox.wrap(rng.random::<f64>() * l[a], a));
                    if channel.is_none_or(|c| c.in_channel(r[0], r[1])) && outside_colloids(&r) {
                        break r;
                    }
                }
            };
            let vel = [0, 1, 2].map(|_| scale * rng.sample::<f64, _>(StandardNormal));
            p.push(id, k as u16, pos, vel);
            id += 1;
        }
    }
    remove_momentum(&mut p, &scene.species);
    Ok((p, packing))
}

/// FIRE iterations the packing may take before it reports the suspension as jammed (the paper's densest
/// suspension needs about 20 000).
const PACKING_ITERATIONS: usize = 400_000;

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
