//! Pair lists for finite-size particles (colloids).
//!
//! A colloid of radius R reaches R + r_c to a point particle and 2R + h_c to another colloid, two to three times
//! the points' range. One list at the longest range would hold some 27 times the candidates the point pairs need,
//! so the finite-size particles get lists of their own, built right after the point list from the same sorted
//! particles (and so on the same rebuild trigger; see [`crate::NeighborList::with_extended`]):
//!
//! - `with_points`: in the row of each finite-size particle, the point particles within its reach, found by a
//!   stencil of point-list cells wide enough for that reach;
//! - `between`: pairs of finite-size particles, found through a coarse cell grid of their own (cells at least
//!   their longest reach wide), under the minimum image.
//!
//! Both are half lists of [`PairSlots`] over all particles, so the force kernels and their gathers treat them like
//! the point list.

use rayon::prelude::*;

use crate::counting::counting_sort;
use crate::neighbor::{Reach, Row, compact_within_reach};
use crate::{AXES, CellGrid, GeometryError, PairSlots, Particles, SimBox};

#[derive(Clone, Debug)]
pub struct ExtendedLists {
    /// Per species, its radius (0 for point particles).
    radius: Vec<f64>,
    /// Per species pair `a·n + b`, the centre-to-centre range of the interactions between them (0: none).
    range: Vec<f64>,
    skin: f64,
    lengths: [f64; 3],
    /// Cells of the point grid to each side that the `with_points` search visits, per axis.
    stencil: [usize; 3],
    with_points: PairSlots,
    between: PairSlots,
}

impl ExtendedLists {
    /// Lists for species of the given radii, where `range[a·n + b]` is the centre-to-centre range of what acts
    /// between species a and b (0 where nothing does), for the point list `point_cutoff + skin` wide.
    ///
    /// Fails when the box is too small: a finite-size pair must be found under one periodic image only, so its
    /// range plus the skin must be below half of every box length.
    pub fn new(
        simbox: &SimBox,
        radius: Vec<f64>,
        range: Vec<f64>,
        point_cutoff: f64,
        skin: f64,
    ) -> Result<Self, GeometryError> {
        let stencil = Self::stencil(simbox, &radius, &range, point_cutoff, skin)?;
        Ok(Self {
            radius,
            range,
            skin,
            lengths: simbox.lengths(),
            stencil,
            with_points: PairSlots::empty(simbox),
            between: PairSlots::empty(simbox),
        })
    }

    /// The cells around a finite-size particle's cell that its point neighbours can be in, or why the box is
    /// too small for the longest colloid range; allocates nothing (a scene's validation calls it for a box of
    /// any size).
    pub fn stencil(
        simbox: &SimBox,
        radius: &[f64],
        range: &[f64],
        point_cutoff: f64,
        skin: f64,
    ) -> Result<[usize; 3], GeometryError> {
        let n = radius.len();
        assert_eq!(range.len(), n * n, "one range per species pair");
        let lengths = simbox.lengths();
        let longest = range.iter().copied().fold(0.0, f64::max) + skin;
        // The `with_points` stencil needs only the reach of colloid–point pairs.
        let to_points = (0..n * n)
            .filter(|&t| (radius[t / n] > 0.0) != (radius[t % n] > 0.0))
            .map(|t| range[t])
            .fold(0.0, f64::max)
            + skin;
        let dims = CellGrid::dims_for(simbox, point_cutoff + skin)?;
        let widths = CellGrid::widths_for(simbox, dims);
        let mut stencil = [0; 3];
        for a in 0..3 {
            if longest >= 0.5 * lengths[a] {
                return Err(GeometryError::TooSmallForColloids {
                    axis: AXES[a],
                    length: lengths[a],
                    needed: 2.0 * longest,
                });
            }
            // The cells within reach of any point of the centre cell.
            stencil[a] = (to_points / widths[a]).ceil() as usize;
            if 2 * stencil[a] + 1 > dims[a] {
                return Err(GeometryError::TooSmallForColloids {
                    axis: AXES[a],
                    length: lengths[a],
                    needed: (2 * stencil[a] + 1) as f64 * (point_cutoff + skin),
                });
            }
        }
        Ok(stencil)
    }

    pub fn radii(&self) -> &[f64] {
        &self.radius
    }

    /// The species pairs (finite-size a, point b) that [`ExtendedLists::with_points`] can hold: those with
    /// something in range between them.
    pub fn point_pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        let n = self.radius.len();
        (0..n * n)
            .map(move |t| (t / n, t % n))
            .filter(move |&(a, b)| {
                self.radius[a] > 0.0 && self.radius[b] == 0.0 && self.range[a * n + b] > 0.0
            })
    }

    /// Finite-size particles (rows) with the point particles in their reach.
    pub fn with_points(&self) -> &PairSlots {
        &self.with_points
    }

    /// Pairs of finite-size particles.
    pub fn between(&self) -> &PairSlots {
        &self.between
    }

    /// Builds both lists from `p`, wrapped and sorted by the point list's `grid`.
    pub(crate) fn build(&mut self, p: &Particles, grid: &CellGrid, shifts: &[[f64; 3]; 27]) {
        let finite: Vec<u32> = (0..p.len() as u32)
            .filter(|&i| self.radius[p.species[i as usize] as usize] > 0.0)
            .collect();
        let rows = self.rows_with_points(p, grid, shifts, &finite);
        self.with_points.set_rows(p.len(), &rows);
        let rows = self.rows_between(p, &finite);
        self.between.set_rows(p.len(), &rows);
    }

    /// The squared reach (range plus skin) of a pair of species si and sj, or −1 where nothing acts between them
    /// (no distance is below it).
    fn pair_reach2(&self, si: u16, sj: u16) -> f64 {
        let r = self.range[si as usize * self.radius.len() + sj as usize];
        if r > 0.0 {
            (r + self.skin).powi(2)
        } else {
            -1.0
        }
    }

    /// The rows of [`ExtendedLists::with_points`]: for each finite-size particle (`finite`, in increasing index),
    /// the point particles within its reach, found through the point list's `grid`.
    #[inline(never)]
    fn rows_with_points(
        &self,
        p: &Particles,
        grid: &CellGrid,
        shifts: &[[f64; 3]; 27],
        finite: &[u32],
    ) -> Vec<Row> {
        let species = self.radius.len();
        let [x, y, z] = &p.pos;
        let dims = grid.dims().map(|d| d as isize);
        let stencil = self.stencil.map(|s| s as isize);
        let widths = grid.cell_widths();
        let reach_of = |si: u16| -> f64 {
            (0..species)
                .filter(|&sj| self.radius[sj] == 0.0)
                .map(|sj| self.range[si as usize * species + sj])
                .fold(0.0, f64::max)
                + self.skin
        };
        // Per species pair, the squared reach of a colloid row to a point neighbour (−1: never, which leaves out
        // the finite-size neighbours without a test of their own).
        let to_point2: Vec<f64> = (0..species * species)
            .map(|t| {
                if self.radius[t % species] > 0.0 {
                    -1.0
                } else {
                    self.pair_reach2(t as u16 / species as u16, (t % species) as u16)
                }
            })
            .collect();
        // With at most 8 species, each particle's species as one bit: the compaction's role mask then leaves
        // out, in its vector test, the candidates a colloid does not reach at its longest reach (the colloids
        // themselves, which sit in the same grid, and wall points without colloid–wall DPD), so that no second
        // pass over the kept ones is needed where every species reached is reached that far.
        let bits: Option<Vec<u8>> =
            (species <= 8).then(|| p.species.iter().map(|&s| 1u8 << s).collect());
        let rows: Vec<Row> = finite
            .par_iter()
            .with_min_len(16)
            .map(|&i| {
                let iu = i as usize;
                let si = p.species[iu];
                let r = [x[iu], y[iu], z[iu]];
                let c = grid.coords_of(r);
                // The colloid's offset inside its own cell, to skip stencil cells wholly out of reach.
                let inside: [f64; 3] = std::array::from_fn(|a| r[a] - c[a] as f64 * widths[a]);
                let gap = |a: usize, d: isize| -> f64 {
                    match d.cmp(&0) {
                        std::cmp::Ordering::Greater => d as f64 * widths[a] - inside[a],
                        std::cmp::Ordering::Less => inside[a] + (-d - 1) as f64 * widths[a],
                        std::cmp::Ordering::Equal => 0.0,
                    }
                };
                // A neighbour cell index along one axis and its image shift: past the high face the
                // neighbour's image is x_j + L, so r_i − r_j gains −L (shift 0); below the low face +L (2).
                let wrap = |a: usize, d: isize| -> (usize, usize) {
                    let raw = c[a] as isize + d;
                    if raw < 0 {
                        ((raw + dims[a]) as usize, 2)
                    } else if raw >= dims[a] {
                        ((raw - dims[a]) as usize, 0)
                    } else {
                        (raw as usize, 1)
                    }
                };
                let reach = reach_of(si);
                let reach2 = reach * reach;
                let to_point2 = &to_point2[si as usize * species..(si as usize + 1) * species];
                // The stencil as stretches of consecutive particles (one per z interval of a column and image
                // shift), each with its image code.
                let mut stretches: Vec<(std::ops::Range<usize>, u8)> = Vec::with_capacity(64);
                for dx in -stencil[0]..=stencil[0] {
                    let gx = gap(0, dx).max(0.0).powi(2);
                    let (cx, sx) = wrap(0, dx);
                    for dy in -stencil[1]..=stencil[1] {
                        let gy = gx + gap(1, dy).max(0.0).powi(2);
                        if gy >= reach2 {
                            continue;
                        }
                        let (cy, sy) = wrap(1, dy);
                        // The z cells within reach form one interval of dz, the gap growing with |dz|: solved
                        // for its ends (dz·w − inside < s above, inside + (−dz − 1)·w < s below, with s the reach
                        // left after x and y), widened by a rounding's margin, as cells visited in excess only
                        // add candidates the distance test drops. One to three stretches of consecutive cells,
                        // one per image shift.
                        let (left, w, iz) = ((reach2 - gy).sqrt(), widths[2], inside[2]);
                        let hi = (((left + iz) / w + 1e-9).floor() as isize).min(stencil[2]);
                        let lo =
                            (-(((left - iz) / w + 1.0 + 1e-9).floor() as isize)).max(-stencil[2]);
                        let mut dz = lo;
                        while dz <= hi {
                            let (first, sz) = wrap(2, dz);
                            let mut end = dz;
                            while end < hi && wrap(2, end + 1).1 == sz {
                                end += 1;
                            }
                            let last = wrap(2, end).0;
                            let code = (sx * 9 + sy * 3 + sz) as u8;
                            let range = grid.span_members(
                                grid.index([cx, cy, first]),
                                grid.index([cx, cy, last]),
                            );
                            if !range.is_empty() {
                                stretches.push((range, code));
                            }
                            dz = end + 1;
                        }
                    }
                }
                // The stretches are disjoint ranges of the sorted particles: taken in order of their first index,
                // their compacted candidates come out in increasing neighbour index (the slot order the gather's
                // memory access wants) with no sort of the slots.
                stretches.sort_unstable_by_key(|(range, _)| range.start);
                let candidates: usize = stretches.iter().map(|(range, _)| range.len()).sum();
                // Room for every candidate plus the 3 a block of four may write past the last kept.
                let (mut nbrs, mut codes) = (vec![0u32; candidates + 3], vec![0u8; candidates + 3]);
                // The species this colloid reaches as far as its longest reach. Where every species it reaches
                // is reached that far (the paper's scenes: the solvent alone, or solvent and wall points), the
                // compaction's role test leaves out the rest (the colloids themselves, which sit in the same
                // grid, and wall points without colloid–wall DPD); otherwise the candidates all pass and a second
                // pass tests each at its own species' reach.
                let farthest = (0..species)
                    .filter(|&sj| to_point2[sj] == reach2)
                    .fold(0u8, |m, sj| m | 1u8.wrapping_shl(sj as u32));
                let nearer = (0..species).any(|sj| to_point2[sj] > 0.0 && to_point2[sj] != reach2);
                let bits = bits.as_ref().filter(|_| !nearer);
                let mut found = 0;
                for (range, code) in stretches {
                    let sh = shifts[code as usize];
                    let at = [r[0] + sh[0], r[1] + sh[1], r[2] + sh[2]];
                    let run = [&x[range.clone()], &y[range.clone()], &z[range.clone()]];
                    let mask = bits.map(|b| (&b[range.clone()], !farthest));
                    let reach = Reach {
                        reach2,
                        first: range.start as u32,
                        code,
                    };
                    found =
                        compact_within_reach(at, run, mask, reach, (&mut nbrs, &mut codes), found);
                }
                nbrs.truncate(found);
                codes.truncate(found);
                // The second pass: each candidate at its own species' reach, those reached not at all dropped.
                if bits.is_none() {
                    let mut kept = 0;
                    for k in 0..nbrs.len() {
                        let (j, code) = (nbrs[k] as usize, codes[k]);
                        let own = to_point2[p.species[j] as usize];
                        let keep = own == reach2 || {
                            let sh = shifts[code as usize];
                            let d = [0, 1, 2].map(|a| (r[a] + sh[a]) - [x, y, z][a][j]);
                            (d[0] * d[0] + d[1] * d[1]) + d[2] * d[2] < own
                        };
                        nbrs[kept] = nbrs[k];
                        codes[kept] = code;
                        kept += keep as usize;
                    }
                    nbrs.truncate(kept);
                    codes.truncate(kept);
                }
                (i, nbrs, codes)
            })
            .collect();
        rows
    }

    /// The rows of [`ExtendedLists::between`]: for each finite-size particle, the finite-size ones after it within
    /// reach, under the minimum image.
    #[inline(never)]
    fn rows_between(&self, p: &Particles, finite: &[u32]) -> Vec<Row> {
        let [x, y, z] = &p.pos;
        // Colloid pairs: the colloids binned into cells at least their longest pair reach wide, each colloid
        // tested against the colloids after it (in storage order) in its own and the 26 neighbouring cells.
        let l = self.lengths;
        let longest = self.range.iter().copied().fold(0.0, f64::max) + self.skin;
        let n: [usize; 3] = std::array::from_fn(|a| ((l[a] / longest).floor() as usize).max(1));
        let cell_of = |k: usize| -> [usize; 3] {
            std::array::from_fn(|a| {
                (([x, y, z][a][k].rem_euclid(l[a]) / l[a] * n[a] as f64) as usize).min(n[a] - 1)
            })
        };
        let flat = |c: [usize; 3]| (c[0] * n[1] + c[1]) * n[2] + c[2];
        // The cells as one array in cell order, each cell's colloids in increasing index (`finite` is), with
        // their positions beside them: a colloid's candidates after it are a tail of each cell, found by a
        // binary search instead of a test per candidate.
        let cells: Vec<[usize; 3]> = finite.iter().map(|&i| cell_of(i as usize)).collect();
        let keys: Vec<u32> = cells.iter().map(|&c| flat(c) as u32).collect();
        let (mut start, mut order) = (Vec::new(), Vec::new());
        counting_sort(&keys, n[0] * n[1] * n[2], &mut start, &mut order);
        let members: Vec<(u32, [f64; 3])> = order
            .iter()
            .map(|&t| {
                let i = finite[t as usize];
                let iu = i as usize;
                (i, [x[iu], y[iu], z[iu]])
            })
            .collect();
        // Per species pair, the squared reach (−1: nothing acts), looked up per candidate.
        let species = self.radius.len();
        let reach2: Vec<f64> = (0..species * species)
            .map(|t| self.pair_reach2((t / species) as u16, (t % species) as u16))
            .collect();
        let rows: Vec<Row> = finite
            .par_iter()
            .zip(cells.par_iter())
            .with_min_len(16)
            .map(|(&i, &c)| {
                let iu = i as usize;
                let si = p.species[iu];
                let reach2 = &reach2[si as usize * species..][..species];
                let at = [x[iu], y[iu], z[iu]];
                // The cells c − 1, c, c + 1 along each axis (periodic), each once: an axis of fewer than three
                // cells has fewer distinct neighbours.
                let near: [([usize; 3], usize); 3] = std::array::from_fn(|a| {
                    let mut v = [0; 3];
                    let mut len = 0;
                    for d in 0..3 {
                        let cell = (c[a] + n[a] + d - 1) % n[a];
                        if !v[..len].contains(&cell) {
                            v[len] = cell;
                            len += 1;
                        }
                    }
                    (v, len)
                });
                let mut row = Vec::new();
                for &cx in &near[0].0[..near[0].1] {
                    for &cy in &near[1].0[..near[1].1] {
                        for &cz in &near[2].0[..near[2].1] {
                            let k = flat([cx, cy, cz]);
                            let cell = &members[start[k] as usize..start[k + 1] as usize];
                            let after = cell.partition_point(|&(j, _)| j <= i);
                            for &(j, pos) in &cell[after..] {
                                let mut d2 = 0.0;
                                let mut s = [1usize; 3];
                                for a in 0..3 {
                                    let mut d = at[a] - pos[a];
                                    if d > 0.5 * l[a] {
                                        d -= l[a];
                                        s[a] = 0;
                                    } else if d < -0.5 * l[a] {
                                        d += l[a];
                                        s[a] = 2;
                                    }
                                    d2 += d * d;
                                }
                                if d2 < reach2[p.species[j as usize] as usize] {
                                    row.push((j, (s[0] * 9 + s[1] * 3 + s[2]) as u8));
                                }
                            }
                        }
                    }
                }
                row.sort_unstable();
                let (nbrs, codes) = row.into_iter().unzip();
                (i, nbrs, codes)
            })
            .collect();
        rows
    }
}
