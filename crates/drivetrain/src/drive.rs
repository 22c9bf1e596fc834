//! The whole drive as one stepping model: supply → dq motor → fluid coupling → gearbox →
//! pulley → belt + load. `set_inputs → step(h) → outputs`, state save/restore, deterministic.
//!
//! # Mechanics
//! ```text
//! J₁ ω̇_m = T_em − T_fw(ω_m) − T_c − T_drag                 J₁ = J_motor + J_primary
//! J₂ ω̇_t = T_c − T_in                                       J₂ = J_secondary + J_gear,in
//! F_d     = η_eff · i · T_in / r,   η_eff = η^tanh(T_in/T_ε)   (power-flow direction, smooth)
//! rigid:   (M_p + M_b) v̇ = F_d − F_fric                     ω_t = i v / r,  M_p = J_pulley/r²
//! elastic: M_p v̇_p = F_d − F_s,  M_b v̇_b = F_s − F_fric,    F_s = k (x_p − x_b) + c (v_p − v_b)
//! ```
//! `F_fric = F_res + F_shear` is Coulomb friction on the friction mass (the belt + load;
//! with a rigid belt the pulley moves with it), in one of two modes ([`Contact`]): *held* —
//! at rest, friction balances the applied force up to its full value (no creep) — or
//! *sliding* — `F_fric·sign(v)` against the motion. The switches are events located
//! inside the RK4 sub-step: the breakaway where the applied force reaches the full
//! friction, the stop where the velocity crosses zero (then held if friction can hold it).
//! So the trajectory is continuous in every parameter, which fitting the model needs.
//!
//! # Integration
//! Classical RK4 on all states together, fixed sub-steps (1 ms, 50 µs during the first
//! 0.1 s after switch-on; see [`crate::dq`] for the eigenvalue argument). The mechanical
//! modes are slower: the motor's torque–speed slope near rated speed, ≈ T_N/(s_N·ω_syn) ≈
//! 670 N·m·s over J₁ = 3 kg·m², gives 220 s⁻¹; the coupling's ∂T/∂ω_t ≈ 130 N·m·s over the
//! turbine-side inertia ≈ 1.5 kg·m² gives ≈ 85 s⁻¹; the elastic belt mode is ≈ 10 rad/s.
//! Energies are integrated as states, so the balance closes to the integration error.
//!
//! This file holds the state layout, the inputs, the [`Drive`] itself (construction,
//! inputs, state save/restore, stepping with the contact events) and [`simulate_start`];
//! the right-hand side and RK4 stage are in `drive/rhs.rs`, the outputs and energy accounts
//! in `drive/outputs.rs`, and [`steady_running`] in `drive/steady.rs`.

mod outputs;
mod rhs;
mod steady;
#[cfg(test)]
mod tests;

pub use outputs::{EnergyAccount, Outputs};
pub use steady::{SteadyPoint, steady_running};

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::coupling::CouplingParams;
use crate::dq::DqModel;
use crate::effect::ActiveEffects;
use crate::error::{Error, Result, check_input};
use crate::motor::{C64, Motor};
use crate::params::{DriveParams, LoadSpec};

const NS: usize = 30;
// state indices
const W_M: usize = 6;
const V_P: usize = 7;
const X_P: usize = 8;
const V_B: usize = 9;
const X_B: usize = 10;
const FILL: usize = 11;
const OIL: usize = 12;
const Q_I2: usize = 13;
const E_TERM: usize = 14;
const E_SRC_LOSS: usize = 15;
const E_CU_S: usize = 16;
const E_CU_R: usize = 17;
const E_FE: usize = 18;
const E_FW: usize = 19;
const E_SLIP: usize = 20;
const E_DRAG: usize = 21;
const E_GEAR: usize = 22;
const E_LOAD: usize = 23;
const E_DAMP: usize = 24;
const E_COOL: usize = 25;
const E_SHEAR: usize = 26;
const E_SRC: usize = 27;
const E_SWITCH: usize = 28;
/// First-order (RC) mean-square detector of a lagging meter \[A²\].
const MS_RC: usize = 29;

/// How the load friction acts on the friction mass (the belt + load, with the pulley when
/// the belt is rigid): a discrete mode between located events, so that the trajectory is
/// continuous in every parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Contact {
    /// At rest, friction balances the applied force (up to the resistance + shear).
    Held,
    /// Sliding in the direction `±1`, friction = full resistance + shear against it.
    Sliding(f64),
}

/// Inputs set by the user / co-simulation master before a step (held constant over it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// Hopper shear force \[N\]; `Some` overrides the load's shear spec, required for
    /// `ShearSpec::External` (else 0).
    pub shear_force_n: Option<f64>,
    /// Conveyor resistance override \[N\].
    pub resistance_n: Option<f64>,
    /// Supply voltage scale \[-\] (1 = rated; 0..=1.5).
    pub voltage_scale: f64,
    /// Main contactor closed (motor connected to the supply). Opening it cuts the stator
    /// current (i_s = 0, the rotor flux decays, the terminals show the back-EMF); closing it
    /// again is a new DOL start (the 50 µs inrush sub-step is used again).
    pub contactor_closed: bool,
}

impl Default for Inputs {
    fn default() -> Self {
        Self {
            shear_force_n: None,
            resistance_n: None,
            voltage_scale: 1.0,
            contactor_closed: true,
        }
    }
}

/// Saved state (Clone + serde) for `restore`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    t_s: f64,
    y: Vec<f64>,
    inputs: Inputs,
    t_switch_s: Option<f64>,
    i_peak_a: f64,
    rms_hist: VecDeque<(f64, f64)>,
    effects_tag: String,
    #[serde(default = "held")]
    contact: Contact,
}

fn held() -> Contact {
    Contact::Held
}

/// Per-evaluation quantities (one RHS call).
#[derive(Debug, Clone, Copy, Default)]
struct Aux {
    i_line: C64,
    v_t: C64,
    t_em: f64,
    t_c: f64,
    slip_c: f64,
    w_t: f64,
    f_shear: f64,
    f_res: f64,
    f_drive: f64,
    f_belt: f64,
    stuck: bool,
    /// Applied force on the stuck mass minus the friction that can hold it \[N\]
    /// (negative while it holds; the stick→slip event is its zero crossing).
    excess_n: f64,
    /// Signed force applied to the friction mass by the drive (rigid) or the belt spring \[N\].
    applied_n: f64,
}

/// The drive model.
#[derive(Debug, Clone)]
pub struct Drive {
    params: DriveParams,
    motor: Motor,
    dq: DqModel,
    fx: ActiveEffects,
    coupling: CouplingParams,
    j1: f64,
    j2: f64,
    ratio: f64,
    eta: f64,
    t_eps: f64,
    r_pulley: f64,
    m_p: f64,
    m_b: f64,
    k_belt: f64,
    c_belt: f64,
    v_hat: f64,
    v_phase: C64,
    t_rated_nm: f64,
    fill0: f64,
    tau_fill: f64,
    h_max: f64,
    /// Largest eigenvalue magnitude of the dq model \[1/s\].
    lam_max: f64,
    meter_w: f64,
    /// Share and time constant of the meter's RC detector (`Effect::MeterLag`).
    meter_rc: (f64, f64),
    // dynamic
    t: f64,
    y: [f64; NS],
    inputs: Inputs,
    t_switch: Option<f64>,
    i_peak: f64,
    rms_hist: VecDeque<(f64, f64)>,
    contact: Contact,
    /// The right-hand side's quantities at the end of the last step (time, values), so that
    /// [`Drive::outputs`] after a step costs no extra evaluation.
    aux_cache: Option<(f64, Aux)>,
    initial: Box<(f64, [f64; NS])>,
}

impl Drive {
    /// Build a drive at standstill, contactor closed at t = 0 (DOL start). Fits the motor
    /// circuit if `params.motor.circuit` is `None` (≈ 30 ms).
    pub fn new(params: &DriveParams) -> Result<Self> {
        let mut params = params.clone();
        params.resolve()?;
        let fx = ActiveEffects::from_list(&params.effects)?;
        let ds = &params.motor.datasheet;
        let circuit = params
            .motor
            .circuit
            .ok_or_else(|| Error::FitFailed("no circuit".into()))?;
        let mut motor = Motor::new(ds, circuit);
        motor.line_voltage_v = params.supply.line_voltage_v;
        let (r_src, x_src) = fx.sag.unwrap_or((0.0, 0.0));
        let dq = DqModel::new(&motor, r_src, x_src, fx.magnetizing.unwrap_or(1.0));
        let cp = params.coupling.clone();
        let g = &params.gearbox;
        let cv = &params.conveyor;
        let r = cv.pulley_diameter_m / 2.0;
        let m_p = cv.pulley_inertia_kgm2 / (r * r);
        let m_b = cv.belt_and_load_kg();
        let j2 = cp.secondary_inertia_kgm2 + g.input_inertia_kgm2;
        let (k_belt, c_belt) = match fx.elastic {
            Some((k, zeta)) => (k, 2.0 * zeta * (k * params.belt_mode_mass_kg()).sqrt()),
            None => (0.0, 0.0),
        };
        if fx.elastic.is_some() && m_b <= 0.0 {
            return Err(Error::InvalidParameter {
                field: "conveyor.belt_mass_kg_m".into(),
                value: cv.belt_mass_kg_m,
                reason: "belt elasticity needs a belt + load mass".into(),
            });
        }
        let lam = dq.max_eigen_magnitude();
        let h_max = params
            .solver
            .max_substep_s
            .min(params.solver.max_lambda_h / lam.max(1e-9));
        let v_hat = params.supply.line_voltage_v * (2.0f64 / 3.0).sqrt();
        let phi = params.supply.switch_angle_deg.to_radians();
        let (fill0, tau_fill) = match fx.fill {
            Some((tau, f0)) => (f0, tau),
            None => (cp.initial_fill, cp.delay_tau_s),
        };
        let (meter_w, meter_rc) = match fx.meter {
            Some((w, beta)) => (w, (beta, 0.5 * w)),
            None => (params.solver.rms_window_s, (0.0, 1.0)),
        };
        let mut y = [0.0; NS];
        y[FILL] = fill0;
        y[OIL] = cp.ambient_c;
        let d = Drive {
            j1: ds.inertia_kgm2 + cp.primary_inertia_kgm2,
            j2,
            ratio: g.ratio,
            eta: g.efficiency,
            t_eps: g.smoothing_torque_nm,
            r_pulley: r,
            m_p,
            m_b,
            k_belt,
            c_belt,
            v_hat,
            v_phase: C64::from_polar(1.0, phi),
            t_rated_nm: ds.rated_torque_nm(),
            fill0,
            tau_fill,
            h_max,
            lam_max: lam,
            meter_w,
            meter_rc,
            motor,
            dq,
            fx,
            coupling: cp,
            t: 0.0,
            y,
            inputs: Inputs::default(),
            t_switch: Some(0.0),
            i_peak: 0.0,
            rms_hist: VecDeque::from([(0.0, 0.0)]),
            contact: Contact::Held,
            aux_cache: None,
            initial: Box::new((0.0, y)),
            params,
        };
        Ok(d)
    }

    /// The (resolved) parameters in use.
    pub fn params(&self) -> &DriveParams {
        &self.params
    }

    /// The motor (fitted circuit) in use.
    pub fn motor(&self) -> &Motor {
        &self.motor
    }

    /// Current simulated time \[s\].
    pub fn time_s(&self) -> f64 {
        self.t
    }

    /// Set the inputs held over the next steps. NaN/inf → error naming the input.
    pub fn set_inputs(&mut self, inp: &Inputs) -> Result<()> {
        if let Some(f) = inp.shear_force_n {
            check_input("shear_force_n", f)?;
            if f < 0.0 {
                return Err(Error::InvalidInput {
                    input: "shear_force_n".into(),
                    value: f,
                    reason: "must be ≥ 0 (it resists motion)".into(),
                });
            }
        }
        if let Some(f) = inp.resistance_n {
            check_input("resistance_n", f)?;
            if f < 0.0 {
                return Err(Error::InvalidInput {
                    input: "resistance_n".into(),
                    value: f,
                    reason: "must be ≥ 0".into(),
                });
            }
        }
        check_input("voltage_scale", inp.voltage_scale)?;
        if !(0.0..=1.5).contains(&inp.voltage_scale) {
            return Err(Error::InvalidInput {
                input: "voltage_scale".into(),
                value: inp.voltage_scale,
                reason: "must be within [0, 1.5]".into(),
            });
        }
        if inp.contactor_closed && !self.inputs.contactor_closed {
            self.t_switch = Some(self.t);
        }
        if !inp.contactor_closed && self.inputs.contactor_closed {
            // the stator current is cut: ψ_s jumps to L_m(i_1 + i_2), the rotor fluxes are
            // continuous; the magnetic energy released goes into the arc
            let psi = [
                C64::new(self.y[0], self.y[1]),
                C64::new(self.y[2], self.y[3]),
                C64::new(self.y[4], self.y[5]),
            ];
            let w0 = self.dq.magnetic_energy_j(&psi);
            let ps = self.dq.open_stator_flux(&psi);
            let psi2 = [ps, psi[1], psi[2]];
            self.y[0] = ps.re;
            self.y[1] = ps.im;
            self.y[E_SWITCH] += w0 - self.dq.magnetic_energy_j(&psi2);
        }
        if !inp.contactor_closed {
            self.t_switch = None;
        }
        self.inputs = *inp;
        self.aux_cache = None;
        Ok(())
    }

    /// The inputs in use.
    pub fn inputs(&self) -> &Inputs {
        &self.inputs
    }

    /// Back to t = 0, standstill, contactor closed, default inputs.
    pub fn reset(&mut self) {
        self.t = self.initial.0;
        self.y = self.initial.1;
        self.inputs = Inputs::default();
        self.t_switch = Some(0.0);
        self.i_peak = 0.0;
        self.rms_hist = VecDeque::from([(0.0, 0.0)]);
        self.contact = Contact::Held;
        self.aux_cache = None;
    }

    fn effects_tag(&self) -> String {
        format!("{:?}", self.params.effects)
    }

    /// Snapshot of the dynamic state.
    pub fn state(&self) -> State {
        State {
            t_s: self.t,
            y: self.y.to_vec(),
            inputs: self.inputs,
            t_switch_s: self.t_switch,
            i_peak_a: self.i_peak,
            rms_hist: self.rms_hist.clone(),
            effects_tag: self.effects_tag(),
            contact: self.contact,
        }
    }

    /// Restore a snapshot taken from a drive with the same parameters.
    pub fn restore(&mut self, s: &State) -> Result<()> {
        if s.y.len() != NS {
            return Err(Error::StateMismatch(format!(
                "state has {} values, expected {NS}",
                s.y.len()
            )));
        }
        if s.effects_tag != self.effects_tag() {
            return Err(Error::StateMismatch(
                "state was saved with a different effect list".into(),
            ));
        }
        if s.y.iter().any(|v| !v.is_finite()) || !s.t_s.is_finite() {
            return Err(Error::StateMismatch(
                "state contains non-finite values".into(),
            ));
        }
        self.t = s.t_s;
        self.y.copy_from_slice(&s.y);
        self.inputs = s.inputs;
        self.t_switch = s.t_switch_s;
        self.i_peak = s.i_peak_a;
        self.rms_hist = s.rms_hist.clone();
        self.contact = s.contact;
        self.aux_cache = None;
        Ok(())
    }

    fn load_spec(&self) -> &LoadSpec {
        &self.params.load
    }

    /// Advance by `h_s` \[s\] with internal RK4 sub-steps (≤ 1 ms, 50 µs in the inrush window).
    pub fn step(&mut self, h_s: f64) -> Result<()> {
        check_input("h_s", h_s)?;
        if h_s < 0.0 {
            return Err(Error::InvalidInput {
                input: "h_s".into(),
                value: h_s,
                reason: "must be ≥ 0".into(),
            });
        }
        if h_s == 0.0 {
            return Ok(());
        }
        let in_inrush = self
            .t_switch
            .is_some_and(|ts| self.t - ts < self.params.solver.inrush_window_s);
        let h_target = if in_inrush {
            self.params.solver.inrush_substep_s.min(self.h_max)
        } else {
            self.h_max
        };
        let n = (h_s / h_target).ceil().max(1.0);
        if n > 1e9 {
            return Err(Error::InvalidInput {
                input: "h_s".into(),
                value: h_s,
                reason: "step too long".into(),
            });
        }
        let n = n as u64;
        let h = h_s / n as f64;
        let t0 = self.t;
        let w_keep = self.meter_w.max(self.params.solver.rms_window_s);
        let (mut k1, mut a_prev) = self.rhs(self.t, &self.y, self.contact);
        for k in 0..n {
            let t_new = t0 + (k + 1) as f64 * h;
            let (y, end) = self.substep(&mut k1, &a_prev, h);
            if y.iter().any(|v| !v.is_finite()) {
                return Err(Error::Diverged {
                    t_s: t_new,
                    what: "state".into(),
                });
            }
            self.y = y;
            self.t = t_new;
            let (kn, a) = match end {
                Some(ka) => ka,
                None => self.rhs(self.t, &self.y, self.contact),
            };
            k1 = kn;
            a_prev = a;
            self.aux_cache = Some((self.t, a));
            // a phase peak never exceeds the space-vector magnitude: skip the trig otherwise
            if a.i_line.norm() > self.i_peak {
                let ip = self.phase_peak(a.i_line);
                if ip > self.i_peak {
                    self.i_peak = ip;
                }
            }
            self.rms_hist.push_back((self.t, self.y[Q_I2]));
            while self.rms_hist.len() > 2 && self.rms_hist[1].0 <= self.t - w_keep {
                self.rms_hist.pop_front();
            }
        }
        Ok(())
    }

    /// Index of the friction mass's velocity (the belt; the pulley too when rigid).
    fn v_index(&self) -> usize {
        if self.fx.elastic.is_some() { V_B } else { V_P }
    }

    /// Put the friction mass at rest.
    fn stop_belt(&self, y: &mut [f64; NS]) {
        y[V_B] = 0.0;
        if self.fx.elastic.is_none() {
            y[V_P] = 0.0;
        }
    }

    /// One RK4 sub-step with the contact events located inside it.
    ///
    /// - Held → sliding: the breakaway is the zero crossing of the excess force (applied
    ///   minus what friction can hold), located by linear interpolation between the step's
    ///   ends; the step is integrated held up to it and sliding after it.
    /// - Sliding → at rest: the zero crossing of the velocity, located the same way; from
    ///   rest, friction holds the mass if it can (else it slides the other way).
    ///
    /// The trajectory then moves continuously with the parameters instead of jumping by a
    /// whole sub-step — least-squares fitting of the model needs that — and a held belt is
    /// exactly at rest (no creep).
    /// Returns the new state and, when no event happened, the right-hand side at it (the
    /// next sub-step's first stage).
    fn substep(
        &mut self,
        k1: &mut [f64; NS],
        a0: &Aux,
        h: f64,
    ) -> ([f64; NS], Option<([f64; NS], Aux)>) {
        let iv = self.v_index();
        if self.contact == Contact::Held && a0.excess_n > 0.0 {
            // the force already exceeds the hold at the start (new inputs, or t = 0)
            self.contact = Contact::Sliding(a0.applied_n.signum());
            *k1 = self.rhs(self.t, &self.y, self.contact).0;
        }
        let c = self.contact;
        let y_full = self.rk4(self.t, &self.y, k1, h, c);
        let (k_end, a_end) = self.rhs(self.t + h, &y_full, c);
        let theta = match c {
            Contact::Held if a_end.excess_n > 0.0 => {
                Some(a0.excess_n / (a0.excess_n - a_end.excess_n))
            }
            Contact::Sliding(dir) if y_full[iv] * dir <= 0.0 => {
                let (v0, v1) = (self.y[iv], y_full[iv]);
                Some(if v0 != v1 { v0 / (v0 - v1) } else { 0.0 })
            }
            // slower than the stick speed at the end and the load can hold it: at rest there
            Contact::Sliding(_)
                if y_full[iv].abs() < self.params.solver.stick_velocity_mps
                    && self.rhs(self.t + h, &y_full, Contact::Held).1.excess_n <= 0.0 =>
            {
                Some(1.0)
            }
            _ => None,
        };
        let Some(theta) = theta else {
            return (y_full, Some((k_end, a_end)));
        };
        let theta = theta.clamp(0.0, 1.0);
        let ta = self.t + theta * h;
        let mut ya = if theta > 0.0 {
            self.rk4(self.t, &self.y, k1, theta * h, c)
        } else {
            self.y
        };
        match c {
            Contact::Held => {
                let (_, a) = self.rhs(ta, &ya, c);
                self.contact = Contact::Sliding(if a.applied_n != 0.0 {
                    a.applied_n.signum()
                } else {
                    1.0
                });
            }
            Contact::Sliding(_) => {
                self.stop_belt(&mut ya);
                let (_, a) = self.rhs(ta, &ya, Contact::Held);
                self.contact = if a.excess_n <= 0.0 {
                    Contact::Held
                } else {
                    Contact::Sliding(a.applied_n.signum())
                };
            }
        }
        if theta >= 1.0 {
            return (ya, None);
        }
        let (ka, _) = self.rhs(ta, &ya, self.contact);
        (
            self.rk4(ta, &ya, &ka, (1.0 - theta) * h, self.contact),
            None,
        )
    }

    /// Change the sub-step limits from now on: the largest sub-step \[s\] and the largest
    /// `|λ|·h` of the fastest electrical mode (see [`crate::SolverParams::max_lambda_h`]).
    /// Once the electrical transients of a start have decayed, steady running can be
    /// stepped coarser than the inrush needs. Errors name the argument.
    pub fn set_substep_limits(&mut self, max_substep_s: f64, max_lambda_h: f64) -> Result<()> {
        check_input("max_substep_s", max_substep_s)?;
        check_input("max_lambda_h", max_lambda_h)?;
        if !(1e-7..=0.02).contains(&max_substep_s) || !(0.05..=2.5).contains(&max_lambda_h) {
            return Err(Error::InvalidInput {
                input: "max_substep_s/max_lambda_h".into(),
                value: max_substep_s,
                reason: "need 1e-7 ≤ max_substep_s ≤ 0.02 s and 0.05 ≤ max_lambda_h ≤ 2.5".into(),
            });
        }
        self.h_max = max_substep_s.min(max_lambda_h / self.lam_max.max(1e-9));
        Ok(())
    }

    /// Initial working fill used (after effects).
    pub fn initial_fill(&self) -> f64 {
        self.fill0
    }
}

/// DOL start from standstill with `load` (replacing `params.load`): samples every `dt_out`
/// from 0 to `t_end` (inclusive of t = 0).
pub fn simulate_start(
    params: &DriveParams,
    load: &LoadSpec,
    t_end_s: f64,
    dt_out_s: f64,
) -> Result<Vec<Outputs>> {
    check_input("t_end_s", t_end_s)?;
    check_input("dt_out_s", dt_out_s)?;
    if t_end_s <= 0.0 || dt_out_s <= 0.0 || t_end_s / dt_out_s > 1e8 {
        return Err(Error::InvalidInput {
            input: "t_end_s/dt_out_s".into(),
            value: t_end_s,
            reason: "need t_end > 0, dt_out > 0 and ≤ 1e8 samples".into(),
        });
    }
    load.validate("load")?;
    let mut p = params.clone();
    p.load = load.clone();
    let mut d = Drive::new(&p)?;
    let n = (t_end_s / dt_out_s).round() as usize;
    let mut out = Vec::with_capacity(n + 1);
    out.push(d.outputs());
    for k in 1..=n {
        let t_target = k as f64 * dt_out_s;
        d.step(t_target - d.time_s())?;
        out.push(d.outputs());
    }
    Ok(out)
}
