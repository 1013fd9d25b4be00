//! Multiple time stepping for the colloids' own conservative forces (r-RESPA: Tuckerman, Berne & Martyna,
//! J. Chem. Phys. 97, 1990 (1992)), under the splitting integrator (`integrator.colloid_substeps = n`).
//!
//! Why: once the splitting solves the frictions exactly, the stiffest force left is the double layer between
//! overlapping colloids (k = κ·F0·e^(−κh), 5 300 kT/r_c² at h = −0.75 in the paper's flow, ω = √(k/μ) ≈ 21 τ⁻¹
//! for a colloid pair). Velocity Verlet samples a harmonic mode at the kinetic temperature kT/(1 − (ωΔt/2)²), so
//! at Δt = 0.03 those pairs run ≈ 10 % hot: the colloids' temperature rises with Δt while the solvent's does not
//! (docs/validation.md, "Large time steps"). The colloid–colloid pairs are few (≈ 8 per colloid), so they are
//! cheap to evaluate n times per step, while the solvent's forces, which set the cost, are evaluated once.
//!
//! The step, with F = F_slow + F_fast (F_fast: the colloid–colloid pair forces, which the force pass computes
//! with the others and the engine keeps apart here; F_slow: everything else) and δt = Δt/n:
//!
//! 1. v += ½Δt·F_slow/m for every particle; the point particles drift x += Δt·v;
//! 2. the colloids, n times: v += ½δt·F_fast/m, x += δt·v, F_fast at the new positions (the colloid pairs only),
//!    v += ½δt·F_fast/m, the last force being that of the full force pass at the step's end;
//! 3. the force pass (all forces, the list rebuilt if needed), then v += ½Δt·F_slow/m + ½δt·F_fast/m;
//! 4. the friction sweep, as without substeps.
//!
//! With n = 1 this is velocity Verlet; the engine then takes its ordinary path and this code never runs. The
//! force array keeps the total force (the stress, the virial and a checkpoint see what they saw before); F_fast
//! is a function of the positions and the list alone (the double layer is conservative), so a restored engine
//! recomputes it bit for bit instead of storing it.

use plugflow_core::Particles;
use rayon::prelude::*;

/// Particles per parallel task (fixed, so that the split cannot depend on the thread count).
const CHUNK: usize = 4096;

/// The colloids' substeps and the fast force they integrate.
#[derive(Debug)]
pub struct ColloidSubsteps {
    n: usize,
    /// Per species: finite size and mobile, so moved in the substeps.
    substepped: Vec<bool>,
    /// F_fast per particle (zero for every point particle).
    fast: [Vec<f64>; 3],
    /// The substepped particles, in storage order (refreshed every step: a list build reorders them).
    members: Vec<usize>,
}

impl ColloidSubsteps {
    /// Substeps `n` (> 1) for the species that have a radius and are not frozen.
    pub fn new(n: usize, radius: &[f64], frozen: &[bool]) -> Self {
        assert!(n > 1, "one substep is plain velocity Verlet");
        Self {
            n,
            substepped: radius
                .iter()
                .zip(frozen)
                .map(|(&r, &f)| r > 0.0 && !f)
                .collect(),
            fast: Default::default(),
            members: Vec::new(),
        }
    }

    /// The fast-force array for `len` particles, for the force pass to gather the colloid pairs into.
    pub fn fast_mut(&mut self, len: usize) -> &mut [Vec<f64>; 3] {
        for f in &mut self.fast {
            f.resize(len, 0.0);
        }
        &mut self.fast
    }

    /// Steps 1 and 2: the slow half kick of every particle, the drift of the point particles, and the colloids'
    /// substeps, `fast_force(p, fast)` computing F_fast at the colloids' current positions into `fast`.
    pub fn drift(
        &mut self,
        p: &mut Particles,
        inv_mass: &[f64],
        dt: f64,
        mut fast_force: impl FnMut(&Particles, &mut [Vec<f64>; 3]),
    ) {
        let substepped = &self.substepped;
        for a in 0..3 {
            p.pos[a]
                .par_chunks_mut(CHUNK)
                .zip(p.vel[a].par_chunks_mut(CHUNK))
                .zip(p.force[a].par_chunks(CHUNK))
                .zip(self.fast[a].par_chunks(CHUNK))
                .zip(p.species.par_chunks(CHUNK))
                .for_each(|((((x, v), f), fast), s)| {
                    for k in 0..x.len() {
                        let sp = s[k] as usize;
                        v[k] += 0.5 * dt * (f[k] - fast[k]) * inv_mass[sp];
                        if !substepped[sp] {
                            x[k] += dt * v[k];
                        }
                    }
                });
        }
        self.find_members(p);
        let h = dt / self.n as f64;
        for s in 0..self.n {
            for &i in &self.members {
                let w = inv_mass[p.species[i] as usize];
                for a in 0..3 {
                    p.vel[a][i] += 0.5 * h * self.fast[a][i] * w;
                    p.pos[a][i] += h * p.vel[a][i];
                }
            }
            if s + 1 < self.n {
                fast_force(p, &mut self.fast);
                self.half_kick(p, inv_mass, h);
            }
        }
    }

    /// Step 3, after the force pass has put the total force in `p.force` and F_fast in [`Self::fast_mut`]: the
    /// slow half kick of every particle and the colloids' last fast half kick.
    pub fn kick(&mut self, p: &mut Particles, inv_mass: &[f64], dt: f64) {
        // The force pass may have rebuilt the list, which reorders the particles.
        self.find_members(p);
        for a in 0..3 {
            p.vel[a]
                .par_chunks_mut(CHUNK)
                .zip(p.force[a].par_chunks(CHUNK))
                .zip(self.fast[a].par_chunks(CHUNK))
                .zip(p.species.par_chunks(CHUNK))
                .for_each(|(((v, f), fast), s)| {
                    for k in 0..v.len() {
                        v[k] += 0.5 * dt * (f[k] - fast[k]) * inv_mass[s[k] as usize];
                    }
                });
        }
        self.half_kick(p, inv_mass, dt / self.n as f64);
    }

    fn find_members(&mut self, p: &Particles) {
        let substepped = &self.substepped;
        self.members.clear();
        self.members.extend(
            p.species
                .iter()
                .enumerate()
                .filter(|&(_, &s)| substepped[s as usize])
                .map(|(i, _)| i),
        );
    }

    fn half_kick(&self, p: &mut Particles, inv_mass: &[f64], h: f64) {
        for &i in &self.members {
            let w = inv_mass[p.species[i] as usize];
            for a in 0..3 {
                p.vel[a][i] += 0.5 * h * self.fast[a][i] * w;
            }
        }
    }
}
