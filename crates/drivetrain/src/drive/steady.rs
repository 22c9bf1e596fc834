//! The steady running point of the drive without transients (equivalent circuit, coupling
//! table, gearbox).

use serde::{Deserialize, Serialize};

use crate::effect::ActiveEffects;
use crate::error::{Error, Result, check_input};
use crate::motor::{C64, Motor};
use crate::params::DriveParams;

/// Steady running point (no transients, full fill, warm oil).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SteadyPoint {
    /// Motor operating point (equivalent circuit).
    pub motor: crate::motor::OperatingPoint,
    /// Coupling slip \[-\].
    pub coupling_slip: f64,
    /// Coupling torque \[N·m\].
    pub coupling_torque_nm: f64,
    /// Coupling slip loss \[W\].
    pub coupling_loss_w: f64,
    /// Gearbox loss \[W\].
    pub gearbox_loss_w: f64,
    /// Belt speed \[m/s\].
    pub belt_speed_mps: f64,
    /// Total belt force (resistance + shear) \[N\].
    pub belt_force_n: f64,
    /// Power delivered to the belt F·v \[W\].
    pub belt_power_w: f64,
}

/// Steady running with shear `shear_n` \[N\] and the resistance of `params.load` (equivalent
/// circuit + coupling table + gearbox; effects: supply sag and magnetizing are applied).
pub fn steady_running(params: &DriveParams, shear_n: f64) -> Result<SteadyPoint> {
    check_input("shear_n", shear_n)?;
    let mut p = params.clone();
    p.resolve()?;
    let fx = ActiveEffects::from_list(&p.effects)?;
    let mut motor = Motor::new(
        &p.motor.datasheet,
        p.motor
            .circuit
            .ok_or_else(|| Error::FitFailed("no circuit".into()))?,
    );
    motor.line_voltage_v = p.supply.line_voltage_v;
    if let Some(s) = fx.magnetizing {
        motor.circuit.xm_ohm *= s;
    }
    let (rs, xs) = fx.sag.unwrap_or((0.0, 0.0));
    let z_src = C64::new(rs, xs);
    let g = &p.gearbox;
    let r = p.conveyor.pulley_diameter_m / 2.0;
    let f = p.load.resistance_n + shear_n;
    let t_in = f * r / (g.ratio * g.efficiency);
    let s_m = motor.slip_for_torque(t_in, 1.0, z_src)?;
    let op = motor.operating_point(s_m, 1.0, z_src);
    let w_p = (1.0 - s_m) * motor.omega_sync();
    let cp = &p.coupling;
    let lam_req = t_in / (cp.rho_d5() * w_p * w_p);
    let lam_max = cp.lambda_value.iter().cloned().fold(0.0, f64::max);
    if lam_req > lam_max {
        return Err(Error::NoOperatingPoint(format!(
            "coupling cannot transmit {t_in:.0} N·m at {w_p:.1} rad/s"
        )));
    }
    let (mut a, mut b) = (0.0, 1.0);
    for _ in 0..80 {
        let m = 0.5 * (a + b);
        if cp.lambda_full(m) < lam_req {
            a = m;
        } else {
            b = m;
        }
    }
    let s_c = 0.5 * (a + b);
    let w_t = w_p * (1.0 - s_c);
    let v = w_t * r / g.ratio;
    Ok(SteadyPoint {
        motor: op,
        coupling_slip: s_c,
        coupling_torque_nm: t_in,
        coupling_loss_w: t_in * (w_p - w_t),
        gearbox_loss_w: t_in * w_t * (1.0 - g.efficiency),
        belt_speed_mps: v,
        belt_force_n: f,
        belt_power_w: f * v,
    })
}
