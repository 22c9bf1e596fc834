"""fmpy as the co-simulation master of FeederDrive.fmu + FeederLoadSurrogate.fmu
(tests/python/cosim.py). Physics checks, independent of the code: at running speed the
surrogate gives the site shear, so the running current equals that of the drive alone under
a constant 90.89 kN; the breakaway level (1.25 × at standstill) holds the belt longer."""

import numpy as np
import fmpy

from conftest import fmu_or_skip
from cosim import run_cosim

T_END = 8.0


def breakaway_time(t, v, v_min=1e-3):
    moving = np.nonzero(v > v_min)[0]
    return t[moving[0]] if len(moving) else np.inf


def test_fmpy_master_drive_plus_surrogate(fmu_dir):
    fmu_or_skip(fmu_dir, "FeederDrive.fmu")
    fmu_or_skip(fmu_dir, "FeederLoadSurrogate.fmu")
    co = run_cosim(fmu_dir, t_end=T_END, h=1e-3)
    const = fmpy.simulate_fmu(str(fmu_dir / "FeederDrive.fmu"), stop_time=T_END, step_size=1e-3,
                              output=["motor_current_rms_a", "belt_speed_mps"])
    # the exchange happened: standstill at the breakaway level, running at the site level
    assert np.isclose(co["f_shear_n"][0], 1.25 * 90.89e3, rtol=1e-9)
    assert np.isclose(co["f_shear_n"][-1], 90.89e3, rtol=1e-9)
    # running current (last second) equal to the constant-shear run's
    last = co["t"] > T_END - 1.0
    last_c = const["time"] > T_END - 1.0
    i_co, i_c = co["i_a"][last].mean(), const["motor_current_rms_a"][last_c].mean()
    assert abs(i_co - i_c) < 0.005 * i_c, (i_co, i_c)
    # the higher static force delays the breakaway
    tb_co = breakaway_time(co["t"], co["v_mps"])
    tb_c = breakaway_time(const["time"], const["belt_speed_mps"])
    assert tb_c < tb_co < T_END, (tb_c, tb_co)
    assert co["v_mps"][-1] > 0.6


def test_fmpy_master_reproduces_feeder_startup(fmu_dir, tmp_path):
    """Issue 6/7: the same co-simulation with fmpy as master agrees with the Rust master
    (`feeder startup --fidelity surrogate --drive fmu`, same FMUs, same 2 ms macro step)
    within 1 % on the current trace."""
    import csv
    import os
    import subprocess

    from conftest import ROOT

    exe = [os.environ["FEEDER_BIN"]] if os.environ.get("FEEDER_BIN") else [
        "cargo", "run", "--release", "--quiet", "--"]
    r = subprocess.run(
        exe + ["startup", "--fidelity", "surrogate", "--drive", "fmu", "--fmu-dir", str(fmu_dir),
               "--macro-step", "0.002", "--t-end", str(T_END), "--t-end-empty", "3",
               "--out", str(tmp_path)],
        cwd=ROOT, capture_output=True, text=True,
    )
    assert r.returncode == 0, f"feeder startup failed:\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
    with open(tmp_path / "startup.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(x["t_s"]) for x in rows])
    i_rust = np.array([float(x["i_motor_a"]) for x in rows])
    co = run_cosim(fmu_dir, t_end=T_END, h=2e-3)
    i_py = np.interp(t, co["t"], co["i_a"])
    m = t >= 0.02
    rel = np.abs(i_py[m] - i_rust[m]) / np.maximum(i_rust[m], 1.0)
    assert rel.max() <= 0.01, f"max deviation {rel.max():.3%} at t = {t[m][rel.argmax()]:.3f} s"
    assert i_rust.max() > 4 * 147.0  # a real DOL start, not two traces of zeros
