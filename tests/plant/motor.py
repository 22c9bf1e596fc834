"""Induction motor: deep-bar rotor ladder equivalent circuit, steady state and data-sheet fit.

Per-phase star-equivalent circuit (RMS phasors, ohms at 50 Hz):

    V --R_s--jX_s--+--------------+--- jX_0 --+--------+--- jX_1 --+-------+--- jX_2 --+
                   |              |           |        |           |       |           |
                 jX_m(psi)      R_fe        R_1/s      |         R_2/s     |         R_3/s
                   |              |           |        |           |       |           |
                   +--------------+-----------+--------+-----------+-------+-----------+

Main-flux saturation: X_m(psi) = X_u / (1 + A_SAT * (psi/psi_ref)**P_SAT), psi = peak air-gap flux
linkage (= sqrt(2) |E| / omega), psi_ref = sqrt(2) * (525/sqrt(3)) / omega.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, asdict

import numpy as np
from scipy.optimize import least_squares

F_NOM = 50.0
W_S = 2.0 * math.pi * F_NOM
POLE_PAIRS = 2
V_RATED_LL = 525.0
PSI_REF = math.sqrt(2.0) * (V_RATED_LL / math.sqrt(3.0)) / W_S
A_SAT = 0.40          # at psi_ref the magnetizing inductance is 1/1.4 of its unsaturated value
P_SAT = 6             # even integer: the law is a polynomial in |psi|^2 (smooth in the alpha-beta states)
P_RATED = 110e3
N_RATED = 1490.0
W_RATED = N_RATED * 2 * math.pi / 60
T_RATED = P_RATED / W_RATED
FW_BEARING_SHARE = 0.3  # share of friction & windage that is bearing (Coulomb-like) friction

PARAM_NAMES = ("Rs", "Xs", "Xu", "Rfe", "X0", "R1", "X1", "R2", "X2", "R3")


@dataclass
class DataSheet:
    i_n: float            # rated current at 525 V, A
    eta: tuple            # efficiency at 100/75/50 % load (fractions)
    pf: tuple             # power factor at 100/75/50 % load
    i0: float             # no-load current, A
    ilr: float            # locked-rotor current / I_N
    tlr: float            # locked-rotor torque / T_N
    tbd: float            # breakdown torque / T_N
    p_fw: float           # friction & windage at rated speed, W

    def key(self) -> str:
        d = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}
        s = json.dumps(d, sort_keys=True)
        return hashlib.sha256(s.encode()).hexdigest()[:20]


def t_fw(w_m, p_fw, xp=np):
    """Friction & windage torque (N m) at mechanical speed w_m (rad/s)."""
    t0 = p_fw / W_RATED
    return t0 * (FW_BEARING_SHARE * xp.tanh(w_m / 0.5)
                 + (1.0 - FW_BEARING_SHARE) * w_m * abs(w_m) / W_RATED ** 2)


def ladder_z(p, s):
    """Rotor ladder impedance seen from the air-gap node (ohms), slip s (array, s != 0)."""
    s = np.asarray(s, dtype=float)
    z3 = p["R3"] / s
    z2 = 1.0 / (s / p["R2"] + 1.0 / (1j * p["X2"] + z3))
    z1 = 1.0 / (s / p["R1"] + 1.0 / (1j * p["X1"] + z2))
    return 1j * p["X0"] + z1


def xm_of_psi(xu, psi):
    return xu / (1.0 + A_SAT * (psi / PSI_REF) ** P_SAT)


def steady_state(p, v_ll, s, p_fw=0.0, f=F_NOM, n_iter=30):
    """Steady-state solution at slip s (scalar or array). Returns a dict of arrays."""
    s = np.atleast_1d(np.asarray(s, dtype=float))
    w = 2 * math.pi * f
    k = f / F_NOM
    pk = dict(p)
    for name in ("Xs", "Xu", "X0", "X1", "X2"):
        pk[name] = p[name] * k
    v = v_ll / math.sqrt(3.0)
    zr = ladder_z(pk, s)
    zs = pk["Rs"] + 1j * pk["Xs"]
    e_mag = np.full(s.shape, 0.9 * v)
    for _ in range(n_iter):
        psi = math.sqrt(2.0) * e_mag / w
        xm = xm_of_psi(pk["Xu"] / k, psi) * k
        zm = 1.0 / (1.0 / (1j * xm) + 1.0 / p["Rfe"])
        zp = 1.0 / (1.0 / zm + 1.0 / zr)
        i_s = v / (zs + zp)
        e = i_s * zp
        e_new = np.abs(e)
        if np.max(np.abs(e_new - e_mag)) < 1e-10 * v:
            e_mag = e_new
            break
        e_mag = e_new
    i_r = e / zr
    p_ag = 3.0 * np.real(e * np.conj(i_r))
    w_sm = w / POLE_PAIRS
    torque = p_ag / w_sm
    w_m = w_sm * (1.0 - s)
    p_mech = torque * w_m
    p_out = p_mech - t_fw(w_m, p_fw) * w_m
    s_in = 3.0 * v * np.conj(i_s)
    p_in = np.real(s_in)
    pf = p_in / np.abs(s_in)
    return dict(i=np.abs(i_s), p_in=p_in, pf=pf, torque=torque, p_out=p_out, w_m=w_m,
                eta=p_out / p_in, e=np.abs(e), psi=math.sqrt(2.0) * np.abs(e) / w,
                xm=xm, p_fe=3.0 * np.abs(e) ** 2 / p["Rfe"], i_r=np.abs(i_r))


def breakdown(p, v_ll, p_fw=0.0):
    """Breakdown torque (N m) and its slip."""
    s = np.geomspace(0.005, 0.9, 60)
    t = steady_state(p, v_ll, s, p_fw)["torque"]
    j = int(np.argmax(t))
    lo, hi = s[max(j - 1, 0)], s[min(j + 1, len(s) - 1)]
    for _ in range(4):
        ss = np.linspace(lo, hi, 15)
        tt = steady_state(p, v_ll, ss, p_fw)["torque"]
        j = int(np.argmax(tt))
        lo, hi = ss[max(j - 1, 0)], ss[min(j + 1, len(ss) - 1)]
    return float(tt[j]), float(ss[j])


S_RATED = 1.0 - N_RATED / 1500.0

P0 = dict(Rs=0.035, Xs=0.12, Xu=9.0, Rfe=200.0, X0=0.10, R1=0.12, X1=0.08, R2=0.04, X2=0.10, R3=0.025)
REG_NAMES = ("X0", "R1", "X1", "R2", "X2", "R3")
REG_W = 0.01


def predict(p, ds: DataSheet, s75, s50):
    """Data-sheet quantities predicted by parameter set p (rated voltage)."""
    ss = steady_state(p, V_RATED_LL, np.array([S_RATED, s75, s50]), ds.p_fw)
    s0 = S_RATED * ds.p_fw / P_RATED  # no-load slip: friction & windage only
    nl = steady_state(p, V_RATED_LL, s0, ds.p_fw)
    lr = steady_state(p, V_RATED_LL, 1.0, ds.p_fw)
    tbd, sbd = breakdown(p, V_RATED_LL, ds.p_fw)
    return dict(p_out=ss["p_out"], i_n=float(ss["i"][0]), eta=ss["eta"], pf=ss["pf"],
                i0=float(nl["i"][0]), ilr=float(lr["i"][0]) / ds.i_n,
                tlr=float(lr["torque"][0]) / T_RATED, tbd=tbd / T_RATED, s_bd=sbd)


def _unpack(x):
    p = {n: float(math.exp(v)) for n, v in zip(PARAM_NAMES, x[:10])}
    return p, float(math.exp(x[10])), float(math.exp(x[11]))


def tolerances(ds: DataSheet):
    """Tolerance band of each data-sheet item: IEC 60034-1 tolerances where the standard gives one
    (efficiency 15 % of 1-eta, power factor (1-pf)/6 min 0.02, locked-rotor current 20 %,
    locked-rotor torque 15 %, breakdown torque 10 %); rated current 3 % and no-load current 10 %
    (not toleranced by the standard: chosen)."""
    return {
        "i_n_rel": 0.03,
        "eta_abs": [0.15 * (1.0 - e) for e in ds.eta],
        "pf_abs": [max(0.02, (1.0 - c) / 6.0) for c in ds.pf],
        "i0_rel": 0.10,
        "ilr_rel": 0.20,
        "tlr_rel": 0.15,
        "tbd_rel": 0.10,
    }


def _residuals(x, ds: DataSheet):
    p, s75, s50 = _unpack(x)
    q = predict(p, ds, s75, s50)
    loads = np.array([1.0, 0.75, 0.5])
    tol = tolerances(ds)
    r = []
    r += list((q["p_out"] / (loads * P_RATED) - 1.0) / 1e-3)   # defines the load points
    r.append((q["i_n"] / ds.i_n - 1.0) / tol["i_n_rel"])
    r += list((q["eta"] - np.array(ds.eta)) / np.array(tol["eta_abs"]))
    r += list((q["pf"] - np.array(ds.pf)) / np.array(tol["pf_abs"]))
    r.append((q["i0"] / ds.i0 - 1.0) / tol["i0_rel"])
    r.append((q["ilr"] / ds.ilr - 1.0) / tol["ilr_rel"])
    r.append((q["tlr"] / ds.tlr - 1.0) / tol["tlr_rel"])
    r.append((q["tbd"] / ds.tbd - 1.0) / tol["tbd_rel"])
    for n in REG_NAMES:
        r.append(REG_W * math.log(p[n] / P0[n]))
    return np.array(r)


def fit(ds: DataSheet):
    x0 = np.array([math.log(P0[n]) for n in PARAM_NAMES] + [math.log(0.75 * S_RATED), math.log(0.5 * S_RATED)])
    lo = x0 - np.log(30.0)
    hi = x0 + np.log(30.0)
    res = least_squares(_residuals, x0, args=(ds,), bounds=(lo, hi), x_scale=1.0,
                        xtol=1e-10, ftol=1e-10, gtol=1e-10, max_nfev=300, diff_step=1e-6)
    p, s75, s50 = _unpack(res.x)
    q = predict(p, ds, s75, s50)
    report = fit_report(ds, q)
    return dict(params=p, s75=s75, s50=s50, cost=float(res.cost), report=report)


def fit_report(ds: DataSheet, q):
    """Relative (or absolute, for eta/pf) deviations of the fitted motor from its data sheet."""
    rep = {
        "i_n_rel": q["i_n"] / ds.i_n - 1.0,
        "i0_rel": q["i0"] / ds.i0 - 1.0,
        "ilr_rel": q["ilr"] / ds.ilr - 1.0,
        "tlr_rel": q["tlr"] / ds.tlr - 1.0,
        "tbd_rel": q["tbd"] / ds.tbd - 1.0,
        "p_out_rel": [float(a / b - 1.0) for a, b in zip(q["p_out"], [P_RATED, 0.75 * P_RATED, 0.5 * P_RATED])],
        "eta_abs": [float(a - b) for a, b in zip(q["eta"], ds.eta)],
        "pf_abs": [float(a - b) for a, b in zip(q["pf"], ds.pf)],
    }
    return {k: (float(v) if not isinstance(v, list) else v) for k, v in rep.items()}


def fit_cached(ds: DataSheet, cache_dir: str | None):
    """Fit, or read the fit from cache_dir/motor_<key>.json."""
    if cache_dir:
        path = os.path.join(cache_dir, f"motor_{ds.key()}.json")
        if os.path.exists(path):
            with open(path) as fh:
                return json.load(fh)
    out = fit(ds)
    out["datasheet"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(ds).items()}
    if cache_dir:
        os.makedirs(cache_dir, exist_ok=True)
        tmp = path + f".tmp{os.getpid()}"
        with open(tmp, "w") as fh:
            json.dump(out, fh, indent=1)
        os.replace(tmp, path)
    return out
