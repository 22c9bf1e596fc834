//! Voith constant-fill fluid coupling, size 487, delay chamber (TSS).
//!
//! Similarity law: `T = λ(s, f) · ρ_oil · ω_p² · D⁵`, slip `s = (ω_p − ω_t)/ω_p`,
//! `λ(s, f) = λ_full(s) · f^n` where `f` is the oil fraction in the working circuit
//! (1 = full) and `λ_full(s)` a table (estimated, `models/coupling_voith_487tss.toml`).
//! The delay chamber drains into the working circuit through nozzles while the coupling
//! rotates: `df/dt = (1 − f)^m/τ · min(1, (ω_p/ω_ref)²)` (centrifugal head ∝ ω²). With
//! `m = 1` the fill approaches full exponentially (a laminar drain); `m = 1/2` is the
//! orifice (Torricelli) law — flow ∝ √(level) — which fills in the finite time
//! `2τ·√(1 − f₀)`.
//! Oil and housing heat up with the slip power: `C dθ/dt = T·(ω_p − ω_t) + P_drag − hA (θ − θ_amb)`.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_range};

/// Coupling parameters (all estimates, see the TOML for sources and ranges).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplingParams {
    /// Profile diameter D \[m\] (size 487 → 0.487 m).
    pub diameter_m: f64,
    /// Oil density \[kg/m³\] (mineral oil ISO VG 32, ≈ 870 kg/m³ at 40 °C).
    pub oil_density_kg_m3: f64,
    /// Slip points of the λ table \[-\] (ascending, from 0 to 1).
    pub lambda_slip: Vec<f64>,
    /// λ_full at those slips \[-\] (λ ≈ 1.2e-3 at the nominal slip 3 %).
    pub lambda_value: Vec<f64>,
    /// Exponent n of the fill law λ ∝ f^n \[-\] (2, range 1.5–2.5).
    pub fill_exponent: f64,
    /// Working-circuit fill fraction at standstill, the rest is in the delay chamber \[-\]
    /// (0.5, range 0.3–0.8).
    pub initial_fill: f64,
    /// Delay-chamber drain time constant at full speed \[s\] (3 s, range 1–10 s).
    pub delay_tau_s: f64,
    /// Exponent m of the drain law in the oil left to drain, `(1 − f)^m` \[-\] (1: an
    /// exponential fill; 0.5: the orifice law; range 0.5–1).
    #[serde(default = "one")]
    pub fill_rate_exponent: f64,
    /// Primary (pump, motor side) inertia \[kg·m²\] (1.2, range 1.0–1.5).
    pub primary_inertia_kgm2: f64,
    /// Secondary (turbine, gearbox side) inertia \[kg·m²\] (0.8, range 0.5–1.0).
    pub secondary_inertia_kgm2: f64,
    /// Heat capacity of oil + housing \[J/K\] (≈ 65 kJ/K: 13 L oil ≈ 22 kJ/K + ≈ 48 kg of
    /// aluminium housing ≈ 43 kJ/K).
    pub heat_capacity_j_k: f64,
    /// Heat transfer to ambient \[W/K\] (110 W/K, range 60–200, finned rotating housing).
    pub cooling_w_k: f64,
    /// Ambient (and initial oil) temperature \[°C\].
    pub ambient_c: f64,
    /// Fusible plug melting temperature \[°C\] (140 °C; Voith offers 110/125/140/160 °C).
    pub fusible_plug_c: f64,
}

impl Default for CouplingParams {
    fn default() -> Self {
        Self {
            diameter_m: 0.487,
            oil_density_kg_m3: 870.0,
            lambda_slip: vec![
                0.0, 0.005, 0.01, 0.02, 0.03, 0.05, 0.08, 0.12, 0.2, 0.4, 0.7, 1.0,
            ],
            lambda_value: vec![
                0.0, 0.25e-3, 0.48e-3, 0.86e-3, 1.2e-3, 1.55e-3, 1.75e-3, 1.85e-3, 1.9e-3, 1.93e-3,
                1.94e-3, 1.92e-3,
            ],
            fill_exponent: 2.0,
            initial_fill: 0.5,
            delay_tau_s: 3.0,
            fill_rate_exponent: 1.0,
            primary_inertia_kgm2: 1.2,
            secondary_inertia_kgm2: 0.8,
            heat_capacity_j_k: 65e3,
            cooling_w_k: 110.0,
            ambient_c: 25.0,
            fusible_plug_c: 140.0,
        }
    }
}

fn one() -> f64 {
    1.0
}

impl CouplingParams {
    /// Check every field; the error names it.
    pub fn validate(&self, p: &str) -> Result<()> {
        let f = |n: &str| format!("{p}.{n}");
        check_range(&f("diameter_m"), self.diameter_m, 0.05, 3.0)?;
        check_range(
            &f("oil_density_kg_m3"),
            self.oil_density_kg_m3,
            500.0,
            1500.0,
        )?;
        check_range(&f("fill_exponent"), self.fill_exponent, 0.5, 4.0)?;
        check_range(&f("initial_fill"), self.initial_fill, 0.05, 1.0)?;
        check_range(&f("delay_tau_s"), self.delay_tau_s, 1e-3, 600.0)?;
        check_range(&f("fill_rate_exponent"), self.fill_rate_exponent, 0.3, 2.0)?;
        check_range(
            &f("primary_inertia_kgm2"),
            self.primary_inertia_kgm2,
            0.0,
            1e3,
        )?;
        check_range(
            &f("secondary_inertia_kgm2"),
            self.secondary_inertia_kgm2,
            1e-4,
            1e3,
        )?;
        check_range(&f("heat_capacity_j_k"), self.heat_capacity_j_k, 100.0, 1e8)?;
        check_range(&f("cooling_w_k"), self.cooling_w_k, 0.0, 1e5)?;
        check_range(&f("ambient_c"), self.ambient_c, -60.0, 100.0)?;
        check_range(&f("fusible_plug_c"), self.fusible_plug_c, 50.0, 300.0)?;
        let t = f("lambda_slip/lambda_value");
        if self.lambda_slip.len() != self.lambda_value.len() || self.lambda_slip.len() < 2 {
            return Err(Error::InvalidTable {
                table: t,
                reason: "need ≥ 2 points and equal lengths".into(),
            });
        }
        if self.lambda_slip[0] != 0.0 || self.lambda_value[0] != 0.0 {
            return Err(Error::InvalidTable {
                table: t,
                reason: "must start at s = 0 with λ = 0".into(),
            });
        }
        if (self.lambda_slip[self.lambda_slip.len() - 1] - 1.0).abs() > 1e-12 {
            return Err(Error::InvalidTable {
                table: t,
                reason: "must end at s = 1".into(),
            });
        }
        for w in self.lambda_slip.windows(2) {
            if w[1] <= w[0] || w[1].is_nan() {
                return Err(Error::InvalidTable {
                    table: t,
                    reason: "slip must be strictly ascending".into(),
                });
            }
        }
        for (k, v) in self.lambda_value.iter().enumerate() {
            check_range(&format!("{p}.lambda_value[{k}]"), *v, 0.0, 0.1)?;
        }
        Ok(())
    }

    /// Fill rate of the working circuit \[1/s\] at fill `f` and pump speed `w_p`, with drain
    /// time constant `tau_s` and reference (synchronous) speed `w_ref`.
    pub fn fill_rate(&self, f: f64, w_p: f64, w_ref: f64, tau_s: f64) -> f64 {
        let left = (1.0 - f).max(0.0);
        let m = self.fill_rate_exponent;
        let drain = if m == 1.0 { left } else { left.powf(m) };
        drain / tau_s * (w_p / w_ref).powi(2).min(1.0)
    }

    /// `D⁵ · ρ` \[kg·m²\].
    pub fn rho_d5(&self) -> f64 {
        self.oil_density_kg_m3 * self.diameter_m.powi(5)
    }

    /// λ_full(s) by linear interpolation, s clamped to \[0, 1\].
    pub fn lambda_full(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, 1.0);
        let xs = &self.lambda_slip;
        // a linear scan: the table is short and the slip mostly small
        let n = xs.len();
        let mut k = 1;
        while k < n - 1 && xs[k] <= s {
            k += 1;
        }
        let (x0, x1) = (xs[k - 1], xs[k]);
        let (y0, y1) = (self.lambda_value[k - 1], self.lambda_value[k]);
        y0 + (y1 - y0) * (s - x0) / (x1 - x0)
    }

    /// Transmitted torque \[N·m\] (positive from pump to turbine) at pump speed `w_p`, turbine
    /// speed `w_t` \[rad/s\], working fill `fill` and torque multiplier `k` (cold oil).
    /// Overrun (ω_t > ω_p) gives negative torque by odd symmetry in the slip.
    pub fn torque_nm(&self, w_p: f64, w_t: f64, fill: f64) -> f64 {
        let wp = w_p.abs().max(1e-9);
        let s = (w_p - w_t) / wp;
        let f = fill.clamp(0.0, 1.0);
        let g = if self.fill_exponent == 2.0 {
            f * f
        } else {
            f.powf(self.fill_exponent)
        };
        let lam = s.signum() * self.lambda_full(s.abs()) * g;
        lam * self.rho_d5() * w_p * w_p
    }

    /// Start-up factor: the largest torque over slip at full fill divided by the torque at
    /// nominal slip 3 %, at the same pump speed.
    pub fn startup_factor(&self) -> f64 {
        let lmax = self.lambda_value.iter().cloned().fold(0.0, f64::max);
        lmax / self.lambda_full(0.03)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_at_nominal_slip_and_stall_follow_the_similarity_law() {
        let c = CouplingParams::default();
        let wp = 1490.0 * std::f64::consts::PI / 30.0;
        // nominal slip 3 %: T = 1.2e-3·870·ω²·0.487⁵, computed here by hand
        let t_hand = 1.2e-3 * 870.0 * wp * wp * 0.487f64.powi(5);
        let t = c.torque_nm(wp, 0.97 * wp, 1.0);
        assert!((t / t_hand - 1.0).abs() < 1e-9);
        // ≈ the motor's rated torque (705 N·m) — the coupling is sized for the motor
        assert!((t - 705.0).abs() / 705.0 < 0.05, "T_nom = {t}");
        // stall (turbine held) at full fill: table end λ(1) = 1.92e-3
        let t_stall = c.torque_nm(wp, 0.0, 1.0);
        assert!((t_stall / (1.92e-3 * 870.0 * wp * wp * 0.487f64.powi(5)) - 1.0).abs() < 1e-9);
        // start-up factor of the table within the TV range 1.4–1.8 (reference-data §8); with half the
        // oil in the delay chamber the stall torque is f² = 1/4 of that
        let sf = c.startup_factor();
        assert!((1.4..=1.8).contains(&sf), "{sf}");
        let t_half = c.torque_nm(wp, 0.0, 0.5);
        assert!((t_half / t_stall - 0.25).abs() < 1e-12);
        // overrun reverses the torque, zero slip transmits nothing
        assert!(c.torque_nm(wp, 1.01 * wp, 1.0) < 0.0);
        assert_eq!(c.torque_nm(wp, wp, 1.0), 0.0);
    }

    /// Integrate the fill at full pump speed (RK4, 1 ms) from `f0` for `t_end` seconds.
    fn fill_after(c: &CouplingParams, f0: f64, t_end: f64) -> f64 {
        let (w, h) = (157.0, 1e-3);
        let r = |f: f64| c.fill_rate(f, w, w, c.delay_tau_s);
        let mut f = f0;
        for _ in 0..(t_end / h).round() as usize {
            let k1 = r(f);
            let k2 = r(f + 0.5 * h * k1);
            let k3 = r(f + 0.5 * h * k2);
            let k4 = r(f + h * k3);
            f += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        f
    }

    #[test]
    fn fill_laws_match_their_closed_forms() {
        // m = 1: 1 − f = (1 − f0)·e^(−t/τ)
        let c = CouplingParams::default();
        let f = fill_after(&c, 0.5, 3.0);
        assert!((f - (1.0 - 0.5 * (-1.0f64).exp())).abs() < 1e-6, "{f}");
        // m = 1/2 (orifice law): √(1 − f) = √(1 − f0) − t/(2τ), full at 2τ√(1 − f0)
        let c = CouplingParams {
            fill_rate_exponent: 0.5,
            ..Default::default()
        };
        let t_full = 2.0 * c.delay_tau_s * 0.5f64.sqrt();
        let t_half = (0.5 * t_full * 1e3).round() / 1e3; // a whole number of steps
        let half = fill_after(&c, 0.5, t_half);
        let want = 1.0 - (0.5f64.sqrt() - 0.5 * t_half / c.delay_tau_s).powi(2);
        assert!((half - want).abs() < 1e-6, "{half} vs {want}");
        // full (to the step's resolution) just after the finite fill time, not before
        assert!(fill_after(&c, 0.5, 0.98 * t_full) < 1.0 - 1e-4);
        assert!(fill_after(&c, 0.5, 1.01 * t_full) > 1.0 - 1e-6);
        // no drain while the pump stands; a quarter of the rate at half speed (head ∝ ω²)
        assert_eq!(c.fill_rate(0.5, 0.0, 157.0, 3.0), 0.0);
        let r = c.fill_rate(0.5, 78.5, 157.0, 3.0) / c.fill_rate(0.5, 157.0, 157.0, 3.0);
        assert!((r - 0.25).abs() < 1e-12);
    }

    #[test]
    fn bad_table_is_named() {
        let c = CouplingParams {
            lambda_slip: vec![0.0, 0.5, 0.4, 1.0],
            lambda_value: vec![0.0, 1e-3, 1e-3, 1e-3],
            ..Default::default()
        };
        assert!(
            c.validate("coupling")
                .unwrap_err()
                .to_string()
                .contains("lambda_slip")
        );
    }
}
