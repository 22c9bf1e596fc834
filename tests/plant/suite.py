"""The recording suite: case table, parameter draws, generation of CSV + sidecar + truth."""
from __future__ import annotations

import json
import math
import os
import time

import numpy as np
from scipy.stats import qmc

from . import instruments as I
from . import model as D
from . import motor as M

# the scored suite's seed; 2026, 140013, 241224 and 20261224–20261229 are development suites (the
# method was changed while their results were on screen: docs/validation.md)
BASE_SEED = 20261230
DT_FINE = 0.0005
ALL = ("i_motor_a", "v_line_v", "n_motor_rpm", "v_belt_mps", "p_kw", "f_shear_kn")
CUR = ("i_motor_a",)
CV = ("i_motor_a", "v_line_v")
SCADA = ("i_motor_a", "v_line_v", "p_kw", "v_belt_mps")
L_CARRY = 16.0
L_LOOP = 36.0
GEAR_STAGES = (3.63, 4.45, 5.67)   # bevel + two helical stages, product 91.6 (input -> output)

# name, effects, foreign, mode, rate_hz, columns
_E = "supply_voltage_sag", "coupling_fill_delay", "breakaway_friction", "belt_elasticity", \
     "meter_lag", "hopper_drawdown", "cold_coupling_oil", "motor_magnetizing"
CASES = [
    ("sag_1", ["supply_voltage_sag"], None, "loaded", 50, ALL),
    ("sag_2", ["supply_voltage_sag"], None, "loaded", 50, ALL),
    ("sag_3", ["supply_voltage_sag"], None, "empty", 50, ALL),
    ("fill_1", ["coupling_fill_delay:slow_drain"], None, "loaded", 50, ALL),
    ("fill_2", ["coupling_fill_delay:overfilled"], None, "loaded", 10, CUR),
    ("fill_3", ["coupling_fill_delay:slow_drain"], None, "empty", 50, ALL),
    ("brk_1", ["breakaway_friction"], None, "loaded", 50, ALL),
    ("brk_2", ["breakaway_friction"], None, "loaded", 50, ALL),
    ("brk_3", ["breakaway_friction"], None, "loaded", 10, CV),
    ("elast_1", ["belt_elasticity"], None, "loaded", 50, ALL),
    ("elast_2", ["belt_elasticity"], None, "loaded", 50, ALL),
    ("elast_3", ["belt_elasticity"], None, "empty", 10, CUR),
    ("lag_1", ["meter_lag"], None, "loaded", 50, ALL),
    ("lag_2", ["meter_lag"], None, "empty", 50, ALL),
    ("lag_3", ["meter_lag"], None, "loaded", 50, ALL),
    ("draw_1", ["hopper_drawdown"], None, "loaded", 1, SCADA),
    ("draw_2", ["hopper_drawdown"], None, "loaded", 50, ALL),
    ("draw_3", ["hopper_drawdown"], None, "loaded", 10, CV),
    ("cold_1", ["cold_coupling_oil"], None, "loaded", 50, ALL),
    ("cold_2", ["cold_coupling_oil"], None, "empty", 1, SCADA),
    ("cold_3", ["cold_coupling_oil"], None, "empty", 10, CUR),
    ("mag_1", ["motor_magnetizing:low"], None, "empty", 50, ALL),
    ("mag_2", ["motor_magnetizing:high"], None, "loaded", 1, SCADA),
    ("mag_3", ["motor_magnetizing:high"], None, "empty", 50, ALL),
    ("combo_fill_draw", ["coupling_fill_delay:slow_drain", "hopper_drawdown"], None, "loaded", 50, ALL),
    ("combo_sag_elast", ["supply_voltage_sag", "belt_elasticity"], None, "loaded", 50, ALL),
    ("combo_lag_brk", ["meter_lag", "breakaway_friction"], None, "loaded", 50, ALL),
    ("combo_cold_mag", ["cold_coupling_oil", "motor_magnetizing:low"], None, "empty", 50, ALL),
    ("ctrl_loaded_1", [], None, "loaded", 50, ALL),
    ("ctrl_loaded_2", [], None, "loaded", 50, ALL),
    ("ctrl_loaded_3", [], None, "loaded", 10, CUR),
    ("ctrl_loaded_4", [], None, "loaded", 1, SCADA),
    ("ctrl_empty_1", [], None, "empty", 50, ALL),
    ("ctrl_empty_2", [], None, "empty", 50, ALL),
    ("ctrl_empty_3", [], None, "empty", 10, CV),
    ("ctrl_empty_4", [], None, "empty", 1, SCADA),
    ("foreign_gear", [], "gear_mesh_ripple", "loaded", 50, ALL),
    ("foreign_slip", [], "belt_slip", "loaded", 50, ALL),
    ("foreign_unbalance", [], "phase_unbalance", "empty", 50, ALL),
    ("foreign_eccentric", [], "eccentric_pulley", "loaded", 50, ALL),
]
# clock offsets and dropped samples (by case name)
T_FIRST_1000 = {"sag_2", "fill_3", "brk_1", "elast_2", "draw_2", "mag_1", "combo_sag_elast",
                "ctrl_loaded_2", "ctrl_empty_3", "foreign_slip"}
DROPS = {"brk_2", "lag_3", "ctrl_loaded_1", "ctrl_empty_2", "elast_3", "foreign_gear"}

# Latin hypercube dimensions of the nominal draw: name -> (lo, hi)
NOMINAL = [
    ("j_r", 1.5, 2.2), ("j_p", 1.0, 3.5), ("j_t", 0.5, 1.0), ("j_g", 0.1, 0.5), ("j_pul", 150.0, 300.0),
    ("belt_kg_per_m", 50.0, 70.0), ("load_kg", 15e3, 23e3), ("f_res_u", 0.0, 1.0), ("f_shear", 70e3, 115e3),
    ("v_ll", 505.0, 545.0), ("z_src", 0.005, 0.03), ("x_over_r", 2.0, 5.0), ("ea", 25e6, 35e6),
    ("zeta_belt", 0.05, 0.15), ("fill0", 0.35, 0.7), ("drain_time", 4.0, 12.0), ("fill_exp", 1.6, 2.4),
    ("start_factor", 1.4, 1.8), ("slip_nom", 0.02, 0.05), ("t_amb", 15.0, 35.0),
    ("ds_i_n", 142.0, 152.0), ("ds_i0_ratio", 0.25, 0.35), ("ds_ilr", 6.5, 7.8), ("ds_tlr", 2.0, 2.8),
    ("ds_tbd_u", 0.0, 1.0), ("ds_eta_off", -0.003, 0.003), ("ds_pf_off", -0.01, 0.01),
    ("fw_frac", 0.004, 0.008), ("k1", 0.6e5, 2.0e5), ("k2", 3e4, 8e4), ("k3", 1e7, 3e7),
    ("zeta_shaft", 0.02, 0.05), ("gear_drag", 2.0, 5.0), ("noise_i", 1.0, 1.6), ("switch_delay", 1.0, 6.0),
    ("closing_angle", 0.0, 2 * math.pi),
]
F_RES_LOADED = (35e3, 56e3)
F_RES_EMPTY = (12e3, 30e3)


def _u(rng, lo, hi):
    return float(lo + (hi - lo) * rng.random())


def _red(a, b):
    return a * b / (a + b)


def file_names():
    rng = np.random.default_rng(BASE_SEED + 7)
    perm = rng.permutation(len(CASES))
    return {CASES[i][0]: f"rec_{k + 1:02d}" for k, i in enumerate(perm)}


def _strength_strata():
    """For each catalogue effect, a random assignment of the strata (low/mid/high third) to its
    single-effect cases, in case order."""
    rng = np.random.default_rng(BASE_SEED + 3)
    strata = {}
    for e in _E:
        strata[e] = list(rng.permutation(3))
    return strata


def nominal_draws():
    lhs = qmc.LatinHypercube(d=len(NOMINAL), rng=np.random.default_rng(BASE_SEED))
    u = lhs.random(len(CASES))
    rows = []
    for k in range(len(CASES)):
        rows.append({name: float(lo + (hi - lo) * u[k, j]) for j, (name, lo, hi) in enumerate(NOMINAL)})
    return rows


def datasheet(nom):
    i_n = nom["ds_i_n"]
    i0r = nom["ds_i0_ratio"]
    eta = tuple(round(e + nom["ds_eta_off"], 6) for e in (0.955, 0.956, 0.950))
    # partial-load power factor correlates with the magnetizing current (lower I0 -> higher pf)
    pf = tuple(round(p + nom["ds_pf_off"] - c * (i0r - 0.30), 6) for p, c in zip((0.86, 0.83, 0.75), (0.0, 0.3, 0.6)))
    # breakdown torque correlates with the locked-rotor current (both ~ 1/leakage reactance):
    # T_bd/T_N = I_LR/I_N * (0.36..0.42), kept inside the catalogue range 2.5..3.2
    tbd = min(3.2, max(2.5, nom["ds_ilr"] * (0.36 + 0.06 * nom["ds_tbd_u"])))
    return M.DataSheet(i_n=round(i_n, 4), eta=eta, pf=pf, i0=round(i0r * i_n, 4), ilr=round(nom["ds_ilr"], 4),
                       tlr=round(nom["ds_tlr"], 4), tbd=round(tbd, 4),
                       p_fw=round(nom["fw_frac"] * M.P_RATED, 3))


def coupling_max_drive_force(P):
    """Belt force the coupling can deliver at full fill, stall, motor near 1485 rpm."""
    w = 1485 * math.pi / 30
    t = P["lam_max"] * D.RHO_OIL * D.D_COUPLING ** 5 * w * w
    return t * D.GEAR_RATIO / (1 + P["gear_loss_frac"]) / D.R_PULLEY


def build_case(idx, without=None):
    """Plant parameters P, the truth record and the recording spec of case number idx.

    `without` names one hidden effect to leave out of P (every random draw stays the same), for
    the effect's signal in `effect_signal`."""
    name, effects, foreign, mode, rate, columns = CASES[idx]
    nom = nominal_draws()[idx]
    strata = _strength_strata()
    rng = np.random.default_rng(BASE_SEED + 1000 + idx)  # effect strengths, clock, drops
    loaded = mode == "loaded"
    ds = datasheet(nom)
    ig = D.GEAR_RATIO
    P = {}
    z, xr = nom["z_src"], nom["x_over_r"]
    P["r_src"] = z / math.sqrt(1 + xr * xr)
    P["l_src"] = P["r_src"] * xr / M.W_S
    P["v_ll"] = nom["v_ll"]
    P["closing_angle"] = nom["closing_angle"]
    P["p_fw"] = ds.p_fw
    for k in ("j_r", "j_p", "j_t", "j_g", "j_pul", "k1", "k2", "k3"):
        P[k] = nom[k]
    zs = nom["zeta_shaft"]
    P["c1"] = 2 * zs * math.sqrt(P["k1"] * _red(P["j_r"], P["j_p"]))
    P["c2"] = 2 * zs * math.sqrt(P["k2"] * _red(P["j_t"], P["j_g"] + P["j_pul"] / ig ** 2))
    P["c3"] = 2 * zs * math.sqrt(P["k3"] * _red(P["j_g"] * ig ** 2, P["j_pul"]))
    P["gear_loss_frac"] = 0.03 / 0.97
    P["gear_drag"] = nom["gear_drag"]
    m_load = nom["load_kg"] if loaded else 0.0
    P["m_belt_mass"] = nom["belt_kg_per_m"] * L_LOOP + m_load
    lo, hi = F_RES_LOADED if loaded else F_RES_EMPTY
    f_res = lo + (hi - lo) * nom["f_res_u"]
    P["f_res"] = f_res
    P["f_res_coulomb"] = 0.9 * f_res
    P["c_res_visc"] = 0.1 * f_res / D.V_BELT_NOM
    P["f_shear"] = nom["f_shear"] if loaded else 0.0
    P["m_load"] = m_load
    k_b, zeta_b = nom["ea"] / L_CARRY, nom["zeta_belt"]
    ks = nom["start_factor"]
    P["lam_max"] = ks * 1.2e-3
    P["lam_sc"] = nom["slip_nom"] * math.sqrt(ks * ks - 1)
    P["fill0"], P["fill_exp"], P["drain_time"] = nom["fill0"], nom["fill_exp"], nom["drain_time"]
    P["oil_heat_cap"], P["oil_cooling"], P["t_amb"] = 65e3, 110.0, nom["t_amb"]
    duration = 35.0
    meter_tau = None
    hidden = []

    def strat(e):
        # stratified coordinate for single-effect cases, uniform otherwise
        if len(effects) == 1 and foreign is None:
            same = [i for i, c in enumerate(CASES) if len(c[1]) == 1 and c[1][0].split(":")[0] == e and c[2] is None]
            k = same.index(idx)
            return (strata[e][k] + rng.random()) / 3.0
        return rng.random()

    for eff in effects:
        e, _, variant = eff.partition(":")
        s = strat(e)
        saved = (dict(P), k_b, zeta_b, meter_tau)
        if e == "supply_voltage_sag":
            zz = 0.05 + 0.07 * s
            xr2 = _u(rng, 1.5, 3.0)
            P["r_src"] = zz / math.sqrt(1 + xr2 * xr2)
            P["l_src"] = P["r_src"] * xr2 / M.W_S
            hidden.append({"name": e, "params": {"z_src_ohm": zz, "x_over_r": xr2}})
        elif e == "coupling_fill_delay":
            if variant == "slow_drain":
                fac = 3.0 + 2.0 * s
                P["drain_time"] = nom["drain_time"] * fac
                hidden.append({"name": e, "params": {"variant": "slow_drain", "drain_factor": fac,
                                                     "drain_time_s": P["drain_time"]}})
                duration = max(duration, round(nom["switch_delay"] + 0.85 * P["drain_time"] + 14.0))
            else:
                f0 = 0.25 - 0.10 * s
                P["fill0"] = f0
                hidden.append({"name": e, "params": {"variant": "overfilled_delay_chamber", "fill0": f0}})
        elif e == "breakaway_friction":
            ratio = 1.3 + 0.5 * s
            # the coupling must still be able to break the belt away (else the start fails)
            r_max = (0.92 * coupling_max_drive_force(P) - f_res) / P["f_shear"]
            ratio = min(ratio, r_max)
            travel = _u(rng, 0.05, 0.6)
            P["breakaway"] = {"ratio": ratio, "travel": travel}
            hidden.append({"name": e, "params": {"static_over_dynamic": ratio, "travel_scale_m": travel,
                                                 "decay": "1/(1+(s/travel)^2)"}})
        elif e == "belt_elasticity":
            k_b = 2.5e5 + 3.5e5 * s
            zeta_b = _u(rng, 0.02, 0.06)
            hidden.append({"name": e, "params": {"k_belt_n_per_m": k_b, "zeta": zeta_b}})
        elif e == "meter_lag":
            meter_tau = 0.3 + 0.9 * s
            hidden.append({"name": e, "params": {"tau_s": meter_tau}})
        elif e == "hopper_drawdown":
            rate_dd = 0.004 + 0.008 * s
            P["drawdown"] = {"rate": rate_dd}
            duration = max(duration, float(round(_u(rng, 60.0, 120.0))))
            hidden.append({"name": e, "params": {"rate_per_s_full_speed": rate_dd,
                                                 "law": "exp(-rate*travel/0.7 m/s)"}})
        elif e == "cold_coupling_oil":
            frac = 0.04 + 0.08 * s
            t0 = _u(rng, -10.0, 5.0)
            m_exp = _u(rng, 1.5, 2.0)
            P["cold_oil"] = {"t_drag": frac * M.T_RATED, "m": m_exp, "t0": t0, "b_visc": 4800.0}
            P["t_amb"] = t0
            duration = max(duration, 60.0)
            hidden.append({"name": e, "params": {"drag_frac_of_rated_torque": frac, "speed_exponent": m_exp,
                                                 "oil_start_temp_c": t0, "ambient_c": t0,
                                                 "andrade_b_k": 4800.0}})
        elif e == "motor_magnetizing":
            sc = (0.65 + 0.13 * s) if variant == "low" else (1.3 + 0.2 * s)
            P["lm_scale"] = sc
            hidden.append({"name": e, "params": {"lm_scale": sc}})
        else:
            raise ValueError(e)
        if e == without:
            P, k_b, zeta_b, meter_tau = saved
    fr = None
    if foreign == "gear_mesh_ripple":
        amp = _u(rng, 0.03, 0.08)
        stage = int(rng.integers(1, 3))      # 1: first intermediate shaft, 2: second
        ratio_from_pulley = float(np.prod(GEAR_STAGES[stage:]))
        sharp = int(rng.integers(2, 5))
        P["gear_ripple"] = {"amp": amp, "ratio_from_pulley": ratio_from_pulley, "sharp": sharp,
                            "phase": _u(rng, 0, 2 * math.pi)}
        f_sh = 1493.0 / 60.0 / float(np.prod(GEAR_STAGES[:stage]))
        fr = {"name": foreign, "params": {"amp_frac_of_transmitted_torque": amp, "shaft": f"intermediate_{stage}",
                                           "shaft_hz_at_1493rpm": f_sh, "pulse": f"((1+cos)/2)^{sharp}"}}
    elif foreign == "belt_slip":
        kappa = _u(rng, 1.03, 1.06)
        mu = _u(rng, 0.25, 0.35)
        wrap = math.radians(200.0)
        f_run = f_res + P["f_shear"]
        f_cap = kappa * f_run
        t_slack = f_cap / (math.exp(mu * wrap) - 1.0)
        m_w = 2.5 * nom["belt_kg_per_m"]
        P["m_belt_mass"] -= m_w
        P["belt_slip"] = {"f_cap": f_cap, "v_c": 0.003, "m_w": m_w}
        fr = {"name": foreign, "params": {"friction_capacity_n": f_cap, "capacity_over_running_force": kappa,
                                           "mu": mu, "wrap_deg": 200.0, "slack_side_tension_n": t_slack,
                                           "creep_speed_scale_mps": 0.003}}
    elif foreign == "phase_unbalance":
        un = _u(rng, 0.02, 0.04)
        P["unbalance"] = un
        P["unbalance_angle"] = _u(rng, 0, 2 * math.pi)
        fr = {"name": foreign, "params": {"negative_sequence_frac": un, "angle_rad": P["unbalance_angle"]}}
    elif foreign == "eccentric_pulley":
        e_m = _u(rng, 0.006, 0.012)
        P["eccentric"] = {"e": e_m, "phase": _u(rng, 0, 2 * math.pi)}
        fr = {"name": foreign, "params": {"eccentricity_m": e_m, "once_per_rev_hz": 16.31 / 60}}
    P["k_belt"] = k_b
    m_drive = (P["j_pul"] + (P["j_g"] + P["j_t"]) * ig ** 2) / D.R_PULLEY ** 2
    P["c_belt"] = 2 * zeta_b * math.sqrt(k_b * _red(P["m_belt_mass"], m_drive))
    P["zeta_belt"] = zeta_b
    # recorder clock
    t_first = 1000.0 if name in T_FIRST_1000 else 0.0
    t_on = t_first + round(nom["switch_delay"], 3)
    noise = dict(I.NOISE)
    noise["i_motor_a"] = round(nom["noise_i"], 3)
    noise = {c: noise[c] for c in columns}
    spec = dict(name=name, file=file_names()[name], rate_hz=rate, columns=list(columns), duration_s=duration,
                t_first=t_first, switch_on_s=t_on, drop=name in DROPS and rate > 1, meter_tau=meter_tau,
                noise=noise, mode=mode, seed=BASE_SEED + 1000 + idx)
    truth = dict(file=spec["file"] + ".csv", case=name, hidden_effects=hidden, foreign=fr, mode=mode,
                 switch_on_s=t_on, rate_hz=rate, columns=list(columns), noise=noise, duration_s=duration,
                 first_sample_s=t_first, dropped_samples=spec["drop"],
                 nominal_draw=nom, datasheet={k: (list(v) if isinstance(v, tuple) else v)
                                              for k, v in ds.__dict__.items()},
                 plant={k: v for k, v in P.items() if not isinstance(v, dict)})
    return P, ds, spec, truth


DEVICE = {
    50: "CV01x drive commissioning recorder: clamp-on current L1, voltage L1-L2, power analyser, "
        "motor tacho, belt speed wheel, skirt-plate load cells",
    10: "portable logger on the CV01x MCC feeder (clamp-on current L1{v})",
    1: "plant historian export, CV01x drive tags, 1 s values",
}


def sidecar_text(spec, feeder):
    rate = spec["rate_hz"]
    dev = DEVICE[rate].replace("CV01x", feeder)
    if rate == 10:
        dev = dev.format(v=", voltage L1-L2" if "v_line_v" in spec["columns"] else "")
    avg = "mean" if rate == 1 else "rms"
    return f'device = "{dev}"\naveraging = "{avg}"\nwindow_s = {1.0 / rate:g}\n'


def case_plant(idx, cache_dir=None):
    """Plant parameters of case idx including the fitted motor (fit cached in cache_dir)."""
    P, ds, spec, truth = build_case(idx)
    fit = M.fit_cached(ds, cache_dir)
    P["motor"] = fit["params"]
    return P, ds, spec, truth, fit


def _fine_signals(P, spec):
    """Simulate the plant on the recorder's fine grid: (fine signals by column, t_sim, S, info)."""
    rate = spec["rate_hz"]
    dlt = 1.0 / rate
    n_sub = int(round(dlt / DT_FINE))
    n_samp = int(round(spec["duration_s"] * rate)) + 1
    j = np.arange(n_samp * n_sub + 1)
    tau = (j * DT_FINE) - (spec["switch_on_s"] - spec["t_first"] + dlt)
    post = tau >= 0.0
    t_eval = tau[post]
    t_sim, Y, info = D.simulate(P, float(t_eval[-1]), t_eval)
    S = D.signals(P, t_sim, Y)
    n = len(tau)
    fine = {c: np.zeros(n) for c in ALL}
    va, vb = D.supply_voltage(P, tau[~post])
    fine["v_line_v"][~post] = D.line_voltage_ab(va, vb)
    fine["v_line_v"][post] = S["v_ab"]
    fine["i_motor_a"][post] = S["i_a"]
    fine["n_motor_rpm"][post] = S["w_r"] * 30.0 / math.pi
    fine["v_belt_mps"][post] = S["v_b"]
    fine["p_kw"][post] = S["p_abc"] / 1e3
    fine["f_shear_kn"][post] = S["fshear"] / 1e3
    return fine, n_sub, n_samp, dlt, t_sim, S, info


# Oracle detection limit used by `effect_signal`: a likelihood-ratio test of one known effect
# shape against white noise, everything else known, has noncentrality lambda = signal chi2;
# a 3 sigma one-sided test (alpha 0.13 %) detects it with 90 % power when
# lambda >= (3 + 1.28)^2 = 18.3.
ORACLE_LAMBDA = (3.0 + 1.2816) ** 2


def effect_signal(idx, cache_dir=None):
    """Each hidden effect's signal in the recording of case idx: the recorded channels simulated
    noise-free with all effects and with that one left out, the squared difference summed over
    samples in units of each channel's noise variance (the noncentrality of an oracle test)."""
    P, ds, spec, truth = build_case(idx)
    fit = M.fit_cached(ds, cache_dir)
    zero = {c: 0.0 for c in spec["columns"]}

    def clean(P, spec):
        P = dict(P, motor=fit["params"])
        fine, n_sub, _, _, _, _, _ = _fine_signals(P, spec)
        return I.measure(fine, DT_FINE, n_sub, spec["columns"], None, zero, spec["meter_tau"],
                         quantise=False)

    full = clean(P, spec)
    out = {}
    for h in truth["hidden_effects"]:
        P0, _, spec0, _ = build_case(idx, without=h["name"])
        spec0 = dict(spec0, duration_s=spec["duration_s"])
        base = clean(P0, spec0)
        per = {c: float(np.sum(((full[c] - base[c]) / spec["noise"][c]) ** 2)) for c in spec["columns"]}
        out[h["name"]] = {"signal_chi2": sum(per.values()), "per_column": per,
                          "oracle_detectable": sum(per.values()) >= ORACLE_LAMBDA}
    return {"file": spec["file"] + ".csv", "case": spec["name"], "effects": out}


def generate_case(idx, outdir):
    t_start = time.time()
    P, ds, spec, truth, fit = case_plant(idx, os.path.join(outdir, ".fitcache"))
    fine, n_sub, n_samp, dlt, t_sim, S, info = _fine_signals(P, spec)
    rng = np.random.default_rng(spec["seed"] + 500)
    data = I.measure(fine, DT_FINE, n_sub, spec["columns"], rng, spec["noise"], spec["meter_tau"])
    t_samp = spec["t_first"] + np.arange(n_samp) * dlt
    keep = np.ones(n_samp, dtype=bool)
    if spec["drop"]:
        nd = int(round(0.005 * n_samp))
        drop = rng.choice(np.arange(1, n_samp - 1), size=nd, replace=False)
        keep[drop] = False
    data = {c: v[keep] for c, v in data.items()}
    base = os.path.join(outdir, spec["file"])
    I.write_csv(base + ".csv", t_samp[keep], data, spec["columns"])
    feeder = "CV013" if (spec["seed"] % 2) else "CV014"
    with open(base + ".toml", "w") as fh:
        fh.write(sidecar_text(spec, feeder))
    # summary of the physics for the truth file (not written to the recording)
    tail = t_sim > t_sim[-1] - 2.0
    ia = S["i_a"]
    summ = dict(
        final_i_rms_a=float(np.sqrt(np.mean(ia[tail] ** 2))),
        final_belt_mps=float(np.mean(S["v_b"][tail])),
        final_motor_rpm=float(np.mean(S["w_r"][tail]) * 30 / math.pi),
        final_p_kw=float(np.mean(S["p_abc"][tail]) / 1e3),
        final_oil_c=float(S["T_oil"][-1]),
        max_pulley_surface_minus_belt_mps=float(np.max(S["vsurf"] - S["v_b"])),
    )
    truth.update(motor_fit={"params": fit["params"], "report": fit["report"], "cost": fit["cost"],
                            "tolerance": M.tolerances(ds)},
                 summary=summ, solver=info, runtime_s=round(time.time() - t_start, 2))
    return truth


def case_index(name_or_file):
    names = file_names()
    for i, c in enumerate(CASES):
        if name_or_file in (c[0], names[c[0]], names[c[0]] + ".csv"):
            return i
    raise KeyError(name_or_file)


def _fmt_params(params, keys):
    out = []
    for k in keys:
        v = params[k]
        out.append(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}")
    return ",".join(out)


# the parameters shown by `list` for each effect
LIST_KEYS = {
    "supply_voltage_sag": ("z_src_ohm", "x_over_r"), "coupling_fill_delay": ("variant",),
    "breakaway_friction": ("static_over_dynamic", "travel_scale_m"), "belt_elasticity": ("k_belt_n_per_m", "zeta"),
    "meter_lag": ("tau_s",), "hopper_drawdown": ("rate_per_s_full_speed",),
    "cold_coupling_oil": ("drag_frac_of_rated_torque", "oil_start_temp_c"), "motor_magnetizing": ("lm_scale",),
    "gear_mesh_ripple": ("amp_frac_of_transmitted_torque", "shaft_hz_at_1493rpm"),
    "belt_slip": ("capacity_over_running_force",), "phase_unbalance": ("negative_sequence_frac",),
    "eccentric_pulley": ("eccentricity_m",),
}


def truth_label(truth, with_params=False):
    items = list(truth["hidden_effects"])
    if truth["foreign"]:
        items.append(dict(truth["foreign"], name="FOREIGN " + truth["foreign"]["name"]))
    parts = []
    for h in items:
        base = h["name"].replace("FOREIGN ", "")
        extra = h["params"]
        if base == "coupling_fill_delay":
            keys = ("variant", "drain_factor") if extra["variant"] == "slow_drain" else ("variant", "fill0")
        else:
            keys = LIST_KEYS[base]
        parts.append(h["name"] + (f"({_fmt_params(extra, keys)})" if with_params else ""))
    return " + ".join(parts) if parts else "control"


def list_cases():
    rows = []
    for i in range(len(CASES)):
        _, _, spec, truth = build_case(i)
        cols = "all" if tuple(spec["columns"]) == ALL else ",".join(spec["columns"])
        rows.append((spec["file"], spec["name"], truth_label(truth, True), spec["mode"],
                     f'{spec["rate_hz"]} Hz', f'{spec["duration_s"]:g} s', cols))
    rows.sort()
    w = [max(len(r[k]) for r in rows) for k in range(7)]
    hdr = ("file", "case", "hidden truth", "mode", "rate", "length", "columns")
    w = [max(a, len(b)) for a, b in zip(w, hdr)]
    lines = ["  ".join(h.ljust(x) for h, x in zip(hdr, w))]
    for r in rows:
        lines.append("  ".join(v.ljust(x) for v, x in zip(r, w)))
    return "\n".join(lines)


def _map(worker, tasks, jobs):
    """worker over tasks, in `jobs` forked processes (results as they finish) or in this one."""
    if jobs > 1 and len(tasks) > 1:
        import multiprocessing as mp
        with mp.get_context("fork").Pool(jobs) as pool:
            yield from pool.imap_unordered(worker, tasks)
    else:
        for a in tasks:
            yield worker(a)


def _worker(args):
    idx, outdir = args
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    return generate_case(idx, outdir)


def generate(outdir, only=None, jobs=2):
    os.makedirs(outdir, exist_ok=True)
    idxs = sorted({case_index(n) for n in only}) if only else list(range(len(CASES)))
    tasks = [(i, outdir) for i in idxs]
    # longest first, for a balanced pool
    tasks.sort(key=lambda a: -build_case(a[0])[2]["duration_s"])
    results = []
    for r in _map(_worker, tasks, jobs):
        print(f'{r["file"]:>11}  {r["case"]:<18} {r["runtime_s"]:6.1f} s', flush=True)
        results.append(r)
    path = os.path.join(outdir, "truth.json")
    truth = {}
    if os.path.exists(path):
        with open(path) as fh:
            truth = {t["file"]: t for t in json.load(fh)["cases"]}
    for r in results:
        truth[r["file"]] = r
    worst = []
    for r in results:
        tol, rep = r["motor_fit"]["tolerance"], r["motor_fit"]["report"]
        worst.append(max(float(np.max(np.abs(np.array(rep[k]) / np.array(tol[k])))) for k in tol))
    if worst:
        print(f"motor fits: largest data-sheet deviation / IEC tolerance = {max(worst):.2f} "
              f"(median {float(np.median(worst)):.2f}) over {len(worst)} fit(s)")
    with open(path, "w") as fh:
        json.dump({"generator": "tests/plant", "base_seed": BASE_SEED,
                   "cases": [truth[k] for k in sorted(truth)]}, fh, indent=1)
    return results


def _signal_worker(args):
    idx, outdir = args
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    return effect_signal(idx, os.path.join(outdir, ".fitcache"))


def signals(outdir, only=None, jobs=2):
    """effect_signal for every case with a hidden effect; written to OUTDIR/signal.json."""
    os.makedirs(outdir, exist_ok=True)
    idxs = sorted({case_index(n) for n in only}) if only else \
        [i for i, c in enumerate(CASES) if c[1]]
    tasks = [(i, outdir) for i in idxs]
    results = list(_map(_signal_worker, tasks, jobs))
    for r in sorted(results, key=lambda r: r["case"]):
        for name, e in r["effects"].items():
            print(f'{r["case"]:<18} {name:<22} signal chi2 {e["signal_chi2"]:10.1f}  '
                  f'{"detectable" if e["oracle_detectable"] else "below the oracle limit"}', flush=True)
    path = os.path.join(outdir, "signal.json")
    old = {}
    if os.path.exists(path):
        with open(path) as fh:
            old = {r["file"]: r for r in json.load(fh)["cases"]}
    for r in results:
        old[r["file"]] = r
    tmp = path + ".part"
    with open(tmp, "w") as fh:
        json.dump({"base_seed": BASE_SEED, "oracle_lambda": ORACLE_LAMBDA,
                   "cases": [old[k] for k in sorted(old)]}, fh, indent=1)
    os.replace(tmp, path)
    return results
