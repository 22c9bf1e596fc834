//! What the drive reports: the output and energy-account types, and computing them from
//! the state (phase peak, sliding-window and meter RMS, powers, speeds, forces, energies).

use serde::{Deserialize, Serialize};

use super::{
    Drive, E_COOL, E_CU_R, E_CU_S, E_DAMP, E_DRAG, E_FE, E_FW, E_GEAR, E_LOAD, E_SHEAR, E_SLIP,
    E_SRC, E_SRC_LOSS, E_SWITCH, E_TERM, FILL, MS_RC, OIL, Q_I2, V_B, V_P, W_M, X_B, X_P,
};
use crate::motor::C64;

/// Energy accounts since t = 0 \[J\].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EnergyAccount {
    /// Electrical energy delivered at the motor terminals.
    pub electrical_in_j: f64,
    /// Energy delivered by the source (incl. source-impedance loss).
    pub source_j: f64,
    /// Loss in the source impedance.
    pub source_loss_j: f64,
    /// Stator copper loss.
    pub stator_copper_j: f64,
    /// Rotor copper loss (both cages).
    pub rotor_copper_j: f64,
    /// Iron loss.
    pub iron_j: f64,
    /// Friction and windage.
    pub friction_windage_j: f64,
    /// Coupling slip heat.
    pub coupling_slip_j: f64,
    /// Cold-oil drag heat.
    pub coupling_drag_j: f64,
    /// Gearbox loss.
    pub gearbox_j: f64,
    /// Work against resistance + shear.
    pub load_work_j: f64,
    /// Of which against the hopper shear.
    pub shear_work_j: f64,
    /// Belt damper loss.
    pub belt_damping_j: f64,
    /// Heat from the coupling to ambient.
    pub coupling_cooling_j: f64,
    /// Magnetic energy lost when the contactor opens (arc; the stator current is cut).
    pub switching_j: f64,
    /// Kinetic energy now (all rotating and moving masses).
    pub kinetic_j: f64,
    /// Magnetic energy now (motor).
    pub magnetic_j: f64,
    /// Spring energy now (belt elasticity).
    pub spring_j: f64,
}

impl EnergyAccount {
    /// Electrical energy in − (losses + load work + stored energy) \[J\]; ≈ 0.
    pub fn balance_error_j(&self) -> f64 {
        self.electrical_in_j
            - (self.stator_copper_j
                + self.rotor_copper_j
                + self.iron_j
                + self.friction_windage_j
                + self.coupling_slip_j
                + self.coupling_drag_j
                + self.gearbox_j
                + self.load_work_j
                + self.belt_damping_j
                + self.switching_j
                + self.kinetic_j
                + self.magnetic_j
                + self.spring_j)
    }
}

/// Everything the model reports at one instant (also the sample type of
/// [`simulate_start`](super::simulate_start)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Outputs {
    /// Time since t = 0 \[s\].
    pub t_s: f64,
    /// Reported RMS line current \[A\]: sliding window of one mains cycle (three-phase mean
    /// square), or the meter window with [`crate::Effect::MeterLag`].
    pub i_rms_a: f64,
    /// RMS over the last mains cycle, regardless of meter lag \[A\].
    pub i_rms_cycle_a: f64,
    /// ∫₀ᵗ (i_a² + i_b² + i_c²)/3 dt, the three-phase mean square integrated since t = 0
    /// \[A²·s\]: its difference over any interval divided by the interval is the exact
    /// mean square of a true-RMS reading over it.
    pub i_ms_integral_a2s: f64,
    /// Instantaneous phase-a line current \[A\].
    pub i_phase_a_a: f64,
    /// Largest instantaneous |phase current| of any phase seen so far \[A\] (inrush peak).
    pub i_peak_a: f64,
    /// Terminal line-line RMS voltage \[V\].
    pub v_line_v: f64,
    /// Active power at the terminals \[W\].
    pub p_w: f64,
    /// Reactive power at the terminals \[var\].
    pub q_var: f64,
    /// Power factor P/S \[-\].
    pub power_factor: f64,
    /// Motor speed \[rpm\].
    pub n_motor_rpm: f64,
    /// Electromagnetic torque \[N·m\].
    pub torque_em_nm: f64,
    /// Coupling torque \[N·m\].
    pub torque_coupling_nm: f64,
    /// Coupling slip (ω_p − ω_t)/ω_p \[-\] (1 at standstill of the turbine).
    pub coupling_slip: f64,
    /// Working-circuit fill fraction \[-\].
    pub coupling_fill: f64,
    /// Coupling oil temperature \[°C\].
    pub oil_temp_c: f64,
    /// Oil above the fusible-plug temperature.
    pub oil_overtemp: bool,
    /// Turbine (gearbox input) speed \[rpm\].
    pub n_turbine_rpm: f64,
    /// Belt (load) speed \[m/s\].
    pub v_belt_mps: f64,
    /// Belt position (travel since t = 0) \[m\].
    pub x_belt_m: f64,
    /// Pulley surface speed \[m/s\].
    pub v_pulley_mps: f64,
    /// Hopper shear force acting (incl. breakaway/drawdown factors; at standstill the
    /// holding share) \[N\].
    pub f_shear_n: f64,
    /// Conveyor resistance acting \[N\].
    pub f_resistance_n: f64,
    /// Drive force at the pulley F_d \[N\].
    pub f_drive_n: f64,
    /// Belt spring force (elastic belt; = drive force when rigid) \[N\].
    pub f_belt_n: f64,
    /// Belt held by static friction.
    pub stuck: bool,
    /// Energy accounts.
    pub energy: EnergyAccount,
}

impl Drive {
    pub(super) fn phase_peak(&self, i_line: C64) -> f64 {
        let th = self.dq.omega_e * self.t;
        (0..3)
            .map(|k| {
                (i_line * C64::from_polar(1.0, th - k as f64 * 2.0 * std::f64::consts::PI / 3.0))
                    .re
                    .abs()
            })
            .fold(0.0, f64::max)
    }

    /// Sliding RMS over window `w` from the cumulative ∫|i|²/2 dt (three-phase mean square:
    /// (i_a² + i_b² + i_c²)/3 = |i|²/2 for the amplitude-invariant space vector).
    fn rms_over(&self, w: f64) -> f64 {
        let t_now = self.t;
        let q_now = self.y[Q_I2];
        let t0 = (t_now - w).max(0.0);
        if t_now - t0 <= 0.0 {
            return 0.0;
        }
        let h = &self.rms_hist;
        let k = h.partition_point(|e| e.0 <= t0);
        let q0 = if k == 0 {
            h.front().map(|e| e.1).unwrap_or(0.0)
        } else if k >= h.len() {
            h.back().map(|e| e.1).unwrap_or(0.0)
        } else {
            let (ta, qa) = h[k - 1];
            let (tb, qb) = h[k];
            qa + (qb - qa) * (t0 - ta) / (tb - ta).max(1e-300)
        };
        // the current before t = 0 was zero: a true-RMS meter averages it in, so divide by
        // the full window
        ((q_now - q0).max(0.0) / w).sqrt()
    }

    /// The meter's reading \[A\]: a sliding-window RMS, with a lagging meter mixed with its
    /// RC detector.
    fn meter_reading(&self) -> f64 {
        let w = self.rms_over(self.meter_w);
        let (beta, _) = self.meter_rc;
        if beta > 0.0 {
            ((1.0 - beta) * w * w + beta * self.y[MS_RC].max(0.0)).sqrt()
        } else {
            w
        }
    }

    /// Outputs at the current state.
    pub fn outputs(&self) -> Outputs {
        let a = match self.aux_cache {
            Some((t, a)) if t == self.t => a,
            _ => self.rhs(self.t, &self.y, self.contact).1,
        };
        let y = &self.y;
        let s = 1.5 * a.v_t * a.i_line.conj();
        let s_abs = s.norm();
        let th = self.dq.omega_e * self.t;
        let cp = &self.coupling;
        let psi = [
            C64::new(y[0], y[1]),
            C64::new(y[2], y[3]),
            C64::new(y[4], y[5]),
        ];
        let elastic = self.fx.elastic.is_some();
        let ke = 0.5 * self.j1 * y[W_M].powi(2)
            + 0.5 * self.j2 * a.w_t.powi(2)
            + 0.5 * self.m_p * y[V_P].powi(2)
            + 0.5 * self.m_b * y[V_B].powi(2);
        let spring = if elastic {
            0.5 * self.k_belt * (y[X_P] - y[X_B]).powi(2)
        } else {
            0.0
        };
        let energy = EnergyAccount {
            electrical_in_j: y[E_TERM],
            source_j: y[E_SRC],
            source_loss_j: y[E_SRC_LOSS],
            stator_copper_j: y[E_CU_S],
            rotor_copper_j: y[E_CU_R],
            iron_j: y[E_FE],
            friction_windage_j: y[E_FW],
            coupling_slip_j: y[E_SLIP],
            coupling_drag_j: y[E_DRAG],
            gearbox_j: y[E_GEAR],
            load_work_j: y[E_LOAD],
            shear_work_j: y[E_SHEAR],
            belt_damping_j: y[E_DAMP],
            coupling_cooling_j: y[E_COOL],
            switching_j: y[E_SWITCH],
            kinetic_j: ke,
            magnetic_j: self.dq.magnetic_energy_j(&psi),
            spring_j: spring,
        };
        Outputs {
            t_s: self.t,
            i_rms_a: self.meter_reading(),
            i_rms_cycle_a: self.rms_over(self.params.solver.rms_window_s),
            i_ms_integral_a2s: y[Q_I2],
            i_phase_a_a: (a.i_line * C64::from_polar(1.0, th)).re,
            i_peak_a: self.i_peak,
            v_line_v: a.v_t.norm() * 1.5f64.sqrt(),
            p_w: s.re,
            q_var: s.im,
            power_factor: if s_abs > 0.0 { s.re / s_abs } else { 0.0 },
            n_motor_rpm: y[W_M] * 30.0 / std::f64::consts::PI,
            torque_em_nm: a.t_em,
            torque_coupling_nm: a.t_c,
            coupling_slip: a.slip_c,
            coupling_fill: y[FILL],
            oil_temp_c: y[OIL],
            oil_overtemp: y[OIL] >= cp.fusible_plug_c,
            n_turbine_rpm: a.w_t * 30.0 / std::f64::consts::PI,
            v_belt_mps: y[V_B],
            x_belt_m: y[X_B],
            v_pulley_mps: y[V_P],
            f_shear_n: a.f_shear,
            f_resistance_n: a.f_res,
            f_drive_n: a.f_drive,
            f_belt_n: a.f_belt,
            stuck: a.stuck,
            energy,
        }
    }
}
