//! The colloid–colloid kernel: double-layer repulsion and squeeze lubrication (MODEL.md "Colloid–colloid") over
//! the pairs of finite-size particles (`ExtendedLists::between`).
//!
//! These pairs are few (about eight per colloid at φ = 0.60, against some thirty DPD pairs per fluid particle),
//! so the kernel is a plain loop over fixed chunks, in parallel; its result is a [`SlotForces`] like the DPD
//! kernel's, gathered and turned into per-particle stress by the same code.

use plugflow_core::{PairSlots, Particles};
use rayon::prelude::*;

use crate::friction::PairFriction;
use crate::pair::{DoubleLayer, Lubrication};
use crate::{PairNoise, SlotForces};

/// Colloid pair slots per parallel task.
const CHUNK: usize = 512;

/// What acts between two species of finite size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactEntry {
    /// R_i + R_j: the surface gap is h = r − offset.
    pub offset: f64,
    pub double_layer: Option<DoubleLayer>,
    pub lubrication: Option<Lubrication>,
}

impl ContactEntry {
    /// The surface gap beyond which neither force acts.
    pub fn reach(&self) -> f64 {
        let dl = self.double_layer.map_or(0.0, |d| d.cutoff);
        let lub = self.lubrication.map_or(0.0, |l| l.activation);
        dl.max(lub)
    }

    /// The scalar force on i along r̂ at centre distance `r` with r̂·v_ij = `rhat_dot_v` and the pair's noise
    /// `theta` = θ·Δt^(−1/2).
    #[inline]
    pub fn evaluate(&self, r: f64, rhat_dot_v: f64, theta: f64) -> f64 {
        let h = r - self.offset;
        self.double_layer.map_or(0.0, |d| d.evaluate(h))
            + self
                .lubrication
                .map_or(0.0, |l| l.evaluate(h, rhat_dot_v, theta))
    }
}

/// The colloid–colloid interactions per species pair (symmetric).
#[derive(Clone, Debug, PartialEq)]
pub struct ContactTable {
    species: usize,
    entries: Vec<Option<ContactEntry>>,
}

impl ContactTable {
    pub fn new(species: usize) -> Self {
        Self {
            species,
            entries: vec![None; species * species],
        }
    }

    fn entry_mut(&mut self, a: usize, b: usize, offset: f64, set: impl Fn(&mut ContactEntry)) {
        for t in [a * self.species + b, b * self.species + a] {
            let e = self.entries[t].get_or_insert(ContactEntry {
                offset,
                double_layer: None,
                lubrication: None,
            });
            set(e);
        }
    }

    /// Declares the double-layer force between species a and b, whose radii sum to `offset`.
    pub fn set_double_layer(&mut self, a: usize, b: usize, d: DoubleLayer, offset: f64) {
        self.entry_mut(a, b, offset, |e| e.double_layer = Some(d));
    }

    /// Declares lubrication between species a and b, whose radii sum to `offset`.
    pub fn set_lubrication(&mut self, a: usize, b: usize, l: Lubrication, offset: f64) {
        self.entry_mut(a, b, offset, |e| e.lubrication = Some(l));
    }

    pub fn entry(&self, a: usize, b: usize) -> Option<ContactEntry> {
        self.entries[a * self.species + b]
    }

    /// The centre-to-centre range of what acts between a and b (0 for nothing).
    pub fn range(&self, a: usize, b: usize) -> f64 {
        self.entry(a, b).map_or(0.0, |e| e.offset + e.reach())
    }

    /// The same table without lubrication: what the contact kernel computes under the splitting integrator,
    /// whose friction step applies the lubrication ([`ContactTable::friction`]).
    pub fn conservative(&self) -> Self {
        let mut t = self.clone();
        t.entries
            .iter_mut()
            .flatten()
            .for_each(|e| e.lubrication = None);
        t
    }

    /// The lubrication friction between species `a` and `b` at squared centre distance `r2` (None beyond its
    /// activation gap or where none is declared).
    #[inline]
    pub fn friction(&self, a: usize, b: usize, r2: f64) -> Option<PairFriction> {
        let e = self.entry(a, b)?;
        let lub = e.lubrication?;
        let zeta = lub.friction(r2.sqrt() - e.offset);
        (zeta > 0.0).then_some(PairFriction {
            zeta,
            kt: 0.5 * lub.two_kt,
        })
    }

    /// Whether any species pair has a conservative force (a double layer): what the colloid substeps integrate.
    pub fn has_conservative(&self) -> bool {
        self.entries
            .iter()
            .flatten()
            .any(|e| e.double_layer.is_some())
    }

    /// Whether any species pair has lubrication: what the lubrication sweeps repeat.
    pub fn has_lubrication(&self) -> bool {
        self.entries
            .iter()
            .flatten()
            .any(|e| e.lubrication.is_some())
    }

    pub fn is_empty(&self) -> bool {
        self.entries.iter().all(Option::is_none)
    }
}

/// Computes every colloid–colloid pair force of `list` into `out`, with `vel` the velocities the lubrication
/// sees (the integrator's prediction, as for the DPD friction) and the step's `noise` for its fluctuations.
pub fn compute_contacts(
    table: &ContactTable,
    list: &PairSlots,
    p: &Particles,
    vel: &[Vec<f64>; 3],
    noise: PairNoise,
    inv_sqrt_dt: f64,
    out: &mut SlotForces,
) {
    out.resize(list.pairs());
    let rows = list.slot_rows();
    let (_, nbrs) = list.raw_rows();
    let species = table.species;
    // Per species pair, the squared centre distance from which its force is zero: the list holds pairs up to
    // range + skin, and those in the skin's shell are left at zero without their square root, exponential and
    // noise. The margin (10⁻⁹ of the range) keeps every pair whose gap could round to below the range in the
    // full evaluation, so what is skipped is what that would give as +0.0: beyond both reaches the double layer
    // is +0.0 and the friction ±0.0, whose sum is +0.0.
    let beyond2: Vec<f64> = (0..species * species)
        .map(|t| (table.range(t / species, t % species) * (1.0 + 1e-9)).powi(2))
        .collect();
    let (force, virial) = out.parts_mut();
    let [fx, fy, fz] = force;
    // Chunks of fixed size, each slot's result depending only on its own pair: the same bits on any thread count.
    fx.par_chunks_mut(CHUNK)
        .zip(fy.par_chunks_mut(CHUNK))
        .zip(fz.par_chunks_mut(CHUNK))
        .zip(virial.par_chunks_mut(CHUNK))
        .enumerate()
        .for_each(|(c, (((fx, fy), fz), w))| {
            for local in 0..fx.len() {
                let k = c * CHUNK + local;
                let (i, j) = (rows[k] as usize, nbrs[k] as usize);
                let d = list.separation(p, i, k);
                let r2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                let t = p.species[i] as usize * species + p.species[j] as usize;
                let f = match &table.entries[t] {
                    Some(e) if r2 > 0.0 && r2 < beyond2[t] => {
                        let r = r2.sqrt();
                        let dot = (0..3).map(|a| d[a] * (vel[a][i] - vel[a][j])).sum::<f64>() / r;
                        let theta = noise.theta(p.id[i], p.id[j]) * inv_sqrt_dt;
                        e.evaluate(r, dot, theta) / r
                    }
                    _ => 0.0,
                };
                fx[local] = f * d[0];
                fy[local] = f * d[1];
                fz[local] = f * d[2];
                w[local] = f * r2;
            }
        });
}
