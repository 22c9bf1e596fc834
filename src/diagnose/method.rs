//! The diagnosis method (issue 8): align, calibrate the nominal unknowns, locate the residual
//! windows, explain them with the effect catalogue (fits ranked by BIC with a held-out
//! check), and report what nothing explains.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::recording::{Averaging, Channel, LoadMode, Recording};

use super::fit::{FitResult, ParamSpec, bic, fit_bounded};
use super::model::{ActiveEffect, EffectInfo, Run, StartModel, Unknown};
use super::signal::{self, UniformTrace, Window};

/// Options of a diagnosis; `None` fields come from the recording's metadata or the data.
#[derive(Debug, Clone)]
pub struct Options {
    /// Loaded or empty (overrides the sidecar and the detection).
    pub mode: Option<LoadMode>,
    /// Switch-on time on the recording clock, s (overrides sidecar and estimation).
    pub switch_on_s: Option<f64>,
    /// How samples were formed (overrides the sidecar).
    pub averaging: Option<Averaging>,
    /// Averaging window of a sample, s (overrides the sidecar).
    pub window_s: Option<f64>,
    /// Also fit pairs of effects (default true).
    pub pairs: bool,
    /// Minimum BIC improvement for a finding (default 10: "very strong" evidence on
    /// the Kass–Raftery scale).
    pub min_delta_bic: f64,
    /// Fraction of a window's excess χ² an effect must remove to be named (default 0.6).
    pub min_explained: f64,
    /// Model evaluations allowed per candidate fit (default 60).
    pub max_evals: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            mode: None,
            switch_on_s: None,
            averaging: None,
            window_s: None,
            pairs: true,
            min_delta_bic: 10.0,
            min_explained: 0.6,
            max_evals: 60,
        }
    }
}

/// An error of the diagnosis (the recording cannot be compared with the model).
#[derive(Debug, thiserror::Error)]
pub enum DiagnoseError {
    /// No current column.
    #[error("{0}: the recording has no `i_motor_a` column; diagnosis compares the motor current")]
    NoCurrent(String),
    /// The drive model failed.
    #[error("drive model: {0}")]
    Model(String),
    /// The recording is too short or has no start in it.
    #[error("{0}")]
    Data(String),
}

/// A start-up phase of the nominal model, in recording time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Phase {
    /// `inrush`, `run_up`, `breakaway`, `acceleration` or `steady`.
    pub name: &'static str,
    /// [start, end], recording time, s.
    pub window_s: [f64; 2],
}

/// A residual window larger than the noise, in the calibrated model's residual.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ResidualWindow {
    /// [start, end], recording time, s.
    pub window_s: [f64; 2],
    /// RMS of the residual in the window, A.
    pub rms_a: f64,
    /// Phases of the start the window overlaps.
    pub phases: Vec<&'static str>,
}

/// A named effect that explains part of the residual.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finding {
    /// Catalogue name.
    pub effect: String,
    /// Where it acts on the residual, recording time, s.
    pub window_s: [f64; 2],
    /// Fitted parameters.
    pub params: BTreeMap<String, f64>,
    /// One-sigma uncertainty of each parameter (from the Jacobian at the optimum).
    pub params_sigma: BTreeMap<String, f64>,
    /// RMS residual in the window with the calibrated model, A.
    pub rms_before_a: f64,
    /// RMS residual in the window with the improved model, A.
    pub rms_after_a: f64,
    /// BIC of the improved model minus BIC without this effect (negative: evidence for it).
    pub delta_bic: f64,
}

/// A residual no catalogue effect explains.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Unexplained {
    /// [start, end], recording time, s.
    pub window_s: [f64; 2],
    /// `periodic`, `step`, `drift`, `offset` or `irregular`.
    pub kind: String,
    /// Frequency of a periodic residual, Hz.
    pub freq_hz: Option<f64>,
    /// RMS of the residual in the window, A.
    pub rms_a: f64,
    /// Fraction of the window's residual the kind describes.
    pub explained: f64,
}

/// One candidate explanation that was fitted.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    /// Effect names.
    pub effects: Vec<String>,
    /// BIC minus the calibrated baseline's.
    pub delta_bic: f64,
    /// Held-out (odd samples) χ² minus the baseline's.
    pub heldout_delta_chi2: f64,
    /// Best fraction of a residual window's excess χ² removed.
    pub explained: f64,
    /// Fitted parameters.
    pub params: BTreeMap<String, f64>,
    /// Whether it passed the tests (BIC, held-out, explained).
    pub accepted: bool,
}

/// Traces for the plot, on the recording's samples.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Traces {
    /// Recording time, s.
    pub t_s: Vec<f64>,
    /// Recorded current, A.
    pub recorded_a: Vec<f64>,
    /// Nominal model, A.
    pub nominal_a: Vec<f64>,
    /// Calibrated model, A.
    pub calibrated_a: Vec<f64>,
    /// Improved model (calibrated + findings), A.
    pub improved_a: Vec<f64>,
}

/// The result of a diagnosis (the JSON shape of issue 8 plus more keys).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnosis {
    /// Recording file.
    pub recording: String,
    /// Model used.
    pub model: String,
    /// Switch-on time on the recording clock, s.
    pub switch_on_s: f64,
    /// How the switch-on was found.
    pub switch_on_source: String,
    /// `loaded` or `empty`.
    pub mode: LoadMode,
    /// How the mode was decided.
    pub mode_basis: String,
    /// Samples, sampling and averaging used.
    pub samples: usize,
    /// Mean sample interval, s.
    pub interval_s: f64,
    /// Averaging assumed.
    pub averaging: Averaging,
    /// Estimated white noise of the current, A.
    pub noise_a: f64,
    /// RMS residual of the nominal model (aligned, uncalibrated), A.
    pub rms_before_a: f64,
    /// RMS residual after calibration, A.
    pub rms_calibrated_a: f64,
    /// RMS residual of the improved model, A.
    pub rms_after_a: f64,
    /// Calibrated unknowns.
    pub calibrated: BTreeMap<String, f64>,
    /// Their one-sigma uncertainty.
    pub calibrated_sigma: BTreeMap<String, f64>,
    /// Start-up phases of the calibrated model, recording time.
    pub phases: Vec<Phase>,
    /// Residual windows of the calibrated model above the noise.
    pub windows: Vec<ResidualWindow>,
    /// Named effects.
    pub findings: Vec<Finding>,
    /// Residual nothing in the catalogue explains.
    pub unexplained: Vec<Unexplained>,
    /// Every candidate tried, best first.
    pub candidates: Vec<Candidate>,
    /// Model simulations run.
    pub simulations: usize,
    /// Wall time of the diagnosis, s.
    pub runtime_s: f64,
    /// Traces for plotting (not in the JSON).
    #[serde(skip)]
    pub traces: Traces,
}

/// Everything fixed while fitting: data, weights, model, sampling.
struct Ctx<'a, M: StartModel + ?Sized> {
    model: &'a M,
    t: &'a [f64],
    y: Vec<f64>,
    /// Per-sample σ of the current: noise and timing (see [`sample_sigma`]).
    sig: Vec<f64>,
    /// Other channels fitted beside the current: (channel, data, σ).
    others: Vec<(Channel, Vec<f64>, f64)>,
    averaging: Averaging,
    window_s: Option<f64>,
    mode: LoadMode,
    t_sim_s: f64,
    dt_sim_s: f64,
    sims: std::sync::atomic::AtomicUsize,
}

impl<M: StartModel + ?Sized> Ctx<'_, M> {
    fn simulate(&self, levels: &[f64], effects: &[ActiveEffect]) -> Result<Run, String> {
        self.sims.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.model
            .simulate(self.mode, levels, effects, self.t_sim_s, self.dt_sim_s)
    }

    fn resample(&self, run: &Run, ch: Channel, levels: &[f64], offset: f64) -> Vec<f64> {
        let v = run.channels.get(&ch).map(Vec::as_slice).unwrap_or(&[]);
        let before = self.model.before_switch_on(ch, levels, self.mode);
        let before = if before.is_finite() {
            before
        } else {
            v.first().copied().unwrap_or(0.0)
        };
        let tr = UniformTrace {
            dt_s: run.dt_s,
            values: v,
            before,
        };
        signal::resample(&tr, self.t, offset, self.window_s, self.averaging)
    }

    /// Weighted residuals (current first, then other channels) on the samples `idx`.
    fn residuals(&self, run: &Run, levels: &[f64], offset: f64, idx: &[usize]) -> Vec<f64> {
        let m = self.resample(run, Channel::IMotorA, levels, offset);
        let mut r: Vec<f64> = idx
            .iter()
            .map(|&k| (m[k] - self.y[k]) / self.sig[k])
            .collect();
        for (ch, data, s) in &self.others {
            if run.channels.contains_key(ch) {
                let m = self.resample(run, *ch, levels, offset);
                r.extend(idx.iter().map(|&k| (m[k] - data[k]) / s));
            }
        }
        r
    }
}

/// Layout of a fit vector: `[offset, free levels…, effect params…]`.
#[derive(Clone)]
struct Layout {
    free_levels: Vec<usize>,
    effects: Vec<usize>,
    /// Start of the effect parameters, e.g. from the single fits.
    start: Option<Vec<f64>>,
    /// Effect parameters before this index keep their start; the scan covers the rest.
    scan_from: usize,
}

struct FitOut {
    offset: f64,
    levels: Vec<f64>,
    effects: Vec<ActiveEffect>,
    fit: FitResult,
    specs: Vec<ParamSpec>,
}

/// Fit offset, the free levels and the given effects on samples `idx`.
#[allow(clippy::too_many_arguments)]
fn fit_model<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    cat: &[EffectInfo],
    unknowns: &[Unknown],
    base_levels: &[f64],
    offset0: f64,
    offset_halfwidth: f64,
    layout: &Layout,
    idx: &[usize],
    max_evals: usize,
) -> Option<FitOut> {
    let mut specs = vec![ParamSpec {
        name: "switch_on_s".into(),
        lo: offset0 - offset_halfwidth,
        hi: offset0 + offset_halfwidth,
        start: offset0,
    }];
    for &l in &layout.free_levels {
        let u = &unknowns[l].spec;
        specs.push(ParamSpec {
            start: base_levels[l].clamp(u.lo + 1e-6 * (u.hi - u.lo), u.hi - 1e-6 * (u.hi - u.lo)),
            ..u.clone()
        });
    }
    for &e in &layout.effects {
        for p in &cat[e].params {
            specs.push(ParamSpec {
                name: format!("{}.{}", cat[e].name, p.name),
                ..p.clone()
            });
        }
    }
    let split = |p: &[f64]| -> (f64, Vec<f64>, Vec<ActiveEffect>) {
        let mut levels = base_levels.to_vec();
        let mut k = 1;
        for &l in &layout.free_levels {
            levels[l] = p[k];
            k += 1;
        }
        let mut eff = Vec::new();
        for &e in &layout.effects {
            let n = cat[e].params.len();
            eff.push(ActiveEffect {
                index: e,
                params: p[k..k + n].to_vec(),
            });
            k += n;
        }
        (p[0], levels, eff)
    };
    // cache the simulation: the offset needs none
    let cache: RefCell<Option<(Vec<f64>, Run)>> = RefCell::new(None);
    let f = |p: &[f64]| -> Option<Vec<f64>> {
        let (off, levels, eff) = split(p);
        let key = p[1..].to_vec();
        let hit = matches!(cache.borrow().as_ref(), Some((k, _)) if *k == key);
        if !hit {
            let run = ctx.simulate(&levels, &eff).ok()?;
            *cache.borrow_mut() = Some((key, run));
        }
        let c = cache.borrow();
        let run = &c.as_ref()?.1;
        Some(ctx.residuals(run, &levels, off, idx))
    };
    // coarse starts for the effect parameters (their misfit is multimodal, e.g. the phase
    // of a belt oscillation): scan each parameter over 13 points of its range — log-spaced
    // where the range spans more than a decade — one at a time (twice for two or more),
    // then run LM from the best scan point and from the best one at least two grid steps
    // away from it; keep the better fit
    let n_eff_params: usize = specs.len() - 1 - layout.free_levels.len();
    let mut starts: Vec<Vec<f64>> = vec![specs.iter().map(|s| s.start).collect()];
    if let Some(st) = &layout.start {
        let first = 1 + layout.free_levels.len();
        for (k, v) in st.iter().enumerate() {
            if let Some(x) = starts[0].get_mut(first + k) {
                *x = *v;
            }
        }
    }
    if n_eff_params > layout.scan_from {
        let first = 1 + layout.free_levels.len() + layout.scan_from;
        const Q: usize = 13;
        let grid = |j: usize, q: usize| -> f64 {
            let (lo, hi) = (specs[j].lo, specs[j].hi);
            let x = (q as f64 + 0.5) / Q as f64;
            if lo > 0.0 && hi / lo > 10.0 {
                lo * (hi / lo).powf(x)
            } else {
                lo + x * (hi - lo)
            }
        };
        let sse = |p: &[f64]| f(p).map(|r| r.iter().map(|v| v * v).sum::<f64>());
        let mut best_start = starts[0].clone();
        let mut best = sse(&best_start).unwrap_or(f64::INFINITY);
        // (sse, point, parameter index, grid index) of every scanned point
        let mut seen: Vec<(f64, Vec<f64>, usize, usize)> = Vec::new();
        for _ in 0..1 {
            for j in first..specs.len() {
                let base = best_start.clone();
                for q in 0..Q {
                    let mut p = base.clone();
                    p[j] = grid(j, q);
                    if let Some(e) = sse(&p) {
                        seen.push((e, p.clone(), j, q));
                        if e < best {
                            best = e;
                            best_start = p;
                        }
                    }
                }
            }
        }
        starts = vec![best_start.clone()];
        // the best point of the scans that is far from the best start in its own parameter
        let far = |p: &Vec<f64>, j: usize, q: usize| -> bool {
            let _ = p;
            let bq = (0..Q)
                .min_by(|&a, &b| {
                    (grid(j, a) - best_start[j])
                        .abs()
                        .total_cmp(&(grid(j, b) - best_start[j]).abs())
                })
                .unwrap_or(0);
            q.abs_diff(bq) >= 2
        };
        if let Some(second) = seen
            .iter()
            .filter(|(_, p, j, q)| far(p, *j, *q))
            .min_by(|a, b| a.0.total_cmp(&b.0))
        {
            starts.push(second.1.clone());
        }
    }
    let mut fit: Option<FitResult> = None;
    for st in &starts {
        let sp: Vec<ParamSpec> = specs
            .iter()
            .zip(st)
            .map(|(s, &v)| {
                let w = s.hi - s.lo;
                ParamSpec {
                    start: v.clamp(s.lo + 1e-6 * w, s.hi - 1e-6 * w),
                    ..s.clone()
                }
            })
            .collect();
        if let Some(r) = fit_bounded(&f, &sp, max_evals)
            && fit.as_ref().is_none_or(|b| r.sse < b.sse)
        {
            fit = Some(r);
        }
        // at the noise level already (χ²/n ≤ 1.3): another start cannot do materially better
        if fit.as_ref().is_some_and(|b| b.sse <= 1.3 * b.n as f64) {
            break;
        }
    }
    let fit = fit?;
    let (offset, levels, effects) = split(&fit.params);
    Some(FitOut {
        offset,
        levels,
        effects,
        fit,
        specs,
    })
}

fn window_of(t: &[f64], a: f64, b: f64) -> Window {
    let i0 = t.partition_point(|&x| x < a);
    let i1 = t.partition_point(|&x| x <= b);
    Window {
        t0_s: a,
        t1_s: b,
        i0,
        i1,
    }
}

fn rms_in(r: &[f64], w: &Window) -> f64 {
    signal::rms(&r[w.i0..w.i1.min(r.len())])
}

/// Start-up phases of a run (model time), from its speed channels if present.
fn phases_of(run: &Run) -> Vec<(&'static str, f64, f64)> {
    let i = run.current();
    let n = i.len();
    if n < 4 {
        return vec![];
    }
    let dt = run.dt_s;
    let t_end = n as f64 * dt;
    let tail = &i[(n * 4 / 5)..];
    let steady = signal::median(tail);
    let peak_k = (0..n.min((1.0 / dt) as usize + 1))
        .max_by(|&a, &b| i[a].total_cmp(&i[b]))
        .unwrap_or(0);
    // inrush: until the current first falls below the mean of peak and steady
    let half = 0.5 * (i[peak_k] + steady);
    let t_inrush = (peak_k..n)
        .find(|&k| i[k] < half)
        .map(|k| k as f64 * dt)
        .unwrap_or(0.2);
    // run-up of the motor: until the current is within 10 % of its final value for good
    let t_runup = (0..n)
        .rev()
        .find(|&k| (i[k] - steady).abs() > 0.1 * steady.max(1.0))
        .map(|k| (k + 1) as f64 * dt)
        .unwrap_or(t_inrush)
        .max(t_inrush);
    let mut out = vec![("inrush", 0.0, t_inrush)];
    if let Some(v) = run.channels.get(&Channel::VBeltMps) {
        let vf = signal::median(&v[(n * 4 / 5)..]);
        let t_of = |frac: f64| {
            v.iter()
                .position(|&x| x > frac * vf)
                .map(|k| k as f64 * dt)
                .unwrap_or(t_end)
        };
        let t_move = t_of(0.02).max(t_inrush);
        let t_break = t_of(0.10).max(t_move);
        let t_full = t_of(0.98).max(t_break);
        if t_move > t_inrush {
            out.push(("run_up", t_inrush, t_move));
        }
        out.push(("breakaway", t_move, t_break));
        out.push(("acceleration", t_break, t_full));
        out.push(("steady", t_full.max(t_runup), t_end));
    } else {
        out.push(("run_up", t_inrush, t_runup));
        out.push(("steady", t_runup, t_end));
    }
    out
}

/// Timing uncertainty of a sample, s: the model's output resolution and the recorder's
/// clock jitter (1 ms). Where the current changes fast (inrush) this, not the noise,
/// bounds how well any model can match a sample.
pub const TIMING_S: f64 = 1e-3;

/// Relative accuracy of the model's current (1 %): what a model fitted to a data sheet
/// can promise at best, and the accuracy class of a good clamp meter.
pub const MODEL_REL: f64 = 0.01;

/// Per-sample σ: `√(σ² + (δt·dy/dt)² + (ε·y)²)` with `dy/dt` from central differences of
/// the recording, δt = [`TIMING_S`] and ε = [`MODEL_REL`].
pub fn sample_sigma(t: &[f64], y: &[f64], sigma: f64) -> Vec<f64> {
    let n = y.len();
    (0..n)
        .map(|k| {
            let a = k.saturating_sub(1);
            let b = (k + 1).min(n - 1);
            let slope = if b > a {
                (y[b] - y[a]) / (t[b] - t[a])
            } else {
                0.0
            };
            (sigma * sigma + (TIMING_S * slope).powi(2) + (MODEL_REL * y[k]).powi(2)).sqrt()
        })
        .collect()
}

/// Diagnose a recording against a drive model. See the module docs for the method.
pub fn diagnose<M: StartModel + ?Sized>(
    rec: &Recording,
    model: &M,
    opts: &Options,
) -> Result<Diagnosis, DiagnoseError> {
    let started = Instant::now();
    let name = rec.path.display().to_string();
    let y = rec
        .channel(Channel::IMotorA)
        .ok_or_else(|| DiagnoseError::NoCurrent(name.clone()))?
        .to_vec();
    let t = &rec.t_s[..];
    let n = t.len();
    if n < 8 {
        return Err(DiagnoseError::Data(format!(
            "{name}: {n} samples; diagnosis needs at least 8"
        )));
    }
    let averaging = opts.averaging.unwrap_or(rec.meta.averaging);
    let window_s = opts.window_s.or(rec.meta.window_s);
    let interval = rec.mean_interval_s();
    // noise: high-pass MAD, floored at 0.5 % of the running level (instrument accuracy and
    // the model's own error; a clamp meter is a 1–2 % instrument)
    let sigma = signal::noise_sigma(&y).max(1e-3);
    let sig = sample_sigma(t, &y, sigma);
    let rn = |r: &[f64]| -> Vec<f64> { r.iter().zip(&sig).map(|(a, s)| a / s).collect() };
    let mut others = Vec::new();
    for ch in [
        Channel::VLineV,
        Channel::NMotorRpm,
        Channel::VBeltMps,
        Channel::PKw,
    ] {
        if let Some(d) = rec.channel(ch) {
            let lv = signal::median(d).abs();
            let s = signal::noise_sigma(d).max(0.005 * lv).max(1e-3);
            others.push((ch, d.to_vec(), s));
        }
    }
    // model sampling: the recording's resolution (a few model points per sample), at
    // least one supply cycle (the model's RMS is per cycle)
    let dt_sim_s = 0.005;
    let mut ctx = Ctx {
        model,
        t,
        y: y.clone(),
        sig: sig.clone(),
        others,
        averaging,
        window_s,
        mode: LoadMode::Loaded,
        t_sim_s: 0.0,
        dt_sim_s,
        sims: Default::default(),
    };
    // --- 1. align and tell the mode ------------------------------------------------------
    let coarse = signal::threshold_onset(t, &y, 0.3)
        .ok_or_else(|| DiagnoseError::Data(format!("{name}: the current is never positive")))?;
    let lo = coarse - 1.5 - 1.5 * interval;
    let hi = coarse + 0.5 + interval;
    ctx.t_sim_s = t[n - 1] - lo + 1.0;
    let modes: Vec<LoadMode> = match opts.mode.or(rec.meta.mode) {
        Some(m) => vec![m],
        None => vec![LoadMode::Loaded, LoadMode::Empty],
    };
    let all = (0..n).collect::<Vec<_>>();
    let mut per_mode = Vec::new();
    for &m in &modes {
        ctx.mode = m;
        let levels: Vec<f64> = model.unknowns(m).iter().map(|u| u.spec.start).collect();
        let run = ctx.simulate(&levels, &[]).map_err(DiagnoseError::Model)?;
        let cur = |off: f64| ctx.resample(&run, Channel::IMotorA, &levels, off);
        let (off, _) = match opts.switch_on_s.or(rec.meta.switch_on_s) {
            Some(s) => (s, 0.0),
            None => signal::estimate_offset(
                |o| cur(o).iter().zip(&y).map(|(a, b)| (a - b).powi(2)).sum(),
                lo,
                hi,
                (interval / 2.0).clamp(0.01, 0.1),
            ),
        };
        let m_cur = cur(off);
        let tail0 = n * 4 / 5;
        let steady_model = signal::median(&m_cur[tail0..]);
        per_mode.push((m, levels, run, off, steady_model));
    }
    let steady_rec = signal::median(&y[n * 4 / 5..]);
    let pick = per_mode
        .iter()
        .enumerate()
        .min_by(|a, b| {
            let da = (steady_rec / a.1.4).ln().abs();
            let db = (steady_rec / b.1.4).ln().abs();
            da.total_cmp(&db)
        })
        .map(|(k, _)| k)
        .unwrap_or(0);
    let mode_basis = if modes.len() == 1 {
        if opts.mode.is_some() {
            "given on the command line".to_string()
        } else {
            "given in the sidecar".to_string()
        }
    } else {
        format!(
            "detected: running current {:.1} A vs nominal model {:.1} A loaded / {:.1} A empty",
            steady_rec, per_mode[0].4, per_mode[1].4
        )
    };
    let (mode, nominal_levels, nominal_run, off_nominal, _) = per_mode.swap_remove(pick);
    ctx.mode = mode;
    let switch_on_source = if opts.switch_on_s.is_some() {
        "given on the command line"
    } else if rec.meta.switch_on_s.is_some() {
        "given in the sidecar"
    } else {
        "estimated: least squares of the resampled nominal model over the offset"
    }
    .to_string();
    let offset_known = opts.switch_on_s.or(rec.meta.switch_on_s).is_some();
    let nominal_a = ctx.resample(&nominal_run, Channel::IMotorA, &nominal_levels, off_nominal);
    let r_nominal: Vec<f64> = nominal_a.iter().zip(&y).map(|(m, d)| d - m).collect();
    let rms_before_a = signal::rms(&r_nominal);

    // --- 2. calibrate the nominal unknowns on the steady running part ---------------------
    let unknowns = model.unknowns(mode);
    let cat = model.catalogue();
    let free_levels: Vec<usize> = unknowns
        .iter()
        .enumerate()
        .filter(|(_, u)| u.needs.is_none_or(|c| rec.channel(c).is_some()))
        .map(|(k, _)| k)
        .collect();
    let ph = phases_of(&nominal_run);
    let t_steady_model = ph
        .iter()
        .find(|p| p.0 == "steady")
        .map(|p| p.1 + 1.0)
        .unwrap_or(0.0);
    let steady_idx: Vec<usize> = (0..n)
        .filter(|&k| t[k] - off_nominal >= t_steady_model)
        .collect();
    let cal_idx = if steady_idx.len() >= 5 {
        steady_idx
    } else {
        all.clone()
    };
    let halfwidth = if offset_known {
        1e-6
    } else {
        (1.5 * interval).max(0.3)
    };
    let cal = fit_model(
        &ctx,
        &cat,
        &unknowns,
        &nominal_levels,
        off_nominal,
        1e-6,
        &Layout {
            free_levels: free_levels.clone(),
            effects: vec![],
            start: None,
            scan_from: 0,
        },
        &cal_idx,
        opts.max_evals,
    )
    .ok_or_else(|| DiagnoseError::Model("calibration failed".into()))?;
    let cal_levels = cal.levels.clone();
    // re-align with the calibrated levels on the whole record
    let cal_run = ctx
        .simulate(&cal_levels, &[])
        .map_err(DiagnoseError::Model)?;
    let mut switch_on_s = if offset_known {
        off_nominal
    } else {
        let cur = |off: f64| ctx.resample(&cal_run, Channel::IMotorA, &cal_levels, off);
        signal::estimate_offset(
            |o| cur(o).iter().zip(&y).map(|(a, b)| (a - b).powi(2)).sum(),
            off_nominal - halfwidth,
            off_nominal + halfwidth,
            (interval / 2.0).clamp(0.01, 0.1),
        )
        .0
    };
    let calibrated_a = ctx.resample(&cal_run, Channel::IMotorA, &cal_levels, switch_on_s);
    let r_cal: Vec<f64> = calibrated_a.iter().zip(&y).map(|(m, d)| d - m).collect();
    let rms_calibrated_a = signal::rms(&r_cal);
    let mut calibrated = BTreeMap::new();
    let mut calibrated_sigma = BTreeMap::new();
    for (k, u) in unknowns.iter().enumerate() {
        calibrated.insert(u.spec.name.clone(), cal_levels[k]);
        if let Some(j) = free_levels.iter().position(|&l| l == k) {
            calibrated_sigma.insert(u.spec.name.clone(), cal.fit.sigma[1 + j]);
        }
    }
    let phases: Vec<Phase> = phases_of(&cal_run)
        .into_iter()
        .map(|(nm, a, b)| Phase {
            name: nm,
            window_s: [a + switch_on_s, (b + switch_on_s).min(t[n - 1])],
        })
        .collect();
    let phases_over = |w: &Window| -> Vec<&'static str> {
        phases
            .iter()
            .filter(|p| p.window_s[0] <= w.t1_s && p.window_s[1] >= w.t0_s)
            .map(|p| p.name)
            .collect()
    };

    // --- 3. locate ------------------------------------------------------------------------
    let smooth_s = (3.0 * interval).max(0.5);
    let min_samples = if interval > 0.5 { 2 } else { 3 };
    let wins = signal::excess_windows(t, &rn(&r_cal), 1.0, smooth_s, 1.0, min_samples);
    let windows: Vec<ResidualWindow> = wins
        .iter()
        .map(|w| ResidualWindow {
            window_s: [w.t0_s, w.t1_s],
            rms_a: rms_in(&r_cal, w),
            phases: phases_over(w),
        })
        .collect();

    let mut findings = Vec::new();
    let mut candidates = Vec::new();
    let mut improved_a = calibrated_a.clone();
    if !wins.is_empty() {
        // --- 4. explain ----------------------------------------------------------------------
        let even: Vec<usize> = (0..n).step_by(2).collect();
        let odd: Vec<usize> = (1..n).step_by(2).collect();
        let hw = halfwidth;
        let base = fit_model(
            &ctx,
            &cat,
            &unknowns,
            &cal_levels,
            switch_on_s,
            hw,
            &Layout {
                free_levels: free_levels.clone(),
                effects: vec![],
                start: None,
                scan_from: 0,
            },
            &even,
            opts.max_evals,
        )
        .ok_or_else(|| DiagnoseError::Model("baseline fit failed".into()))?;
        let score = |fo: &FitOut| -> Option<(f64, f64, Vec<f64>)> {
            // full-data χ² and held-out χ² with the parameters fitted on the even samples
            let run = ctx.simulate(&fo.levels, &fo.effects).ok()?;
            let r_all = ctx.residuals(&run, &fo.levels, fo.offset, &all);
            let chi_all: f64 = r_all.iter().map(|v| v * v).sum();
            let r_odd = ctx.residuals(&run, &fo.levels, fo.offset, &odd);
            let chi_odd: f64 = r_odd.iter().map(|v| v * v).sum();
            let cur = ctx.resample(&run, Channel::IMotorA, &fo.levels, fo.offset);
            Some((chi_all, chi_odd, cur))
        };
        let n_res = ctx
            .residuals(&cal_run, &cal_levels, switch_on_s, &all)
            .len();
        let (chi_base, chi_base_odd, _) =
            score(&base).ok_or_else(|| DiagnoseError::Model("baseline failed".into()))?;
        let k_base = base.specs.len();
        let bic_base = bic(chi_base, k_base, n_res);
        // the largest fraction of a window's excess χ² (over the reference residual) that a
        // model removes
        let explained_vs = |cur: &[f64], r_ref: &[f64], wins: &[Window]| -> f64 {
            wins.iter()
                .map(|w| {
                    let before: f64 = (w.i0..w.i1).map(|k| (r_ref[k] / sig[k]).powi(2)).sum();
                    let after: f64 = (w.i0..w.i1)
                        .map(|k| ((y[k] - cur[k]) / sig[k]).powi(2))
                        .sum();
                    let nw = w.len() as f64;
                    let excess = (before - nw).max(1e-9);
                    (1.0 - (after - nw).max(0.0) / excess).clamp(0.0, 1.0)
                })
                .fold(0.0, f64::max)
        };
        struct Scored {
            effects: Vec<usize>,
            fo: FitOut,
            delta_bic: f64,
            heldout: f64,
            explained: f64,
            cur: Vec<f64>,
            chi: f64,
        }
        let try_set =
            |set: Vec<usize>, start: Option<Vec<f64>>, scan_from: usize| -> Option<Scored> {
                let fo = fit_model(
                    &ctx,
                    &cat,
                    &unknowns,
                    &cal_levels,
                    switch_on_s,
                    hw,
                    &Layout {
                        free_levels: free_levels.clone(),
                        effects: set.clone(),
                        start,
                        scan_from,
                    },
                    &even,
                    opts.max_evals,
                )?;
                let (chi, chi_odd, cur) = score(&fo)?;
                let delta_bic = bic(chi, fo.specs.len(), n_res) - bic_base;
                Some(Scored {
                    effects: set,
                    heldout: chi_odd - chi_base_odd,
                    explained: explained_vs(&cur, &r_cal, &wins),
                    fo,
                    delta_bic,
                    cur,
                    chi,
                })
            };
        let valid: Vec<usize> = (0..cat.len())
            .filter(|&e| cat[e].modes.contains(&mode))
            .collect();
        let mut singles: Vec<Scored> = valid
            .par_iter()
            .filter_map(|&e| try_set(vec![e], None, 0))
            .collect();
        singles.sort_by(|a, b| a.delta_bic.total_cmp(&b.delta_bic));
        let ln_odd = (odd.len().max(2) as f64).ln();
        let passes = |s: &Scored, ref_bic: f64, ref_heldout: f64, ref_chi: f64, k_extra: usize| {
            let _ = ref_chi;
            s.delta_bic - ref_bic < -opts.min_delta_bic
                && s.heldout - ref_heldout < -(k_extra as f64) * ln_odd
        };
        let mut chosen: Option<Scored> = None;
        let mut accepted_flags: Vec<(Vec<usize>, bool)> = Vec::new();
        for s in &singles {
            let ok = passes(s, 0.0, 0.0, chi_base, cat[s.effects[0]].params.len())
                && s.explained >= opts.min_explained;
            accepted_flags.push((s.effects.clone(), ok));
        }
        let best_single = singles
            .iter()
            .position(|s| accepted_flags.iter().any(|(e, ok)| *ok && *e == s.effects));
        let mut pair_scored: Vec<Scored> = Vec::new();
        if let Some(b) = best_single {
            let s1 = &singles[b];
            let first = s1.effects[0];
            // smallest set: a second effect only for what the first leaves above the noise
            let r1: Vec<f64> = s1.cur.iter().zip(&y).map(|(m, d)| d - m).collect();
            let wins1 = signal::excess_windows(t, &rn(&r1), 1.0, smooth_s, 1.0, min_samples);
            if opts.pairs && !wins1.is_empty() {
                // the first effect starts at its fit, the partner's parameters are scanned
                // with it in place (its single fit saw the first effect's residual)
                let partners: Vec<usize> = singles
                    .iter()
                    .filter(|s| s.effects[0] != first && s.delta_bic < 0.0)
                    .map(|s| s.effects[0])
                    .collect();
                let p1 = s1.fo.effects[0].params.clone();
                pair_scored = partners
                    .par_iter()
                    .filter_map(|&p| {
                        let st: Vec<f64> = p1
                            .iter()
                            .copied()
                            .chain(cat[p].params.iter().map(|s| s.start))
                            .collect();
                        try_set(vec![first, p], Some(st), p1.len())
                    })
                    .collect();
                for p in pair_scored.iter_mut() {
                    p.explained = explained_vs(&p.cur, &r1, &wins1);
                }
                pair_scored.sort_by(|a, b| a.delta_bic.total_cmp(&b.delta_bic));
            }
            let mut best_pair = None;
            for (k, p) in pair_scored.iter().enumerate() {
                let extra = cat[p.effects[1]].params.len();
                // the partner must add evidence beyond the single and explain most of what
                // the single leaves
                let ok = passes(p, s1.delta_bic, s1.heldout, s1.chi, extra)
                    && p.explained >= opts.min_explained;
                accepted_flags.push((p.effects.clone(), ok));
                if ok && best_pair.is_none() {
                    best_pair = Some(k);
                }
            }
            chosen = Some(match best_pair {
                Some(k) => pair_scored.swap_remove(k),
                None => singles.swap_remove(b),
            });
        }
        // candidate summary (best first)
        let summarise = |s: &Scored| {
            let mut params = BTreeMap::new();
            for (spec, v) in s.fo.specs.iter().zip(&s.fo.fit.params) {
                params.insert(spec.name.clone(), *v);
            }
            Candidate {
                effects: s.effects.iter().map(|&e| cat[e].name.clone()).collect(),
                delta_bic: s.delta_bic,
                heldout_delta_chi2: s.heldout,
                explained: s.explained,
                params,
                accepted: accepted_flags.iter().any(|(e, ok)| *ok && *e == s.effects),
            }
        };
        candidates.extend(singles.iter().map(summarise));
        candidates.extend(pair_scored.iter().map(summarise));
        if let Some(c) = &chosen {
            candidates.push(summarise(c));
        }
        candidates.sort_by(|a, b| a.delta_bic.total_cmp(&b.delta_bic));
        candidates.dedup_by(|a, b| a.effects == b.effects);

        if let Some(c) = chosen {
            improved_a = c.cur.clone();
            // re-align with the effects in (e.g. a meter lag delays the apparent onset the
            // nominal alignment saw), by the same unweighted least squares as step 1
            if !offset_known && let Ok(run) = ctx.simulate(&c.fo.levels, &c.fo.effects) {
                let cur = |off: f64| ctx.resample(&run, Channel::IMotorA, &c.fo.levels, off);
                let (off, _) = signal::estimate_offset(
                    |o| cur(o).iter().zip(&y).map(|(a, b)| (a - b).powi(2)).sum(),
                    c.fo.offset - halfwidth,
                    c.fo.offset + halfwidth,
                    (interval / 2.0).clamp(0.01, 0.1),
                );
                switch_on_s = off;
                improved_a = cur(off);
            }
            let r_imp: Vec<f64> = improved_a.iter().zip(&y).map(|(m, d)| d - m).collect();
            for (j, ae) in c.fo.effects.iter().enumerate() {
                let info = &cat[ae.index];
                // the model without this effect: where it acts and what it is worth
                let rest: Vec<ActiveEffect> =
                    c.fo.effects
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| *i != j)
                        .map(|(_, e)| e.clone())
                        .collect();
                let Ok(run_wo) = ctx.simulate(&c.fo.levels, &rest) else {
                    continue;
                };
                let cur_wo = ctx.resample(&run_wo, Channel::IMotorA, &c.fo.levels, switch_on_s);
                let r_wo = ctx.residuals(&run_wo, &c.fo.levels, c.fo.offset, &all);
                let chi_wo: f64 = r_wo.iter().map(|v| v * v).sum();
                let k_wo = c.fo.specs.len() - info.params.len();
                let delta_bic = bic(c.chi, c.fo.specs.len(), n_res) - bic(chi_wo, k_wo, n_res);
                let acts: Vec<usize> = (0..n)
                    .filter(|&k| (improved_a[k] - cur_wo[k]).abs() > sig[k])
                    .collect();
                let (a, b) = match (acts.first(), acts.last()) {
                    (Some(&a), Some(&b)) => (a, b),
                    _ => continue,
                };
                // its window: the residual windows it acts in, else where it acts
                let act_w = Window {
                    t0_s: t[a],
                    t1_s: t[b],
                    i0: a,
                    i1: b + 1,
                };
                let inside: Vec<&Window> = wins.iter().filter(|w| w.overlap(&act_w) > 0).collect();
                let w = match (inside.first(), inside.last()) {
                    (Some(f), Some(l)) => window_of(t, f.t0_s, l.t1_s),
                    _ => act_w,
                };
                let mut params = BTreeMap::new();
                let mut params_sigma = BTreeMap::new();
                let off = 1
                    + free_levels.len()
                    + c.fo.effects[..j]
                        .iter()
                        .map(|e| cat[e.index].params.len())
                        .sum::<usize>();
                for (i, p) in info.params.iter().enumerate() {
                    params.insert(p.name.clone(), ae.params[i]);
                    params_sigma.insert(p.name.clone(), c.fo.fit.sigma[off + i]);
                }
                findings.push(Finding {
                    effect: info.name.clone(),
                    window_s: [w.t0_s, w.t1_s],
                    params,
                    params_sigma,
                    rms_before_a: rms_in(&r_cal, &w),
                    rms_after_a: rms_in(&r_imp, &w),
                    delta_bic,
                });
            }
            // the levels refitted together with the effects
            for (k, u) in unknowns.iter().enumerate() {
                calibrated.insert(u.spec.name.clone(), c.fo.levels[k]);
            }
        }
    }
    let r_imp: Vec<f64> = improved_a.iter().zip(&y).map(|(m, d)| d - m).collect();
    let rms_after_a = signal::rms(&r_imp);

    // --- 5. what nothing explains ---------------------------------------------------------
    let mut unexplained = Vec::new();
    if !wins.is_empty() {
        for w in signal::excess_windows(t, &rn(&r_imp), 1.0, smooth_s, 1.0, min_samples) {
            let c = signal::characterise(&t[w.i0..w.i1], &r_imp[w.i0..w.i1], sigma);
            unexplained.push(Unexplained {
                window_s: [w.t0_s, w.t1_s],
                kind: c.kind.to_string(),
                freq_hz: c.freq_hz,
                rms_a: c.rms,
                explained: c.explained,
            });
        }
    }
    let simulations = ctx.sims.load(std::sync::atomic::Ordering::Relaxed);
    Ok(Diagnosis {
        recording: name,
        model: model.name(),
        switch_on_s,
        switch_on_source,
        mode,
        mode_basis,
        samples: n,
        interval_s: interval,
        averaging,
        noise_a: sigma,
        rms_before_a,
        rms_calibrated_a,
        rms_after_a,
        calibrated,
        calibrated_sigma,
        phases,
        windows,
        findings,
        unexplained,
        candidates,
        simulations,
        runtime_s: started.elapsed().as_secs_f64(),
        traces: Traces {
            t_s: t.to_vec(),
            recorded_a: y,
            nominal_a,
            calibrated_a,
            improved_a,
        },
    })
}
