//! The neighbour list: when to rebuild it (the displacement criterion, with wall motion and
//! radius growth) and the rebuild itself (grains sorted by cell, contact history carried over to
//! the new numbering, pairs found, the per-pair and per-grain tables sized).

use super::{PairHist, PairOut, System, GRAIN_CHUNK, PAIR_CHUNK};
use crate::contact::rolling::Rolling;
use crate::grains::permute_into;
use crate::ledger::ZoneEnergy;
use crate::math::V3;
use crate::neighbor::{transpose, Grid};
use crate::shape::Shape;

use super::passes::GrainAcc;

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

        // contact history, renumbered to the new order (i < j), sorted by key; the caches of
        // oriented grains' pairs go with it whether they touch or not
        self.remap.clear();
        for ((p, h), c) in self.pairs.iter().zip(&self.hist).zip(&self.cache) {
            if !h.touching && !S::ORIENTED {
                continue;
            }
            let (a, b) = (inv[p[0] as usize] as u64, inv[p[1] as usize] as u64);
            let e = if a < b {
                ((a << 32) | b, *h, *c)
            } else {
                (
                    (b << 32) | a,
                    PairHist {
                        shear: -h.shear,
                        roll: h.roll.flipped(),
                        touching: h.touching,
                    },
                    S::flip_cache(*c),
                )
            };
            self.remap.push(e);
        }
        self.remap.sort_unstable_by_key(|e| e.0);

        let perm = &self.sort.perm;
        self.grains.permute(perm, &mut self.scratch);
        permute_into(&mut self.slots, perm, &mut self.scratch_slots);

        self.sort.pairs(
            &self.grains.x,
            &self.grains.r,
            self.skin,
            &mut self.pairs,
            &mut self.row_start,
        );
        let np = self.pairs.len();
        self.hist.clear();
        self.hist.resize(np, PairHist::default());
        self.cache.clear();
        self.cache.resize(np, S::PairCache::default());
        self.out.clear();
        self.out.resize(np, PairOut::default());
        let mut q = 0;
        for (k, p) in self.pairs.iter().enumerate() {
            let key = ((p[0] as u64) << 32) | p[1] as u64;
            while q < self.remap.len() && self.remap[q].0 < key {
                self.diag.lost_contacts += self.remap[q].1.touching as u64;
                q += 1;
            }
            if q < self.remap.len() && self.remap[q].0 == key {
                (_, self.hist[k], self.cache[k]) = self.remap[q];
                q += 1;
            }
        }
        for e in &self.remap[q..] {
            self.diag.lost_contacts += e.1.touching as u64;
        }

        let m = &self.grains.m;
        self.cn.clear();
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

        let skin = self.skin;
        let walls = &self.walls;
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
        self.x_ref.clear();
        self.x_ref.extend_from_slice(&self.grains.x);
        self.wall_z_ref.clear();
        self.wall_z_ref.extend(self.walls.iter().map(|w| w.z));
        self.scale_ref = self.radius_scale;
        self.max_disp = 0.0;
        self.pair_acc
            .resize(np.div_ceil(PAIR_CHUNK), ZoneEnergy::default());
        self.grain_acc
            .resize(n.div_ceil(GRAIN_CHUNK), GrainAcc::default());
        self.built = true;
    }
}
