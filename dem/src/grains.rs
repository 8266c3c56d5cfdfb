//! Grain state as structure of arrays. Velocities are the leapfrog half-step values
//! v(t - dt/2); positions are at t. Arrays are reordered by cell at neighbour rebuilds, so `id`
//! keeps each grain's identity for output.

use crate::buffers::heap_bytes;
use crate::math::Quat;
use crate::math::V3;

#[derive(Clone, Debug, Default)]
pub struct Grains {
    pub x: Vec<V3>,
    pub v: Vec<V3>,
    pub w: Vec<V3>,
    /// Current radius (smaller than `r_full` only while a sample is being grown).
    pub r: Vec<f64>,
    /// Full radius, from which mass and inertia are computed.
    pub r_full: Vec<f64>,
    pub m: Vec<f64>,
    pub inv_m: Vec<f64>,
    /// Inverse moment of inertia of a solid sphere, 1 / (2/5 m r^2).
    pub inv_i: Vec<f64>,
    /// Stable identity (index at creation).
    pub id: Vec<u32>,
    /// Polyhedral grains only (empty for spheres): orientation (body to world), template,
    /// principal moments of inertia, world angular momentum at t - dt/2.
    pub q: Vec<Quat>,
    pub tmpl: Vec<u16>,
    pub ib: Vec<V3>,
    pub l: Vec<V3>,
}

impl Grains {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Add a solid sphere of the given full radius and density, starting at radius `r_now`.
    pub fn push(&mut self, x: V3, v: V3, r_full: f64, r_now: f64, density: f64) {
        let m = density * 4.0 / 3.0 * std::f64::consts::PI * r_full.powi(3);
        let inertia = 0.4 * m * r_full * r_full;
        self.id.push(self.x.len() as u32);
        self.x.push(x);
        self.v.push(v);
        self.w.push(V3::zeros());
        self.r.push(r_now);
        self.r_full.push(r_full);
        self.m.push(m);
        self.inv_m.push(1.0 / m);
        self.inv_i.push(1.0 / inertia);
    }

    pub fn min_mass(&self) -> f64 {
        self.m.iter().cloned().fold(f64::INFINITY, f64::min)
    }

    pub fn max_radius(&self) -> f64 {
        self.r_full.iter().cloned().fold(0.0, f64::max)
    }

    /// Scale every radius to `s` times its full value (sample growth).
    pub fn set_radius_scale(&mut self, s: f64) {
        for (r, rf) in self.r.iter_mut().zip(&self.r_full) {
            *r = rf * s;
        }
    }

    /// Make scale `s` the full size: r_full s, m s^3, I s^5 (same density), r = r_full.
    pub fn commit_radius_scale(&mut self, s: f64) {
        let (s3, s5) = (s.powi(3), s.powi(5));
        for i in 0..self.len() {
            self.r_full[i] *= s;
            self.r[i] = self.r_full[i];
            self.m[i] *= s3;
            self.inv_m[i] /= s3;
            self.inv_i[i] /= s5;
        }
        for ib in &mut self.ib {
            *ib *= s5;
        }
    }

    /// Reorder every array so that new index k holds old grain `perm[k]`.
    pub fn permute(&mut self, perm: &[u32], s: &mut Scratch) {
        let (s3, s1, su) = (&mut s.v3, &mut s.f64, &mut s.u32);
        for a in [&mut self.x, &mut self.v, &mut self.w] {
            permute_into(a, perm, s3);
        }
        for a in [
            &mut self.r,
            &mut self.r_full,
            &mut self.m,
            &mut self.inv_m,
            &mut self.inv_i,
        ] {
            permute_into(a, perm, s1);
        }
        permute_into(&mut self.id, perm, su);
        if !self.q.is_empty() {
            permute_into(&mut self.q, perm, &mut s.quat);
            permute_into(&mut self.tmpl, perm, &mut s.u16);
            for a in [&mut self.ib, &mut self.l] {
                permute_into(a, perm, s3);
            }
        }
    }
}

impl Grains {
    /// Give back the arrays' spare capacity.
    pub fn shrink_to_fit(&mut self) {
        for v in [
            &mut self.x,
            &mut self.v,
            &mut self.w,
            &mut self.ib,
            &mut self.l,
        ] {
            v.shrink_to_fit();
        }
        for v in [
            &mut self.r,
            &mut self.r_full,
            &mut self.m,
            &mut self.inv_m,
            &mut self.inv_i,
        ] {
            v.shrink_to_fit();
        }
        self.id.shrink_to_fit();
        self.q.shrink_to_fit();
        self.tmpl.shrink_to_fit();
    }

    /// Heap bytes of the grain arrays.
    pub fn heap_bytes(&self) -> usize {
        heap_bytes(&self.x)
            + heap_bytes(&self.v)
            + heap_bytes(&self.w)
            + heap_bytes(&self.r)
            + heap_bytes(&self.r_full)
            + heap_bytes(&self.m)
            + heap_bytes(&self.inv_m)
            + heap_bytes(&self.inv_i)
            + heap_bytes(&self.id)
            + heap_bytes(&self.q)
            + heap_bytes(&self.tmpl)
            + heap_bytes(&self.ib)
            + heap_bytes(&self.l)
    }
}

impl Scratch {
    /// Heap bytes of the spare buffers.
    pub fn heap_bytes(&self) -> usize {
        heap_bytes(&self.v3)
            + heap_bytes(&self.f64)
            + heap_bytes(&self.u32)
            + heap_bytes(&self.u16)
            + heap_bytes(&self.quat)
    }
}

/// Spare buffers for [`Grains::permute`], kept between rebuilds so that none allocates.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    pub v3: Vec<V3>,
    pub f64: Vec<f64>,
    pub u32: Vec<u32>,
    pub u16: Vec<u16>,
    pub quat: Vec<Quat>,
}

/// `a[k] = a_old[perm[k]]`, using `scratch` as the new buffer (no allocation once warm).
pub fn permute_into<T: Copy>(a: &mut Vec<T>, perm: &[u32], scratch: &mut Vec<T>) {
    scratch.clear();
    scratch.extend(perm.iter().map(|&o| a[o as usize]));
    std::mem::swap(a, scratch);
}
