use plugflow_core::{PairSlots, Particles};
use rayon::prelude::*;

use crate::{PairEntry, PairNoise, PairTable};

/// Pair slots per parallel task of the force pass, and particles per task of the gather. Both are fixed, so the
/// work split, and hence nothing at all, depends on the thread count.
const SLOT_CHUNK: usize = 4096;
const ROW_CHUNK: usize = 512;

/// The DPD pair-force kernel and its scratch space; its result is a [`SlotForces`] over the list it was given.
#[derive(Clone, Debug, Default)]
pub struct PairForces {
    out: SlotForces,
    packed: Vec<Packed>,
}

/// For every pair slot of a list, the force on i from j (as three component arrays) and the pair's virial
/// r_ij·F_ij: what a force kernel leaves, and what the gather and the per-particle stress read.
#[derive(Clone, Debug, Default)]
pub struct SlotForces {
    force: [Vec<f64>; 3],
    virial: Vec<f64>,
}

/// Whether [`SlotForces::gather`] overwrites the forces or adds to them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gather {
    Overwrite,
    Add,
}

/// One particle's position, velocity, id and species in one cache line, so that the geometry pass touches one
/// line per neighbour instead of one per array.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
struct Packed {
    x: [f64; 3],
    v: [f64; 3],
    id: u32,
    species: u16,
    /// The rest of the line, written (zero): the vectorised geometry pass reads the id and species as one 8-byte
    /// integer, and so two bytes of this.
    pad: [u16; 5],
}

impl PairForces {
    pub fn new() -> Self {
        Self::default()
    }

    /// The pair forces of the last [`PairForces::compute`].
    pub fn result(&self) -> &SlotForces {
        &self.out
    }

    /// Computes every pair force once, looking each slot's parameters up in `table`. `vel` holds the velocities
    /// the dissipative force sees (the integrator's prediction), `noise` the step's random numbers and
    /// `inv_sqrt_dt` = Δt^(−1/2).
    ///
    /// Each chunk of pair slots takes two passes. The first gathers each pair's geometry (separation, r·v_ij,
    /// noise counter and, where species differ, pair type) from a packed copy of the particles into contiguous
    /// scratch arrays; it is the only pass with indirect loads. The second evaluates the interaction on those
    /// arrays with no indirection and no data-dependent branch (a slot beyond the pair's range is computed like
    /// any other and its force selected to zero), a loop the compiler vectorises. Every slot's result depends
    /// only on its own pair, so any split of the work gives the same bits.
    pub fn compute(
        &mut self,
        table: &PairTable,
        list: &PairSlots,
        p: &Particles,
        vel: &[Vec<f64>; 3],
        noise: PairNoise,
        inv_sqrt_dt: f64,
    ) {
        let kernel = match table.single_entry() {
            // One species, so one possible pair (the fluid-only scenes): the parameters are loop constants.
            Some(entry) => Kernel::OneType(entry),
            None => Kernel::Table(table.clone()),
        };
        self.compute_with(&kernel, list, p, vel, noise, inv_sqrt_dt);
    }

    /// [`PairForces::compute`] with the parameters found as `kernel` says (chosen once per list by
    /// [`Kernel::for_pairs`]).
    pub fn compute_with(
        &mut self,
        kernel: &Kernel,
        list: &PairSlots,
        p: &Particles,
        vel: &[Vec<f64>; 3],
        noise: PairNoise,
        inv_sqrt_dt: f64,
    ) {
        pack(&mut self.packed, p, vel);
        kernel.run(&mut self.out, list, &self.packed, noise, inv_sqrt_dt);
    }

    /// [`PairForces::compute_with`] over another list of the same particles, with the packed copy of them that
    /// `packed_by`'s last computation made (so the positions and velocities must not have changed since).
    pub fn compute_like(
        &mut self,
        kernel: &Kernel,
        list: &PairSlots,
        packed_by: &PairForces,
        noise: PairNoise,
        inv_sqrt_dt: f64,
    ) {
        kernel.run(&mut self.out, list, &packed_by.packed, noise, inv_sqrt_dt);
    }
}

/// How a force pass finds each slot's parameters. Every variant gives the bits a lookup in the full table
/// would: the parameters are the same numbers, only found more cheaply where a list holds few kinds of pair.
#[derive(Clone, Debug)]
pub enum Kernel {
    /// The same for every slot (a one-species scene; the colloid–point list where colloids meet one point
    /// species): loop constants.
    OneType(PairEntry),
    /// One of two entries (the fluid–fluid and fluid–wall pairs of a walled channel's point list): the geometry
    /// pass records the pair type as for the table, and the evaluation selects between two sets of constants,
    /// a blend per parameter where the table needs a load per lane.
    TwoTypes {
        table: PairTable,
        entries: [PairEntry; 2],
        /// Bit t set where pair type t takes `entries[1]`.
        second: u64,
    },
    /// Looked up per slot by the pair's species.
    Table(PairTable),
}

impl Kernel {
    /// The cheapest kernel for a list whose slots are pairs of the species pairs `pairs` only (either order):
    /// one entry shared by all, two, or else the table.
    pub fn for_pairs(table: &PairTable, pairs: impl Iterator<Item = (usize, usize)>) -> Self {
        let mut distinct: Vec<PairEntry> = Vec::new();
        let mut second = 0u64;
        for (a, b) in pairs {
            for t in [
                table.pair_type(a as u16, b as u16),
                table.pair_type(b as u16, a as u16),
            ] {
                let e = table.entry_of_type(t);
                let k = distinct.iter().position(|d| *d == e).unwrap_or_else(|| {
                    distinct.push(e);
                    distinct.len() - 1
                });
                if k == 1 && t < 64 {
                    second |= 1 << t;
                }
            }
        }
        let types = table.species() * table.species();
        match distinct[..] {
            [e] => Kernel::OneType(e),
            [e0, e1] if types <= 64 => Kernel::TwoTypes {
                table: table.clone(),
                entries: [e0, e1],
                second,
            },
            _ => Kernel::Table(table.clone()),
        }
    }

    /// Every slot's force and virial into `out`: one call per variant, so that each gets its own loops with its
    /// lookup inlined (and none at all for one type).
    fn run(
        &self,
        out: &mut SlotForces,
        list: &PairSlots,
        packed: &[Packed],
        noise: PairNoise,
        inv_sqrt_dt: f64,
    ) {
        match self {
            Kernel::OneType(entry) => {
                compute_slots(out, None, list, packed, noise, inv_sqrt_dt, |_| *entry)
            }
            Kernel::TwoTypes {
                table,
                entries: [e0, e1],
                second,
            } => {
                let (e0, e1, second) = (*e0, *e1, *second);
                compute_slots(
                    out,
                    Some(table),
                    list,
                    packed,
                    noise,
                    inv_sqrt_dt,
                    move |t| PairEntry::select((second >> t) & 1 == 1, e0, e1),
                )
            }
            Kernel::Table(table) => {
                compute_slots(out, Some(table), list, packed, noise, inv_sqrt_dt, |t| {
                    table.entry_of_type(t)
                })
            }
        }
    }
}

/// The particles' positions, velocities (the ones the dissipative force sees), ids and species into one record each.
fn pack(packed: &mut Vec<Packed>, p: &Particles, vel: &[Vec<f64>; 3]) {
    packed.resize(p.len(), Packed::default());
    packed
        .par_chunks_mut(ROW_CHUNK)
        .enumerate()
        .for_each(|(c, out)| {
            for (local, q) in out.iter_mut().enumerate() {
                let i = c * ROW_CHUNK + local;
                *q = Packed {
                    x: [p.pos[0][i], p.pos[1][i], p.pos[2][i]],
                    v: [vel[0][i], vel[1][i], vel[2][i]],
                    id: p.id[i],
                    species: p.species[i],
                    pad: [0; 5],
                };
            }
        });
}

/// Every slot's force and virial into `out`, from the packed particles. `typed` is the table when pairs differ
/// by species, so that the first pass records each slot's pair type for `params`.
#[allow(clippy::too_many_arguments)]
fn compute_slots(
    out: &mut SlotForces,
    typed: Option<&PairTable>,
    list: &PairSlots,
    packed: &[Packed],
    noise: PairNoise,
    inv_sqrt_dt: f64,
    params: impl Fn(u32) -> PairEntry + Sync,
) {
    out.resize(list.pairs());
    let (starts, nbrs) = list.raw_rows();
    let rows = list.slot_rows();
    let codes = list.shift_codes();
    // Padded to four, so that the vectorised geometry pass loads a row whole.
    let shifts: Shifts = list.shift_table().map(|s| [s[0], s[1], s[2], 0.0]);
    let [fx, fy, fz] = &mut out.force;
    fx.par_chunks_mut(SLOT_CHUNK)
        .zip(fy.par_chunks_mut(SLOT_CHUNK))
        .zip(fz.par_chunks_mut(SLOT_CHUNK))
        .zip(out.virial.par_chunks_mut(SLOT_CHUNK))
        .enumerate()
        .for_each(|(c, (((fx, fy), fz), w))| {
            let range = c * SLOT_CHUNK..c * SLOT_CHUNK + fx.len();
            SCRATCH.with_borrow_mut(|g| {
                let slots = ChunkSlots {
                    starts,
                    base: range.start,
                    rows: &rows[range.clone()],
                    nbrs: &nbrs[range.clone()],
                    codes: &codes[range],
                };
                g.gather(typed, &shifts, packed, &slots);
                evaluate(g, noise, inv_sqrt_dt, &params, fx, fy, fz, w);
            });
        });
}

impl SlotForces {
    /// Room for `slots` results (the values are left to the kernel to write).
    pub fn resize(&mut self, slots: usize) {
        for a in 0..3 {
            self.force[a].resize(slots, 0.0);
        }
        self.virial.resize(slots, 0.0);
    }

    /// The three component arrays and the virial array, one entry per slot, for a kernel to fill.
    pub fn parts_mut(&mut self) -> (&mut [Vec<f64>; 3], &mut [f64]) {
        (&mut self.force, &mut self.virial)
    }

    /// Σ over pairs of r_ij·F_ij (trace of the configurational virial), summed in slot order.
    pub fn virial(&self) -> f64 {
        self.virial.iter().sum()
    }

    /// Adds to `out[class][particle]` the configurational stress of these pair forces (the positions must not
    /// have moved since they were computed):
    ///
    ///   S_i^{ab} = −½ Σ_j r_ij^a F_ij^b     (units of stress × volume; LAMMPS `compute stress/atom`)
    ///
    /// with each pair's share going half to i and half to j, as LAMMPS does. `class_of_pair[s_i·n + s_j]` is the
    /// class of a pair of species s_i and s_j, n = `species`. Each entry holds the six components xx, yy, zz, xy,
    /// xz, yz (the forces are central, so the tensor is symmetric). Slots are summed in list order, so the result
    /// does not depend on the thread count.
    pub fn add_stress(
        &self,
        list: &PairSlots,
        p: &Particles,
        class_of_pair: &[usize],
        species: usize,
        out: &mut [Vec<[f64; 6]>],
    ) {
        let rows = list.slot_rows();
        let (_, nbrs) = list.raw_rows();
        let [fx, fy, fz] = &self.force;
        for k in 0..fx.len() {
            let (i, j) = (rows[k] as usize, nbrs[k] as usize);
            let r = list.separation(p, i, k);
            let f = [fx[k], fy[k], fz[k]];
            let c = class_of_pair[p.species[i] as usize * species + p.species[j] as usize];
            for (a, wa) in stress_components(r, f).iter().enumerate() {
                out[c][i][a] -= 0.5 * wa;
                out[c][j][a] -= 0.5 * wa;
            }
        }
    }

    /// Sums each particle's pair forces into `force` (overwriting it or adding to it): the slots of its own row,
    /// minus the slots where it is the neighbour, in list order.
    ///
    /// Adding, a particle with no slot in the list is skipped: its sum would be +0.0, and x + 0.0 is x for every
    /// x but −0.0, which no force is (a sum that starts at +0.0 never becomes −0.0 in round-to-nearest: a − a
    /// is +0.0, and −0.0 + y is y). The colloid lists hold a few hundred of ten thousand particles.
    pub fn gather(&self, list: &PairSlots, force: &mut [Vec<f64>; 3], mode: Gather) {
        let [fx, fy, fz] = force;
        let [sx, sy, sz] = &self.force;
        let slots = sx.len();
        assert!(sy.len() == slots && sz.len() == slots && list.pairs() == slots);
        let (starts, _) = list.raw_rows();
        let (in_starts, incoming) = list.raw_incoming();
        let n = fx.len();
        assert!(
            fy.len() == n && fz.len() == n && starts.len() == n + 1 && in_starts.len() == n + 1
        );
        assert!(starts[n] as usize <= slots && in_starts[n] as usize <= incoming.len());
        // The offsets never decrease, so every row and every incoming range ends within the arrays.
        fx.par_chunks_mut(ROW_CHUNK)
            .zip(fy.par_chunks_mut(ROW_CHUNK))
            .zip(fz.par_chunks_mut(ROW_CHUNK))
            .enumerate()
            .for_each(|(c, ((fx, fy), fz))| {
                let first = c * ROW_CHUNK;
                let rows = starts[first..=first + fx.len()].windows(2);
                let ins = in_starts[first..=first + fx.len()].windows(2);
                for (local, (r, q)) in rows.zip(ins).enumerate() {
                    let (r, q) = (r[0] as usize..r[1] as usize, q[0] as usize..q[1] as usize);
                    if mode == Gather::Add && r.is_empty() && q.is_empty() {
                        continue;
                    }
                    let mut f = [0.0; 3];
                    // SAFETY: rows end at starts[n] ≤ the slot arrays' length, incoming ranges at in_starts[n] ≤
                    // incoming's (asserted; offsets are non-decreasing, as PairSlots builds them), and the
                    // transposed index holds only slots of the list. Indexed loads without per-slot checks: the
                    // gather is a plain load and add per slot, and the checks were a fifth of its instructions.
                    unsafe {
                        for k in r {
                            f[0] += sx.get_unchecked(k);
                            f[1] += sy.get_unchecked(k);
                            f[2] += sz.get_unchecked(k);
                        }
                        for &k in incoming.get_unchecked(q) {
                            let k = k as usize;
                            debug_assert!(k < slots);
                            f[0] -= sx.get_unchecked(k);
                            f[1] -= sy.get_unchecked(k);
                            f[2] -= sz.get_unchecked(k);
                        }
                    }
                    match mode {
                        Gather::Overwrite => {
                            fx[local] = f[0];
                            fy[local] = f[1];
                            fz[local] = f[2];
                        }
                        Gather::Add => {
                            fx[local] += f[0];
                            fy[local] += f[1];
                            fz[local] += f[2];
                        }
                    }
                }
            });
    }
}

/// The products r^a·F^b in the order xx, yy, zz, xy, xz, yz.
#[inline]
pub fn stress_components(r: [f64; 3], f: [f64; 3]) -> [f64; 6] {
    [
        r[0] * f[0],
        r[1] * f[1],
        r[2] * f[2],
        r[0] * f[1],
        r[0] * f[2],
        r[1] * f[2],
    ]
}

thread_local! {
    /// Each worker thread's geometry scratch, reused across chunks and steps.
    static SCRATCH: std::cell::RefCell<Geometry> = std::cell::RefCell::default();
}

/// The geometry of one chunk of pair slots, in contiguous arrays.
#[derive(Default)]
struct Geometry {
    dx: Vec<f64>,
    dy: Vec<f64>,
    dz: Vec<f64>,
    /// (r_i − r_j)·(v_i − v_j)
    dot: Vec<f64>,
    counter: Vec<u64>,
    pair_type: Vec<u32>,
}

impl Geometry {
    /// First pass: the indirect loads, for one chunk of slots.
    fn gather(
        &mut self,
        typed: Option<&PairTable>,
        shifts: &Shifts,
        packed: &[Packed],
        slots: &ChunkSlots,
    ) {
        let m = slots.rows.len();
        for v in [&mut self.dx, &mut self.dy, &mut self.dz, &mut self.dot] {
            v.resize(m, 0.0);
        }
        self.counter.resize(m, 0);
        self.pair_type.resize(m, 0);
        let out = Out {
            dx: &mut self.dx[..m],
            dy: &mut self.dy[..m],
            dz: &mut self.dz[..m],
            dot: &mut self.dot[..m],
            counter: &mut self.counter[..m],
            pair_type: &mut self.pair_type[..m],
        };
        // The two calls let the compiler drop the pair-type branch from the loop of a one-species scene.
        match typed {
            Some(table) => rows_of_chunk(Some(table), packed, shifts, slots, out),
            None => rows_of_chunk(None, packed, shifts, slots, out),
        }
    }
}

/// The slots `base..base + rows.len()` of a list: their rows, neighbours and image codes, and the list's row
/// offsets (where each row ends).
#[derive(Clone, Copy)]
struct ChunkSlots<'a> {
    starts: &'a [u32],
    base: usize,
    rows: &'a [u32],
    nbrs: &'a [u32],
    codes: &'a [u8],
}

/// The geometry arrays of a chunk, for [`rows_of_chunk`] to fill.
struct Out<'a> {
    dx: &'a mut [f64],
    dy: &'a mut [f64],
    dz: &'a mut [f64],
    dot: &'a mut [f64],
    counter: &'a mut [u64],
    pair_type: &'a mut [u32],
}

/// The geometry of a chunk's slots, row by row: the slots of a row are consecutive, so particle i's record is
/// loaded once per row (a chunk starts and ends inside rows, hence the clamps). The arithmetic is the per-slot one,
/// in the same order, so the bits do not depend on the walk.
#[inline(always)]
fn rows_of_chunk(
    typed: Option<&PairTable>,
    packed: &[Packed],
    shifts: &Shifts,
    slots: &ChunkSlots,
    mut out: Out,
) {
    let ChunkSlots {
        starts,
        base,
        rows,
        nbrs,
        codes,
    } = *slots;
    let (m, n) = (rows.len(), packed.len());
    // The chunk's whole blocks of four slots in AVX2, the rest one slot at a time with the same arithmetic.
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    let mut k = {
        let types = typed.map(|t| (t.species() as u32, t.last_type()));
        // SAFETY: AVX2 is enabled at compile time (the cfg above).
        unsafe { simd::blocks(types, packed, shifts, slots, &mut out) }
    };
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
    let mut k = 0;
    while k < m {
        let i = rows[k] as usize;
        let end = (starts[i + 1] as usize)
            .saturating_sub(base)
            .clamp(k + 1, m);
        let a = &packed[i];
        let (ax, av, aid, aspecies) = (a.x, a.v, a.id, a.species);
        let row = nbrs[k..end]
            .iter()
            .zip(&codes[k..end])
            .zip(out.dx[k..end].iter_mut())
            .zip(out.dy[k..end].iter_mut())
            .zip(out.dz[k..end].iter_mut())
            .zip(out.dot[k..end].iter_mut())
            .zip(out.counter[k..end].iter_mut())
            .zip(out.pair_type[k..end].iter_mut());
        for (((((((&j, &code), dx_k), dy_k), dz_k), dot_k), counter_k), type_k) in row {
            let j = j as usize;
            assert!(j < n);
            // SAFETY: j < n = packed.len() (asserted above); the neighbour list builds codes below 27, the length
            // of the shift table. Without the per-load checks this memory-bound pass takes about half the
            // instructions.
            let (b, s) = unsafe { (packed.get_unchecked(j), shifts.get_unchecked(code as usize)) };
            let dx = ax[0] - b.x[0] + s[0];
            let dy = ax[1] - b.x[1] + s[1];
            let dz = ax[2] - b.x[2] + s[2];
            *dx_k = dx;
            *dy_k = dy;
            *dz_k = dz;
            *dot_k = dx * (av[0] - b.v[0]) + dy * (av[1] - b.v[1]) + dz * (av[2] - b.v[2]);
            *counter_k = PairNoise::counter(aid, b.id);
            if let Some(table) = typed {
                *type_k = table.pair_type(aspecies, b.species);
            }
        }
        k = end;
    }
}

/// The image shifts of a list, each padded to four components (the fourth zero).
type Shifts = [[f64; 4]; 27];

/// The geometry pass four slots at a time. Its scalar form spends most of its ≈ 43 instructions per slot on
/// loads and stores of one value at a time; here the two records of each slot are subtracted as vectors and the
/// four slots' differences transposed into lanes (≈ 24 instructions per slot, measured). A block takes any four
/// consecutive slots, across row boundaries: the rows of the point list hold 6–13 slots, too few for blocks within
/// a row (tried: the row's tail and set-up cost more than the blocks saved). Every lane does the scalar pass's
/// operations in its order, unfused (x_i − x_j, then + shift; the products of r·v_ij summed left to right), so the
/// bits are the same (`tests::the_vectorised_geometry_is_the_scalar_geometry`).
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
mod simd {
    use super::{ChunkSlots, Out, Packed, Shifts};
    use std::arch::x86_64::*;

    /// Four rows of four doubles as four lanes: row r's element c goes to lane r of output c.
    ///
    /// # Safety
    /// The CPU must have AVX (compiled in, as for the whole module).
    #[inline(always)]
    unsafe fn transpose(a: __m256d, b: __m256d, c: __m256d, d: __m256d) -> [__m256d; 4] {
        // SAFETY: the caller's.
        unsafe {
            let (t0, t1) = (_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b));
            let (t2, t3) = (_mm256_unpacklo_pd(c, d), _mm256_unpackhi_pd(c, d));
            [
                _mm256_permute2f128_pd::<0x20>(t0, t2),
                _mm256_permute2f128_pd::<0x20>(t1, t3),
                _mm256_permute2f128_pd::<0x31>(t0, t2),
                _mm256_permute2f128_pd::<0x31>(t1, t3),
            ]
        }
    }

    /// For four slots (rows `i`, neighbours `j`): x_i − x_j, y_i − y_j, z_i − z_j and the three velocity
    /// differences as lanes, and each side's (id, species) as 64-bit integer lanes (id in the low half).
    ///
    /// Each difference is taken on the records as loaded (a record's first 32 bytes are x, y, z, v_x; v_y, v_z
    /// follow) and the four results are transposed into lanes: half the shuffles of transposing both sides,
    /// and the same subtractions. The id and species are read as integers, never as doubles: as doubles they
    /// would be subnormal numbers.
    ///
    /// # Safety
    /// The CPU must have AVX2; each index must be below `packed.len()`.
    #[inline(always)]
    unsafe fn differences(
        packed: &[Packed],
        i: [usize; 4],
        j: [usize; 4],
    ) -> ([__m256d; 6], __m256i, __m256i) {
        let base = packed.as_ptr() as *const f64;
        // SAFETY: each index is in bounds (the caller's promise); a record is 64 bytes aligned to 64, so the
        // 32-byte and the 16-byte loads are aligned, and its bytes 48..56 hold the id and species.
        unsafe {
            let lo = |l: usize| {
                _mm256_sub_pd(
                    _mm256_load_pd(base.add(8 * i[l])),
                    _mm256_load_pd(base.add(8 * j[l])),
                )
            };
            let [dx, dy, dz, dvx] = transpose(lo(0), lo(1), lo(2), lo(3));
            let hi = |l: usize| {
                _mm_sub_pd(
                    _mm_load_pd(base.add(8 * i[l] + 4)),
                    _mm_load_pd(base.add(8 * j[l] + 4)),
                )
            };
            // (v_y, v_z) of slots 0 and 2, and of 1 and 3, then interleaved into lanes 0..4.
            let (h02, h13) = (
                _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(hi(0)), hi(2)),
                _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(hi(1)), hi(3)),
            );
            let (dvy, dvz) = (_mm256_unpacklo_pd(h02, h13), _mm256_unpackhi_pd(h02, h13));
            let tag = |k: usize| (base.add(8 * k + 6) as *const i64).read();
            let ids =
                |k: [usize; 4]| _mm256_setr_epi64x(tag(k[0]), tag(k[1]), tag(k[2]), tag(k[3]));
            ([dx, dy, dz, dvx, dvy, dvz], ids(i), ids(j))
        }
    }

    /// Fills the chunk's slots in whole blocks of four and returns how many it filled (the chunk's length
    /// rounded down to a multiple of four). `types` is (species, largest pair type) of the table where pair types
    /// are recorded: type = min(s_i·species + s_j, largest), as `PairTable::pair_type`.
    ///
    /// # Safety
    /// The CPU must have AVX2 (it is compiled in). Row and neighbour indices are checked (once per chunk); every
    /// code must be below 27 (the list builds them so).
    #[inline(always)]
    pub(super) unsafe fn blocks(
        types: Option<(u32, u32)>,
        packed: &[Packed],
        shifts: &Shifts,
        slots: &ChunkSlots,
        out: &mut Out,
    ) -> usize {
        let m = slots.rows.len();
        let n = packed.len();
        // SAFETY: AVX2 (the caller's promise); the index and code loads read k..k + 4 ≤ m, the length of the
        // chunk's slot slices, and the stores write there in outputs of that length (asserted); the record loads'
        // indices are below n (asserted for the chunk); the codes are below 27 (the caller's promise).
        unsafe {
            let low32 = _mm256_set1_epi64x(0xffff_ffff);
            let low16 = _mm256_set1_epi64x(0xffff);
            let (species, last) = types.unwrap_or((0, 0));
            let (species, last) = (
                _mm256_set1_epi64x(species as i64),
                _mm256_set1_epi64x(last as i64),
            );
            let evens = _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7);
            let zero = _mm256_setzero_pd();
            assert!(slots.nbrs.len() == m && slots.codes.len() == m);
            assert!(
                out.dx.len() == m && out.dy.len() == m && out.dz.len() == m && out.dot.len() == m
            );
            assert!(out.counter.len() == m && out.pair_type.len() == m);
            // One check of the whole chunk's indices (a vectorised pass) instead of one per block.
            let highest = |v: &[u32]| v.iter().fold(0, |a, &b| a.max(b));
            assert!(m == 0 || highest(slots.rows).max(highest(slots.nbrs)) < n as u32);
            let (rows, nbrs, codes) = (
                slots.rows.as_ptr(),
                slots.nbrs.as_ptr(),
                slots.codes.as_ptr(),
            );
            let mut k = 0;
            while k + 4 <= m {
                let four = |p: *const u32| {
                    let v = (p.add(k) as *const [u32; 4]).read_unaligned();
                    [v[0] as usize, v[1] as usize, v[2] as usize, v[3] as usize]
                };
                let (i, j) = (four(rows), four(nbrs));
                let (d, aids, bids) = differences(packed, i, j);
                let code4 = (codes.add(k) as *const u32).read_unaligned();
                // Code 13 is the unshifted image, whose shift is +0.0 in every component: adding the zero
                // vector then gives the bits the table's entry would.
                let [sx, sy, sz] = if code4 == 0x0d0d_0d0d {
                    [zero; 3]
                } else {
                    let row = |l: usize| {
                        _mm256_loadu_pd(
                            shifts.as_ptr().add(*codes.add(k + l) as usize) as *const f64
                        )
                    };
                    let [sx, sy, sz, _] = transpose(row(0), row(1), row(2), row(3));
                    [sx, sy, sz]
                };
                let dx = _mm256_add_pd(d[0], sx);
                let dy = _mm256_add_pd(d[1], sy);
                let dz = _mm256_add_pd(d[2], sz);
                let dot = _mm256_add_pd(
                    _mm256_add_pd(_mm256_mul_pd(dx, d[3]), _mm256_mul_pd(dy, d[4])),
                    _mm256_mul_pd(dz, d[5]),
                );
                let (aid, bid) = (_mm256_and_si256(aids, low32), _mm256_and_si256(bids, low32));
                // The ids' upper halves are zero, so 32-bit lane minima and maxima are the 64-bit ones.
                let (lo, hi) = (_mm256_min_epu32(aid, bid), _mm256_max_epu32(aid, bid));
                let counter = _mm256_or_si256(_mm256_slli_epi64::<32>(hi), lo);
                _mm256_storeu_pd(out.dx.as_mut_ptr().add(k), dx);
                _mm256_storeu_pd(out.dy.as_mut_ptr().add(k), dy);
                _mm256_storeu_pd(out.dz.as_mut_ptr().add(k), dz);
                _mm256_storeu_pd(out.dot.as_mut_ptr().add(k), dot);
                _mm256_storeu_si256(out.counter.as_mut_ptr().add(k) as *mut __m256i, counter);
                if types.is_some() {
                    let (sa, sb) = (
                        _mm256_and_si256(_mm256_srli_epi64::<32>(aids), low16),
                        _mm256_and_si256(_mm256_srli_epi64::<32>(bids), low16),
                    );
                    let row = _mm256_mul_epu32(sa, species);
                    let t = _mm256_min_epu32(_mm256_add_epi32(row, sb), last);
                    let t = _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(t, evens));
                    _mm_storeu_si128(out.pair_type.as_mut_ptr().add(k) as *mut __m128i, t);
                }
                k += 4;
            }
            k
        }
    }
}

/// Second pass: the interaction on contiguous arrays, branch-free.
// Kept out of line: inlined into the thread-local closure, LLVM no longer vectorises the loop.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn evaluate(
    g: &Geometry,
    noise: PairNoise,
    inv_sqrt_dt: f64,
    params: &impl Fn(u32) -> PairEntry,
    fx: &mut [f64],
    fy: &mut [f64],
    fz: &mut [f64],
    w: &mut [f64],
) {
    let m = fx.len();
    let (fy, fz, w) = (&mut fy[..m], &mut fz[..m], &mut w[..m]);
    let (dx, dy, dz, dots) = (&g.dx[..m], &g.dy[..m], &g.dz[..m], &g.dot[..m]);
    let (counters, types) = (&g.counter[..m], &g.pair_type[..m]);
    for k in 0..m {
        let e = params(types[k]);
        let r2 = dx[k] * dx[k] + dy[k] * dy[k] + dz[k] * dz[k];
        // r = 0 has no direction; two points never coincide in a physical run.
        let inside = r2 < e.range2 && r2 > 0.0;
        let r = r2.sqrt();
        let inv_r = 1.0 / r;
        let theta = noise.theta_of(counters[k]) * inv_sqrt_dt;
        let f = e.dpd.evaluate(r - e.offset, dots[k] * inv_r, theta) * inv_r;
        let f = if inside { f } else { 0.0 };
        fx[k] = f * dx[k];
        fy[k] = f * dy[k];
        fz[k] = f * dz[k];
        w[k] = f * r2;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pair::Dpd;
    use plugflow_core::{NeighborList, SimBox};
    use rand::{RngExt, SeedableRng};

    /// `n` particles of species 0 and 1 (every fifth) at random in a 4 × 4 × 4 periodic box, so that many pairs
    /// are found through an image; ids shuffled against storage order.
    fn particles(n: usize, seed: u64) -> (SimBox, Particles) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let simbox = SimBox::new([4.0, 4.0, 4.0]).expect("box");
        let mut p = Particles::default();
        for k in 0..n {
            let pos = [0, 1, 2].map(|_| rng.random_range(0.0..4.0));
            let vel = [0, 1, 2].map(|_| rng.random_range(-2.0..2.0));
            p.push(((k * 37) % n) as u32, (k % 5 == 0) as u16, pos, vel);
        }
        (simbox, p)
    }

    /// Species 0 against 0 and against 1 differ; pairs of two 1s are left out of the list (a walled channel's
    /// fluid and wall points).
    fn table() -> PairTable {
        let mut t = PairTable::new(2);
        t.set_dpd(0, 0, Dpd::new(25.0, 4.5, 1.0, 1.0), 0.0);
        t.set_dpd(0, 1, Dpd::new(9.01, 4.5, 1.0, 1.0), 0.0);
        t
    }

    fn list(simbox: &SimBox, p: &mut Particles) -> NeighborList {
        let mut list = NeighborList::new(simbox, 1.0, 0.3).expect("list");
        list.exclude_frozen_pairs(vec![false, true]);
        list.build(simbox, p);
        list
    }

    /// The geometry pass, four slots at a time with the rest one at a time, against the scalar expressions slot
    /// by slot, to the bit: over chunks that start and end inside rows, with and without pair types.
    #[test]
    fn the_vectorised_geometry_is_the_scalar_geometry() {
        let (simbox, mut p) = particles(400, 7);
        let list = list(&simbox, &mut p);
        let (table, vel) = (table(), p.vel.clone());
        let mut packed = Vec::new();
        pack(&mut packed, &p, &vel);
        let shifts: Shifts = list.shift_table().map(|s| [s[0], s[1], s[2], 0.0]);
        let (starts, nbrs) = list.raw_rows();
        let (rows, codes) = (list.slot_rows(), list.shift_codes());
        let m = list.pairs();
        assert!(m > 2000 && codes.iter().filter(|&&c| c != 13).count() > 200);
        for range in [0..m, 3..m - 2, 5..6, 1..4, 7..19] {
            for typed in [None, Some(&table)] {
                let slots = ChunkSlots {
                    starts,
                    base: range.start,
                    rows: &rows[range.clone()],
                    nbrs: &nbrs[range.clone()],
                    codes: &codes[range.clone()],
                };
                let mut g = Geometry::default();
                g.gather(typed, &shifts, &packed, &slots);
                for (l, k) in range.clone().enumerate() {
                    let (i, j) = (rows[k] as usize, nbrs[k] as usize);
                    let s = shifts[codes[k] as usize];
                    let d: [f64; 3] = std::array::from_fn(|a| p.pos[a][i] - p.pos[a][j] + s[a]);
                    let dot = d[0] * (vel[0][i] - vel[0][j])
                        + d[1] * (vel[1][i] - vel[1][j])
                        + d[2] * (vel[2][i] - vel[2][j]);
                    let got = [g.dx[l], g.dy[l], g.dz[l], g.dot[l]].map(f64::to_bits);
                    assert_eq!(got, [d[0], d[1], d[2], dot].map(f64::to_bits), "slot {k}");
                    assert_eq!(
                        g.counter[l],
                        PairNoise::counter(p.id[i], p.id[j]),
                        "slot {k}"
                    );
                    if typed.is_some() {
                        let t = table.pair_type(p.species[i], p.species[j]);
                        assert_eq!(g.pair_type[l], t, "slot {k}");
                    }
                }
            }
        }
    }

    /// A list of two kinds of pair takes the two-entry kernel, and its forces are the table kernel's bits.
    #[test]
    fn two_types_give_the_table_bits() {
        let (simbox, mut p) = particles(400, 11);
        let list = list(&simbox, &mut p);
        let table = table();
        let kernel = Kernel::for_pairs(&table, list.point_pairs(2));
        assert!(matches!(kernel, Kernel::TwoTypes { .. }), "{kernel:?}");
        let (vel, noise) = (p.vel.clone(), PairNoise::for_step(3, 5));
        let (mut by_table, mut by_two) = (PairForces::new(), PairForces::new());
        by_table.compute(&table, &list, &p, &vel, noise, 10.0);
        by_two.compute_with(&kernel, &list, &p, &vel, noise, 10.0);
        let bits = |f: &PairForces| {
            let r = f.result();
            let mut v: Vec<u64> = r.force.iter().flatten().map(|x| x.to_bits()).collect();
            v.extend(r.virial.iter().map(|x| x.to_bits()));
            v
        };
        assert_eq!(bits(&by_table), bits(&by_two));
        assert!(by_table.result().force[0].iter().any(|&f| f != 0.0));
    }
}
