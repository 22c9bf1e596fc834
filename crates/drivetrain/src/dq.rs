//! Dynamic space-vector (dq) model of the double-cage induction motor in the synchronous
//! frame (rotating at ω_e = 2π f), with an optional source impedance in series.
//!
//! States: stator flux ψ_s and the two rotor-cage fluxes ψ_1, ψ_2 (complex, amplitude-
//! invariant transform, so |i| is the phase peak and P = 3/2·Re(v·i*)):
//!
//! ```text
//! ψ_s = (L_ls + L_src + L_m) i_s + L_m i_1 + L_m i_2
//! ψ_k = L_m i_s + L_m (i_1 + i_2) + L_kσ i_k                     k = 1, 2
//! dψ_s/dt = v_src − (R_s + R_src) i_s − jω_e ψ_s
//! dψ_k/dt = −R_k i_k − j(ω_e − p ω_m) ψ_k
//! T_em    = 3/2 · p · Im(ψ_s* i_s)
//! v_t     = v_src − R_src i_s − L_src (di_s/dt + jω_e i_s)      (terminal voltage)
//! i_line  = i_s + v_t / R_fe                                      (iron loss at the terminals)
//! ```
//!
//! With constant slip the steady state of these equations is exactly the equivalent circuit
//! of [`crate::motor`] (tested).
//!
//! # Step size (why RK4 at 1 ms is safe)
//! The system is linear in the fluxes at a given speed: dψ/dt = A(ω_m) ψ + b. For the fitted
//! 110 kW circuit the eigenvalues of A (computed in the tests over 0 ≤ ω_m ≤ ω_syn) have
//! |λ| ≤ 377 s⁻¹: real parts −0.5 … −208 s⁻¹ (fastest: the stator/outer-cage leakage
//! mode at standstill, τ ≈ 4.8 ms), imaginary parts up to −314 s⁻¹ (the stator DC-offset
//! transient rotates at −jω_e in this frame). `cargo run --release -p drivetrain --example
//! eigen` prints them. Classical RK4 is stable for |λ h| ≲ 2.8 and its local error is
//! ≈ (λh)⁵/120; with h = 1 ms, |λh| ≤ 0.38, local error ≤ 7·10⁻⁵ of the fastest mode per
//! step — which itself decays within a few
//! ms. During the first 0.1 s after switch-on (the asymmetric inrush whose peak we report)
//! the drive uses h = 50 µs so the sampled instantaneous peak is within 0.02 % of the true
//! one (phase error ω_e·h/2 = 7.9 mrad). The test `dq_eigenvalues_bound_step` recomputes
//! the bound for the parameters in use, and [`crate::drive::Drive::new`] caps the sub-step
//! at 0.5/|λ|_max if a different motor is faster.

use nalgebra::{Matrix2, Matrix3, Vector3};
use serde::{Deserialize, Serialize};

use crate::motor::{C64, Motor};

/// Constant matrices of the dq model for one parameter set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DqModel {
    /// Inverse inductance matrix Γ = L⁻¹ \[1/H\] (i = Γ ψ).
    pub gamma: Matrix3<f64>,
    /// Inductance matrix L \[H\].
    pub l: Matrix3<f64>,
    /// Stator resistance + source resistance \[Ω\].
    pub r_s_total_ohm: f64,
    /// Source resistance \[Ω\].
    pub r_src_ohm: f64,
    /// Source inductance \[H\].
    pub l_src_h: f64,
    /// Cage resistances \[Ω\].
    pub r_cage_ohm: [f64; 2],
    /// Iron-loss resistance \[Ω\].
    pub rfe_ohm: f64,
    /// Electrical angular frequency of the supply \[rad/s\].
    pub omega_e: f64,
    /// Pole pairs.
    pub pole_pairs: f64,
    /// Inverse of the rotor-only inductance matrix (stator open, i_s = 0) \[1/H\].
    pub gamma_rotor: Matrix2<f64>,
    /// Magnetizing inductance \[H\].
    pub lm_h: f64,
}

/// Everything the dq model gives at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DqEval {
    /// d/dt of \[ψ_s, ψ_1, ψ_2\].
    pub dpsi: [C64; 3],
    /// Currents \[i_s, i_1, i_2\] (peak phase values) \[A\].
    pub i: [C64; 3],
    /// Line current including the iron-loss branch \[A\].
    pub i_line: C64,
    /// Terminal phase voltage space vector \[V\].
    pub v_t: C64,
    /// Electromagnetic torque \[N·m\].
    pub torque_nm: f64,
}

impl DqModel {
    /// Build from the motor, source impedance (R, X at f) and magnetizing scale
    /// (`L_m · scale`).
    pub fn new(m: &Motor, r_src_ohm: f64, x_src_ohm: f64, magnetizing_scale: f64) -> Self {
        let c = &m.circuit;
        let we = 2.0 * std::f64::consts::PI * m.frequency_hz;
        let lm = c.xm_ohm / we * magnetizing_scale;
        let lls = c.xls_ohm / we;
        let l1 = c.x1_ohm / we;
        let l2 = c.x2_ohm / we;
        let l_src = x_src_ohm / we;
        let l = Matrix3::new(lls + l_src + lm, lm, lm, lm, lm + l1, lm, lm, lm, lm + l2);
        // L is symmetric positive definite for positive leakages: always invertible.
        let gamma = l.try_inverse().unwrap_or_else(Matrix3::identity);
        let lr = Matrix2::new(lm + l1, lm, lm, lm + l2);
        let gamma_rotor = lr.try_inverse().unwrap_or_else(Matrix2::identity);
        Self {
            gamma_rotor,
            lm_h: lm,
            gamma,
            l,
            r_s_total_ohm: c.rs_ohm + r_src_ohm,
            r_src_ohm,
            l_src_h: l_src,
            r_cage_ohm: [c.r1_ohm, c.r2_ohm],
            rfe_ohm: c.rfe_ohm,
            omega_e: we,
            pole_pairs: m.pole_pairs(),
        }
    }

    /// Currents from fluxes, i = Γ ψ.
    pub fn currents(&self, psi: &[C64; 3]) -> [C64; 3] {
        let g = &self.gamma;
        std::array::from_fn(|r| psi[0] * g[(r, 0)] + psi[1] * g[(r, 1)] + psi[2] * g[(r, 2)])
    }

    /// Right-hand side at fluxes `psi`, source voltage `v_src` (synchronous frame phasor,
    /// peak phase volts) and mechanical speed `omega_m` \[rad/s\].
    pub fn eval(&self, psi: &[C64; 3], v_src: C64, omega_m: f64) -> DqEval {
        let i = self.currents(psi);
        let j = C64::new(0.0, 1.0);
        let w_slip = self.omega_e - self.pole_pairs * omega_m;
        let dpsi = [
            v_src - i[0] * self.r_s_total_ohm - j * self.omega_e * psi[0],
            -i[1] * self.r_cage_ohm[0] - j * w_slip * psi[1],
            -i[2] * self.r_cage_ohm[1] - j * w_slip * psi[2],
        ];
        let v_t = if self.l_src_h > 0.0 || self.r_src_ohm > 0.0 {
            let g0 = self.gamma.row(0);
            let di_s = dpsi[0] * g0[0] + dpsi[1] * g0[1] + dpsi[2] * g0[2];
            v_src - i[0] * self.r_src_ohm - (di_s + j * self.omega_e * i[0]) * self.l_src_h
        } else {
            v_src
        };
        let i_line = i[0] + v_t / self.rfe_ohm;
        let torque_nm = 1.5 * self.pole_pairs * (psi[0].conj() * i[0]).im;
        DqEval {
            dpsi,
            i,
            i_line,
            v_t,
            torque_nm,
        }
    }

    /// Stator flux that makes the stator current zero for the given rotor fluxes
    /// (ψ_s = L_m (i_1 + i_2) with i from the rotor-only inductances): the state right after
    /// the contactor opens.
    pub fn open_stator_flux(&self, psi: &[C64; 3]) -> C64 {
        let g = &self.gamma_rotor;
        let i1 = psi[1] * g[(0, 0)] + psi[2] * g[(0, 1)];
        let i2 = psi[1] * g[(1, 0)] + psi[2] * g[(1, 1)];
        (i1 + i2) * self.lm_h
    }

    /// Right-hand side with the contactor open (i_s = 0): the rotor fluxes decay through
    /// the cages, ψ_s follows L_m (i_1 + i_2), the terminals show the back-EMF
    /// v_t = dψ_s/dt + jω_e ψ_s, no torque.
    pub fn eval_open(&self, psi: &[C64; 3], omega_m: f64) -> DqEval {
        let g = &self.gamma_rotor;
        let i1 = psi[1] * g[(0, 0)] + psi[2] * g[(0, 1)];
        let i2 = psi[1] * g[(1, 0)] + psi[2] * g[(1, 1)];
        let j = C64::new(0.0, 1.0);
        let w_slip = self.omega_e - self.pole_pairs * omega_m;
        let d1 = -i1 * self.r_cage_ohm[0] - j * w_slip * psi[1];
        let d2 = -i2 * self.r_cage_ohm[1] - j * w_slip * psi[2];
        let di1 = d1 * g[(0, 0)] + d2 * g[(0, 1)];
        let di2 = d1 * g[(1, 0)] + d2 * g[(1, 1)];
        let ds = (di1 + di2) * self.lm_h;
        let zero = C64::new(0.0, 0.0);
        DqEval {
            dpsi: [ds, d1, d2],
            i: [zero, i1, i2],
            i_line: zero,
            v_t: ds + j * self.omega_e * psi[0],
            torque_nm: 0.0,
        }
    }

    /// Magnetic energy stored in the motor (source inductance excluded) \[J\]:
    /// W = 3/2 · ½ · Re(Σ ψ_k* i_k) − 3/4 · L_src |i_s|².
    pub fn magnetic_energy_j(&self, psi: &[C64; 3]) -> f64 {
        let i = self.currents(psi);
        let w: f64 = (0..3).map(|k| (psi[k].conj() * i[k]).re).sum();
        0.75 * w - 0.75 * self.l_src_h * i[0].norm_sqr()
    }

    /// Steady-state fluxes at constant mechanical speed and source voltage (solves A ψ + b = 0).
    pub fn steady_fluxes(&self, v_src: C64, omega_m: f64) -> [C64; 3] {
        let a = self.system_matrix(omega_m);
        let b = Vector3::new(v_src, C64::new(0.0, 0.0), C64::new(0.0, 0.0));
        let psi = a.lu().solve(&(-b)).unwrap_or_else(Vector3::zeros);
        [psi[0], psi[1], psi[2]]
    }

    /// System matrix A(ω_m) of dψ/dt = A ψ + b (complex 3×3).
    pub fn system_matrix(&self, omega_m: f64) -> Matrix3<C64> {
        let j = C64::new(0.0, 1.0);
        let w_slip = self.omega_e - self.pole_pairs * omega_m;
        let r = [self.r_s_total_ohm, self.r_cage_ohm[0], self.r_cage_ohm[1]];
        let w = [self.omega_e, w_slip, w_slip];
        let mut a = Matrix3::zeros();
        for row in 0..3 {
            for col in 0..3 {
                a[(row, col)] = C64::new(-r[row] * self.gamma[(row, col)], 0.0);
            }
            a[(row, row)] -= j * w[row];
        }
        a
    }

    /// Largest |eigenvalue| of A over the speed range 0..=ω_syn \[1/s\] (sets the sub-step).
    pub fn max_eigen_magnitude(&self) -> f64 {
        let ws = self.omega_e / self.pole_pairs;
        (0..=10)
            .map(|k| {
                let a = self.system_matrix(ws * k as f64 / 10.0);
                // real 6×6 form of the complex 3×3
                let mut r = nalgebra::DMatrix::<f64>::zeros(6, 6);
                for i in 0..3 {
                    for j in 0..3 {
                        let z = a[(i, j)];
                        r[(2 * i, 2 * j)] = z.re;
                        r[(2 * i, 2 * j + 1)] = -z.im;
                        r[(2 * i + 1, 2 * j)] = z.im;
                        r[(2 * i + 1, 2 * j + 1)] = z.re;
                    }
                }
                r.complex_eigenvalues()
                    .iter()
                    .map(|e| e.norm())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motor::{MotorDatasheet, fit_datasheet};

    fn motor() -> Motor {
        let ds = MotorDatasheet::default();
        Motor::new(&ds, fit_datasheet(&ds).unwrap().circuit)
    }

    #[test]
    fn dq_eigenvalues_bound_step() {
        let m = motor();
        let dq = DqModel::new(&m, 0.0, 0.0, 1.0);
        let lam = dq.max_eigen_magnitude();
        eprintln!("max |λ| = {lam:.1} 1/s");
        // RK4 at 1 ms must sit well inside its stability region (|λh| < 2.78)
        assert!(lam * 1e-3 < 1.0, "|λ|·1ms = {}", lam * 1e-3);
    }

    #[test]
    fn dq_steady_state_equals_equivalent_circuit() {
        let m = motor();
        let dq = DqModel::new(&m, 0.0, 0.0, 1.0);
        let v_hat = 525.0 * (2.0f64 / 3.0).sqrt();
        for s in [0.004, 0.0067, 0.02, 0.1, 0.5, 1.0] {
            let w = (1.0 - s) * m.omega_sync();
            let psi = dq.steady_fluxes(C64::new(v_hat, 0.0), w);
            let e = dq.eval(&psi, C64::new(v_hat, 0.0), w);
            let op = m.at_slip(s);
            let i_rms = e.i_line.norm() / 2f64.sqrt();
            assert!(
                (i_rms / op.current_a - 1.0).abs() < 1e-9,
                "s {s}: {i_rms} vs {}",
                op.current_a
            );
            assert!((e.torque_nm / op.torque_em_nm - 1.0).abs() < 1e-9);
            let p = 1.5 * (e.v_t * e.i_line.conj()).re;
            assert!((p / op.p_in_w - 1.0).abs() < 1e-9);
        }
    }
}
