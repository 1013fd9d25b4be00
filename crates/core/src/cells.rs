use crate::counting::counting_sort;
use crate::{AXES, GeometryError, Particles, SimBox};

/// A regular grid of cells at least `min_size` wide along each axis, with particles binned by a counting sort.
///
/// Cells are numbered `(ix·ny + iy)·nz + iz`. After [`CellGrid::bin`] the particles of cell `c` are the index range
/// `cell_start[c]..cell_start[c + 1]` of the sorted order.
#[derive(Clone, Debug)]
pub struct CellGrid {
    n: [usize; 3],
    /// Per cell, its own cell and 13 forward neighbours merged into runs of consecutive cell indices that share
    /// an image code: `runs[run_start[c]..run_start[c + 1]]`, the cell itself opening the first run.
    run_start: Vec<u32>,
    runs: Vec<CellRun>,
    inv_size: [f64; 3],
    cell_start: Vec<u32>,
}

/// The image code of no shift (see `NeighborList::shift`).
pub(crate) const CENTRE: u8 = 13;

/// Consecutive cells `start..end` whose particles are all seen under one image code.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CellRun {
    pub start: u32,
    pub end: u32,
    pub code: u8,
}

/// The 13 "forward" neighbour offsets: with the cell itself they cover every unordered pair of adjacent cells once.
const FORWARD: [[i32; 3]; 13] = {
    let mut out = [[0; 3]; 13];
    let mut k = 0;
    let mut dx = -1;
    while dx <= 1 {
        let mut dy = -1;
        while dy <= 1 {
            let mut dz = -1;
            while dz <= 1 {
                if dx > 0 || (dx == 0 && (dy > 0 || (dy == 0 && dz > 0))) {
                    out[k] = [dx, dy, dz];
                    k += 1;
                }
                dz += 1;
            }
            dy += 1;
        }
        dx += 1;
    }
    out
};

impl CellGrid {
    /// The cells per axis of a grid of cells at least `min_size` wide over `simbox`, without building it
    /// (what a scene's validation needs to know, for a box of any size).
    pub fn dims_for(simbox: &SimBox, min_size: f64) -> Result<[usize; 3], GeometryError> {
        let l = simbox.lengths();
        let mut n = [0usize; 3];
        for a in 0..3 {
            let cells = (l[a] / min_size).floor();
            if cells < 3.0 {
                return Err(GeometryError::BoxTooSmall {
                    axis: AXES[a],
                    length: l[a],
                    needed: 3.0 * min_size,
                });
            }
            n[a] = cells as usize;
        }
        Ok(n)
    }

    /// The widths of the cells of [`CellGrid::dims_for`] (as [`CellGrid::cell_widths`] gives them).
    pub fn widths_for(simbox: &SimBox, dims: [usize; 3]) -> [f64; 3] {
        let l = simbox.lengths();
        [0, 1, 2].map(|a| 1.0 / (dims[a] as f64 / l[a]))
    }

    /// A grid for `simbox` whose cells are at least `min_size` wide. At least three cells per axis are needed so
    /// that the 13 forward neighbours of a cell are distinct cells and no pair is seen twice.
    pub fn new(simbox: &SimBox, min_size: f64) -> Result<Self, GeometryError> {
        let l = simbox.lengths();
        let n = Self::dims_for(simbox, min_size)?;
        let inv_size = [0, 1, 2].map(|a| n[a] as f64 / l[a]);
        let mut grid = Self {
            n,
            run_start: Vec::new(),
            runs: Vec::new(),
            inv_size,
            cell_start: Vec::new(),
        };
        grid.run_start.push(0);
        for c in 0..grid.len() {
            let mut cells: Vec<(usize, u8)> = grid.forward_neighbors(c).to_vec();
            cells.push((c, CENTRE));
            cells.sort_unstable();
            let first = grid.runs.len();
            for (cell, code) in cells {
                let open = grid.runs.len() > first;
                match grid.runs.last_mut() {
                    Some(run) if open && run.end as usize == cell && run.code == code => {
                        run.end += 1
                    }
                    _ => grid.runs.push(CellRun {
                        start: cell as u32,
                        end: cell as u32 + 1,
                        code,
                    }),
                }
            }
            // The cell's own run must come first (a pair search starts it after the particle itself).
            let own = (first..grid.runs.len()).find(|&r| grid.runs[r].start as usize == c);
            let own = own.expect(
                "a cell opens one of its runs: no forward neighbour precedes it with its code",
            );
            grid.runs.swap(first, own);
            grid.run_start.push(grid.runs.len() as u32);
        }
        Ok(grid)
    }

    pub fn dims(&self) -> [usize; 3] {
        self.n
    }

    pub fn len(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    #[inline]
    fn coord(&self, x: f64, a: usize) -> usize {
        // Positions are wrapped into [0, L); the min() guards x·(n/L) rounding up to n.
        ((x * self.inv_size[a]) as usize).min(self.n[a] - 1)
    }

    /// The cell coordinates (ix, iy, iz) of a wrapped position.
    #[inline]
    pub fn coords_of(&self, r: [f64; 3]) -> [usize; 3] {
        [0, 1, 2].map(|a| self.coord(r[a], a))
    }

    /// The cell numbered by coordinates (ix, iy, iz).
    #[inline]
    pub fn index(&self, c: [usize; 3]) -> usize {
        (c[0] * self.n[1] + c[1]) * self.n[2] + c[2]
    }

    /// The widths of a cell along x, y and z.
    pub fn cell_widths(&self) -> [f64; 3] {
        self.inv_size.map(|v| 1.0 / v)
    }

    #[inline]
    pub fn cell_of(&self, x: f64, y: f64, z: f64) -> usize {
        (self.coord(x, 0) * self.n[1] + self.coord(y, 1)) * self.n[2] + self.coord(z, 2)
    }

    /// Bins the particles; returns the order by (cell, id) (old index of each new slot) and records where each
    /// cell's particles start in that order.
    pub fn bin(&mut self, p: &Particles) -> Vec<u32> {
        let ncell = self.len();
        let cells: Vec<u32> = (0..p.len())
            .map(|i| self.cell_of(p.pos[0][i], p.pos[1][i], p.pos[2][i]) as u32)
            .collect();
        let (mut start, mut order) = (Vec::new(), Vec::new());
        counting_sort(&cells, ncell, &mut start, &mut order);
        // Within a cell, order by id: the sorted order (and so every sum over the list) then depends only on the
        // positions and ids, not on the order the particles came in, so a state restored in id order continues
        // bit for bit.
        for c in 0..ncell {
            order[start[c] as usize..start[c + 1] as usize]
                .sort_unstable_by_key(|&k| p.id[k as usize]);
        }
        self.cell_start = start;
        order
    }

    /// The sorted-index range of the particles in `cell` (valid after [`CellGrid::bin`]).
    #[inline]
    pub fn members(&self, cell: usize) -> std::ops::Range<usize> {
        self.cell_start[cell] as usize..self.cell_start[cell + 1] as usize
    }

    /// The sorted-index range of the particles in the cells `first..=last` (consecutive cell indices, such as a
    /// stretch of one column along z).
    #[inline]
    pub fn span_members(&self, first: usize, last: usize) -> std::ops::Range<usize> {
        self.cell_start[first] as usize..self.cell_start[last + 1] as usize
    }

    /// The cell and its forward neighbours as runs of consecutive cells with one image code each (about 5 runs
    /// instead of 14 cells where no face is crossed), the cell itself opening the first.
    #[inline]
    pub fn runs(&self, cell: usize) -> &[CellRun] {
        &self.runs[self.run_start[cell] as usize..self.run_start[cell + 1] as usize]
    }

    /// The sorted-index range of the particles in a run of cells.
    #[inline]
    pub fn run_members(&self, run: &CellRun) -> std::ops::Range<usize> {
        self.cell_start[run.start as usize] as usize..self.cell_start[run.end as usize] as usize
    }

    /// The cell's 13 forward neighbours, with periodic wrap-around, each with the image code of the shift that
    /// brings a particle of the neighbour cell next to this one (see `NeighborList::shift`). The pair search uses
    /// them merged into [`CellGrid::runs`], made once when the grid is.
    pub fn forward_neighbors(&self, cell: usize) -> [(usize, u8); 13] {
        let [nx, ny, nz] = self.n.map(|v| v as i32);
        let iz = cell as i32 % nz;
        let iy = (cell as i32 / nz) % ny;
        let ix = cell as i32 / (ny * nz);
        // A neighbour cell reached by wrapping past the low face lies at the far end of the box: its particles'
        // image next to this cell is x_j − L, so the separation x_i − x_j gains +L (s = +1); past the high face, −L.
        let image = |i: i32, n: i32| -> (i32, i32) {
            if i < 0 {
                (i + n, 1)
            } else if i >= n {
                (i - n, -1)
            } else {
                (i, 0)
            }
        };
        FORWARD.map(|[dx, dy, dz]| {
            let (jx, sx) = image(ix + dx, nx);
            let (jy, sy) = image(iy + dy, ny);
            let (jz, sz) = image(iz + dz, nz);
            (
                ((jx * ny + jy) * nz + jz) as usize,
                ((sx + 1) * 9 + (sy + 1) * 3 + (sz + 1)) as u8,
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_stencil_and_its_mirror_cover_all_26_neighbours_once() {
        let mut all: Vec<[i32; 3]> = FORWARD.to_vec();
        all.extend(FORWARD.iter().map(|o| o.map(|v| -v)));
        all.sort();
        all.dedup();
        assert_eq!(all.len(), 26);
        assert!(!all.contains(&[0, 0, 0]));
    }

    #[test]
    fn forward_neighbours_are_distinct_with_three_cells() {
        let b = SimBox::new([3.0, 3.0, 3.0]).unwrap();
        let g = CellGrid::new(&b, 1.0).unwrap();
        for c in 0..g.len() {
            let mut nb: Vec<usize> = g.forward_neighbors(c).iter().map(|n| n.0).collect();
            nb.push(c);
            nb.sort();
            nb.dedup();
            assert_eq!(nb.len(), 14);
        }
    }

    #[test]
    fn runs_cover_the_cell_and_its_forward_neighbours_once() {
        for lengths in [[3.0, 3.0, 3.0], [5.0, 4.0, 7.0], [12.0, 50.0, 12.0]] {
            let b = SimBox::new(lengths).unwrap();
            let g = CellGrid::new(&b, 1.0).unwrap();
            for c in 0..g.len() {
                let mut from_runs: Vec<(usize, u8)> = Vec::new();
                for run in g.runs(c) {
                    from_runs.extend((run.start..run.end).map(|k| (k as usize, run.code)));
                }
                assert_eq!(
                    g.runs(c)[0].start as usize,
                    c,
                    "own cell opens the first run"
                );
                let mut expected = g.forward_neighbors(c).to_vec();
                expected.push((c, CENTRE));
                expected.sort_unstable();
                from_runs.sort_unstable();
                assert_eq!(from_runs, expected);
            }
        }
    }

    #[test]
    fn too_small_box_is_an_error() {
        let b = SimBox::new([12.0, 3.5, 12.0]).unwrap();
        assert!(matches!(
            CellGrid::new(&b, 1.3),
            Err(GeometryError::BoxTooSmall { axis: 'y', .. })
        ));
    }
}
