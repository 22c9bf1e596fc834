//! The right-hand side of the drive's ODE (supply, dq motor, coupling, gearbox, belt and
//! load, energy accounts) and the classical RK4 stage built on it.

use super::{
    Aux, Contact, Drive, E_COOL, E_CU_R, E_CU_S, E_DAMP, E_DRAG, E_FE, E_FW, E_GEAR, E_LOAD,
    E_SHEAR, E_SLIP, E_SRC, E_SRC_LOSS, E_TERM, FILL, MS_RC, NS, OIL, Q_I2, V_B, V_P, W_M, X_B,
    X_P,
};
use crate::motor::C64;

/// Iron-loss power drawn at the terminals while connected \[W\].
fn d_fe_src(on: bool, v_t: C64, rfe: f64) -> f64 {
    if on { 1.5 * v_t.norm_sqr() / rfe } else { 0.0 }
}

impl Drive {
    /// Right-hand side.
    ///
    /// Long because whole: the derivatives of every state share the intermediates (fluxes,
    /// currents, torques, the belt contact), computed once per call in the order the physics
    /// needs them.
    pub(super) fn rhs(&self, t: f64, y: &[f64; NS], contact: Contact) -> ([f64; NS], Aux) {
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

    pub(super) fn rk4(
        &self,
        t: f64,
        y: &[f64; NS],
        k1: &[f64; NS],
        h: f64,
        c: Contact,
    ) -> [f64; NS] {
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
}
