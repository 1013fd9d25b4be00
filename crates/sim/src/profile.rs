//! Slab profiles across the channel: per species, the number density, mean velocity and temperature in bins
//! along y that span the whole x–z cross-section (MODEL.md "Observables", "Bins").
//!
//! This is the run-time measurement the walls need for their validation and for `profile.csv`; the analysis
//! stage re-bins recorded trajectories in general (any width, any offset, stresses too).

use plugflow_core::Particles;
use serde::Serialize;

/// Running sums of one sampling period (serialisable, so that a checkpoint can carry it).
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct SlabProfile {
    width: f64,
    bins: usize,
    ly: f64,
    /// Bin volume width × L_x × L_z.
    bin_volume: f64,
    species: usize,
    samples: u64,
    /// Indexed [species][bin]: particle count, Σv_a, Σv_a².
    count: Vec<Vec<u64>>,
    sum_v: Vec<Vec<[f64; 3]>>,
    sum_v2: Vec<Vec<[f64; 3]>>,
}

/// One bin of one species, averaged over the samples.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ProfileRow {
    pub species: usize,
    /// Centre of the bin, in r_c.
    pub y: f64,
    /// Particles per r_c³.
    pub density: f64,
    /// Mean velocity, in r_c/τ.
    pub v: [f64; 3],
    /// m·⟨(v − v̄)²⟩ averaged over the three components, in units of kT; NaN for an empty bin.
    pub kt: f64,
}

impl SlabProfile {
    /// Bins of `width` from y = 0 to L_y (the last one narrower if `width` does not divide L_y).
    pub fn new(lengths: [f64; 3], width: f64, species: usize) -> Self {
        let [lx, ly, lz] = lengths;
        let bins = (ly / width).ceil() as usize;
        Self {
            width,
            bins,
            ly,
            bin_volume: width * lx * lz,
            species,
            samples: 0,
            count: vec![vec![0; bins]; species],
            sum_v: vec![vec![[0.0; 3]; bins]; species],
            sum_v2: vec![vec![[0.0; 3]; bins]; species],
        }
    }

    pub fn samples(&self) -> u64 {
        self.samples
    }

    pub fn bins(&self) -> usize {
        self.bins
    }

    /// Adds the particles' current state as one sample.
    pub fn sample(&mut self, p: &Particles) {
        for i in 0..p.len() {
            let s = p.species[i] as usize;
            // Positions may stray past a face between list builds (never with walls, which stop them first).
            let y = p.pos[1][i].rem_euclid(self.ly);
            let b = ((y / self.width) as usize).min(self.bins - 1);
            self.count[s][b] += 1;
            for a in 0..3 {
                let v = p.vel[a][i];
                self.sum_v[s][b][a] += v;
                self.sum_v2[s][b][a] += v * v;
            }
        }
        self.samples += 1;
    }

    /// The averages of species `s` (with particle mass `mass`), bin by bin.
    pub fn rows(&self, s: usize, mass: f64) -> Vec<ProfileRow> {
        (0..self.bins)
            .map(|b| {
                let n = self.count[s][b];
                let centre = ((b as f64 + 0.5) * self.width).min(self.ly);
                let volume = if b + 1 == self.bins {
                    self.bin_volume * (self.ly - b as f64 * self.width) / self.width
                } else {
                    self.bin_volume
                };
                let v = self.sum_v[s][b].map(|x| x / n as f64);
                let kt = (0..3)
                    .map(|a| mass * (self.sum_v2[s][b][a] / n as f64 - v[a] * v[a]))
                    .sum::<f64>()
                    / 3.0;
                ProfileRow {
                    species: s,
                    y: centre,
                    density: n as f64 / (self.samples as f64 * volume),
                    v: if n == 0 { [f64::NAN; 3] } else { v },
                    kt: if n == 0 { f64::NAN } else { kt },
                }
            })
            .collect()
    }

    /// Adds the samples of `other` (same bins) to these.
    pub fn merge(&mut self, other: &SlabProfile) {
        assert_eq!(
            (self.bins, self.width, self.species),
            (other.bins, other.width, other.species),
            "merging profiles of different bins"
        );
        self.samples += other.samples;
        for s in 0..self.species {
            for b in 0..self.bins {
                self.count[s][b] += other.count[s][b];
                for a in 0..3 {
                    self.sum_v[s][b][a] += other.sum_v[s][b][a];
                    self.sum_v2[s][b][a] += other.sum_v2[s][b][a];
                }
            }
        }
    }

    /// The number of species profiled.
    pub fn species(&self) -> usize {
        self.species
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_particles_give_their_density_velocity_and_temperature() {
        let mut p = Particles::default();
        // Two particles per bin of width 1 in a 2 × 4 × 1 box: velocities ±1 around 0.5 along x.
        for b in 0..4 {
            p.push(2 * b, 0, [0.5, b as f64 + 0.5, 0.5], [1.5, 0.0, 0.0]);
            p.push(2 * b + 1, 0, [1.5, b as f64 + 0.5, 0.5], [-0.5, 0.0, 0.0]);
        }
        let mut prof = SlabProfile::new([2.0, 4.0, 1.0], 1.0, 1);
        prof.sample(&p);
        prof.sample(&p);
        for row in prof.rows(0, 2.0) {
            assert_eq!(row.density, 1.0);
            assert_eq!(row.v, [0.5, 0.0, 0.0]);
            // ⟨(v − v̄)²⟩ = 1 along x, 0 otherwise; m = 2 → kT = 2/3.
            assert!((row.kt - 2.0 / 3.0).abs() < 1e-15);
        }
    }
}
