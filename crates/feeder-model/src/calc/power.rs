//! Total resistance, absorbed and motor power (seed 8.4.3, 8.5).

use serde::Serialize;

use crate::scenario::Design;

/// Which chain of calculation feeds the design figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Chain {
    /// The case study's own chain: seed-literal Method 2 × safety factor, and the total
    /// efficiency as printed (0.93). Reproduces 93.43 kN, 139.25 kN, 104.8 kW.
    SeedLiteral,
    /// Corrected Method 2 (γ·hs) × safety factor and ηc·ηg (0.9312).
    Corrected,
}

impl Chain {
    /// Label for tables.
    pub fn label(self) -> &'static str {
        match self {
            Chain::SeedLiteral => {
                "seed-literal chain (Method 2 with hs added as metres, ηT as printed)"
            }
            Chain::Corrected => "corrected chain (Method 2 with γ·hs, ηT = ηc·ηg)",
        }
    }
}

/// Design force and power (seed 8.5).
#[derive(Debug, Clone, Serialize)]
pub struct DesignChain {
    /// Which chain.
    pub chain: Chain,
    /// Selected Method 2 shear, N.
    pub selected_shear_n: f64,
    /// Safety factor.
    pub safety_factor: f64,
    /// Design shear = safety factor × selected shear, N.
    pub design_shear_n: f64,
    /// Conveyor resistances, N.
    pub resistance_n: f64,
    /// Fe max = resistance + design shear, N.
    pub fe_max_n: f64,
    /// Belt speed, m/s.
    pub belt_speed_m_s: f64,
    /// Pa = Fe·v, W.
    pub absorbed_power_w: f64,
    /// ηT used: printed (seed chain, if given) or ηc·ηg.
    pub total_efficiency: f64,
    /// Pm = Pa/ηT, W.
    pub motor_power_w: f64,
    /// Installed power, W.
    pub installed_power_w: f64,
    /// (installed − Pm)/installed.
    pub installed_margin: f64,
    /// Pm ≤ installed.
    pub installed_ok: bool,
}

/// Fe max = Fres + SF·Ff, Pa = Fe·v, Pm = Pa/ηT, installed power check.
///
/// `shear_n` is the Method 2 shear of the chain's variant; the seed-literal chain divides by
/// `design.printed_total_efficiency` when given (the seed's "93 %"), else by ηc·ηg.
pub fn design_chain(
    chain: Chain,
    shear_n: f64,
    resistance_n: f64,
    design: &Design,
    belt_speed_m_s: f64,
) -> DesignChain {
    let design_shear_n = design.safety_factor * shear_n;
    let fe = resistance_n + design_shear_n;
    let pa = fe * belt_speed_m_s;
    let exact = design.coupling_efficiency * design.gearbox_efficiency;
    let eta = match chain {
        Chain::SeedLiteral => design.printed_total_efficiency.unwrap_or(exact),
        Chain::Corrected => exact,
    };
    let pm = pa / eta;
    DesignChain {
        chain,
        selected_shear_n: shear_n,
        safety_factor: design.safety_factor,
        design_shear_n,
        resistance_n,
        fe_max_n: fe,
        belt_speed_m_s,
        absorbed_power_w: pa,
        total_efficiency: eta,
        motor_power_w: pm,
        installed_power_w: design.installed_power_w,
        installed_margin: (design.installed_power_w - pm) / design.installed_power_w,
        installed_ok: pm <= design.installed_power_w,
    }
}
