//! The friction half of the splitting integrator: every pairwise friction with its random partner, solved
//! exactly for one pair at a time and swept over the pairs in a fixed order.
//!
//! A pair (i, j) with friction ζ along r̂ and the random force that the fluctuation–dissipation theorem pairs with
//! it (amplitude √(2·kT·ζ)) changes only the pair's relative normal velocity u = r̂·(v_i − v_j), and conserves the
//! pair's momentum. With 1/μ = 1/m_i + 1/m_j (a frozen wall point has 1/m = 0), u is an Ornstein–Uhlenbeck
//! process, du = −ζ/μ·u·dt + √(2kTζ)/μ·dW, whose update over Δt is exact:
//!
//!   u' = c·u + √(kT/μ·(1 − c²))·g,   c = exp(−ζΔt/μ),   g ~ N(0, 1)
//!
//! and the impulse μ·(u' − u)·r̂ goes to i, its opposite to j. The update is unconditionally stable (|c| < 1 for
//! any ζΔt), which is the point: the lubrication friction at the ξ_min cap, ζΔt/μ ≈ 3 at Δt = 0.03, is what limits
//! the explicit schemes. Sweeping the pairs one after another (each seeing the velocities its predecessors left)
//! is Shardlow's S1 splitting (Shardlow, SIAM J. Sci. Comput. 24, 1267 (2003); LAMMPS `fix shardlow`, which does
//! the DPD pairs only); the exact pair solution is that of De Fabritiis, Serrano, Delgado-Buscalioni & Coveney,
//! Phys. Rev. E 74, 056707 (2006), and the "DPD-Trotter" scheme of Leimkuhler & Shang, J. Comput. Phys. 280, 72
//! (2015). The noise is the counter-based number of [`PairNoise`] (Gaussian or uniform: see [`Noise`]).
//!
//! The sweep is serial in slot order: the result is the same for any thread count (the order of a list depends
//! only on the particles, never on threads), and the cost is one pass over the pairs.
//!
//! What the sweep leaves per slot is the impulse divided by Δt, a force along r̂: the stress and the wall force
//! read it like any pair force, so the momentum balance of the channel still closes.

use plugflow_core::{PairSlots, Particles};

use rayon::prelude::*;

use crate::{PairNoise, SlotForces};

/// The friction of one pair: coefficient ζ (force per relative normal velocity) and the temperature of its
/// random partner (0 for a purely dissipative friction).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairFriction {
    pub zeta: f64,
    pub kt: f64,
}

impl PairFriction {
    /// The impulse on i along r̂ over `dt` for a pair with relative normal velocity `u`, inverse reduced mass
    /// `inv_mu` (> 0) and standard normal number `g`.
    #[inline(always)]
    pub fn impulse(&self, u: f64, inv_mu: f64, dt: f64, g: f64) -> f64 {
        let c = (-self.zeta * inv_mu * dt).exp();
        let spread = (self.kt * inv_mu * (1.0 - c * c)).max(0.0).sqrt();
        (c * u + spread * g - u) / inv_mu
    }

    /// For one body against a wall at rest (`inv_mu` = 1/m): the correction to add to a BAOAB step's normal
    /// displacement ½·dt·(u₀ + u′), so that the step moves the body as the exact Ornstein–Uhlenbeck flow of
    /// position and velocity does, starting at the sweep's velocity `u`; u′ is [`PairFriction::impulse`]'s new
    /// velocity for the same `g`, `g2` an independent standard normal number (see [`PairFriction::ou_step`]).
    pub fn exact_drift(&self, u: f64, u0: f64, inv_mu: f64, dt: f64, g: f64, g2: f64) -> f64 {
        if self.zeta * inv_mu * dt <= 0.0 {
            return 0.0;
        }
        let (travelled, u_new) = self.ou_step(u, inv_mu, dt, g, g2);
        travelled - 0.5 * dt * (u0 + u_new)
    }

    /// For one body against a wall at rest (`inv_mu` = 1/m): the exact Ornstein–Uhlenbeck flow of position and
    /// velocity over `dt` from the velocity `u`, as (displacement, new velocity), the new velocity that of
    /// [`PairFriction::impulse`] for the same `g`, `g2` an independent standard normal number. The displacement
    /// has mean u·(1 − c)/γ (c = e^{−γ·dt}, γ = ζ/m) and, with σ² = kT/m, variance σ²·(2γdt − 3 + 4c − c²)/γ² and
    /// covariance σ²·(1 − c)²/γ with the new velocity (Uhlenbeck & Ornstein 1930; Chandrasekhar 1943, ch. II).
    pub fn ou_step(&self, u: f64, inv_mu: f64, dt: f64, g: f64, g2: f64) -> (f64, f64) {
        let gamma = self.zeta * inv_mu;
        let x = gamma * dt;
        if x <= 0.0 {
            return (u * dt, u);
        }
        let one_minus_c = -(-x).exp_m1();
        let c = 1.0 - one_minus_c;
        let sigma2 = self.kt * inv_mu;
        let var_v = sigma2 * one_minus_c * (1.0 + c);
        // 2x − 3 + 4c − c² loses every digit to cancellation for small x, where it is 2x³/3 − x⁴/2 + ….
        let shape = if x < 1e-2 {
            x * x * x * (2.0 / 3.0 - x / 2.0 + x * x * 7.0 / 30.0)
        } else {
            2.0 * x - 3.0 + 4.0 * c - c * c
        };
        let var_x = sigma2 * shape / (gamma * gamma);
        let cov = sigma2 * one_minus_c * one_minus_c / gamma;
        let u_new = c * u + var_v.max(0.0).sqrt() * g;
        let noise = if var_v > 0.0 {
            cov / var_v.sqrt() * g + (var_x - cov * cov / var_v).max(0.0).sqrt() * g2
        } else {
            0.0
        };
        (u * one_minus_c / gamma + noise, u_new)
    }
}

/// Which part of a step's friction update a sweep is: part `index` of `count` equal parts of a step of `step_dt`
/// (the lubrication sweeps of the engine; `SweepPart::whole` for one sweep over the whole step).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepPart {
    pub index: usize,
    pub count: usize,
    pub step_dt: f64,
}

impl SweepPart {
    /// The one part of a step of `dt`.
    pub fn whole(dt: f64) -> Self {
        Self {
            index: 0,
            count: 1,
            step_dt: dt,
        }
    }

    /// The part's own time step, `step_dt / count`.
    pub fn dt(&self) -> f64 {
        self.step_dt / self.count as f64
    }

    pub fn is_last(&self) -> bool {
        self.index + 1 == self.count
    }
}

/// One particle as the sweep reads and writes it, in one cache line: the pairs of a list reach their particles
/// in an order close to but not quite sequential, and separate coordinate arrays cost six misses a pair.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
struct Atom {
    x: [f64; 3],
    v: [f64; 3],
    inv_mass: f64,
    id: u32,
    species: u16,
}

/// The friction step over a set of pair lists: [`FrictionSweep::load`] the particles, [`FrictionSweep::sweep`]
/// each list in turn, [`FrictionSweep::store`] the new velocities.
#[derive(Clone, Debug, Default)]
pub struct FrictionSweep {
    atoms: Vec<Atom>,
    /// Per chunk of slots, its active pairs (reused between steps).
    active: Vec<Vec<Active>>,
}

impl FrictionSweep {
    /// Copies in the particles' positions, velocities, ids and species, with `inv_mass` per species (0 for a
    /// frozen wall point).
    pub fn load(&mut self, p: &Particles, inv_mass: &[f64]) {
        self.atoms.clear();
        self.atoms.extend((0..p.len()).map(|i| Atom {
            x: [p.pos[0][i], p.pos[1][i], p.pos[2][i]],
            v: [p.vel[0][i], p.vel[1][i], p.vel[2][i]],
            inv_mass: inv_mass[p.species[i] as usize],
            id: p.id[i],
            species: p.species[i],
        }));
    }

    /// Writes the swept velocities back.
    pub fn store(&self, vel: &mut [Vec<f64>; 3]) {
        for (i, a) in self.atoms.iter().enumerate() {
            for c in 0..3 {
                vel[c][i] = a.v[c];
            }
        }
    }

    /// The velocity of particle `i` as the sweep has left it so far.
    pub fn velocity(&self, i: usize) -> [f64; 3] {
        self.atoms[i].v
    }

    /// Sets the velocity of particle `i` (for a friction outside the lists, such as the wall's).
    pub fn set_velocity(&mut self, i: usize, v: [f64; 3]) {
        self.atoms[i].v = v;
    }

    /// Sweeps the pairs of `list` in slot order, applying each pair's exact friction update over `dt`.
    /// `friction(s_i, s_j, r²)` gives the friction of a pair of species s_i, s_j at squared centre distance r²
    /// (None where nothing acts). Leaves in `out` each slot's impulse / Δt (the force on i) and its virial, and
    /// calls `on_frozen(j, f)` with the force on every frozen particle of a pair (the wall's share).
    ///
    /// Everything of a pair's update but its relative velocity depends on positions only: r̂, the decay c and the
    /// noise. A first pass computes those for every slot in parallel chunks (each slot's numbers depend on that
    /// slot alone) and keeps the active pairs; the serial second pass is then one multiply-add per pair and
    /// component: Δp = μ·(c − 1)·u + μ·√(kT/μ·(1 − c²))·g.
    pub fn sweep(
        &mut self,
        list: &PairSlots,
        noise: Noise,
        dt: f64,
        friction: impl Fn(usize, usize, f64) -> Option<PairFriction> + Sync,
        out: &mut SlotForces,
        on_frozen: &mut impl FnMut(usize, [f64; 3]),
    ) {
        self.sweep_part(list, noise, SweepPart::whole(dt), friction, out, on_frozen);
    }

    /// Part `part.index` of `part.count` sweeps of `list` that together make a step of `part.step_dt`: the update
    /// over `part.dt()` as [`FrictionSweep::sweep`], but adding each slot's impulse / `step_dt` to `out` (which
    /// part 0 zeroes), so that after the last part `out` holds the step's total impulse / Δt.
    pub fn sweep_part(
        &mut self,
        list: &PairSlots,
        noise: Noise,
        part: SweepPart,
        friction: impl Fn(usize, usize, f64) -> Option<PairFriction> + Sync,
        out: &mut SlotForces,
        on_frozen: &mut impl FnMut(usize, [f64; 3]),
    ) {
        let dt = part.dt();
        let rows = list.slot_rows();
        let (_, nbrs) = list.raw_rows();
        let codes = list.shift_codes();
        let shifts = list.shift_table();
        let atoms = &self.atoms;
        let slots = list.pairs();
        self.active
            .resize_with(slots.div_ceil(SLOT_CHUNK), Vec::new);
        self.active
            .par_iter_mut()
            .enumerate()
            .for_each(|(c, active)| {
                active.clear();
                for k in c * SLOT_CHUNK..((c + 1) * SLOT_CHUNK).min(slots) {
                    let (i, j) = (rows[k] as usize, nbrs[k] as usize);
                    let (a, b) = (&atoms[i], &atoms[j]);
                    let s = shifts[codes[k] as usize];
                    let d = [
                        a.x[0] - b.x[0] + s[0],
                        a.x[1] - b.x[1] + s[1],
                        a.x[2] - b.x[2] + s[2],
                    ];
                    let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                    let Some(pair) = friction(a.species as usize, b.species as usize, r2) else {
                        continue;
                    };
                    if !(r2 > 0.0 && pair.zeta > 0.0) {
                        continue;
                    }
                    let r = r2.sqrt();
                    let inv_r = 1.0 / r;
                    let inv_mu = a.inv_mass + b.inv_mass;
                    let decay = (-pair.zeta * inv_mu * dt).exp();
                    let spread = (pair.kt * inv_mu * (1.0 - decay * decay)).max(0.0).sqrt();
                    active.push(Active {
                        slot: k as u32,
                        i: i as u32,
                        j: j as u32,
                        e: [d[0] * inv_r, d[1] * inv_r, d[2] * inv_r],
                        r,
                        gain: (decay - 1.0) / inv_mu,
                        kick: spread * noise.draw(a.id, b.id) / inv_mu,
                    });
                }
            });
        self.apply(slots, part, out, on_frozen);
    }

    /// The serial second pass over the active pairs of the first: the impulses / `step_dt` go into `out`, which
    /// part 0 zeroes and later parts add to.
    fn apply(
        &mut self,
        slots: usize,
        part: SweepPart,
        out: &mut SlotForces,
        on_frozen: &mut impl FnMut(usize, [f64; 3]),
    ) {
        out.resize(slots);
        let (force, virial) = out.parts_mut();
        let [fx, fy, fz] = force;
        if part.index == 0 {
            fx.fill(0.0);
            fy.fill(0.0);
            fz.fill(0.0);
            virial.fill(0.0);
        }
        let inv_dt = 1.0 / part.step_dt;
        let atoms = &mut self.atoms;
        for p in self.active.iter().flatten() {
            let (i, j, e) = (p.i as usize, p.j as usize, p.e);
            let (vi, vj) = (atoms[i].v, atoms[j].v);
            let u = e[0] * (vi[0] - vj[0]) + e[1] * (vi[1] - vj[1]) + e[2] * (vi[2] - vj[2]);
            let dp = p.gain * u + p.kick;
            let (wi, wj) = (atoms[i].inv_mass, atoms[j].inv_mass);
            for c in 0..3 {
                atoms[i].v[c] += dp * wi * e[c];
                atoms[j].v[c] -= dp * wj * e[c];
            }
            let f = [dp * e[0] * inv_dt, dp * e[1] * inv_dt, dp * e[2] * inv_dt];
            let k = p.slot as usize;
            if part.index == 0 {
                (fx[k], fy[k], fz[k], virial[k]) = (f[0], f[1], f[2], dp * inv_dt * p.r);
            } else {
                fx[k] += f[0];
                fy[k] += f[1];
                fz[k] += f[2];
                virial[k] += dp * inv_dt * p.r;
            }
            if wj == 0.0 {
                on_frozen(j, [-f[0], -f[1], -f[2]]);
            }
            if wi == 0.0 {
                on_frozen(i, f);
            }
        }
    }
}

/// The number each pair's update draws: a [`PairNoise`] number, Gaussian or uniform (both of unit variance).
///
/// The exact update leaves the Maxwell distribution invariant with Gaussian noise. Where a step's decay c is
/// near 0 (lubrication at the cap: c ≈ 0.03 at Δt = 0.03) the update draws the pair's relative velocity almost
/// afresh, so the number must be Gaussian. Where c is near 1 (the DPD pairs: c ≥ 0.64 at Δt = 0.05) a step's
/// noise is a small part of the velocity and many steps add up to a Gaussian, as in every explicit DPD scheme
/// (Groot & Warren 1997 use the uniform number); the uniform number costs one hash, Box–Muller a logarithm and a
/// cosine more, which is most of a DPD pair's update.
#[derive(Clone, Copy, Debug)]
pub enum Noise {
    Gaussian(PairNoise),
    Uniform(PairNoise),
}

impl Noise {
    #[inline(always)]
    fn draw(&self, a: u32, b: u32) -> f64 {
        match self {
            Noise::Gaussian(n) => n.gaussian(a, b),
            Noise::Uniform(n) => n.theta(a, b),
        }
    }
}

/// Slots per parallel task of the first pass (fixed, so the split does not depend on the thread count).
const SLOT_CHUNK: usize = 4096;

/// One active pair of the serial pass: its slot and particles, r̂ and r, and the position-dependent parts of the
/// impulse Δp = gain·u + kick.
#[derive(Clone, Copy, Debug)]
struct Active {
    slot: u32,
    i: u32,
    j: u32,
    e: [f64; 3],
    r: f64,
    gain: f64,
    kick: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_free_pair_relaxes_exactly() {
        // Without noise u' = e^(−ζΔt/μ)·u, for any ζΔt, and the impulse conserves momentum.
        let f = PairFriction {
            zeta: 30.0,
            kt: 0.0,
        };
        let (u, inv_mu, dt) = (2.0, 1.0 / 0.5, 0.1);
        let dp = f.impulse(u, inv_mu, dt, 0.0);
        let u_new = u + dp * inv_mu;
        assert!((u_new - u * (-30.0f64 * 2.0 * 0.1).exp()).abs() < 1e-12);
        // Far past the explicit limit (ζΔt/μ = 600) the pair still only stops.
        let dp = f.impulse(u, inv_mu, 10.0, 0.0);
        assert!((u + dp * inv_mu).abs() < 1e-12);
    }

    #[test]
    fn the_stationary_spread_is_the_equipartition_value() {
        // From u = 0 with c → 0 the new u has variance kT/μ: g = 1 gives √(kT/μ).
        let f = PairFriction { zeta: 1e6, kt: 1.3 };
        let inv_mu = 1.0 / 12.0 + 1.0;
        let dp = f.impulse(0.0, inv_mu, 1.0, 1.0);
        assert!((dp * inv_mu - (1.3 * inv_mu).sqrt()).abs() < 1e-12);
        // Against a frozen point (1/m_j = 0) μ is the particle's mass.
        let dp = f.impulse(0.0, 1.0, 1.0, 1.0);
        assert!((dp - 1.3f64.sqrt()).abs() < 1e-12);
    }

    /// The BAOAB step of a free body against a wall, A(½Δt) O(Δt) A(½Δt) in the normal coordinate, with or
    /// without the exact-drift correction: the mean square displacement over `steps` and the final ⟨u²⟩, over
    /// `walkers` started from the stationary velocity distribution.
    fn free_walkers(
        exact: bool,
        f: PairFriction,
        m: f64,
        dt: f64,
        walkers: usize,
        steps: usize,
    ) -> (f64, f64) {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut normal = move || {
            let (u1, u2): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random::<f64>());
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        let (mut msd, mut u2) = (0.0, 0.0);
        for _ in 0..walkers {
            let (mut x, mut u) = (0.0, (f.kt / m).sqrt() * normal());
            for _ in 0..steps {
                let u0 = u;
                x += 0.5 * dt * u;
                let (g, g2) = (normal(), normal());
                let u_new = u + f.impulse(u, 1.0 / m, dt, g) / m;
                if exact {
                    x += f.exact_drift(u, u0, 1.0 / m, dt, g, g2);
                }
                u = u_new;
                x += 0.5 * dt * u;
            }
            msd += x * x;
            u2 += u * u;
        }
        (msd / walkers as f64, u2 / walkers as f64)
    }

    #[test]
    fn the_exact_wall_drift_diffuses_at_kt_over_zeta() {
        // Quantity: the diffusion of a free body of mass m under friction ζ (the colloid at the wall's ξ_min cap:
        // m = 24.5, ζ = 2 820, Δt = 0.03, γΔt = 3.4). Reference: the Ornstein–Uhlenbeck flow, whose mean square
        // displacement after t from the stationary state is 2D·(t − (1 − e^{−γt})/γ), D = kT/ζ, and whose ⟨u²⟩
        // is kT/m. Tolerance: 4 standard errors of the estimates over 20 000 walkers (√(2/20 000) = 1 % each).
        // Plain BAOAB, which redraws the velocity every step and drifts on it, diffuses at kT·Δt/(2m) here, 1.7×
        // too fast: the check that the test can fail.
        let (m, dt, steps, walkers) = (24.5, 0.03, 40, 20_000);
        let f = PairFriction {
            zeta: 2820.0,
            kt: 1.0,
        };
        let gamma = f.zeta / m;
        let t = steps as f64 * dt;
        let expected = 2.0 * f.kt / f.zeta * (t - (1.0 - (-gamma * t).exp()) / gamma);
        let tol = 4.0 * (2.0 / walkers as f64).sqrt();
        let (msd, u2) = free_walkers(true, f, m, dt, walkers, steps);
        assert!(
            (msd / expected - 1.0).abs() < tol,
            "exact drift: MSD {msd:.4e}, OU {expected:.4e}"
        );
        assert!(
            (u2 * m / f.kt - 1.0).abs() < tol,
            "exact drift: m<u²>/kT = {:.4}",
            u2 * m
        );
        let (plain, _) = free_walkers(false, f, m, dt, walkers, steps);
        eprintln!(
            "MSD / OU: exact drift {:.4}, plain BAOAB {:.4} (γΔt/2 = {:.3}); m<u²>/kT {:.4}",
            msd / expected,
            plain / expected,
            0.5 * gamma * dt,
            u2 * m / f.kt
        );
        assert!(
            plain / expected > 1.5,
            "plain BAOAB: MSD {plain:.4e}, OU {expected:.4e}"
        );
        // Where γΔt ≪ 1 the correction's mean vanishes as −u·γ²Δt³/12: BAOAB's drift already resolves the
        // friction there (γΔt = 0.05: next term 5 % of it).
        let soft = PairFriction { zeta: m, kt: 1.0 };
        let shift = soft.exact_drift(0.3, 0.3, 1.0 / m, 0.05, 0.0, 0.0);
        let leading = -0.3 * 0.05f64.powi(3) / 12.0;
        assert!(
            (shift / leading - 1.0).abs() < 0.1,
            "shift {shift:e}, leading term {leading:e}"
        );
    }
}
