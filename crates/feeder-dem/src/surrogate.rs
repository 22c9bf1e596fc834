//! The DEM-calibrated belt-load surrogate: shear force against belt speed (and
//! acceleration) tabulated from a calibrated start-up run, in the format of
//! `models/load_surrogate.toml` read by `fmu::models::load_surrogate::ShearTable`.

use std::fmt::Write as _;
use std::path::Path;

use super::output::Row;
use super::{FeederDemError, io_err};

/// Speed axis of the table \[m/s\].
pub const SPEED_AXIS_M_S: [f64; 11] = [0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.35, 0.5, 0.65, 0.7, 1.0];
/// Speeds from this fraction of full speed up take the steady plateau: a loaded drive runs
/// 2–4 % below the DEM's prescribed full speed (coupling and motor slip), and the ramp rows
/// there are a transient (the shear is still coming down from the start-up peak), while the
/// steady Coulomb shear does not depend on the speed (Roberts, reference-data §3).
pub const PLATEAU_FROM_FRACTION: f64 = 0.92;
/// Acceleration axis \[m/s²\] (the start-up ramp has one acceleration; see the file note).
pub const ACCEL_AXIS_M_S2: [f64; 3] = [-1.0, 0.0, 1.0];

/// The tabulated curve.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Surrogate {
    /// Steady shear force at full speed \[kN\].
    pub dynamic_shear_kn: f64,
    /// Peak near standstill / steady.
    pub breakaway_factor: f64,
    /// Speed below which the breakaway level applies \[m/s\].
    pub breakaway_speed_mps: f64,
    /// Force per speed point \[kN\] (same for every acceleration column).
    pub force_kn: Vec<f64>,
    /// Ramp acceleration of the run \[m/s²\].
    pub ramp_accel_mps2: f64,
    /// Largest shear during the ramp \[kN\] and the belt speed where it occurred \[m/s\].
    pub ramp_peak: (f64, f64),
    /// Mean shear at rest just before the belt starts \[kN\].
    pub at_rest_kn: f64,
}

/// Tabulates a start-up run: bins the ramp samples by belt speed (mean shear in each bin,
/// ±25 % of the point or ±0.005 m/s), the steady samples at full speed; points beyond the
/// run's speed take the steady value; the standstill point is the breakaway peak (largest
/// shear while v < 0.02 m/s).
pub fn tabulate(rows: &[Row], full_speed_m_s: f64, ramp_time_s: f64) -> Surrogate {
    let moving: Vec<&Row> = rows.iter().filter(|r| r.stage != "fill").collect();
    let steady: Vec<f64> = moving
        .iter()
        .filter(|r| r.stage == "steady")
        .map(|r| r.s.shear_belt_n / 1e3)
        .collect();
    let dynamic = if steady.is_empty() {
        moving.last().map(|r| r.s.shear_belt_n / 1e3).unwrap_or(0.0)
    } else {
        steady.iter().sum::<f64>() / steady.len() as f64
    };
    let bs = 0.02;
    let peak = moving
        .iter()
        .filter(|r| r.s.belt_speed_m_s < bs)
        .map(|r| r.s.shear_belt_n / 1e3)
        .fold(f64::NEG_INFINITY, f64::max);
    let peak = if peak.is_finite() { peak } else { dynamic };
    let mut force = vec![];
    for &v in &SPEED_AXIS_M_S {
        let f = if v < bs * 0.5 {
            peak
        } else if v >= full_speed_m_s * PLATEAU_FROM_FRACTION {
            dynamic
        } else {
            let w = (0.25 * v).max(0.005);
            let sel: Vec<f64> = moving
                .iter()
                .filter(|r| r.stage == "ramp" && (r.s.belt_speed_m_s - v).abs() <= w)
                .map(|r| r.s.shear_belt_n / 1e3)
                .collect();
            if sel.is_empty() {
                dynamic
            } else {
                sel.iter().sum::<f64>() / sel.len() as f64
            }
        };
        force.push(f.max(0.0));
    }
    let ramp_peak = moving
        .iter()
        .filter(|r| r.stage == "ramp")
        .map(|r| (r.s.shear_belt_n / 1e3, r.s.belt_speed_m_s))
        .fold(
            (f64::NEG_INFINITY, 0.0),
            |a, b| if b.0 > a.0 { b } else { a },
        );
    let rest: Vec<f64> = rows
        .iter()
        .filter(|r| r.s.belt_speed_m_s == 0.0)
        .rev()
        .take(20)
        .map(|r| r.s.shear_belt_n / 1e3)
        .collect();
    let at_rest = if rest.is_empty() {
        f64::NAN
    } else {
        rest.iter().sum::<f64>() / rest.len() as f64
    };
    Surrogate {
        dynamic_shear_kn: dynamic.max(0.0),
        // the table's standstill row over the steady level (≥ 0: the FMU reads forces as
        // magnitudes resisting the motion)
        breakaway_factor: if dynamic > 0.0 {
            peak.max(0.0) / dynamic
        } else {
            1.0
        },
        breakaway_speed_mps: bs,
        force_kn: force,
        ramp_accel_mps2: full_speed_m_s / ramp_time_s,
        ramp_peak: if ramp_peak.0.is_finite() {
            ramp_peak
        } else {
            (dynamic, full_speed_m_s)
        },
        at_rest_kn: at_rest,
    }
}

/// The file note on the breakaway: whether the run shows a peak at standstill.
fn breakaway_note(s: &Surrogate) -> String {
    let peak0 = s.force_kn.first().copied().unwrap_or(0.0);
    if s.breakaway_factor > 1.0 {
        format!(
            "# Breakaway: the standstill row {peak0:.2} kN is {:.3} × the steady level.\n#\n",
            s.breakaway_factor
        )
    } else {
        format!(
            "# NO BREAKAWAY PEAK in this run: at rest the bed puts {:.2} kN on the belt, and the\n\
             # shear is mobilised as the belt moves (the DEM bed deforms before it slides), so the\n\
             # standstill row is {peak0:.2} kN (factor {:.3}). The low-speed rows are therefore\n\
             # displacement- rather than speed-driven and hold for this ramp rate only.\n\
             # The largest shear in the ramp is {:.2} kN at {:.2} m/s ({:.3} × the steady level):\n\
             # with the outlet servo this start-up peak is the arch of the locked slice releasing\n\
             # onto the outlet before the servo gain comes down (docs/feeder-dem.md), so it is a\n\
             # time-since-start effect of this model tabulated against speed.\n#\n",
            s.at_rest_kn,
            s.breakaway_factor,
            s.ramp_peak.0,
            s.ramp_peak.1,
            if s.dynamic_shear_kn > 0.0 {
                s.ramp_peak.0 / s.dynamic_shear_kn
            } else {
                f64::NAN
            }
        )
    }
}

/// Writes the table in the `models/load_surrogate.toml` format (keys: label,
/// dynamic_shear_kn, breakaway_factor, breakaway_speed_mps, speed_mps, accel_mps2, force_kn).
pub fn write(path: &Path, s: &Surrogate, source: &str) -> Result<(), FeederDemError> {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "# FeederLoadSurrogate: horizontal shear force of the hopper load on the feeder belt against\n\
         # belt speed and belt acceleration, read by the FeederLoadSurrogate FMU (resources/) and by\n\
         # in-process users of the `fmu` crate.\n#\n\
         # STATUS: DEM-calibrated, written by `feeder calibrate` from {source}.\n\
         # Rows: mean DEM shear force on the belt in speed bins of the start-up ramp (0 → full speed\n\
         # at {:.3} m/s²); the standstill row is the breakaway peak (largest shear while v < {} m/s);\n\
         # speeds from 92 % of full speed up: the steady plateau (the drive runs at 2–4 % slip).\n\
         # The DEM ran one ramp rate, so the acceleration columns are equal (no acceleration dependence resolved; the accelerated\n\
         # mass of the load belongs to the drivetrain's belt mass).\n#\n{}\
         # Layout: force_kn[i][j] is the force at speed_mps[i] and accel_mps2[j]; bilinear\n\
         # interpolation inside, constant beyond the end points. The force is a magnitude resisting\n\
         # the belt motion (the drive applies its direction). |speed| is used for negative speeds.\n",
        s.ramp_accel_mps2,
        s.breakaway_speed_mps,
        breakaway_note(s)
    );
    let _ = writeln!(t, "label = \"DEM-calibrated load curve ({source})\"");
    let _ = writeln!(t, "dynamic_shear_kn = {:.3}", s.dynamic_shear_kn);
    let _ = writeln!(t, "breakaway_factor = {:.4}", s.breakaway_factor);
    let _ = writeln!(t, "breakaway_speed_mps = {}", s.breakaway_speed_mps);
    let axis = |a: &[f64]| {
        a.iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let _ = writeln!(t, "\nspeed_mps = [{}]", axis(&SPEED_AXIS_M_S));
    let _ = writeln!(t, "accel_mps2 = [{}]", axis(&ACCEL_AXIS_M_S2));
    let _ = writeln!(t, "force_kn = [");
    for (v, f) in SPEED_AXIS_M_S.iter().zip(&s.force_kn) {
        let _ = writeln!(t, "  [{f:.3}, {f:.3}, {f:.3}],  # {v} m/s");
    }
    let _ = writeln!(t, "]");
    feeder_model::atomic::write(path, t).map_err(|e| io_err(path, e))
}
