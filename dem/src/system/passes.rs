//! The passes of one step (see the module above): the pair pass, the gather with the wall
//! contacts, the leapfrog and the reduction of the per-chunk sums, each over fixed chunks.

use super::pieces::pieces_mut;
use super::{PairContact, PairHist, PairOut, Record, System, WallHist, MAX_WALLS};
use crate::contact::linear;
use crate::contact::rolling::Rolling;
use crate::contact::{ContactEnergy, ContactParams};
use crate::grains::Grains;
use crate::ledger::{ZoneEnergy, Zones};
use crate::math::{bits, V3};
use crate::shape::{Geom, RotationPass, Shape};
use crate::walls::Wall;
use rayon::prelude::*;

/// Per-chunk partial sums of the pair pass: the energy booked, and the largest overlap ratio
/// where the step asked for it.
#[derive(Clone, Debug, Default)]
pub(super) struct PairAcc {
    energy: ZoneEnergy,
    max_overlap: f64,
}

/// Per-chunk partial sums of the grain pass.
#[derive(Clone, Debug)]
pub(super) struct GrainAcc {
    energy: ZoneEnergy,
    kinetic: f64,
    max_disp2: f64,
    wall_force: [V3; MAX_WALLS],
    wall_normal: [f64; MAX_WALLS],
    wall_contacts: [u32; MAX_WALLS],
    nonfinite: u64,
}

impl Default for GrainAcc {
    fn default() -> Self {
        Self {
            energy: ZoneEnergy::default(),
            kinetic: 0.0,
            max_disp2: 0.0,
            wall_force: [V3::zeros(); MAX_WALLS],
            wall_normal: [0.0; MAX_WALLS],
            wall_contacts: [0; MAX_WALLS],
            nonfinite: 0,
        }
    }
}

impl<S: Shape, R: Rolling> System<S, R> {
    /// The pair pass over fixed chunks of pairs, keeping each pair's contact point and overlap
    /// where `record.contacts` asks for them of an oriented shape.
    pub(super) fn pair_pass(&mut self, record: Record) {
        let ctx = PairCtx {
            p: self.gg,
            zones: self.zones,
            g: &self.grains,
            shape: &self.shape,
            frame: &self.frame,
            roll_on: R::ENABLED && self.gg.rolling_friction > 0.0,
            shear_ratio: self.gg.shear_dashpot_ratio(),
            dt: self.dt,
            sample: record.energy,
            overlap: record.overlap,
        };
        let size = self.chunks.pairs;
        let chunks = self
            .out
            .par_chunks_mut(size)
            .zip(self.hist.par_chunks_mut(size))
            .zip(self.cache.par_chunks_mut(size))
            .zip(self.pairs.par_chunks(size))
            .zip(self.cn.par_chunks(size))
            .zip(self.pair_acc.par_iter_mut());
        if record.contacts && S::ORIENTED {
            crate::buffers::refill(&mut self.contact, self.pairs.len(), PairContact::default());
            chunks.zip(self.contact.par_chunks_mut(size)).for_each(
                |((((((out, hist), cache), pairs), cn), acc), contact)| {
                    ctx.chunk(out, hist, cache, pairs, cn, acc, Some(contact))
                },
            );
        } else {
            chunks.for_each(|(((((out, hist), cache), pairs), cn), acc)| {
                ctx.chunk(out, hist, cache, pairs, cn, acc, None)
            });
        }
    }

    /// Sum the pair slots of every grain in a fixed order and add its wall contacts.
    pub(super) fn gather_pass(&mut self, sample: bool) {
        let dt = self.dt;
        let zones = self.zones;
        let walls = &self.walls;
        let (shape, frame) = (&self.shape, &self.frame);
        let g = &self.grains;
        let (out, row_start, rev_start, rev_idx) =
            (&self.out, &self.row_start, &self.rev_start, &self.rev_idx);
        let (mask, chunk_walls) = (&self.wall_mask, &self.chunk_walls);
        let size = self.chunks.grains;
        self.force
            .par_chunks_mut(size)
            .zip(self.torque.par_chunks_mut(size))
            .zip(pieces_mut(&mut self.wall_hist, chunk_walls))
            .zip(pieces_mut(&mut self.wall_cache, chunk_walls))
            .zip(self.grain_acc.par_iter_mut())
            .enumerate()
            .for_each(|(ci, ((((fs, ts), hist), caches), acc))| {
                *acc = GrainAcc::default();
                // this chunk's slices of the per-grain tables, of one length with the forces
                // (the row starts one more): a bound check of l then covers them all
                let (n, c0) = (fs.len(), ci * size);
                let (rows, revs) = (&row_start[c0..=c0 + n], &rev_start[c0..=c0 + n]);
                let mask = &mask[c0..c0 + n];
                assert!(ts.len() == n);
                // the chunk's wall slots, grain by grain, each grain's in its walls' order
                let mut slots = hist.iter_mut().zip(caches.iter_mut());
                for l in 0..n {
                    let gi = c0 + l;
                    let mut f = V3::zeros();
                    let mut t = V3::zeros();
                    for o in &out[rows[l] as usize..rows[l + 1] as usize] {
                        f -= o.f;
                        t += o.ti;
                    }
                    for &k in &rev_idx[revs[l] as usize..revs[l + 1] as usize] {
                        f += out[k as usize].f;
                        t += out[k as usize].tj;
                    }
                    // (the mask's bits first: the slot after a grain's last stays for the next)
                    for (wi, (h, cache)) in bits(mask[l] as u64).zip(slots.by_ref()) {
                        let geom = shape.wall_framed(g, frame, gi, &walls[wi], cache);
                        if S::COUPLED {
                            if let Some(c) = &geom {
                                t += c.couple * walls[wi].params.kn;
                            }
                        }
                        let (df, dtq) =
                            wall_contact(&walls[wi], wi, geom, g, gi, h, dt, &zones, sample, acc);
                        f += df;
                        t += dtq;
                    }
                    fs[l] = f;
                    ts[l] = t;
                }
            });
    }

    /// Leapfrog step of every grain: v(t + dt/2) = v(t - dt/2) + a(t) dt, x(t + dt) = x(t) +
    /// v(t + dt/2) dt, the rotation by the shape's rule ([`Shape::rotate_with`]).
    pub(super) fn integrate_pass(&mut self) {
        let pass = Leapfrog {
            chunk: self.chunks.grains,
            dt: self.dt,
            damping: self.local_damping,
            x_ref: &self.x_ref,
            force: &self.force,
            torque: &self.torque,
            acc: &mut self.grain_acc,
        };
        self.shape.rotate_with(&mut self.grains, self.dt, pass);
    }

    /// Add the chunk sums in chunk order and book the step in the ledger.
    pub(super) fn reduce(&mut self, sample: bool, overlap_asked: bool) {
        let mut step = ZoneEnergy::default();
        let mut overlap: f64 = 0.0;
        for a in &self.pair_acc {
            step.accumulate(&a.energy);
            overlap = overlap.max(a.max_overlap);
        }
        let nw = self.walls.len();
        let mut kinetic = 0.0;
        let mut disp2: f64 = 0.0;
        let mut force = [V3::zeros(); MAX_WALLS];
        let mut normal = [0.0; MAX_WALLS];
        let mut contacts = [0u32; MAX_WALLS];
        for a in &self.grain_acc {
            step.accumulate(&a.energy);
            kinetic += a.kinetic;
            disp2 = disp2.max(a.max_disp2);
            for k in 0..nw {
                force[k] += a.wall_force[k];
                normal[k] += a.wall_normal[k];
                contacts[k] += a.wall_contacts[k];
            }
            self.diag.nonfinite += a.nonfinite;
        }
        self.max_disp = disp2.sqrt();
        for k in 0..nw {
            // trapezoidal boundary work over the wall's last move
            let l = &mut self.ledger;
            l.wall_work[k] += 0.5 * (l.prev_wall_force[k].z + force[k].z) * l.wall_dz[k];
            l.wall_dz[k] = 0.0;
            l.prev_wall_force[k] = force[k];
            self.wall_force[k] = force[k];
            self.wall_normal[k] = normal[k];
            self.wall_contacts[k] = contacts[k];
        }
        self.ledger.book_step(&step, kinetic, sample);
        if overlap_asked {
            self.max_overlap = Some(overlap);
        }
    }
}

/// The translational leapfrog with local damping over fixed chunks of grains, the integrate
/// pass a shape's rotation rides along with.
struct Leapfrog<'a> {
    chunk: usize,
    dt: f64,
    damping: f64,
    x_ref: &'a [V3],
    force: &'a [V3],
    torque: &'a [V3],
    acc: &'a mut [GrainAcc],
}

impl RotationPass for Leapfrog<'_> {
    fn chunk(&self) -> usize {
        self.chunk
    }

    #[inline]
    fn run<X, E, F>(self, g: &mut Grains, extra: E, turn: F)
    where
        X: Send,
        E: IndexedParallelIterator<Item = X>,
        F: Fn(&mut X, usize, usize, &mut V3, V3) -> f64 + Sync,
    {
        let (size, dt, damping, x_ref) = (self.chunk, self.dt, self.damping, self.x_ref);
        let Grains {
            x, v, w, m, inv_m, ..
        } = g;
        let (m, inv_m) = (&*m, &*inv_m);
        x.par_chunks_mut(size)
            .zip(v.par_chunks_mut(size))
            .zip(w.par_chunks_mut(size))
            .zip(self.force.par_chunks(size))
            .zip(self.torque.par_chunks(size))
            .zip(self.acc.par_iter_mut())
            .zip(extra)
            .enumerate()
            .for_each(|(ci, ((((((xs, vs), ws), fs), ts), acc), mut ex))| {
                // this chunk's slices of every per-grain buffer, of one length (a bound check
                // of k then covers them all)
                let (n, first) = (xs.len(), ci * size);
                let (m, inv_m, x_ref) = (
                    &m[first..first + n],
                    &inv_m[first..first + n],
                    &x_ref[first..first + n],
                );
                assert!(vs.len() == n && ws.len() == n && fs.len() == n && ts.len() == n);
                for k in 0..n {
                    let gi = first + k;
                    let (mut f, mut t) = (fs[k], ts[k]);
                    if damping > 0.0 {
                        for c in 0..3 {
                            f[c] -= damping * f[c].abs() * vs[k][c].signum();
                            t[c] -= damping * t[c].abs() * ws[k][c].signum();
                        }
                    }
                    let v_new = vs[k] + f * (inv_m[k] * dt);
                    acc.kinetic +=
                        0.5 * m[k] * vs[k].dot(&v_new) + turn(&mut ex, k, gi, &mut ws[k], t);
                    vs[k] = v_new;
                    xs[k] += v_new * dt;
                    if !xs[k].iter().all(|c| c.is_finite()) {
                        acc.nonfinite += 1;
                    }
                    acc.max_disp2 = acc.max_disp2.max((xs[k] - x_ref[k]).norm_squared());
                }
            });
    }
}

/// One grain against one wall: contact law with the history of that grain and wall, the
/// wall's force sum and the ledger. Returns the force and torque on the grain.
#[allow(clippy::too_many_arguments)]
#[inline]
fn wall_contact<R: Rolling>(
    wall: &Wall,
    wi: usize,
    geom: Option<Geom>,
    g: &Grains,
    i: usize,
    slot: &mut WallHist<R>,
    dt: f64,
    zones: &Zones,
    sample: bool,
    acc: &mut GrainAcc,
) -> (V3, V3) {
    let (x, v, w, r) = (&g.x[i], &g.v[i], &g.w[i], g.r[i]);
    let Some(geom) = geom else {
        if slot.touching {
            let p = &wall.params;
            let e = ContactEnergy {
                slip: linear::release_on_separation(p, &slot.shear)
                    + slot
                        .roll
                        .release(p.rolling_stiffness(wall.rolling_radius(r))),
                ..Default::default()
            };
            acc.energy
                .book(wall.class as usize, zones.index(x), &e, false);
            *slot = WallHist::default();
        }
        return (V3::zeros(), V3::zeros());
    };
    slot.touching = true;
    let p = &wall.params;
    let n = geom.n;
    let arm = geom.arm_b;
    let vrel = v + w.cross(&arm) - wall.velocity();
    let cn = p.normal_dashpot(g.m[i]);
    let cs = cn * p.shear_dashpot_ratio();
    let law = linear::evaluate(
        p,
        &n,
        geom.delta,
        geom.gain,
        &vrel,
        &mut slot.shear,
        cn,
        cs,
        dt,
    );
    let mut e = law.energy;
    let mut t = arm.cross(&law.force);
    if R::ENABLED && p.rolling_friction > 0.0 {
        let reff = wall.rolling_radius(r);
        let (mr, s, st) = slot.roll.update(
            &n,
            &(w * dt),
            p.rolling_stiffness(reff),
            p.rolling_friction * reff * law.normal_spring,
        );
        t += mr;
        e.slip += s;
        e.strain += st;
    }
    acc.wall_force[wi] += law.force;
    acc.wall_normal[wi] += law.normal_spring;
    acc.wall_contacts[wi] += 1;
    acc.energy
        .book(wall.class as usize, zones.index(&(x + arm)), &e, sample);
    (law.force, t)
}

/// What every pair of the pair pass shares.
struct PairCtx<'a, S: Shape> {
    p: ContactParams,
    zones: Zones,
    g: &'a Grains,
    shape: &'a S,
    frame: &'a S::Frame,
    roll_on: bool,
    shear_ratio: f64,
    dt: f64,
    sample: bool,
    overlap: bool,
}

impl<S: Shape> PairCtx<'_, S> {
    /// One chunk of pairs: each pair evaluates the contact law once and writes its force and
    /// the two torques to its own slot (and, with `contact`, its contact point and overlap).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn chunk<R: Rolling>(
        &self,
        out: &mut [PairOut],
        hist: &mut [PairHist<R>],
        cache: &mut [S::PairCache],
        pairs: &[[u32; 2]],
        cn: &[f64],
        acc: &mut PairAcc,
        mut contact: Option<&mut [PairContact]>,
    ) {
        *acc = PairAcc::default();
        let g = self.g;
        // the slices share their lengths (the buffers are laid out together): stated once
        // here, one bound check of an index then covers every slice it indexes
        let n = g.x.len();
        assert!(g.r.len() == n && g.v.len() == n && g.w.len() == n);
        let m = out.len();
        assert!(hist.len() == m && cache.len() == m && pairs.len() == m && cn.len() == m);
        // the geometries of one piece of 64 pairs, each live one written before it is read
        // (filled only where the shape finds its geometries first)
        let mut geoms: [Option<Geom>; 64] = [None; 64];
        for base in (0..m).step_by(64) {
            let end = (base + 64).min(m);
            // the pairs that touch or touched, as bits first: a pair whose bounding spheres
            // are apart and that did not touch has no contact and books nothing
            // ([`Shape::pair_cached`]), and the others go in their order, which is the
            // ledger's. Where each pair branched on its distance, a third of the sphere pairs
            // took a mispredicted branch (cachegrind on coarse-2).
            //
            // The pairs left out keep their slots as they are, which are zero: every slot
            // starts zero (the list's rebuild and a checkpoint's load fill `out` with zeros,
            // and `contact` is filled with zeros before a pass that records it), and a pass
            // leaves a slot non-zero only for a pair that touches, which sets `touching`, so
            // a pair that did not touch at the last pass holds zeros from it.
            let mut live = 0u64;
            for k in base..end {
                let (i, j) = (pairs[k][0] as usize, pairs[k][1] as usize);
                let reach = g.r[i] + g.r[j];
                let near = (g.x[j] - g.x[i]).norm_squared() < reach * reach;
                live |= ((near | hist[k].touching) as u64) << (k - base);
            }
            // the pairs the shape's caches prove apart, which did not touch, leave the run:
            // their pass would book nothing and leave their zero slots as they are (only an
            // oriented shape's caches prove anything: a sphere's are empty)
            if S::ORIENTED {
                for k in bits(live).map(|b| base + b) {
                    let (i, j) = (pairs[k][0] as usize, pairs[k][1] as usize);
                    if !hist[k].touching && self.shape.kept_apart(g, self.frame, i, j, &cache[k]) {
                        live &= !(1 << (k - base));
                    }
                }
            }
            // where the shape asks for it, the geometry of every live pair first and then the
            // law of each ([`Shape::GEOMETRY_FIRST`]): one pair's geometry does not wait on
            // another's, so the square roots and divisions of consecutive pairs overlap, where
            // a pair's geometry and its law in a row make one chain the next pair waits behind
            if S::GEOMETRY_FIRST {
                for k in bits(live).map(|b| base + b) {
                    let (i, j) = (pairs[k][0] as usize, pairs[k][1] as usize);
                    geoms[k - base] = self.shape.pair_cached(g, self.frame, i, j, &mut cache[k]);
                }
            }
            for k in bits(live).map(|b| base + b) {
                let (i, j) = (pairs[k][0] as usize, pairs[k][1] as usize);
                let geom = if S::GEOMETRY_FIRST {
                    geoms[k - base]
                } else {
                    self.shape.pair_cached(g, self.frame, i, j, &mut cache[k])
                };
                let c = contact.as_deref_mut().map(|c| &mut c[k]);
                let (f, ti, tj) = self.pair(i, j, geom, &mut hist[k], cn[k], acc, c);
                out[k] = PairOut { f, ti, tj };
            }
        }
    }

    /// One pair of the neighbour list with its contact geometry (None apart): the contact
    /// law with the pair's history, its energy booked; returns the force on j and the torques
    /// on i and j (all zero apart).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn pair<R: Rolling>(
        &self,
        i: usize,
        j: usize,
        geom: Option<Geom>,
        h: &mut PairHist<R>,
        cn: f64,
        acc: &mut PairAcc,
        contact: Option<&mut PairContact>,
    ) -> (V3, V3, V3) {
        let (p, zones, g, dt) = (&self.p, &self.zones, self.g, self.dt);
        let Some(geom) = geom else {
            if h.touching {
                let reff = g.r[i] * g.r[j] / (g.r[i] + g.r[j]);
                let e = ContactEnergy {
                    slip: linear::release_on_separation(p, &h.shear)
                        + h.roll.release(p.rolling_stiffness(reff)),
                    ..Default::default()
                };
                acc.energy
                    .book(0, zones.index(&(0.5 * (g.x[i] + g.x[j]))), &e, false);
                *h = PairHist::default();
            }
            if let Some(c) = contact {
                *c = PairContact::default();
            }
            return (V3::zeros(), V3::zeros(), V3::zeros());
        };
        let n = geom.n;
        let vi = g.v[i] + g.w[i].cross(&geom.arm_a);
        let vj = g.v[j] + g.w[j].cross(&geom.arm_b);
        let law = linear::evaluate(
            p,
            &n,
            geom.delta,
            geom.gain,
            &(vj - vi),
            &mut h.shear,
            cn,
            cn * self.shear_ratio,
            dt,
        );
        h.touching = true;
        let mut e = law.energy;
        let (mut ti, mut tj) = (geom.arm_a.cross(&-law.force), geom.arm_b.cross(&law.force));
        if S::COUPLED {
            let c = geom.couple * p.kn;
            ti -= c;
            tj += c;
        }
        if self.roll_on {
            let reff = g.r[i] * g.r[j] / (g.r[i] + g.r[j]);
            let (m, s, st) = h.roll.update(
                &n,
                &((g.w[j] - g.w[i]) * dt),
                p.rolling_stiffness(reff),
                p.rolling_friction * reff * law.normal_spring,
            );
            ti -= m;
            tj += m;
            e.slip += s;
            e.strain += st;
        }
        let point = g.x[i] + geom.arm_a;
        acc.energy.book(0, zones.index(&point), &e, self.sample);
        if self.overlap {
            let ratio = geom.delta / self.shape.overlap_limit(g, i, j);
            acc.max_overlap = acc.max_overlap.max(ratio);
        }
        if let Some(c) = contact {
            *c = PairContact {
                point,
                overlap: geom.delta,
            };
        }
        (law.force, ti, tj)
    }
}
