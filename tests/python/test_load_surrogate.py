"""FeederLoadSurrogate simulated by fmpy: breakaway at standstill, site level when running.
Expected values from SPEC.md §4 (90.89 kN site shear) and the breakaway factor documented in
models/load_surrogate.toml."""

import tomllib

import numpy as np
import fmpy

from conftest import ROOT, fmu_or_skip

SITE_SHEAR_N = 90.89e3


def test_surrogate_force_against_speed(fmu_dir):
    path = fmu_or_skip(fmu_dir, "FeederLoadSurrogate.fmu")
    table = tomllib.loads((ROOT / "models" / "load_surrogate.toml").read_text())
    k = table["breakaway_factor"]
    assert "placeholder" in table["label"]
    inp = np.array([(0.0, 0.0), (1.0, 0.0), (2.0, 0.7), (4.0, 0.7)],
                   dtype=[("time", float), ("belt_speed_mps", float)])
    r = fmpy.simulate_fmu(str(path), stop_time=4.0, step_size=1e-2, input=inp,
                          output=["shear_force_n", "belt_accel_mps2"])
    t, f, a = r["time"], r["shear_force_n"], r["belt_accel_mps2"]
    standstill = t < 0.95
    running = t > 2.5
    assert np.allclose(f[standstill], k * SITE_SHEAR_N, rtol=1e-9)
    assert np.allclose(f[running], SITE_SHEAR_N, rtol=1e-9)
    ramp = (t > 1.3) & (t < 1.9)
    assert np.allclose(a[ramp], 0.7, rtol=1e-3), a[ramp]


def test_surrogate_scale_parameter(fmu_dir):
    path = fmu_or_skip(fmu_dir, "FeederLoadSurrogate.fmu")
    inp = np.array([(0.0, 0.7), (1.0, 0.7)], dtype=[("time", float), ("belt_speed_mps", float)])
    r = fmpy.simulate_fmu(str(path), stop_time=1.0, step_size=0.1, input=inp,
                          start_values={"scale": 0.5}, output=["shear_force_n"])
    assert np.allclose(r["shear_force_n"], 0.5 * SITE_SHEAR_N, rtol=1e-9)
