use rayon::prelude::*;

use crate::counting::counting_sort;
use crate::{CellGrid, ExtendedLists, GeometryError, Particles, SimBox};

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
///
/// Finite-size particles (colloids) reach further than points, so they are left out of this list and paired by
/// the [`ExtendedLists`] it carries (see [`NeighborList::with_extended`]), which are rebuilt with it.
#[derive(Clone, Debug)]
pub struct NeighborList {
    cutoff: f64,
    skin: f64,
    grid: CellGrid,
    slots: PairSlots,
    reference: [Vec<f64>; 3],
    builds: u64,
    /// Per species: `FROZEN` (pairs of two frozen particles are left out) and `EXTENDED` (finite size: paired by
    /// `extended`, not here).
    roles: Vec<u8>,
    extended: Option<ExtendedLists>,
    pruned: Option<Pruned>,
}

/// The inner list of a pruned [`NeighborList`]: the outer list's pairs closer than cutoff + b_i + b_j when it was
/// pruned, in the outer list's order (see [`NeighborList::with_pruning`]).
#[derive(Clone, Debug)]
struct Pruned {
    skin: f64,
    slots: PairSlots,
    prunes: u64,
    /// b_i = skin/2 + horizon·|v_i| (`skin` the prune skin; `horizon` a time).
    horizon: f64,
    /// The positions and allowances b_i at the last prune, one record per particle: a pair is kept if closer
    /// than cutoff + b_i + b_j, and the list holds until some particle has moved further than its own b_i.
    positions: Vec<[f64; 4]>,
    /// Scratch: the rows of each chunk.
    scratch: Vec<RowChunk>,
}

const FROZEN: u8 = 1;
const EXTENDED: u8 = 2;

/// Pairs stored once each, in rows: the pair slots `row_range(i)` hold the neighbours `j` of particle `i`, each
/// with the periodic image code under which the pair was found, plus the transposed index (`incoming(j)`: the
/// slots whose neighbour is `j`). Force kernels store one result per slot and gather each particle's sum in a
/// fixed order from it.
#[derive(Clone, Debug)]
pub struct PairSlots {
    start: Vec<u32>,
    neighbors: Vec<u32>,
    shift_code: Vec<u8>,
    slot_row: Vec<u32>,
    shifts: [[f64; 3]; 27],
    incoming_start: Vec<u32>,
    incoming: Vec<u32>,
}

impl std::ops::Deref for NeighborList {
    type Target = PairSlots;

    /// The pairs the force passes walk: the inner list where the list is pruned, else the whole list.
    fn deref(&self) -> &PairSlots {
        self.pruned.as_ref().map_or(&self.slots, |p| &p.slots)
    }
}

impl NeighborList {
    /// Whether a list of this cutoff and skin fits `simbox`, without building it.
    pub fn check(simbox: &SimBox, cutoff: f64, skin: f64) -> Result<(), GeometryError> {
        if !(cutoff.is_finite() && cutoff > 0.0) {
            return Err(GeometryError::BadCutoff(cutoff));
        }
        if !(skin.is_finite() && skin >= 0.0) {
            return Err(GeometryError::BadSkin(skin));
        }
        CellGrid::dims_for(simbox, cutoff + skin).map(|_| ())
    }

    pub fn new(simbox: &SimBox, cutoff: f64, skin: f64) -> Result<Self, GeometryError> {
        Self::check(simbox, cutoff, skin)?;
        Ok(Self {
            cutoff,
            skin,
            grid: CellGrid::new(simbox, cutoff + skin)?,
            slots: PairSlots::empty(simbox),
            reference: Default::default(),
            builds: 0,
            roles: Vec::new(),
            extended: None,
            pruned: None,
        })
    }

    /// Prunes the list: the force passes then walk an inner list taken from this one (at every build, and
    /// again whenever a particle has used up its allowance). Each particle i gets the allowance
    /// b_i = prune_skin/2 + horizon·|v_i| at a prune, the inner list keeps the pairs closer than
    /// cutoff + b_i + b_j, and it holds until some particle has moved further than its own b_i: a pair within the
    /// cutoff then was within cutoff + b_i + b_j at the prune. Allowances that grow with the speed let the slow
    /// majority keep a thin skin while the fastest particles, which set the pace of a uniform skin, get room for
    /// theirs (`horizon` is a time: about the interval between prunes).
    ///
    /// The forces keep every bit. A pair left out is beyond the cutoff until the next prune, where its force
    /// would be zero, and the inner list keeps the outer one's order, so every sum over it adds the same nonzero
    /// terms in the same order and skips only zeros (x + ±0.0 is x for every x but −0.0, and no sum that starts
    /// at +0.0 is ever −0.0 in round-to-nearest). So the inner list may be taken at any time, with any
    /// allowances (a restart takes it afresh). What it saves: the outer list must hold the motion of several
    /// steps at the pace of the fastest particle (pairs within cutoff + skin, 2.2 times those within the cutoff
    /// at a skin of 0.3), while a prune, a filter of the outer list without the cell search and sort, is cheap
    /// enough to repeat every few steps.
    pub fn with_pruning(mut self, prune_skin: f64, horizon: f64) -> Result<Self, GeometryError> {
        if !(prune_skin.is_finite() && prune_skin > 0.0 && prune_skin < self.skin) {
            return Err(GeometryError::BadPruneSkin {
                prune_skin,
                skin: self.skin,
            });
        }
        if !(horizon.is_finite() && horizon >= 0.0) {
            return Err(GeometryError::BadPruneHorizon(horizon));
        }
        self.pruned = Some(Pruned {
            skin: prune_skin,
            slots: self.slots.clone(),
            prunes: 0,
            horizon,
            positions: Vec::new(),
            scratch: Vec::new(),
        });
        self.builds = 0;
        Ok(self)
    }

    /// Leaves pairs of two particles of frozen species (`frozen[s]` for species `s`) out of the list: wall
    /// points never move, so the forces between them would be computed only to be thrown away.
    pub fn exclude_frozen_pairs(&mut self, frozen: Vec<bool>) {
        self.set_role(FROZEN, &frozen);
    }

    /// Pairs the finite-size species of `extended` through it (built with this list, from the same sorted
    /// particles) and leaves every pair with one of them out of this list.
    pub fn with_extended(mut self, extended: ExtendedLists) -> Self {
        let finite: Vec<bool> = extended.radii().iter().map(|&r| r > 0.0).collect();
        self.set_role(EXTENDED, &finite);
        self.extended = Some(extended);
        self
    }

    fn set_role(&mut self, role: u8, of_species: &[bool]) {
        if self.roles.len() < of_species.len() {
            self.roles.resize(of_species.len(), 0);
        }
        for (r, &on) in self.roles.iter_mut().zip(of_species) {
            *r = if on { *r | role } else { *r & !role };
        }
        self.builds = 0;
    }

    /// The species pairs (a, b) of `species` species that this list can hold: neither of finite size, not both
    /// frozen.
    pub fn point_pairs(&self, species: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let role = move |s: usize| self.roles.get(s).copied().unwrap_or(0);
        (0..species * species)
            .map(move |t| (t / species, t % species))
            .filter(move |&(a, b)| {
                (role(a) | role(b)) & EXTENDED == 0 && role(a) & role(b) & FROZEN == 0
            })
    }

    /// The lists of the finite-size particles, if the scene has any.
    pub fn extended(&self) -> Option<&ExtendedLists> {
        self.extended.as_ref()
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

    /// The positions at the last build (wrapped, in the particles' current order): with them a checkpoint can
    /// rebuild exactly this list (see `Engine::restore`).
    pub fn reference_positions(&self) -> &[Vec<f64>; 3] {
        &self.reference
    }

    /// How many times the inner list has been taken from the outer one (builds included); 0 where the list is
    /// not pruned.
    pub fn prunes(&self) -> u64 {
        self.pruned.as_ref().map_or(0, |p| p.prunes)
    }

    /// The whole list, pruned or not (the force passes see the inner one through `Deref`). Where the list is
    /// pruned, its rows and image codes only: it carries no slot rows and no transposed index (`incoming` and
    /// `slot_rows` are empty), as nothing but the prune walks it.
    pub fn outer(&self) -> &PairSlots {
        &self.slots
    }

    /// True when some particle has moved more than half the skin since the last build (or there was none).
    pub fn needs_rebuild(&self, p: &Particles) -> bool {
        let limit2 = 0.25 * self.skin * self.skin;
        let [rx, ry, rz] = &self.reference;
        self.builds == 0 || moved_past(p, rx.len(), |i| ([rx[i], ry[i], rz[i]], limit2))
    }

    /// True when the list is pruned and some particle has moved further than its allowance since the last prune.
    pub fn needs_prune(&self, p: &Particles) -> bool {
        self.pruned.as_ref().is_some_and(|q| {
            moved_past(p, q.positions.len(), |i| {
                let [x, y, z, b] = q.positions[i];
                ([x, y, z], b * b)
            })
        })
    }

    /// Takes the inner list afresh from the outer one at the current positions (nothing where the list is not
    /// pruned). Each chunk of rows filters its own part in parallel; the result does not depend on the split.
    pub fn prune(&mut self, p: &Particles) {
        let Some(pruned) = &mut self.pruned else {
            return;
        };
        let outer = &self.slots;
        let n = p.len();
        // The positions one record per particle, so that a neighbour costs one cache line, not three.
        let at = &mut pruned.positions;
        at.resize(n, [0.0; 4]);
        let (floor, horizon) = (0.5 * pruned.skin, pruned.horizon);
        at.par_chunks_mut(BUILD_CHUNK)
            .enumerate()
            .for_each(|(c, out)| {
                for (local, r) in out.iter_mut().enumerate() {
                    let i = c * BUILD_CHUNK + local;
                    let v = [p.vel[0][i], p.vel[1][i], p.vel[2][i]];
                    let b = floor + horizon * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                    *r = [p.pos[0][i], p.pos[1][i], p.pos[2][i], b];
                }
            });
        let at = &pruned.positions[..];
        let cutoff = self.cutoff;
        pruned
            .slots
            .prune_from(outer, at, cutoff, &mut pruned.scratch);
        pruned.prunes += 1;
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
        let shifts = &self.slots.shifts;
        let mut cell_of = vec![0u32; n];
        for c in 0..grid.len() {
            for i in grid.members(c) {
                cell_of[i] = c as u32;
            }
        }
        let roles: Vec<u8> = if self.roles.iter().any(|&r| r != 0) {
            p.species
                .iter()
                .map(|&s| self.roles.get(s as usize).copied().unwrap_or(0))
                .collect()
        } else {
            vec![0; n]
        };
        let roles = &roles;
        let any_extended = roles.iter().any(|&r| r & EXTENDED != 0);
        let [x, y, z] = &p.pos;
        // A pruned list's force passes walk the inner list: the outer one needs no slot rows and no transposed
        // index of its own.
        let indexed = self.pruned.is_none();
        let rows: Vec<RowChunk> = (0..n)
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
                    // Candidates with any of these roles are left out: finite-size ones always, frozen ones from a
                    // frozen row. A finite-size row takes none at all.
                    let excluded = EXTENDED | if roles[i] & FROZEN != 0 { FROZEN } else { 0 };
                    if roles[i] & EXTENDED != 0 {
                        counts.push(0);
                        continue;
                    }
                    let masked = any_extended || roles[i] & FROZEN != 0;
                    let runs = grid.runs(c);
                    let candidates = runs
                        .iter()
                        .map(|r| grid.run_members(r).len())
                        .sum::<usize>();
                    // Room for every candidate, plus the 3 slots a block of four may write past the last kept.
                    nbrs.resize(before + candidates + 3, 0);
                    codes.resize(before + candidates + 3, 0);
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
                        let reach = Reach {
                            reach2,
                            first: first as u32,
                            code,
                        };
                        let coords = [xr, yr, zr];
                        let outputs = (&mut *out, &mut *out_codes);
                        // Two calls, so that the mask's test drops out of the copy that mobile rows of a scene
                        // without colloids take (all rows of a fluid, most of a walled channel).
                        found = if masked {
                            let mask = (&roles[first..first + xr.len()], excluded);
                            compact_within_reach(
                                [xs, ys, zs],
                                coords,
                                Some(mask),
                                reach,
                                outputs,
                                found,
                            )
                        } else {
                            compact_within_reach([xs, ys, zs], coords, None, reach, outputs, found)
                        };
                    }
                    nbrs.truncate(before + found);
                    codes.truncate(before + found);
                    counts.push((nbrs.len() - before) as u32);
                    if indexed {
                        rows_of.resize(nbrs.len(), i as u32);
                    }
                }
                RowChunk {
                    counts,
                    neighbors: nbrs,
                    codes,
                    rows: rows_of,
                }
            })
            .collect();
        self.slots.assemble(n, &rows, indexed);
        if let Some(ext) = &mut self.extended {
            ext.build(p, &self.grid, &self.slots.shifts);
        }
        for a in 0..3 {
            self.reference[a].clone_from(&p.pos[a]);
        }
        self.builds += 1;
        self.prune(p);
    }
}

/// One row of a list as [`PairSlots::set_rows`] takes it: the particle, its neighbours and their image codes.
pub(crate) type Row = (u32, Vec<u32>, Vec<u8>);

/// What a run's candidates are tested against and written with: the squared reach, the sorted index of the run's
/// first particle, the run's image code.
#[derive(Clone, Copy)]
pub(crate) struct Reach {
    pub(crate) reach2: f64,
    pub(crate) first: u32,
    pub(crate) code: u8,
}

/// Appends to `out.0` (from `found` on) the index `first + t` of every candidate t of a run whose squared distance
/// from `at` (the row's particle under the run's image) is below `reach2` and, with a `mask` (the run's roles and
/// the excluded role bits), whose role has none of the excluded bits; with the run's image code in `out.1`, in
/// increasing t. Returns the new `found`. Every candidate is written and the cursor advances only for those kept
/// (about a quarter, so a branch would be mispredicted constantly). Both outputs must hold `found` + the run's
/// length + 3 entries: a block of four writes four.
#[inline(always)]
pub(crate) fn compact_within_reach(
    at: [f64; 3],
    run: [&[f64]; 3],
    mask: Option<(&[u8], u8)>,
    reach: Reach,
    out: (&mut [u32], &mut [u8]),
    mut found: usize,
) -> usize {
    let [xr, yr, zr] = run;
    let Reach {
        reach2,
        first,
        code,
    } = reach;
    let (out, codes) = out;
    let len = xr.len();
    assert!(
        yr.len() == len
            && zr.len() == len
            && out.len() >= found + len + 3
            && codes.len() == out.len()
    );
    assert!(mask.is_none_or(|(roles, _)| roles.len() == len));
    #[cfg_attr(
        not(all(target_arch = "x86_64", target_feature = "avx2")),
        allow(unused_mut)
    )]
    let mut t = 0;
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        // SAFETY: the build enables AVX2 (this block is compiled only then); the loads read t..t + 4 <= len of
        // each coordinate slice and of the roles, the stores write found..found + 4 < found + len + 3 <= out.len()
        // (asserted).
        unsafe {
            use std::arch::x86_64::*;
            let (ax, ay, az) = (
                _mm256_set1_pd(at[0]),
                _mm256_set1_pd(at[1]),
                _mm256_set1_pd(at[2]),
            );
            let r2 = _mm256_set1_pd(reach2);
            let code4 = u32::from_ne_bytes([code; 4]);
            let (roles, excluded) = match mask {
                Some((roles, excluded)) => (roles.as_ptr(), excluded),
                None => (std::ptr::null(), 0),
            };
            let excluded4 = _mm_set1_epi8(excluded as i8);
            while t + 4 <= len {
                let dx = _mm256_sub_pd(ax, _mm256_loadu_pd(xr.as_ptr().add(t)));
                let dy = _mm256_sub_pd(ay, _mm256_loadu_pd(yr.as_ptr().add(t)));
                let dz = _mm256_sub_pd(az, _mm256_loadu_pd(zr.as_ptr().add(t)));
                // (dx·dx + dy·dy) + dz·dz, the scalar expression's order, without fusing: the same bits.
                let d2 = _mm256_add_pd(
                    _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)),
                    _mm256_mul_pd(dz, dz),
                );
                let mut keep = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(d2, r2)) as usize;
                if !roles.is_null() {
                    // The four roles as bytes: a lane is allowed when it has none of the excluded bits.
                    let four = std::ptr::read_unaligned(roles.add(t) as *const i32);
                    let hit = _mm_and_si128(_mm_cvtsi32_si128(four), excluded4);
                    let allowed =
                        _mm_movemask_epi8(_mm_cmpeq_epi8(hit, _mm_setzero_si128())) as usize;
                    keep &= allowed & 0xf;
                }
                let (offsets, kept) = COMPACT[keep];
                let base = _mm_set1_epi32((first + t as u32) as i32);
                let idx = _mm_add_epi32(
                    base,
                    _mm_cvtepu8_epi32(_mm_cvtsi32_si128(i32::from_ne_bytes(offsets))),
                );
                _mm_storeu_si128(out.as_mut_ptr().add(found) as *mut __m128i, idx);
                std::ptr::write_unaligned(codes.as_mut_ptr().add(found) as *mut u32, code4);
                found += kept as usize;
                t += 4;
            }
        }
    }
    for t in t..len {
        let (dx, dy, dz) = (at[0] - xr[t], at[1] - yr[t], at[2] - zr[t]);
        out[found] = first + t as u32;
        codes[found] = code;
        let allowed = mask.is_none_or(|(roles, excluded)| roles[t] & excluded == 0);
        found += (dx * dx + dy * dy + dz * dz < reach2 && allowed) as usize;
    }
    found
}

/// For each pattern of four candidates kept (bit q: candidate q), the positions of the kept ones in increasing
/// order (padded with 0) and how many there are.
const COMPACT: [([u8; 4], u8); 16] = {
    let mut table = [([0u8; 4], 0u8); 16];
    let mut mask = 0;
    while mask < 16 {
        let mut q = 0;
        while q < 4 {
            if mask & (1 << q) != 0 {
                table[mask].0[table[mask].1 as usize] = q as u8;
                table[mask].1 += 1;
            }
            q += 1;
        }
        mask += 1;
    }
    table
};

/// Consecutive rows of a list as a build or a prune finds them: each row's number of slots, then the rows'
/// neighbours and image codes one after the other.
#[derive(Clone, Debug, Default)]
struct RowChunk {
    counts: Vec<u32>,
    neighbors: Vec<u32>,
    codes: Vec<u8>,
    /// Each slot's row.
    rows: Vec<u32>,
}

/// Whether some particle i has moved further than √limit2 from its reference position r, where `from(i)` gives
/// (r, limit2); true where there are not `references` for every particle.
fn moved_past(
    p: &Particles,
    references: usize,
    from: impl Fn(usize) -> ([f64; 3], f64) + Sync,
) -> bool {
    let n = p.len();
    if references != n {
        return true;
    }
    const CHUNK: usize = 4096;
    // Whether any particle is past its limit does not depend on the order of the test, so this parallel one is
    // deterministic. Each chunk is tested whole (no early exit inside it).
    (0..n.div_ceil(CHUNK)).into_par_iter().any(|c| {
        let r = c * CHUNK..((c + 1) * CHUNK).min(n);
        let [x, y, z] = [0, 1, 2].map(|a| &p.pos[a][r.clone()]);
        let mut past = false;
        for k in 0..x.len() {
            let ([rx, ry, rz], limit2) = from(r.start + k);
            let (dx, dy, dz) = (x[k] - rx, y[k] - ry, z[k] - rz);
            past |= dx * dx + dy * dy + dz * dz > limit2;
        }
        past
    })
}

impl PairSlots {
    /// Replaces the pairs by the rows of `chunks`, which together hold the rows of all `n` particles in order:
    /// the offsets first, then every chunk copies into its own part in parallel. `indexed`: with each slot's
    /// row and the transposed index, which the force passes need; without, rows and image codes only (the outer
    /// list of a pruned list, which only the prune reads), and the chunks' `rows` are not read.
    fn assemble(&mut self, n: usize, chunks: &[RowChunk], indexed: bool) {
        let totals: Vec<usize> = chunks.iter().map(|c| c.neighbors.len()).collect();
        let slots: usize = totals.iter().sum();
        self.start.resize(n + 1, 0);
        self.neighbors.resize(slots, 0);
        self.shift_code.resize(slots, 0);
        self.slot_row.resize(if indexed { slots } else { 0 }, 0);
        let mut base = 0u32;
        self.start[0] = 0;
        let mut i = 0;
        for chunk in chunks {
            for &c in &chunk.counts {
                base += c;
                i += 1;
                self.start[i] = base;
            }
        }
        assert_eq!(i, n, "the chunks hold every row");
        let mut parts = Vec::with_capacity(chunks.len());
        let (mut nb, mut co, mut ro) = (
            &mut self.neighbors[..],
            &mut self.shift_code[..],
            &mut self.slot_row[..],
        );
        for &t in &totals {
            let (a, rest_nb) = nb.split_at_mut(t);
            let (b, rest_co) = co.split_at_mut(t);
            let (c, rest_ro) = ro.split_at_mut(if indexed { t } else { 0 });
            parts.push((a, b, c));
            (nb, co, ro) = (rest_nb, rest_co, rest_ro);
        }
        parts
            .into_par_iter()
            .zip(chunks.par_iter())
            .for_each(|((a, b, c), chunk)| {
                a.copy_from_slice(&chunk.neighbors);
                b.copy_from_slice(&chunk.codes);
                if indexed {
                    c.copy_from_slice(&chunk.rows);
                }
            });
        if indexed {
            self.transpose(n);
        } else {
            self.incoming_start.clear();
            self.incoming.clear();
        }
    }

    /// Replaces the pairs by those of `outer` that are closer than cutoff + b_i + b_j, in `outer`'s order,
    /// where `at[i]` holds particle i's position and allowance b_i. Each chunk of rows filters its own part
    /// (into `scratch`) in parallel; the result does not depend on the split.
    fn prune_from(
        &mut self,
        outer: &PairSlots,
        at: &[[f64; 4]],
        cutoff: f64,
        scratch: &mut Vec<RowChunk>,
    ) {
        let n = at.len();
        assert_eq!(outer.start.len(), n + 1, "one row per particle");
        scratch.resize_with(n.div_ceil(BUILD_CHUNK), RowChunk::default);
        scratch.par_iter_mut().enumerate().for_each(|(c, chunk)| {
            let rows = c * BUILD_CHUNK..((c + 1) * BUILD_CHUNK).min(n);
            let slots = outer.start[rows.start] as usize..outer.start[rows.end] as usize;
            let (nbrs, codes) = (
                &outer.neighbors[slots.clone()],
                &outer.shift_code[slots.clone()],
            );
            // Reused from the last prune, so that no prune allocates (or faults in) fresh pages.
            chunk.counts.clear();
            chunk.neighbors.resize(slots.len(), 0);
            chunk.codes.resize(slots.len(), 0);
            chunk.rows.resize(slots.len(), 0);
            // Branch-free: every slot is written at `found` and kept by advancing past it (about half the
            // tests go each way, so a branch would mispredict half the time).
            let (out_nbrs, out_codes, out_rows) = (
                &mut chunk.neighbors[..],
                &mut chunk.codes[..],
                &mut chunk.rows[..],
            );
            let shifts = &outer.shifts;
            // The outer list's neighbours are indices of these particles (its build's), below n.
            assert!(nbrs.iter().fold(0, |m, &j| m.max(j)) < n as u32 || nbrs.is_empty());
            let mut found = 0;
            for i in rows {
                let before = found;
                let [xi, yi, zi, bi] = at[i];
                let row = outer.start[i] as usize - slots.start
                    ..outer.start[i + 1] as usize - slots.start;
                for k in row {
                    // SAFETY: k < slots.len() = nbrs.len() = codes.len() = out_*.len(), and found ≤ k; every
                    // neighbour is below n (asserted above) and every code below 27 (the build's).
                    unsafe {
                        let (j, code) = (*nbrs.get_unchecked(k) as usize, *codes.get_unchecked(k));
                        let s = shifts.get_unchecked(code as usize);
                        let b = at.get_unchecked(j);
                        let dx = xi - b[0] + s[0];
                        let dy = yi - b[1] + s[1];
                        let dz = zi - b[2] + s[2];
                        *out_nbrs.get_unchecked_mut(found) = j as u32;
                        *out_codes.get_unchecked_mut(found) = code;
                        *out_rows.get_unchecked_mut(found) = i as u32;
                        let reach = cutoff + bi + b[3];
                        found += (dx * dx + dy * dy + dz * dz < reach * reach) as usize;
                    }
                }
                chunk.counts.push((found - before) as u32);
            }
            chunk.neighbors.truncate(found);
            chunk.codes.truncate(found);
            chunk.rows.truncate(found);
        });
        self.shifts = outer.shifts;
        self.assemble(n, scratch, true);
    }

    /// No pairs yet, with the image shifts of `simbox`.
    pub fn empty(simbox: &SimBox) -> Self {
        Self {
            start: vec![0],
            neighbors: Vec::new(),
            shift_code: Vec::new(),
            slot_row: Vec::new(),
            shifts: shift_table(simbox),
            incoming_start: vec![0],
            incoming: Vec::new(),
        }
    }

    /// Replaces the pairs by `rows` for `n` particles: (i, its neighbours, their image codes), in increasing i;
    /// rows not given are empty.
    pub(crate) fn set_rows(&mut self, n: usize, rows: &[Row]) {
        let slots: usize = rows.iter().map(|(_, nbrs, _)| nbrs.len()).sum();
        self.start.clear();
        self.start.resize(n + 1, 0);
        self.neighbors.clear();
        self.shift_code.clear();
        self.slot_row.clear();
        self.neighbors.reserve(slots);
        self.shift_code.reserve(slots);
        self.slot_row.reserve(slots);
        let mut next = 0;
        for i in 0..n {
            self.start[i] = self.neighbors.len() as u32;
            if let Some((r, nbrs, codes)) = rows.get(next).filter(|(r, ..)| *r as usize == i) {
                debug_assert_eq!(nbrs.len(), codes.len());
                self.neighbors.extend_from_slice(nbrs);
                self.shift_code.extend_from_slice(codes);
                self.slot_row.resize(self.neighbors.len(), *r);
                next += 1;
            }
        }
        self.start[n] = self.neighbors.len() as u32;
        self.transpose(n);
    }

    /// Number of pair slots.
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

    /// The transposed index's offsets (length n + 1) and slots: `incoming(j)` is `slots[offsets[j]..offsets[j + 1]]`.
    pub fn raw_incoming(&self) -> (&[u32], &[u32]) {
        (&self.incoming_start, &self.incoming)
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

    /// The transposed index: `incoming(j)` the slots whose neighbour is j, in increasing slot.
    fn transpose(&mut self, n: usize) {
        counting_sort(
            &self.neighbors,
            n,
            &mut self.incoming_start,
            &mut self.incoming,
        );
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The block compaction keeps exactly the candidates a one-at-a-time loop keeps, in the same order, for runs of
    /// every length from 0 to 13 (whole blocks of four and every tail), distances straddling the reach included,
    /// with and without a mask of roles.
    #[test]
    fn the_block_compaction_keeps_what_the_scalar_loop_keeps_in_order() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let reach2 = 1.3f64 * 1.3;
        for len in 0..14usize {
            for _ in 0..200 {
                let run: [Vec<f64>; 3] = std::array::from_fn(|_| {
                    (0..len).map(|_| rng.random_range(-1.5..1.5)).collect()
                });
                let at = [0.1, -0.2, 0.05];
                let first = rng.random_range(0..1000u32);
                let (mut out, mut codes) = (vec![0u32; 2 + len + 3], vec![0u8; 2 + len + 3]);
                let roles: Vec<u8> = (0..len).map(|_| rng.random_range(0..4u8)).collect();
                let masked = rng.random_bool(0.5);
                let mask = masked.then(|| (&roles[..], FROZEN));
                let reach = Reach {
                    reach2,
                    first,
                    code: 7,
                };
                let found = compact_within_reach(
                    at,
                    [&run[0], &run[1], &run[2]],
                    mask,
                    reach,
                    (&mut out, &mut codes),
                    2,
                );
                let want: Vec<u32> = (0..len)
                    .filter(|&t| {
                        let d = [0, 1, 2].map(|a| at[a] - run[a][t]);
                        let allowed = !masked || roles[t] & FROZEN == 0;
                        d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < reach2 && allowed
                    })
                    .map(|t| first + t as u32)
                    .collect();
                assert_eq!(&out[2..found], &want[..], "run of {len}");
                assert!(codes[2..found].iter().all(|&c| c == 7));
            }
        }
    }
}
