//! The calibration loop (`calibrate`), its log, the fill-to-fill replicates and the records
//! written for every run.

use super::*;

/// Prints one run line; `site_density_kg_m3` is the site's stream bulk density the run's
/// stream density is compared with.
pub fn log_run(log: &mut dyn std::io::Write, k: usize, r: &CalRun, site_density_kg_m3: f64) {
    let _ = writeln!(
        log,
        "run {k:>2} ({}{}): μs cc {:.3} cs {:.3} cr {:.3} μr {:.3}, ρp {:.1} kg/m³ -> shear {:.2} ± {:.2} kN (peak {:.2}); belt load {:.1} kN, outlet load {:.1} kN, Fx skirts/hopper/gate {:.1}/{:.1}/{:.1} kN, gate flow {:.0} t/h, stream density {:.0} kg/m³ vs site {:.0} ({:+.1} %); fill {}: lid gain {:.2}, outlet/Vf {:.2}, belt load Δ {:+.1} % /s, lid drift {:.3} m, v_rms {:.3} m/s, max overlap {:.0} % R  [{:.0} s]",
        r.purpose,
        if r.scale.is_finite() {
            format!(" s {:.3}", r.scale)
        } else {
            String::new()
        },
        r.friction.mu_s_coal_coal,
        r.friction.mu_s_coal_steel,
        r.friction.mu_s_coal_rubber,
        r.friction.mu_r,
        r.particle_density_kg_m3,
        r.shear_kn,
        r.shear_se_kn,
        r.peak_kn,
        r.belt_load_kn,
        r.outlet_load_kn,
        r.fx_walls_kn[0],
        r.fx_walls_kn[1],
        r.fx_walls_kn[2],
        r.gate_flow_tph,
        r.stream_density_kg_m3,
        site_density_kg_m3,
        100.0 * (r.stream_density_kg_m3 - site_density_kg_m3) / site_density_kg_m3,
        if r.fill_cached { "cached" } else { "fresh" },
        r.settle.lid_gain,
        r.settle.outlet_ratio,
        100.0 * r.settle.belt_load_change,
        r.settle.lid_drift_m,
        r.settle.rms_speed_m_s,
        100.0 * r.settle.max_overlap_ratio,
        r.wall_s
    );
    if r.outlet_target_kn.is_finite() && r.outlet_load_kn > 0.0 {
        // the shear is the load times the shear zone's equivalent friction
        let _ = writeln!(
            log,
            "        outlet load {:.1} kN = {:.0} % of the servo's target {:.1} kN in the window: μE = shear / load {:.3}, shear at the target load {:.2} kN",
            r.outlet_load_kn,
            100.0 * r.outlet_load_kn / r.outlet_target_kn,
            r.outlet_target_kn,
            r.shear_kn / r.outlet_load_kn,
            r.shear_kn * r.outlet_target_kn / r.outlet_load_kn
        );
    }
    if let Some(w) = r.settle.overburden_warning() {
        let _ = writeln!(log, "        {w}");
    }
}

/// Calibrates along the path μ = s × base (the scenario's `[dem]` μs coal–coal, coal–steel,
/// coal–rubber and μr scaled together; four coefficients, one measured force: the path
/// fixes their ratios). Every candidate fills and settles at its own friction, and a new
/// run never repeats a fill in `used_seeds` (see [`unused_scale`]). The runs are pooled
/// with the earlier runs `prior` in the response line F(s) ([`response_line`]).
///
/// Without earlier runs the search runs s = `start_scale` (default 1), then s from the
/// ratio target/F, then regula falsi inside a bracket or secant steps outside it. With
/// earlier runs every new run goes to s* of the pooled line (or `start_scale` first when
/// given; without a line through them, the search step from them). It stops when a new run lands within ± 2 %, when the pooled line's F(s*) has an
/// SE within ± 2 %, when a step is below the noise, at a bound, or after `max_runs` new
/// runs. `max_runs = 0`: no runs; the earlier runs are re-fitted (none: the calibration
/// file's friction is used as it is). `on_run` sees every new run as soon as it is done.
///
/// With `setup.match_stream_density` every new run (and replicate) is made at its own
/// ρp = ρ_site / φ̂(s) ([`phi_hat`] over the prior and new runs with both densities,
/// [`stream_matched_density`]); a new run counts as within ± 2 % only when its stream
/// density is within ± 2 % of the site's too, the pooled line stops the search only when
/// the latest run's is, and the result carries ρp = ρ_site / φ̂(s*).
pub fn calibrate(
    setup: &CalSetup,
    out_dir: &std::path::Path,
    opts: &SearchOptions,
    prior: &[RunRecord],
    used_seeds: &BTreeSet<String>,
    on_run: &mut dyn FnMut(&CalRun),
    log: &mut dyn std::io::Write,
) -> Result<Calibration, FeederDemError> {
    let (lo, hi) = SCALE_BOUNDS;
    if let Some(s0) = opts.start_scale
        && !(s0.is_finite() && (lo..=hi).contains(&s0))
    {
        return Err(FeederDemError::Invalid(format!(
            "--start-scale {s0}: must be in [{lo}, {hi}] (the search range of the friction scale s, {})",
            setup.path.text()
        )));
    }
    let SearchOptions {
        max_runs, matched, ..
    } = *opts;
    let measure = |r: &CalRun| r.matched_kn(matched);
    let (settings, law, path, times) = (&setup.settings, setup.law, setup.path, setup.times);
    let _ = writeln!(
        log,
        "each run: fresh fill + settle {:.0} s at its own friction{}, ramp {:.0} s, steady {:.0} s, shear mean over the last {:.1} s (SE from {} block means); {}, overburden at the {}; path {}; settings fingerprint {}",
        times.fill_s,
        if setup.match_stream_density {
            " and its own ρp = ρ_site / φ̂(s)"
        } else {
            ""
        },
        times.ramp_s,
        times.steady_s,
        times.window_s,
        times.blocks,
        particle_model_text(settings),
        overburden_text(settings),
        path.text(),
        setup.fingerprint.hash,
    );
    let mut runs: Vec<CalRun> = vec![];
    let tol = TARGET_TOLERANCE * TARGET_SHEAR_KN;
    let site = setup.site_density_kg_m3;
    let stream_ok =
        |q: f64| !setup.match_stream_density || (q - site).abs() <= TARGET_TOLERANCE * site;
    let mut used = used_seeds.clone();
    let mut pts: Vec<(f64, f64, f64)> = prior.iter().filter_map(|r| r.point(matched)).collect();
    let n_prior = pts.len();
    // (s, φ) of the runs with both densities, for ρp = ρ_site / φ̂(s) (--match-stream-density)
    let mut phi_pts = if setup.match_stream_density {
        phi_points(prior)
    } else {
        vec![]
    };
    let stop;
    if max_runs == 0 {
        stop = if n_prior > 0 {
            format!("--max-runs 0: no new runs, the {n_prior} earlier runs re-fitted")
        } else {
            "--max-runs 0: no runs, the calibration file's friction as it is".to_string()
        };
    } else {
        let mut next = first_scale(opts.start_scale, &pts);
        loop {
            let rho_at = |c: f64| identity_density(setup, c, &phi_pts);
            let Some(s) = unused_scale(next, &path, &used, settings.fill_seed, &rho_at) else {
                stop = format!(
                    "every candidate near s = {next:.4} repeats a fill already in the file"
                );
                break;
            };
            if (s - next).abs() > 1e-12 {
                let _ = writeln!(
                    log,
                    "s = {next:.4} would repeat a fill already in the file (fill seed {}): running s = {s:.4}",
                    fill_identity(&path.at(next), settings.fill_seed, rho_at(next))
                );
            }
            let fr = path.at(s);
            let (st, rho) = density_for_run(setup, s, &phi_pts, log)?;
            let seed = check_new_seed(&fr, &used, settings.fill_seed, rho)?;
            let mut r = calibration_run(&st, law, &fr, &times, out_dir, "search", s)?;
            mark_stream_matched(setup, &mut r, &mut phi_pts);
            log_run(log, runs.len() + 1, &r, setup.site_density_kg_m3);
            used.insert(seed);
            let (f, se) = r.matched(matched);
            pts.push((s, f, se));
            on_run(&r);
            runs.push(r);
            // with --match-stream-density a run counts only with its stream density within
            // ± 2 % of the site's too
            let new_best = runs
                .iter()
                .filter(|r| stream_ok(r.stream_density_kg_m3))
                .map(|r| (measure(r) - TARGET_SHEAR_KN).abs())
                .fold(f64::INFINITY, f64::min);
            let last_stream_ok = runs
                .last()
                .is_some_and(|r| stream_ok(r.stream_density_kg_m3));
            let line = adopted_line(&pts, TARGET_SHEAR_KN);
            if let Some(l) = line {
                let _ = writeln!(log, "  pooled: {}", response_text(Some(&l)));
            }
            if new_best <= tol {
                stop = if setup.match_stream_density {
                    "a new run within ± 2 % in shear and in stream density".into()
                } else {
                    "a new run within ± 2 %".into()
                };
                break;
            }
            // with --match-stream-density the pooled line stops the search only once the
            // latest run's stream confirms its ρp (within ± 2 % of the site's)
            if let Some(l) =
                line.filter(|l| pts.len() >= 3 && l.shear_se_kn <= tol && last_stream_ok)
            {
                stop = format!(
                    "pooled over {} runs: F(s*) = {TARGET_SHEAR_KN} ± {:.2} kN, within ± 2 %{}",
                    l.n,
                    l.shear_se_kn,
                    if setup.match_stream_density {
                        ", the last run's stream density within ± 2 % of the site's"
                    } else {
                        ""
                    }
                );
                break;
            }
            if runs.len() >= max_runs {
                stop = format!("--max-runs {max_runs} reached");
                break;
            }
            next = match line.filter(|_| n_prior > 0) {
                Some(l) => l.s_star,
                None => match search_step(&pts) {
                    Ok(x) => x,
                    Err(why) => {
                        stop = why;
                        break;
                    }
                },
            };
        }
    }
    let mut stop = stop;
    if opts.replicates > 0 {
        let mut state = SearchState { used, pts, phi_pts };
        let reps = replicate_runs(setup, opts, out_dir, log, &mut state, &mut *on_run)?;
        (pts, phi_pts) = (state.pts, state.phi_pts);
        stop = format!(
            "{stop}; then {} replicate{} at s = {:.4}",
            reps.len(),
            if reps.len() == 1 { "" } else { "s" },
            reps.first().map_or(f64::NAN, |r| r.scale)
        );
        runs.extend(reps);
    }
    let line = response_line(&pts, TARGET_SHEAR_KN);
    let adopted = adopted_line(&pts, TARGET_SHEAR_KN);
    let mut q = pts.clone();
    q.sort_by(|a, b| {
        (a.1 - TARGET_SHEAR_KN)
            .abs()
            .total_cmp(&(b.1 - TARGET_SHEAR_KN).abs())
    });
    // secant through the run nearest the target and the next nearest at another s
    // (replicates share their s)
    let slope = q
        .iter()
        .skip(1)
        .find(|p| (p.0 - q[0].0).abs() > 1e-9)
        .map_or(f64::NAN, |p| (p.1 - q[0].1) / (p.0 - q[0].0));
    let (scale, scale_se, shear, se, friction) = match (adopted, q.first()) {
        (Some(l), _) => (
            l.s_star,
            l.s_star_se,
            TARGET_SHEAR_KN,
            l.shear_se_kn,
            path.at(l.s_star),
        ),
        (None, Some(p)) => (p.0, f64::NAN, p.1, p.2, path.at(p.0)),
        (None, None) => {
            let f = read_calibration(&setup.file)?;
            (path.scale_of(&f), f64::NAN, f64::NAN, f64::NAN, f)
        }
    };
    if let (None, Some(l)) = (adopted, line) {
        let _ = writeln!(
            log,
            "the response line does not calibrate (slope {:.1} kN, s* {:.3} outside [{lo}, {hi}] or slope ≤ 0): the run nearest the target is used",
            l.slope_kn, l.s_star
        );
    }
    let (particle_density, stream_match) = match phi_hat(&phi_pts, scale) {
        Some(phi) if setup.match_stream_density => {
            let rho = stream_matched_density(site, Some(phi), setup.settings.coal_density_kg_m3())?;
            // the pooled run nearest s* (in s) that recorded its stream density
            let nearest = prior
                .iter()
                .filter_map(|r| Some((r.scale, r.stream_density_kg_m3?)))
                .chain(runs.iter().map(|r| (r.scale, r.stream_density_kg_m3)))
                .filter(|p| p.1.is_finite())
                .min_by(|a, b| (a.0 - scale).abs().total_cmp(&(b.0 - scale).abs()));
            let m = StreamMatch {
                target_kg_m3: site,
                packing_fraction: phi,
                runs: phi_pts.len(),
                nearest_run: nearest,
                within_tolerance: nearest.is_some_and(|p| stream_ok(p.1)),
            };
            let _ = writeln!(log, "{}", stream_match_text(rho, &m));
            (Some(rho), Some(m))
        }
        _ => (None, None),
    };
    let _ = writeln!(log, "search stopped: {stop}");
    Ok(Calibration {
        target: matched.short(),
        path,
        scale,
        scale_se,
        friction,
        shear_kn: shear,
        shear_se_kn: se,
        within_tolerance: (if adopted.is_some() {
            se <= tol
        } else {
            (shear - TARGET_SHEAR_KN).abs() <= tol
        }) && stream_match.is_none_or(|m| m.within_tolerance),
        stop,
        times,
        runs,
        prior: prior.to_vec(),
        slope_kn_per_scale: slope,
        response: line,
        particle_density_kg_m3: particle_density,
        stream_match,
    })
}

/// One line on the stream-density match (log and calibration file note).
pub fn stream_match_text(rho_kg_m3: f64, m: &StreamMatch) -> String {
    format!(
        "particle density ρp = {rho_kg_m3:.1} kg/m³ = site stream {:.0} kg/m³ / φ̂(s*) {:.4} (φ = stream density / ρp, {}); {}",
        m.target_kg_m3,
        m.packing_fraction,
        if m.runs == 1 {
            "of the one run".to_string()
        } else {
            format!(
                "{} runs: their mean below an s span of 0.3, else their least-squares line",
                m.runs
            )
        },
        match m.nearest_run {
            Some((s, q)) => format!(
                "the run nearest s* (s {s:.4}) streams at {q:.0} kg/m³ ({:+.1} %, {})",
                100.0 * (q - m.target_kg_m3) / m.target_kg_m3,
                if m.within_tolerance {
                    "within ± 2 %"
                } else {
                    "NOT within ± 2 %"
                }
            ),
            None => "no run recorded its stream density".into(),
        }
    )
}

/// The state of a search that the replicates carry on.
#[derive(Debug, Clone, Default)]
pub struct SearchState {
    /// Identities of the fills already made ([`fill_identity`]): a new run repeats none.
    pub used: BTreeSet<String>,
    /// (s, matched force, SE) of every pooled run.
    pub pts: Vec<(f64, f64, f64)>,
    /// (s, φ = ρ_stream / ρp) of the pooled runs with both densities (`--match-stream-density`).
    pub phi_pts: Vec<(f64, f64)>,
}

/// Replicates after the search (`--replicates N`): N runs at the fitted s* of the pooled line
/// (else at the run nearest the target), rounded to 4 decimals, each from its own fill
/// generator seed ([`replicate_seed`], skipping any fill already in the file). Each is a
/// fresh fill of the same settings and friction, so their spread is the fill-to-fill scatter
/// that the block SE of one run (a time average over one packing) does not see. Logs each
/// against the line's prediction before the replicates, and with two or more their SD against
/// their mean block SE. The replicates are pooled like any run.
pub fn replicate_runs(
    setup: &CalSetup,
    opts: &SearchOptions,
    out_dir: &Path,
    log: &mut dyn std::io::Write,
    state: &mut SearchState,
    on_run: &mut dyn FnMut(&CalRun),
) -> Result<Vec<CalRun>, FeederDemError> {
    let SearchState { used, pts, phi_pts } = state;
    let before = adopted_line(pts, TARGET_SHEAR_KN);
    let s = match before {
        Some(l) => l.s_star,
        None => pts
            .iter()
            .min_by(|a, b| {
                (a.1 - TARGET_SHEAR_KN)
                    .abs()
                    .total_cmp(&(b.1 - TARGET_SHEAR_KN).abs())
            })
            .map(|p| p.0)
            .ok_or_else(|| {
                FeederDemError::Invalid(
                    "--replicates: no run to replicate (no earlier run pooled and no new run made); give --max-runs 1 or more"
                        .into(),
                )
            })?,
    };
    let s = round4(s);
    let fr = setup.path.at(s);
    let _ = writeln!(
        log,
        "replicates: {} fresh fills at s = {s:.4} from their own generator seeds (fill-to-fill scatter)",
        opts.replicates
    );
    let mut reps: Vec<CalRun> = vec![];
    let mut k = 0u64;
    while reps.len() < opts.replicates {
        k += 1;
        let g = replicate_seed(k);
        let id = fill_identity(&fr, g, identity_density(setup, s, phi_pts));
        if used.contains(&id) {
            continue; // this replicate is already in the file: the next seed
        }
        let (mut st, _) = density_for_run(setup, s, phi_pts, log)?;
        st.fill_seed = g;
        let mut r = calibration_run(&st, setup.law, &fr, &setup.times, out_dir, "replicate", s)?;
        mark_stream_matched(setup, &mut r, phi_pts);
        log_run(log, reps.len() + 1, &r, setup.site_density_kg_m3);
        let (f, f_se) = r.matched(opts.matched);
        if let Some(l) = before {
            let _ = writeln!(
                log,
                "  replicate {k} (generator seed {g:016x}): {f:.2} ± {:.2} kN vs the line before the replicates, {TARGET_SHEAR_KN:.2} ± {:.2} kN at s*: {:+.1} combined SE",
                f_se,
                l.shear_se_kn,
                (f - TARGET_SHEAR_KN) / f_se.hypot(l.shear_se_kn)
            );
        }
        used.insert(id);
        pts.push((s, f, f_se));
        on_run(&r);
        reps.push(r);
    }
    if let Some(sc) = fill_scatter(&reps, opts.matched) {
        let _ = writeln!(
            log,
            "fill-to-fill scatter at s = {s:.4}: mean {:.2} kN, SD {:.2} kN over {} fills vs their mean block SE {:.2} kN (SD/SE {:.2}: {})",
            sc.mean_kn,
            sc.sd_kn,
            reps.len(),
            sc.block_se_kn,
            sc.sd_kn / sc.block_se_kn,
            if sc.sd_kn > 2.0 * sc.block_se_kn {
                "the packing scatters more than one run's time average; a run's SE understates its error"
            } else {
                "consistent with the block SE of one run"
            }
        );
    }
    Ok(reps)
}

/// Spread of replicate runs ([`replicate_runs`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FillScatter {
    /// Mean matched force \[kN\].
    pub mean_kn: f64,
    /// Sample standard deviation between the fills \[kN\].
    pub sd_kn: f64,
    /// Mean block SE of the runs \[kN\].
    pub block_se_kn: f64,
}

/// The spread of `reps` (None for fewer than two).
pub fn fill_scatter(reps: &[CalRun], m: Matched) -> Option<FillScatter> {
    if reps.len() < 2 {
        return None;
    }
    let f: Vec<f64> = reps.iter().map(|r| r.matched_kn(m)).collect();
    let n = f.len() as f64;
    let mean = f.iter().sum::<f64>() / n;
    let var = f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    Some(FillScatter {
        mean_kn: mean,
        sd_kn: var.sqrt(),
        block_se_kn: reps.iter().map(|r| r.matched(m).1).sum::<f64>() / n,
    })
}

/// A new run of this invocation as a file record.
pub fn record_of(r: &CalRun, fingerprint: &str, made_by: &str) -> RunRecord {
    RunRecord {
        scale: (r.scale * 1e6).round() / 1e6,
        mu_s_coal_coal: round4(r.friction.mu_s_coal_coal),
        mu_s_coal_steel: round4(r.friction.mu_s_coal_steel),
        mu_s_coal_rubber: round4(r.friction.mu_s_coal_rubber),
        mu_r: round4(r.friction.mu_r),
        shear_kn: round2(r.shear_kn),
        shear_se_kn: round2(r.shear_se_kn),
        peak_kn: Some(round2(r.peak_kn)),
        particle_density_kg_m3: r
            .particle_density_kg_m3
            .is_finite()
            .then(|| round1(r.particle_density_kg_m3)),
        stream_density_kg_m3: r
            .stream_density_kg_m3
            .is_finite()
            .then(|| round1(r.stream_density_kg_m3)),
        outlet_load_kn: r
            .outlet_load_kn
            .is_finite()
            .then(|| round2(r.outlet_load_kn)),
        outlet_target_kn: r
            .outlet_target_kn
            .is_finite()
            .then(|| round2(r.outlet_target_kn)),
        wall_s: r.wall_s.round(),
        fill_seed: fill_identity(
            &r.friction,
            r.generator_seed,
            r.stream_matched.then_some(r.particle_density_kg_m3),
        ),
        generator_seed: (r.generator_seed != DEFAULT_FILL_SEED).then_some(r.generator_seed),
        fingerprint: Some(fingerprint.to_string()),
        made_by: made_by.to_string(),
        pooled: true,
        skipped_because: String::new(),
        fingerprint_vouched_by: String::new(),
    }
}
