//! Neighbour search: a uniform cell grid with cells one interaction range wide (27 cells
//! searched, as the paper's "partitions"), Verlet lists with a skin so the lists are rebuilt
//! only when particles or smoothing lengths moved enough, and the spatial sort that keeps
//! neighbours close in memory.
//!
//! Lists are full (each pair appears in both particles' lists) and built per particle in a
//! fixed cell order, so the list and every sum over it are independent of the number of
//! threads.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::boundary::{Boundaries, Transform};

/// A uniform grid over a bounding box.
#[derive(Debug, Clone, Copy)]
struct Grid {
    lo: Vector3<f64>,
    inv: f64,
    n: [usize; 3],
}

impl Grid {
    fn over(points: &[Vector3<f64>], cell: f64, max_cells: usize) -> Grid {
        let (mut lo, mut hi) = (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        );
        for p in points {
            lo = lo.inf(p);
            hi = hi.sup(p);
        }
        if points.is_empty() {
            lo = Vector3::zeros();
            hi = Vector3::zeros();
        }
        let mut cell = cell;
        loop {
            // Saturating: a span beyond usize cells (a particle at 1e300 m) must widen the
            // cells, not wrap the count to 0.
            let n =
                [0, 1, 2].map(|a| (((hi[a] - lo[a]) / cell).floor() as usize).saturating_add(1));
            // A stray particle far away must not blow up memory: widen cells instead.
            if n[0].saturating_mul(n[1]).saturating_mul(n[2]) <= max_cells.max(64) {
                return Grid {
                    lo,
                    inv: 1.0 / cell,
                    n,
                };
            }
            cell *= 1.5;
        }
    }

    #[inline]
    fn coords(&self, p: &Vector3<f64>) -> [usize; 3] {
        [0, 1, 2].map(|a| (((p[a] - self.lo[a]) * self.inv) as usize).min(self.n[a] - 1))
    }

    #[inline]
    fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.n[1] + c[1]) * self.n[0] + c[0]
    }

    fn cells(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }
}

/// Spread the low 21 bits of `v` to every third bit (for a 3D Morton key).
#[inline]
fn spread3(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | (x << 32)) & 0x001f_0000_0000_ffff;
    x = (x | (x << 16)) & 0x001f_0000_ff00_00ff;
    x = (x | (x << 8)) & 0x100f_00f0_0f00_f00f;
    x = (x | (x << 4)) & 0x10c3_0c30_c30c_30c3;
    x = (x | (x << 2)) & 0x1249_2492_4924_9249;
    x
}

/// Permutation that orders particles by grid cell, cells along a Morton (Z-order) curve
/// (stable within a cell). Z-order keeps the cells above and beside a cell close in memory
/// too, not only the next one along x, so the neighbour loops hit cache more often.
pub fn sort_permutation(x: &[Vector3<f64>], cell: f64) -> Vec<usize> {
    let grid = Grid::over(x, cell, 4 * x.len() + 64);
    let keys: Vec<u64> = x
        .par_iter()
        .map(|p| {
            let c = grid.coords(p);
            spread3(c[0] as u64) | (spread3(c[1] as u64) << 1) | (spread3(c[2] as u64) << 2)
        })
        .collect();
    let mut perm: Vec<usize> = (0..x.len()).collect();
    perm.par_sort_by_key(|&i| keys[i]);
    perm
}

/// Verlet neighbour lists of the real particles plus the ghost particles they see.
#[derive(Debug, Clone, Default)]
pub struct NeighbourList {
    /// CSR offsets: the neighbours of particle i are `list[offsets[i]..offsets[i + 1]]`.
    pub offsets: Vec<usize>,
    /// Neighbour indices; values >= n_real index ghost `value - n_real`.
    pub list: Vec<u32>,
    /// Source particle of each ghost.
    pub ghost_src: Vec<u32>,
    /// Transform of each ghost.
    pub ghost_tr: Vec<Transform>,
    /// Wall mask of each ghost (`ghost_tr[k].walls`, packed for the wall-force pass).
    pub ghost_walls: Vec<u64>,
    /// Real particles with at least one ghost in their list.
    pub wall_adjacent: Vec<u32>,
    /// Skin added to the interaction range, m.
    pub skin: f64,
    /// Number of builds so far.
    pub builds: u64,
    /// Positions and smoothing lengths at the last build (rebuild criterion).
    pub x_build: Vec<Vector3<f64>>,
    /// Smoothing lengths at the last build.
    pub h_build: Vec<f64>,
    /// For each list entry: index of its pair in the pair buffer, with [`NOT_OWNER`] set
    /// when the pair is computed by the other particle (so its term enters with a minus).
    pub pidx: Vec<u32>,
    /// Pairs owned by particle i start at `pair_off[i]` (owner: the lower real index; the
    /// real particle for a ghost pair).
    pub pair_off: Vec<usize>,
    n_real: usize,
    ghost_x: Vec<Vector3<f64>>,
}

/// Flag in [`NeighbourList::pidx`]: the entry's pair is owned by the neighbour.
pub const NOT_OWNER: u32 = 1 << 31;

impl NeighbourList {
    /// Empty lists with the given skin.
    pub fn new(skin: f64) -> Self {
        NeighbourList {
            skin,
            ..Default::default()
        }
    }

    /// Number of real particles the lists were built for.
    pub fn n_real(&self) -> usize {
        self.n_real
    }

    /// Number of ghosts.
    pub fn n_ghosts(&self) -> usize {
        self.ghost_src.len()
    }

    /// Total list entries (candidate pairs, including the skin).
    pub fn entries(&self) -> usize {
        self.list.len()
    }

    /// Whether the lists may miss a pair now: true when 2 (largest displacement) plus
    /// 2 (largest growth of h) since the build exceeds the skin, or the count changed.
    pub fn needs_rebuild(&self, x: &[Vector3<f64>], h: &[f64]) -> bool {
        if x.len() != self.n_real || self.x_build.len() != x.len() {
            return true;
        }
        let (d2, dh) = x
            .par_iter()
            .zip(h.par_iter())
            .zip(self.x_build.par_iter().zip(self.h_build.par_iter()))
            .map(|((x, h), (xb, hb))| ((x - xb).norm_squared(), h - hb))
            .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)));
        self.outgrown(d2, dh)
    }

    /// Whether the largest squared displacement `d2` and the largest growth of h `dh` since
    /// the build have used up the skin (NaN displacements also count).
    pub(crate) fn outgrown(&self, d2: f64, dh: f64) -> bool {
        let moved = 2.0 * d2.sqrt() + 2.0 * dh.max(0.0);
        moved.is_nan() || moved > self.skin
    }

    /// Rebuild ghosts and lists for positions `x` and smoothing lengths `h` (pairs within
    /// 2 max(h_i, h_j) + skin).
    pub fn build(&mut self, x: &[Vector3<f64>], h: &[f64], bounds: &Boundaries) {
        let n = x.len();
        self.n_real = n;
        let hmax = h.iter().cloned().fold(0.0, f64::max);
        let range = 2.0 * hmax + self.skin;
        // Ghosts, in source order (deterministic).
        let per: Vec<Vec<Transform>> = x
            .par_iter()
            .map(|p| {
                let mut v = Vec::new();
                bounds.images(p, range, &mut v);
                v
            })
            .collect();
        self.ghost_src.clear();
        self.ghost_tr.clear();
        for (s, ts) in per.iter().enumerate() {
            for t in ts {
                self.ghost_src.push(s as u32);
                self.ghost_tr.push(*t);
            }
        }
        self.ghost_walls.clear();
        self.ghost_walls
            .extend(self.ghost_tr.iter().map(|t| t.walls));
        self.ghost_x.clear();
        self.ghost_x.extend(
            self.ghost_src
                .iter()
                .zip(&self.ghost_tr)
                .map(|(&s, t)| t.apply(&x[s as usize])),
        );
        let all_x = |k: usize| -> &Vector3<f64> {
            if k < n {
                &x[k]
            } else {
                &self.ghost_x[k - n]
            }
        };
        let all_h = |k: usize| -> f64 {
            if k < n {
                h[k]
            } else {
                h[self.ghost_src[k - n] as usize]
            }
        };
        let total = n + self.ghost_src.len();
        let pts: Vec<Vector3<f64>> = (0..total).map(|k| *all_x(k)).collect();
        // Cells of half the range, 5^3 searched: 42 % fewer candidates than 3^3 cells of the
        // full range (the candidate distance tests dominate the build).
        const REACH: usize = 2;
        let grid = Grid::over(&pts, (range / REACH as f64).max(1e-12), 16 * total + 64);
        // Counting sort of all points into cells.
        let cell_of: Vec<u32> = pts
            .par_iter()
            .map(|p| grid.index(grid.coords(p)) as u32)
            .collect();
        let mut start = vec![0u32; grid.cells() + 1];
        for &c in &cell_of {
            start[c as usize + 1] += 1;
        }
        for c in 0..grid.cells() {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut items = vec![0u32; total];
        for (k, &c) in cell_of.iter().enumerate() {
            items[fill[c as usize] as usize] = k as u32;
            fill[c as usize] += 1;
        }
        // Positions and h in cell order, so a cell scan reads contiguous memory.
        let packed: Vec<[f64; 4]> = items
            .par_iter()
            .map(|&k| {
                let k = k as usize;
                let p = all_x(k);
                [p[0], p[1], p[2], all_h(k)]
            })
            .collect();
        let skin = self.skin;
        const CHUNK: usize = 512;
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let (a, b) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
                let mut counts = Vec::with_capacity(b - a);
                let mut lst = Vec::with_capacity((b - a) * 64);
                let mut ghosts: Vec<u32> = Vec::new();
                for i in a..b {
                    let before = lst.len();
                    let xi = x[i];
                    let hi = h[i];
                    let ci = grid.coords(&xi);
                    let lo3 = ci.map(|v| v.saturating_sub(REACH));
                    let hi3 = [0, 1, 2].map(|q| (ci[q] + REACH).min(grid.n[q] - 1));
                    for cz in lo3[2]..=hi3[2] {
                        for cy in lo3[1]..=hi3[1] {
                            let row = grid.index([0, cy, cz]);
                            let s = start[row + lo3[0]] as usize;
                            let e = start[row + hi3[0] + 1] as usize;
                            for (&j, q) in items[s..e].iter().zip(&packed[s..e]) {
                                let rc = 2.0 * hi.max(q[3]) + skin;
                                let d = [xi[0] - q[0], xi[1] - q[1], xi[2] - q[2]];
                                if d[0] * d[0] + d[1] * d[1] + d[2] * d[2] < rc * rc
                                    && j as usize != i
                                {
                                    if (j as usize) < n {
                                        lst.push(j);
                                    } else {
                                        ghosts.push(j);
                                    }
                                }
                            }
                        }
                    }
                    // Real neighbours first, ghosts last (each in scan order), so wall
                    // passes can stop at the first real one from the end.
                    lst.append(&mut ghosts);
                    counts.push((lst.len() - before) as u32);
                }
                (counts, lst)
            })
            .collect();
        self.offsets.clear();
        self.offsets.reserve(n + 1);
        self.offsets.push(0);
        self.list.clear();
        for (counts, lst) in &chunks {
            for &c in counts {
                let last = *self.offsets.last().expect("offsets start with 0");
                self.offsets.push(last + c as usize);
            }
            self.list.extend_from_slice(lst);
        }
        self.build_pairs(n);
        self.wall_adjacent.clear();
        for i in 0..n {
            if self.list[self.offsets[i]..self.offsets[i + 1]]
                .iter()
                .any(|&j| j as usize >= n)
            {
                self.wall_adjacent.push(i as u32);
            }
        }
        self.x_build.clear();
        self.x_build.extend_from_slice(x);
        self.h_build.clear();
        self.h_build.extend_from_slice(h);
        self.builds += 1;
    }

    /// Pair ownership and indices (each pair computed once, by its owner).
    fn build_pairs(&mut self, n: usize) {
        let (offsets, list) = (&self.offsets, &self.list);
        let owned = |i: usize, j: usize| j >= n || j > i;
        // Owned entries per particle, then prefix sums.
        let counts: Vec<usize> = (0..n)
            .into_par_iter()
            .map(|i| {
                list[offsets[i]..offsets[i + 1]]
                    .iter()
                    .filter(|&&j| owned(i, j as usize))
                    .count()
            })
            .collect();
        let mut off = Vec::with_capacity(n + 1);
        off.push(0usize);
        for c in &counts {
            let last = *off.last().expect("starts with 0");
            off.push(last + c);
        }
        let total = off[n];
        assert!(
            total < NOT_OWNER as usize,
            "too many pairs for 31-bit indices"
        );
        let mut pidx = vec![0u32; list.len()];
        let off_ref = &off;
        // Split pidx by particle so each task writes only its own entries.
        let mut slices: Vec<&mut [u32]> = Vec::with_capacity(n);
        let mut rest: &mut [u32] = &mut pidx;
        for i in 0..n {
            let (a, b) = rest.split_at_mut(offsets[i + 1] - offsets[i]);
            slices.push(a);
            rest = b;
        }
        slices.into_par_iter().enumerate().for_each(|(i, out)| {
            let mine = &list[offsets[i]..offsets[i + 1]];
            let mut rank = 0;
            for (e, &j) in mine.iter().enumerate() {
                let j = j as usize;
                if owned(i, j) {
                    out[e] = (off_ref[i] + rank) as u32;
                    rank += 1;
                } else {
                    // Owned by j: find i in j's list and its rank among j's owned entries.
                    let theirs = &list[offsets[j]..offsets[j + 1]];
                    let mut r = 0;
                    let mut found = None;
                    for &k in theirs {
                        let k = k as usize;
                        if k == i {
                            found = Some(r);
                            break;
                        }
                        if owned(j, k) {
                            r += 1;
                        }
                    }
                    // Lists are symmetric by construction (same positions, same test).
                    let r = found.expect("symmetric neighbour lists");
                    out[e] = (off_ref[j] + r) as u32 | NOT_OWNER;
                }
            }
        });
        self.pidx = pidx;
        self.pair_off = off;
    }

    /// Neighbours of real particle i.
    #[inline]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.list[self.offsets[i]..self.offsets[i + 1]]
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn spread3_interleaves_bits() {
        // Bit k of v must land on bit 3k, for every bit of the 21 used.
        for v in [0u64, 1, 2, 3, 0x15_5555, 0x1f_ffff, 123_456, 0x10_0000] {
            let naive = (0..21).fold(0u64, |m, k| m | (((v >> k) & 1) << (3 * k)));
            assert_eq!(super::spread3(v), naive, "v = {v:#x}");
        }
    }

    /// A particle 1e300 m away (a fuzz_checkpoint case) gives a grid of at most
    /// the allowed cells, every point inside it, not a count wrapped to zero.
    #[test]
    fn a_far_particle_widens_the_grid() {
        use nalgebra::Vector3;
        let pts = [
            Vector3::zeros(),
            Vector3::new(1e300, 0.0, 0.0),
            Vector3::new(1e-3, 2e-3, 0.0),
        ];
        let g = super::Grid::over(&pts, 1e-3, 1000);
        assert!(g.cells() >= 1 && g.cells() <= 1000, "{} cells", g.cells());
        for p in &pts {
            assert!(g.index(g.coords(p)) < g.cells());
        }
    }
}
