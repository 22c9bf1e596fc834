//! Induction motor: data sheet, double-cage equivalent circuit, steady state at slip `s`,
//! and the least-squares fit of the circuit to the data sheet.
//!
//! # Equivalent circuit (per phase, star equivalent, referred to the stator, at f_N)
//!
//! ```text
//!  V_t ─┬── Rs ── jXls ──┬────────┬──────────┐
//!       │                │        │          │
//!      Rfe              jXm    R1/s+jX1   R2/s+jX2      (cage 1: outer/starting,
//!       │                │        │          │           cage 2: inner/running)
//!  N  ──┴────────────────┴────────┴──────────┘
//! ```
//!
//! The iron-loss resistance `Rfe` sits across the terminals (the "approximate" circuit
//! position). Core loss is then `3·V_ph²/Rfe`, proportional to V² at fixed frequency like the
//! real core loss, and the dynamic dq model needs no extra state for it, so the steady state
//! of both models is exactly the same circuit. Friction and windage are a viscous torque
//! `T_fw = P_fw/ω_syn · ω/ω_syn` (power ∝ n², between bearing friction ∝ n and windage ∝ n³).
//! Stray-load losses are not separated: the fitted `Rs` is an effective stator resistance
//! that carries them (IEC 60034-2-1 would assign ≈ 1 % of input to them).

use nalgebra::{Complex, DMatrix, DVector, Dyn, Owned};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_range};

/// Complex number shorthand.
pub type C64 = Complex<f64>;

/// Data-sheet values of the motor (IEC, 4-pole IE3 110 kW class by default, reference-data §8).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorDatasheet {
    /// Rated shaft output power \[W\] (110 kW).
    pub rated_power_w: f64,
    /// Rated line-line voltage \[V\] (525 V).
    pub line_voltage_v: f64,
    /// Supply frequency \[Hz\] (50 Hz).
    pub frequency_hz: f64,
    /// Number of poles (4).
    pub poles: u32,
    /// Rated speed \[rpm\] (1490 rpm, reference-data §8: 705 N·m at 1490 rpm).
    pub rated_speed_rpm: f64,
    /// Rated line current \[A\] (≈ 147 A at 525 V, range 142–152 A).
    pub rated_current_a: f64,
    /// Efficiency at 100 %, 75 % and 50 % of rated output \[-\] (0.955, 0.956, 0.950).
    pub efficiency: [f64; 3],
    /// Power factor at 100 %, 75 % and 50 % of rated output \[-\] (0.86, 0.83, 0.75).
    pub power_factor: [f64; 3],
    /// No-load current / rated current \[-\] (0.30, range 0.25–0.35).
    pub no_load_current_ratio: f64,
    /// Locked-rotor current / rated current \[-\] (7.0, range 6.5–7.8).
    pub locked_rotor_current_ratio: f64,
    /// Locked-rotor torque / rated torque \[-\] (2.4, range 2.0–2.8).
    pub locked_rotor_torque_ratio: f64,
    /// Breakdown torque / rated torque \[-\] (2.8, range 2.5–3.2).
    pub breakdown_torque_ratio: f64,
    /// Friction and windage loss at rated speed \[W\]. Not separable from core loss by the
    /// data-sheet points, so it is given (estimate 0.6 % of P_N = 660 W, range 0.4–1 %).
    pub friction_windage_w: f64,
    /// Rotor moment of inertia \[kg·m²\] (1.8, range 1.5–2.2).
    pub inertia_kgm2: f64,
}

impl Default for MotorDatasheet {
    fn default() -> Self {
        Self {
            rated_power_w: 110e3,
            line_voltage_v: 525.0,
            frequency_hz: 50.0,
            poles: 4,
            rated_speed_rpm: 1490.0,
            rated_current_a: 147.0,
            efficiency: [0.955, 0.956, 0.950],
            power_factor: [0.86, 0.83, 0.75],
            no_load_current_ratio: 0.30,
            locked_rotor_current_ratio: 7.0,
            locked_rotor_torque_ratio: 2.4,
            breakdown_torque_ratio: 2.8,
            friction_windage_w: 660.0,
            inertia_kgm2: 1.8,
        }
    }
}

impl MotorDatasheet {
    /// Check every field; the error names it (prefix `p`, e.g. `motor.datasheet`).
    pub fn validate(&self, p: &str) -> Result<()> {
        let f = |n: &str| format!("{p}.{n}");
        check_range(&f("rated_power_w"), self.rated_power_w, 100.0, 1e8)?;
        check_range(&f("line_voltage_v"), self.line_voltage_v, 10.0, 1e5)?;
        check_range(&f("frequency_hz"), self.frequency_hz, 1.0, 1000.0)?;
        if self.poles < 2 || self.poles % 2 != 0 || self.poles > 48 {
            return Err(Error::InvalidParameter {
                field: f("poles"),
                value: self.poles as f64,
                reason: "must be an even number 2..=48".into(),
            });
        }
        let n_syn = self.synchronous_speed_rpm();
        check_range(
            &f("rated_speed_rpm"),
            self.rated_speed_rpm,
            0.5 * n_syn,
            n_syn * 0.99999,
        )?;
        check_range(&f("rated_current_a"), self.rated_current_a, 1e-3, 1e6)?;
        for (i, e) in self.efficiency.iter().enumerate() {
            check_range(&format!("{p}.efficiency[{i}]"), *e, 0.3, 0.999)?;
        }
        for (i, e) in self.power_factor.iter().enumerate() {
            check_range(&format!("{p}.power_factor[{i}]"), *e, 0.05, 0.999)?;
        }
        check_range(
            &f("no_load_current_ratio"),
            self.no_load_current_ratio,
            0.05,
            0.9,
        )?;
        check_range(
            &f("locked_rotor_current_ratio"),
            self.locked_rotor_current_ratio,
            2.0,
            15.0,
        )?;
        check_range(
            &f("locked_rotor_torque_ratio"),
            self.locked_rotor_torque_ratio,
            0.3,
            5.0,
        )?;
        check_range(
            &f("breakdown_torque_ratio"),
            self.breakdown_torque_ratio,
            1.2,
            6.0,
        )?;
        check_range(
            &f("friction_windage_w"),
            self.friction_windage_w,
            0.0,
            0.1 * self.rated_power_w,
        )?;
        check_range(&f("inertia_kgm2"), self.inertia_kgm2, 1e-4, 1e4)?;
        let p_in = self.rated_power_w / self.efficiency[0];
        let s_in = 3f64.sqrt() * self.line_voltage_v * self.rated_current_a;
        let pf_implied = p_in / s_in;
        if (pf_implied - self.power_factor[0]).abs() > 0.08 {
            return Err(Error::InvalidParameter {
                field: f("rated_current_a"),
                value: self.rated_current_a,
                reason: format!(
                    "inconsistent with P/(η·√3·V·pf): rated current implies pf {pf_implied:.3}, data sheet says {}",
                    self.power_factor[0]
                ),
            });
        }
        Ok(())
    }

    /// Synchronous speed \[rpm\] = 120 f / p.
    pub fn synchronous_speed_rpm(&self) -> f64 {
        120.0 * self.frequency_hz / self.poles as f64
    }

    /// Rated torque \[N·m\] = P_N / ω_N.
    pub fn rated_torque_nm(&self) -> f64 {
        self.rated_power_w / (self.rated_speed_rpm * std::f64::consts::PI / 30.0)
    }

    /// Rated slip \[-\].
    pub fn rated_slip(&self) -> f64 {
        1.0 - self.rated_speed_rpm / self.synchronous_speed_rpm()
    }
}

/// Double-cage equivalent-circuit parameters, per phase (star equivalent), at rated
/// frequency, referred to the stator. Reactances `X = 2π f_N L`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorCircuit {
    /// Stator resistance (effective, includes stray-load loss) \[Ω\].
    pub rs_ohm: f64,
    /// Stator leakage reactance \[Ω\].
    pub xls_ohm: f64,
    /// Magnetizing reactance \[Ω\].
    pub xm_ohm: f64,
    /// Iron-loss resistance across the terminals \[Ω\].
    pub rfe_ohm: f64,
    /// Outer (starting) cage resistance \[Ω\].
    pub r1_ohm: f64,
    /// Outer (starting) cage leakage reactance \[Ω\].
    pub x1_ohm: f64,
    /// Inner (running) cage resistance \[Ω\].
    pub r2_ohm: f64,
    /// Inner (running) cage leakage reactance \[Ω\].
    pub x2_ohm: f64,
}

impl MotorCircuit {
    /// Check every field is finite and positive; the error names it.
    pub fn validate(&self, p: &str) -> Result<()> {
        for (n, v) in self.as_array_named() {
            check_range(&format!("{p}.{n}"), v, 1e-9, 1e9)?;
        }
        Ok(())
    }

    fn as_array_named(&self) -> [(&'static str, f64); 8] {
        [
            ("rs_ohm", self.rs_ohm),
            ("xls_ohm", self.xls_ohm),
            ("xm_ohm", self.xm_ohm),
            ("rfe_ohm", self.rfe_ohm),
            ("r1_ohm", self.r1_ohm),
            ("x1_ohm", self.x1_ohm),
            ("r2_ohm", self.r2_ohm),
            ("x2_ohm", self.x2_ohm),
        ]
    }

    fn to_vec(self) -> [f64; 8] {
        self.as_array_named().map(|(_, v)| v)
    }

    fn from_slice(v: &[f64]) -> Self {
        Self {
            rs_ohm: v[0],
            xls_ohm: v[1],
            xm_ohm: v[2],
            rfe_ohm: v[3],
            r1_ohm: v[4],
            x1_ohm: v[5],
            r2_ohm: v[6],
            x2_ohm: v[7],
        }
    }
}

/// A motor ready to compute: circuit plus the constants it needs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Motor {
    /// Equivalent circuit.
    pub circuit: MotorCircuit,
    /// Number of poles.
    pub poles: u32,
    /// Supply frequency \[Hz\].
    pub frequency_hz: f64,
    /// Rated line-line voltage \[V\].
    pub line_voltage_v: f64,
    /// Friction and windage at synchronous speed \[W\] (viscous law, see module docs).
    pub friction_windage_w: f64,
    /// Rotor inertia \[kg·m²\].
    pub inertia_kgm2: f64,
}

/// Steady operating point of the motor at a slip.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OperatingPoint {
    /// Slip \[-\].
    pub slip: f64,
    /// Shaft speed \[rpm\].
    pub speed_rpm: f64,
    /// Line current RMS \[A\].
    pub current_a: f64,
    /// Terminal line-line voltage RMS \[V\].
    pub terminal_voltage_v: f64,
    /// Electromagnetic (air-gap) torque \[N·m\].
    pub torque_em_nm: f64,
    /// Shaft torque = electromagnetic − friction/windage \[N·m\].
    pub torque_shaft_nm: f64,
    /// Electrical input power at the terminals \[W\].
    pub p_in_w: f64,
    /// Reactive input power at the terminals \[var\].
    pub q_in_var: f64,
    /// Power factor P/S \[-\].
    pub power_factor: f64,
    /// Shaft output power \[W\].
    pub p_out_w: f64,
    /// Efficiency P_out/P_in \[-\] (0 when P_out < 0).
    pub efficiency: f64,
    /// Stator copper loss \[W\].
    pub loss_stator_cu_w: f64,
    /// Rotor copper loss (both cages) \[W\].
    pub loss_rotor_cu_w: f64,
    /// Iron loss \[W\].
    pub loss_iron_w: f64,
    /// Friction and windage \[W\].
    pub loss_fw_w: f64,
}

impl Motor {
    /// Build from a data sheet and a circuit.
    pub fn new(ds: &MotorDatasheet, circuit: MotorCircuit) -> Self {
        Self {
            circuit,
            poles: ds.poles,
            frequency_hz: ds.frequency_hz,
            line_voltage_v: ds.line_voltage_v,
            friction_windage_w: ds.friction_windage_w,
            inertia_kgm2: ds.inertia_kgm2,
        }
    }

    /// Pole pairs as f64.
    pub fn pole_pairs(&self) -> f64 {
        self.poles as f64 / 2.0
    }

    /// Synchronous mechanical speed \[rad/s\] = 2π f / p_p.
    pub fn omega_sync(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.frequency_hz / self.pole_pairs()
    }

    /// Friction + windage torque \[N·m\] at mechanical speed ω \[rad/s\]: `P_fw/ω_syn · ω/ω_syn`.
    pub fn friction_torque_nm(&self, omega: f64) -> f64 {
        let ws = self.omega_sync();
        self.friction_windage_w / ws * omega / ws
    }

    /// Steady operating point at slip `s` with supply voltage scale `v_scale` and a
    /// source impedance `z_src` \[Ω per phase\] in front of the terminals.
    pub fn operating_point(&self, s: f64, v_scale: f64, z_src: C64) -> OperatingPoint {
        let c = &self.circuit;
        let v_src = C64::new(self.line_voltage_v / 3f64.sqrt() * v_scale, 0.0);
        // rotor admittance, written so that s = 0 is fine: Y_k = s / (R_k + j s X_k)
        let y1 = C64::new(s, 0.0) / C64::new(c.r1_ohm, s * c.x1_ohm);
        let y2 = C64::new(s, 0.0) / C64::new(c.r2_ohm, s * c.x2_ohm);
        let y_air = y1 + y2 + C64::new(0.0, -1.0 / c.xm_ohm);
        let z_in = C64::new(c.rs_ohm, c.xls_ohm) + y_air.inv();
        let y_term = z_in.inv() + C64::new(1.0 / c.rfe_ohm, 0.0);
        let z_term = y_term.inv();
        let v_t = v_src * z_term / (z_src + z_term);
        let i_s = v_t / z_in;
        let i_line = v_t * y_term;
        let e = i_s * y_air.inv();
        let i1 = e * y1;
        let i2 = e * y2;
        let s_in = 3.0 * v_t * i_line.conj();
        let p_air = 3.0 * (e * (i1 + i2).conj()).re; // = 3 Σ |I_k|² R_k / s
        let ws = self.omega_sync();
        let omega = (1.0 - s) * ws;
        let t_em = p_air / ws;
        let t_fw = self.friction_torque_nm(omega);
        let p_out = (t_em - t_fw) * omega;
        let p_in = s_in.re;
        let s_abs = s_in.norm();
        OperatingPoint {
            slip: s,
            speed_rpm: omega * 30.0 / std::f64::consts::PI,
            current_a: i_line.norm(),
            terminal_voltage_v: v_t.norm() * 3f64.sqrt(),
            torque_em_nm: t_em,
            torque_shaft_nm: t_em - t_fw,
            p_in_w: p_in,
            q_in_var: s_in.im,
            power_factor: if s_abs > 0.0 { p_in / s_abs } else { 0.0 },
            p_out_w: p_out,
            efficiency: if p_out > 0.0 && p_in > 0.0 {
                p_out / p_in
            } else {
                0.0
            },
            loss_stator_cu_w: 3.0 * i_s.norm_sqr() * c.rs_ohm,
            loss_rotor_cu_w: 3.0 * (i1.norm_sqr() * c.r1_ohm + i2.norm_sqr() * c.r2_ohm),
            loss_iron_w: 3.0 * v_t.norm_sqr() / c.rfe_ohm,
            loss_fw_w: t_fw * omega,
        }
    }

    /// Operating point at rated voltage, stiff supply.
    pub fn at_slip(&self, s: f64) -> OperatingPoint {
        self.operating_point(s, 1.0, C64::new(0.0, 0.0))
    }

    /// Breakdown (pull-out) point: maximum electromagnetic torque over 0 < s ≤ 1.
    /// Coarse log-spaced scan, then golden-section refinement in ln s.
    pub fn breakdown(&self) -> OperatingPoint {
        let t = |ls: f64| self.at_slip(ls.exp()).torque_em_nm;
        let (lo, hi) = (1e-4f64.ln(), 0.0f64);
        let n = 60;
        let mut best = (lo, f64::NEG_INFINITY);
        for k in 0..=n {
            let ls = lo + (hi - lo) * k as f64 / n as f64;
            let v = t(ls);
            if v > best.1 {
                best = (ls, v);
            }
        }
        let step = (hi - lo) / n as f64;
        let (mut a, mut b) = ((best.0 - step).max(lo), (best.0 + step).min(hi));
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
        let (mut f1, mut f2) = (t(x1), t(x2));
        for _ in 0..60 {
            if f1 > f2 {
                b = x2;
                x2 = x1;
                f2 = f1;
                x1 = b - g * (b - a);
                f1 = t(x1);
            } else {
                a = x1;
                x1 = x2;
                f1 = f2;
                x2 = a + g * (b - a);
                f2 = t(x2);
            }
        }
        self.at_slip((0.5 * (a + b)).exp())
    }

    /// Slip at which the shaft output equals `p_out_w` on the stable branch (0 < s < s_bd).
    /// Bisection, 80 halvings: smooth in the parameters (needed by the fit's Jacobian).
    pub fn slip_for_output(&self, p_out_w: f64) -> Result<f64> {
        let bd = self.breakdown();
        if p_out_w > bd.p_out_w {
            return Err(Error::NoOperatingPoint(format!(
                "{p_out_w:.0} W is above the breakdown output {:.0} W",
                bd.p_out_w
            )));
        }
        let (mut a, mut b) = (0.0, bd.slip);
        for _ in 0..80 {
            let m = 0.5 * (a + b);
            if self.at_slip(m).p_out_w < p_out_w {
                a = m;
            } else {
                b = m;
            }
        }
        Ok(0.5 * (a + b))
    }

    /// Slip at which the shaft torque equals `t_shaft_nm` (stable branch), with voltage scale
    /// and source impedance.
    pub fn slip_for_torque(&self, t_shaft_nm: f64, v_scale: f64, z_src: C64) -> Result<f64> {
        let bd = self.breakdown();
        let bd_t = self
            .operating_point(bd.slip, v_scale, z_src)
            .torque_shaft_nm;
        if t_shaft_nm > bd_t {
            return Err(Error::NoOperatingPoint(format!(
                "load torque {t_shaft_nm:.1} N·m is above the breakdown torque {bd_t:.1} N·m"
            )));
        }
        let (mut a, mut b) = (-0.01, bd.slip);
        for _ in 0..80 {
            let m = 0.5 * (a + b);
            if self.operating_point(m, v_scale, z_src).torque_shaft_nm < t_shaft_nm {
                a = m;
            } else {
                b = m;
            }
        }
        Ok(0.5 * (a + b))
    }
}

/// One line of the fit report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitTarget {
    /// What is matched, e.g. `efficiency_75`.
    pub name: String,
    /// Data-sheet value.
    pub target: f64,
    /// Value of the fitted circuit.
    pub achieved: f64,
    /// (achieved − target)/target.
    pub relative_error: f64,
}

/// Result of fitting the circuit to the data sheet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// The fitted circuit.
    pub circuit: MotorCircuit,
    /// Each data-sheet target with its residual.
    pub targets: Vec<FitTarget>,
    /// Levenberg–Marquardt objective ½‖r‖² at the end.
    pub objective: f64,
    /// Number of residual evaluations.
    pub evaluations: usize,
}

impl FitReport {
    /// Largest |relative error| over all targets.
    pub fn max_relative_error(&self) -> f64 {
        self.targets
            .iter()
            .map(|t| t.relative_error.abs())
            .fold(0.0, f64::max)
    }
}

/// Values of the circuit at the data-sheet points, in the order of `TARGET_NAMES`.
fn achieved_values(ds: &MotorDatasheet, c: MotorCircuit) -> Result<Vec<f64>> {
    let m = Motor::new(ds, c);
    let mut out = Vec::with_capacity(TARGET_NAMES.len());
    let loads = [1.0, 0.75, 0.5];
    let mut pts = Vec::new();
    let bd = m.breakdown();
    for &x in &loads {
        // above breakdown the point saturates at pull-out (continuous, and the other
        // targets then pull the fit back)
        let s = m.slip_for_output(x * ds.rated_power_w).unwrap_or(bd.slip);
        pts.push(m.at_slip(s));
    }
    let s0 = m.slip_for_output(0.0)?;
    let nl = m.at_slip(s0);
    let lr = m.at_slip(1.0);
    out.push(pts[0].speed_rpm);
    out.push(pts[0].current_a);
    for p in &pts {
        out.push(p.efficiency);
    }
    for p in &pts {
        out.push(p.power_factor);
    }
    out.push(nl.current_a);
    out.push(lr.current_a);
    out.push(lr.torque_shaft_nm);
    out.push(bd.torque_shaft_nm);
    Ok(out)
}

const TARGET_NAMES: [&str; 12] = [
    "rated_speed_rpm",
    "rated_current_a",
    "efficiency_100",
    "efficiency_75",
    "efficiency_50",
    "power_factor_100",
    "power_factor_75",
    "power_factor_50",
    "no_load_current_a",
    "locked_rotor_current_a",
    "locked_rotor_torque_nm",
    "breakdown_torque_nm",
];

fn target_values(ds: &MotorDatasheet) -> Vec<f64> {
    let tn = ds.rated_torque_nm();
    let i = ds.rated_current_a;
    vec![
        ds.rated_speed_rpm,
        i,
        ds.efficiency[0],
        ds.efficiency[1],
        ds.efficiency[2],
        ds.power_factor[0],
        ds.power_factor[1],
        ds.power_factor[2],
        ds.no_load_current_ratio * i,
        ds.locked_rotor_current_ratio * i,
        ds.locked_rotor_torque_ratio * tn,
        ds.breakdown_torque_ratio * tn,
    ]
}

/// Scaled residual of target `k`: speed through slip, efficiency through losses, the rest
/// relative. Weights favour the rated point (the running current is what we predict).
fn scaled_residuals(ds: &MotorDatasheet, ach: &[f64], tgt: &[f64]) -> Vec<f64> {
    let n_syn = ds.synchronous_speed_rpm();
    let mut r = Vec::with_capacity(tgt.len());
    for k in 0..tgt.len() {
        let v = match k {
            0 => {
                // slip relative error, weight 3
                let s_a = 1.0 - ach[0] / n_syn;
                let s_t = 1.0 - tgt[0] / n_syn;
                3.0 * (s_a - s_t) / s_t
            }
            1 => 3.0 * (ach[1] - tgt[1]) / tgt[1],
            2..=4 => {
                // relative error of the losses (1 − η), weight 0.5
                0.5 * ((1.0 - ach[k]) - (1.0 - tgt[k])) / (1.0 - tgt[k])
            }
            5..=6 => 3.0 * (ach[k] - tgt[k]) / tgt[k],
            7 => 3.5 * (ach[k] - tgt[k]) / tgt[k],
            8 => 2.0 * (ach[k] - tgt[k]) / tgt[k],
            _ => 0.5 * (ach[k] - tgt[k]) / tgt[k],
        };
        r.push(v);
    }
    r
}

struct FitProblem<'a> {
    ds: &'a MotorDatasheet,
    targets: Vec<f64>,
    x: DVector<f64>, // ln of the 8 circuit values
    evals: std::cell::Cell<usize>,
}

impl FitProblem<'_> {
    fn residual_at(&self, x: &DVector<f64>) -> Option<DVector<f64>> {
        self.evals.set(self.evals.get() + 1);
        let v: Vec<f64> = x.iter().map(|l| l.exp()).collect();
        let c = MotorCircuit::from_slice(&v);
        let ach = achieved_values(self.ds, c).ok()?;
        let mut r = scaled_residuals(self.ds, &ach, &self.targets);
        // weak prior: the outer (starting) cage leakage is not determined by the terminal
        // data (the fit drives it to zero); tie it loosely to 10 % of the running cage's,
        // a typical double-cage design ratio, so the circuit stays physical.
        r.push(0.02 * (x[5] - x[7] - 0.1f64.ln()));
        if r.iter().all(|v| v.is_finite()) {
            Some(DVector::from_vec(r))
        } else {
            None
        }
    }
}

impl levenberg_marquardt::LeastSquaresProblem<f64, Dyn, Dyn> for FitProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.x.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.residual_at(&self.x)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        // central differences in ln(parameter)
        let n = self.x.len();
        let r0 = self.residual_at(&self.x)?;
        let mut j = DMatrix::zeros(r0.len(), n);
        let h = 1e-6;
        for c in 0..n {
            let mut xp = self.x.clone();
            xp[c] += h;
            let mut xm = self.x.clone();
            xm[c] -= h;
            let rp = self.residual_at(&xp)?;
            let rm = self.residual_at(&xm)?;
            j.set_column(c, &((rp - rm) / (2.0 * h)));
        }
        Some(j)
    }
}

/// Analytical first guess of the circuit from the data sheet (classical estimates: no-load
/// current gives Xm, breakdown torque gives the running leakage, locked rotor the starting
/// cage, rated slip the running-cage resistance, the loss split the resistances).
pub fn initial_guess(ds: &MotorDatasheet) -> MotorCircuit {
    let v = ds.line_voltage_v / 3f64.sqrt();
    let i_n = ds.rated_current_a;
    let p_in = ds.rated_power_w / ds.efficiency[0];
    let losses = p_in - ds.rated_power_w;
    let ws = 2.0 * std::f64::consts::PI * ds.frequency_hz / (ds.poles as f64 / 2.0);
    let s_n = ds.rated_slip();
    let p_air = (ds.rated_power_w + ds.friction_windage_w) / (1.0 - s_n);
    let p_rcu = s_n * p_air;
    let p_fe = (losses - p_rcu - ds.friction_windage_w) * 0.4;
    let p_scu = (losses - p_rcu - ds.friction_windage_w) * 0.6;
    let rs = p_scu / (3.0 * i_n * i_n);
    let t_bd = ds.breakdown_torque_ratio * ds.rated_torque_nm();
    let x_run = 3.0 * v * v / (2.0 * ws * t_bd);
    let i_r = i_n * ds.power_factor[0] * 1.05;
    let r2 = p_rcu / (3.0 * i_r * i_r);
    let xm = v / (ds.no_load_current_ratio * i_n) - 0.4 * x_run;
    MotorCircuit {
        rs_ohm: rs,
        xls_ohm: 0.4 * x_run,
        xm_ohm: xm,
        rfe_ohm: 3.0 * v * v / p_fe.max(1.0),
        r1_ohm: 8.0 * r2.max(1e-6),
        x1_ohm: 0.25 * x_run,
        r2_ohm: r2.max(1e-6),
        x2_ohm: 0.6 * x_run,
    }
}

/// Fit the double-cage circuit to the data sheet by Levenberg–Marquardt (levenberg-marquardt
/// 0.15) in ln(parameter) space with central-difference Jacobian. Reports every target.
pub fn fit_datasheet(ds: &MotorDatasheet) -> Result<FitReport> {
    ds.validate("datasheet")?;
    let g = initial_guess(ds);
    let x0 = DVector::from_iterator(8, g.to_vec().iter().map(|v| v.ln()));
    let problem = FitProblem {
        ds,
        targets: target_values(ds),
        x: x0,
        evals: std::cell::Cell::new(0),
    };
    if problem.residual_at(&problem.x).is_none() {
        return Err(Error::FitFailed(
            "initial guess has no operating points".into(),
        ));
    }
    let (problem, report) = levenberg_marquardt::LevenbergMarquardt::new()
        .with_patience(200)
        .minimize(problem);
    let v: Vec<f64> = problem.x.iter().map(|l| l.exp()).collect();
    let circuit = MotorCircuit::from_slice(&v);
    let mut rep = evaluate_circuit(ds, circuit).map_err(|e| {
        Error::FitFailed(format!(
            "fitted circuit unusable ({e}); {:?}",
            report.termination
        ))
    })?;
    rep.objective = report.objective_function;
    rep.evaluations = problem.evals.get();
    Ok(rep)
}

/// The data-sheet targets achieved by a given circuit, without fitting (the report of a
/// circuit given in a file, or of the fit's result).
pub fn evaluate_circuit(ds: &MotorDatasheet, circuit: MotorCircuit) -> Result<FitReport> {
    ds.validate("datasheet")?;
    circuit.validate("circuit")?;
    let ach = achieved_values(ds, circuit)?;
    let tgt = target_values(ds);
    let targets = TARGET_NAMES
        .iter()
        .zip(ach.iter().zip(tgt.iter()))
        .map(|(n, (a, t))| FitTarget {
            name: n.to_string(),
            target: *t,
            achieved: *a,
            relative_error: (a - t) / t,
        })
        .collect();
    Ok(FitReport {
        circuit,
        targets,
        objective: 0.0,
        evaluations: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fitted() -> (MotorDatasheet, FitReport) {
        let ds = MotorDatasheet::default();
        let r = fit_datasheet(&ds).expect("fit");
        (ds, r)
    }

    #[test]
    fn fit_reproduces_every_target_within_3_percent() {
        let (_, r) = fitted();
        for t in &r.targets {
            eprintln!(
                "{:<24} target {:>10.4} achieved {:>10.4} err {:+.3} %",
                t.name,
                t.target,
                t.achieved,
                100.0 * t.relative_error
            );
        }
        eprintln!("{:?}", r.circuit);
        for t in &r.targets {
            assert!(
                t.relative_error.abs() < 0.03,
                "{} off by {:.2} %",
                t.name,
                100.0 * t.relative_error
            );
        }
    }

    #[test]
    fn rated_torque_gives_rated_speed_and_current() {
        let (ds, r) = fitted();
        let m = Motor::new(&ds, r.circuit);
        // 705 N·m at 1490 rpm computed independently from P/ω
        let t_n = 110e3 / (1490.0 * std::f64::consts::PI / 30.0);
        let s = m.slip_for_torque(t_n, 1.0, C64::new(0.0, 0.0)).unwrap();
        let op = m.at_slip(s);
        assert!(
            (op.speed_rpm - 1490.0).abs() <= 3.0,
            "speed {}",
            op.speed_rpm
        );
        let i_fit = r.targets[1].achieved;
        assert!((op.current_a / i_fit - 1.0).abs() < 0.03);
        // power balance of the circuit: P_in = P_out + losses
        let sum =
            op.p_out_w + op.loss_stator_cu_w + op.loss_rotor_cu_w + op.loss_iron_w + op.loss_fw_w;
        assert!((sum / op.p_in_w - 1.0).abs() < 1e-9);
    }

    #[test]
    fn light_load_power_factor_is_low() {
        let (ds, r) = fitted();
        let m = Motor::new(&ds, r.circuit);
        let s = m.slip_for_output(0.25 * 110e3).unwrap();
        let op = m.at_slip(s);
        assert!(op.power_factor < 0.75, "pf at 25 % = {}", op.power_factor);
    }

    #[test]
    fn bad_datasheet_names_field() {
        let ds = MotorDatasheet {
            rated_speed_rpm: f64::NAN,
            ..Default::default()
        };
        let e = fit_datasheet(&ds).unwrap_err().to_string();
        assert!(e.contains("rated_speed_rpm"), "{e}");
    }
}
