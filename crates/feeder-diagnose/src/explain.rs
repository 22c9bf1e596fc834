//! Explaining what the calibrated machine leaves: every catalogue effect fitted together
//! with the machine parameters, pairs for what one effect leaves, each scored by its
//! evidence and on held-out blocks; the decision between them, with ambiguity as an answer.

use rayon::prelude::*;

use feeder_model::recording::Channel;

use nalgebra::{DMatrix, DVector};

use super::ctx::{Ctx, Fitted, Layout};
use super::evidence::{self, NoiseModel, Score};
use super::fit::{Param, PriorG, jacobian_g};
use super::model::{EffectInfo, StartModel};

/// Thresholds of the decision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// 2 ln B an effect needs over the model without it (10: "very strong", Kass–Raftery).
    pub evidence: f64,
    /// Explanations closer than this in 2 ln B are not told apart (6: below "strong").
    pub ambiguity: f64,
    /// Share of what the model without an effect leaves above the noise ([`share`]: on the
    /// recorded channel where it removes most, χ² against the measured noise beyond the
    /// channel's number of samples) that the effect has to remove to be named by its
    /// evidence (0.2). Over
    /// thousands of samples a misfit far below the noise — one effect's law patching the
    /// shape of another's — still reaches any evidence threshold; an effect that is named has
    /// to show a fit that improves.
    pub min_share: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            evidence: 10.0,
            ambiguity: 6.0,
            min_share: 0.2,
        }
    }
}

/// One fitted explanation (the calibrated machine has no effects).
#[derive(Debug, Clone)]
pub struct Candidate {
    /// Catalogue indices.
    pub set: Vec<usize>,
    /// The fit.
    pub fitted: Fitted,
    /// Its score under the common noise model.
    pub score: Option<Score>,
    /// The frequency of a mechanical mode one of its effects adds that the recording's
    /// sampling does not resolve ([`resolves`]), Hz; `None` if it adds none or all resolve.
    pub unresolved_hz: Option<f64>,
}

impl Candidate {
    /// An explanation is admissible when it needs no machine parameter at a hard bound far
    /// from its prior ([`Param::pinned`]): one that does asks for another machine.
    pub fn admissible(&self) -> bool {
        self.pins().is_empty()
    }

    /// The machine parameters pinned at a hard bound ([`Param::pinned`]), each with the end
    /// it is pinned at (+1 upper, −1 lower).
    pub fn pins(&self) -> Vec<(&str, i8)> {
        let f = &self.fitted;
        f.params
            .iter()
            .zip(&f.fit.params)
            .filter(|(q, v)| q.pinned(**v))
            .map(|(q, &v)| {
                let upper = q.prior_z(v).is_some_and(|z| z > 0.0);
                (q.name.as_str(), if upper { 1 } else { -1 })
            })
            .collect()
    }

    /// Admissible beside the calibrated machine `m`: every machine parameter this
    /// explanation pins at a hard bound, the calibrated machine pins at the same end or
    /// already puts beyond [`CONFLICT_Z`] towards it. A pin the recording already forces on
    /// the machine without any effect — or a conflict it forces, which the effect's fit then
    /// carries on to the bound — is the recording's: the installed machine differs there from
    /// the catalogue's (another motor's leakage reactance), or physics the catalogue lacks
    /// acts; an effect that keeps it asks for nothing the machine does not already ask for.
    /// An effect that pins a parameter the machine holds within its prior asks for another
    /// machine ([`Candidate::admissible`]). [`decide`] allows this only for a single that
    /// the calibrated machine's own reading names ([`machine_reading`]): that reading of the
    /// effect's parameter is the finding, while an effect fitted from a machine strained to a
    /// bound that reads its parameter only in its own fit is a substitute for the missing
    /// machine freedom.
    pub fn admissible_beside(&self, m: &Candidate) -> bool {
        let base = m.pins();
        let f = &m.fitted;
        let strained = |name: &str, end: i8| {
            f.params
                .iter()
                .zip(&f.fit.params)
                .find(|(q, _)| q.name == name)
                .and_then(|(q, &v)| q.prior_z(v))
                .is_some_and(|z| z * f64::from(end) >= CONFLICT_Z)
        };
        self.pins()
            .iter()
            .all(|p| base.contains(p) || strained(p.0, p.1))
    }

    /// −2 ln Z (∞ if unscored).
    pub fn m2lnz(&self) -> f64 {
        self.score.as_ref().map_or(f64::INFINITY, |s| s.m2lnz)
    }
    /// Cross-validation score (∞ if unscored).
    pub fn cv(&self) -> f64 {
        self.score.as_ref().map_or(f64::INFINITY, |s| s.cv)
    }
}

/// Share of what candidate `r` leaves above the noise that candidate `c` removes, on the
/// recorded channel where it removes most, each against the recording's measured noise:
/// `(χ²_r − χ²_c) / (χ²_r − n)` with `χ² = Σ ((recorded − model)/σ_noise)²` over the n
/// samples of the channel. A channel on which `r` is at the noise — its excess `χ²_r − n`
/// within three standard deviations `√(2n)` of a χ²ₙ variable — has nothing left to
/// explain and counts 0; so does a channel on which `c` removes less than that: an
/// improvement the noise alone makes is no fit that improves. Every channel is looked at
/// because an effect shows where its physics acts: cold oil drag and a soft belt in the speeds and the power, a magnetizing
/// reactance in the current. The fit's own weights are not used: their model floor and the
/// widening of the transient stretches would count a misfit of many σ as noise.
pub fn share(cands: &[Candidate], c: usize, r: usize) -> f64 {
    let (Some(sc), Some(sr)) = (cands[c].score.as_ref(), cands[r].score.as_ref()) else {
        return 0.0;
    };
    sr.noise_chi2
        .iter()
        .zip(&sc.noise_chi2)
        .filter_map(|(&(chi_r, n), &(chi_c, _))| {
            let excess = chi_r - n as f64;
            let scatter = 3.0 * (2.0 * n as f64).sqrt();
            (excess > scatter && chi_c.is_finite() && chi_r - chi_c > scatter)
                .then(|| (chi_r - chi_c) / excess)
        })
        .fold(0.0, f64::max)
}

/// Grid of an effect's start scan, as fractions of each parameter's range in its fit
/// coordinate: one parameter on 10 points, two on 7 × 5; the first point sits just inside
/// the lower bound — the no-effect end of every parameter that does not stand for a
/// machine parameter.
fn scan_grid(n: usize) -> Vec<Vec<f64>> {
    const ONE: [f64; 10] = [0.002, 0.06, 0.16, 0.27, 0.38, 0.5, 0.62, 0.74, 0.86, 0.97];
    const A: [f64; 7] = [0.002, 0.1, 0.25, 0.42, 0.6, 0.78, 0.95];
    const B: [f64; 5] = [0.002, 0.2, 0.5, 0.8, 0.98];
    match n {
        1 => ONE.iter().map(|&x| vec![x]).collect(),
        2 => A
            .iter()
            .flat_map(|&x| B.iter().map(move |&y| vec![x, y]))
            .collect(),
        _ => vec![],
    }
}

/// The start of an effect fit by a profile scan: over a grid of the effect's parameters,
/// each point is simulated once and the machine parameters are moved by one Gauss–Newton
/// step with the Jacobian of the start (a linearised profile over the machine). So an
/// effect's start is judged by how well it fits with a machine that may adapt to it — not
/// with the machine as the start left it, which missing physics may have bent. Returns the
/// start's fit vector with the best point's effect parameters.
fn profile_scan<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    layout: &Layout,
    base: &[f64],
    params: &[Param],
    p0: &[f64],
    j_machine: Option<&DMatrix<f64>>,
) -> Option<(f64, Vec<f64>)> {
    let nm = 1 + layout.free.len();
    let grid = scan_grid(params.len() - nm);
    if grid.is_empty() {
        return None;
    }
    let f = |p: &[f64]| -> Option<Vec<f64>> {
        let (off, mach, eff) = ctx.split(layout, base, p);
        let run = ctx.run(&mach, &eff).ok()?;
        Some(ctx.residuals(&run, &mach, off))
    };
    // the machine part of the Jacobian: the start's own (columns: switch-on, every machine
    // parameter) where it is given, else computed with the effect at its start
    let jm = match j_machine {
        Some(j) if j.ncols() == 1 + ctx.machine.len() && j.nrows() == ctx.rows.len() => {
            let cols: Vec<usize> = std::iter::once(0)
                .chain(layout.free.iter().map(|&i| 1 + i))
                .collect();
            DMatrix::from_fn(j.nrows(), nm, |r, c| j[(r, cols[c])])
        }
        _ => {
            let r0 = f(p0)?;
            let fm = |q: &[f64]| -> Option<Vec<f64>> {
                let mut pp = p0.to_vec();
                pp[..nm].copy_from_slice(q);
                f(&pp)
            };
            jacobian_g(&fm, &params[..nm], &p0[..nm], &r0)?
        }
    };
    let mut a = jm.transpose() * &jm;
    let mut prior_grad = DVector::zeros(nm);
    for (i, q) in params[..nm].iter().enumerate() {
        a[(i, i)] += q.prior_precision();
        if let PriorG::Gauss { sigma, .. } = q.prior {
            prior_grad[i] = q.prior_z(p0[i]).unwrap_or(0.0) / sigma;
        }
    }
    let ch = a.cholesky()?;
    // the grid, and the start itself: for an effect that stands for machine parameters the
    // start is those parameters' calibrated values — the point where the effect explains at
    // least what the calibration did
    let points: Vec<Vec<f64>> = std::iter::once(p0.to_vec())
        .chain(grid.iter().map(|fr| {
            let mut p = p0.to_vec();
            for (k, &x) in fr.iter().enumerate() {
                let q = &params[nm + k];
                let (lo, hi) = q.g_bounds();
                p[nm + k] = q.p(lo + (hi - lo) * x);
            }
            p
        }))
        .collect();
    let tries: Vec<(f64, Vec<f64>)> = points
        .into_par_iter()
        .filter_map(|p| {
            let r = f(&p)?;
            let rv = DVector::from_column_slice(&r);
            let g = jm.transpose() * &rv + &prior_grad;
            let delta = -ch.solve(&g);
            let mut moved = p.clone();
            for i in 0..nm {
                let q = &params[i];
                let (lo, hi) = q.g_bounds();
                let w = hi - lo;
                let gi = (q.g(p0[i]) + delta[i]).clamp(lo + 1e-3 * w, hi - 1e-3 * w);
                moved[i] = q.p(gi);
            }
            let lin = &rv + &jm * &delta;
            let prior: f64 = params
                .iter()
                .zip(&moved)
                .filter_map(|(q, &v)| q.prior_z(v))
                .map(|z| z * z)
                .sum();
            // ranked by the profiled objective; the fit itself starts from the start's
            // machine (one Gauss–Newton step from a poor start can land anywhere)
            Some((lin.norm_squared() + prior, p))
        })
        .collect();
    tries.into_iter().min_by(|a, b| a.0.total_cmp(&b.0))
}

/// Fit an effect set from `base` and the effects' `starts`; with `scan`, from the best
/// point of a [`profile_scan`] (the effects' misfit can be multimodal, e.g. the phase of a
/// belt oscillation, and the start's machine may be bent by what the effect explains).
///
/// `only` restricts the free machine parameters to those named; `j_machine` is the
/// Jacobian of the base (columns: switch-on, every machine parameter) for the scan.
#[allow(clippy::too_many_arguments)]
pub fn fit_set<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    set: &[usize],
    base: &Fitted,
    starts: Vec<Vec<f64>>,
    scan: bool,
    halfwidth: f64,
    max_iter: usize,
    only: Option<&[&str]>,
    j_machine: Option<&DMatrix<f64>>,
) -> Option<Fitted> {
    let layout = Layout {
        free: ctx
            .free_for(set)
            .into_iter()
            .filter(|&i| only.is_none_or(|o| o.contains(&ctx.machine[i].name.as_str())))
            .collect(),
        effects: set.to_vec(),
    };
    let params = ctx.params_of(&layout, &base.machine, &starts, base.offset, halfwidth);
    let mut p: Vec<f64> = params.iter().map(|q| q.start).collect();
    if scan && let Some((_, q)) = profile_scan(ctx, &layout, &base.machine, &params, &p, j_machine)
    {
        p = q;
    }
    fit_from(ctx, &layout, base, &p, halfwidth, max_iter)
}

/// Fit `layout` from the fit vector `p` about `base` (its machine and switch-on).
fn fit_from<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    layout: &Layout,
    base: &Fitted,
    p: &[f64],
    halfwidth: f64,
    max_iter: usize,
) -> Option<Fitted> {
    let (_, machine, effects) = ctx.split(layout, &base.machine, p);
    let effect_starts: Vec<Vec<f64>> = effects.into_iter().map(|e| e.params).collect();
    ctx.fit(
        layout,
        &machine,
        &effect_starts,
        base.offset,
        halfwidth,
        max_iter,
    )
}

/// Screen one effect from several starts (machine values with their Jacobian): a profile
/// scan from each, then one fit from the start and effect values whose profiled objective
/// is lowest.
pub fn screen<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    e: usize,
    starts: &[(&Fitted, Option<&DMatrix<f64>>)],
    halfwidth: f64,
    max_iter: usize,
) -> Option<Fitted> {
    let layout = Layout {
        free: ctx.free_for(&[e]),
        effects: vec![e],
    };
    let best = starts
        .iter()
        .filter_map(|(base, jac)| {
            let es = vec![ctx.model.effect_start(e, ctx.mode, &base.machine)];
            let params = ctx.params_of(&layout, &base.machine, &es, base.offset, halfwidth);
            let p0: Vec<f64> = params.iter().map(|q| q.start).collect();
            profile_scan(ctx, &layout, &base.machine, &params, &p0, *jac)
                .map(|(o, p)| (o, p, *base))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))?;
    let (_, p, base) = best;
    let fitted = fit_from(ctx, &layout, base, &p, halfwidth, max_iter);
    // the scan ranks its points by a linearised profile, which can mislead; an effect that
    // stands for machine parameters explains at least what the first start's machine did
    // with its values, so a fit that ends worse than that point is refitted from there
    let (first, _) = starts.first()?;
    let es = vec![ctx.model.effect_start(e, ctx.mode, &first.machine)];
    let params = ctx.params_of(&layout, &first.machine, &es, first.offset, halfwidth);
    let p0: Vec<f64> = params.iter().map(|q| q.start).collect();
    let at_start = ctx.objective(&layout, &first.machine, &params, &p0);
    match (fitted, at_start) {
        (Some(f), Some(o)) if f.fit.chi2 + f.fit.prior_chi2 <= o => Some(f),
        (f, Some(_)) => ctx
            .fit(
                &layout,
                &first.machine,
                &es,
                first.offset,
                halfwidth,
                max_iter,
            )
            .or(f),
        (f, None) => f,
    }
}

/// Score every candidate under one noise model, estimated from the best-fitting of them.
pub fn score_all<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    cands: &mut [Candidate],
    t_switch_s: f64,
    block_s: f64,
) -> NoiseModel {
    let reference = cands
        .iter()
        .min_by(|a, b| a.fitted.fit.chi2.total_cmp(&b.fitted.fit.chi2))
        .map(|c| c.fitted.fit.residuals.clone())
        .unwrap_or_default();
    let noise = NoiseModel::estimate(&reference, &ctx.rows);
    let blocks = evidence::time_blocks(&ctx.rows, t_switch_s - 0.5, block_s);
    let misfits: Vec<Option<Vec<(f64, usize)>>> = cands
        .par_iter()
        .map(|c| ctx.noise_chi2(&c.fitted))
        .collect();
    for (c, misfit) in cands.iter_mut().zip(misfits) {
        let mut sc = evidence::score(&c.fitted.fit, &c.fitted.params, &ctx.rows, &noise, &blocks);
        sc.noise_chi2 = misfit.unwrap_or_default();
        c.score = Some(sc);
    }
    mark_unresolved(ctx, cands);
    noise
}

/// The highest frequency that samples of `interval_s` resolve, Hz: the Nyquist frequency
/// `1/(2T)`. A recorded interval mean (or interval RMS) also attenuates a mode at that
/// frequency to `sinc(½) = 2/π` of its amplitude; above it the mode aliases and averages
/// away — 1 s SCADA means cannot show a belt swinging at 1–3 Hz.
pub fn nyquist_hz(interval_s: f64) -> f64 {
    0.5 / interval_s.max(1e-9)
}

/// A mode of `mode_hz` leaves a trace in samples of `interval_s`: it lies below their
/// Nyquist frequency ([`nyquist_hz`]). An effect whose signature is a mode above it is not
/// named however well it fits: what it gains comes from the rest of its model (a soft
/// strand's stretch, its damping), not from the mode the data cannot hold.
pub fn resolves(mode_hz: f64, interval_s: f64) -> bool {
    mode_hz < nyquist_hz(interval_s)
}

/// Set [`Candidate::unresolved_hz`] of every candidate for the recording's mean sample
/// interval.
pub fn mark_unresolved<M: StartModel + ?Sized>(ctx: &Ctx<'_, M>, cands: &mut [Candidate]) {
    let interval_s = ctx.mean_interval_s();
    for c in cands.iter_mut() {
        let f = &c.fitted;
        c.unresolved_hz = f
            .effects
            .iter()
            .filter_map(|a| ctx.model.effect_mode_hz(ctx.mode, &f.machine, a))
            .find(|&hz| !resolves(hz, interval_s));
    }
}

/// An unresolved choice between explanations.
#[derive(Debug, Clone, PartialEq)]
pub struct Tie {
    /// Candidate indices that fit equally well.
    pub candidates: Vec<usize>,
}

/// The decision.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Decision {
    /// Candidate index of the accepted explanation (`None`: the calibrated machine).
    pub chosen: Option<usize>,
    /// Explanations that fit as well as the chosen one or as each other.
    pub ties: Vec<Tie>,
    /// Accepted flag per candidate.
    pub accepted: Vec<bool>,
    /// Per candidate: its last effect's prior–data conflict ([`conflict`]) where that
    /// effect stands for a machine parameter.
    pub conflict: Vec<Option<(String, f64)>>,
    /// Per candidate: beats the set without its last effect (by evidence or conflict, and
    /// on the held-out blocks) but needs a machine parameter at a bound — a strong single
    /// effect that another effect may complete.
    pub strong: Vec<bool>,
}

/// Prior–data conflict that names an effect standing for a machine parameter: |z| ≥ 3,
/// two-sided 0.27 % if the prior is right — with the four such parameters of the
/// catalogue about 1 % per recording.
pub const CONFLICT_Z: f64 = 3.0;

/// Held-out loss (−2 ln predictive density) that an effect named by a prior–data conflict
/// may cost: 2, the 84 % point of χ²₁ — what one parameter more moves the held-out score by
/// chance. Where the calibrated machine already moved the parameter the effect stands for
/// (to a value its prior excludes), the effect changes the fit by nothing and the held-out
/// blocks cannot show a gain; they must not show a loss.
pub const CV_TOLERANCE: f64 = 2.0;

/// The prior–data conflict of effect `j` of candidate `c`, for each of its parameters
/// that stands for a machine parameter ([`EffectInfo::beyond`]):
/// ```text
/// z = (g(θ̂) − μ) / √(σ² + s²)
/// ```
/// with θ̂ ± s the effect parameter's estimate under its uniform prior — what the data
/// alone say of the machine parameter — and `N(μ, σ²)` the machine parameter's prior in
/// its fit coordinate g: the standardised distance of the data's estimate in its
/// prior-predictive distribution (Box 1980; Evans & Moshonov 2006). A weak effect — a
/// magnetizing reactance 30 % off the data sheet — gains too little χ² to pay the Occam
/// factor of a uniform prior over the effect's whole physical range, yet is a value the
/// documented prior excludes. An estimate at the effect's own physical bound is no reading
/// of the machine parameter. Returns (machine parameter, z, on the effect's side).
pub fn conflicts(
    c: &Candidate,
    j: usize,
    cat: &[EffectInfo],
    machine: &[Param],
) -> Vec<(String, f64, bool)> {
    let f = &c.fitted;
    let (Some(&e), Some(score)) = (f.layout.effects.get(j), c.score.as_ref()) else {
        return vec![];
    };
    let info = &cat[e];
    let off = f.effect_offset(cat, j);
    info.beyond
        .iter()
        .filter_map(|b| {
            let k = info.params.iter().position(|q| q.name == b.effect_param)?;
            let m = machine.iter().find(|q| q.name == b.machine_param)?;
            let PriorG::Gauss { mu, sigma } = m.prior else {
                return None;
            };
            let v = f.fit.params[off + k];
            // an estimate at the effect's own physical bound says the data want more than
            // the effect can be: no reading of the machine parameter
            if info.params[k].bound_margin(v) < AT_BOUND {
                return None;
            }
            let s_phys = score.sigma_phys(&f.params, &f.fit.params, off + k);
            let s = match m.transform {
                super::fit::Transform::Linear => s_phys,
                super::fit::Transform::Log => s_phys / v.abs().max(1e-300),
            };
            let z = (m.g(v.max(1e-300)) - mu) / (sigma * sigma + s * s).sqrt();
            z.is_finite()
                .then(|| (b.machine_param.clone(), z, b.side.holds(z)))
        })
        .collect()
}

/// The largest prior–data conflict of effect `j` of candidate `c` on the effect's side
/// ([`conflicts`]).
pub fn conflict(
    c: &Candidate,
    j: usize,
    cat: &[EffectInfo],
    machine: &[Param],
) -> Option<(String, f64)> {
    conflicts(c, j, cat, machine)
        .into_iter()
        .filter(|x| x.2)
        .map(|(n, z, _)| (n, z))
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
}

/// The calibrated machine's own prior–data conflict on a parameter that names effect `e`
/// ([`Beyond::machine_conflict_names`]): the machine candidate `m` puts it at
/// `z = (g(θ̂) − μ)/σ ≥` [`CONFLICT_Z`] on the effect's side. The effect then needs no gain
/// over the machine: the two put the parameter at the same place, so evidence and held-out
/// blocks compare a model with itself, and the finding is the machine's reading — a value
/// the documented prior excludes. Returns (machine parameter, z).
pub fn machine_conflict(m: &Candidate, e: usize, cat: &[EffectInfo]) -> Option<(String, f64)> {
    machine_readings(m, e, cat)
        .filter(|&(_, z, pinned)| z.abs() >= CONFLICT_Z && !pinned)
        .map(|(name, z, _)| (name, z))
        .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
}

/// The calibrated machine `m`'s values of the parameters that name effect `e`
/// ([`Beyond::machine_conflict_names`]) on the effect's side of their prior, as (machine
/// parameter, prior z, pinned at a hard bound).
fn machine_readings<'a>(
    m: &'a Candidate,
    e: usize,
    cat: &'a [EffectInfo],
) -> impl Iterator<Item = (String, f64, bool)> + 'a {
    let f = &m.fitted;
    cat.get(e)
        .into_iter()
        .flat_map(|info| info.beyond.iter())
        .filter(|b| b.machine_conflict_names)
        .filter_map(move |b| {
            let (q, &v) = f
                .params
                .iter()
                .zip(&f.fit.params)
                .find(|(q, _)| q.name == b.machine_param)?;
            let z = q.prior_z(v)?;
            b.side
                .holds(z)
                .then(|| (b.machine_param.clone(), z, q.pinned(v)))
        })
}

/// The calibrated machine pins a parameter that names effect `e`
/// ([`Beyond::machine_conflict_names`]) at a hard bound on the effect's side
/// ([`Param::pinned`], beyond [`CONFLICT_Z`] by construction): the recording wants the
/// parameter further than the machine's range reaches. A pin is no reading — where the
/// parameter belongs the machine cannot say — but an effect whose range reaches further can
/// ([`machine_reading`]). Returns (machine parameter, its prior z at the pin).
pub fn machine_pin(m: &Candidate, e: usize, cat: &[EffectInfo]) -> Option<(String, f64)> {
    machine_readings(m, e, cat)
        .find(|r| r.2)
        .map(|(name, z, _)| (name, z))
}

/// The calibrated machine's reading that names the single effect of candidate `i`
/// (`cands[0]` is the calibrated machine), as (machine parameter, prior z):
/// - its own prior–data conflict ([`machine_conflict`]), where the effect's fit reads the
///   parameter on the same side ([`reads_on_its_side`]);
/// - or a pin on the effect's side ([`machine_pin`]), where the effect's fit — not at its
///   own bound — reads the parameter beyond [`CONFLICT_Z`] on that side itself. The pin says
///   the recording wants the parameter at least as far as the machine's range reaches, and
///   the effect, free of that range (and with its own further parameters, a source
///   resistance of its own), says where: one reading of one parameter — a strand softer, a
///   supply weaker than any the data sheet allows. An effect that reads the parameter
///   within its prior is no reading of what the pin asks for.
pub fn machine_reading(
    cands: &[Candidate],
    i: usize,
    cat: &[EffectInfo],
    machine: &[Param],
) -> Option<(String, f64)> {
    let c = &cands[i];
    let &[e] = c.set.as_slice() else {
        return None;
    };
    let readings = conflicts(c, 0, cat, machine);
    if let Some(r) = machine_conflict(&cands[0], e, cat) {
        return reads_on_its_side(&readings, 0.0).then_some(r);
    }
    let (name, z_pin) = machine_pin(&cands[0], e, cat)?;
    let own = readings
        .iter()
        .any(|r| r.0 == name && r.2 && r.1.abs() >= CONFLICT_Z);
    own.then_some((name, z_pin))
}

/// The documented 95 % range of a machine parameter's prior, in prior σ: what the data
/// sheet and the catalogue allow the installed machine.
pub const PRIOR_RANGE_Z: f64 = 1.96;

/// An effect that stands for machine parameters ([`EffectInfo::beyond`]) reads at least one
/// of them on its own side of the prior's centre, at least `z_min` prior σ from it.
/// `readings`: the effect's [`conflicts`]. Effects that stand for no machine parameter (or
/// whose estimate sits at the effect's own bound, which reads nothing) pass.
///
/// With `z_min` 0 this is the side rule: a "soft belt" whose strand comes out stiffer than
/// the data sheet's, or a "fill delay" with a faster drain and more oil at rest, is that
/// machine parameter re-estimated — a better calibration, not missing physics. With
/// [`PRIOR_RANGE_Z`] it is the prior-range rule: a supply reactance, a drain time, a
/// magnetizing reactance or a strand stiffness that the data sheet allows is the machine as
/// installed, however much evidence its refit gains — a second motor's X_m within its
/// tolerance fitted beside a right first effect is a better calibration, not a second effect.
pub fn reads_on_its_side(readings: &[(String, f64, bool)], z_min: f64) -> bool {
    readings.is_empty() || readings.iter().any(|r| r.2 && r.1.abs() >= z_min)
}

/// How close to the end of its physical range a fitted parameter sits to count as at it:
/// 0.5 % of the range in its fit coordinate.
pub const AT_BOUND: f64 = 0.005;

/// The first parameter of effect `j` of candidate `c` fitted at an end of its physical
/// range ([`AT_BOUND`]), if any. Such an effect is not named:
/// - at the lower end of the strength of an effect that stands for no machine parameter
///   (no drag, no drawdown, no lag, a static friction equal to the dynamic) it is absent,
///   and whatever the fit gains comes from the machine refitted from another start;
/// - at any other end the recording asks for a value the effect cannot take — a warm-up
///   slower than any cold oil has (a constant drag), a belt mode damped past ζ 0.5, a
///   magnetizing reactance below 0.6 of the data sheet's — so the gain is that of a
///   misshapen substitute for the machine's own parameters or for physics the catalogue
///   lacks, not a reading of the effect.
pub fn at_bound(c: &Candidate, j: usize, cat: &[EffectInfo]) -> Option<String> {
    let f = &c.fitted;
    let &e = f.layout.effects.get(j)?;
    let off = f.effect_offset(cat, j);
    cat[e]
        .params
        .iter()
        .zip(&f.fit.params[off..])
        .find(|(q, v)| q.bound_margin(**v) < AT_BOUND)
        .map(|(q, _)| q.name.clone())
}

/// 2 ln B of candidate `c` over candidate `r`, and its held-out gain.
pub fn versus(cands: &[Candidate], c: usize, r: usize) -> (f64, f64) {
    (
        cands[r].m2lnz() - cands[c].m2lnz(),
        cands[r].cv() - cands[c].cv(),
    )
}

/// Decide: candidate 0 is the calibrated machine. Every effect of a set must earn its
/// place: none of its parameters is fitted at an end of its range ([`at_bound`]), and the
/// set beats each set without one of its effects (where that was fitted; the calibrated
/// machine for a single) by `evidence`, removes at least `min_share` of what that set
/// leaves above the noise ([`share`]) and reads a machine parameter it stands for outside
/// its prior's 95 % range on its own side ([`reads_on_its_side`] with [`PRIOR_RANGE_Z`])
/// — or, for an effect that stands for a machine parameter, shows a prior–data conflict
/// beyond [`CONFLICT_Z`] — and predicts the held-out blocks better; a single the calibrated
/// machine's own reading names ([`machine_reading`]) earns its place by that reading. A set
/// that adds a mode the samples cannot resolve ([`Candidate::unresolved_hz`]) earns
/// nothing. A single is accepted when it earns its place and is admissible
/// ([`Candidate::admissible`]; beside the calibrated machine,
/// [`Candidate::admissible_beside`], when the machine's own reading names it); a pair
/// when it earns both places, is admissible and its first effect is accepted — or strong
/// alone but inadmissible, the machine standing in for the effect the pair adds.
/// Ties (closer than `ambiguity`) among the accepted sets of the chosen size are reported.
pub fn decide(
    cands: &[Candidate],
    th: Thresholds,
    cat: &[EffectInfo],
    machine: &[Param],
) -> Decision {
    let names = |i: usize| -> Vec<&str> {
        let mut v: Vec<&str> = cands[i].set.iter().map(|&e| cat[e].name.as_str()).collect();
        v.sort_unstable();
        v
    };
    let n = cands.len();
    let mut accepted = vec![false; n];
    let mut strong = vec![false; n];
    let find = |set: &[usize]| cands.iter().position(|c| c.set == set);
    // the calibrated machine's own reading names the single `i`
    let machine_names = |i: usize| machine_reading(cands, i, cat, machine).is_some();
    // effect `j` of candidate `i` is needed: the set without it does worse
    let earns = |i: usize, j: usize| -> bool {
        let s = &cands[i].set;
        let rest: Vec<usize> = s
            .iter()
            .enumerate()
            .filter(|&(k, _)| k != j)
            .map(|(_, &e)| e)
            .collect();
        let Some(r) = (if rest.is_empty() {
            Some(0)
        } else {
            find(&rest)
        }) else {
            return true;
        };
        let (bf, cv) = versus(cands, i, r);
        let readings = conflicts(&cands[i], j, cat, machine);
        let beyond = readings.iter().any(|x| x.2 && x.1.abs() >= CONFLICT_Z);
        // a single effect against the calibrated machine that already needs its parameter
        // beyond the prior
        let machine_reads = rest.is_empty() && machine_names(i);
        at_bound(&cands[i], j, cat).is_none()
            && ((bf >= th.evidence
                && share(cands, i, r) >= th.min_share
                && cv > 0.0
                && reads_on_its_side(&readings, PRIOR_RANGE_Z))
                || (beyond && cv > -CV_TOLERANCE)
                || machine_reads)
    };
    let conflicts: Vec<Option<(String, f64)>> = (0..n)
        .map(|i| match cands[i].set.len() {
            0 => None,
            len => conflict(&cands[i], len - 1, cat, machine),
        })
        .collect();
    for i in 1..n {
        let s = &cands[i].set;
        let all_earn = (0..s.len()).all(|j| earns(i, j));
        if s.len() > 1 {
            let parent = find(&s[..s.len() - 1]).unwrap_or(0);
            if !(accepted[parent] || strong[parent]) {
                continue;
            }
        }
        let all_earn = all_earn && cands[i].unresolved_hz.is_none();
        // a pin the calibrated machine already has bars no single the machine itself names
        let admissible = cands[i].admissible()
            || (s.len() == 1 && machine_names(i) && cands[i].admissible_beside(&cands[0]));
        accepted[i] = all_earn && admissible;
        strong[i] = all_earn && !admissible;
    }
    let best_of = |len: usize| -> Option<usize> {
        (1..n)
            .filter(|&i| accepted[i] && cands[i].set.len() == len)
            .min_by(|&a, &b| cands[a].m2lnz().total_cmp(&cands[b].m2lnz()))
    };
    let mut chosen = best_of(1);
    if let Some(b2) = best_of(2)
        && chosen.is_none_or(|b1| cands[b2].set[0] == cands[b1].set[0])
    {
        chosen = Some(b2);
    }
    let mut ties = Vec::new();
    if let Some(c) = chosen {
        let len = cands[c].set.len();
        let rivals: Vec<usize> = (1..n)
            .filter(|&i| {
                i != c
                    && accepted[i]
                    && cands[i].set.len() == len
                    && names(i) != names(c)
                    && cands[i].m2lnz() - cands[c].m2lnz() < th.ambiguity
            })
            .collect();
        // one rival per explanation (variants of an effect are one)
        let mut seen = vec![names(c)];
        let rivals: Vec<usize> = rivals
            .into_iter()
            .filter(|&i| {
                let n = names(i);
                let new = !seen.contains(&n);
                seen.push(n);
                new
            })
            .collect();
        if !rivals.is_empty() {
            let mut t = vec![c];
            t.extend(rivals);
            ties.push(Tie { candidates: t });
        }
    }
    Decision {
        chosen,
        ties,
        accepted,
        conflict: conflicts,
        strong,
    }
}

/// The candidate the diagnosis ends with: the chosen one; with a tie among single effects
/// the calibrated machine (nothing is named); with a tie among pairs the shared first effect.
pub fn final_index(d: &Decision, cands: &[Candidate]) -> usize {
    let tie_singles = d
        .ties
        .iter()
        .any(|tie| tie.candidates.iter().all(|&c| cands[c].set.len() == 1));
    match (d.chosen, tie_singles) {
        (Some(_), true) | (None, _) => 0,
        (Some(c), false) if !d.ties.is_empty() => {
            let first = cands[c].set[0];
            cands.iter().position(|k| k.set == [first]).unwrap_or(c)
        }
        (Some(c), false) => c,
    }
}

/// Typical measurement noise of a channel, for saying how large a difference would look.
pub fn typical_noise(ch: Channel) -> f64 {
    match ch {
        Channel::IMotorA => 1.3,
        Channel::VLineV => 1.5,
        Channel::NMotorRpm => 1.5,
        Channel::VBeltMps => 0.003,
        Channel::PKw => 0.3,
        Channel::FShearKn => 0.5,
    }
}

/// What measurement would separate two explanations: the channel (recorded or not) where
/// their predictions differ most against its typical noise, when, and the sampling rate
/// that would resolve it.
pub fn separation<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    a: &Fitted,
    b: &Fitted,
    recorded: &[Channel],
    interval_s: f64,
) -> String {
    let (Ok(ra), Ok(rb)) = (
        ctx.run(&a.machine, &a.effects),
        ctx.run(&b.machine, &b.effects),
    ) else {
        return "no model run to compare".into();
    };
    let mut best: Option<(Channel, f64, f64, f64)> = None;
    const DT: f64 = 0.005;
    for ch in Channel::ALL {
        let (Some(x), Some(y)) = (ra.channels.get(&ch), rb.channels.get(&ch)) else {
            continue;
        };
        let (x, y) = (x.uniform(DT), y.uniform(DT));
        let d: Vec<f64> = x.iter().zip(&y).map(|(p, q)| (p - q).abs()).collect();
        let (k, m) = d.iter().enumerate().fold(
            (0, 0.0),
            |acc, (k, &v)| if v > acc.1 { (k, v) } else { acc },
        );
        let z = m / typical_noise(ch);
        let span = d.iter().filter(|&&v| v > 0.5 * m).count() as f64 * DT;
        if best.is_none_or(|b| z > b.1) {
            best = Some((ch, z, k as f64 * DT, span));
        }
    }
    let Some((ch, z, at, span)) = best else {
        return "the model gives no channel to compare".into();
    };
    if z < 2.0 {
        return "no recordable channel separates them (they differ by less than 2 × the typical noise everywhere)".into();
    }
    let rate = (5.0 / span.max(0.02)).ceil();
    let has = recorded.contains(&ch);
    let how = if has && 1.0 / interval_s.max(1e-9) < rate {
        format!(
            "record it at ≥ {rate:.0} Hz (this recording has {:.0} Hz)",
            1.0 / interval_s
        )
    } else if has {
        "it is recorded: the two fit it equally well within the noise model".to_string()
    } else {
        format!("add a `{}` column at ≥ {rate:.0} Hz", ch.column())
    };
    format!(
        "they differ most in `{}` ({:.1} × its typical noise, {:.2} s after switch-on, over ≈ {:.2} s): {how}",
        ch.column(),
        z,
        at,
        span
    )
}

#[cfg(test)]
mod tests;
