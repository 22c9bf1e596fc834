//! The particle–particle pair kernel in blocks: a scalar pass finds the touching pairs of a
//! run of rows and copies their inputs into structure-of-arrays buffers, a branch-free pass
//! evaluates the contact law for the whole block (so the compiler can use packed SIMD
//! arithmetic and keeps few values live), and a scalar pass writes histories, the j-side
//! output and the i-side row sums in list order.
//!
//! The law is the one of [`crate::contact::contact_core`] and
//! [`crate::contact::rolling_torque`] (Hertz normal + viscous damping, Mindlin spring with
//! history truncated at Coulomb, constant directional rolling torque with the no-reversal
//! limit, linear cohesion), written with selects instead of branches:
//! - sliding: the stretched spring h with |St h| > μs|Fn| is scaled back onto the Coulomb
//!   limit (history too); sticking: the damped force is limited to μs|Fn| (history kept);
//! - rolling: |τ| = min(μr Fn_el, |ω_rel| / (Δt ρ_lever)), i.e. the constant torque unless
//!   it would reverse the relative rotation within one step (ρ_lever = 0 disables the limit).
//!
//! Sums run in pair-list order whatever the particle range, so results do not depend on the
//! number of threads.

use nalgebra::Vector3;

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

use crate::contact::PairConstants;

type V3 = Vector3<f64>;

/// Contacts per block (the block's arrays, ~10 kB, stay in L1).
pub(crate) const B: usize = 32;

/// Per-material-pair constants of the block pass (0/1 flags as floats for selects).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct KConst {
    c_fn: f64,
    c_st: f64,
    tn: f64,
    mu_s: f64,
    mu_r: f64,
    coh: f64,
    /// 1 with the tangential spring, 0 without.
    tmask: f64,
    /// 1: rolling lever R*, 0: the particle radii.
    eff: f64,
    /// 1: no-reversal limit on, 0: off.
    lim: f64,
    /// Damping prefactor 2√(5/6)|β| and 2E* of [`PairConstants::gamma_coef`].
    damp: f64,
    c_sn: f64,
}

impl KConst {
    pub(crate) fn new(c: &PairConstants) -> Self {
        Self {
            c_fn: c.c_fn,
            c_st: c.c_st,
            tn: c.tn_ratio,
            mu_s: c.mu_s,
            mu_r: c.mu_r,
            coh: c.coh_pi_k,
            tmask: if c.tangential { 1.0 } else { 0.0 },
            eff: if c.rolling_effective { 1.0 } else { 0.0 },
            lim: if c.rolling_limited { 1.0 } else { 0.0 },
            damp: c.damp,
            c_sn: c.c_sn,
        }
    }
}

/// Inputs of one block (structure of arrays).
#[derive(Clone)]
pub(crate) struct BIn {
    dx: [f64; B],
    dy: [f64; B],
    dz: [f64; B],
    d2: [f64; B],
    ri: [f64; B],
    rj: [f64; B],
    mi: [f64; B],
    mj: [f64; B],
    /// R* and γ coefficient, filled by [`prep`] before the block pass.
    reff: [f64; B],
    gam: [f64; B],
    vx: [f64; B],
    vy: [f64; B],
    vz: [f64; B],
    wix: [f64; B],
    wiy: [f64; B],
    wiz: [f64; B],
    wjx: [f64; B],
    wjy: [f64; B],
    wjz: [f64; B],
    iii: [f64; B],
    iij: [f64; B],
    hx: [f64; B],
    hy: [f64; B],
    hz: [f64; B],
}

/// Outputs of one block: new history, force on i, torques on i and j.
#[derive(Clone)]
pub(crate) struct BOut {
    hx: [f64; B],
    hy: [f64; B],
    hz: [f64; B],
    fx: [f64; B],
    fy: [f64; B],
    fz: [f64; B],
    tix: [f64; B],
    tiy: [f64; B],
    tiz: [f64; B],
    tjx: [f64; B],
    tjy: [f64; B],
    tjz: [f64; B],
}

/// Buffers of one block.
pub(crate) struct Block {
    m: usize,
    uniform: bool,
    cidx: [u32; B],
    q: [u32; B],
    row: [u32; B],
    i: BIn,
    o: BOut,
}

impl Block {
    pub(crate) fn new() -> Box<Self> {
        Box::new(Self {
            m: 0,
            uniform: true,
            cidx: [0; B],
            q: [0; B],
            row: [0; B],
            i: BIn {
                dx: [0.0; B],
                dy: [0.0; B],
                dz: [0.0; B],
                d2: [0.0; B],
                ri: [0.0; B],
                rj: [0.0; B],
                mi: [0.0; B],
                mj: [0.0; B],
                reff: [0.0; B],
                gam: [0.0; B],
                vx: [0.0; B],
                vy: [0.0; B],
                vz: [0.0; B],
                wix: [0.0; B],
                wiy: [0.0; B],
                wiz: [0.0; B],
                wjx: [0.0; B],
                wjy: [0.0; B],
                wjz: [0.0; B],
                iii: [0.0; B],
                iij: [0.0; B],
                hx: [0.0; B],
                hy: [0.0; B],
                hz: [0.0; B],
            },
            o: BOut {
                hx: [0.0; B],
                hy: [0.0; B],
                hz: [0.0; B],
                fx: [0.0; B],
                fy: [0.0; B],
                fz: [0.0; B],
                tix: [0.0; B],
                tiy: [0.0; B],
                tiz: [0.0; B],
                tjx: [0.0; B],
                tjy: [0.0; B],
                tjz: [0.0; B],
            },
        })
    }
}

/// Read-only inputs of the kernel over one chunk of rows.
pub(crate) struct Inputs<'a> {
    pub x: &'a [V3],
    pub v: &'a [V3],
    pub w: &'a [V3],
    pub r: &'a [f64],
    /// Contact mass (body mass for clump members) \[kg\].
    pub m: &'a [f64],
    pub inv_i: &'a [f64],
    /// Material index of each particle.
    pub mat: &'a [u16],
    /// Number of materials (pair-constant index = mat_i · nm + mat_j).
    pub nm: usize,
    pub j: &'a [u32],
    pub row_start: &'a [u32],
    pub kc: &'a [KConst],
    /// Incidence slot of each pair (where its j-side output goes in `jout`).
    pub slot: &'a [u32],
    /// j-side output, 6 values (force on i, torque on j) per incidence slot.
    pub jout: &'a [AtomicU64],
    /// The pair-constant index when every particle has the same material.
    pub one_pair: Option<u32>,
    /// (R*, m*) when every particle has the same radius and contact mass.
    pub uniform: Option<(f64, f64)>,
    pub dt: f64,
}

/// Stores the j-side output of a pair at its incidence slot.
#[inline(always)]
fn put(jout: &[AtomicU64], slot: u32, v: [f64; 6]) {
    let s = &jout[6 * slot as usize..6 * slot as usize + 6];
    for (a, x) in s.iter().zip(v) {
        a.store(x.to_bits(), Relaxed);
    }
}

/// Runs the pair kernel over particles `i0 .. i0 + fc.len()` (rows), whose pairs start at
/// list index `q0`; `hc` is the chunk's history slice, `fc`/`tc` receive the i-side sums and
/// the j side goes to each pair's incidence slot of [`Inputs::jout`]; `nc` receives the
/// number of touching pairs of each row; `lc` is the chunk's slice of
/// [`super::PairList::live`] (1: the pair's history or j-side output may be non-zero).
/// Inlined into its caller's [`super::simd::run`] so that it and the block arithmetic
/// are compiled for each clone's CPU features.
#[allow(clippy::needless_range_loop, clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn pair_chunk(
    inp: &Inputs,
    i0: usize,
    q0: usize,
    hc: &mut [V3],
    lc: &mut [u8],
    fc: &mut [V3],
    tc: &mut [V3],
    nc: &mut [u32],
    blk: &mut Block,
) {
    fc.fill(V3::zeros());
    tc.fill(V3::zeros());
    nc.fill(0);
    blk.m = 0;
    blk.uniform = true;
    let (x, v, w, r, m, inv_i) = (inp.x, inp.v, inp.w, inp.r, inp.m, inp.inv_i);
    for li in 0..fc.len() {
        let i = i0 + li;
        let (qs, qe) = (inp.row_start[i] as usize, inp.row_start[i + 1] as usize);
        if qs == qe {
            continue;
        }
        let (xi, vi, wi, ri, mi, iii) = (x[i], v[i], w[i], r[i], m[i], inv_i[i]);
        let mut touching = 0u32;
        for q in qs..qe {
            let j = inp.j[q] as usize;
            let rj = r[j];
            let xj = x[j];
            let (dx, dy, dz) = (xi.x - xj.x, xi.y - xj.y, xi.z - xj.z);
            let rs = ri + rj;
            let d2 = dx * dx + dy * dy + dz * dz;
            let lq = q - q0;
            if d2 >= rs * rs {
                // apart: clear the history and the j-side output only if it was touching
                // (or after a rebuild): a pair that stays apart costs a 1-byte read, not
                // 72 bytes of stores
                if lc[lq] != 0 {
                    lc[lq] = 0;
                    hc[lq] = V3::zeros();
                    put(inp.jout, inp.slot[q], [0.0; 6]);
                }
                continue;
            }
            lc[lq] = 1;
            let c = blk.m;
            if inp.one_pair.is_none() {
                let cidx = (inp.mat[i] as usize * inp.nm + inp.mat[j] as usize) as u32;
                if c == 0 {
                    blk.cidx[0] = cidx;
                } else if cidx != blk.cidx[0] {
                    blk.uniform = false;
                }
                blk.cidx[c] = cidx;
            }
            blk.q[c] = lq as u32;
            blk.row[c] = li as u32;
            blk.i.dx[c] = dx;
            blk.i.dy[c] = dy;
            blk.i.dz[c] = dz;
            blk.i.d2[c] = d2;
            blk.i.ri[c] = ri;
            blk.i.rj[c] = rj;
            blk.i.mi[c] = mi;
            blk.i.mj[c] = m[j];
            let vj = v[j];
            blk.i.vx[c] = vi.x - vj.x;
            blk.i.vy[c] = vi.y - vj.y;
            blk.i.vz[c] = vi.z - vj.z;
            let wj = w[j];
            blk.i.wix[c] = wi.x;
            blk.i.wiy[c] = wi.y;
            blk.i.wiz[c] = wi.z;
            blk.i.wjx[c] = wj.x;
            blk.i.wjy[c] = wj.y;
            blk.i.wjz[c] = wj.z;
            blk.i.iii[c] = iii;
            blk.i.iij[c] = inv_i[j];
            let h = hc[lq];
            blk.i.hx[c] = h.x;
            blk.i.hy[c] = h.y;
            blk.i.hz[c] = h.z;
            blk.m = c + 1;
            touching += 1;
            if blk.m == B {
                flush(inp, blk, q0, hc, fc, tc);
            }
        }
        nc[li] = touching;
    }
    if blk.m > 0 {
        flush(inp, blk, q0, hc, fc, tc);
    }
}

#[inline(always)]
fn flush(inp: &Inputs, blk: &mut Block, q0: usize, hc: &mut [V3], fc: &mut [V3], tc: &mut [V3]) {
    let m = blk.m;
    let one = match inp.one_pair {
        Some(c) => Some(c),
        None if blk.uniform => Some(blk.cidx[0]),
        None => None,
    };
    let dt = inp.dt;
    match (one.map(|c| inp.kc[c as usize]), inp.uniform) {
        // one material pair, alike particles: one R* and one γ for the whole block
        (Some(k), Some((reff, m_eff))) => {
            let g = k.damp * (k.c_sn * m_eff).sqrt();
            blk.i.reff = [reff; B];
            blk.i.gam = [g; B];
        }
        (Some(k), _) => prep(&mut blk.i, inp.uniform, |_| k),
        (None, _) => {
            let (kc, cidx) = (inp.kc, &blk.cidx);
            prep(&mut blk.i, inp.uniform, |c| kc[cidx[c] as usize])
        }
    }
    match one.map(|c| inp.kc[c as usize]) {
        // the common compositions with constants known at compile time: no cohesion,
        // tangential spring on, rolling lever R* (LIGGGHTS) or the particle radii (EDEM)
        Some(k) if k.coh == 0.0 && k.tmask == 1.0 && k.eff == 1.0 => {
            block_math::<true, true, _>(&blk.i, &mut blk.o, dt, |_| k)
        }
        Some(k) if k.coh == 0.0 && k.tmask == 1.0 && k.eff == 0.0 => {
            block_math::<true, false, _>(&blk.i, &mut blk.o, dt, |_| k)
        }
        Some(k) => block_math::<false, false, _>(&blk.i, &mut blk.o, dt, |_| k),
        None => {
            let kc = inp.kc;
            let cidx = blk.cidx;
            block_math::<false, false, _>(&blk.i, &mut blk.o, dt, |c| kc[cidx[c] as usize])
        }
    }
    for c in 0..m {
        let lq = blk.q[c] as usize;
        let li = blk.row[c] as usize;
        hc[lq] = V3::new(blk.o.hx[c], blk.o.hy[c], blk.o.hz[c]);
        let f = V3::new(blk.o.fx[c], blk.o.fy[c], blk.o.fz[c]);
        put(
            inp.jout,
            inp.slot[q0 + lq],
            [f.x, f.y, f.z, blk.o.tjx[c], blk.o.tjy[c], blk.o.tjz[c]],
        );
        fc[li] += f;
        tc[li] += V3::new(blk.o.tix[c], blk.o.tiy[c], blk.o.tiz[c]);
    }
    blk.m = 0;
    blk.uniform = true;
}

/// R* = RiRj/(Ri+Rj) and the damping coefficient γ = damp·√(2E*·m*) of every lane (one
/// value for all lanes when all particles are alike; the same expressions either way).
#[inline(always)]
fn prep<K: Fn(usize) -> KConst>(bi: &mut BIn, uniform: Option<(f64, f64)>, kc: K) {
    match uniform {
        Some((reff, m_eff)) => {
            for c in 0..B {
                let k = kc(c);
                bi.reff[c] = reff;
                bi.gam[c] = k.damp * (k.c_sn * m_eff).sqrt();
            }
        }
        None => {
            for c in 0..B {
                let k = kc(c);
                let (ri, rj, mi, mj) = (bi.ri[c], bi.rj[c], bi.mi[c], bi.mj[c]);
                bi.reff[c] = ri * rj / (ri + rj);
                let m_eff = mi * mj / (mi + mj);
                bi.gam[c] = k.damp * (k.c_sn * m_eff).sqrt();
            }
        }
    }
}

/// Arithmetic of the block pass, written branch-free (selects) so the loop over the block
/// vectorises.
trait Lane:
    Copy
    + std::ops::Add<Output = Self>
    + std::ops::Sub<Output = Self>
    + std::ops::Mul<Output = Self>
    + std::ops::Div<Output = Self>
    + std::ops::Neg<Output = Self>
{
    /// Comparison result.
    type M: Copy;
    fn splat(x: f64) -> Self;
    /// Lanes c .. c + W of an array.
    fn ld(a: &[f64; B], c: usize) -> Self;
    /// Lanes c .. c + W from a function of the lane index.
    fn from_fn(f: impl Fn(usize) -> f64, c: usize) -> Self;
    fn st(self, a: &mut [f64; B], c: usize);
    fn sqrt(self) -> Self;
    /// min(self, o) (o when either is NaN).
    fn min(self, o: Self) -> Self;
    /// max(self, o) (o when either is NaN).
    fn max(self, o: Self) -> Self;
    fn abs(self) -> Self;
    fn gt(self, o: Self) -> Self::M;
    /// a where m, else b.
    fn sel(m: Self::M, a: Self, b: Self) -> Self;
}

impl Lane for f64 {
    type M = bool;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn ld(a: &[f64; B], c: usize) -> Self {
        a[c]
    }
    #[inline(always)]
    fn from_fn(f: impl Fn(usize) -> f64, c: usize) -> Self {
        f(c)
    }
    #[inline(always)]
    fn st(self, a: &mut [f64; B], c: usize) {
        a[c] = self;
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        if self < o { self } else { o }
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        if self > o { self } else { o }
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> bool {
        self > o
    }
    #[inline(always)]
    fn sel(m: bool, a: Self, b: Self) -> Self {
        if m { a } else { b }
    }
}

/// The contact law for all B lanes of the block (branch-free, see the module docs; lanes
/// past the block's fill hold stale values whose results are not used).
#[inline(always)]
/// `FAST`: no cohesion and the tangential spring on (the flags need not be applied);
/// `EFF` (with `FAST`): rolling lever R* on both sides, else the particle radii.
fn block_math<const FAST: bool, const EFF: bool, K: Fn(usize) -> KConst>(
    bi: &BIn,
    bo: &mut BOut,
    dt: f64,
    kc: K,
) {
    for c in 0..B {
        lanes::<f64, FAST, EFF, _>(bi, bo, dt, &kc, c);
    }
}

#[inline(always)]
fn lanes<T: Lane, const FAST: bool, const EFF: bool, K: Fn(usize) -> KConst>(
    bi: &BIn,
    bo: &mut BOut,
    dt: f64,
    kc: &K,
    c: usize,
) {
    let l = |a: &[f64; B]| T::ld(a, c);
    let sp = T::splat;
    let c_fn = T::from_fn(|q| kc(q).c_fn, c);
    let c_st = T::from_fn(|q| kc(q).c_st, c);
    let tn = T::from_fn(|q| kc(q).tn, c);
    let mu_s = T::from_fn(|q| kc(q).mu_s, c);
    let mu_r = T::from_fn(|q| kc(q).mu_r, c);
    let coh = T::from_fn(|q| kc(q).coh, c);
    let tm = T::from_fn(|q| kc(q).tmask, c);
    let eff = T::from_fn(|q| kc(q).eff, c);
    let lim = T::from_fn(|q| kc(q).lim, c);
    let (zero, one, dtv) = (sp(0.0), sp(1.0), sp(dt));
    let d2 = l(&bi.d2);
    let dist = d2.sqrt();
    let inv = one / dist;
    let (nx, ny, nz) = (l(&bi.dx) * inv, l(&bi.dy) * inv, l(&bi.dz) * inv);
    // R* and γ: recomputed per contact by `prep` (not streamed from memory per pair)
    let (ri, rj, reff, gam) = (l(&bi.ri), l(&bi.rj), l(&bi.reff), l(&bi.gam));
    let delta = ri + rj - dist;
    // Hertz + viscous damping (γn = gamma_coef·(R*δ)^¼)
    let sq = (reff * delta).sqrt();
    let fn_el = c_fn * sq * delta;
    let (vrx, vry, vrz) = (l(&bi.vx), l(&bi.vy), l(&bi.vz));
    let vn = vrx * nx + vry * ny + vrz * nz;
    let gn = gam * sq.sqrt();
    let fnc = fn_el - gn * vn;
    // linear cohesion on the overlap circle a² = Ri² − ((d² + Ri² − Rj²)/2d)²
    let fnt = if FAST {
        fnc
    } else {
        let a = (d2 + ri * ri - rj * rj) * (sp(0.5) * inv);
        let a2 = (ri * ri - a * a).max(zero);
        fnc - coh * a2
    };
    // tangential: vt = vrel − n vn − (Ri ωi + Rj ωj) × n
    let (wix, wiy, wiz) = (l(&bi.wix), l(&bi.wiy), l(&bi.wiz));
    let (wjx, wjy, wjz) = (l(&bi.wjx), l(&bi.wjy), l(&bi.wjz));
    let (sx, sy, sz) = (
        wix * ri + wjx * rj,
        wiy * ri + wjy * rj,
        wiz * ri + wjz * rj,
    );
    let vtx = vrx - nx * vn - (sy * nz - sz * ny);
    let vty = vry - ny * vn - (sz * nx - sx * nz);
    let vtz = vrz - nz * vn - (sx * ny - sy * nx);
    let (hx, hy, hz) = (l(&bi.hx), l(&bi.hy), l(&bi.hz));
    let hn = hx * nx + hy * ny + hz * nz;
    let h0x = hx - nx * hn + vtx * dtv;
    let h0y = hy - ny * hn + vty * dtv;
    let h0z = hz - nz * hn + vtz * dtv;
    let st = c_st * sq;
    let (ex, ey, ez) = (-(h0x * st), -(h0y * st), -(h0z * st));
    let fmax = mu_s * fnc.abs();
    let fmax2 = fmax * fmax;
    let f2 = ex * ex + ey * ey + ez * ez;
    // sliding: the spring alone exceeds the Coulomb limit
    let slide = f2.gt(fmax2);
    let gt = gn * tn;
    let (kx, ky, kz) = (ex - vtx * gt, ey - vty * gt, ez - vtz * gt);
    let cx = T::sel(slide, ex, kx);
    let cy = T::sel(slide, ey, ky);
    let cz = T::sel(slide, ez, kz);
    let g2 = kx * kx + ky * ky + kz * kz;
    let c2 = T::sel(slide, f2, g2);
    let scale = T::sel(c2.gt(fmax2), fmax / c2.sqrt(), one);
    let hs = if FAST {
        T::sel(slide, scale, one)
    } else {
        T::sel(slide, scale, one) * tm
    };
    (h0x * hs).st(&mut bo.hx, c);
    (h0y * hs).st(&mut bo.hy, c);
    (h0z * hs).st(&mut bo.hz, c);
    let ts = if FAST { scale } else { scale * tm };
    let (ftx, fty, ftz) = (cx * ts, cy * ts, cz * ts);
    (nx * fnt + ftx).st(&mut bo.fx, c);
    (ny * fnt + fty).st(&mut bo.fy, c);
    (nz * fnt + ftz).st(&mut bo.fz, c);
    // torques: −R n × Ft on each side, plus rolling
    let nfx = ny * ftz - nz * fty;
    let nfy = nz * ftx - nx * ftz;
    let nfz = nx * fty - ny * ftx;
    let (rx, ry, rz) = (wix - wjx, wiy - wjy, wiz - wjz);
    let rn = rx * nx + ry * ny + rz * nz;
    let (ux, uy, uz) = (rx - nx * rn, ry - ny * rn, rz - nz * rn);
    let w2 = ux * ux + uy * uy + uz * uz;
    let wm = w2.sqrt();
    let (rhi, rhj) = match (FAST, EFF) {
        (true, true) => (reff, reff),
        (true, false) => (ri, rj),
        _ => (reff * eff + ri * (one - eff), reff * eff + rj * (one - eff)),
    };
    let lever = lim * (rhi * l(&bi.iii) + rhj * l(&bi.iij));
    let cap = T::sel(lever.gt(zero), wm / (dtv * lever), sp(f64::INFINITY));
    // EDEM: |τ| = μr Fn ρ; LIGGGHTS cdt (lever R*): ω_rel is normalised before its twisting
    // part is removed, |τ| = μr Fn R* |ω⊥| / |ω_rel|
    let c_roll = mu_r * fn_el;
    let c_roll = match (FAST, EFF) {
        (true, true) => c_roll * wm / (rx * rx + ry * ry + rz * rz).sqrt(),
        (true, false) => c_roll,
        _ => T::sel(
            eff.gt(zero),
            c_roll * wm / (rx * rx + ry * ry + rz * rz).sqrt(),
            c_roll,
        ),
    };
    let mag = c_roll.min(cap);
    let kr = T::sel(w2.gt(zero), mag / wm, zero);
    let (uix, uiy, uiz) = (ux * kr, uy * kr, uz * kr);
    (-(nfx * ri) - uix * rhi).st(&mut bo.tix, c);
    (-(nfy * ri) - uiy * rhi).st(&mut bo.tiy, c);
    (-(nfz * ri) - uiz * rhi).st(&mut bo.tiz, c);
    (uix * rhj - nfx * rj).st(&mut bo.tjx, c);
    (uiy * rhj - nfy * rj).st(&mut bo.tjy, c);
    (uiz * rhj - nfz * rj).st(&mut bo.tjz, c);
}
