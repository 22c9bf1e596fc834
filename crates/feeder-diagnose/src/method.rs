//! The diagnosis method: check the data, align, calibrate the machine with priors, then
//! explain what remains with the effect catalogue, decide by evidence and held-out blocks,
//! and report what nothing explains. `docs/diagnose.md` describes it for a reader.

use std::time::Instant;

use rayon::prelude::*;

use feeder_model::recording::{Averaging, Channel, LoadMode, Recording};

use super::checks;
use super::ctx::{ChannelData, Ctx, Fitted, Layout};
use super::explain::{self, Candidate};
use super::model::{Run, StartModel};
use super::signal;

pub use super::diagnosis::*;

/// Where the recording's start is, the mode and the nominal alignment.
struct Aligned {
    mode_basis: String,
    offset: f64,
    offset_source: String,
    offset_known: bool,
    halfwidth: f64,
}

/// Tell loaded from empty and find the switch-on with the nominal machine.
fn align<M: StartModel + ?Sized>(
    ctx: &mut Ctx<'_, M>,
    rec: &Recording,
    opts: &Options,
    interval: f64,
) -> Result<Aligned, DiagnoseError> {
    let t = ctx.t;
    let n = t.len();
    let y = ctx.chans[0].y.clone();
    let coarse = signal::threshold_onset(t, &y, 0.3)
        .ok_or_else(|| DiagnoseError::NothingToSay("the current is never positive".into()))?;
    let (lo, hi) = (coarse - 1.5 - 1.5 * interval, coarse + 0.5 + interval);
    let given = opts.switch_on_s.or(rec.meta.switch_on_s);
    let avg = ctx.chans[0].averaging;
    let offset_of = |ctx: &Ctx<'_, M>, run: &Run, mach: &[f64]| -> f64 {
        match given {
            Some(s) => s,
            None => {
                signal::estimate_offset(
                    |o| {
                        let m = ctx.predict(run, mach, o, Channel::IMotorA, avg);
                        m.iter().zip(&y).map(|(a, b)| (a - b).powi(2)).sum()
                    },
                    lo,
                    hi,
                    (interval / 2.0).clamp(0.005, 0.1),
                )
                .0
            }
        }
    };
    let tail = n * 4 / 5;
    let (mode, mode_basis) = match (opts.mode.or(rec.meta.mode), rec.channel(Channel::FShearKn)) {
        (Some(m), _) => (
            m,
            if opts.mode.is_some() {
                "given on the command line"
            } else {
                "given in the sidecar"
            }
            .to_string(),
        ),
        (None, Some(f)) => {
            let fs = signal::median(&f[tail..]);
            let m = if fs > 10.0 {
                LoadMode::Loaded
            } else {
                LoadMode::Empty
            };
            (
                m,
                format!("detected: running shear force {fs:.1} kN (loaded above 10 kN)"),
            )
        }
        (None, None) => {
            let steady_rec = signal::median(&y[tail..]);
            let mut levels = Vec::new();
            for m in [LoadMode::Loaded, LoadMode::Empty] {
                ctx.set_mode(m);
                let mach = ctx.nominal_machine();
                let run = ctx.run(&mach, &[]).map_err(DiagnoseError::Model)?;
                let off = offset_of(ctx, &run, &mach);
                let cur = ctx.predict(&run, &mach, off, Channel::IMotorA, avg);
                levels.push(signal::median(&cur[tail..]));
            }
            let m = if (steady_rec / levels[0]).ln().abs() <= (steady_rec / levels[1]).ln().abs() {
                LoadMode::Loaded
            } else {
                LoadMode::Empty
            };
            (
                m,
                format!(
                    "detected: running current {steady_rec:.1} A vs nominal machine {:.1} A loaded / {:.1} A empty",
                    levels[0], levels[1]
                ),
            )
        }
    };
    ctx.set_mode(mode);
    let mach = ctx.nominal_machine();
    let run = ctx.run(&mach, &[]).map_err(DiagnoseError::Model)?;
    let offset = offset_of(ctx, &run, &mach);
    let offset_source = match (opts.switch_on_s, rec.meta.switch_on_s) {
        (Some(_), _) => "given on the command line",
        (None, Some(_)) => "given in the sidecar",
        _ => "estimated: fitted with the machine (started from the least-squares alignment of the nominal model)",
    }
    .to_string();
    Ok(Aligned {
        mode_basis,
        offset,
        offset_source,
        offset_known: given.is_some(),
        halfwidth: if given.is_some() {
            1e-6
        } else {
            (1.5 * interval).max(0.3)
        },
    })
}

/// Read the recording into fitted channels (the current first); the shear force only
/// where the belt moves (a load cell's reading at standstill depends on how the hopper
/// rests on the belt, which no model of the drive knows).
fn channels(rec: &Recording, averaging: Averaging) -> Result<Vec<ChannelData>, DiagnoseError> {
    let name = rec.path.display().to_string();
    let i = rec
        .channel(Channel::IMotorA)
        .ok_or_else(|| DiagnoseError::NoCurrent(name.clone()))?;
    let t = &rec.t_s;
    let mut v = vec![ChannelData::new(Channel::IMotorA, t, i, averaging)];
    for ch in [
        Channel::VLineV,
        Channel::NMotorRpm,
        Channel::VBeltMps,
        Channel::PKw,
        Channel::FShearKn,
    ] {
        if let Some(d) = rec.channel(ch) {
            v.push(ChannelData::new(ch, t, d, averaging));
        }
    }
    Ok(v)
}

/// Keep shear rows only where the belt moves: the recorded belt speed, else the nominal
/// model's.
fn restrict_shear_rows<M: StartModel + ?Sized>(ctx: &mut Ctx<'_, M>, offset: f64) {
    let Some(fi) = ctx.chans.iter().position(|c| c.ch == Channel::FShearKn) else {
        return;
    };
    let moving: Vec<bool> = match ctx.chans.iter().find(|c| c.ch == Channel::VBeltMps) {
        Some(v) => v.y.iter().map(|&x| x > 0.02).collect(),
        None => {
            let mach = ctx.nominal_machine();
            match ctx.run(&mach, &[]) {
                Ok(run) => ctx
                    .predict(&run, &mach, offset, Channel::VBeltMps, Averaging::Mean)
                    .iter()
                    .map(|&x| x > 0.02)
                    .collect(),
                Err(_) => vec![true; ctx.t.len()],
            }
        }
    };
    ctx.chans[fi].idx = (0..ctx.t.len()).filter(|&k| moving[k]).collect();
    ctx.rebuild_rows();
}

/// Where the recorded current has settled: 1 s after it last left ±10 % of its final
/// level (at most the start of the last 30 % of the recording).
fn settled_s(t: &[f64], y: &[f64]) -> f64 {
    let n = t.len();
    let level = signal::median(&y[n * 4 / 5..]);
    let last = (0..n)
        .rev()
        .find(|&k| (y[k] - level).abs() > 0.1 * level.abs().max(1.0))
        .map_or(t[0], |k| t[k]);
    (last + 1.0).min(t[(n * 7) / 10])
}

/// The machine parameters that set the levels of steady running.
const LEVELS: [&str; 7] = [
    "supply_v",
    "xm_scale",
    "r_run_scale",
    "lambda_scale",
    "resistance_kn",
    "empty_resistance_kn",
    "shear_kn",
];

/// The motor's parameters, which its electrical run-up identifies.
const MOTOR: [&str; 10] = [
    "supply_v",
    "source_x_ohm",
    "xm_scale",
    "r_run_scale",
    "r_start_scale",
    "x_stator_scale",
    "x_start_scale",
    "x_run_scale",
    "j_motor_kgm2",
    "switch_angle_deg",
];

/// Calibrate the machine. Stage 1 fits the levels of steady running on the settled part of
/// the recording (supply voltage, magnetizing reactance, running-cage resistance, the
/// coupling's λ, resistance, shear) — a neutral machine that every explanation starts
/// from. Stage 2 scans the contactor's closing angle (its misfit is periodic) and fits all
/// machine parameters and the switch-on together (MAP): the calibrated machine.
fn calibrate<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    al: &Aligned,
    opts: &Options,
) -> Result<(Fitted, Vec<f64>), DiagnoseError> {
    let failed = || {
        DiagnoseError::Model("calibration failed: the model did not run at the prior centre".into())
    };
    let mut base = ctx.nominal_machine();
    let t_set = settled_s(ctx.t, &ctx.chans[0].y);
    let keep: Vec<bool> = ctx.rows.t_s.iter().map(|&t| t >= t_set).collect();
    let levels = Layout {
        free: (0..ctx.machine.len())
            .filter(|&i| LEVELS.contains(&ctx.machine[i].name.as_str()))
            .collect(),
        effects: vec![],
    };
    if keep.iter().filter(|k| **k).count() >= 10 {
        let f1 = ctx
            .fit_rows(
                &levels,
                &base,
                &[],
                al.offset,
                1e-6,
                opts.max_iter,
                Some(&keep),
            )
            .ok_or_else(failed)?;
        base = f1.machine;
    }
    if let Some(ia) = ctx
        .machine
        .iter()
        .position(|p| p.name == "switch_angle_deg")
    {
        let angles = [15.0, 45.0, 75.0, 105.0, 135.0, 165.0];
        let best = angles
            .par_iter()
            .filter_map(|&a| {
                let mut m = base.clone();
                m[ia] = a;
                let run = ctx.run(&m, &[]).ok()?;
                let r = ctx.residuals(&run, &m, al.offset);
                Some((r.iter().map(|v| v * v).sum::<f64>(), a))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((_, a)) = best {
            base[ia] = a;
        }
    }
    // the motor's own run-up: inrush to the end of the current's first fall below 40 % of
    // its peak — the motor circuit and the motor-side inertia, before the coupling loads it
    let y = &ctx.chans[0].y;
    let k_peak = (0..y.len())
        .max_by(|&a, &b| y[a].total_cmp(&y[b]))
        .unwrap_or(0);
    let k_end = (k_peak..y.len()).find(|&k| y[k] < 0.4 * y[k_peak]);
    if let Some(k_end) = k_end {
        let t_end = ctx.t[k_end] + 0.1;
        let keep: Vec<bool> = ctx.rows.t_s.iter().map(|&t| t <= t_end).collect();
        let motor = Layout {
            free: (0..ctx.machine.len())
                .filter(|&i| MOTOR.contains(&ctx.machine[i].name.as_str()))
                .collect(),
            effects: vec![],
        };
        if keep.iter().filter(|k| **k).count() >= motor.free.len() + 5
            && let Some(f) = ctx.fit_rows(
                &motor,
                &base,
                &[],
                al.offset,
                al.halfwidth,
                opts.max_iter,
                Some(&keep),
            )
        {
            base = f.machine;
        }
    }
    // the coupling's fill law sets when the load comes on and the belt starts: a coarse
    // grid over it (runs are cheap), the best points start the joint fits
    let grid_starts = fill_grid(ctx, &base, al.offset);
    let neutral = grid_starts.first().cloned().unwrap_or_else(|| base.clone());
    let layout = Layout {
        free: (0..ctx.machine.len()).collect(),
        effects: vec![],
    };
    // coarse samples leave the switch-on and the run-up's length to trade off: start from
    // the aligned switch-on and half a sample either side
    let interval = ctx.mean_interval_s();
    let offsets: Vec<f64> = if interval > 0.1 && al.halfwidth > 1e-3 {
        vec![
            al.offset,
            al.offset - 0.5 * interval,
            al.offset + 0.5 * interval,
        ]
    } else {
        vec![al.offset]
    };
    let starts: Vec<(f64, &Vec<f64>)> = grid_starts
        .iter()
        .enumerate()
        .flat_map(|(k, m)| {
            // the offset starts from the best grid point only
            let offs = if k == 0 {
                offsets.clone()
            } else {
                vec![al.offset]
            };
            offs.into_iter().map(move |o| (o, m))
        })
        .collect();
    let cal = starts
        .par_iter()
        .filter_map(|&(o, m)| {
            // the switch-on's bounds are those of the alignment for every start
            let mut params = ctx.params_of(&layout, m, &[], al.offset, al.halfwidth);
            params[0].start = o;
            ctx.fit_params(&layout, m, params, opts.max_iter.max(FULL_ITER), None)
        })
        .min_by(|a, b| objective(a).total_cmp(&objective(b)))
        .ok_or_else(failed)?;
    Ok((cal, neutral))
}

/// Points of the fill-law grid: drain time constant, working fill at standstill, drain-law
/// exponent (from the prior centres out to ≈ 2.8 prior σ: a fill law far from the data
/// sheet must still be reachable for the joint fit).
const FILL_GRID: [(&str, [f64; 5]); 3] = [
    ("delay_tau_s", [1.5, 3.0, 5.5, 9.0, 16.0]),
    ("initial_fill", [0.3, 0.45, 0.6, f64::NAN, f64::NAN]),
    ("fill_rate_exponent", [0.5, 0.75, 1.0, f64::NAN, f64::NAN]),
];
/// Grid points that start a joint calibration fit.
const GRID_STARTS: usize = 3;

/// The [`GRID_STARTS`] best machines of the fill-law grid about `base` (by weighted misfit
/// and prior), best first; `base` itself when the grid's parameters are not free.
fn fill_grid<M: StartModel + ?Sized>(ctx: &Ctx<'_, M>, base: &[f64], offset: f64) -> Vec<Vec<f64>> {
    let mut points = vec![base.to_vec()];
    for (name, values) in FILL_GRID {
        let Some(i) = ctx.machine.iter().position(|p| p.name == name) else {
            continue;
        };
        points = points
            .iter()
            .flat_map(|m| {
                values.iter().filter(|v| v.is_finite()).map(move |&v| {
                    let mut m = m.clone();
                    m[i] = v;
                    m
                })
            })
            .collect();
    }
    let mut scored: Vec<(f64, Vec<f64>)> = points
        .into_par_iter()
        .filter_map(|m| {
            let run = ctx.run(&m, &[]).ok()?;
            let r = ctx.residuals(&run, &m, offset);
            let prior: f64 = ctx
                .machine
                .iter()
                .zip(&m)
                .filter_map(|(p, &v)| p.prior_z(v))
                .map(|z| z * z)
                .sum();
            Some((r.iter().map(|v| v * v).sum::<f64>() + prior, m))
        })
        .collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    scored.truncate(GRID_STARTS);
    if scored.is_empty() {
        return vec![base.to_vec()];
    }
    scored.into_iter().map(|(_, m)| m).collect()
}

/// Largest widening of a stretch's σ by the model-discrepancy weighting (10 × the noise).
const MAX_DISCREPANCY_S2: f64 = 100.0;

fn layout_all<M: StartModel + ?Sized>(ctx: &Ctx<'_, M>) -> Layout {
    Layout {
        free: (0..ctx.machine.len()).collect(),
        effects: vec![],
    }
}

/// Widen the σ of each transient noise segment (electrical run-up, breakaway and
/// acceleration) by the calibrated machine's misfit there (√s² of its AR(1) noise model, at
/// most 10 ×) and refit the machine; the input fit when the refit fails. Another motor's
/// run-up never matches a data-sheet model to the noise, but steady running is set by
/// levels the calibration fits directly: a misfit there (a ripple, a drift) is physics to
/// explain or report, not model discrepancy, and keeps the measured σ.
fn reweight<M: StartModel + ?Sized>(
    ctx: &mut Ctx<'_, M>,
    layout: &Layout,
    cal: Fitted,
    al: &Aligned,
    opts: &Options,
) -> Fitted {
    let noise = super::evidence::NoiseModel::estimate(&cal.fit.residuals, &ctx.rows);
    let per = ctx
        .rows
        .segment_channel
        .len()
        .checked_div(ctx.rows.n_channels)
        .unwrap_or(1);
    let transient = |g: usize| {
        let s = g % per;
        s > 0 && s + 1 < per
    };
    let mut row = 0;
    for c in 0..ctx.chans.len() {
        let idx = ctx.chans[c].idx.clone();
        for &k in &idx {
            let g = ctx.rows.segment[row];
            if transient(g) {
                ctx.chans[c].sig[k] *= noise.s2[g].min(MAX_DISCREPANCY_S2).sqrt();
            }
            row += 1;
        }
    }
    let params = ctx.params_of(layout, &cal.machine, &[], al.offset, al.halfwidth);
    let mut params = params;
    params[0].start = cal.offset;
    ctx.fit_params(
        layout,
        &cal.machine,
        params,
        opts.max_iter.max(FULL_ITER),
        None,
    )
    .unwrap_or(cal)
}

/// Noise segments: before the switch-on, the electrical run-up, the belt's breakaway and
/// acceleration (to 1 s after full speed), steady running — from the calibrated machine.
fn noise_bounds<M: StartModel + ?Sized>(ctx: &Ctx<'_, M>, cal: &Fitted) -> Vec<f64> {
    let Ok(run) = ctx.run(&cal.machine, &[]) else {
        return vec![cal.offset];
    };
    let ph = phases_of(&run);
    let end = |names: &[&str]| {
        ph.iter()
            .filter(|p| names.contains(&p.0))
            .map(|p| p.2)
            .fold(0.0, f64::max)
    };
    let t_run = end(&["inrush", "run_up"]);
    let t_acc = end(&["breakaway", "acceleration"]).max(t_run) + 1.0;
    vec![cal.offset - 0.05, cal.offset + t_run, cal.offset + t_acc]
}

/// The MAP objective of a fit (data χ² + prior Σz², in the fit's own weights).
fn objective(f: &Fitted) -> f64 {
    f.fit.chi2 + f.fit.prior_chi2
}

/// Iterations of a screening fit of a candidate, of its continuation, and of the machine's
/// own fits. A screening fit shows which explanations are worth finishing; each iteration
/// costs one model run per free parameter.
const SCREEN_ITER: usize = 8;
const FULL_ITER: usize = 30;

/// A fitting start: the machine values to start from and which machine parameters are
/// free (`None`: all).
struct Start<'a> {
    base: Fitted,
    only: Option<&'a [&'a str]>,
    /// The base's Jacobian (switch-on and every machine parameter), for the scans.
    jac: Option<nalgebra::DMatrix<f64>>,
}

/// Fit one effect set from each start and keep the best.
fn fit_best<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    set: &[usize],
    starts: &[Start<'_>],
    effect_starts: impl Fn(&Fitted) -> Vec<Vec<f64>>,
    scan: bool,
    al: &Aligned,
    max_iter: usize,
) -> Option<Candidate> {
    starts
        .iter()
        .filter_map(|st| {
            let b = &st.base;
            explain::fit_set(
                ctx,
                set,
                b,
                effect_starts(b),
                scan,
                al.halfwidth,
                max_iter,
                st.only,
                st.jac.as_ref(),
            )
        })
        .min_by(|a, b| objective(a).total_cmp(&objective(b)))
        .map(|f| Candidate {
            set: set.to_vec(),
            fitted: f,
            score: None,
            unresolved_hz: None,
        })
}

/// Finish a screened candidate: every free parameter, from where the screening ended and
/// from the neutral machine with the screened effect values — missing physics bends the
/// calibrated machine, and a screening that started from it can stay in that bend.
fn finish<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    c: &Candidate,
    neutral: &Fitted,
    al: &Aligned,
) -> Candidate {
    let f = &c.fitted;
    let starts: Vec<Vec<f64>> = f.effects.iter().map(|e| e.params.clone()).collect();
    let mut from_neutral = neutral.clone();
    from_neutral.offset = f.offset;
    [f, &from_neutral]
        .par_iter()
        .filter_map(|b| {
            explain::fit_set(
                ctx,
                &c.set,
                b,
                starts.clone(),
                false,
                al.halfwidth,
                FULL_ITER,
                None,
                None,
            )
        })
        .chain(std::iter::once(f.clone()).par_bridge())
        .min_by(|a, b| objective(a).total_cmp(&objective(b)))
        .map(|g| Candidate {
            set: c.set.clone(),
            fitted: g,
            score: None,
            unresolved_hz: None,
        })
        .unwrap_or_else(|| c.clone())
}

/// Give the machine alone every chance an explanation had: refit it from the machine values
/// of the accepted candidates (their effect parameters absorbed where they stand for
/// machine parameters). A candidate that only found a better machine is no explanation.
fn repolish_machine<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    cands: &mut [Candidate],
    al: &Aligned,
    opts: &Options,
) -> bool {
    let d = explain::decide(cands, opts.thresholds, &ctx.catalogue, &ctx.machine);
    let mut order: Vec<usize> = (1..cands.len()).filter(|&i| d.accepted[i]).collect();
    order.sort_by(|&a, &b| cands[a].m2lnz().total_cmp(&cands[b].m2lnz()));
    order.truncate(2);
    let layout = Layout {
        free: (0..ctx.machine.len()).collect(),
        effects: vec![],
    };
    let m0 = objective(&cands[0].fitted);
    let refits: Vec<Fitted> = order
        .par_iter()
        .filter_map(|&i| {
            let f = &cands[i].fitted;
            let mut base = f.machine.clone();
            for e in &f.effects {
                ctx.model.absorb(e.index, ctx.mode, &e.params, &mut base);
            }
            // one run says whether the machine alone does better from there
            let params = ctx.params_of(&layout, &base, &[], f.offset, al.halfwidth);
            let p: Vec<f64> = params.iter().map(|q| q.start).collect();
            if ctx.objective(&layout, &base, &params, &p)? >= m0 - 0.5 {
                return None;
            }
            ctx.fit(&layout, &base, &[], f.offset, al.halfwidth, FULL_ITER)
        })
        .collect();
    let mut improved = false;
    for r in refits {
        if objective(&r) < objective(&cands[0].fitted) - 0.5 {
            cands[0].fitted = r;
            improved = true;
        }
    }
    improved
}

/// Fit the candidates. Screening: every effect valid in the mode, from the calibrated
/// machine and from the neutral machine — missing physics bends the calibration, and the
/// neutral start is free of that — keeping the better; the three best are then finished. The machine alone
/// is refitted from the accepted ones' values, and pairs of the best accepted one with the
/// next best are fitted last. Returns them with the common noise model.
fn candidates<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    cal: &Fitted,
    neutral: &[f64],
    al: &Aligned,
    opts: &Options,
    block_s: f64,
) -> (Vec<Candidate>, super::evidence::NoiseModel) {
    let mut neutral_fit = cal.clone();
    neutral_fit.machine = neutral.to_vec();
    let neutral_start = neutral_fit.clone();
    let all = Layout {
        free: (0..ctx.machine.len()).collect(),
        effects: vec![],
    };
    let neutral_jac = {
        let params = ctx.params_of(&all, neutral, &[], cal.offset, al.halfwidth);
        let p: Vec<f64> = params.iter().map(|q| q.start).collect();
        let f = |q: &[f64]| -> Option<Vec<f64>> {
            let (off, mach, eff) = ctx.split(&all, neutral, q);
            let run = ctx.run(&mach, &eff).ok()?;
            Some(ctx.residuals(&run, &mach, off))
        };
        f(&p).and_then(|r0| super::fit::jacobian_g(&f, &params, &p, &r0))
    };
    let starts = [
        Start {
            base: cal.clone(),
            only: None,
            jac: Some(cal.fit.jac_g.clone()),
        },
        Start {
            base: neutral_fit,
            only: None,
            jac: neutral_jac,
        },
    ];
    let valid: Vec<usize> = (0..ctx.catalogue.len())
        .filter(|&e| ctx.catalogue[e].modes.contains(&ctx.mode))
        .collect();
    let from: Vec<(&Fitted, Option<&nalgebra::DMatrix<f64>>)> =
        starts.iter().map(|s| (&s.base, s.jac.as_ref())).collect();
    let singles: Vec<Candidate> = valid
        .par_iter()
        .filter_map(|&e| {
            explain::screen(ctx, e, &from, al.halfwidth, SCREEN_ITER).map(|f| Candidate {
                set: vec![e],
                fitted: f,
                score: None,
                unresolved_hz: None,
            })
        })
        .collect();
    let mut cands = vec![Candidate {
        set: vec![],
        fitted: cal.clone(),
        score: None,
        unresolved_hz: None,
    }];
    cands.extend(singles);
    explain::score_all(ctx, &mut cands, al.offset, block_s);
    let mut order: Vec<usize> = (1..cands.len()).collect();
    order.sort_by(|&a, &b| cands[a].m2lnz().total_cmp(&cands[b].m2lnz()));
    order.truncate(3);
    let finished: Vec<(usize, Candidate)> = order
        .par_iter()
        .map(|&i| (i, finish(ctx, &cands[i], &neutral_start, al)))
        .collect();
    for (i, c) in finished {
        cands[i] = c;
    }
    let mut noise = explain::score_all(ctx, &mut cands, al.offset, block_s);
    for _ in 0..2 {
        if !repolish_machine(ctx, &mut cands, al, opts) {
            break;
        }
        noise = explain::score_all(ctx, &mut cands, al.offset, block_s);
    }
    if !opts.pairs {
        return (cands, noise);
    }
    let d = explain::decide(&cands, opts.thresholds, &ctx.catalogue, &ctx.machine);
    // the first effect: the accepted single, else the best single that is strong but
    // needs a machine parameter at a bound (which a second effect may free)
    let strongest = (1..cands.len())
        .filter(|&i| d.strong[i] && cands[i].set.len() == 1)
        .min_by(|&a, &c| cands[a].m2lnz().total_cmp(&cands[c].m2lnz()));
    let Some(b) = d.chosen.or(strongest) else {
        return (cands, noise);
    };
    let first = cands[b].set[0];
    let first_name = &ctx.catalogue[first].name;
    let conflicted = |i: usize| {
        d.conflict[i]
            .as_ref()
            .is_some_and(|(_, z)| z.abs() >= explain::CONFLICT_Z)
    };
    let mut partners: Vec<usize> = (1..cands.len())
        .filter(|&i| {
            i != b
                && cands[i].set.len() == 1
                && &ctx.catalogue[cands[i].set[0]].name != first_name
                && (cands[i].m2lnz() < cands[0].m2lnz() || conflicted(i))
        })
        .collect();
    // conflicts first, then by evidence; one variant per effect
    partners.sort_by(|&a, &c| {
        conflicted(c)
            .cmp(&conflicted(a))
            .then(cands[a].m2lnz().total_cmp(&cands[c].m2lnz()))
    });
    let mut seen: Vec<&str> = Vec::new();
    partners.retain(|&i| {
        let name = ctx.catalogue[cands[i].set[0]].name.as_str();
        let new = !seen.contains(&name);
        seen.push(name);
        new
    });
    partners.truncate(3);
    // a pair only for what the best single leaves above the noise
    let t = ctx.t;
    let sig = &ctx.chans[0].sig;
    let left: Vec<f64> = ctx
        .current_of(&cands[b].fitted)
        .unwrap_or_default()
        .iter()
        .zip(&ctx.chans[0].y)
        .zip(sig)
        .map(|((m, y), s)| (y - m) / s)
        .collect();
    let interval = ctx.mean_interval_s();
    let min_samples = if interval > 0.5 { 2 } else { 3 };
    if left.len() == t.len()
        && signal::excess_windows(t, &left, 1.0, (3.0 * interval).max(0.5), 1.0, min_samples)
            .is_empty()
    {
        return (cands, noise);
    }
    let pair_start = [Start {
        base: cands[b].fitted.clone(),
        only: None,
        jac: None,
    }];
    let pairs: Vec<Candidate> = partners
        .par_iter()
        .filter_map(|&i| {
            let e = cands[i].set[0];
            let p1 = cands[b].fitted.effects[0].params.clone();
            let p2 = cands[i].fitted.effects[0].params.clone();
            fit_best(
                ctx,
                &[first, e],
                &pair_start,
                |_| vec![p1.clone(), p2.clone()],
                false,
                al,
                FULL_ITER,
            )
        })
        .collect();
    cands.extend(pairs);
    let noise = explain::score_all(ctx, &mut cands, al.offset, block_s);
    (cands, noise)
}

/// Diagnose a recording against a drive model. See the module docs for the method.
pub fn diagnose<M: StartModel + ?Sized>(
    rec: &Recording,
    model: &M,
    opts: &Options,
) -> Result<Diagnosis, DiagnoseError> {
    let started = Instant::now();
    let averaging = opts.averaging.unwrap_or(rec.meta.averaging);
    let window_s = opts.window_s.or(rec.meta.window_s);
    let interval = rec.mean_interval_s();
    let chans = channels(rec, averaging)?;
    checks::data(rec, &chans)?;
    let t = &rec.t_s[..];
    let n = t.len();
    let coarse = signal::threshold_onset(t, &chans[0].y, 0.3).unwrap_or(t[0]);
    let t_sim_s = t[n - 1] - (coarse - 1.5 - 3.0 * interval - 0.5) + 1.0;
    let mut ctx = Ctx::new(model, LoadMode::Loaded, t, chans, window_s, t_sim_s);
    let al = align(&mut ctx, rec, opts, interval)?;
    restrict_shear_rows(&mut ctx, al.offset);
    let y = ctx.chans[0].y.clone();
    let avg = ctx.chans[0].averaging;
    let nominal_mach = ctx.nominal_machine();
    let nominal_run = ctx.run(&nominal_mach, &[]).map_err(DiagnoseError::Model)?;
    let nominal_a = ctx.predict(
        &nominal_run,
        &nominal_mach,
        al.offset,
        Channel::IMotorA,
        avg,
    );
    let (cal, neutral) = calibrate(&ctx, &al, opts)?;
    let bounds = noise_bounds(&ctx, &cal);
    ctx.rows.set_segments(&bounds);
    // model discrepancy: where the calibrated machine misses the recording by more than the
    // noise (a data-sheet model's run-up never matches another motor's to 1 %), widen the
    // σ of that stretch of that channel to the misfit it shows, for every model alike, and
    // refit the machine with those weights
    let all = layout_all(&ctx);
    let cal = reweight(&mut ctx, &all, cal, &al, opts);
    let block_s = opts.block_s.max(5.0 * interval);
    let (cands, noise) = candidates(&ctx, &cal, &neutral, &al, opts, block_s);
    let decision = explain::decide(&cands, opts.thresholds, &ctx.catalogue, &ctx.machine);
    // a machine that needs parameters far beyond their priors even with the explanation
    // that fits best — named or not — is another machine
    let best = (0..cands.len())
        .min_by(|&a, &b| cands[a].m2lnz().total_cmp(&cands[b].m2lnz()))
        .unwrap_or(0);
    checks::machine(&ctx, &cands[best].fitted)?;
    super::assemble::assemble(super::assemble::Parts {
        rec,
        ctx: &ctx,
        opts,
        started,
        averaging,
        interval,
        y,
        nominal_a,
        cands,
        decision,
        mode_basis: al.mode_basis,
        offset_source: al.offset_source,
        offset_known: al.offset_known,
        noise,
    })
}
