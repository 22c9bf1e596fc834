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
    /// Every run of the search: (μs coal–coal, μs coal–steel, μs coal–rubber, μr, shear kN).
    #[serde(default)]
    pub runs: Vec<[f64; 5]>,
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
use super::run::{self, RunOptions, RunSummary, prepare, run_belt, window_means};
use super::{DemSettings, FeederDem, RobertsPressure, io_err, overburden_law};
use crate::scenario::Scenario;

/// Site horizontal shear force, CV014 after alteration (SPEC §4) \[kN\].
pub const TARGET_SHEAR_KN: f64 = 90.89;
/// Calibration tolerance (SPEC §4: ± 2 %).
pub const TARGET_TOLERANCE: f64 = 0.02;
/// Bounds of the scale factor on the base friction vector.
pub const SCALE_BOUNDS: (f64, f64) = (0.3, 3.0);

/// One short calibration run (from the cached fill: 0.5 s settle at the new friction, belt
/// ramp over 1 s, 2 s steady; shear averaged over the last 1.5 s).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CalRun {
    /// What the run was for ("search" or "sensitivity <μ>").
    pub purpose: &'static str,
    /// Friction of the run.
    pub friction: Friction,
    /// Plateau shear force on the belt \[kN\].
    pub shear_kn: f64,
    /// Peak shear during the ramp \[kN\].
    pub peak_kn: f64,
    /// Vertical load on the belt \[kN\].
    pub belt_load_kn: f64,
    /// Mass flow through the gate \[t/h\].
    pub gate_flow_tph: f64,
    /// Wall time \[s\].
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

/// One short plateau run from the filled state `fill` (bytes of [`FeederDem::save`]).
pub fn plateau_run(
    fill: &[u8],
    settings: &DemSettings,
    law: Option<RobertsPressure>,
    fr: &Friction,
    purpose: &'static str,
) -> Result<CalRun, FeederDemError> {
    let t0 = Instant::now();
    let mut m = FeederDem::load(fill, settings, law)?;
    m.set_friction(fr)?;
    let mut st = m.settings.clone();
    let t_fill = m.time_s();
    st.fill_time_s = t_fill + 0.5;
    st.ramp_time_s = 1.0;
    m.settings = st.clone();
    let t_end = st.fill_time_s + 1.0 + 2.0;
    let mut rows = vec![];
    let mut files = vec![];
    run_belt(&mut m, t_end, &mut rows, None, None, &mut files)?;
    let w = window_means(&rows, t_end - 1.5, t_end);
    let peak = rows
        .iter()
        .filter(|r| r.s.t_s > st.fill_time_s && r.s.t_s <= st.fill_time_s + 1.0)
        .map(|r| r.s.shear_belt_n / 1e3)
        .fold(0.0, f64::max);
    Ok(CalRun {
        purpose,
        friction: *fr,
        shear_kn: w[0],
        peak_kn: peak,
        belt_load_kn: w[2],
        gate_flow_tph: w[3],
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
    /// Whether |shear − 90.89| ≤ 2 %.
    pub within_tolerance: bool,
    /// Every run, in order.
    pub runs: Vec<CalRun>,
    /// dF/dμ at the fitted point, per coefficient (μs cc, μs cs, μs cr, μr) \[kN per 0.1\].
    pub sensitivity_kn_per_0_1: [f64; 4],
}

/// Calibrates along the path μ = s × base: secant iterations on F(s) − 90.89 kN (bracketed
/// in [`SCALE_BOUNDS`]), then one-at-a-time sensitivities (+0.1 on each coefficient).
/// Four coefficients and one measured force: the path fixes the ratios (the scenario's
/// base values) and the sensitivities show which coefficient the force depends on.
pub fn calibrate(
    scenario: &Scenario,
    out_dir: &std::path::Path,
    max_runs: usize,
    peak: bool,
    log: &mut dyn std::io::Write,
) -> Result<Calibration, FeederDemError> {
    let measure = |r: &CalRun| if peak { r.peak_kn } else { r.shear_kn };
    let mut settings = DemSettings::from_scenario(scenario)?;
    // the base vector is the scenario's own, not an earlier calibration
    let mut plain = scenario.clone();
    if let Some(d) = plain.dem.as_mut() {
        d.calibration_file = Some(String::new());
    }
    let base = DemSettings::from_scenario(&plain)?.friction;
    settings.friction = base;
    settings.friction_source = "calibration base".into();
    let law = overburden_law(scenario, &settings)?.map(|l| l.0);
    let (m, cached, _, wall) = prepare(&settings, law, out_dir, true, None)?;
    let _ = writeln!(
        log,
        "fill: {} particles, {}",
        m.inserted_count,
        if cached {
            "from checkpoint".to_string()
        } else {
            format!("{wall:.0} s")
        }
    );
    let fill = m.save()?;
    drop(m);
    let mut runs: Vec<CalRun> = vec![];
    let eval = |s: f64,
                purpose: &'static str,
                runs: &mut Vec<CalRun>,
                log: &mut dyn std::io::Write|
     -> Result<f64, FeederDemError> {
        let r = plateau_run(&fill, &settings, law, &scaled(&base, s), purpose)?;
        let _ = writeln!(
            log,
            "run {:>2} ({purpose}): s {:.3}  μs cc {:.3} cs {:.3} cr {:.3} μr {:.3} -> shear {:.2} kN (peak {:.2}), belt load {:.1} kN, gate flow {:.0} t/h  [{:.0} s]",
            runs.len() + 1,
            s,
            r.friction.mu_s_coal_coal,
            r.friction.mu_s_coal_steel,
            r.friction.mu_s_coal_rubber,
            r.friction.mu_r,
            r.shear_kn,
            r.peak_kn,
            r.belt_load_kn,
            r.gate_flow_tph,
            r.wall_s
        );
        runs.push(r);
        Ok(measure(&r))
    };
    let (lo, hi) = SCALE_BOUNDS;
    let mut a = (1.0, eval(1.0, "search", &mut runs, log)?);
    let s2 = (TARGET_SHEAR_KN / a.1.max(1.0))
        .clamp(lo, hi)
        .max(if a.1 < TARGET_SHEAR_KN { 1.3 } else { lo });
    let mut b = (s2, eval(s2, "search", &mut runs, log)?);
    let mut best = if (a.1 - TARGET_SHEAR_KN).abs() < (b.1 - TARGET_SHEAR_KN).abs() {
        a
    } else {
        b
    };
    while runs.len() < max_runs
        && (best.1 - TARGET_SHEAR_KN).abs() > TARGET_TOLERANCE * TARGET_SHEAR_KN
    {
        let slope = (b.1 - a.1) / (b.0 - a.0);
        let s = if slope.abs() > 1e-6 && slope.is_finite() {
            (b.0 + (TARGET_SHEAR_KN - b.1) / slope).clamp(lo, hi)
        } else {
            (b.0 * 1.3).clamp(lo, hi)
        };
        // a point already run (the bound again): the search cannot improve
        let cand = scaled(&base, s);
        if runs.iter().any(|r| {
            let f = r.friction;
            (f.mu_s_coal_coal - cand.mu_s_coal_coal).abs()
                + (f.mu_s_coal_steel - cand.mu_s_coal_steel).abs()
                + (f.mu_s_coal_rubber - cand.mu_s_coal_rubber).abs()
                + (f.mu_r - cand.mu_r).abs()
                < 1e-9
        }) {
            break;
        }
        let f = eval(s, "search", &mut runs, log)?;
        a = b;
        b = (s, f);
        if (f - TARGET_SHEAR_KN).abs() < (best.1 - TARGET_SHEAR_KN).abs() {
            best = b;
        }
    }
    let fitted = scaled(&base, best.0);
    // sensitivities: +0.1 on one coefficient at a time
    let mut sens = [0.0; 4];
    let names = [
        "sensitivity μs coal-coal",
        "sensitivity μs coal-steel",
        "sensitivity μs coal-rubber",
        "sensitivity μr",
    ];
    for (k, name) in names.iter().enumerate() {
        let mut f = fitted;
        match k {
            0 => f.mu_s_coal_coal += 0.1,
            1 => f.mu_s_coal_steel += 0.1,
            2 => f.mu_s_coal_rubber += 0.1,
            _ => f.mu_r += 0.1,
        }
        let r = plateau_run(&fill, &settings, law, &f, name)?;
        let _ = writeln!(
            log,
            "run {:>2} ({name} +0.1): shear {:.2} kN -> {:+.2} kN",
            runs.len() + 1,
            measure(&r),
            measure(&r) - best.1
        );
        sens[k] = measure(&r) - best.1;
        runs.push(r);
    }
    Ok(Calibration {
        target: if peak {
            "start-up peak"
        } else {
            "steady plateau"
        },
        base,
        scale: best.0,
        friction: fitted,
        shear_kn: best.1,
        within_tolerance: (best.1 - TARGET_SHEAR_KN).abs() <= TARGET_TOLERANCE * TARGET_SHEAR_KN,
        runs,
        sensitivity_kn_per_0_1: sens,
    })
}

/// Writes the calibration file.
pub fn write_calibration(path: &std::path::Path, c: &Calibration) -> Result<(), FeederDemError> {
    let f = CalibrationFile {
        mu_s_coal_coal: round4(c.friction.mu_s_coal_coal),
        mu_s_coal_steel: round4(c.friction.mu_s_coal_steel),
        mu_s_coal_rubber: round4(c.friction.mu_s_coal_rubber),
        mu_r: round4(c.friction.mu_r),
        note: format!(
            "feeder calibrate: CV014 after alteration, {} matched to {TARGET_SHEAR_KN} kN ± 2 % (SPEC §4); \
             path μ = s × base (base μs cc {:.3}, cs {:.3}, cr {:.3}, μr {:.3}), s = {:.4}; shear at the fitted \
             point {:.2} kN ({:+.1} %, {}); short plateau runs from the cached fill (0.5 s settle, 1 s ramp, \
             2 s steady); sensitivity dF per +0.1 [kN]: μs cc {:+.2}, cs {:+.2}, cr {:+.2}, μr {:+.2}",
            c.target,
            c.base.mu_s_coal_coal,
            c.base.mu_s_coal_steel,
            c.base.mu_s_coal_rubber,
            c.base.mu_r,
            c.scale,
            c.shear_kn,
            100.0 * (c.shear_kn - TARGET_SHEAR_KN) / TARGET_SHEAR_KN,
            if c.within_tolerance {
                "within tolerance"
            } else {
                "NOT within tolerance"
            },
            c.sensitivity_kn_per_0_1[0],
            c.sensitivity_kn_per_0_1[1],
            c.sensitivity_kn_per_0_1[2],
            c.sensitivity_kn_per_0_1[3]
        ),
        runs: c
            .runs
            .iter()
            .map(|r| {
                [
                    round4(r.friction.mu_s_coal_coal),
                    round4(r.friction.mu_s_coal_steel),
                    round4(r.friction.mu_s_coal_rubber),
                    round4(r.friction.mu_r),
                    (r.shear_kn * 100.0).round() / 100.0,
                ]
            })
            .collect(),
    };
    let text = format!(
        "# DEM friction calibrated to the site shear force (written by `feeder calibrate`).\n\
         # runs = [μs coal-coal, μs coal-steel, μs coal-rubber, μr, plateau shear kN] of every run.\n{}",
        toml::to_string(&f).map_err(|e| io_err(path, e))?
    );
    std::fs::write(path, text).map_err(|e| io_err(path, e))
}

fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

/// (case, DEM capacity, site, plug-flow estimate, run) of the capacity table.
type CapacityLine = (String, f64, Option<f64>, Option<f64>, RunSummary);

/// `feeder calibrate [SCENARIO]`: calibration on CV014 (or the given scenario), the
/// calibration file, then the blind capacity predictions of the three built-in cases.
pub fn cli(
    scenario: Option<&std::path::Path>,
    out_dir: Option<PathBuf>,
    max_runs: usize,
    skip_capacities: bool,
    write_surrogate: bool,
    peak: bool,
    out: &mut dyn std::io::Write,
) -> Result<(), FeederDemError> {
    let s = super::cli::load_scenario(scenario)?;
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
    let c = calibrate(&s, &dir.join("cv014"), max_runs, peak, out)?;
    let path = super::scenario_relative(&s, super::CALIBRATION_FILE);
    write_calibration(&path, &c)?;
    let _ = writeln!(
        out,
        "fitted: μs coal-coal {:.3}, coal-steel {:.3}, coal-rubber {:.3}, μr {:.3} (s = {:.3}) -> {:.2} kN vs site {TARGET_SHEAR_KN} kN ({:+.1} %, {})",
        c.friction.mu_s_coal_coal,
        c.friction.mu_s_coal_steel,
        c.friction.mu_s_coal_rubber,
        c.friction.mu_r,
        c.scale,
        c.shear_kn,
        100.0 * (c.shear_kn - TARGET_SHEAR_KN) / TARGET_SHEAR_KN,
        if c.within_tolerance {
            "within ± 2 %"
        } else {
            "NOT within ± 2 %"
        }
    );
    let _ = writeln!(
        out,
        "sensitivity (shear change for +0.1): μs coal-coal {:+.2} kN, coal-steel {:+.2} kN, coal-rubber {:+.2} kN, μr {:+.2} kN",
        c.sensitivity_kn_per_0_1[0],
        c.sensitivity_kn_per_0_1[1],
        c.sensitivity_kn_per_0_1[2],
        c.sensitivity_kn_per_0_1[3]
    );
    let _ = writeln!(out, "wrote {}", path.display());
    let js = dir.join("calibration.json");
    std::fs::write(
        &js,
        serde_json::to_string_pretty(&c).map_err(|e| io_err(&js, e))?,
    )
    .map_err(|e| io_err(&js, e))?;
    if skip_capacities {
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
            let src = format!(
                "CV014 start-up at μs cc {:.3} cs {:.3} cr {:.3} μr {:.3}",
                c.friction.mu_s_coal_coal,
                c.friction.mu_s_coal_steel,
                c.friction.mu_s_coal_rubber,
                c.friction.mu_r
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
