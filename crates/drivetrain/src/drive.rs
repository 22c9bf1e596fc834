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

/// Iron-loss power drawn at the terminals while connected \[W\].
fn d_fe_src(on: bool, v_t: C64, rfe: f64) -> f64 {
    if on { 1.5 * v_t.norm_sqr() / rfe } else { 0.0 }
}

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
/// [`simulate_start`]).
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
            Some((k, zeta)) => {
                let m_drive = m_p + g.efficiency * g.ratio * g.ratio * j2 / (r * r);
                let m_red = if m_b > 0.0 {
                    m_drive * m_b / (m_drive + m_b)
                } else {
                    m_drive
                };
                (k, 2.0 * zeta * (k * m_red).sqrt())
            }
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

    /// Right-hand side.
    fn rhs(&self, t: f64, y: &[f64; NS], contact: Contact) -> ([f64; NS], Aux) {
        let mut d = [0.0; NS];
        let mut a = Aux::default();
        let psi = [
            C64::new(y[0], y[1]),
            C64::new(y[2], y[3]),
            C64::new(y[4], y[5]),
        ];
        let w_m = y[W_M];
        let on = self.inputs.contactor_closed;
        let v_src = if on {
            self.v_phase * (self.v_hat * self.inputs.voltage_scale)
        } else {
            C64::new(0.0, 0.0)
        };
        let e = if on {
            self.dq.eval(&psi, v_src, w_m)
        } else {
            self.dq.eval_open(&psi, w_m)
        };
        for k in 0..3 {
            d[2 * k] = e.dpsi[k].re;
            d[2 * k + 1] = e.dpsi[k].im;
        }
        a.i_line = e.i_line;
        a.v_t = e.v_t;
        a.t_em = e.torque_nm;
        // coupling
        let ir = self.ratio / self.r_pulley;
        let v_p = y[V_P];
        let w_t = v_p * ir;
        a.w_t = w_t;
        let fill = y[FILL];
        let t_c = self.coupling.torque_nm(w_m, w_t, fill);
        a.t_c = t_c;
        a.slip_c = if w_m.abs() > 1e-6 {
            (w_m - w_t) / w_m
        } else {
            1.0
        };
        let t_fw = self.motor.friction_torque_nm(w_m);
        let ws = self.motor.omega_sync();
        let t_drag = match self.fx.cold {
            Some((x, tau)) => {
                x * self.t_rated_nm * (w_m / ws).powi(2) * (-t / tau).exp() * w_m.signum()
            }
            None => 0.0,
        };
        d[W_M] = (e.torque_nm - t_fw - t_c - t_drag) / self.j1;
        // load forces
        let x_b = y[X_B];
        let v_b = y[V_B];
        let ls = self.load_spec();
        let f_res_all = self.inputs.resistance_n.unwrap_or(ls.resistance_n);
        // the speed-proportional part of the resistance acts only while sliding
        let v_slide = if self.fx.elastic.is_some() {
            v_b
        } else {
            y[V_P]
        };
        let f_res = f_res_all * (1.0 - ls.speed_share);
        let f_visc =
            f_res_all * ls.speed_share * v_slide.abs() / self.params.conveyor.nominal_speed_mps;
        let mut f_sh = match self.inputs.shear_force_n {
            Some(f) => f,
            None => ls.shear_at(v_b, 0.0),
        };
        if let Some((k, xb)) = self.fx.breakaway {
            f_sh *= 1.0 + (k - 1.0) * (-x_b.max(0.0) / xb).exp();
        }
        if let Some(rate) = self.fx.drawdown {
            f_sh *= (-rate * x_b.max(0.0) / self.params.conveyor.nominal_speed_mps).exp();
        }
        let f_c = f_res + f_sh;
        // gearbox efficiency in the power-flow direction, η^tanh(T_in/T_ε)
        let ln_eta = self.eta.ln();
        // tanh(±19) rounds to ±1 in f64: the saturated branches are the same numbers, cheaper
        let eta_of = |t_in: f64| {
            let x = t_in / self.t_eps;
            if x > 19.0 {
                self.eta
            } else if x < -19.0 {
                1.0 / self.eta
            } else {
                (ln_eta * x.tanh()).exp()
            }
        };
        let elastic = self.fx.elastic.is_some();
        let (f_fric, a_p, a_b, f_drive, f_spring, t_in, stuck);
        if !elastic {
            let m_tot = self.m_p + self.m_b;
            // one fixed-point pass for the power-flow direction: η from T_c, then from T_in
            let mut acc = 0.0;
            let mut ff = 0.0;
            let mut st = false;
            let mut eta_e = eta_of(t_c);
            let mut f_app = 0.0;
            for pass in 0..2 {
                f_app = eta_e * ir * t_c;
                let m_eq = m_tot + eta_e * ir * ir * self.j2;
                match contact {
                    Contact::Held => {
                        acc = 0.0;
                        ff = f_app;
                        st = true;
                    }
                    Contact::Sliding(dir) => {
                        ff = (f_c + f_visc) * dir;
                        acc = (f_app - ff) / m_eq;
                        st = false;
                    }
                }
                if pass == 0 {
                    let e2 = eta_of(t_c - self.j2 * ir * acc);
                    if e2 == eta_e {
                        break;
                    }
                    eta_e = e2;
                }
            }
            a.excess_n = f_app.abs() - f_c;
            a.applied_n = f_app;
            // T_in and F_d from the same equations that gave the acceleration (energy-consistent)
            t_in = t_c - self.j2 * ir * acc;
            f_drive = m_tot * acc + ff;
            f_fric = ff;
            a_p = acc;
            a_b = acc;
            f_spring = f_drive;
            stuck = st;
        } else {
            let fs = self.k_belt * (y[X_P] - x_b) + self.c_belt * (v_p - v_b);
            let mut eta_e = eta_of(t_c);
            let mut acc = 0.0;
            for _ in 0..2 {
                let m_eq = self.m_p + eta_e * ir * ir * self.j2;
                acc = (eta_e * ir * t_c - fs) / m_eq;
                eta_e = eta_of(t_c - self.j2 * ir * acc);
            }
            t_in = t_c - self.j2 * ir * acc;
            f_drive = self.m_p * acc + fs;
            a.excess_n = fs.abs() - f_c;
            a.applied_n = fs;
            let (ff, ab, st) = match contact {
                Contact::Held => (fs, 0.0, true),
                Contact::Sliding(dir) => {
                    let ff = (f_c + f_visc) * dir;
                    (ff, (fs - ff) / self.m_b, false)
                }
            };
            f_fric = ff;
            a_p = acc;
            a_b = ab;
            f_spring = fs;
            stuck = st;
        }
        d[V_P] = a_p;
        d[X_P] = v_p;
        d[V_B] = a_b;
        d[X_B] = if elastic { v_b } else { v_p };
        if !elastic {
            d[V_B] = a_p;
        }
        let v_load = if elastic { v_b } else { v_p };
        a.f_res = if stuck && f_c > 0.0 {
            f_fric * f_res / f_c
        } else {
            f_res + f_visc
        };
        a.f_shear = if stuck && f_c > 0.0 {
            f_fric * f_sh / f_c
        } else {
            f_sh
        };
        a.f_drive = f_drive;
        a.f_belt = f_spring;
        a.stuck = stuck;
        // coupling fill and oil
        let cp = &self.coupling;
        d[FILL] = cp.fill_rate(fill, w_m, ws, self.tau_fill);
        let p_slip = t_c * (w_m - w_t);
        let p_drag = t_drag * w_m;
        let p_cool = cp.cooling_w_k * (y[OIL] - cp.ambient_c);
        d[OIL] = (p_slip + p_drag - p_cool) / cp.heat_capacity_j_k;
        // energies
        let i = e.i;
        d[Q_I2] = 0.5 * e.i_line.norm_sqr();
        if self.meter_rc.0 > 0.0 {
            d[MS_RC] = (d[Q_I2] - y[MS_RC]) / self.meter_rc.1;
        }
        d[E_TERM] = 1.5 * (e.v_t * e.i_line.conj()).re;
        d[E_SRC] = 1.5 * (v_src * i[0].conj()).re + d_fe_src(on, e.v_t, self.dq.rfe_ohm);
        d[E_SRC_LOSS] = 1.5 * self.dq.r_src_ohm * i[0].norm_sqr();
        d[E_CU_S] = 1.5 * (self.dq.r_s_total_ohm - self.dq.r_src_ohm) * i[0].norm_sqr();
        d[E_CU_R] = 1.5
            * (self.dq.r_cage_ohm[0] * i[1].norm_sqr() + self.dq.r_cage_ohm[1] * i[2].norm_sqr());
        d[E_FE] = if on {
            1.5 * e.v_t.norm_sqr() / self.dq.rfe_ohm
        } else {
            0.0
        };
        d[E_FW] = t_fw * w_m;
        d[E_SLIP] = p_slip;
        d[E_DRAG] = p_drag;
        d[E_GEAR] = t_in * w_t - f_drive * v_p;
        d[E_LOAD] = f_fric * v_load;
        d[E_SHEAR] = if f_c + f_visc > 0.0 {
            f_fric * v_load * f_sh / (f_c + f_visc)
        } else {
            0.0
        };
        d[E_DAMP] = if elastic {
            self.c_belt * (v_p - v_b).powi(2)
        } else {
            0.0
        };
        d[E_COOL] = p_cool;
        (d, a)
    }

    fn rk4(&self, t: f64, y: &[f64; NS], k1: &[f64; NS], h: f64, c: Contact) -> [f64; NS] {
        let add = |y: &[f64; NS], k: &[f64; NS], s: f64| {
            let mut o = *y;
            for n in 0..NS {
                o[n] += s * k[n];
            }
            o
        };
        let (k2, _) = self.rhs(t + 0.5 * h, &add(y, k1, 0.5 * h), c);
        let (k3, _) = self.rhs(t + 0.5 * h, &add(y, &k2, 0.5 * h), c);
        let (k4, _) = self.rhs(t + h, &add(y, &k3, h), c);
        let mut o = *y;
        for n in 0..NS {
            o[n] += h / 6.0 * (k1[n] + 2.0 * k2[n] + 2.0 * k3[n] + k4[n]);
        }
        o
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

    fn phase_peak(&self, i_line: C64) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::effect::Effect;
    use crate::params::ShearSpec;
    use std::sync::OnceLock;

    /// Default parameters with the fitted circuit (fit once per test binary).
    fn params() -> DriveParams {
        static P: OnceLock<DriveParams> = OnceLock::new();
        P.get_or_init(|| {
            let mut p = DriveParams::default();
            p.resolve().unwrap();
            p
        })
        .clone()
    }

    fn rated_current() -> f64 {
        let p = params();
        let m = Motor::new(&p.motor.datasheet, p.motor.circuit.unwrap());
        m.at_slip(m.slip_for_output(110e3).unwrap()).current_a
    }

    /// time at which the belt first reaches `v` \[s\]
    fn time_to(s: &[Outputs], v: f64) -> Option<f64> {
        s.iter().find(|o| o.v_belt_mps >= v).map(|o| o.t_s)
    }

    #[test]
    fn toml_files_parse_to_the_defaults() {
        let (d, c) = (
            crate::params::BUILTIN_DRIVE_TOML,
            crate::params::BUILTIN_COUPLING_TOML,
        );
        let p = DriveParams::from_toml(d, Some(c)).unwrap();
        assert_eq!(p, DriveParams::default());
        let e = DriveParams::from_toml(d, None).unwrap_err().to_string();
        assert!(e.contains("coupling_file"), "{e}");
        let bad = d.replace("ratio = 91.57", "ratio = -1.0");
        let e = DriveParams::from_toml(&bad, Some(c))
            .unwrap_err()
            .to_string();
        assert!(e.contains("gearbox.ratio"), "{e}");
        let bad = d.replace("ratio = 91.57", "ratoi = 91.57");
        assert!(
            DriveParams::from_toml(&bad, Some(c))
                .unwrap_err()
                .to_string()
                .contains("ratoi")
        );
    }

    #[test]
    fn full_hopper_start_reaches_speed_in_torque_and_current_balance() {
        // shear 90.89 kN (site) + resistance 45.82 kN (seed's calculated ISO 5048 figure)
        let s = simulate_start(&params(), &LoadSpec::full_hopper(), 20.0, 0.01).unwrap();
        let last = s.last().unwrap();
        // steady belt speed below 0.70 m/s by the coupling slip (2.7 %) and the motor slip
        // (0.6 %): 0.70 m/s is the zero-slip figure 1493 rpm / 91.57 · π · 0.82 / 60.
        let v_ss = last.v_belt_mps;
        assert!(v_ss > 0.70 * (1.0 - 0.05) && v_ss < 0.70, "v_ss = {v_ss}");
        let t95 = time_to(&s, 0.95 * 0.70).expect("never reached 95 % of 0.70 m/s");
        assert!((3.0..=6.0).contains(&t95), "t(0.665 m/s) = {t95}");
        // Torque balance at steady running: the electromagnetic torque less friction and
        // windage is the coupling's, and the coupling torque × ratio × gearbox efficiency /
        // pulley radius is the belt's resistance + shear (136.71 kN). Tolerance 0.2 %: the
        // inertia torque of what is still accelerating at 20 s (belt speed change over the
        // last second, times the reflected inertia) and the dq torque's mains-cycle ripple.
        let p = params();
        let m = Motor::new(&p.motor.datasheet, p.motor.circuit.unwrap());
        let w_m = last.n_motor_rpm * std::f64::consts::PI / 30.0;
        let t_shaft = last.torque_em_nm - m.friction_torque_nm(w_m);
        assert!(
            (t_shaft / last.torque_coupling_nm - 1.0).abs() < 2e-3,
            "motor shaft {t_shaft} vs coupling {} N·m",
            last.torque_coupling_nm
        );
        let (g, r) = (&p.gearbox, p.conveyor.pulley_diameter_m / 2.0);
        let f_pulley = last.torque_coupling_nm * g.ratio * g.efficiency / r;
        assert!(
            (f_pulley / 136.71e3 - 1.0).abs() < 2e-3,
            "pulley force {f_pulley} N vs the load 136.71 kN"
        );
        // The current at this load from the motor's own data sheet, not from the circuit:
        // I = P_out / (η·√3·V·pf) with η and pf interpolated linearly in load between the
        // 75 % and 100 % points (reference-data §8). Tolerance: the circuit fit's largest
        // residual at those points (rated current, η, pf: 1.1 % on the rated current) plus 0.7 % for the
        // linear interpolation of pf, which the 50/75/100 % points bend by that much at 90 %
        // load (a parabola through them gives 0.854 where the line gives 0.848).
        let ds = &p.motor.datasheet;
        let p_out = t_shaft * w_m;
        let x = p_out / ds.rated_power_w;
        assert!((0.75..=1.0).contains(&x), "load {x}");
        let k = (x - 0.75) / 0.25;
        let eta = ds.efficiency[1] + k * (ds.efficiency[0] - ds.efficiency[1]);
        let pf = ds.power_factor[1] + k * (ds.power_factor[0] - ds.power_factor[1]);
        let i_sheet = p_out / (eta * 3f64.sqrt() * ds.line_voltage_v * pf);
        let fit = crate::motor::evaluate_circuit(ds, p.motor.circuit.unwrap()).unwrap();
        let fit_err = fit
            .targets
            .iter()
            .filter(|t| {
                t.name == "rated_current_a" || t.name.ends_with("_100") || t.name.ends_with("_75")
            })
            .map(|t| t.relative_error.abs())
            .fold(0.0, f64::max);
        eprintln!(
            "I {} A, data sheet {i_sheet} A at load {x}, fit residual {fit_err}, shaft {t_shaft} N·m, coupling {} N·m, pulley force {f_pulley} N",
            last.i_rms_a, last.torque_coupling_nm
        );
        assert!(
            (last.i_rms_a / i_sheet - 1.0).abs() < 0.007 + fit_err,
            "I = {} A vs {i_sheet} A from the data sheet at load {x}",
            last.i_rms_a
        );
        // the belt is held until the coupling torque exceeds the load (Coulomb hold)
        let f_hold = 136.71e3 * 0.41 / 91.57 / 0.97; // N·m at the coupling, by hand
        let first_move = s.iter().find(|o| o.v_belt_mps > 0.0).unwrap();
        assert!((first_move.torque_coupling_nm / f_hold - 1.0).abs() < 0.05);
        assert!(s.iter().all(|o| o.v_belt_mps >= 0.0));
    }

    /// The site's 132 A (a loaded running reading, reference-data §4) against the drive at
    /// the seed's analytical hopper loads rather than at the 90.89 kN that the seed
    /// back-calculated from that same reading: with the design resistance 45.82 kN, the
    /// shear of Method 2 seed-literal (81.24 kN) and of Method 1 (94.31 kN) bracket the load
    /// (reference-data §3). The model's currents at the two ends must bracket 132 A,
    /// widened by the reading's last printed digit (± 0.5 A).
    #[test]
    fn site_current_within_the_drive_at_the_seed_analytical_loads() {
        let p = params();
        let i_lo = steady_running(&p, 81.24e3).unwrap().motor.current_a;
        let i_hi = steady_running(&p, 94.31e3).unwrap().motor.current_a;
        eprintln!("I at 81.24 kN {i_lo} A, at 94.31 kN {i_hi} A");
        assert!(
            i_lo - 0.5 <= 132.0 && 132.0 <= i_hi + 0.5,
            "132 A outside the drive's {i_lo:.1}–{i_hi:.1} A at 81.24–94.31 kN of shear"
        );
    }

    #[test]
    fn dq_steady_state_matches_steady_running() {
        let p = params();
        let s = simulate_start(&p, &LoadSpec::full_hopper(), 30.0, 0.1).unwrap();
        let last = s.last().unwrap();
        let st = steady_running(&p, 90.89e3).unwrap();
        assert!(
            (last.i_rms_a / st.motor.current_a - 1.0).abs() < 0.003,
            "{} vs {}",
            last.i_rms_a,
            st.motor.current_a
        );
        assert!((last.n_motor_rpm - st.motor.speed_rpm).abs() < 0.2);
        assert!((last.v_belt_mps / st.belt_speed_mps - 1.0).abs() < 0.003);
        assert!((last.power_factor - st.motor.power_factor).abs() < 0.003);
    }

    #[test]
    fn energy_balance_closes_over_a_start() {
        let mut variants = vec![params()];
        let mut p = params();
        p.set_effect(Effect::BeltElasticity {
            stiffness_n_m: 1.9e6,
            damping_ratio: 0.05,
        });
        p.set_effect(Effect::SupplyVoltageSag {
            source_r_ohm: 0.01,
            source_x_ohm: 0.03,
        });
        p.set_effect(Effect::ColdCouplingOil {
            extra_drag: 0.05,
            warmup_tau_s: 60.0,
        });
        p.set_effect(Effect::BreakawayFriction {
            static_factor: 1.3,
            travel_m: 0.1,
        });
        variants.push(p);
        for p in variants {
            let s = simulate_start(&p, &LoadSpec::full_hopper(), 10.0, 0.05).unwrap();
            let e = s.last().unwrap().energy;
            let rel = e.balance_error_j().abs() / e.electrical_in_j;
            assert!(rel < 0.005, "balance error {rel:e} with {:?}", p.effects);
            // source side: source = terminal + source loss + source-inductance energy (0 at rest)
            if e.source_loss_j > 0.0 {
                assert!(((e.source_j - e.source_loss_j) / e.electrical_in_j - 1.0).abs() < 0.005);
            }
        }
    }

    #[test]
    fn locked_rotor_current_and_torque_in_the_dq_model() {
        // hold the rotor (infinite load): a huge resistance keeps the belt stuck, and the
        // motor shaft is held by simulating the dq model at ω = 0 directly
        let p = params();
        let m = Motor::new(&p.motor.datasheet, p.motor.circuit.unwrap());
        let dq = DqModel::new(&m, 0.0, 0.0, 1.0);
        let v = C64::from_polar(525.0 * (2.0f64 / 3.0).sqrt(), std::f64::consts::FRAC_PI_2);
        let mut psi = [C64::new(0.0, 0.0); 3];
        let h = 20e-6;
        let (mut i2, mut tq, mut n) = (0.0, 0.0, 0.0);
        for k in 0..25_000 {
            let f = |ps: &[C64; 3]| dq.eval(ps, v, 0.0).dpsi;
            let k1 = f(&psi);
            let a: [C64; 3] = std::array::from_fn(|j| psi[j] + k1[j] * (0.5 * h));
            let k2 = f(&a);
            let b: [C64; 3] = std::array::from_fn(|j| psi[j] + k2[j] * (0.5 * h));
            let k3 = f(&b);
            let c: [C64; 3] = std::array::from_fn(|j| psi[j] + k3[j] * h);
            let k4 = f(&c);
            for j in 0..3 {
                psi[j] += (k1[j] + k2[j] * 2.0 + k3[j] * 2.0 + k4[j]) * (h / 6.0);
            }
            if k >= 20_000 {
                let e = dq.eval(&psi, v, 0.0);
                i2 += 0.5 * e.i_line.norm_sqr();
                tq += e.torque_nm;
                n += 1.0;
            }
        }
        let i_lr = (i2 / n).sqrt();
        let t_lr = tq / n;
        let t_n = 110e3 / (1490.0 * std::f64::consts::PI / 30.0);
        assert!((i_lr / (7.0 * 147.0) - 1.0).abs() < 0.05, "I_LR = {i_lr}");
        assert!((t_lr / (2.4 * t_n) - 1.0).abs() < 0.05, "T_LR = {t_lr}");
    }

    #[test]
    fn inrush_is_asymmetric_and_above_the_symmetric_peak() {
        let s = simulate_start(&params(), &LoadSpec::full_hopper(), 0.3, 0.001).unwrap();
        let pk = s.last().unwrap().i_peak_a;
        // symmetric locked-rotor peak √2 · 7.0 · 147 A; a DC offset can at most double it
        let sym = 2f64.sqrt() * 7.0 * 147.0;
        assert!(
            pk > 1.1 * sym && pk < 2.0 * sym,
            "peak {pk} vs symmetric {sym}"
        );
        // first-cycle RMS of the order of the locked-rotor current
        let i20 = s.iter().find(|o| o.t_s >= 0.02).unwrap().i_rms_cycle_a;
        assert!(i20 > 0.8 * 7.0 * 147.0, "first-cycle RMS {i20}");
    }

    #[test]
    fn empty_belt_current_and_what_45_a_implies() {
        let i_n = rated_current();
        let mut p = params();
        p.load = LoadSpec::empty(47.01e3);
        let st = steady_running(&p, 0.0).unwrap();
        let i_47 = st.motor.current_a;
        eprintln!(
            "empty belt, 47.01 kN: I = {i_47:.1} A, pf {:.3}, P {:.1} kW",
            st.motor.power_factor,
            st.motor.p_in_w / 1e3
        );
        // 47 kN × 0.68 m/s ≈ 32 kW at the belt: ~30 % load, the current is far above 45 A
        assert!(i_47 > 1.15 * 45.0, "{i_47}");
        // find the resistance that gives 45 A (bisection on the steady state)
        let (mut a, mut b) = (0.0, 47.01e3);
        for _ in 0..50 {
            let m = 0.5 * (a + b);
            p.load.resistance_n = m;
            if steady_running(&p, 0.0).unwrap().motor.current_a < 45.0 {
                a = m
            } else {
                b = m
            }
        }
        eprintln!("45 A needs an empty resistance of {:.1} kN", a / 1e3);
        // the no-load current of this motor is ≈ 0.3 I_N ≈ 45 A: 45 A leaves almost nothing
        let i0 = {
            let m = Motor::new(&p.motor.datasheet, p.motor.circuit.unwrap());
            m.at_slip(m.slip_for_output(0.0).unwrap()).current_a
        };
        assert!(i0 > 0.25 * i_n && i0 < 0.35 * i_n);
        assert!(a < 0.5 * 47.01e3, "45 A implies {a} N");
        // and the physics behind it: pf at 25 % load is below 0.75 (not the seed's 0.85)
        p.load.resistance_n = 0.25 * 110e3 * 0.97 * 0.97 / 0.68;
        assert!(steady_running(&p, 0.0).unwrap().motor.power_factor < 0.75);
    }

    #[test]
    fn oil_temperature_rise_is_slip_energy_over_heat_capacity() {
        let p = params();
        let s = simulate_start(&p, &LoadSpec::full_hopper(), 6.0, 0.01).unwrap();
        let o = s.last().unwrap();
        let e = o.energy;
        let c = p.coupling.heat_capacity_j_k;
        let dt = o.oil_temp_c - p.coupling.ambient_c;
        assert!(((e.coupling_slip_j - e.coupling_cooling_j) / c / dt - 1.0).abs() < 1e-3);
        // slip energy of a start ≥ kinetic energy of the driven side (a slipping coupling
        // loses at least as much as it gives to the inertia it accelerates), plus the slip
        // heat while the belt was held: order 10⁵ J → a few kelvin per start
        let r = 0.41;
        let ke_driven = 0.5 * (0.8 + 0.3) * (o.v_pulley_mps * 91.57 / r).powi(2)
            + 0.5 * (220.0 / (r * r) + 60.0 * 36.0 + 1190.0 * 16.0) * o.v_pulley_mps.powi(2);
        assert!(
            e.coupling_slip_j > ke_driven,
            "{} vs {}",
            e.coupling_slip_j,
            ke_driven
        );
        assert!(dt > 1.0 && dt < 20.0, "ΔT = {dt}");
        assert!(!o.oil_overtemp);
    }

    #[test]
    fn deterministic_and_restorable() {
        let p = params();
        let mut d = Drive::new(&p).unwrap();
        for _ in 0..300 {
            d.step(0.01).unwrap();
        }
        let st = d.state();
        let text = toml::to_string(&st).unwrap();
        let st2: State = toml::from_str(&text).unwrap();
        for _ in 0..100 {
            d.step(0.01).unwrap();
        }
        let a = d.outputs();
        d.restore(&st2).unwrap();
        for _ in 0..100 {
            d.step(0.01).unwrap();
        }
        assert_eq!(a, d.outputs());
        d.reset();
        assert_eq!(d.time_s(), 0.0);
        assert_eq!(d.outputs().v_belt_mps, 0.0);
    }

    #[test]
    fn bad_inputs_are_named_errors() {
        let mut d = Drive::new(&params()).unwrap();
        let e = d
            .set_inputs(&Inputs {
                shear_force_n: Some(f64::NAN),
                ..Default::default()
            })
            .unwrap_err();
        assert!(e.to_string().contains("shear_force_n"));
        let e = d
            .set_inputs(&Inputs {
                voltage_scale: f64::INFINITY,
                ..Default::default()
            })
            .unwrap_err();
        assert!(e.to_string().contains("voltage_scale"));
        assert!(d.step(-1.0).unwrap_err().to_string().contains("h_s"));
        assert!(d.step(f64::NAN).is_err());
        let mut p = params();
        p.conveyor.pulley_diameter_m = 0.0;
        assert!(
            Drive::new(&p)
                .unwrap_err()
                .to_string()
                .contains("conveyor.pulley_diameter_m")
        );
    }

    #[test]
    fn external_shear_and_table_shear() {
        let mut p = params();
        p.load.shear = ShearSpec::External;
        let mut d = Drive::new(&p).unwrap();
        d.set_inputs(&Inputs {
            shear_force_n: Some(90.89e3),
            ..Default::default()
        })
        .unwrap();
        for _ in 0..1500 {
            d.step(0.01).unwrap();
        }
        let a = d.outputs();
        let s = simulate_start(&params(), &LoadSpec::full_hopper(), 15.0, 0.01).unwrap();
        assert!((a.i_rms_a - s.last().unwrap().i_rms_a).abs() < 1e-6);
        assert!((a.f_shear_n - 90.89e3).abs() < 1e-6);
        // a table constant in speed equals the constant shear
        let load = LoadSpec {
            resistance_n: 45.82e3,
            shear: ShearSpec::Table {
                speed_mps: vec![0.0, 1.0],
                force_n: vec![90.89e3, 90.89e3],
            },
            speed_share: 0.0,
        };
        let t = simulate_start(&params(), &load, 15.0, 0.01).unwrap();
        assert!((t.last().unwrap().i_rms_a - a.i_rms_a).abs() < 1e-6);
    }

    #[test]
    fn effects_change_what_they_should() {
        let base = simulate_start(&params(), &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
        // supply sag: terminal voltage drops during the inrush
        let mut p = params();
        p.set_effect(Effect::SupplyVoltageSag {
            source_r_ohm: 0.02,
            source_x_ohm: 0.05,
        });
        let s = simulate_start(&p, &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
        let v_min = s[1..30]
            .iter()
            .map(|o| o.v_line_v)
            .fold(f64::INFINITY, f64::min);
        // |Z_src| I_LR / V_ph ≈ 0.054 × 1000 / 303 ≈ 18 % dip
        assert!(v_min < 0.9 * 525.0 && v_min > 0.6 * 525.0, "{v_min}");
        // meter lag: the reading is smoother (lower peak of the RMS)
        let mut p = params();
        p.set_effect(Effect::MeterLag {
            window_s: 1.0,
            exponential: 0.0,
        });
        let s = simulate_start(&p, &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
        let pk = |v: &[Outputs]| v.iter().map(|o| o.i_rms_a).fold(0.0, f64::max);
        assert!(pk(&s) < 0.7 * pk(&base));
        // magnetizing scale 0.8 → ≈ 1/0.8 more no-load current
        let mut p = params();
        p.load = LoadSpec::empty(0.0);
        let i0 = steady_running(&p, 0.0).unwrap().motor.current_a;
        p.set_effect(Effect::MotorMagnetizing { scale: 0.8 });
        let i1 = steady_running(&p, 0.0).unwrap().motor.current_a;
        assert!((i1 / i0 - 1.25).abs() < 0.06, "{i1} / {i0}");
        // slower delay chamber → later breakaway
        let mut p = params();
        p.set_effect(Effect::CouplingFillDelay {
            tau_s: 6.0,
            initial_fill: 0.5,
        });
        let s = simulate_start(&p, &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
        assert!(time_to(&s, 0.3).unwrap() > time_to(&base, 0.3).unwrap() + 1.0);
        // elastic belt: the pulley leads the belt, spring force oscillates around the load
        let mut p = params();
        p.set_effect(Effect::BeltElasticity {
            stiffness_n_m: 1.9e6,
            damping_ratio: 0.05,
        });
        let s = simulate_start(&p, &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
        let f_max = s.iter().map(|o| o.f_belt_n).fold(0.0, f64::max);
        assert!(f_max > 1.05 * 136.71e3, "{f_max}");
    }

    #[test]
    fn rc_meter_is_a_first_order_lag_of_the_mean_square() {
        // an analog RMS converter with window w: d(ms)/dt = (i² − ms)/(w/2); over output steps
        // of 10 ms the exact discrete lag of the unlagged reading's square must follow it
        // (the unlagged reading is itself a one-cycle RMS: a few % while the current changes
        // within a cycle, far less at steady running)
        let base = simulate_start(&params(), &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
        let mut p = params();
        p.set_effect(Effect::MeterLag {
            window_s: 1.0,
            exponential: 1.0,
        });
        let s = simulate_start(&p, &LoadSpec::full_hopper(), 8.0, 0.01).unwrap();
        let a = (-0.01f64 / 0.5).exp();
        let mut ms = 0.0;
        let mut worst: f64 = 0.0;
        for (b, o) in base.iter().zip(&s).skip(1) {
            ms = a * ms + (1.0 - a) * b.i_rms_a.powi(2);
            if o.t_s > 1.0 {
                worst = worst.max((o.i_rms_a / ms.sqrt() - 1.0).abs());
            }
        }
        assert!(worst < 0.03, "worst relative deviation {worst}");
        let (b, o) = (base.last().unwrap(), s.last().unwrap());
        assert!((o.i_rms_a / b.i_rms_a - 1.0).abs() < 0.005);
    }

    #[test]
    fn speed_share_of_the_resistance_acts_while_sliding() {
        // at (close to) nominal belt speed the share costs the same force; at breakaway it is
        // absent, so the belt moves off earlier
        let base = simulate_start(&params(), &LoadSpec::full_hopper(), 10.0, 0.01).unwrap();
        let mut l = LoadSpec::full_hopper();
        l.speed_share = 0.5;
        let s = simulate_start(&params(), &l, 10.0, 0.01).unwrap();
        let (b, o) = (base.last().unwrap(), s.last().unwrap());
        assert!(
            (o.i_rms_a / b.i_rms_a - 1.0).abs() < 0.01,
            "{} vs {}",
            o.i_rms_a,
            b.i_rms_a
        );
        assert!(time_to(&s, 0.01).unwrap() < time_to(&base, 0.01).unwrap());
    }

    #[test]
    fn elastic_belt_oscillates_at_the_two_mass_frequency() {
        let mut p = params();
        let k = 1.9e6;
        p.set_effect(Effect::BeltElasticity {
            stiffness_n_m: k,
            damping_ratio: 0.02,
        });
        let s = simulate_start(&p, &LoadSpec::full_hopper(), 12.0, 0.002).unwrap();
        // The drive side does not swing freely: at running slip the coupling's ∂T/∂ω_t
        // (≈ 130 N·m·s, ≈ 6.5e6 N·s/m at the pulley) ties it to the motor, and the motor's
        // torque–speed slope (≈ 670 N·m·s, ≈ 3.3e7 N·s/m at the pulley) ties the motor to the
        // grid; both corner frequencies (c/m ≈ 120 and 220 rad/s) are far above the belt mode,
        // so the pulley is effectively held at constant speed and the belt + load swings on
        // the spring alone: f = √(k/m_b)/2π (reference-data §8: ≈ 1.5 Hz with the load).
        let m_b = 60.0 * 36.0 + 1190.0 * 16.0;
        let f_hand = (k / m_b).sqrt() / (2.0 * std::f64::consts::PI);
        // zero crossings of the relative speed after the belt reached full speed
        let rel: Vec<(f64, f64)> = s
            .iter()
            .filter(|o| o.t_s > 6.0)
            .map(|o| (o.t_s, o.v_pulley_mps - o.v_belt_mps))
            .collect();
        let mut cross = Vec::new();
        for w in rel.windows(2) {
            if w[0].1 < 0.0 && w[1].1 >= 0.0 {
                cross.push(w[0].0 - w[0].1 * (w[1].0 - w[0].0) / (w[1].1 - w[0].1));
            }
        }
        assert!(cross.len() >= 4, "{} crossings", cross.len());
        let f = (cross.len() - 1) as f64 / (cross[cross.len() - 1] - cross[0]);
        assert!(
            (f / f_hand - 1.0).abs() < 0.05,
            "f = {f:.3} Hz, hand {f_hand:.3} Hz"
        );
    }

    #[test]
    fn contactor_open_cuts_the_current_and_the_belt_stops() {
        let mut d = Drive::new(&params()).unwrap();
        for _ in 0..800 {
            d.step(0.01).unwrap();
        }
        assert!(d.outputs().v_belt_mps > 0.6);
        let open = Inputs {
            contactor_closed: false,
            ..Default::default()
        };
        d.set_inputs(&open).unwrap();
        d.step(0.001).unwrap();
        let o = d.outputs();
        assert_eq!(o.i_phase_a_a, 0.0);
        assert_eq!(o.torque_em_nm, 0.0);
        // back-EMF right after opening: close to the supply voltage, then decaying
        assert!(
            o.v_line_v > 0.7 * 525.0 && o.v_line_v < 1.05 * 525.0,
            "{}",
            o.v_line_v
        );
        for _ in 0..600 {
            d.step(0.01).unwrap();
        }
        let o = d.outputs();
        // 137 kN against ≈ 2e5 kg equivalent: the belt stops within a fraction of a second
        // and is held (no backward motion)
        assert_eq!(o.v_belt_mps, 0.0);
        assert!(o.v_line_v < 50.0, "residual voltage {}", o.v_line_v);
        let e = o.energy;
        assert!(e.switching_j > 0.0);
        assert!(e.balance_error_j().abs() / e.electrical_in_j < 0.005);
        // closing again is a new inrush
        d.set_inputs(&Inputs::default()).unwrap();
        d.step(0.02).unwrap();
        assert!(d.outputs().i_rms_cycle_a > 5.0 * 147.0);
    }
}
