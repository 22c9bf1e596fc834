//! Assembling the [`Diagnosis`] from the fitted candidates and the decision: the
//! calibration table, the findings with where they act and what they were tested against,
//! ambiguities with what would separate them, what nothing explains, and the verdict.

use std::collections::BTreeMap;
use std::time::Instant;

use feeder_model::recording::{Averaging, Channel, Recording};

use super::ctx::{Ctx, Fitted};
use super::diagnosis::{
    Ambiguity, CalibratedParam, CandidateReport, DiagnoseError, Diagnosis, Finding, Options, Phase,
    ResidualWindow, Traces, Unexplained, Unresolvable, phases_of,
};
use super::explain::{self, Candidate, Decision};
use super::model::StartModel;
use super::signal::{self, Window};

/// Everything [`assemble`] needs.
pub struct Parts<'a, 'b, M: StartModel + ?Sized> {
    /// The recording.
    pub rec: &'a Recording,
    /// The fitting context.
    pub ctx: &'a Ctx<'b, M>,
    /// Options.
    pub opts: &'a Options,
    /// When the diagnosis started.
    pub started: Instant,
    /// Averaging assumed.
    pub averaging: Averaging,
    /// Mean sample interval, s.
    pub interval: f64,
    /// Recorded current.
    pub y: Vec<f64>,
    /// Nominal model's current.
    pub nominal_a: Vec<f64>,
    /// Candidates, the calibrated machine first.
    pub cands: Vec<Candidate>,
    /// The decision.
    pub decision: Decision,
    /// How the mode was decided.
    pub mode_basis: String,
    /// How the switch-on was found.
    pub offset_source: String,
    /// Whether the switch-on was given.
    pub offset_known: bool,
    /// The common noise model of the comparison.
    pub noise: super::evidence::NoiseModel,
}

fn window_of(t: &[f64], a: f64, b: f64) -> Window {
    Window {
        t0_s: a,
        t1_s: b,
        i0: t.partition_point(|&x| x < a),
        i1: t.partition_point(|&x| x <= b),
    }
}

fn rms_in(r: &[f64], w: &Window) -> f64 {
    signal::rms(&r[w.i0.min(r.len())..w.i1.min(r.len())])
}

fn set_name<M: StartModel + ?Sized>(ctx: &Ctx<'_, M>, set: &[usize]) -> String {
    set.iter()
        .map(|&e| ctx.catalogue[e].name.clone())
        .collect::<Vec<_>>()
        .join(" + ")
}

/// The machine parameters of a fitted model with prior, posterior and shift.
fn calibration_table<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    c: &Candidate,
) -> Vec<CalibratedParam> {
    let f = &c.fitted;
    let mut out = Vec::new();
    for (j, &i) in f.layout.free.iter().enumerate() {
        let p = &f.params[1 + j];
        let v = f.fit.params[1 + j];
        let sigma = c
            .score
            .as_ref()
            .map_or(f64::NAN, |s| s.sigma_phys(&f.params, &f.fit.params, 1 + j));
        let prior = ctx.model.machine_prior(&ctx.machine[i].name);
        let (centre, p95, unit, source) = match &prior {
            Some(pr) => {
                let (a, b) = pr.interval_95();
                (pr.centre(), [a, b], pr.unit.clone(), pr.source.clone())
            }
            None => (
                p.start,
                [p.lo, p.hi],
                String::new(),
                "uniform over its bounds (nothing is known about it)".to_string(),
            ),
        };
        out.push(CalibratedParam {
            name: p.name.clone(),
            unit,
            prior: centre,
            prior_95: p95,
            posterior: v,
            posterior_sigma: sigma,
            shift_sigma: p.prior_z(v).unwrap_or(0.0),
            pinned: p.pinned(v),
            source,
        });
    }
    out
}

/// Normalised current residual of a fitted model (data − model, and over σ).
fn current_residual<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    f: &Fitted,
    y: &[f64],
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let m = ctx.current_of(f).unwrap_or_else(|| vec![0.0; y.len()]);
    let r: Vec<f64> = y.iter().zip(&m).map(|(d, m)| d - m).collect();
    let rn = r
        .iter()
        .zip(&ctx.chans[0].sig)
        .map(|(a, s)| a / s)
        .collect();
    (m, r, rn)
}

/// One finding: effect `j` of the chosen candidate.
fn finding<M: StartModel + ?Sized>(
    p: &Parts<'_, '_, M>,
    chosen: usize,
    j: usize,
    improved: &[f64],
    r_cal: &[f64],
    r_imp: &[f64],
    wins: &[Window],
) -> Option<Finding> {
    let (ctx, cands) = (p.ctx, &p.cands);
    let c = &cands[chosen];
    let f = &c.fitted;
    let e = f.layout.effects[j];
    let info = &ctx.catalogue[e];
    let score = c.score.as_ref()?;
    // the model without this effect: the candidate of the other effects
    let rest: Vec<usize> = c.set.iter().copied().filter(|&x| x != e).collect();
    let parent = cands.iter().position(|k| k.set == rest).unwrap_or(0);
    let (ev, cv) = explain::versus(cands, chosen, parent);
    let without = &cands[parent].fitted;
    let cur_wo = ctx.current_of(without)?;
    let t = ctx.t;
    let sig = &ctx.chans[0].sig;
    let acts: Vec<usize> = (0..t.len())
        .filter(|&k| (improved[k] - cur_wo[k]).abs() > sig[k])
        .collect();
    let w = match (acts.first(), acts.last()) {
        (Some(&a), Some(&b)) => {
            let act = Window {
                t0_s: t[a],
                t1_s: t[b],
                i0: a,
                i1: b + 1,
            };
            let inside: Vec<&Window> = wins.iter().filter(|w| w.overlap(&act) > 0).collect();
            match (inside.first(), inside.last()) {
                (Some(x), Some(y)) => window_of(t, x.t0_s, y.t1_s),
                _ => act,
            }
        }
        _ => window_of(t, t[0], t[t.len() - 1]),
    };
    let off = f.effect_offset(&ctx.catalogue, j);
    let mut params = BTreeMap::new();
    let mut params_sigma = BTreeMap::new();
    for (i, q) in info.params.iter().enumerate() {
        params.insert(q.name.clone(), f.fit.params[off + i]);
        params_sigma.insert(
            q.name.clone(),
            score.sigma_phys(&f.params, &f.fit.params, off + i),
        );
    }
    // how far beyond the machine's prior the data alone put the parameters it stands for
    let beyond: BTreeMap<String, f64> = explain::conflicts(c, j, &ctx.catalogue, &ctx.machine)
        .into_iter()
        .map(|(n, z, _)| (n, z))
        .collect();
    // the machine parameters it trades off against most
    let mut corr: Vec<(String, f64)> = Vec::new();
    for (mj, &mi) in f.layout.free.iter().enumerate() {
        let r = (0..info.params.len())
            .map(|i| score.correlation(off + i, 1 + mj))
            .fold(0.0f64, |a, b| if b.abs() > a.abs() { b } else { a });
        corr.push((ctx.machine[mi].name.clone(), r));
    }
    corr.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
    corr.truncate(3);
    Some(Finding {
        effect: info.name.clone(),
        description: info.description.clone(),
        variant: info.variant.clone(),
        window_s: [w.t0_s, w.t1_s],
        params,
        params_sigma,
        rms_before_a: rms_in(r_cal, &w),
        rms_after_a: rms_in(r_imp, &w),
        evidence_2lnb: ev,
        heldout_gain: cv,
        beyond_prior_sigma: beyond,
        machine_conflict_sigma: if rest.is_empty() {
            explain::machine_reading(cands, chosen, &ctx.catalogue, &ctx.machine)
                .into_iter()
                .collect()
        } else {
            BTreeMap::new()
        },
        tested_against: corr,
    })
}

fn ambiguities<M: StartModel + ?Sized>(p: &Parts<'_, '_, M>) -> Vec<Ambiguity> {
    let recorded: Vec<Channel> = p.ctx.chans.iter().map(|c| c.ch).collect();
    p.decision
        .ties
        .iter()
        .map(|tie| {
            let sep = if tie.candidates.len() >= 2 {
                explain::separation(
                    p.ctx,
                    &p.cands[tie.candidates[0]].fitted,
                    &p.cands[tie.candidates[1]].fitted,
                    &recorded,
                    p.interval,
                )
            } else {
                String::new()
            };
            Ambiguity {
                effects: tie
                    .candidates
                    .iter()
                    .map(|&c| set_name(p.ctx, &p.cands[c].set))
                    .collect(),
                evidence_2lnb: tie
                    .candidates
                    .iter()
                    .map(|&c| explain::versus(&p.cands, c, 0).0)
                    .collect(),
                separate_by: sep,
            }
        })
        .collect()
}

/// Build the diagnosis.
pub fn assemble<M: StartModel + ?Sized>(p: Parts<'_, '_, M>) -> Result<Diagnosis, DiagnoseError> {
    let ctx = p.ctx;
    let t = ctx.t;
    let n = t.len();
    let y = &p.y;
    let cal = &p.cands[0];
    let (calibrated_a, r_cal, rn_cal) = current_residual(ctx, &cal.fitted, y);
    let smooth_s = (3.0 * p.interval).max(0.5);
    let min_samples = if p.interval > 0.5 { 2 } else { 3 };
    let wins = signal::excess_windows(t, &rn_cal, 1.0, smooth_s, 1.0, min_samples);
    let cal_run = ctx
        .run(&cal.fitted.machine, &[])
        .map_err(DiagnoseError::Model)?;
    let switch_on = cal.fitted.offset;
    let phases: Vec<Phase> = phases_of(&cal_run)
        .into_iter()
        .map(|(nm, a, b)| Phase {
            name: nm,
            window_s: [a + switch_on, (b + switch_on).min(t[n - 1])],
        })
        .collect();
    let windows: Vec<ResidualWindow> = wins
        .iter()
        .map(|w| ResidualWindow {
            window_s: [w.t0_s, w.t1_s],
            rms_a: rms_in(&r_cal, w),
            phases: phases
                .iter()
                .filter(|ph| ph.window_s[0] <= w.t1_s && ph.window_s[1] >= w.t0_s)
                .map(|ph| ph.name)
                .collect(),
        })
        .collect();
    let final_idx = explain::final_index(&p.decision, &p.cands);
    let fin = &p.cands[final_idx];
    let (improved_a, r_imp, rn_imp) = current_residual(ctx, &fin.fitted, y);
    let findings: Vec<Finding> = (0..fin.set.len())
        .filter_map(|j| finding(&p, final_idx, j, &improved_a, &r_cal, &r_imp, &wins))
        .collect();
    let ambiguous = ambiguities(&p);
    let noise_a = ctx.chans[0].noise;
    let mut unexplained = Vec::new();
    for w in signal::excess_windows(t, &rn_imp, 1.0, smooth_s, 1.0, min_samples) {
        let c = signal::characterise(&t[w.i0..w.i1], &r_imp[w.i0..w.i1], noise_a);
        unexplained.push(Unexplained {
            window_s: [w.t0_s, w.t1_s],
            kind: c.kind.to_string(),
            freq_hz: c.freq_hz,
            rms_a: c.rms,
            explained: c.explained,
        });
    }
    let calibration = calibration_table(ctx, fin);
    let calibrated = calibration
        .iter()
        .map(|c| (c.name.clone(), c.posterior))
        .collect();
    let calibrated_sigma = calibration
        .iter()
        .map(|c| (c.name.clone(), c.posterior_sigma))
        .collect();
    let mut candidates: Vec<CandidateReport> = (1..p.cands.len())
        .map(|i| {
            let c = &p.cands[i];
            let (ev, cv) = explain::versus(&p.cands, i, 0);
            let mut params = BTreeMap::new();
            for (q, v) in c.fitted.params.iter().zip(&c.fitted.fit.params) {
                if q.name.contains('.') {
                    params.insert(q.name.clone(), *v);
                }
            }
            CandidateReport {
                effects: c
                    .set
                    .iter()
                    .map(|&e| ctx.catalogue[e].name.clone())
                    .collect(),
                evidence_2lnb: ev,
                heldout_gain: cv,
                params,
                share_removed: explain::share(&p.cands, i, 0),
                beyond_prior_sigma: (0..c.set.len())
                    .flat_map(|j| explain::conflicts(c, j, &ctx.catalogue, &ctx.machine))
                    .map(|(n, z, _)| (n, z))
                    .collect(),
                pinned: c.pins().iter().map(|(n, _)| n.to_string()).collect(),
                noise_chi2: c
                    .score
                    .as_ref()
                    .map(|s| {
                        ctx.chans
                            .iter()
                            .zip(&s.noise_chi2)
                            .map(|(ch, &x)| (ch.ch.column().to_string(), x))
                            .collect()
                    })
                    .unwrap_or_default(),
                accepted: p.decision.accepted[i],
                unresolved_mode_hz: c.unresolved_hz,
            }
        })
        .collect();
    let nyquist_hz = explain::nyquist_hz(p.interval);
    let mut not_resolved: Vec<Unresolvable> = Vec::new();
    for c in p.cands.iter().filter(|c| c.set.len() == 1) {
        let (Some(hz), name) = (c.unresolved_hz, &ctx.catalogue[c.set[0]].name) else {
            continue;
        };
        if not_resolved.iter().any(|u| &u.effect == name) {
            continue;
        }
        not_resolved.push(Unresolvable {
            effect: name.clone(),
            mode_hz: hz,
            nyquist_hz,
            needs: format!(
                "samples at ≥ {:.0} Hz (its mode at {hz:.2} Hz needs two samples per period)",
                (2.0 * hz).ceil()
            ),
        });
    }
    candidates.sort_by(|a, b| b.evidence_2lnb.total_cmp(&a.evidence_2lnb));
    let rms_after_a = signal::rms(&r_imp);
    let residual_sigma = residual_by_stretch(ctx, &fin.fitted);
    let verdict = verdict(&findings, &ambiguous, &unexplained, rms_after_a, noise_a);
    let residual_rho = ctx
        .chans
        .iter()
        .enumerate()
        .map(|(c, ch)| {
            // the noise model's ρ of the channel's longest segment
            let seg = (0..ctx.rows.segment_channel.len())
                .filter(|&g| ctx.rows.segment_channel[g] == c)
                .max_by_key(|&g| ctx.rows.segment.iter().filter(|&&x| x == g).count());
            (
                ch.ch.column().to_string(),
                seg.map_or(0.0, |g| p.noise.rho.get(g).copied().unwrap_or(0.0)),
            )
        })
        .collect();
    Ok(Diagnosis {
        recording: p.rec.path.display().to_string(),
        model: ctx.model.name(),
        verdict,
        switch_on_s: fin.fitted.offset,
        switch_on_source: p.offset_source,
        mode: ctx.mode,
        mode_basis: p.mode_basis,
        samples: n,
        interval_s: p.interval,
        averaging: p.averaging,
        channels: ctx
            .chans
            .iter()
            .map(|c| c.ch.column().to_string())
            .collect(),
        noise_a,
        noise: ctx
            .chans
            .iter()
            .map(|c| (c.ch.column().to_string(), c.noise))
            .collect(),
        rms_before_a: signal::rms(
            &y.iter()
                .zip(&p.nominal_a)
                .map(|(d, m)| d - m)
                .collect::<Vec<_>>(),
        ),
        rms_calibrated_a: signal::rms(&r_cal),
        rms_after_a,
        rms_after_over_noise: rms_after_a / noise_a.max(1e-9),
        calibrated,
        calibrated_sigma,
        calibration,
        residual_rho,
        residual_sigma,
        phases,
        windows,
        findings,
        ambiguous,
        unexplained,
        not_resolved,
        candidates,
        simulations: ctx.simulations(),
        runtime_s: p.started.elapsed().as_secs_f64(),
        traces: Traces {
            t_s: t.to_vec(),
            recorded_a: y.clone(),
            nominal_a: p.nominal_a.clone(),
            calibrated_a,
            improved_a,
        },
    })
    .map(|mut d| {
        let _ = p.offset_known;
        let _ = p.opts;
        d.runtime_s = p.started.elapsed().as_secs_f64();
        d
    })
}

/// RMS of each channel's normalised residual by noise segment (stretch of the start).
fn residual_by_stretch<M: StartModel + ?Sized>(
    ctx: &Ctx<'_, M>,
    f: &Fitted,
) -> BTreeMap<String, BTreeMap<String, f64>> {
    const NAMES: [&str; 4] = ["before", "run_up", "acceleration", "steady"];
    let mut out = BTreeMap::new();
    let Ok(run) = ctx.run(&f.machine, &f.effects) else {
        return out;
    };
    let r = ctx.residuals(&run, &f.machine, f.offset);
    let rows = &ctx.rows;
    let per = rows
        .segment_channel
        .len()
        .checked_div(rows.n_channels)
        .unwrap_or(1);
    for (c, ch) in ctx.chans.iter().enumerate() {
        let mut m = BTreeMap::new();
        #[allow(clippy::needless_range_loop)] // `s` is the segment number, NAMES only its label
        for s in 0..per {
            let g = c * per + s;
            let v: Vec<f64> = (0..r.len())
                .filter(|&k| rows.segment.get(k) == Some(&g))
                .map(|k| r[k])
                .collect();
            if !v.is_empty() {
                let name = if per == NAMES.len() {
                    NAMES[s].to_string()
                } else {
                    format!("segment_{s}")
                };
                m.insert(name, signal::rms(&v));
            }
        }
        out.insert(ch.ch.column().to_string(), m);
    }
    out
}

fn verdict(f: &[Finding], a: &[Ambiguity], u: &[Unexplained], rms: f64, noise: f64) -> String {
    let fit = format!(
        "residual {rms:.2} A RMS = {:.1} × the noise {noise:.2} A",
        rms / noise.max(1e-9)
    );
    let named: Vec<&str> = f.iter().map(|x| x.effect.as_str()).collect();
    let mut s = if named.is_empty() && a.is_empty() && u.is_empty() {
        "the calibrated machine explains the recording: no missing physics".to_string()
    } else if named.is_empty() && a.is_empty() {
        "no catalogue effect explains what the calibrated machine leaves".to_string()
    } else if named.is_empty() {
        format!("ambiguous between {}", a[0].effects.join(" and "))
    } else {
        format!("missing physics: {}", named.join(" + "))
    };
    if !named.is_empty() && !a.is_empty() {
        s.push_str(&format!(
            "; ambiguous between {}",
            a[0].effects.join(" and ")
        ));
    }
    if !u.is_empty() {
        s.push_str(&format!("; {} unexplained window(s)", u.len()));
    }
    format!("{s} ({fit})")
}
