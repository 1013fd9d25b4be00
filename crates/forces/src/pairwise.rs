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
}

impl PairForces {
    pub fn new() -> Self {
        Self::default()
    }

    /// The pair forces of the last [`PairForces::compute`].
    pub fn result(&self) -> &SlotForces {
        &self.out
    }

    /// Computes every pair force once. `vel` holds the velocities the dissipative force sees (the integrator's
    /// prediction), `noise` the step's random numbers and `inv_sqrt_dt` = Δt^(−1/2).
    ///
    /// Each chunk of pair slots takes two passes. The first gathers each pair's geometry (separation, r·v_ij,
    /// noise counter and, where species differ, pair type) from a packed copy of the particles into contiguous
    /// scratch arrays; it is the only pass with indirect loads. The second evaluates the interaction on those arrays with no indirection and no
    /// data-dependent branch (a slot beyond the pair's range is computed like any other and its force selected to
    /// zero), a loop the compiler vectorises. Every slot's result depends only on its own pair, so any split of the
    /// work gives the same bits.
    pub fn compute(
        &mut self,
        table: &PairTable,
        list: &PairSlots,
        p: &Particles,
        vel: &[Vec<f64>; 3],
        noise: PairNoise,
        inv_sqrt_dt: f64,
    ) {
        pack(&mut self.packed, p, vel);
        let (out, packed) = (&mut self.out, &self.packed);
        match table.single_entry() {
            // One species, so one possible pair (the fluid-only scenes): the parameters are loop constants.
            Some(entry) => compute_slots(out, None, list, packed, noise, inv_sqrt_dt, |_| entry),
            None => compute_slots(out, Some(table), list, packed, noise, inv_sqrt_dt, |t| {
                table.entry_of_type(t)
            }),
        }
    }

    /// [`PairForces::compute`] over another list of the same particles, with the packed copy of them that
    /// `packed_by`'s last `compute` made (so the positions and velocities must not have changed since). With
    /// [`Kernel::OneType`], for a list whose every slot is a pair of that one entry (the colloid–point list of a
    /// scene where colloids meet one point species), the parameters are loop constants instead of a lookup per
    /// slot; the bits are those of `compute` with a table holding that entry for those pairs.
    pub fn compute_like(
        &mut self,
        kernel: Kernel,
        list: &PairSlots,
        packed_by: &PairForces,
        noise: PairNoise,
        inv_sqrt_dt: f64,
    ) {
        let (out, packed) = (&mut self.out, &packed_by.packed);
        match kernel {
            Kernel::OneType(entry) => {
                compute_slots(out, None, list, packed, noise, inv_sqrt_dt, |_| entry)
            }
            Kernel::Table(table) => {
                compute_slots(out, Some(table), list, packed, noise, inv_sqrt_dt, |t| {
                    table.entry_of_type(t)
                })
            }
        }
    }
}

/// How [`PairForces::compute_like`] finds each slot's parameters.
#[derive(Clone, Copy, Debug)]
pub enum Kernel<'a> {
    /// Looked up per slot by the pair's species.
    Table(&'a PairTable),
    /// The same for every slot.
    OneType(PairEntry),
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
                };
            }
        });
}

/// Every slot's force and virial into `out`, from the packed particles. `typed` is the table when pairs differ
/// by species, so that the first pass records each slot's pair type.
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
                g.gather(typed, list.shift_table(), packed, &slots);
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
    pub fn gather(&self, list: &PairSlots, force: &mut [Vec<f64>; 3], mode: Gather) {
        let [fx, fy, fz] = force;
        let [sx, sy, sz] = &self.force;
        let slots = sx.len();
        assert!(sy.len() == slots && sz.len() == slots && list.pairs() == slots);
        fx.par_chunks_mut(ROW_CHUNK)
            .zip(fy.par_chunks_mut(ROW_CHUNK))
            .zip(fz.par_chunks_mut(ROW_CHUNK))
            .enumerate()
            .for_each(|(c, ((fx, fy), fz))| {
                for local in 0..fx.len() {
                    let i = c * ROW_CHUNK + local;
                    let mut f = [0.0; 3];
                    let r = list.row_range(i);
                    assert!(r.end <= slots);
                    // SAFETY: the row's slots end within the slot arrays (asserted; all three have the list's
                    // length, checked above), and the transposed index holds only slots of the list (PairSlots
                    // builds it from its own rows). Indexed loads without per-slot checks: the gather is a plain
                    // load and add per slot, and the checks and iterator adapters were a fifth of its instructions.
                    unsafe {
                        for k in r {
                            f[0] += sx.get_unchecked(k);
                            f[1] += sy.get_unchecked(k);
                            f[2] += sz.get_unchecked(k);
                        }
                        for &k in list.incoming(i) {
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
        shifts: &[[f64; 3]; 27],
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
    shifts: &[[f64; 3]; 27],
    slots: &ChunkSlots,
    out: Out,
) {
    let ChunkSlots {
        starts,
        base,
        rows,
        nbrs,
        codes,
    } = *slots;
    let (m, n) = (rows.len(), packed.len());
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
