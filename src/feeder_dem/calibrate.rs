//! Calibration of the friction coefficients to the site shear force (`feeder calibrate`)
//! and the calibration file `models/dem_calibration.toml`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{FeederDemError, Friction};

/// The calibration file: the friction values and how they were found.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// Coal–coal μs.
    pub mu_s_coal_coal: f64,
    /// Coal–steel μs.
    pub mu_s_coal_steel: f64,
    /// Coal–rubber μs.
    pub mu_s_coal_rubber: f64,
    /// Rolling friction μr.
    pub mu_r: f64,
    /// Free text: target, achieved value, runs.
    #[serde(default)]
    pub note: String,
    /// Every run of the search: [μs coal–coal, μs coal–steel, μs coal–rubber, μr, shear kN,
    /// its standard error kN, wall time s] (older files: the first five).
    #[serde(default)]
    pub runs: Vec<Vec<f64>>,
}

/// Reads the friction values of a calibration file.
pub fn read_calibration(path: &Path) -> Result<Friction, FeederDemError> {
    let bad = |m: String| FeederDemError::Calibration {
        file: path.display().to_string(),
        message: m,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    let c: CalibrationFile = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    for (k, v) in [
        ("mu_s_coal_coal", c.mu_s_coal_coal),
        ("mu_s_coal_steel", c.mu_s_coal_steel),
        ("mu_s_coal_rubber", c.mu_s_coal_rubber),
        ("mu_r", c.mu_r),
    ] {
        if !(v.is_finite() && (0.0..=5.0).contains(&v)) {
            return Err(bad(format!("{k} = {v} must be in [0, 5]")));
        }
    }
    Ok(Friction {
        mu_s_coal_coal: c.mu_s_coal_coal,
        mu_s_coal_steel: c.mu_s_coal_steel,
        mu_s_coal_rubber: c.mu_s_coal_rubber,
        mu_r: c.mu_r,
    })
}

use std::path::PathBuf;
use std::time::Instant;

use super::cli::print_summary;
use super::output::Row;
use super::run::{self, RunOptions, RunSummary, prepare, run_belt};
use super::{DemSettings, FeederDem, RobertsPressure, io_err, overburden_law};
use crate::scenario::Scenario;

/// Site horizontal shear force, CV014 after alteration (SPEC §4) \[kN\].
pub const TARGET_SHEAR_KN: f64 = 90.89;
/// Calibration tolerance (SPEC §4: ± 2 %).
pub const TARGET_TOLERANCE: f64 = 0.02;
/// Bounds of the scale factor on the base friction vector.
pub const SCALE_BOUNDS: (f64, f64) = (0.3, 3.0);

/// Simulated times of one calibration run: a fresh fill and settle AT THE CANDIDATE'S OWN
/// FRICTION (the packing and the arching in the hopper depend on it; switching μ after a
/// fill made at another friction measures that other fill), a 1 s belt ramp and 3 s of
/// steady running, the shear averaged over the last 2.5 s.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CalTimes {
    /// Fill and settle \[s\].
    pub fill_s: f64,
    /// Belt ramp \[s\].
    pub ramp_s: f64,
    /// Steady running \[s\].
    pub steady_s: f64,
    /// Averaging window at the end of the steady running \[s\].
    pub window_s: f64,
    /// Blocks of the window for the standard error of the mean.
    pub blocks: usize,
}

/// Default calibration times. The 8 s fill (the scenario runs use 10 s) is checked by every
/// run's settle diagnostics (belt load change over the last second, lid drift, kinetic
/// energy, outlet load / Vf): the lids reach their pressure by ≈ 3.5 s and the outlet
/// servo converges within ≈ 3 s after that.
pub const CAL_TIMES: CalTimes = CalTimes {
    fill_s: 8.0,
    ramp_s: 1.0,
    steady_s: 3.0,
    window_s: 2.5,
    blocks: 10,
};

/// Settle state at the end of a fill (means over the last second vs the second before).
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct Settle {
    /// Relative change of the mean belt load between the two last seconds.
    pub belt_load_change: f64,
    /// Largest lid segment movement over the last second \[m\].
    pub lid_drift_m: f64,
    /// Mean lid pressure / target over the last second.
    pub lid_ratio: f64,
    /// Kinetic energy per particle mass at the end, as a speed √(2 E/m) \[m/s\].
    pub rms_speed_m_s: f64,
    /// Overburden gain at the end of the fill.
    pub lid_gain: f64,
    /// Force through the outlet plane at the end of the fill / Vf target (1 when the outlet
    /// servo is on and converged).
    pub outlet_ratio: f64,
    /// Largest contact overlap δn/R at the end of the fill (soft coal, G = 1 MPa).
    pub max_overlap_ratio: f64,
}

/// One calibration run.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CalRun {
    /// What the run was for ("search" or "sensitivity <μ>").
    pub purpose: &'static str,
    /// Scale on the base friction (search runs; NaN for sensitivity runs).
    pub scale: f64,
    /// Friction of the run.
    pub friction: Friction,
    /// Plateau shear force on the belt (mean over the window) \[kN\].
    pub shear_kn: f64,
    /// Standard error of that mean (block means) \[kN\].
    pub shear_se_kn: f64,
    /// Peak shear during the ramp \[kN\].
    pub peak_kn: f64,
    /// Vertical load on the belt \[kN\].
    pub belt_load_kn: f64,
    /// Vertical force through the outlet plane (belt load − weight below the outlet −
    /// weight downstream) \[kN\].
    pub outlet_load_kn: f64,
    /// Fx on the skirts, hopper liners, gate \[kN\].
    pub fx_walls_kn: [f64; 3],
    /// Mass flow through the gate \[t/h\].
    pub gate_flow_tph: f64,
    /// Settle diagnostics of the fill.
    pub settle: Settle,
    /// Whether the fill came from the checkpoint.
    pub fill_cached: bool,
    /// Wall time (fill + belt) \[s\].
    pub wall_s: f64,
}

/// Friction scaled along the search path: μ = s × base (all four coefficients together).
pub fn scaled(base: &Friction, s: f64) -> Friction {
    Friction {
        mu_s_coal_coal: base.mu_s_coal_coal * s,
        mu_s_coal_steel: base.mu_s_coal_steel * s,
        mu_s_coal_rubber: base.mu_s_coal_rubber * s,
        mu_r: base.mu_r * s,
    }
}

/// Mean and standard error of `x` from `blocks` consecutive block means.
pub fn block_mean_se(x: &[f64], blocks: usize) -> (f64, f64) {
    let n = x.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let b = blocks.clamp(2, n.max(2));
    let len = n / b;
    if len == 0 {
        return (mean, f64::NAN);
    }
    let means: Vec<f64> = (0..b)
        .map(|k| x[k * len..(k + 1) * len].iter().sum::<f64>() / len as f64)
        .collect();
    let mb = means.iter().sum::<f64>() / b as f64;
    let var = means.iter().map(|m| (m - mb).powi(2)).sum::<f64>() / (b - 1) as f64;
    (mean, (var / b as f64).sqrt())
}

fn settle_of(m: &FeederDem, rows: &[Row], t_fill: f64) -> Settle {
    let win = |a: f64, b: f64| -> Vec<&Row> {
        rows.iter()
            .filter(|r| r.s.t_s > a && r.s.t_s <= b)
            .collect()
    };
    let last = win(t_fill - 1.0, t_fill + 1e-9);
    let prev = win(t_fill - 2.0, t_fill - 1.0);
    let mean = |v: &[&Row], f: &dyn Fn(&Row) -> f64| {
        v.iter().map(|r| f(r)).sum::<f64>() / v.len().max(1) as f64
    };
    let fz1 = mean(&last, &|r| r.s.fz_belt_n);
    let fz0 = mean(&prev, &|r| r.s.fz_belt_n);
    let zmin: Vec<f64> = last.iter().map(|r| r.s.lid_min_z_m).collect();
    let drift = zmin.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - zmin.iter().copied().fold(f64::INFINITY, f64::min);
    let e = m.world.energy();
    let mass = m.world.total_mass_kg().max(1e-9);
    Settle {
        belt_load_change: if fz0.abs() > 0.0 {
            (fz1 - fz0) / fz0
        } else {
            f64::NAN
        },
        lid_drift_m: if drift.is_finite() { drift } else { f64::NAN },
        lid_ratio: mean(&last, &|r| {
            r.s.lid_pressure_pa / r.s.lid_target_pa.max(1e-9)
        }),
        rms_speed_m_s: (2.0 * e.kinetic_translational_j / mass).sqrt(),
        lid_gain: m.lid_gain(),
        outlet_ratio: m
            .outlet_target_n()
            .map(|t| mean(&last, &|r| r.s.outlet_load_n) / t)
            .unwrap_or(f64::NAN),
        max_overlap_ratio: m.world.contact_stats().max_overlap_ratio,
    }
}

/// One calibration run: fill and settle at the friction `fr` (checkpoint cached in
/// `out_dir`, keyed by the settings including the friction), ramp, steady running.
pub fn calibration_run(
    settings: &DemSettings,
    law: Option<RobertsPressure>,
    fr: &Friction,
    times: &CalTimes,
    out_dir: &Path,
    purpose: &'static str,
    scale: f64,
) -> Result<CalRun, FeederDemError> {
    let t0 = Instant::now();
    let mut st = settings.clone();
    st.friction = *fr;
    st.fill_time_s = times.fill_s;
    st.ramp_time_s = times.ramp_s;
    st.steady_time_s = times.steady_s;
    let (mut m, cached, mut rows, _) = prepare(&st, law, out_dir, true, None)?;
    let key = super::run::fill_key(&st, law.as_ref());
    let side = out_dir.join(format!("fill-{key:016x}.settle.json"));
    let settle = if cached {
        std::fs::read(&side)
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok())
            .unwrap_or_default()
    } else {
        let s = settle_of(&m, &rows, st.fill_time_s);
        let _ = std::fs::write(&side, serde_json::to_vec_pretty(&s).unwrap_or_default());
        s
    };
    let t_end = st.fill_time_s + st.ramp_time_s + st.steady_time_s;
    let mut files = vec![];
    run_belt(&mut m, t_end, &mut rows, None, None, &mut files)?;
    let csv = out_dir.join(format!("run-{key:016x}.csv"));
    super::output::write_csv(&csv, &rows)?;
    let wa = t_end - times.window_s;
    let sel: Vec<&Row> = rows.iter().filter(|r| r.s.t_s > wa).collect();
    let shear: Vec<f64> = sel.iter().map(|r| r.s.shear_belt_n / 1e3).collect();
    let (mean, se) = block_mean_se(&shear, times.blocks);
    let avg =
        |f: &dyn Fn(&Row) -> f64| sel.iter().map(|r| f(r)).sum::<f64>() / sel.len().max(1) as f64;
    let peak = rows
        .iter()
        .filter(|r| r.s.t_s > st.fill_time_s && r.s.t_s <= st.fill_time_s + st.ramp_time_s + 0.5)
        .map(|r| r.s.shear_belt_n / 1e3)
        .fold(0.0, f64::max);
    Ok(CalRun {
        purpose,
        scale,
        friction: *fr,
        shear_kn: mean,
        shear_se_kn: se,
        peak_kn: peak,
        belt_load_kn: avg(&|r| r.s.fz_belt_n / 1e3),
        outlet_load_kn: avg(&|r| r.s.outlet_load_n / 1e3),
        fx_walls_kn: [
            avg(&|r| r.s.fx_skirts_n / 1e3),
            avg(&|r| r.s.fx_hopper_n / 1e3),
            avg(&|r| r.s.fx_gate_n / 1e3),
        ],
        gate_flow_tph: avg(&|r| r.gate_flow_tph),
        settle,
        fill_cached: cached,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// Result of `feeder calibrate`.
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    /// Which simulated force was matched to the site value.
    pub target: &'static str,
    /// Base friction vector (the scenario's `[dem]` values).
    pub base: Friction,
    /// Fitted scale on the base vector.
    pub scale: f64,
    /// Fitted friction.
    pub friction: Friction,
    /// Matched force (plateau or start-up peak) of the run at the fitted friction \[kN\].
    pub shear_kn: f64,
    /// Its standard error \[kN\].
    pub shear_se_kn: f64,
    /// Whether |shear − 90.89| ≤ 2 %.
    pub within_tolerance: bool,
    /// Why the search stopped.
    pub stop: String,
    /// Run times.
    pub times: CalTimes,
    /// Every run, in order.
    pub runs: Vec<CalRun>,
    /// dF/ds along the path at the fitted point (secant of the two nearest runs) \[kN per
    /// unit s\].
    pub slope_kn_per_scale: f64,
    /// Weighted straight line through the runs near the target (None with < 2 runs).
    pub response: Option<ResponseLine>,
}

/// A straight response line F(s) = F0 + b·(s − s̄) fitted by weighted least squares (weights
/// 1/SE², SE floored at [`MIN_SE_KN`]) to the runs within ± 30 % of the target (all runs if
/// fewer than two are), and the scale s* where it crosses the target with its standard
/// error from the fit's covariance (delta method). Each run is a noisy sample of the plateau,
/// so s* pools them instead of trusting the last run alone.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ResponseLine {
    /// Runs used.
    pub n: usize,
    /// Slope dF/ds \[kN per unit s\].
    pub slope_kn: f64,
    /// Its standard error.
    pub slope_se_kn: f64,
    /// Scale where the line crosses the target.
    pub s_star: f64,
    /// Its standard error.
    pub s_star_se: f64,
}

/// One line on the response fit (for the calibration file and the log).
pub fn response_text(r: Option<&ResponseLine>) -> String {
    match r {
        Some(r) => format!(
            "response line over {} runs (weights 1/SE²): dF/ds {:.1} ± {:.1} kN, crosses {TARGET_SHEAR_KN} kN at s* = {:.3} ± {:.3}",
            r.n, r.slope_kn, r.slope_se_kn, r.s_star, r.s_star_se
        ),
        None => "response line: fewer than two runs".into(),
    }
}

/// Smallest standard error a run's weight assumes \[kN\] (a run with a lucky small block SE
/// must not pin the line).
pub const MIN_SE_KN: f64 = 0.5;

/// Fits [`ResponseLine`] to (s, F, SE) points; `None` with fewer than two distinct s.
pub fn response_line(pts: &[(f64, f64, f64)], target: f64) -> Option<ResponseLine> {
    let near: Vec<_> = pts
        .iter()
        .copied()
        .filter(|p| (p.1 - target).abs() <= 0.3 * target)
        .collect();
    let use_pts = if near.len() >= 2 { near } else { pts.to_vec() };
    let w: Vec<f64> = use_pts
        .iter()
        .map(|p| 1.0 / p.2.max(MIN_SE_KN).powi(2))
        .collect();
    let sw: f64 = w.iter().sum();
    let sbar = use_pts.iter().zip(&w).map(|(p, w)| w * p.0).sum::<f64>() / sw;
    let fbar = use_pts.iter().zip(&w).map(|(p, w)| w * p.1).sum::<f64>() / sw;
    let sxx: f64 = use_pts
        .iter()
        .zip(&w)
        .map(|(p, w)| w * (p.0 - sbar).powi(2))
        .sum();
    if use_pts.len() < 2 || sxx.is_nan() || sxx <= 0.0 {
        return None;
    }
    let b = use_pts
        .iter()
        .zip(&w)
        .map(|(p, w)| w * (p.0 - sbar) * (p.1 - fbar))
        .sum::<f64>()
        / sxx;
    if b.abs() < 1e-9 {
        return None;
    }
    // weights are 1/σ²: var(F̄) = 1/Σw, var(b) = 1/Sxx, independent about s̄
    let (var_f, var_b) = (1.0 / sw, 1.0 / sxx);
    let s_star = sbar + (target - fbar) / b;
    let d = s_star - sbar;
    let s_star_se = ((var_f + d * d * var_b) / (b * b)).sqrt();
    Some(ResponseLine {
        n: use_pts.len(),
        slope_kn: b,
        slope_se_kn: var_b.sqrt(),
        s_star,
        s_star_se,
    })
}

/// Prints one run line.
pub fn log_run(log: &mut dyn std::io::Write, k: usize, r: &CalRun) {
    let _ = writeln!(
        log,
        "run {k:>2} ({}{}): μs cc {:.3} cs {:.3} cr {:.3} μr {:.3} -> shear {:.2} ± {:.2} kN (peak {:.2}); belt load {:.1} kN, outlet load {:.1} kN, Fx skirts/hopper/gate {:.1}/{:.1}/{:.1} kN, gate flow {:.0} t/h; fill {}: lid gain {:.2}, outlet/Vf {:.2}, belt load Δ {:+.1} % /s, lid drift {:.3} m, v_rms {:.3} m/s, max overlap {:.0} % R  [{:.0} s]",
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
        r.shear_kn,
        r.shear_se_kn,
        r.peak_kn,
        r.belt_load_kn,
        r.outlet_load_kn,
        r.fx_walls_kn[0],
        r.fx_walls_kn[1],
        r.fx_walls_kn[2],
        r.gate_flow_tph,
        if r.fill_cached { "cached" } else { "fresh" },
        r.settle.lid_gain,
        r.settle.outlet_ratio,
        100.0 * r.settle.belt_load_change,
        r.settle.lid_drift_m,
        r.settle.rms_speed_m_s,
        100.0 * r.settle.max_overlap_ratio,
        r.wall_s
    );
}

/// Calibrates along the path μ = s × base (the scenario's `[dem]` μs coal–coal, coal–steel,
/// coal–rubber and μr scaled together; four coefficients, one measured force: the path
/// fixes their ratios). Every candidate fills and settles at its own friction. Search on
/// F(s) − 90.89 kN: s = 1, then s from the ratio target/F(1) (bounded by
/// [`SCALE_BOUNDS`]), then regula falsi inside a bracket or secant steps outside it; stops
/// within ± 2 %, when a step is below the noise (|ΔF| < 2 SE), at a bound, or after
/// `max_runs`. `max_runs = 0`: no runs, the existing calibration file is used (capacities
/// only).
pub fn calibrate(
    scenario: &Scenario,
    out_dir: &std::path::Path,
    max_runs: usize,
    peak: bool,
    start_scale: f64,
    log: &mut dyn std::io::Write,
) -> Result<Calibration, FeederDemError> {
    let (lo, hi) = SCALE_BOUNDS;
    if !(start_scale.is_finite() && (lo..=hi).contains(&start_scale)) {
        return Err(FeederDemError::Invalid(format!(
            "calibrate start scale = {start_scale}: must be in [{lo}, {hi}] (the search range of s)"
        )));
    }
    let measure = |r: &CalRun| if peak { r.peak_kn } else { r.shear_kn };
    let settings = DemSettings::from_scenario(scenario)?;
    // the base vector is the scenario's own, not an earlier calibration
    let mut plain = scenario.clone();
    if let Some(d) = plain.dem.as_mut() {
        d.calibration_file = Some(String::new());
    }
    let base = DemSettings::from_scenario(&plain)?.friction;
    let law = overburden_law(scenario, &settings)?.map(|l| l.0);
    let times = CAL_TIMES;
    let _ = writeln!(
        log,
        "each run: fresh fill + settle {:.0} s at its own friction, ramp {:.0} s, steady {:.0} s, shear mean over the last {:.1} s (SE from {} block means); {} spheres, overburden at the {}",
        times.fill_s,
        times.ramp_s,
        times.steady_s,
        times.window_s,
        times.blocks,
        if settings.fine_clumps {
            "clump fine layer +"
        } else {
            ""
        },
        if settings.overburden_at_outlet {
            "outlet (Vf = pvod·BF·Lh, servoed)"
        } else {
            "lid (pv at the lid width)"
        },
    );
    let mut runs: Vec<CalRun> = vec![];
    let tol = TARGET_TOLERANCE * TARGET_SHEAR_KN;
    let eval = |s: f64,
                runs: &mut Vec<CalRun>,
                log: &mut dyn std::io::Write|
     -> Result<(f64, f64), FeederDemError> {
        let r = calibration_run(
            &settings,
            law,
            &scaled(&base, s),
            &times,
            out_dir,
            "search",
            s,
        )?;
        log_run(log, runs.len() + 1, &r);
        runs.push(r);
        Ok((measure(&r), r.shear_se_kn))
    };
    let mut pts: Vec<(f64, f64, f64)> = vec![]; // (s, F, SE)
    let stop;
    if max_runs == 0 {
        stop = "max_runs = 0: no search".to_string();
    } else {
        let (f1, e1) = eval(start_scale, &mut runs, log)?;
        pts.push((start_scale, f1, e1));
        loop {
            let best = pts
                .iter()
                .copied()
                .min_by(|a, b| {
                    (a.1 - TARGET_SHEAR_KN)
                        .abs()
                        .total_cmp(&(b.1 - TARGET_SHEAR_KN).abs())
                })
                .unwrap_or((start_scale, f1, e1));
            if (best.1 - TARGET_SHEAR_KN).abs() <= tol {
                stop = "within ± 2 %".into();
                break;
            }
            if runs.len() >= max_runs {
                stop = format!("max_runs = {max_runs} reached");
                break;
            }
            // bracket: nearest points below and above the target
            let below = pts
                .iter()
                .copied()
                .filter(|p| p.1 < TARGET_SHEAR_KN)
                .max_by(|a, b| a.1.total_cmp(&b.1));
            let above = pts
                .iter()
                .copied()
                .filter(|p| p.1 > TARGET_SHEAR_KN)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let next = match (below, above) {
                (Some(a), Some(b)) => a.0 + (TARGET_SHEAR_KN - a.1) * (b.0 - a.0) / (b.1 - a.1),
                _ if pts.len() == 1 => (best.0 * TARGET_SHEAR_KN / best.1.max(1.0)).clamp(lo, hi),
                _ => {
                    // secant through the two points nearest the target (by s order of runs)
                    let mut q = pts.clone();
                    q.sort_by(|a, b| {
                        (a.1 - TARGET_SHEAR_KN)
                            .abs()
                            .total_cmp(&(b.1 - TARGET_SHEAR_KN).abs())
                    });
                    let (a, b) = (q[0], q[1]);
                    let slope = (b.1 - a.1) / (b.0 - a.0);
                    if !(slope.is_finite()) || (b.1 - a.1).abs() < 2.0 * (a.2.hypot(b.2)) {
                        // response flat within the noise: try the far bound once
                        let far = if TARGET_SHEAR_KN > a.1 { hi } else { lo };
                        if pts.iter().any(|p| (p.0 - far).abs() < 1e-6) {
                            stop = format!(
                                "shear does not respond to μ beyond its noise (ΔF {:.2} kN between s {:.3} and {:.3}, SE {:.2}); bound s = {far} already run",
                                b.1 - a.1,
                                a.0,
                                b.0,
                                a.2.hypot(b.2)
                            );
                            break;
                        }
                        far
                    } else {
                        (a.0 + (TARGET_SHEAR_KN - a.1) / slope).clamp(lo, hi)
                    }
                }
            };
            if pts.iter().any(|p| (p.0 - next).abs() < 1e-3) {
                stop = format!(
                    "the search returns to s = {next:.3}, already run: the target is not reachable in s ∈ [{lo}, {hi}]"
                );
                break;
            }
            let (f, e) = eval(next, &mut runs, log)?;
            pts.push((next, f, e));
        }
    }
    let file_friction = if pts.is_empty() {
        Some(read_calibration(&super::scenario_relative(
            scenario,
            super::CALIBRATION_FILE,
        ))?)
    } else {
        None
    };
    let (best, slope) = if let Some(f) = file_friction {
        (
            (f.mu_s_coal_coal / base.mu_s_coal_coal, f64::NAN, f64::NAN),
            f64::NAN,
        )
    } else {
        let mut q = pts.clone();
        q.sort_by(|a, b| {
            (a.1 - TARGET_SHEAR_KN)
                .abs()
                .total_cmp(&(b.1 - TARGET_SHEAR_KN).abs())
        });
        let slope = if q.len() > 1 {
            (q[1].1 - q[0].1) / (q[1].0 - q[0].0)
        } else {
            f64::NAN
        };
        (q[0], slope)
    };
    let _ = writeln!(log, "search stopped: {stop}");
    Ok(Calibration {
        target: if peak {
            "start-up peak"
        } else {
            "steady plateau"
        },
        base,
        scale: best.0,
        friction: file_friction.unwrap_or_else(|| scaled(&base, best.0)),
        shear_kn: best.1,
        shear_se_kn: best.2,
        within_tolerance: (best.1 - TARGET_SHEAR_KN).abs() <= tol,
        stop,
        times,
        runs,
        slope_kn_per_scale: slope,
        response: response_line(&pts, TARGET_SHEAR_KN),
    })
}

/// Writes the calibration file.
pub fn write_calibration(
    path: &std::path::Path,
    c: &Calibration,
    scenario_note: &str,
) -> Result<(), FeederDemError> {
    let f = CalibrationFile {
        mu_s_coal_coal: round4(c.friction.mu_s_coal_coal),
        mu_s_coal_steel: round4(c.friction.mu_s_coal_steel),
        mu_s_coal_rubber: round4(c.friction.mu_s_coal_rubber),
        mu_r: round4(c.friction.mu_r),
        note: format!(
            "feeder calibrate ({}): CV014 after alteration, {} matched to {TARGET_SHEAR_KN} kN ± 2 % (SPEC §4); {scenario_note}; \
             path μ = s × base (base μs cc {:.3}, cs {:.3}, cr {:.3}, μr {:.3}), fitted s = {:.4}; shear at the fitted \
             point {:.2} ± {:.2} kN ({:+.1} %, {}); search stopped: {}; each run: fresh fill at its own friction \
             ({:.0} s settle), {:.0} s ramp, {:.0} s steady, mean over the last {:.1} s; dF/ds near the fit {:.1} kN; {}",
            today(),
            c.target,
            c.base.mu_s_coal_coal,
            c.base.mu_s_coal_steel,
            c.base.mu_s_coal_rubber,
            c.base.mu_r,
            c.scale,
            c.shear_kn,
            c.shear_se_kn,
            100.0 * (c.shear_kn - TARGET_SHEAR_KN) / TARGET_SHEAR_KN,
            if c.within_tolerance {
                "within tolerance"
            } else {
                "NOT within tolerance"
            },
            c.stop,
            c.times.fill_s,
            c.times.ramp_s,
            c.times.steady_s,
            c.times.window_s,
            c.slope_kn_per_scale,
            response_text(c.response.as_ref()),
        ),
        runs: c
            .runs
            .iter()
            .map(|r| {
                vec![
                    round4(r.friction.mu_s_coal_coal),
                    round4(r.friction.mu_s_coal_steel),
                    round4(r.friction.mu_s_coal_rubber),
                    round4(r.friction.mu_r),
                    (r.shear_kn * 100.0).round() / 100.0,
                    (r.shear_se_kn * 100.0).round() / 100.0,
                    r.wall_s.round(),
                ]
            })
            .collect(),
    };
    let text = format!(
        "# DEM friction calibrated to the site shear force (written by `feeder calibrate`).\n\
         # runs = [μs coal-coal, μs coal-steel, μs coal-rubber, μr, plateau shear kN, SE kN, wall s] of every run.\n{}",
        toml::to_string(&f).map_err(|e| io_err(path, e))?
    );
    std::fs::write(path, text).map_err(|e| io_err(path, e))
}

/// Today's date (UTC, YYYY-MM-DD) from the system clock.
pub fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    date_of_unix(secs)
}

/// UTC date (YYYY-MM-DD) of a Unix time \[s\] (civil-from-days, H. Hinnant).
pub fn date_of_unix(secs: i64) -> String {
    let z = secs.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    format!("{:04}-{:02}-{:02}", if m <= 2 { y + 1 } else { y }, m, d)
}

fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// The source line of the DEM load surrogate: run file, date, settings, friction, result.
fn surrogate_source(st: &DemSettings, fr: &Friction, csv: &Path, steady_kn: f64) -> String {
    format!(
        "the CV014 start-up run {} of `feeder calibrate` on {} (fill {:.0} s, ramp 0 → {} m/s over {:.0} s, steady {:.0} s; {} fine layer, overburden at the {}) at μs coal-coal {:.3}, coal-steel {:.3}, coal-rubber {:.3}, μr {:.3}; steady shear there {:.2} kN vs site {TARGET_SHEAR_KN} kN ({:+.1} %)",
        csv.display(),
        today(),
        st.fill_time_s,
        st.belt_speed_m_s,
        st.ramp_time_s,
        st.steady_time_s,
        if st.fine_clumps { "clump" } else { "sphere" },
        if st.overburden_at_outlet {
            "outlet"
        } else {
            "lid"
        },
        fr.mu_s_coal_coal,
        fr.mu_s_coal_steel,
        fr.mu_s_coal_rubber,
        fr.mu_r,
        steady_kn,
        100.0 * (steady_kn - TARGET_SHEAR_KN) / TARGET_SHEAR_KN
    )
}

/// (case, DEM capacity, site, plug-flow estimate, run) of the capacity table.
type CapacityLine = (String, f64, Option<f64>, Option<f64>, RunSummary);

/// Options of `feeder calibrate`.
#[derive(Debug, Clone, Default)]
pub struct CalibrateArgs {
    /// Scenario TOML (None: the built-in CV014 after alteration).
    pub scenario: Option<PathBuf>,
    /// Output folder (default out/calibrate).
    pub out_dir: Option<PathBuf>,
    /// Most search runs; 0: use the calibration file as it is.
    pub max_runs: usize,
    /// Skip the three blind capacity predictions.
    pub skip_capacities: bool,
    /// Also replace models/load_surrogate.toml with the DEM-calibrated curve.
    pub write_surrogate: bool,
    /// Match the start-up peak instead of the steady plateau.
    pub peak: bool,
    /// Friction scale s of the first run (1 = the scenario's base friction).
    pub start_scale: f64,
}

/// `feeder calibrate [SCENARIO]`: calibration on CV014 (or the given scenario), the
/// calibration file, then the blind capacity predictions of the three built-in cases.
pub fn cli(a: &CalibrateArgs, out: &mut dyn std::io::Write) -> Result<(), FeederDemError> {
    let CalibrateArgs {
        max_runs,
        skip_capacities,
        write_surrogate,
        peak,
        start_scale,
        ..
    } = *a;
    let out_dir = a.out_dir.clone();
    let s = super::cli::load_scenario(a.scenario.as_deref())?;
    let dir = out_dir.unwrap_or_else(|| PathBuf::from("out/calibrate"));
    std::fs::create_dir_all(&dir).map_err(|e| io_err(&dir, e))?;
    let _ = writeln!(
        out,
        "calibrating {} to the site shear force {TARGET_SHEAR_KN} kN ± 2 % (SPEC §4)",
        s.meta.name
    );
    let _ = writeln!(
        out,
        "matched quantity: {}",
        if peak {
            "the shear-force peak during the start-up ramp (seed 9.4: the site figure is the start-up condition)"
        } else {
            "the steady shear-force plateau after the ramp"
        }
    );
    let c = calibrate(&s, &dir.join("cv014"), max_runs, peak, start_scale, out)?;
    let path = super::scenario_relative(&s, super::CALIBRATION_FILE);
    let st = DemSettings::from_scenario(&s)?;
    let note = format!(
        "{} fine layer, overburden at the {}",
        if st.fine_clumps {
            "3-sphere clump"
        } else {
            "sphere"
        },
        if st.overburden_at_outlet {
            "outlet (Vf = pvod·BF·Lh, servoed)"
        } else {
            "lid (Roberts pv at the lid width)"
        }
    );
    if max_runs > 0 {
        write_calibration(&path, &c, &note)?;
    }
    let _ = writeln!(
        out,
        "fitted: μs coal-coal {:.3}, coal-steel {:.3}, coal-rubber {:.3}, μr {:.3} (s = {:.3}) -> {:.2} ± {:.2} kN vs site {TARGET_SHEAR_KN} kN ({:+.1} %, {}); dF/ds {:.1} kN",
        c.friction.mu_s_coal_coal,
        c.friction.mu_s_coal_steel,
        c.friction.mu_s_coal_rubber,
        c.friction.mu_r,
        c.scale,
        c.shear_kn,
        c.shear_se_kn,
        100.0 * (c.shear_kn - TARGET_SHEAR_KN) / TARGET_SHEAR_KN,
        if c.within_tolerance {
            "within ± 2 %"
        } else {
            "NOT within ± 2 %"
        },
        c.slope_kn_per_scale
    );
    let _ = writeln!(out, "{}", response_text(c.response.as_ref()));
    if max_runs > 0 {
        let _ = writeln!(out, "wrote {}", path.display());
    }
    let js = dir.join("calibration.json");
    std::fs::write(
        &js,
        serde_json::to_string_pretty(&c).map_err(|e| io_err(&js, e))?,
    )
    .map_err(|e| io_err(&js, e))?;
    if skip_capacities {
        if write_surrogate {
            // re-tabulate the surrogate from the last CV014 start-up of `feeder calibrate`
            let sc = Scenario::builtin(crate::scenario::DEFAULT_BUILTIN)?;
            let mut st = DemSettings::from_scenario(&sc)?;
            st.friction = c.friction;
            let csv = dir.join("cv014").join("feeder_dem.csv");
            let rows = super::output::read_csv(&csv)?;
            let sur = super::surrogate::tabulate(&rows, st.belt_speed_m_s, st.ramp_time_s);
            let steady = std::fs::read(dir.join("cv014").join("summary.json"))
                .ok()
                .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
                .and_then(|v| v["shear_steady_kn"].as_f64())
                .unwrap_or(sur.dynamic_shear_kn);
            let src = surrogate_source(&st, &c.friction, &csv, steady);
            let m = super::scenario_relative(&sc, "load_surrogate.toml");
            super::surrogate::write(&m, &sur, &src)?;
            let _ = writeln!(
                out,
                "wrote {} from {} (steady {:.2} kN, breakaway × {:.3})",
                m.display(),
                csv.display(),
                sur.dynamic_shear_kn,
                sur.breakaway_factor
            );
        }
        return Ok(());
    }
    let _ = writeln!(
        out,
        "\nblind capacity predictions (calibrated friction, no re-tuning):"
    );
    let mut table: Vec<CapacityLine> = vec![];
    for b in crate::scenario::BUILTINS {
        let mut sc = Scenario::builtin(b.file)?;
        let mut d = sc.dem.clone().unwrap_or_default();
        d.mu_s_coal_coal = Some(c.friction.mu_s_coal_coal);
        d.mu_s_coal_steel = Some(c.friction.mu_s_coal_steel);
        d.mu_s_coal_rubber = Some(c.friction.mu_s_coal_rubber);
        d.mu_r = Some(c.friction.mu_r);
        d.calibration_file = Some(String::new());
        sc.dem = Some(d);
        let stem = std::path::Path::new(b.file)
            .file_stem()
            .map(|x| x.to_string_lossy().to_string())
            .unwrap_or_default();
        let opts = RunOptions {
            out_dir: dir.join(&stem),
            use_cache: true,
            progress: false,
            write_vtk: false,
            steady_time_s: None,
        };
        let (r, rows) = run::run_startup_rows(&sc, &opts)?;
        let _ = print_summary(&sc, &r, out);
        if b.file == crate::scenario::DEFAULT_BUILTIN {
            let st = DemSettings::from_scenario(&sc)?;
            let sur = super::surrogate::tabulate(&rows, st.belt_speed_m_s, st.ramp_time_s);
            let src = surrogate_source(
                &st,
                &c.friction,
                &opts.out_dir.join("feeder_dem.csv"),
                r.shear_steady_kn,
            );
            let p = dir.join("load_surrogate_dem.toml");
            super::surrogate::write(&p, &sur, &src)?;
            let _ = writeln!(
                out,
                "wrote {} (steady {:.2} kN, breakaway × {:.3})",
                p.display(),
                sur.dynamic_shear_kn,
                sur.breakaway_factor
            );
            if write_surrogate {
                let m = super::scenario_relative(&sc, "load_surrogate.toml");
                super::surrogate::write(&m, &sur, &src)?;
                let _ = writeln!(out, "wrote {}", m.display());
            }
        }
        table.push((
            sc.meta.name.clone(),
            r.capacity_tph,
            sc.outlet.measured_capacity_kg_s.map(|q| q * 3.6),
            sc.seed.capacity_estimate_tph,
            r,
        ));
    }
    let _ = writeln!(
        out,
        "\n{:<30} {:>10} {:>10} {:>8} {:>12} {:>8}",
        "case", "DEM t/h", "site t/h", "diff", "plug t/h", "diff"
    );
    for (name, q, site, plug, _) in &table {
        let d = |x: Option<f64>, y: Option<f64>| match (x, y) {
            (Some(a), Some(b)) => format!("{:+.1} %", 100.0 * (a - b) / b),
            _ => "-".into(),
        };
        let _ = writeln!(
            out,
            "{name:<30} {q:>10.0} {:>10} {:>8} {:>12} {:>8}",
            site.map(|x| format!("{x:.0}")).unwrap_or("-".into()),
            d(Some(*q), *site),
            plug.map(|x| format!("{x:.0}")).unwrap_or("-".into()),
            d(*plug, *site)
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_standard_error() {
        // 10 blocks of 5 samples with block means 0, 1, …, 9: mean 4.5, SE = sd(0..9)/√10
        let x: Vec<f64> = (0..50).map(|i| (i / 5) as f64).collect();
        let (m, se) = block_mean_se(&x, 10);
        let sd = ((0..10).map(|k| (k as f64 - 4.5).powi(2)).sum::<f64>() / 9.0).sqrt();
        assert!((m - 4.5).abs() < 1e-12);
        assert!((se - sd / 10f64.sqrt()).abs() < 1e-12);
        // constant signal: no error
        assert_eq!(block_mean_se(&[3.0; 40], 10).1, 0.0);
    }

    #[test]
    fn dates() {
        assert_eq!(date_of_unix(0), "1970-01-01");
        assert_eq!(date_of_unix(951_782_400), "2000-02-29");
        assert_eq!(date_of_unix(1_798_761_599), "2026-12-31");
    }

    #[test]
    fn response_line_recovers_a_known_line() {
        // F = 40·s − 10 exactly, equal SE: the line crosses 90.89 at s = 100.89/40
        let pts: Vec<(f64, f64, f64)> = [2.3, 2.5, 2.7]
            .iter()
            .map(|&s| (s, 40.0 * s - 10.0, 1.0))
            .collect();
        let r = response_line(&pts, TARGET_SHEAR_KN).unwrap();
        assert!((r.slope_kn - 40.0).abs() < 1e-9);
        assert!((r.s_star - 100.89 / 40.0).abs() < 1e-9);
        // SE of s* = sqrt(var_F̄ + d²·var_b)/b with var_F̄ = 1/3, var_b = 1/Sxx = 1/0.08
        let d = 100.89 / 40.0 - 2.5;
        let want = (1.0 / 3.0 + d * d / 0.08_f64).sqrt() / 40.0;
        assert!(
            (r.s_star_se - want).abs() < 1e-9,
            "{} vs {want}",
            r.s_star_se
        );
        // a far-off run (s = 1, 36 kN) is left out when two runs lie within ± 30 %
        let mut p2 = pts.clone();
        p2.push((1.0, 36.0, 1.0));
        assert_eq!(response_line(&p2, TARGET_SHEAR_KN).unwrap().n, 3);
        // one run: no line
        assert!(response_line(&pts[..1], TARGET_SHEAR_KN).is_none());
    }

    #[test]
    fn path_scales_every_coefficient() {
        let b = Friction::default();
        let f = scaled(&b, 2.0);
        assert_eq!(f.mu_s_coal_coal, 2.0 * b.mu_s_coal_coal);
        assert_eq!(f.mu_r, 2.0 * b.mu_r);
    }
}
