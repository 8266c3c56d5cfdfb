//! Neighbour search: a cell grid with cells at least one interaction range wide, grains sorted by
//! cell (so neighbours sit close in memory), and a half Verlet list with a skin, rebuilt when the
//! largest displacement since the last build could have brought a new pair into contact.
//!
//! The list is in compressed rows: pairs (i, j) with i < j, grouped by i and ascending in j, plus
//! the transpose (for each j, the pairs in which it is the second grain). The force pass writes
//! one result per pair, and each grain then gathers its row and its transpose row in a fixed
//! order: the sums do not depend on how many threads ran the pass.

use crate::math::V3;

/// Uniform grid over a box; linear cell index (z * ny + y) * nx + x.
#[derive(Clone, Debug, Default)]
pub struct Grid {
    pub origin: V3,
    pub size: f64,
    pub dims: [usize; 3],
}

impl Grid {
    /// A grid covering `lo..hi` with cells no smaller than `min_size`, enlarged where needed so
    /// that the cell count stays below `max_cells` (a few per grain).
    pub fn covering(lo: V3, hi: V3, min_size: f64, max_cells: usize) -> Grid {
        let ext = hi - lo;
        let mut size = min_size;
        loop {
            let dims = [0, 1, 2].map(|k| ((ext[k] / size).floor() as usize).max(1));
            // saturating: a grain flung far away must give a coarse grid, not an overflow
            let cells = dims[0].saturating_mul(dims[1]).saturating_mul(dims[2]);
            if cells <= max_cells.max(1) {
                return Grid {
                    origin: lo,
                    size,
                    dims,
                };
            }
            size *= 1.25;
        }
    }

    pub fn n_cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Cell coordinates of a point, clamped into the grid.
    #[inline]
    pub fn coords(&self, p: &V3) -> [usize; 3] {
        [0, 1, 2].map(|k| {
            let c = ((p[k] - self.origin[k]) / self.size).floor();
            (c.max(0.0) as usize).min(self.dims[k] - 1)
        })
    }

    #[inline]
    pub fn linear(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }
}

/// The 13 forward neighbour offsets (those with a larger linear index), in ascending linear order,
/// so that scanning them visits grains in ascending index.
const FORWARD: [[i64; 3]; 13] = [
    [1, 0, 0],
    [-1, 1, 0],
    [0, 1, 0],
    [1, 1, 0],
    [-1, -1, 1],
    [0, -1, 1],
    [1, -1, 1],
    [-1, 0, 1],
    [0, 0, 1],
    [1, 0, 1],
    [-1, 1, 1],
    [0, 1, 1],
    [1, 1, 1],
];

/// Cell-sorted order of the grains and the pair rows built from it.
#[derive(Clone, Debug, Default)]
pub struct CellSort {
    pub grid: Grid,
    /// First grain of each cell (length n_cells + 1), after sorting.
    pub cell_start: Vec<u32>,
    cell_of: Vec<u32>,
    fill: Vec<u32>,
    /// New index k holds old grain perm[k].
    pub perm: Vec<u32>,
    /// Old grain o now sits at inv[o].
    pub inv: Vec<u32>,
}

impl CellSort {
    /// Heap bytes of the sort's tables (cells and permutations).
    pub fn heap_bytes(&self) -> usize {
        use crate::buffers::heap_bytes;
        heap_bytes(&self.cell_start)
            + heap_bytes(&self.cell_of)
            + heap_bytes(&self.fill)
            + heap_bytes(&self.perm)
            + heap_bytes(&self.inv)
    }

    /// Give back the tables' spare capacity.
    pub fn shrink_to_fit(&mut self) {
        for v in [
            &mut self.cell_start,
            &mut self.cell_of,
            &mut self.fill,
            &mut self.perm,
            &mut self.inv,
        ] {
            v.shrink_to_fit();
        }
    }

    /// Sort grains by cell (stable counting sort; deterministic).
    pub fn sort(&mut self, x: &[V3], grid: Grid) {
        let n = x.len();
        let nc = grid.n_cells();
        self.cell_of.clear();
        self.cell_of
            .extend(x.iter().map(|p| grid.linear(grid.coords(p)) as u32));
        self.cell_start.clear();
        self.cell_start.resize(nc + 1, 0);
        for &c in &self.cell_of {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..nc {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        self.perm.clear();
        self.perm.resize(n, 0);
        self.fill.clear();
        self.fill.extend_from_slice(&self.cell_start);
        for (o, &c) in self.cell_of.iter().enumerate() {
            self.perm[self.fill[c as usize] as usize] = o as u32;
            self.fill[c as usize] += 1;
        }
        self.inv.clear();
        self.inv.resize(n, 0);
        for (k, &o) in self.perm.iter().enumerate() {
            self.inv[o as usize] = k as u32;
        }
        self.grid = grid;
    }

    /// Half list of pairs closer than r_i + r_j + skin, for grains already in sorted order.
    /// Pairs come out grouped by i and ascending in j; `row_start` gets n + 1 entries.
    pub fn pairs(
        &self,
        x: &[V3],
        r: &[f64],
        skin: f64,
        pairs: &mut Vec<[u32; 2]>,
        row_start: &mut Vec<u32>,
    ) {
        let g = &self.grid;
        // the last list's size with an eighth to spare, so that pushing rarely doubles it
        let last = pairs.len();
        pairs.clear();
        crate::buffers::reserve_for(pairs, last);
        row_start.clear();
        row_start.reserve(x.len() + 1);
        for i in 0..x.len() {
            row_start.push(pairs.len() as u32);
            let c = g.coords(&x[i]);
            let own = g.linear(c);
            let mut scan = |cell: usize, from: usize| {
                let (s, e) = (
                    (self.cell_start[cell] as usize).max(from),
                    self.cell_start[cell + 1] as usize,
                );
                for j in s..e {
                    let reach = r[i] + r[j] + skin;
                    if (x[j] - x[i]).norm_squared() < reach * reach {
                        pairs.push([i as u32, j as u32]);
                    }
                }
            };
            scan(own, i + 1);
            for off in FORWARD {
                let nb = [0, 1, 2].map(|k| c[k] as i64 + off[k]);
                if (0..3).all(|k| nb[k] >= 0 && (nb[k] as usize) < g.dims[k]) {
                    scan(g.linear(nb.map(|v| v as usize)), 0);
                }
            }
        }
        row_start.push(pairs.len() as u32);
    }
}

/// Transpose of the pair rows: for each grain j, the indices of pairs (i, j).
pub fn transpose(
    n: usize,
    pairs: &[[u32; 2]],
    start: &mut Vec<u32>,
    idx: &mut Vec<u32>,
    fill: &mut Vec<u32>,
) {
    start.clear();
    start.resize(n + 1, 0);
    for p in pairs {
        start[p[1] as usize + 1] += 1;
    }
    for k in 0..n {
        start[k + 1] += start[k];
    }
    crate::buffers::refill(idx, pairs.len(), 0);
    // fill in pair order: each transpose row ends up ascending in pair index
    fill.clear();
    fill.extend_from_slice(&start[..n]);
    for (k, p) in pairs.iter().enumerate() {
        let j = p[1] as usize;
        idx[fill[j] as usize] = k as u32;
        fill[j] += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Rng;

    /// The cell list finds exactly the pairs a brute-force search finds.
    #[test]
    fn cell_pairs_match_brute_force() {
        let mut rng = Rng::new(3);
        let n = 600;
        let x: Vec<V3> = (0..n)
            .map(|_| {
                V3::new(
                    rng.range(0.0, 0.1),
                    rng.range(0.0, 0.07),
                    rng.range(0.0, 0.05),
                )
            })
            .collect();
        let r: Vec<f64> = (0..n).map(|_| rng.range(0.002, 0.004)).collect();
        let skin = 0.001;
        let grid = Grid::covering(
            V3::zeros(),
            V3::new(0.1, 0.07, 0.05),
            2.0 * 0.004 + skin,
            10 * n,
        );
        let mut cs = CellSort::default();
        cs.sort(&x, grid);
        let xs: Vec<V3> = cs.perm.iter().map(|&o| x[o as usize]).collect();
        let rs: Vec<f64> = cs.perm.iter().map(|&o| r[o as usize]).collect();
        let (mut pairs, mut rows) = (Vec::new(), Vec::new());
        cs.pairs(&xs, &rs, skin, &mut pairs, &mut rows);
        let mut brute = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                let reach = rs[i] + rs[j] + skin;
                if (xs[j] - xs[i]).norm_squared() < reach * reach {
                    brute.push([i as u32, j as u32]);
                }
            }
        }
        assert!(!brute.is_empty());
        assert_eq!(pairs, brute, "rows must be sorted and complete");
        let (mut ts, mut ti, mut fill) = (Vec::new(), Vec::new(), Vec::new());
        transpose(n, &pairs, &mut ts, &mut ti, &mut fill);
        for j in 0..n {
            for &k in &ti[ts[j] as usize..ts[j + 1] as usize] {
                assert_eq!(pairs[k as usize][1] as usize, j);
            }
        }
    }
}
