//! The response line of the matched shear against the friction scale, the next scale of
//! the search, the stream-density match and its line.

use super::*;

/// Options of the search.
#[derive(Debug, Clone, Copy, Default)]
pub struct SearchOptions {
    /// Most new runs (0: none, re-fit the pooled earlier runs).
    pub max_runs: usize,
    /// The force matched to the site shear.
    pub matched: Matched,
    /// Scale of the first new run (None: s* of the pooled earlier runs, else 1).
    pub start_scale: Option<f64>,
    /// Replicate runs at the fitted s* after the search, each from its own fill generator
    /// seed ([`replicate_seed`]): the fill-to-fill scatter, pooled like every run.
    pub replicates: usize,
}

/// The response line of `pts` when it calibrates: a positive slope (more friction, more
/// shear) and s* inside [`SCALE_BOUNDS`].
pub fn adopted_line(pts: &[(f64, f64, f64)], target: f64) -> Option<ResponseLine> {
    let (lo, hi) = SCALE_BOUNDS;
    response_line(pts, target)
        .filter(|l| l.slope_kn > 0.0 && l.s_star.is_finite() && (lo..=hi).contains(&l.s_star))
}

/// Step of the nearly-noiseless search of a first calibration: s from the ratio
/// target/F after one run, then regula falsi inside a bracket or a secant step outside it.
/// Err: why the search stops.
pub(super) fn search_step(pts: &[(f64, f64, f64)]) -> Result<f64, String> {
    let (lo, hi) = SCALE_BOUNDS;
    let by_distance = |a: &(f64, f64, f64), b: &(f64, f64, f64)| {
        (a.1 - TARGET_SHEAR_KN)
            .abs()
            .total_cmp(&(b.1 - TARGET_SHEAR_KN).abs())
    };
    let best = pts.iter().copied().min_by(by_distance).ok_or("no runs")?;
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
            // secant through the two points nearest the target
            let mut q = pts.to_vec();
            q.sort_by(by_distance);
            let (a, b) = (q[0], q[1]);
            let slope = (b.1 - a.1) / (b.0 - a.0);
            if !(slope.is_finite()) || (b.1 - a.1).abs() < 2.0 * (a.2.hypot(b.2)) {
                // response flat within the noise: try the far bound once
                let far = if TARGET_SHEAR_KN > a.1 { hi } else { lo };
                if pts.iter().any(|p| (p.0 - far).abs() < 1e-6) {
                    return Err(format!(
                        "shear does not respond to μ beyond its noise (ΔF {:.2} kN between s {:.3} and {:.3}, SE {:.2}); bound s = {far} already run",
                        b.1 - a.1,
                        a.0,
                        b.0,
                        a.2.hypot(b.2)
                    ));
                }
                far
            } else {
                (a.0 + (TARGET_SHEAR_KN - a.1) / slope).clamp(lo, hi)
            }
        }
    };
    if pts.iter().any(|p| (p.0 - next).abs() < 1e-3) {
        return Err(format!(
            "the search returns to s = {next:.3}, already run: the target is not reachable in s ∈ [{lo}, {hi}]"
        ));
    }
    Ok(next)
}

/// Scale of the first new run: `start_scale` (--start-scale), else s* of the earlier runs
/// `pts`, else a search step from them, else s = 1.
pub fn first_scale(start_scale: Option<f64>, pts: &[(f64, f64, f64)]) -> f64 {
    start_scale.unwrap_or_else(|| {
        adopted_line(pts, TARGET_SHEAR_KN)
            .map(|l| l.s_star)
            .or_else(|| search_step(pts).ok())
            .unwrap_or(1.0)
    })
}

/// Smallest span of s over which [`phi_hat`] fits a line rather than taking the mean. φ falls
/// by ≈ 0.028 per unit s (727 → 666 kg/m³ at ρp 1357 over s 1 → 2.6) and scatters by ≈ 1 %
/// (≈ 0.005) from run to run, so over a span of 0.05 the fitted slope would be noise five
/// times the signal and extrapolate wildly; over 0.3 the change (≈ 0.008) is above it.
pub const PHI_LINE_MIN_SPAN: f64 = 0.3;

/// Packing fraction φ = ρ_stream / ρp of the stream past the gate at scale `s`, estimated
/// from the runs' (s, φ) `pts`: the least-squares straight line φ(s) through them when their
/// s span at least [`PHI_LINE_MIN_SPAN`] (φ falls with the friction: more friction, looser
/// stream; it barely depends on ρp), else the mean φ (one run, replicates, or runs close
/// together in s), None without runs.
pub fn phi_hat(pts: &[(f64, f64)], s: f64) -> Option<f64> {
    if pts.is_empty() {
        return None;
    }
    let n = pts.len() as f64;
    let sbar = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let pbar = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - sbar).powi(2)).sum();
    let span = pts.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max)
        - pts.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    if span < PHI_LINE_MIN_SPAN || sxx <= 1e-12 {
        return Some(pbar);
    }
    let b = pts.iter().map(|p| (p.0 - sbar) * (p.1 - pbar)).sum::<f64>() / sxx;
    Some(pbar + b * (s - sbar))
}

/// Range of ρp `--match-stream-density` accepts \[kg/m³\]: coal is 1300–1500 (seed Table
/// 12); a packing fraction of 0.17–1.7 at 860 kg/m³ is no sphere packing.
pub const MATCHED_DENSITY_RANGE_KG_M3: (f64, f64) = (500.0, 5000.0);

/// The ρp of a `--match-stream-density` run: ρ_site / φ̂ (rounded to 0.1 kg/m³), or the
/// scenario's own ρp `own` when no run has a stream density yet (`phi` None). Err for a
/// ρp outside [`MATCHED_DENSITY_RANGE_KG_M3`] or not finite.
pub fn stream_matched_density(
    site_kg_m3: f64,
    phi: Option<f64>,
    own_kg_m3: f64,
) -> Result<f64, FeederDemError> {
    let rho = round1(phi.map_or(own_kg_m3, |p| site_kg_m3 / p));
    let (lo, hi) = MATCHED_DENSITY_RANGE_KG_M3;
    if !(rho.is_finite() && (lo..=hi).contains(&rho)) {
        return Err(FeederDemError::Invalid(format!(
            "--match-stream-density: particle density ρp = {rho} kg/m³ ({}) is outside [{lo}, {hi}] kg/m³; the stream densities of the runs do not give a usable packing fraction",
            match phi {
                Some(p) => format!("site stream {site_kg_m3} kg/m³ / φ̂(s) {p:.4}"),
                None => "the scenario's own".into(),
            }
        )));
    }
    Ok(rho)
}

/// (s, φ) of a run for [`phi_hat`]: both densities recorded, finite and positive.
pub(super) fn phi_point(s: f64, rho_p: Option<f64>, stream: Option<f64>) -> Option<(f64, f64)> {
    let (r, q) = (rho_p?, stream?);
    (s.is_finite() && r.is_finite() && q.is_finite() && r > 0.0 && q > 0.0).then(|| (s, q / r))
}

/// The (s, φ) points of records.
pub fn phi_points(records: &[RunRecord]) -> Vec<(f64, f64)> {
    records
        .iter()
        .filter_map(|r| phi_point(r.scale, r.particle_density_kg_m3, r.stream_density_kg_m3))
        .collect()
}

/// A new run of `setup`'s mode: marks it stream-matched with `--match-stream-density`, and then
/// adds its (s, φ) to `phi_pts` for the next run's ρp.
pub(super) fn mark_stream_matched(setup: &CalSetup, r: &mut CalRun, phi_pts: &mut Vec<(f64, f64)>) {
    r.stream_matched = setup.match_stream_density;
    if !setup.match_stream_density {
        return;
    }
    if let Some(p) = phi_point(
        r.scale,
        Some(r.particle_density_kg_m3),
        Some(r.stream_density_kg_m3),
    ) {
        phi_pts.push(p);
    }
}

/// The settings and ρp of a new run at scale `s`: in `--match-stream-density` mode the set-up's
/// settings at ρp = ρ_site / φ̂(s) from `phi_pts` (logged), else the set-up's settings as
/// they are (ρp None: not part of the fill identity).
pub(super) fn density_for_run(
    setup: &CalSetup,
    s: f64,
    phi_pts: &[(f64, f64)],
    log: &mut dyn std::io::Write,
) -> Result<(DemSettings, Option<f64>), FeederDemError> {
    let mut st = setup.settings.clone();
    let Some(rho) = run_density(setup, s, phi_pts)? else {
        return Ok((st, None));
    };
    let _ = match phi_hat(phi_pts, s) {
        Some(p) => writeln!(
            log,
            "ρp = {rho:.1} kg/m³ (φ̂(s = {s:.4}) = {p:.4} from {} runs; site stream {:.0} kg/m³ / φ̂)",
            phi_pts.len(),
            setup.site_density_kg_m3
        ),
        None => writeln!(
            log,
            "ρp = {rho:.1} kg/m³ (the scenario's own: no run with a stream density yet)"
        ),
    };
    st.particle_density_kg_m3 = Some(rho);
    Ok((st, Some(rho)))
}

/// The ρp a `--match-stream-density` run at `s` would get, for its fill identity (None in the
/// default mode or when the ρp is refused; the run itself then reports why).
pub(super) fn identity_density(setup: &CalSetup, s: f64, phi_pts: &[(f64, f64)]) -> Option<f64> {
    run_density(setup, s, phi_pts).ok().flatten()
}

/// The ρp of a run of `setup` at `s`: None in the default mode, else
/// [`stream_matched_density`] at φ̂(s).
pub(super) fn run_density(
    setup: &CalSetup,
    s: f64,
    phi_pts: &[(f64, f64)],
) -> Result<Option<f64>, FeederDemError> {
    if !setup.match_stream_density {
        return Ok(None);
    }
    stream_matched_density(
        setup.site_density_kg_m3,
        phi_hat(phi_pts, s),
        setup.settings.coal_density_kg_m3(),
    )
    .map(Some)
}

/// Step between candidate scales when a candidate's fill is already in the file.
pub const SEED_NUDGE: f64 = 0.005;

/// The scale nearest `s` (s, s + δ, s − δ, s + 2δ, … with δ = [`SEED_NUDGE`], inside
/// [`SCALE_BOUNDS`]) whose fill seed is not in `used`: a new run must be a new fill. The
/// nudge of 0.2 % in μ moves the shear by ≈ 0.2 kN (dF/ds ≈ 36 kN), far below the ≈ 4 kN
/// scatter between fills. None when 21 candidates are all used. `particle_density(c)`: the
/// ρp of a run at scale c for its identity ([`fill_identity`]; `None` except with
/// `--match-stream-density`).
pub fn unused_scale(
    s: f64,
    path: &FrictionPath,
    used: &BTreeSet<String>,
    generator: u64,
    particle_density: &dyn Fn(f64) -> Option<f64>,
) -> Option<f64> {
    let (lo, hi) = SCALE_BOUNDS;
    (0..21)
        .map(|k| {
            let m = f64::from((k + 1) / 2) * if k % 2 == 1 { 1.0 } else { -1.0 };
            s + m * SEED_NUDGE
        })
        .filter(|c| (lo..=hi).contains(c))
        .find(|c| {
            !used.contains(&fill_identity(
                &path.at(*c),
                generator,
                particle_density(*c),
            ))
        })
}

/// Checks that a new run's fill is not one already in the file.
pub fn check_new_seed(
    fr: &Friction,
    used: &BTreeSet<String>,
    generator: u64,
    particle_density: Option<f64>,
) -> Result<String, FeederDemError> {
    let seed = fill_identity(fr, generator, particle_density);
    if used.contains(&seed) {
        return Err(FeederDemError::Invalid(format!(
            "a new calibration run at μs cc {:.4}, cs {:.4}, cr {:.4}, μr {:.4}{} would repeat fill seed {seed}, a fill already in the calibration file (the same fill is not an independent sample)",
            fr.mu_s_coal_coal,
            fr.mu_s_coal_steel,
            fr.mu_s_coal_rubber,
            fr.mu_r,
            particle_density
                .map(|r| format!(", ρp {r:.1} kg/m³"))
                .unwrap_or_default()
        )));
    }
    Ok(seed)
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
    /// Standard error of the line at s*, √(var F̄ + (s* − s̄)² var b) = |b|·SE(s*) \[kN\].
    pub shear_se_kn: f64,
    /// χ² per degree of freedom of the runs about the line, Σ w·(F − F̂)² / (n − 2) (NaN for
    /// two runs): ≈ 1 when the runs scatter as their SEs say.
    pub chi2_dof: f64,
}

/// One line on the response fit (for the calibration file and the log).
pub fn response_text(r: Option<&ResponseLine>) -> String {
    match r {
        Some(r) => format!(
            "response line over {} runs (weights 1/SE²): dF/ds {:.1} ± {:.1} kN, crosses {TARGET_SHEAR_KN} kN at s* = {:.4} ± {:.4}, i.e. F(s*) = {TARGET_SHEAR_KN} ± {:.2} kN; {}",
            r.n,
            r.slope_kn,
            r.slope_se_kn,
            r.s_star,
            r.s_star_se,
            r.shear_se_kn,
            if r.chi2_dof.is_finite() {
                format!("χ²/dof {:.2} about the line", r.chi2_dof)
            } else {
                "no χ² (two runs: no degree of freedom about the line)".into()
            }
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
        shear_se_kn: (var_f + d * d * var_b).sqrt(),
        chi2_dof: if use_pts.len() > 2 {
            use_pts
                .iter()
                .zip(&w)
                .map(|(p, w)| w * (p.1 - fbar - b * (p.0 - sbar)).powi(2))
                .sum::<f64>()
                / (use_pts.len() - 2) as f64
        } else {
            f64::NAN
        },
    })
}

impl Settle {
    /// The warning for a fill whose outlet servo ran into its gain bound short of Vf (the
    /// overburden at the outlet not reached: the slice carries the lid's pressure onto the
    /// hopper walls, e.g. when the fill left it too low), so the run's shear is not at the
    /// Roberts overburden.
    pub fn overburden_warning(&self) -> Option<String> {
        crate::model::outlet_servo_warning(self.lid_gain, self.outlet_ratio, None)
            .map(|w| format!("WARNING: {w}; this run is not comparable"))
    }
}
