use rayon::prelude::*;

use crate::{CellGrid, GeometryError, Particles, SimBox};

/// Rows are built in chunks of this many particles. The chunk size is fixed (not derived from the thread
/// count) so that the list, and every sum taken over it, is the same whatever the number of threads.
const BUILD_CHUNK: usize = 512;

/// A Verlet half list with a skin: every pair closer than `cutoff + skin` appears exactly once, as `j` in the row
/// of `i`. It is rebuilt only when some particle has moved more than `skin / 2` since the last build, which
/// guarantees that no pair within `cutoff` is missed in between.
///
/// Building the list also sorts the particles by cell, so that particles close in space are close in memory.
/// Besides the rows (`row(i)` → neighbour indices, stored at pair slots `row_range(i)`), the list keeps the
/// transposed index: `incoming(j)` lists the pair slots whose neighbour is `j`. A force pass can then store one
/// force per pair slot, and a gather pass can sum each particle's forces in a fixed order.
///
/// Positions are wrapped into the box only when the list is built. In between, particles move continuously (by at
/// most skin/2 past a face), so the periodic image under which a pair was found stays the right one: each slot
/// stores it as a shift code, and a kernel computes the separation as `x_i − x_j + shift(k)` with no
/// minimum-image arithmetic per pair.
#[derive(Clone, Debug)]
pub struct NeighborList {
    cutoff: f64,
    skin: f64,
    grid: CellGrid,
    start: Vec<u32>,
    neighbors: Vec<u32>,
    shift_code: Vec<u8>,
    slot_row: Vec<u32>,
    shifts: [[f64; 3]; 27],
    incoming_start: Vec<u32>,
    incoming: Vec<u32>,
    reference: [Vec<f64>; 3],
    builds: u64,
    /// Per species, whether its particles are frozen; pairs of two frozen particles are left out of the list.
    frozen_species: Vec<bool>,
}

impl NeighborList {
    pub fn new(simbox: &SimBox, cutoff: f64, skin: f64) -> Result<Self, GeometryError> {
        if !(cutoff.is_finite() && cutoff > 0.0) {
            return Err(GeometryError::BadCutoff(cutoff));
        }
        if !(skin.is_finite() && skin >= 0.0) {
            return Err(GeometryError::BadSkin(skin));
        }
        Ok(Self {
            cutoff,
            skin,
            grid: CellGrid::new(simbox, cutoff + skin)?,
            start: vec![0],
            neighbors: Vec::new(),
            shift_code: Vec::new(),
            slot_row: Vec::new(),
            shifts: shift_table(simbox),
            incoming_start: vec![0],
            incoming: Vec::new(),
            reference: Default::default(),
            builds: 0,
            frozen_species: Vec::new(),
        })
    }

    /// Leaves pairs of two particles of frozen species (`frozen[s]` for species `s`) out of the list: wall
    /// points never move, so the forces between them would be computed only to be thrown away.
    pub fn exclude_frozen_pairs(&mut self, frozen: Vec<bool>) {
        self.frozen_species = frozen;
        self.builds = 0;
    }

    pub fn cutoff(&self) -> f64 {
        self.cutoff
    }

    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// How many times the list has been built.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Number of pair slots (pairs within `cutoff + skin` at the last build).
    pub fn pairs(&self) -> usize {
        self.neighbors.len()
    }

    #[inline]
    pub fn row_range(&self, i: usize) -> std::ops::Range<usize> {
        self.start[i] as usize..self.start[i + 1] as usize
    }

    #[inline]
    pub fn row(&self, i: usize) -> &[u32] {
        &self.neighbors[self.row_range(i)]
    }

    /// Pair slots `k` whose neighbour (`j` side) is particle `j`, in increasing `k`.
    #[inline]
    pub fn incoming(&self, j: usize) -> &[u32] {
        &self.incoming[self.incoming_start[j] as usize..self.incoming_start[j + 1] as usize]
    }

    /// Row offsets (length n + 1) and neighbour indices, for kernels that walk the list in chunks.
    pub fn raw_rows(&self) -> (&[u32], &[u32]) {
        (&self.start, &self.neighbors)
    }

    /// For each pair slot, its row (the `i` of the pair), so kernels can walk the slots as one flat loop.
    pub fn slot_rows(&self) -> &[u32] {
        &self.slot_row
    }

    /// The periodic image code of each pair slot; see [`NeighborList::shift`].
    pub fn shift_codes(&self) -> &[u8] {
        &self.shift_code
    }

    /// The shift of every image code, indexed by code.
    pub fn shift_table(&self) -> &[[f64; 3]; 27] {
        &self.shifts
    }

    /// The vector to add to x_i − x_j for a pair slot with image code `code`.
    #[inline(always)]
    pub fn shift(&self, code: u8) -> [f64; 3] {
        self.shifts[code as usize]
    }

    /// The separation r_i − r_j of the pair at `slot` (whose row is `i`), under the pair's periodic image.
    #[inline]
    pub fn separation(&self, p: &Particles, i: usize, slot: usize) -> [f64; 3] {
        let j = self.neighbors[slot] as usize;
        let s = self.shift(self.shift_code[slot]);
        [0, 1, 2].map(|a| p.pos[a][i] - p.pos[a][j] + s[a])
    }

    /// The positions at the last build (wrapped, in the particles' current order): with them a checkpoint can
    /// rebuild exactly this list (see `Engine::restore`).
    pub fn reference_positions(&self) -> &[Vec<f64>; 3] {
        &self.reference
    }

    /// True when some particle has moved more than half the skin since the last build (or there was none).
    pub fn needs_rebuild(&self, p: &Particles) -> bool {
        if self.builds == 0 || self.reference[0].len() != p.len() {
            return true;
        }
        let limit = 0.25 * self.skin * self.skin;
        // A maximum is exact whatever the reduction order, so this parallel test is deterministic.
        (0..p.len()).into_par_iter().with_min_len(4096).any(|i| {
            let mut d2 = 0.0;
            for a in 0..3 {
                let d = p.pos[a][i] - self.reference[a][i];
                d2 += d * d;
            }
            d2 > limit
        })
    }

    /// Wraps the positions into the box, sorts `p` by cell and builds the rows, their image codes and the
    /// transposed index from the sorted positions.
    pub fn build(&mut self, simbox: &SimBox, p: &mut Particles) {
        for a in 0..3 {
            for x in p.pos[a].iter_mut() {
                *x = simbox.wrap_far(*x, a);
            }
        }
        let order = self.grid.bin(p);
        p.permute(&order);
        let reach2 = (self.cutoff + self.skin).powi(2);
        let n = p.len();
        let grid = &self.grid;
        let shifts = &self.shifts;
        let mut cell_of = vec![0u32; n];
        for c in 0..grid.len() {
            for i in grid.members(c) {
                cell_of[i] = c as u32;
            }
        }
        let frozen: Vec<bool> = if self.frozen_species.iter().any(|&f| f) {
            p.species
                .iter()
                .map(|&s| self.frozen_species[s as usize])
                .collect()
        } else {
            vec![false; n]
        };
        let frozen = &frozen;
        let [x, y, z] = &p.pos;
        #[allow(clippy::type_complexity)]
        let rows: Vec<(Vec<u32>, Vec<u32>, Vec<u8>, Vec<u32>)> = (0..n)
            .collect::<Vec<_>>()
            .par_chunks(BUILD_CHUNK)
            .map(|chunk| {
                let mut counts = Vec::with_capacity(chunk.len());
                let mut nbrs = Vec::with_capacity(chunk.len() * 16);
                let mut codes = Vec::with_capacity(chunk.len() * 16);
                let mut rows_of = Vec::with_capacity(chunk.len() * 16);
                for &i in chunk {
                    let before = nbrs.len();
                    let c = cell_of[i] as usize;
                    let (xi, yi, zi) = (x[i], y[i], z[i]);
                    let frozen_i = frozen[i];
                    // Branch-free compaction: every candidate is written, and the cursor advances only for those
                    // within reach. About a quarter are, so a branch here would be mispredicted constantly.
                    let runs = grid.runs(c);
                    let candidates = runs
                        .iter()
                        .map(|r| grid.run_members(r).len())
                        .sum::<usize>();
                    nbrs.resize(before + candidates, 0);
                    codes.resize(before + candidates, 0);
                    let (out, out_codes) = (&mut nbrs[before..], &mut codes[before..]);
                    let mut found = 0;
                    for (k, run) in runs.iter().enumerate() {
                        let mut range = grid.run_members(run);
                        if k == 0 {
                            // The cell's own run: only the particles after i, so each pair is seen once.
                            range.start = i + 1;
                        }
                        let code = run.code;
                        let s = shifts[code as usize];
                        let (xs, ys, zs) = (xi + s[0], yi + s[1], zi + s[2]);
                        let first = range.start;
                        let (xr, yr, zr) = (&x[range.clone()], &y[range.clone()], &z[range]);
                        for (t, ((xj, yj), zj)) in xr.iter().zip(yr).zip(zr).enumerate() {
                            let (dx, dy, dz) = (xs - xj, ys - yj, zs - zj);
                            // SAFETY: `found` counts accepted candidates among those visited, so it stays below
                            // `candidates`, the length of both output slices.
                            unsafe {
                                *out.get_unchecked_mut(found) = (first + t) as u32;
                                *out_codes.get_unchecked_mut(found) = code;
                            }
                            let near = dx * dx + dy * dy + dz * dz < reach2;
                            // A loop-invariant test: the compiler keeps a mask-free loop for mobile rows.
                            found += if frozen_i {
                                near & !frozen[first + t]
                            } else {
                                near
                            } as usize;
                        }
                    }
                    nbrs.truncate(before + found);
                    codes.truncate(before + found);
                    counts.push((nbrs.len() - before) as u32);
                    rows_of.resize(nbrs.len(), i as u32);
                }
                (counts, nbrs, codes, rows_of)
            })
            .collect();
        // Concatenate the chunks' rows: offsets first, then every chunk copies into its own part in parallel.
        let totals: Vec<usize> = rows.iter().map(|r| r.1.len()).collect();
        let slots: usize = totals.iter().sum();
        self.start.resize(n + 1, 0);
        self.neighbors.resize(slots, 0);
        self.shift_code.resize(slots, 0);
        self.slot_row.resize(slots, 0);
        let mut base = 0u32;
        self.start[0] = 0;
        let mut i = 0;
        for (counts, ..) in &rows {
            for &c in counts {
                base += c;
                i += 1;
                self.start[i] = base;
            }
        }
        let mut parts = Vec::with_capacity(rows.len());
        let (mut nb, mut co, mut ro) = (
            &mut self.neighbors[..],
            &mut self.shift_code[..],
            &mut self.slot_row[..],
        );
        for &t in &totals {
            let (a, rest_nb) = nb.split_at_mut(t);
            let (b, rest_co) = co.split_at_mut(t);
            let (c, rest_ro) = ro.split_at_mut(t);
            parts.push((a, b, c));
            (nb, co, ro) = (rest_nb, rest_co, rest_ro);
        }
        parts.into_par_iter().zip(rows.par_iter()).for_each(
            |((a, b, c), (_, nbrs, codes, rows_of))| {
                a.copy_from_slice(nbrs);
                b.copy_from_slice(codes);
                c.copy_from_slice(rows_of);
            },
        );
        self.transpose(n);
        for a in 0..3 {
            self.reference[a].clone_from(&p.pos[a]);
        }
        self.builds += 1;
    }

    fn transpose(&mut self, n: usize) {
        let mut start = vec![0u32; n + 1];
        for &j in &self.neighbors {
            start[j as usize + 1] += 1;
        }
        for j in 0..n {
            start[j + 1] += start[j];
        }
        let mut next = start.clone();
        self.incoming.resize(self.neighbors.len(), 0);
        for (k, &j) in self.neighbors.iter().enumerate() {
            let slot = &mut next[j as usize];
            self.incoming[*slot as usize] = k as u32;
            *slot += 1;
        }
        self.incoming_start = start;
    }
}

/// Image code `(sx + 1)·9 + (sy + 1)·3 + (sz + 1)` ↦ the shift (sx·L_x, sy·L_y, sz·L_z), s ∈ {−1, 0, 1}.
fn shift_table(simbox: &SimBox) -> [[f64; 3]; 27] {
    let l = simbox.lengths();
    std::array::from_fn(|code| {
        let s = [code / 9, (code / 3) % 3, code % 3];
        [0, 1, 2].map(|a| (s[a] as f64 - 1.0) * l[a])
    })
}
