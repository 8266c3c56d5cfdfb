//! The system's dynamic state written to and read from a checkpoint (the format's framing,
//! version and checksum are in `crate::checkpoint`): grains, pair and wall-slot histories,
//! walls' positions and velocities, the ledger. Shapes and contact parameters come from the
//! scene on restore.

use super::*;
use crate::checkpoint::{ReadResult, Reader, Writer};

impl<S: Shape, R: Rolling> System<S, R> {
    /// Write the whole dynamic state (checkpoint). Walls' shapes and contact parameters come
    /// from the scene on restore; their positions and velocities are saved.
    pub fn save(&self, w: &mut Writer<'_>) {
        let g = &self.grains;
        for a in [&g.x, &g.v, &g.w] {
            w.v3s(a);
        }
        for a in [&g.r, &g.r_full, &g.m, &g.inv_m, &g.inv_i] {
            w.f64s(a);
        }
        w.u32s(&g.id);
        if S::ORIENTED {
            w.f64s_of(g.q.len(), g.q.iter().map(|q| q.w));
            w.v3s_of(g.q.len(), g.q.iter().map(|q| q.imag()));
            w.u32s_of(g.tmpl.len(), g.tmpl.iter().map(|&t| t as u32));
            w.v3s(&g.ib);
            w.v3s(&g.l);
        }
        w.f64s_of(
            2 * self.walls.len(),
            self.walls.iter().flat_map(|x| [x.z, x.vz]),
        );
        for v in [
            self.dt,
            self.skin,
            self.local_damping,
            self.time,
            self.radius_scale,
            self.scale_ref,
            self.max_disp,
        ] {
            w.f64(v);
        }
        let d = &self.diag;
        for v in [
            self.steps,
            d.rebuilds,
            d.slot_overflows,
            d.lost_contacts,
            d.nonfinite,
        ] {
            w.u64(v);
        }
        w.u8(self.built as u8);
        let l = &self.ledger;
        w.f64s(&l.wall_work);
        let z = &l.zones;
        for t in [&z.slip, &z.dashpot, &z.strain] {
            w.f64s(t.as_flattened());
        }
        w.f64s(&[l.kinetic, l.kinetic0, l.strain0]);
        w.v3s(&l.prev_wall_force);
        w.f64s(&l.wall_dz);
        w.v3s(&self.wall_force);
        w.f64s(&self.wall_normal);
        w.u32s(&self.wall_contacts);
        w.u32s(self.pairs.as_flattened());
        w.u32s(&self.row_start);
        w.u32s(&self.rev_start);
        w.u32s(&self.rev_idx);
        w.f64s(&self.cn);
        let np = self.hist.len();
        w.v3s_of(np, self.hist.iter().map(|h| h.shear));
        w.v3s_of(np, self.hist.iter().map(|h| h.roll.to_v3()));
        w.u32s_of(np, self.hist.iter().map(|h| h.touching as u32));
        let n = g.len();
        // the format's WALL_SLOTS slots a grain: its touching wall contacts, then empty ones
        let slots = |i: usize| {
            let mut s = [(FREE, V3::zeros(), V3::zeros()); WALL_SLOTS];
            let touching = self.wall_histories(i).filter(|(_, h)| h.touching);
            for (k, (wi, h)) in touching.take(WALL_SLOTS).enumerate() {
                s[k] = (wi as u8, h.shear, h.roll.to_v3());
            }
            s
        };
        let all = n * WALL_SLOTS;
        w.u32s_of(all, (0..n).flat_map(|i| slots(i).map(|s| s.0 as u32)));
        w.v3s_of(all, (0..n).flat_map(|i| slots(i).map(|s| s.1)));
        w.v3s_of(all, (0..n).flat_map(|i| slots(i).map(|s| s.2)));
        w.u32s_of(n, self.wall_mask.iter().map(|&m| m as u32));
        w.v3s(&self.x_ref);
        w.f64s(&self.wall_z_ref);
    }

    /// Read back what [`save`](Self::save) wrote, into a system built with the same walls.
    pub fn restore(&mut self, r: &mut Reader) -> ReadResult<()> {
        let g = &mut self.grains;
        g.x = r.v3s()?;
        g.v = r.v3s()?;
        g.w = r.v3s()?;
        g.r = r.f64s()?;
        g.r_full = r.f64s()?;
        g.m = r.f64s()?;
        g.inv_m = r.f64s()?;
        g.inv_i = r.f64s()?;
        g.id = r.u32s()?;
        let n = g.x.len();
        let lens = [
            g.v.len(),
            g.w.len(),
            g.r.len(),
            g.r_full.len(),
            g.m.len(),
            g.inv_m.len(),
            g.inv_i.len(),
            g.id.len(),
        ];
        if lens.iter().any(|&l| l != n) {
            return Err(format!(
                "checkpoint: grain arrays differ in size ({n} positions, others {lens:?}): \
                 the file is damaged; run the scene again"
            ));
        }
        if g.id.iter().any(|&i| i as usize >= n) {
            return Err("checkpoint: a grain id is out of range: the file is damaged".into());
        }
        if S::ORIENTED {
            let (qw, qv) = (r.f64s()?, r.v3s()?);
            // the stored components of a unit quaternion, taken as they are (bit for bit)
            g.q = qw
                .iter()
                .zip(&qv)
                .map(|(w, v)| {
                    crate::math::Quat::new_unchecked(nalgebra::Quaternion::new(*w, v.x, v.y, v.z))
                })
                .collect();
            g.tmpl = r.u32s()?.into_iter().map(|t| t as u16).collect();
            g.ib = r.v3s()?;
            g.l = r.v3s()?;
            if g.q.len() != n || g.tmpl.len() != n || g.ib.len() != n || g.l.len() != n {
                return Err("checkpoint: grain orientation arrays differ in size".into());
            }
        }
        let zw = r.f64s()?;
        if zw.len() != 2 * self.walls.len() {
            return Err("checkpoint: the scene's walls differ from the saved run".into());
        }
        for (k, wall) in self.walls.iter_mut().enumerate() {
            wall.z = zw[2 * k];
            wall.vz = zw[2 * k + 1];
        }
        self.dt = r.f64()?;
        self.skin = r.f64()?;
        self.local_damping = r.f64()?;
        self.time = r.f64()?;
        self.radius_scale = r.f64()?;
        self.scale_ref = r.f64()?;
        self.max_disp = r.f64()?;
        self.steps = r.u64()?;
        self.diag.rebuilds = r.u64()?;
        self.diag.slot_overflows = r.u64()?;
        self.diag.lost_contacts = r.u64()?;
        self.diag.nonfinite = r.u64()?;
        self.built = r.u8()? != 0;
        self.r_max = self.grains.max_radius();
        let l = &mut self.ledger;
        l.wall_work = r.f64s()?;
        for t in [&mut l.zones.slip, &mut l.zones.dashpot, &mut l.zones.strain] {
            let v = r.f64s()?;
            if v.len() != t.len() * t[0].len() {
                return Err("checkpoint: zone ledger size differs".into());
            }
            for (dst, src) in t.iter_mut().flatten().zip(v) {
                *dst = src;
            }
        }
        let e = r.f64s()?;
        if e.len() != 3 {
            return Err("checkpoint: ledger energies missing".into());
        }
        (l.kinetic, l.kinetic0, l.strain0) = (e[0], e[1], e[2]);
        l.prev_wall_force = r.v3s()?;
        l.wall_dz = r.f64s()?;
        self.wall_force = r.v3s()?;
        self.wall_normal = r.f64s()?;
        self.wall_contacts = r.u32s()?;
        self.pairs = r.u32s()?.chunks(2).map(|c| [c[0], c[1]]).collect();
        self.row_start = r.u32s()?;
        self.rev_start = r.u32s()?;
        self.rev_idx = r.u32s()?;
        self.cn = r.f64s()?;
        let (shear, roll, touching) = (r.v3s()?, r.v3s()?, r.u32s()?);
        self.hist = shear
            .into_iter()
            .zip(roll)
            .zip(touching)
            .map(|((s, ro), t)| PairHist {
                shear: s,
                roll: R::from_v3(ro),
                touching: t != 0,
            })
            .collect();
        let (ids, sh, ro) = (r.u32s()?, r.v3s()?, r.v3s()?);
        if ids.len() != n * WALL_SLOTS || sh.len() != ids.len() || ro.len() != ids.len() {
            return Err("checkpoint: wall contact history size differs".into());
        }
        self.wall_mask = r.u32s()?.into_iter().map(|m| m as u16).collect();
        if self.wall_mask.len() != n {
            return Err("checkpoint: wall masks differ in size from the grains".into());
        }
        self.wall_start.clear();
        self.wall_hist.clear();
        for i in 0..n {
            self.wall_start.push(self.wall_hist.len() as u32);
            let slots = i * WALL_SLOTS..(i + 1) * WALL_SLOTS;
            let mask = self.wall_mask[i];
            if let Some(s) = slots.clone().find(|&s| {
                ids[s] != FREE as u32 && (ids[s] as usize >= MAX_WALLS || (mask >> ids[s]) & 1 == 0)
            }) {
                return Err(format!(
                    "checkpoint: grain {i} has a wall contact (wall {}) outside the walls within \
                     its reach: the file is damaged",
                    ids[s]
                ));
            }
            for b in crate::math::bits(mask as u64) {
                let held = slots.clone().find(|&s| ids[s] == b as u32);
                self.wall_hist.push(match held {
                    Some(s) => WallHist {
                        shear: sh[s],
                        roll: R::from_v3(ro[s]),
                        touching: true,
                    },
                    None => WallHist::default(),
                });
            }
        }
        self.wall_start.push(self.wall_hist.len() as u32);
        crate::buffers::refill(
            &mut self.wall_cache,
            self.wall_hist.len(),
            S::WallCache::default(),
        );
        chunk_bounds(&self.wall_start, self.chunks.grains, &mut self.chunk_walls);
        self.x_ref = r.v3s()?;
        self.wall_z_ref = r.f64s()?;
        let np = self.pairs.len();
        if self.hist.len() != np || self.cn.len() != np || self.row_start.len() != n + 1 {
            return Err("checkpoint: neighbour list sizes differ".into());
        }
        self.cache = vec![S::PairCache::default(); np];
        self.out = vec![PairOut::default(); np];
        self.force = vec![V3::zeros(); n];
        self.torque = vec![V3::zeros(); n];
        self.pair_acc = vec![PairAcc::default(); np.div_ceil(self.chunks.pairs)];
        self.grain_acc = vec![GrainAcc::default(); n.div_ceil(self.chunks.grains)];
        Ok(())
    }
}
