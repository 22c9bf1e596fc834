//! Site back-calculation from the motor current readings (seed 9.4, reference-data §4).

use serde::Serialize;

use crate::scenario::Site;

/// Powers, forces and the shear by difference, both from √3·V·I·cos φ and from the powers
/// the case study printed.
#[derive(Debug, Clone, Serialize)]
pub struct SiteBackCalc {
    /// √3·V·I·cos φ at start-up, W.
    pub startup_power_w: f64,
    /// √3·V·I·cos φ running empty, W.
    pub empty_power_w: f64,
    /// Printed start-up power, W.
    pub printed_startup_power_w: Option<f64>,
    /// Printed empty-running power, W.
    pub printed_empty_power_w: Option<f64>,
    /// printed/recomputed − 1 at start-up.
    pub printed_startup_excess: Option<f64>,
    /// printed/recomputed − 1 running empty.
    pub printed_empty_excess: Option<f64>,
    /// ηc·ηg.
    pub total_efficiency: f64,
    /// P·η/v at start-up from the recomputed power, N.
    pub startup_force_n: f64,
    /// P·η/v running empty from the recomputed power, N.
    pub empty_force_n: f64,
    /// Shear by difference from the recomputed powers, N.
    pub shear_n: f64,
    /// P·η/v at start-up from the printed power, N.
    pub printed_startup_force_n: Option<f64>,
    /// P·η/v running empty from the printed power, N.
    pub printed_empty_force_n: Option<f64>,
    /// Shear by difference from the printed powers, N (the seed's 90.89 kN).
    pub printed_shear_n: Option<f64>,
    /// What the calculation leaves out.
    pub notes: Vec<String>,
}

/// P = √3·V·I·cos φ, F = P·ηc·ηg/v, shear = F_start − F_empty (seed 9.4).
pub fn site_back_calculation(site: &Site) -> SiteBackCalc {
    let p = |i: f64| 3f64.sqrt() * site.line_voltage_v * i * site.power_factor;
    let eta = site.coupling_efficiency * site.gearbox_efficiency;
    let force = |w: f64| w * eta / site.belt_speed_m_s;
    let ps = p(site.startup_current_a);
    let pe = p(site.empty_current_a);
    let fps = site.printed_startup_power_w.map(force);
    let fpe = site.printed_empty_power_w.map(force);
    let notes = vec![
        format!(
            "cos φ = {} is a full-load figure. A 110 kW 4-pole motor at 525 V is rated ≈ 147 A with a magnetizing current of ≈ 0.25–0.35 × 147 ≈ 37–51 A (reference-data §8): at {} A running empty it is close to no load, its power factor is far below {} and the shaft power is ≈ 14 kW, not {:.1} kW. The empty-running force and so the split between resistance and shear by difference are biased (reference-data §4/§8).",
            site.power_factor,
            site.empty_current_a,
            site.power_factor,
            pe / 1e3
        ),
        "the start-up reading is a clamp-meter RMS value with its own averaging lag, taken during acceleration (belt inertia and the fluid coupling's start-up torque are in it).".to_string(),
    ];
    SiteBackCalc {
        startup_power_w: ps,
        empty_power_w: pe,
        printed_startup_power_w: site.printed_startup_power_w,
        printed_empty_power_w: site.printed_empty_power_w,
        printed_startup_excess: site.printed_startup_power_w.map(|x| x / ps - 1.0),
        printed_empty_excess: site.printed_empty_power_w.map(|x| x / pe - 1.0),
        total_efficiency: eta,
        startup_force_n: force(ps),
        empty_force_n: force(pe),
        shear_n: force(ps) - force(pe),
        printed_startup_force_n: fps,
        printed_empty_force_n: fpe,
        printed_shear_n: match (fps, fpe) {
            (Some(a), Some(b)) => Some(a - b),
            _ => None,
        },
        notes,
    }
}
