use plugflow_core::{NeighborList, Particles};
use rayon::prelude::*;

use crate::{PairNoise, PairTable};

/// Rows per parallel task. Fixed, so that the work split (and hence nothing at all) depends on the thread count.
const CHUNK: usize = 256;

/// The pair-force kernel and its scratch space: one force per pair slot of the neighbour list, and the virial
/// Σ r_ij·F_ij of each row.
#[derive(Clone, Debug, Default)]
pub struct PairForces {
    slots: Vec<[f64; 3]>,
    row_virial: Vec<f64>,
}

impl PairForces {
    pub fn new() -> Self {
        Self::default()
    }

    /// The force on i from j stored at each pair slot of the last [`PairForces::compute`].
    pub fn slots(&self) -> &[[f64; 3]] {
        &self.slots
    }

    /// Σ over pairs of r_ij·F_ij (trace of the configurational virial), summed in particle order.
    pub fn virial(&self) -> f64 {
        self.row_virial.iter().sum()
    }

    /// Computes every pair force once. `vel` holds the velocities the dissipative force sees (the integrator's
    /// prediction), `noise` the step's random numbers and `inv_sqrt_dt` = Δt^(−1/2).
    pub fn compute(
        &mut self,
        table: &PairTable,
        list: &NeighborList,
        p: &Particles,
        vel: &[Vec<f64>; 3],
        noise: PairNoise,
        inv_sqrt_dt: f64,
    ) {
        let n = p.len();
        let (start, nbrs) = list.raw_rows();
        self.slots.resize(nbrs.len(), [0.0; 3]);
        self.row_virial.resize(n, 0.0);
        // Split the slot buffer at chunk boundaries so each task owns its rows' slots outright.
        let mut tasks = Vec::with_capacity(n.div_ceil(CHUNK));
        let mut rest: &mut [[f64; 3]] = &mut self.slots;
        let mut offset = 0usize;
        for (c, virial) in self.row_virial.chunks_mut(CHUNK).enumerate() {
            let rows = c * CHUNK..(c * CHUNK + virial.len());
            let end = start[rows.end] as usize;
            let (mine, tail) = rest.split_at_mut(end - offset);
            tasks.push((rows, mine, virial));
            rest = tail;
            offset = end;
        }
        let [x, y, z] = &p.pos;
        let [vx, vy, vz] = vel;
        let codes = list.shift_codes();
        tasks.into_par_iter().for_each(|(rows, slots, virial)| {
            let base = start[rows.start] as usize;
            for (i, w) in rows.zip(virial.iter_mut()) {
                let (xi, yi, zi) = (x[i], y[i], z[i]);
                let (vxi, vyi, vzi) = (vx[i], vy[i], vz[i]);
                let (si, idi) = (p.species[i], p.id[i]);
                let mut acc = 0.0;
                for k in start[i] as usize..start[i + 1] as usize {
                    let j = nbrs[k] as usize;
                    let slot = &mut slots[k - base];
                    *slot = [0.0; 3];
                    let Some(e) = table.get(si, p.species[j]) else { continue };
                    let shift = list.shift(codes[k]);
                    let dx = xi - x[j] + shift[0];
                    let dy = yi - y[j] + shift[1];
                    let dz = zi - z[j] + shift[2];
                    let r2 = dx * dx + dy * dy + dz * dz;
                    // r = 0 has no direction; two points never coincide in a physical run.
                    if r2 >= e.range2 || r2 == 0.0 {
                        continue;
                    }
                    let r = r2.sqrt();
                    let inv_r = 1.0 / r;
                    let rdv = (dx * (vxi - vx[j]) + dy * (vyi - vy[j]) + dz * (vzi - vz[j])) * inv_r;
                    let theta = noise.theta(idi, p.id[j]) * inv_sqrt_dt;
                    let f = e.dpd.evaluate(r - e.offset, rdv, theta) * inv_r;
                    *slot = [f * dx, f * dy, f * dz];
                    acc += f * r2;
                }
                *w = acc;
            }
        });
    }

    /// Sums each particle's pair forces into `force` (overwriting it): the slots of its own row, minus the slots
    /// where it is the neighbour, in list order.
    pub fn gather(&self, list: &NeighborList, force: &mut [Vec<f64>; 3]) {
        let [fx, fy, fz] = force;
        let slots = &self.slots;
        fx.par_chunks_mut(CHUNK)
            .zip(fy.par_chunks_mut(CHUNK))
            .zip(fz.par_chunks_mut(CHUNK))
            .enumerate()
            .for_each(|(c, ((fx, fy), fz))| {
                for local in 0..fx.len() {
                    let i = c * CHUNK + local;
                    let mut f = [0.0; 3];
                    for k in list.row_range(i) {
                        let s = slots[k];
                        f[0] += s[0];
                        f[1] += s[1];
                        f[2] += s[2];
                    }
                    for &k in list.incoming(i) {
                        let s = slots[k as usize];
                        f[0] -= s[0];
                        f[1] -= s[1];
                        f[2] -= s[2];
                    }
                    fx[local] = f[0];
                    fy[local] = f[1];
                    fz[local] = f[2];
                }
            });
    }
}
