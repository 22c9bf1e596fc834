"""Dynamic plant: supply + deep-bar induction motor (stationary alpha-beta frame) + elastic drive train.

All space vectors are amplitude-invariant (|x| = phase peak value); power = 1.5 Re(v i*).
State vector (index: meaning, unit):
   0, 1  i_s          stator (= line) current, A
   2, 3  psi_m        air-gap (magnetizing) flux linkage, Wb
   4..9  phi_1..3     rotor ladder node flux linkages, Wb
  10     w_r          motor rotor speed, rad/s
  11     th_1         twist motor shaft -> coupling primary, rad
  12     w_p          coupling primary (pump) speed, rad/s
  13     w_t          coupling secondary (turbine) speed, rad/s
  14     th_2         twist turbine -> gearbox input, rad
  15     w_g          gearbox input speed, rad/s
  16     th_3         twist gear output -> pulley (at the pulley), rad
  17     w_pul        pulley speed, rad/s
  18     ang_pul      pulley angle, rad
  19     x_b          carry-strand stretch (belt at the pulley minus belt mass), m
  20     v_b          belt + load mass speed, m/s
  21     s_b          belt travel, m
  22     v_dc         delay-chamber oil volume / initial volume, -
  23     T_oil        coupling oil temperature, degC
  24     v_w          speed of the belt on the pulley wrap (belt-slip case only), m/s
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from . import motor as M

N_STATES = 25
R_PULLEY = 0.41
GEAR_RATIO = 91.57
V_BELT_NOM = 0.70
W_SYNC_MECH = M.W_S / M.POLE_PAIRS
RHO_OIL = 870.0
D_COUPLING = 0.487
V_EPS = 2e-4            # m/s, regularisation of the Coulomb-like belt forces
W_EPS = 1.0             # rad/s, regularisation of the coupling slip reference
GEAR_W_EPS = 0.5        # rad/s, smooth sign of the gear loss


def lam(s, lam_max, s_c, xp=np):
    """Coupling torque coefficient lambda(s): odd, lambda(0)=0, saturating (rational law, q=2)."""
    u = s / s_c
    return lam_max * u / xp.sqrt(1.0 + u * u)


def make_model(P):
    """Return (rhs, core) for parameter dict P (see suite.py for the keys)."""
    mp = P["motor"]
    ws = M.W_S
    Rs = mp["Rs"]
    Lss = mp["Xs"] / ws
    Lu = mp["Xu"] / ws * P.get("lm_scale", 1.0)
    Rfe = mp["Rfe"]
    L0, L1, L2 = mp["X0"] / ws, mp["X1"] / ws, mp["X2"] / ws
    R1, R2, R3 = mp["R1"], mp["R2"], mp["R3"]
    a_sat = M.A_SAT
    psi_ref2 = M.PSI_REF ** 2
    half_p = M.P_SAT // 2
    pp = M.POLE_PAIRS
    R_src, L_src = P["r_src"], P["l_src"]
    Rt, Lt = Rs + R_src, Lss + L_src
    V_hat = math.sqrt(2.0 / 3.0) * P["v_ll"]
    phi0 = P["closing_angle"]
    unb = P.get("unbalance", 0.0)
    phi_u = P.get("unbalance_angle", 0.0)
    p_fw = P["p_fw"]
    t_fw0 = p_fw / M.W_RATED
    fw_b = M.FW_BEARING_SHARE
    # mechanics
    Jr, Jp, Jt, Jg, Jpul = P["j_r"], P["j_p"], P["j_t"], P["j_g"], P["j_pul"]
    k1, c1, k2, c2, k3, c3 = P["k1"], P["c1"], P["k2"], P["c2"], P["k3"], P["c3"]
    ig = GEAR_RATIO
    eps_g = P["gear_loss_frac"]
    t_gd = P["gear_drag"]
    rp = R_PULLEY
    kb, cb = P["k_belt"], P["c_belt"]
    mb = P["m_belt_mass"]
    f_rc, c_v = P["f_res_coulomb"], P["c_res_visc"]
    f_sh = P["f_shear"]
    # coupling
    lam_max, s_c = P["lam_max"], P["lam_sc"]
    rdw = RHO_OIL * D_COUPLING ** 5
    f0, n_fill = P["fill0"], P["fill_exp"]
    k_dc = 2.0 / (P["drain_time"] * W_SYNC_MECH)
    C_oil, h_oil, T_amb = P["oil_heat_cap"], P["oil_cooling"], P["t_amb"]
    # effects
    brk = P.get("breakaway")            # (ratio, travel scale)
    ddn = P.get("drawdown")             # rate per s of full-speed running
    cold = P.get("cold_oil")            # dict
    gear = P.get("gear_ripple")         # dict
    ecc = P.get("eccentric")            # dict
    slip = P.get("belt_slip")           # dict
    fixed_speed = P.get("fixed_speed")  # electrical test only: w_r held

    def core(t, y, xp, full=False):
        (isa, isb, pma, pmb, f1a, f1b, f2a, f2b, f3a, f3b, wr, th1, wp, wt, th2, wg, th3, wpul,
         apul, xb, vb, sb, vdc, Toil, vw) = y
        # --- supply (positive + optional negative sequence), stationary frame
        ang = ws * t + phi0
        vsa = V_hat * xp.cos(ang)
        vsb = V_hat * xp.sin(ang)
        if unb:
            vsa = vsa + unb * V_hat * xp.cos(-ang + phi_u)
            vsb = vsb + unb * V_hat * xp.sin(-ang + phi_u)
        # --- motor
        psi2 = pma * pma + pmb * pmb
        kmag = (1.0 + a_sat * (psi2 / psi_ref2) ** half_p) / Lu
        ima, imb = kmag * pma, kmag * pmb
        ira, irb = (pma - f1a) / L0, (pmb - f1b) / L0
        i12a, i12b = (f1a - f2a) / L1, (f1b - f2b) / L1
        i23a, i23b = (f2a - f3a) / L2, (f2b - f3b) / L2
        ema = Rfe * (isa - ima - ira)
        emb = Rfe * (isb - imb - irb)
        disa = (vsa - Rt * isa - ema) / Lt
        disb = (vsb - Rt * isb - emb) / Lt
        we = pp * wr
        # rotor-frame derivative of node flux = R_k * (net current into the resistor)
        g1a, g1b = R1 * (ira - i12a), R1 * (irb - i12b)
        g2a, g2b = R2 * (i12a - i23a), R2 * (i12b - i23b)
        g3a, g3b = R3 * i23a, R3 * i23b
        df1a, df1b = g1a - we * f1b, g1b + we * f1a
        df2a, df2b = g2a - we * f2b, g2b + we * f2a
        df3a, df3b = g3a - we * f3b, g3b + we * f3a
        te = 1.5 * pp * (pma * irb - pmb * ira)
        tfw = t_fw0 * (fw_b * xp.tanh(wr / 0.5) + (1.0 - fw_b) * wr * abs(wr) / M.W_RATED ** 2)
        # --- shafts
        t1 = k1 * th1 + c1 * (wr - wp)
        t2 = k2 * th2 + c2 * (wt - wg)
        t3 = k3 * th3 + c3 * (wg / ig - wpul)
        # --- fluid coupling
        wref = xp.sqrt(wp * wp + W_EPS * W_EPS)
        sl = (wp - wt) / wref
        vdc_p = vdc * (vdc > 0.0) if xp is np else max(vdc, 0.0)
        fill = f0 + (1.0 - f0) * (1.0 - vdc_p)
        tc = lam(sl, lam_max, s_c, xp) * fill ** n_fill * rdw * wref * wref
        dvdc = -k_dc * abs(wp) * vdc_p / xp.sqrt(vdc_p + 1e-4)
        if cold:
            visc = xp.exp(cold["b_visc"] * (1.0 / (Toil + 273.15) - 1.0 / (cold["t0"] + 273.15)))
            u = wp / W_SYNC_MECH
            tdrag = cold["t_drag"] * visc * u * abs(u) ** (cold["m"] - 1.0)
        else:
            tdrag = 0.0 * wp
        p_slip = tc * (wp - wt)
        dToil = (p_slip + tdrag * wp - h_oil * (Toil - T_amb)) / C_oil
        # --- gearbox: load-proportional loss + drag, smooth sign of the motion
        t3_abs = xp.sqrt(t3 * t3 + 1.0)
        loss_frac = eps_g
        if gear:
            th_sh = gear["ratio_from_pulley"] * apul + gear["phase"]
            pulse = ((1.0 + xp.cos(th_sh)) * 0.5) ** gear["sharp"]
            loss_frac = eps_g + gear["amp"] * pulse
        tgl = (loss_frac * t3_abs / ig + t_gd) * xp.tanh(wg / GEAR_W_EPS)
        # --- pulley / belt
        if ecc:
            rr = rp + ecc["e"] * xp.cos(apul + ecc["phase"])
        else:
            rr = rp
        vsurf = rr * wpul
        if slip:
            vrel = vsurf - vw
            ff = slip["f_cap"] * xp.tanh(vrel / slip["v_c"])
            fb = kb * xb + cb * (vw - vb)
            dvw = (ff - fb) / slip["m_w"]
            dxb = vw - vb
            t_pul_load = rp * ff
        else:
            fb = kb * xb + cb * (vsurf - vb)
            dvw = 0.0 * vw
            dxb = vsurf - vb
            t_pul_load = rr * fb
        sh = f_sh
        if brk:
            u = sb / brk["travel"]
            sh = sh * (1.0 + (brk["ratio"] - 1.0) / (1.0 + u * u))
        if ddn:
            sh = sh * xp.exp(-ddn["rate"] * sb / V_BELT_NOM)
        tv = xp.tanh(vb / V_EPS)
        fshear = sh * tv
        fres = f_rc * tv + c_v * vb
        dvb = (fb - fres - fshear) / mb
        # --- rigid-body equations
        if fixed_speed is not None:
            dwr = 0.0 * wr
        else:
            dwr = (te - tfw - t1) / Jr
        dwp = (t1 - tc - tdrag) / Jp
        dwt = (tc - t2) / Jt
        dwg = (t2 - t3 / ig - tgl) / Jg
        dwpul = (t3 - t_pul_load) / Jpul
        dy = [disa, disb, ema, emb, df1a, df1b, df2a, df2b, df3a, df3b,
              dwr, wr - wp, dwp, dwt, wt - wg, dwg, wg / ig - wpul, dwpul, wpul,
              dxb, dvb, vb, dvdc, dToil, dvw]
        if not full:
            return dy
        vta = vsa - R_src * isa - L_src * disa
        vtb = vsb - R_src * isb - L_src * disb
        sig = dict(
            isa=isa, isb=isb, vta=vta, vtb=vtb, vsa=vsa, vsb=vsb, te=te, tfw=tfw, t1=t1, t2=t2, t3=t3,
            tc=tc, tdrag=tdrag, tgl=tgl, fb=fb, fres=fres, fshear=fshear, fill=fill, slip=sl,
            vsurf=vsurf,
            p_in=1.5 * (vta * isa + vtb * isb),
            p_cu_s=1.5 * Rs * (isa * isa + isb * isb),
            p_fe=1.5 * (ema * ema + emb * emb) / Rfe,
            p_cu_r=1.5 * ((g1a * g1a + g1b * g1b) / R1 + (g2a * g2a + g2b * g2b) / R2
                          + (g3a * g3a + g3b * g3b) / R3),
            p_fw=tfw * wr,
            p_slip=p_slip,
            p_drag=tdrag * wp,
            p_gear=tgl * wg,
            p_damp=c1 * (wr - wp) ** 2 + c2 * (wt - wg) ** 2 + c3 * (wg / ig - wpul) ** 2
            + (cb * (vw - vb) ** 2 if slip else cb * (vsurf - vb) ** 2),
            p_load=(fres + fshear) * vb,
            p_belt_slip=(ff * (vsurf - vw) if slip else 0.0 * vb),
            w_mag=1.5 * (psi2 / (2 * Lu) + a_sat * psi2 ** (half_p + 1) / ((M.P_SAT + 2) * Lu * psi_ref2 ** half_p))
            + 0.75 * (Lss * (isa * isa + isb * isb) + ((pma - f1a) ** 2 + (pmb - f1b) ** 2) / L0
                      + ((f1a - f2a) ** 2 + (f1b - f2b) ** 2) / L1 + ((f2a - f3a) ** 2 + (f2b - f3b) ** 2) / L2),
            w_kin=0.5 * (Jr * wr * wr + Jp * wp * wp + Jt * wt * wt + Jg * wg * wg + Jpul * wpul * wpul
                         + mb * vb * vb + (slip["m_w"] * vw * vw if slip else 0.0)),
            w_spring=0.5 * (k1 * th1 * th1 + k2 * th2 * th2 + k3 * th3 * th3 + kb * xb * xb),
        )
        return dy, sig

    def rhs(t, y):
        return core(t, y.tolist(), math)

    return rhs, core


ATOL = np.array([1e-3, 1e-3, 1e-6, 1e-6] + [1e-6] * 6
                + [1e-5, 1e-9, 1e-5, 1e-5, 1e-9, 1e-5, 1e-10, 1e-6, 1e-6, 1e-8, 1e-7, 1e-6, 1e-8, 1e-5, 1e-7])


def supply_voltage(P, t):
    """Open-circuit source voltage space vector (alpha, beta) at plant time t (array)."""
    V_hat = math.sqrt(2.0 / 3.0) * P["v_ll"]
    ang = M.W_S * t + P["closing_angle"]
    a = V_hat * np.cos(ang)
    b = V_hat * np.sin(ang)
    unb = P.get("unbalance", 0.0)
    if unb:
        a = a + unb * V_hat * np.cos(-ang + P.get("unbalance_angle", 0.0))
        b = b + unb * V_hat * np.sin(-ang + P.get("unbalance_angle", 0.0))
    return a, b


def line_voltage_ab(a, b):
    c, s3 = -0.5, math.sqrt(3.0) / 2.0
    return a - (c * a + s3 * b)


def initial_state(P):
    y0 = np.zeros(N_STATES)
    y0[22] = 1.0
    y0[23] = P["t_amb"] if not P.get("cold_oil") else P["cold_oil"]["t0"]
    if P.get("fixed_speed") is not None:
        y0[10] = P["fixed_speed"]
    return y0


def simulate(P, t_end, t_eval, rtol=1e-6, method="LSODA"):
    """Integrate from switch-on (t=0) to t_end; returns (t, Y[n_states, n_t], solver info)."""
    rhs, _ = make_model(P)
    y0 = initial_state(P)
    sol = solve_ivp(rhs, (0.0, t_end), y0, method=method, t_eval=t_eval, rtol=rtol, atol=ATOL,
                    first_step=1e-6)
    if sol.status != 0:
        raise RuntimeError(f"integration failed: {sol.message}")
    return sol.t, sol.y, dict(nfev=int(sol.nfev), njev=int(sol.njev), nlu=int(sol.nlu))


def signals(P, t, Y):
    """Physical signals at the solution points (vectorised)."""
    _, core = make_model(P)
    _, sig = core(t, [Y[k] for k in range(N_STATES)], np, full=True)
    out = {k: np.broadcast_to(np.asarray(v, dtype=float), t.shape).copy() for k, v in sig.items()}
    out["w_r"], out["v_b"], out["w_pul"], out["T_oil"] = Y[10], Y[20], Y[17], Y[23]
    # instantaneous phase quantities (no zero sequence: 3-wire supply)
    c, s3 = -0.5, math.sqrt(3.0) / 2.0
    out["i_a"] = out["isa"]
    out["i_b"] = c * out["isa"] + s3 * out["isb"]
    out["i_c"] = c * out["isa"] - s3 * out["isb"]
    va = out["vta"]
    vb_ = c * out["vta"] + s3 * out["vtb"]
    vc = c * out["vta"] - s3 * out["vtb"]
    out["v_ab"] = va - vb_
    out["p_abc"] = va * out["i_a"] + vb_ * out["i_b"] + vc * out["i_c"]
    return out
