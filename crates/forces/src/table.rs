use crate::friction::PairFriction;
use crate::pair::Dpd;

/// What acts between one ordered pair of species: the DPD interaction, and the centre-to-centre offset
/// R_i + R_j that turns r into the surface distance s = r − R_i − R_j.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairEntry {
    pub dpd: Dpd,
    pub offset: f64,
    /// (offset + cutoff)², the squared centre-to-centre range.
    pub range2: f64,
}

impl PairEntry {
    /// `if second { b } else { a }`, field by field on the values: in a vectorised loop this is one blend per
    /// parameter, where a select of the whole entry is compiled as a select of its address and a load per lane.
    #[inline(always)]
    pub fn select(second: bool, a: PairEntry, b: PairEntry) -> PairEntry {
        let pick = |x: f64, y: f64| if second { y } else { x };
        PairEntry {
            dpd: Dpd {
                a: pick(a.dpd.a, b.dpd.a),
                gamma: pick(a.dpd.gamma, b.dpd.gamma),
                sigma: pick(a.dpd.sigma, b.dpd.sigma),
                cutoff: pick(a.dpd.cutoff, b.dpd.cutoff),
                inv_cutoff: pick(a.dpd.inv_cutoff, b.dpd.inv_cutoff),
            },
            offset: pick(a.offset, b.offset),
            range2: pick(a.range2, b.range2),
        }
    }
}

/// What undeclared species pairs get: no force, and a range no distance is below.
const INERT: PairEntry = PairEntry {
    dpd: Dpd {
        a: 0.0,
        gamma: 0.0,
        sigma: 0.0,
        cutoff: 1.0,
        inv_cutoff: 1.0,
    },
    offset: 0.0,
    range2: -1.0,
};

/// The species-pair table: entry (a, b) is `None` where the scene declares no interaction between a and b, and
/// such pairs are skipped after one lookup. The table is symmetric by construction.
#[derive(Clone, Debug, PartialEq)]
pub struct PairTable {
    species: usize,
    entries: Vec<Option<PairEntry>>,
    /// The same entries with undeclared pairs inert, so that a kernel's lookup is a plain load.
    dense: Vec<PairEntry>,
}

impl PairTable {
    pub fn new(species: usize) -> Self {
        Self {
            species,
            entries: vec![None; species * species],
            dense: vec![INERT; species * species],
        }
    }

    pub fn species(&self) -> usize {
        self.species
    }

    /// Declares `dpd` between species `a` and `b` (both orders), whose radii sum to `offset`.
    pub fn set_dpd(&mut self, a: usize, b: usize, dpd: Dpd, offset: f64) {
        let entry = PairEntry {
            dpd,
            offset,
            range2: (offset + dpd.cutoff).powi(2),
        };
        for t in [a * self.species + b, b * self.species + a] {
            self.entries[t] = Some(entry);
            self.dense[t] = entry;
        }
    }

    /// The declared interaction between species `a` and `b`, if any.
    pub fn entry(&self, a: usize, b: usize) -> Option<PairEntry> {
        self.entries[a * self.species + b]
    }

    /// The pair type of species `a` and `b`: an index for [`PairTable::entry_of_type`]. Species beyond the
    /// table map to its last type rather than out of it, so that a lookup never needs a bounds check.
    #[inline(always)]
    pub fn pair_type(&self, a: u16, b: u16) -> u32 {
        (a as u32 * self.species as u32 + b as u32).min(self.last_type())
    }

    /// The largest pair type, which [`PairTable::pair_type`] clamps to.
    #[inline(always)]
    pub(crate) fn last_type(&self) -> u32 {
        self.dense.len() as u32 - 1
    }

    /// The entry of a pair type (from [`PairTable::pair_type`]); inert (zero force, never in range) where none is
    /// declared, so that kernels need no branch on the lookup.
    #[inline(always)]
    pub fn entry_of_type(&self, t: u32) -> PairEntry {
        debug_assert!((t as usize) < self.dense.len());
        // SAFETY: pair types come from `pair_type`, which clamps them below `dense.len()`.
        unsafe { *self.dense.get_unchecked(t as usize) }
    }

    /// The entry when the table has a single species (so exactly one possible pair), for the kernels' fast path.
    pub fn single_entry(&self) -> Option<PairEntry> {
        if self.species == 1 {
            self.entries[0]
        } else {
            None
        }
    }

    /// The same table with the dissipative and random parts of every interaction removed: what the force kernel
    /// computes under the splitting integrator, whose friction step does the rest ([`PairTable::friction`]).
    pub fn conservative(&self) -> Self {
        let strip = |e: &mut PairEntry| {
            e.dpd.gamma = 0.0;
            e.dpd.sigma = 0.0;
        };
        let mut t = self.clone();
        t.entries.iter_mut().flatten().for_each(strip);
        t.dense.iter_mut().for_each(strip);
        t
    }

    /// The DPD friction between species `a` and `b` at squared centre distance `r2`: ζ = γ·w(s)², kT = σ²/(2γ);
    /// None out of range or where nothing is declared.
    #[inline]
    pub fn friction(&self, a: usize, b: usize, r2: f64) -> Option<PairFriction> {
        let e = self.entries[a * self.species + b]?;
        if r2 >= e.range2 || e.dpd.gamma <= 0.0 {
            return None;
        }
        let w = 1.0 - (r2.sqrt() - e.offset) * e.dpd.inv_cutoff;
        Some(PairFriction {
            zeta: e.dpd.gamma * w * w,
            kt: e.dpd.sigma * e.dpd.sigma / (2.0 * e.dpd.gamma),
        })
    }

    /// The largest centre-to-centre range of any declared interaction: the neighbour list's cutoff.
    pub fn max_range(&self) -> f64 {
        self.entries
            .iter()
            .flatten()
            .map(|e| e.range2.sqrt())
            .fold(0.0, f64::max)
    }
}
