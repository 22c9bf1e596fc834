//! Force computation: the pair kernel (each pair once, one particle range per thread, the
//! j side into a per-pair buffer), the per-particle gather in a fixed order (plus wall
//! contacts and the closing half kick), clump sums and the per-wall sums in candidate order.
//! Every sum runs in an order fixed by the lists (never by the thread split), so results are
//! bit-identical for any number of threads.

use nalgebra::Vector3;
use std::sync::atomic::Ordering::Relaxed;

use rayon::prelude::*;

use super::integrate::{drift_one, half_kick};
use super::kernel::{Block, Inputs, KConst, pair_chunk};
use super::par::{self, split_at_offsets};
use super::simd;
use super::{NO_BODY, WallShape, World};
use crate::contact::{contact_core, rolling_torque};
use crate::geometry::{Feature, closest_on_triangle};

type V3 = Vector3<f64>;

/// A touching wall contact found for one candidate.
#[derive(Clone, Copy)]
struct WallHit {
    k: usize,
    tri: u32,
    delta: f64,
    n: V3,
    cp: V3,
    feature: Feature,
}

/// What the pair kernel may assume about all particles (cached between list rebuilds).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct KernelHints {
    /// The pair-constant index when every particle has the same material.
    one_pair: Option<u32>,
    /// (R*, m*) when every particle has the same radius and contact mass.
    uniform: Option<(f64, f64)>,
}

impl World {
    /// The [`KernelHints`] of the current particles (cached; cleared at each rebuild and
    /// material change).
    fn kernel_hints(&mut self) -> KernelHints {
        if let Some(h) = self.hints {
            return h;
        }
        let p = &self.p;
        let nm = self.nm;
        let one_pair = match p.mat.first() {
            Some(&m0) if p.mat.iter().all(|&m| m == m0) => {
                Some((m0 as usize * nm + m0 as usize) as u32)
            }
            _ => None,
        };
        let uniform = match (p.r.first(), p.m.first()) {
            (Some(&r0), Some(&m0))
                if p.r.iter().all(|&r| r == r0) && p.m.iter().all(|&m| m == m0) =>
            {
                // the kernel's own expressions with Ri = Rj, mi = mj
                Some((r0 * r0 / (r0 + r0), m0 * m0 / (m0 + m0)))
            }
            _ => None,
        };
        let h = KernelHints { one_pair, uniform };
        self.hints = Some(h);
        h
    }

    /// Geometry of wall candidate `k` of particle `i`: (overlap, normal wall→particle,
    /// contact point) if touching.
    pub(crate) fn wall_geometry(&self, i: usize, k: usize) -> Option<(f64, V3, V3)> {
        let w = &self.walls[self.wc.wall[k] as usize];
        wall_hit(&w.shape, self.wc.tri[k], self.p.x[i], self.p.r[i], k)
            .map(|h| (h.delta, h.n, h.cp))
    }

    /// Contact forces and torques of every particle and wall; with `kick_h`, also the
    /// closing half kick v += (F/m + g)·h, ω += τ/I·h of the free spheres (fused into the
    /// gather) and of the clump bodies. With `next_drift` (only with `kick_h`, inside
    /// [`World::run`] where nothing can happen between two steps) the gather also does the
    /// next step's opening half kick and drift of the free spheres, with the arithmetic of
    /// [`World::drift`] (which then only moves the clumps), and leaves its results in
    /// [`World::predrift`].
    ///
    /// The engine's hot loop, kept in one function so that its phases — the pair kernel, the
    /// wall forces, the gather with the fused kick and drift — share the per-thread row
    /// ranges and buffers it sets up at the start.
    pub(crate) fn compute_forces(&mut self, kick_h: Option<f64>, next_drift: bool) {
        let dt = self.cfg.time_step_s;
        let g = self.cfg.gravity_m_s2;
        let nm = self.nm;
        super::par::take_part_stats();
        let t0 = std::time::Instant::now();
        let part_off = self.thread_ranges(super::PHASE_PAIRS);
        let hints = self.kernel_hints();
        let simd = !self.no_simd;
        // --- 1. pair kernel, by rows: particle i sums its own row in list order; the
        // j side goes to the per-pair buffer for the gather (one row range per thread)
        {
            let pair_off: Vec<usize> = part_off
                .iter()
                .map(|&i| self.nl.row_start[i] as usize)
                .collect();
            let p = &mut self.p;
            let kc: Vec<KConst> = self.pc.iter().map(KConst::new).collect();
            let nl = &mut self.nl;
            let npairs = nl.j.len();
            if nl.slot.len() != npairs {
                // after a checkpoint load: the inverse of the incidence permutation
                nl.slot.clear();
                nl.slot.resize(npairs, 0);
                for (pos, &q) in nl.inc.iter().enumerate() {
                    nl.slot[q as usize] = pos as u32;
                }
            }
            if nl.live.len() != npairs {
                // after a checkpoint load: nothing known, every pair writes once
                nl.live.clear();
                nl.live.resize(npairs, 1);
            }
            let jo = &mut nl.jout.0;
            if jo.len() > 6 * npairs {
                jo.truncate(6 * npairs);
            } else {
                jo.resize_with(6 * npairs, Default::default);
            }
            let n = p.x.len();
            self.touch.resize(n, 0);
            let h_chunks = split_at_offsets(&mut nl.hist, &pair_off);
            let l_chunks = split_at_offsets(&mut nl.live, &pair_off);
            let f_chunks = split_at_offsets(&mut p.f, &part_off);
            let t_chunks = split_at_offsets(&mut p.t, &part_off);
            let n_chunks = split_at_offsets(&mut self.touch, &part_off);
            let inp = Inputs {
                x: &p.x,
                v: &p.v,
                w: &p.w,
                r: &p.r,
                m: &p.m,
                inv_i: &p.inv_i,
                mat: &p.mat,
                nm,
                j: &nl.j,
                row_start: &nl.row_start,
                slot: &nl.slot,
                jout: &nl.jout.0,
                kc: &kc,
                one_pair: hints.one_pair,
                uniform: hints.uniform,
                dt,
            };
            let parts: Vec<_> = h_chunks
                .into_iter()
                .zip(l_chunks)
                .zip(f_chunks)
                .zip(t_chunks.into_iter().zip(n_chunks))
                .collect();
            let (_, times) = par::each_part_timed(parts, |c, (((hc, lc), fc), (tc, nc))| {
                let mut blk = Block::new();
                simd::run(
                    simd,
                    #[inline(always)]
                    || pair_chunk(&inp, part_off[c], pair_off[c], hc, lc, fc, tc, nc, &mut blk),
                );
            });
            if self.bal[super::PHASE_PAIRS].observe(&times) {
                self.tpart[super::PHASE_PAIRS].clear();
            }
        }
        let t1 = std::time::Instant::now();
        let s_pairs = par::take_part_stats();
        // --- 2. per-particle gather (j side) + wall contacts (+ the closing half kick of
        // the free spheres), one particle range per thread
        let part_off = self.thread_ranges(super::PHASE_GATHER);
        let cand_off: Vec<usize> = part_off
            .iter()
            .map(|&i| self.wc.start[i] as usize)
            .collect();
        let next_drift = next_drift && kick_h.is_some();
        let have_ref = self.ref_x.len() == self.p.len();
        let (predrift, gather_times): (Vec<(f64, bool)>, Vec<f64>) = {
            let p = &mut self.p;
            let nl = &self.nl;
            let jout = &nl.jout.0;
            let refx = &self.ref_x;
            let (lo, hi) = (self.cfg.domain_min_m, self.cfg.domain_max_m);
            let discharges = &self.discharges;
            let walls = &self.walls;
            let pc = &self.pc;
            let wc = &mut self.wc;
            let (cwall, ctri, cstart) = (&wc.wall, &wc.tri, &wc.start);
            let f_chunks = split_at_offsets(&mut p.f, &part_off);
            let t_chunks = split_at_offsets(&mut p.t, &part_off);
            let v_chunks = split_at_offsets(&mut p.v, &part_off);
            let w_chunks = split_at_offsets(&mut p.w, &part_off);
            let x_chunks = split_at_offsets(&mut p.x, &part_off);
            let h_chunks = split_at_offsets(&mut wc.hist, &cand_off);
            let fw_chunks = split_at_offsets(&mut wc.fw, &cand_off);
            let tw_chunks = split_at_offsets(&mut wc.tw, &cand_off);
            let (r, m, inv_m, inv_i, mat) = (&p.r, &p.m, &p.inv_m, &p.inv_i, &p.mat);
            let parts: Vec<_> = f_chunks
                .into_iter()
                .zip(t_chunks)
                .zip(v_chunks.into_iter().zip(w_chunks).zip(x_chunks))
                .zip(h_chunks.into_iter().zip(fw_chunks).zip(tw_chunks))
                .collect();
            par::each_part_timed(
                parts,
                |c, (((fc, tc), ((vc, wv), xc)), ((hc, fwc), twc))| {
                    simd::run(
                        simd,
                        #[inline(always)]
                        || {
                            let i0 = part_off[c];
                            let k0 = cand_off[c];
                            let mut hits: Vec<WallHit> = Vec::new();
                            let mut old_h: Vec<V3> = Vec::new();
                            // the fused next drift: largest squared displacement, a free sphere out
                            let mut md2 = 0.0f64;
                            let mut out = false;
                            let rc = if have_ref && next_drift {
                                &refx[i0..i0 + fc.len()]
                            } else {
                                &[]
                            };
                            for li in 0..fc.len() {
                                let i = i0 + li;
                                // j side: this particle's contiguous run of incidence slots, in order
                                let (mut fx, mut fy, mut fz) = (fc[li].x, fc[li].y, fc[li].z);
                                let (mut tx, mut ty, mut tz) = (tc[li].x, tc[li].y, tc[li].z);
                                let run = &jout[6 * nl.inc_start[i] as usize
                                    ..6 * nl.inc_start[i + 1] as usize];
                                for o in run.chunks_exact(6) {
                                    fx -= f64::from_bits(o[0].load(Relaxed));
                                    fy -= f64::from_bits(o[1].load(Relaxed));
                                    fz -= f64::from_bits(o[2].load(Relaxed));
                                    tx += f64::from_bits(o[3].load(Relaxed));
                                    ty += f64::from_bits(o[4].load(Relaxed));
                                    tz += f64::from_bits(o[5].load(Relaxed));
                                }
                                let mut f = V3::new(fx, fy, fz);
                                let mut t = V3::new(tx, ty, tz);
                                let (vi, wi) = (vc[li], wv[li]);
                                let (ks, ke) = (cstart[i] as usize, cstart[i + 1] as usize);
                                if ke > ks {
                                    hits.clear();
                                    old_h.clear();
                                    for k in ks..ke {
                                        let lk = k - k0;
                                        old_h.push(hc[lk]);
                                        hc[lk] = V3::zeros();
                                        fwc[lk] = V3::zeros();
                                        twc[lk] = V3::zeros();
                                        let wall = &walls[cwall[k] as usize];
                                        if let Some(h) =
                                            wall_hit(&wall.shape, ctri[k], xc[li], r[i], k)
                                        {
                                            hits.push(h);
                                        }
                                    }
                                    dedup_mesh_hits(&mut hits, cwall, walls);
                                    for h in hits.iter() {
                                        let k = h.k;
                                        let lk = k - k0;
                                        let wall = &walls[cwall[k] as usize];
                                        // history: own, or inherited from a candidate of the same
                                        // wall that was touching last step and is not any more
                                        let mut hist = old_h[k - ks];
                                        if hist == V3::zeros() {
                                            for kk in ks..ke {
                                                if cwall[kk] == cwall[k]
                                                    && old_h[kk - ks] != V3::zeros()
                                                    && !hits.iter().any(|o| o.k == kk)
                                                {
                                                    hist = old_h[kk - ks];
                                                    old_h[kk - ks] = V3::zeros();
                                                    break;
                                                }
                                            }
                                        }
                                        let cc = &pc[mat[i] as usize * nm + wall.material as usize];
                                        let mut vw = wall.motion.velocity_at(h.cp);
                                        let conv = wall.conveyor_m_s;
                                        vw += conv - h.n * conv.dot(&h.n);
                                        let ri = r[i];
                                        let o = contact_core(
                                            cc,
                                            h.n,
                                            h.delta,
                                            ri,
                                            cc.gamma_coef(m[i]),
                                            vi - vw,
                                            wi * ri,
                                            h.delta * (2.0 * ri - h.delta),
                                            &mut hist,
                                            dt,
                                        );
                                        hc[lk] = hist;
                                        let mut tq = -h.n.cross(&o.ft) * ri;
                                        let mut tw_roll = V3::zeros();
                                        if cc.mu_r > 0.0 {
                                            let u = rolling_torque(
                                                cc.mu_r,
                                                o.fn_el,
                                                h.n,
                                                wi - wall.motion.angular_velocity_rad_s,
                                                if cc.rolling_limited {
                                                    ri * inv_i[i]
                                                } else {
                                                    0.0
                                                },
                                                dt,
                                                cc.rolling_effective,
                                            );
                                            tq -= u * ri;
                                            tw_roll = u * ri;
                                        }
                                        f += o.force;
                                        t += tq;
                                        fwc[lk] = -o.force;
                                        twc[lk] =
                                            (h.cp - wall.torque_ref).cross(&(-o.force)) + tw_roll;
                                    }
                                }
                                fc[li] = f;
                                tc[li] = t;
                                // closing half kick of a free sphere (the same arithmetic as the
                                // opening one in `World::drift`)
                                let im = inv_m[i];
                                if let (Some(h), true) = (kick_h, im > 0.0) {
                                    let ih = inv_i[i] * h;
                                    let (v1, w1) = half_kick(vi, wi, f, t, im, ih, g, h);
                                    if next_drift {
                                        // the next step's opening half kick and drift (`World::drift`)
                                        let (v, w) = half_kick(v1, w1, f, t, im, ih, g, h);
                                        vc[li] = v;
                                        wv[li] = w;
                                        let (x, d2, o) =
                                            drift_one(xc[li], v, dt, rc.get(li), lo, hi);
                                        xc[li] = x;
                                        md2 = md2.max(d2);
                                        out |= o;
                                        if !discharges.is_empty() {
                                            out |= discharges.iter().any(|d| {
                                                (0..3).all(|a| x[a] >= d.min[a] && x[a] <= d.max[a])
                                            });
                                        }
                                    } else {
                                        vc[li] = v1;
                                        wv[li] = w1;
                                    }
                                }
                            }
                            (md2, out)
                        },
                    )
                },
            )
        };
        if self.bal[super::PHASE_GATHER].observe(&gather_times) {
            self.tpart[super::PHASE_GATHER].clear();
        }
        self.predrift = next_drift.then(|| {
            (
                predrift.iter().map(|q| q.0).fold(0.0, f64::max),
                predrift.iter().any(|q| q.1),
            )
        });
        let t2 = std::time::Instant::now();
        let s_gather = par::take_part_stats();
        // --- 3. clump sums (member order fixed)
        if !self.bodies.is_empty() {
            let p = &self.p;
            self.bodies.par_iter_mut().with_min_len(256).for_each(|b| {
                let mut f = V3::zeros();
                let mut t = V3::zeros();
                for &k in &b.members {
                    let k = k as usize;
                    f += p.f[k];
                    t += p.t[k] + (p.x[k] - b.x).cross(&p.f[k]);
                }
                b.f = f;
                b.t = t;
            });
        }
        // --- 4. closing half kick of the clump bodies (needs the sums above)
        if let Some(h) = kick_h {
            self.kick_bodies(h, false);
        }
        // --- 5. per-wall force/torque, summed in candidate order (a few thousand terms)
        if !self.walls.is_empty() {
            for w in self.walls.iter_mut() {
                w.force = V3::zeros();
                w.torque = V3::zeros();
            }
            let wc = &self.wc;
            for k in 0..wc.fw.len() {
                let w = &mut self.walls[wc.wall[k] as usize];
                w.force += wc.fw[k];
                w.torque += wc.tw[k];
            }
        }
        let t3 = std::time::Instant::now();
        let s_reduce = par::take_part_stats();
        self.timings.pairs.add((t1 - t0).as_secs_f64(), s_pairs);
        self.timings
            .gather_walls
            .add((t2 - t1).as_secs_f64(), s_gather);
        self.timings.reduce.add((t3 - t2).as_secs_f64(), s_reduce);
        debug_assert!(
            self.p
                .body
                .iter()
                .all(|&b| b == NO_BODY || (b as usize) < self.bodies.len())
        );
    }
}

/// Contact geometry of one wall candidate (sphere at x, radius r).
#[inline]
fn wall_hit(shape: &WallShape, tri: u32, x: V3, r: f64, k: usize) -> Option<WallHit> {
    match shape {
        WallShape::Plane(pl) => {
            let d = (x - pl.point_m).dot(&pl.normal);
            if d < r && d > -r {
                let n = pl.normal.into_inner();
                Some(WallHit {
                    k,
                    tri,
                    delta: r - d,
                    n,
                    cp: x - n * d,
                    feature: Feature::Face,
                })
            } else {
                None
            }
        }
        WallShape::Cylinder(cy) => {
            let rel = x - cy.point_m;
            let a = cy.axis.into_inner();
            let q = rel - a * rel.dot(&a);
            let rho = q.norm();
            let gap = cy.radius_m - rho;
            if gap < r && rho > 0.0 {
                let out = q / rho;
                Some(WallHit {
                    k,
                    tri,
                    delta: r - gap,
                    n: -out,
                    cp: x + out * gap,
                    feature: Feature::Face,
                })
            } else {
                None
            }
        }
        WallShape::Mesh(m) => {
            let t = m.triangles[tri as usize];
            let (q, feature) = closest_on_triangle(
                x,
                m.vertices[t[0] as usize],
                m.vertices[t[1] as usize],
                m.vertices[t[2] as usize],
                t,
            );
            let dv = x - q;
            let d2 = dv.norm_squared();
            if d2 < r * r && d2 > 0.0 {
                let d = d2.sqrt();
                Some(WallHit {
                    k,
                    tri,
                    delta: r - d,
                    n: dv / d,
                    cp: q,
                    feature,
                })
            } else {
                None
            }
        }
    }
}

/// Keeps one contact per shared feature of a mesh: every face contact is kept; an edge
/// contact is dropped when a kept face contact's triangle contains that edge or another kept
/// contact is on the same edge; a vertex contact is dropped when a kept face or edge contains
/// the vertex or it was already kept.
#[allow(clippy::collapsible_match)]
fn dedup_mesh_hits(hits: &mut Vec<WallHit>, cwall: &[u32], walls: &[super::Wall]) {
    if hits.len() < 2 {
        return;
    }
    let mut keep = vec![true; hits.len()];
    for a in 0..hits.len() {
        let wa = cwall[hits[a].k];
        let WallShape::Mesh(mesh) = &walls[wa as usize].shape else {
            continue;
        };
        match hits[a].feature {
            Feature::Face => {}
            Feature::Edge(u, v) => {
                for b in 0..hits.len() {
                    if b == a || !keep[b] || cwall[hits[b].k] != wa {
                        continue;
                    }
                    match hits[b].feature {
                        Feature::Face => {
                            let t = mesh.triangles[hits[b].tri as usize];
                            if t.contains(&u) && t.contains(&v) {
                                keep[a] = false;
                            }
                        }
                        Feature::Edge(u2, v2) if b < a && (u2, v2) == (u, v) => keep[a] = false,
                        _ => {}
                    }
                }
            }
            Feature::Vertex(u) => {
                for b in 0..hits.len() {
                    if b == a || !keep[b] || cwall[hits[b].k] != wa {
                        continue;
                    }
                    match hits[b].feature {
                        Feature::Face => {
                            if mesh.triangles[hits[b].tri as usize].contains(&u) {
                                keep[a] = false;
                            }
                        }
                        Feature::Edge(u2, v2) => {
                            if u2 == u || v2 == u {
                                keep[a] = false;
                            }
                        }
                        Feature::Vertex(u2) if b < a && u2 == u => keep[a] = false,
                        _ => {}
                    }
                }
            }
        }
    }
    let mut idx = 0;
    hits.retain(|_| {
        let k = keep[idx];
        idx += 1;
        k
    });
}
