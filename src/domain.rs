//! Geometry: the periodic box, its global cell columns and the slab each rank owns.
//!
//! The box is cut into `ncx` global columns along x, each at least `rc` wide; rank r owns
//! the contiguous columns `[r*ncx/P, (r+1)*ncx/P)`. Ownership is decided from the column of a
//! particle's wrapped x, so every rank agrees on it to the bit.

/// Periodic orthorhombic box `[0, L)^3`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimBox {
    pub length: [f64; 3],
    half: [f64; 3],
}

impl SimBox {
    pub fn new(length: [f64; 3]) -> Self {
        SimBox {
            length,
            half: [length[0] * 0.5, length[1] * 0.5, length[2] * 0.5],
        }
    }

    /// Half the side lengths, the minimum-image threshold.
    pub fn half(&self) -> [f64; 3] {
        self.half
    }

    pub fn volume(&self) -> f64 {
        self.length[0] * self.length[1] * self.length[2]
    }

    /// Minimum-image difference `a - b` per component, from wrapped coordinates.
    ///
    /// Every rank computes pair separations with this one rule from the stored (wrapped)
    /// coordinates, never from shifted ghost copies, so a pair has the same bits everywhere.
    #[inline(always)]
    pub fn min_image(&self, a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
        let mut d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        for k in 0..3 {
            // Branch-free: subtracting or adding 0 * L leaves d's bits alone.
            let up = (d[k] > self.half[k]) as u8 as f64;
            let down = (d[k] < -self.half[k]) as u8 as f64;
            d[k] = d[k] - up * self.length[k] + down * self.length[k];
        }
        d
    }

    /// Wraps `x` into `[0, L)` and records the crossing in `image` (for unwrapped MSD).
    #[inline(always)]
    pub fn wrap(&self, x: &mut [f64; 3], image: &mut [i32; 3]) {
        for k in 0..3 {
            let l = self.length[k];
            if x[k] >= l {
                x[k] -= l;
                image[k] += 1;
                if x[k] >= l {
                    // Only a particle that flew more than a box length lands here; the
                    // instability check reports it, this keeps the state in range meanwhile.
                    x[k] = x[k].rem_euclid(l);
                }
            } else if x[k] < 0.0 {
                x[k] += l;
                image[k] -= 1;
                if x[k] >= l || x[k] < 0.0 {
                    x[k] = x[k].rem_euclid(l);
                    if x[k] >= l {
                        x[k] = 0.0;
                    }
                }
            }
        }
    }
}

/// The slab decomposition along x and the cell grid inside one slab.
#[derive(Clone, Debug)]
pub struct Decomposition {
    pub rank: usize,
    pub nranks: usize,
    /// Global number of cell columns along x.
    pub ncx_global: usize,
    /// First global column owned here, and how many.
    pub col0: usize,
    pub ncx: usize,
    /// Cells along y and z (periodic inside the rank).
    pub ncy: usize,
    pub ncz: usize,
    /// Cell widths.
    pub cell: [f64; 3],
    inv_cell: [f64; 3],
    /// First column of every rank plus the end, for ownership look-ups.
    col_start: Vec<usize>,
}

impl Decomposition {
    /// Largest rank count a box allows: one column (>= rc) per rank.
    pub fn max_ranks(length_x: f64, rc: f64) -> usize {
        (length_x / rc).floor() as usize
    }

    /// The Verlet skin: `wanted`, shrunk where the box or the slabs are too narrow for cells
    /// of rc + skin: at least three cells per side (so a cell's neighbours on either side
    /// are distinct cells, also through the periodic boundary) and one column per rank. It
    /// changes only the speed, never the trajectory.
    pub fn verlet_skin(bx: &SimBox, rc: f64, nranks: usize, wanted: f64) -> f64 {
        let l = bx.length;
        let room = (l[0] / nranks.max(3) as f64)
            .min(l[1] / 3.0)
            .min(l[2] / 3.0)
            - rc;
        (wanted.min(room) * 0.999).max(0.0)
    }

    /// `cell_min` is the smallest allowed cell width (rc + Verlet skin). The column count
    /// is rounded down to a multiple of the rank count when that keeps at least three
    /// columns and one per rank, so that slabs hold equal work.
    pub fn new(bx: &SimBox, cell_min: f64, rank: usize, nranks: usize) -> Self {
        let most = Self::max_ranks(bx.length[0], cell_min).max(1);
        let even = most / nranks * nranks;
        let ncx_global = if even >= nranks.max(3) { even } else { most };
        Self::with_columns(bx, ncx_global, cell_min, rank, nranks)
    }

    /// Slabs of `ncx_global` columns of Lx / ncx_global (at least `cell_min` wide), shared
    /// out as evenly as integers allow; y and z cells at least `cell_min` wide.
    pub fn with_columns(
        bx: &SimBox,
        ncx_global: usize,
        cell_min: f64,
        rank: usize,
        nranks: usize,
    ) -> Self {
        let rc = cell_min;
        let ncy = (bx.length[1] / rc).floor() as usize;
        let ncz = (bx.length[2] / rc).floor() as usize;
        let col_start: Vec<usize> = (0..=nranks).map(|r| r * ncx_global / nranks).collect();
        let cell = [
            bx.length[0] / ncx_global as f64,
            bx.length[1] / ncy as f64,
            bx.length[2] / ncz as f64,
        ];
        Decomposition {
            rank,
            nranks,
            ncx_global,
            col0: col_start[rank],
            ncx: col_start[rank + 1] - col_start[rank],
            ncy,
            ncz,
            cell,
            inv_cell: [1.0 / cell[0], 1.0 / cell[1], 1.0 / cell[2]],
            col_start,
        }
    }

    pub fn left(&self) -> usize {
        (self.rank + self.nranks - 1) % self.nranks
    }

    pub fn right(&self) -> usize {
        (self.rank + 1) % self.nranks
    }

    /// Slab bounds in x.
    pub fn slab(&self) -> (f64, f64) {
        (
            self.col0 as f64 * self.cell[0],
            (self.col0 + self.ncx) as f64 * self.cell[0],
        )
    }

    /// Global column of a wrapped x.
    #[inline(always)]
    pub fn global_column(&self, x: f64) -> usize {
        ((x * self.inv_cell[0]) as usize).min(self.ncx_global - 1)
    }

    /// Rank owning global column `c`.
    pub fn owner_of_column(&self, c: usize) -> usize {
        // col_start is sorted; partition_point finds the first start beyond c.
        self.col_start.partition_point(|&s| s <= c) - 1
    }

    pub fn owner(&self, x: &[f64; 3]) -> usize {
        self.owner_of_column(self.global_column(x[0]))
    }

    /// Global columns owned by ranks below `r` (`r` may be `nranks`).
    pub fn columns_before(&self, r: usize) -> usize {
        self.col_start[r]
    }

    /// Columns per rank, for the start-up report.
    pub fn columns_of(&self, r: usize) -> usize {
        self.col_start[r + 1] - self.col_start[r]
    }

    /// Columns per rank as "7/7", for the reports.
    pub fn columns_text(&self) -> String {
        let cols: Vec<String> = (0..self.nranks)
            .map(|r| self.columns_of(r).to_string())
            .collect();
        cols.join("/")
    }

    /// First column of every rank, plus the end.
    pub fn col_starts(&self) -> &[usize] {
        &self.col_start
    }

    /// Moves the slab boundaries to `col_start` (first column of every rank plus the end,
    /// as [`balanced_cut`] gives it). The particles follow at the next exchange.
    pub fn set_columns(&mut self, col_start: &[usize]) {
        debug_assert_eq!(col_start.len(), self.nranks + 1);
        debug_assert_eq!(col_start[self.nranks], self.ncx_global);
        self.col_start.clear();
        self.col_start.extend_from_slice(col_start);
        self.col0 = col_start[self.rank];
        self.ncx = col_start[self.rank + 1] - self.col0;
    }

    /// Number of cells of the extended grid (one ghost column each side).
    pub fn n_ext_cells(&self) -> usize {
        (self.ncx + 2) * self.ncy * self.ncz
    }

    /// Extended-grid cell of a particle whose local column is `cx_ext` (0 = left ghosts,
    /// 1..=ncx owned, ncx+1 = right ghosts).
    #[inline(always)]
    pub fn cell_index(&self, cx_ext: usize, x: &[f64; 3]) -> usize {
        let cy = ((x[1] * self.inv_cell[1]) as usize).min(self.ncy - 1);
        let cz = ((x[2] * self.inv_cell[2]) as usize).min(self.ncz - 1);
        (cx_ext * self.ncy + cy) * self.ncz + cz
    }

    /// Extended column of an owned particle. A particle that could not migrate (reported as
    /// an instability) is clamped into the slab so the step can finish and be reported.
    #[inline(always)]
    pub fn local_column(&self, x: f64) -> usize {
        let c = self
            .global_column(x)
            .clamp(self.col0, self.col0 + self.ncx - 1);
        c - self.col0 + 1
    }
}

/// A slab cut for measured costs, into `out` (first column of every rank plus the end);
/// true when it differs from `col_start` and its largest predicted rank cost is at least
/// `gain` (a fraction) below the largest measured one. `cost[r]` is rank r's compute time
/// over the same steps; each of its columns is taken to cost `cost[r] / columns`. Every
/// inner boundary goes to the column where the cost to its left comes closest to its share
/// of the total, but moves by one column at most (a single measurement is noisy), and every
/// rank keeps `min_cols`. Column 0 stays rank 0's first.
pub fn balanced_cut(
    col_start: &[usize],
    cost: &[f64],
    min_cols: usize,
    gain: f64,
    out: &mut Vec<usize>,
) -> bool {
    let n = cost.len();
    let end = col_start[n];
    if n < 2 || cost.iter().any(|c| !c.is_finite() || *c <= 0.0) {
        return false;
    }
    let per_col = |c: usize| {
        let r = col_start.partition_point(|&s| s <= c) - 1;
        cost[r] / (col_start[r + 1] - col_start[r]) as f64
    };
    let total: f64 = cost.iter().sum();
    out.clear();
    out.push(0);
    for k in 1..n {
        let (old, target) = (col_start[k], total * k as f64 / n as f64);
        let left = |b: usize| (0..b).map(per_col).sum::<f64>();
        let best = [old.saturating_sub(1), old, old + 1]
            .into_iter()
            .filter(|&b| b >= out[k - 1] + min_cols && b + min_cols * (n - k) <= end)
            .min_by(|&a, &b| {
                (left(a) - target)
                    .abs()
                    .total_cmp(&(left(b) - target).abs())
            });
        match best {
            Some(b) => out.push(b),
            None => return false,
        }
    }
    out.push(end);
    let predicted = (0..n)
        .map(|r| (out[r]..out[r + 1]).map(per_col).sum::<f64>())
        .fold(0.0, f64::max);
    let measured = cost.iter().copied().fold(0.0, f64::max);
    out[..] != col_start[..] && predicted <= (1.0 - gain) * measured
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slow_rank_gives_up_one_column_at_a_time() {
        let mut out = Vec::new();
        // Equal costs: nothing to gain.
        assert!(!balanced_cut(&[0, 7, 14], &[1.0, 1.0], 2, 0.03, &mut out));
        // Rank 1 half again as slow per column: one column goes to rank 0, not three.
        assert!(balanced_cut(&[0, 7, 14], &[1.0, 1.5], 2, 0.03, &mut out));
        assert_eq!(out, [0, 8, 14]);
        // Three ranks, rank 0 slow: each boundary to its share of the total (1.5 a rank).
        assert!(balanced_cut(
            &[0, 4, 9, 14],
            &[2.0, 1.25, 1.25],
            2,
            0.03,
            &mut out
        ));
        assert_eq!(out, [0, 3, 8, 14]);
        // A rank at its minimum keeps it.
        assert!(!balanced_cut(&[0, 12, 14], &[1.0, 5.0], 2, 0.03, &mut out));
        // 10 % apart: a column is a seventh of a slab, so moving one would not help.
        assert!(!balanced_cut(&[0, 7, 14], &[1.0, 1.1], 2, 0.03, &mut out));
        // 30 % apart: rank 0 gives a column, 1.19 against 1.3 for the slower rank.
        assert!(balanced_cut(&[0, 7, 14], &[1.3, 1.0], 2, 0.05, &mut out));
        assert_eq!(out, [0, 6, 14]);
        // No measurement, no move.
        assert!(!balanced_cut(&[0, 7, 14], &[0.0, 1.0], 2, 0.03, &mut out));
    }

    #[test]
    fn min_image_is_antisymmetric_and_short() {
        let b = SimBox::new([10.0, 8.0, 6.0]);
        let p = [0.2, 7.9, 3.0];
        let q = [9.7, 0.1, 5.9];
        let d = b.min_image(&p, &q);
        let e = b.min_image(&q, &p);
        for k in 0..3 {
            assert_eq!(d[k], -e[k]);
            assert!(d[k].abs() <= b.length[k] / 2.0);
        }
        assert!((d[0] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn ownership_covers_every_column_once() {
        let b = SimBox::new([10.0, 10.0, 10.0]);
        for p in 1..=10 {
            let d = Decomposition::new(&b, 1.0, 0, p);
            let total: usize = (0..p).map(|r| d.columns_of(r)).sum();
            assert_eq!(
                total,
                if 10 / p * p >= p.max(3) {
                    10 / p * p
                } else {
                    10
                }
            );
            for c in 0..total {
                let r = d.owner_of_column(c);
                let dr = Decomposition::new(&b, 1.0, r, p);
                assert!(c >= dr.col0 && c < dr.col0 + dr.ncx);
            }
        }
    }

    #[test]
    fn at_least_three_columns_whatever_the_skin() {
        // Two columns would make a column's left and right ghosts the same particles.
        for l in [
            [3.0, 10.0, 10.0],
            [3.2, 10.0, 10.0],
            [3.9, 3.0, 12.0],
            [7.0, 8.0, 8.0],
        ] {
            let b = SimBox::new(l);
            for p in 1..=Decomposition::max_ranks(l[0], 1.0) {
                let skin = Decomposition::verlet_skin(&b, 1.0, p, 0.3);
                let d = Decomposition::new(&b, 1.0 + skin, 0, p);
                assert!(
                    d.ncx_global >= 3 && d.ncx_global >= p,
                    "{l:?} on {p}: {} columns",
                    d.ncx_global
                );
                assert!(d.ncy >= 3 && d.ncz >= 3);
                assert!(d.cell.iter().all(|&c| c >= 1.0 + skin));
            }
        }
    }

    #[test]
    fn wrap_counts_images() {
        let b = SimBox::new([10.0, 10.0, 10.0]);
        let mut x = [10.5, -0.25, 3.0];
        let mut img = [0; 3];
        b.wrap(&mut x, &mut img);
        assert_eq!(img, [1, -1, 0]);
        assert!((x[0] - 0.5).abs() < 1e-12 && (x[1] - 9.75).abs() < 1e-12);
        let mut y = [-1e-18, 0.0, 0.0];
        b.wrap(&mut y, &mut img);
        assert!(y[0] >= 0.0 && y[0] < 10.0);
    }
}
