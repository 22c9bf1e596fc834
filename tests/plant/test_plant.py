"""Quick checks of the plant (run: .venv/bin/python -m pytest -q tests/plant)."""
import math

import numpy as np
import pytest

from plant import instruments as I
from plant import model as D
from plant import motor as M
from plant import suite as S

TYPICAL = M.DataSheet(i_n=147.0, eta=(0.955, 0.956, 0.950), pf=(0.86, 0.83, 0.75), i0=0.30 * 147.0,
                      ilr=7.0, tlr=2.4, tbd=2.8, p_fw=0.006 * 110e3)


@pytest.fixture(scope="session")
def fit_dir(tmp_path_factory):
    return str(tmp_path_factory.mktemp("fits"))


def _within_tolerance(ds, fit):
    """Largest |deviation| / tolerance over the data-sheet items."""
    tol = M.tolerances(ds)
    rep = fit["report"]
    worst = {k: float(np.max(np.abs(np.array(rep[k]) / np.array(tol[k])))) for k in tol}
    return worst


@pytest.mark.parametrize("which", ["typical", "ctrl_loaded_1", "foreign_slip"])
def test_motor_fit_reproduces_datasheet(which, fit_dir):
    # Tolerance: each item within its IEC 60034-1 tolerance band (motor.tolerances: efficiency
    # 15 % of (1-eta), pf (1-pf)/6, I_LR +20 %, T_LR 15 %, T_bd 10 %; I_N 3 %, I_0 10 %). The items of a
    # catalogue sheet are not exactly consistent with any single equivalent circuit (e.g. the
    # half-load pf against I_0), so an exact fit is impossible; a real motor sold against this
    # sheet is only guaranteed to these bands. The load points (P_out) are definitions: 0.1 %.
    ds = TYPICAL if which == "typical" else S.build_case(S.case_index(which))[1]
    fit = M.fit_cached(ds, fit_dir)
    worst = _within_tolerance(ds, fit)
    assert max(worst.values()) <= 1.0, worst
    assert max(abs(x) for x in fit["report"]["p_out_rel"]) < 1e-3
    # independent re-evaluation of the fitted circuit at rated slip
    ss = M.steady_state(fit["params"], 525.0, M.S_RATED, ds.p_fw)
    assert abs(ss["i"][0] / ds.i_n - 1) < 0.03
    assert abs(ss["torque"][0] / M.T_RATED - 1) < 0.02


@pytest.mark.parametrize("slip", [0.02, 0.3])
def test_constant_slip_reaches_steady_state(slip, fit_dir):
    P, ds, *_ = S.case_plant(S.case_index("ctrl_empty_1"), fit_dir)
    P = dict(P, r_src=0.0, l_src=0.0, v_ll=525.0, fixed_speed=(1 - slip) * D.W_SYNC_MECH)
    t_end = 10.0
    t_eval = np.arange(t_end - 0.2, t_end, 1e-4)
    t, Y, _ = D.simulate(P, t_end, t_eval)
    sig = D.signals(P, t, Y)
    i_rms = math.sqrt(np.mean(np.concatenate([sig["i_a"], sig["i_b"], sig["i_c"]]) ** 2))
    te = float(np.mean(sig["te"]))
    ss = M.steady_state(P["motor"], 525.0, slip)
    assert abs(i_rms / ss["i"][0] - 1) < 2e-3, (i_rms, ss["i"][0])
    assert abs(te / ss["torque"][0] - 1) < 2e-3, (te, ss["torque"][0])


def test_energy_balance_over_a_start(fit_dir):
    P, *_ = S.case_plant(S.case_index("ctrl_loaded_1"), fit_dir)
    t_end = 12.0
    t_eval = np.arange(0.0, t_end, 2e-4)
    t, Y, _ = D.simulate(P, t_end, t_eval)
    sig = D.signals(P, t, Y)
    trap = lambda x: float(np.sum(0.5 * (x[1:] + x[:-1]) * np.diff(t)))
    e_in = trap(sig["p_abc"])
    losses = sum(trap(sig[k]) for k in ("p_cu_s", "p_fe", "p_cu_r", "p_fw", "p_slip", "p_drag", "p_gear",
                                        "p_damp", "p_load", "p_belt_slip"))
    stored = sum(sig[k][-1] - sig[k][0] for k in ("w_mag", "w_kin", "w_spring"))
    # tolerance 0.1 % of the input energy: the solver (rtol 1e-6) and the 0.2 ms trapezoid close it
    # to ~1e-5; a missing loss term (the smallest, shaft damping, is ~0.05 %) or a wrong torque
    # sign shows far above
    assert e_in > 1e6
    assert abs(e_in - losses - stored) < 1e-3 * e_in, (e_in, losses, stored)


def _start(name, fit_dir, t_end=30.0):
    P, *_ = S.case_plant(S.case_index(name), fit_dir)
    t_eval = np.arange(t_end - 2.0, t_end, 5e-4)
    t, Y, _ = D.simulate(P, t_end, t_eval)
    sig = D.signals(P, t, Y)
    return math.sqrt(np.mean(sig["i_a"] ** 2)), float(np.mean(sig["v_b"]))


def test_loaded_start_reaches_belt_speed_near_rated_current(fit_dir):
    i_rms, v = _start("ctrl_loaded_1", fit_dir)
    assert 0.65 < v < 0.71, v
    assert 110.0 < i_rms < 165.0, i_rms   # rated current ~147 A; the hopper load is ~0.9 x rated torque


def test_empty_start_runs_near_no_load(fit_dir):
    i_rms, v = _start("ctrl_empty_1", fit_dir)
    assert 0.68 < v < 0.71, v
    assert 40.0 < i_rms < 60.0, i_rms


def test_interval_rms_and_meter_lag():
    dt, n_sub = 5e-4, 40
    t = np.arange(0, 2.0 + dt / 2, dt)
    x = 100 * math.sqrt(2) * np.sin(2 * math.pi * 50 * t + 0.3)
    rms = I.interval_stat(x, dt, n_sub, "rms")
    assert np.max(np.abs(rms - 100.0)) < 1e-6
    mean = I.interval_stat(np.ones_like(t) * 3.0, dt, n_sub, "mean")
    assert np.max(np.abs(mean - 3.0)) < 1e-12
    # RMS detector: after a step the reading follows sqrt(1 - exp(-t/tau))
    tau = 0.5
    det = I.rms_detector(x, dt, n_sub, tau)
    ts = t[n_sub::n_sub]
    expect = 100.0 * np.sqrt(1 - np.exp(-ts / tau))
    assert np.max(np.abs(det - expect)[ts > 0.1]) < 1.0   # ripple of the 100 Hz mean-square term


def test_no_truth_in_recording_files(tmp_path):
    spec = S.build_case(S.case_index("lag_1"))[2]
    txt = S.sidecar_text(spec, "CV014")
    for word in ("lag", "meter_lag", "switch", "tau", "loaded", "empty"):
        assert word not in txt
    names = S.file_names()
    assert sorted(names.values()) == [f"rec_{k:02d}" for k in range(1, len(S.CASES) + 1)]
