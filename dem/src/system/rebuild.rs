//! The neighbour list: when to rebuild it (the displacement criterion, with wall motion and
//! radius growth) and the rebuild itself (grains sorted by cell, contact history carried over to
//! the new numbering, pairs found, the per-pair and per-grain tables sized).

use super::{chunk_bounds, PairHist, PairOut, System, WallHist};
use crate::buffers::{refill, reserve_for};
use crate::contact::rolling::Rolling;
use crate::math::{bits, V3};
use crate::neighbor::{transpose, Grid};
use crate::shape::Shape;

use super::passes::{GrainAcc, PairAcc};

impl<S: Shape, R: Rolling> System<S, R> {
    pub(super) fn needs_rebuild(&self) -> bool {
        if !self.built {
            return true;
        }
        let grow = self.r_max * (self.radius_scale - self.scale_ref).max(0.0);
        let wall = self
            .walls
            .iter()
            .zip(&self.wall_z_ref)
            .map(|(w, z0)| (w.z - z0).abs())
            .fold(0.0, f64::max);
        let d = self.max_disp + grow;
        2.0 * d > self.skin || d + wall > self.skin
    }

    /// Rebuild the neighbour list: sort grains by cell, carry contact history over, find pairs.
    pub fn rebuild(&mut self) {
        let n = self.grains.len();
        self.diag.rebuilds += 1;
        let r_max = self.r_max;
        let (mut lo, mut hi) = (V3::repeat(f64::INFINITY), V3::repeat(f64::NEG_INFINITY));
        for p in &self.grains.x {
            if p.iter().all(|c| c.is_finite()) {
                lo = lo.inf(p);
                hi = hi.sup(p);
            }
        }
        if n == 0 || !lo.x.is_finite() {
            lo = V3::zeros();
            hi = V3::zeros();
        }
        // grains expanded past their full size (isotropic preparation) reach further
        let h = 2.0 * r_max * self.radius_scale.max(1.0) + self.skin;
        let grid = Grid::covering(lo, hi.add_scalar(1e-12), h, (8 * n).max(64));
        self.sort.sort(&self.grains.x, grid);
        let inv = &self.sort.inv;

        // contact history, renumbered to the new order (i < j), sorted by key; what the caches
        // of oriented grains' pairs carry ([`Shape::carry`]) goes with it, touching or not
        let carried = if S::ORIENTED {
            self.hist.len()
        } else {
            self.hist.iter().filter(|h| h.touching).count()
        };
        self.remap.clear();
        reserve_for(&mut self.remap, carried);
        for ((p, h), c) in self.pairs.iter().zip(&self.hist).zip(&self.cache) {
            if !h.touching && !S::ORIENTED {
                continue;
            }
            let (a, b) = (inv[p[0] as usize] as u64, inv[p[1] as usize] as u64);
            let e = if a < b {
                ((a << 32) | b, *h, S::carry(c, false))
            } else {
                (
                    (b << 32) | a,
                    PairHist {
                        shear: -h.shear,
                        roll: h.roll.flipped(),
                        touching: h.touching,
                    },
                    S::carry(c, true),
                )
            };
            self.remap.push(e);
        }
        self.remap.sort_unstable_by_key(|e| e.0);

        let perm = &self.sort.perm;
        self.grains.permute(perm, &mut self.scratch);

        self.sort.pairs(
            &self.grains.x,
            &self.grains.r,
            self.skin,
            &mut self.pairs,
            &mut self.row_start,
        );
        let np = self.pairs.len();
        refill(&mut self.hist, np, PairHist::default());
        refill(&mut self.cache, np, S::PairCache::default());
        refill(&mut self.out, np, PairOut::default());
        let mut q = 0;
        for (k, p) in self.pairs.iter().enumerate() {
            let key = ((p[0] as u64) << 32) | p[1] as u64;
            while q < self.remap.len() && self.remap[q].0 < key {
                self.diag.lost_contacts += self.remap[q].1.touching as u64;
                q += 1;
            }
            if q < self.remap.len() && self.remap[q].0 == key {
                let (_, h, c) = self.remap[q];
                (self.hist[k], self.cache[k]) = (h, S::restore(c));
                q += 1;
            }
        }
        for e in &self.remap[q..] {
            self.diag.lost_contacts += e.1.touching as u64;
        }

        let m = &self.grains.m;
        self.cn.clear();
        reserve_for(&mut self.cn, np);
        self.cn.extend(self.pairs.iter().map(|p| {
            let (mi, mj) = (m[p[0] as usize], m[p[1] as usize]);
            self.gg.normal_dashpot(mi * mj / (mi + mj))
        }));
        transpose(
            n,
            &self.pairs,
            &mut self.rev_start,
            &mut self.rev_idx,
            &mut self.scratch.u32,
        );

        self.rebuild_wall_tables();
        self.x_ref.clear();
        self.x_ref.extend_from_slice(&self.grains.x);
        self.wall_z_ref.clear();
        self.wall_z_ref.extend(self.walls.iter().map(|w| w.z));
        self.scale_ref = self.radius_scale;
        self.max_disp = 0.0;
        self.pair_acc
            .resize(np.div_ceil(self.chunks.pairs), PairAcc::default());
        self.grain_acc
            .resize(n.div_ceil(self.chunks.grains), GrainAcc::default());
        self.built = true;
        // the tables this rebuild grew left their old buffers freed inside the heap; without
        // this a growing preparation's resident set keeps every size it passed through
        crate::buffers::give_back_freed_memory();
    }

    /// The walls within reach of each grain (surface gap below the skin), and their histories
    /// carried over from the numbering before the sort (`sort.perm`): a wall still within reach
    /// keeps its history, a new one starts empty, and a touching contact that fell out of reach
    /// is counted lost (the skin criterion rules it out, as for the pairs).
    fn rebuild_wall_tables(&mut self) {
        std::mem::swap(&mut self.wall_mask, &mut self.old_mask);
        std::mem::swap(&mut self.wall_start, &mut self.old_start);
        std::mem::swap(&mut self.wall_hist, &mut self.old_hist);
        let (skin, walls) = (self.skin, &self.walls);
        self.wall_mask.clear();
        self.wall_mask
            .extend(self.grains.x.iter().zip(&self.grains.r).map(|(x, r)| {
                walls.iter().enumerate().fold(0u16, |mask, (k, w)| {
                    if w.surface(x).0 - r < skin {
                        mask | (1 << k)
                    } else {
                        mask
                    }
                })
            }));
        let n = self.wall_mask.len();
        self.wall_start.clear();
        reserve_for(&mut self.wall_start, n + 1);
        let last = self.old_hist.len();
        self.wall_hist.clear();
        reserve_for(&mut self.wall_hist, last);
        // the tables before the sort always cover every grain (empty masks before the first
        // build: System::new sizes them)
        for (k, &mask) in self.wall_mask.iter().enumerate() {
            self.wall_start.push(self.wall_hist.len() as u32);
            let o = self.sort.perm[k] as usize;
            let o_mask = self.old_mask[o];
            let o_hist = &self.old_hist[self.old_start[o] as usize..self.old_start[o + 1] as usize];
            for b in bits((mask | o_mask) as u64) {
                let old = (o_mask >> b) & 1 == 1;
                let h = if old {
                    o_hist[(o_mask & ((1 << b) - 1)).count_ones() as usize]
                } else {
                    WallHist::default()
                };
                if (mask >> b) & 1 == 1 {
                    self.wall_hist.push(h);
                } else {
                    self.diag.lost_contacts += h.touching as u64;
                }
            }
        }
        self.wall_start.push(self.wall_hist.len() as u32);
        refill(
            &mut self.wall_cache,
            self.wall_hist.len(),
            S::WallCache::default(),
        );
        chunk_bounds(&self.wall_start, self.chunks.grains, &mut self.chunk_walls);
    }
}
