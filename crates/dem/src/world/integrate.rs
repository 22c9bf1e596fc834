//! Velocity Verlet integration: half kicks and drift of free spheres and clump bodies,
//! and placing clump members from their body.

use nalgebra::{UnitQuaternion, Vector3};

use super::{PHASE_GATHER, World, par};

type V3 = Vector3<f64>;

impl World {
    /// Opening velocity Verlet half kick and drift: v += (F/m + g)·h, ω += τ/I·h,
    /// x += v·Δt; returns the largest squared displacement of a sphere since the last list
    /// rebuild (after the drift), and notes whether a free sphere left the domain or entered
    /// a discharge region (for the exit check). The closing half kick is fused into the
    /// force gather ([`World::compute_forces`]).
    pub(super) fn drift(&mut self, h: f64) -> f64 {
        if let Some((maxd2, out)) = self.predrift.take() {
            // the free spheres were drifted by the last gather
            self.exit_scan = Some(out);
            return maxd2.max(self.kick_bodies(h, true));
        }
        let g = self.cfg.gravity_m_s2;
        let dt = self.cfg.time_step_s;
        let tp = self.thread_ranges(PHASE_GATHER);
        let p = &mut self.p;
        let have_ref = self.ref_x.len() == p.x.len();
        let refx = &self.ref_x;
        let (lo, hi) = (self.cfg.domain_min_m, self.cfg.domain_max_m);
        let discharges = &self.discharges;
        let parts: Vec<_> = par::split_at_offsets(&mut p.x, &tp)
            .into_iter()
            .zip(par::split_at_offsets(&mut p.v, &tp))
            .zip(par::split_at_offsets(&mut p.w, &tp))
            .collect();
        let (f, t, inv_m, inv_i) = (&p.f, &p.t, &p.inv_m, &p.inv_i);
        // per thread: (largest squared displacement, a free sphere outside the domain or in
        // a discharge region); plain loops over slices
        let res: Vec<(f64, bool)> = par::each_part(parts, |c, ((xc, vc), wc)| {
            let (i0, i1) = (tp[c], tp[c + 1]);
            let (fc, tc) = (&f[i0..i1], &t[i0..i1]);
            let (imc, iic) = (&inv_m[i0..i1], &inv_i[i0..i1]);
            let mut md2 = 0.0f64;
            let mut out = false;
            let rc = if have_ref { &refx[i0..i1] } else { &[] };
            for k in 0..xc.len() {
                let im = imc[k];
                if im > 0.0 {
                    let (v, w) = half_kick(vc[k], wc[k], fc[k], tc[k], im, iic[k] * h, g, h);
                    vc[k] = v;
                    wc[k] = w;
                    let (x, d2, o) = drift_one(xc[k], v, dt, rc.get(k), lo, hi);
                    xc[k] = x;
                    md2 = md2.max(d2);
                    out |= o;
                }
            }
            if !discharges.is_empty() {
                out |= (0..xc.len()).any(|k| {
                    imc[k] > 0.0
                        && discharges
                            .iter()
                            .any(|d| (0..3).all(|a| xc[k][a] >= d.min[a] && xc[k][a] <= d.max[a]))
                });
            }
            (md2, out)
        });
        let maxd2 = res.iter().map(|q| q.0).fold(0.0, f64::max);
        self.exit_scan = Some(res.iter().any(|q| q.1));
        maxd2.max(self.kick_bodies(h, true))
    }

    /// Half kick of the clump bodies (and their drift when `drift`), member spheres placed
    /// from their body; returns the largest squared member displacement since the last list
    /// rebuild (0 without drift).
    pub(super) fn kick_bodies(&mut self, h: f64, drift: bool) -> f64 {
        use rayon::prelude::*;
        if self.bodies.is_empty() {
            return 0.0;
        }
        let g = self.cfg.gravity_m_s2;
        let dt = self.cfg.time_step_s;
        let have_ref = self.ref_x.len() == self.p.x.len();
        let bodies = &mut self.bodies;
        bodies.par_iter_mut().with_min_len(256).for_each(|b| {
            b.v += (b.f / b.mass + g) * h;
            b.l += b.t * h;
            b.w = b.omega_from_l();
            if drift {
                b.x += b.v * dt;
                let rot = UnitQuaternion::from_scaled_axis(b.w * dt);
                b.q = UnitQuaternion::new_normalize((rot * b.q).into_inner());
                b.w = b.omega_from_l();
            }
        });
        for k in 0..self.bodies.len() {
            self.update_members(k);
        }
        let mut maxd2 = 0.0f64;
        if drift && have_ref {
            for b in &self.bodies {
                for &m in &b.members {
                    let m = m as usize;
                    maxd2 = maxd2.max((self.p.x[m] - self.ref_x[m]).norm_squared());
                }
            }
        }
        maxd2
    }

    /// Sets member sphere positions and velocities from their body.
    pub(crate) fn update_members(&mut self, k: usize) {
        let b = &self.bodies[k];
        let t = &self.templates[b.template as usize];
        for (m, &i) in b.members.iter().enumerate() {
            let i = i as usize;
            let off = b.q * (t.offsets_m[m] * b.scale);
            self.p.x[i] = b.x + off;
            self.p.v[i] = b.v + b.w.cross(&off);
            self.p.w[i] = b.w;
        }
    }
}

/// Half kick of one free sphere: v + (f·m⁻¹ + g)·h and ω + t·ih with ih = I⁻¹·h, component by
/// component (the arithmetic of every kick, so the fused and the plain paths give the same bits).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn half_kick(v: V3, w: V3, f: V3, t: V3, im: f64, ih: f64, g: V3, h: f64) -> (V3, V3) {
    (
        V3::new(
            v.x + (f.x * im + g.x) * h,
            v.y + (f.y * im + g.y) * h,
            v.z + (f.z * im + g.z) * h,
        ),
        V3::new(w.x + t.x * ih, w.y + t.y * ih, w.z + t.z * ih),
    )
}

/// Drift of one sphere x + v·dt: the new position, its squared displacement from the
/// neighbour-list reference `r` (0 without one) and whether it left the box [lo, hi].
#[inline(always)]
pub(super) fn drift_one(x0: V3, v: V3, dt: f64, r: Option<&V3>, lo: V3, hi: V3) -> (V3, f64, bool) {
    let x = V3::new(x0.x + v.x * dt, x0.y + v.y * dt, x0.z + v.z * dt);
    let d2 = r.map_or(0.0, |r| {
        let (dx, dy, dz) = (x.x - r.x, x.y - r.y, x.z - r.z);
        dx * dx + dy * dy + dz * dz
    });
    // non-short-circuit: one predictable test per sphere
    let out = !((x.x >= lo.x)
        & (x.y >= lo.y)
        & (x.z >= lo.z)
        & (x.x <= hi.x)
        & (x.y <= hi.y)
        & (x.z <= hi.z));
    (x, d2, out)
}
