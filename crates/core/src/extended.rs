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
        let species = self.radius.len();
        let finite: Vec<u32> = (0..p.len() as u32)
            .filter(|&i| self.radius[p.species[i as usize] as usize] > 0.0)
            .collect();
        let [x, y, z] = &p.pos;
        let pair_reach2 = |si: u16, sj: u16| {
            let r = self.range[si as usize * species + sj as usize];
            if r > 0.0 {
                (r + self.skin).powi(2)
            } else {
                -1.0
            }
        };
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
                    pair_reach2(t as u16 / species as u16, (t % species) as u16)
                }
            })
            .collect();
        let rows: Vec<(u32, Vec<(u32, u8)>)> = finite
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
                let mut row = Vec::new();
                for dx in -stencil[0]..=stencil[0] {
                    let gx = gap(0, dx).max(0.0).powi(2);
                    let (cx, sx) = wrap(0, dx);
                    for dy in -stencil[1]..=stencil[1] {
                        let gy = gx + gap(1, dy).max(0.0).powi(2);
                        if gy >= reach2 {
                            continue;
                        }
                        let (cy, sy) = wrap(1, dy);
                        // The z cells within reach form one interval of dz (the gap grows with |dz|), which is
                        // one to three stretches of consecutive cells, one per image shift.
                        let within = |dz: isize| gy + gap(2, dz).max(0.0).powi(2) < reach2;
                        let Some(lo) = (-stencil[2]..=stencil[2]).find(|&dz| within(dz)) else {
                            continue;
                        };
                        let hi = (lo..=stencil[2]).rev().find(|&dz| within(dz)).unwrap_or(lo);
                        let mut dz = lo;
                        while dz <= hi {
                            let (first, sz) = wrap(2, dz);
                            let mut end = dz;
                            while end < hi && wrap(2, end + 1).1 == sz {
                                end += 1;
                            }
                            let last = wrap(2, end).0;
                            let code = (sx * 9 + sy * 3 + sz) as u8;
                            let sh = shifts[code as usize];
                            let range = grid.span_members(
                                grid.index([cx, cy, first]),
                                grid.index([cx, cy, last]),
                            );
                            let start = range.start;
                            let (xr, yr, zr, sr) = (
                                &x[range.clone()],
                                &y[range.clone()],
                                &z[range.clone()],
                                &p.species[range],
                            );
                            for (t, (((xj, yj), zj), &sj)) in
                                xr.iter().zip(yr).zip(zr).zip(sr).enumerate()
                            {
                                let d2 = (r[0] - xj + sh[0]).powi(2)
                                    + (r[1] - yj + sh[1]).powi(2)
                                    + (r[2] - zj + sh[2]).powi(2);
                                if d2 < to_point2[sj as usize] {
                                    row.push(((start + t) as u32, code));
                                }
                            }
                            dz = end + 1;
                        }
                    }
                }
                // Slot order by neighbour index, for the gather's memory access.
                row.sort_unstable();
                (i, row)
            })
            .collect();
        self.with_points.set_rows(p.len(), &rows);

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
        let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); n[0] * n[1] * n[2]];
        let flat = |c: [usize; 3]| (c[0] * n[1] + c[1]) * n[2] + c[2];
        for &i in &finite {
            buckets[flat(cell_of(i as usize))].push(i);
        }
        let rows: Vec<(u32, Vec<(u32, u8)>)> = finite
            .par_iter()
            .with_min_len(16)
            .map(|&i| {
                let iu = i as usize;
                let si = p.species[iu];
                let c = cell_of(iu);
                let mut cells: Vec<usize> = Vec::with_capacity(27);
                for dx in -1isize..=1 {
                    for dy in -1isize..=1 {
                        for dz in -1isize..=1 {
                            let d = [dx, dy, dz];
                            let k = flat(std::array::from_fn(|a| {
                                (c[a] as isize + d[a]).rem_euclid(n[a] as isize) as usize
                            }));
                            // Fewer than three cells along an axis visit one cell more than once.
                            if !cells.contains(&k) {
                                cells.push(k);
                            }
                        }
                    }
                }
                let mut row = Vec::new();
                for &k in &cells {
                    for &j in &buckets[k] {
                        if j <= i {
                            continue;
                        }
                        let ju = j as usize;
                        let mut d2 = 0.0;
                        let mut s = [1usize; 3];
                        for (a, pos) in [x, y, z].into_iter().enumerate() {
                            let mut d = pos[iu] - pos[ju];
                            if d > 0.5 * l[a] {
                                d -= l[a];
                                s[a] = 0;
                            } else if d < -0.5 * l[a] {
                                d += l[a];
                                s[a] = 2;
                            }
                            d2 += d * d;
                        }
                        if d2 < pair_reach2(si, p.species[ju]) {
                            row.push((j, (s[0] * 9 + s[1] * 3 + s[2]) as u8));
                        }
                    }
                }
                row.sort_unstable();
                (i, row)
            })
            .collect();
        self.between.set_rows(p.len(), &rows);
    }
}
