"""FeederLoadSurrogate simulated by fmpy: the FMU's shear force is the table it ships
(models/load_surrogate.toml: the site-level placeholder or a DEM-calibrated curve, same schema),
interpolated bilinearly in |speed| and the acceleration it estimates from the speed input.
Expected values are computed here from that file (read independently of the FMU), so the tests
check the physics whichever curve is shipped: the standstill (breakaway) level, the running level
at full speed, the ramp in between, the acceleration estimate and the `scale` parameter."""

import tomllib
import zipfile

import fmpy
import numpy as np

from conftest import ROOT, fmu_or_skip

FULL_SPEED_MPS = 0.7  # CV014 belt speed (reference-data §1)
RAMP_ACCEL_MPS2 = 0.7  # the input ramps 0 → 0.7 m/s over 1 s


def load_table(path):
    t = tomllib.loads(path.read_text())
    return t, np.array(t["speed_mps"], float), np.array(t["accel_mps2"], float), \
        np.array(t["force_kn"], float) * 1e3


def bilinear(speed, accel, force, v, a):
    """Force [N] at |v|, a: linear in speed per acceleration column, then in acceleration;
    constant beyond the axes (the table file's documented layout)."""
    col = np.array([np.interp(abs(v), speed, force[:, j]) for j in range(len(accel))])
    return float(np.interp(a, accel, col))


def test_shipped_table_is_the_one_in_the_fmu(fmu_dir):
    path = fmu_or_skip(fmu_dir, "FeederLoadSurrogate.fmu")
    with zipfile.ZipFile(path) as z:
        shipped = z.read("resources/load_surrogate.toml")
    assert shipped == (ROOT / "models" / "load_surrogate.toml").read_bytes()


def test_table_levels_agree_with_their_metadata():
    """dynamic_shear_kn is the force at full speed; breakaway_factor is the standstill force
    over it (as `feeder calibrate` writes them: 3 decimals in kN, 4 for the factor)."""
    t, speed, accel, force = load_table(ROOT / "models" / "load_surrogate.toml")
    dyn = t["dynamic_shear_kn"] * 1e3
    assert t["label"]
    assert dyn > 0.0
    assert abs(bilinear(speed, accel, force, FULL_SPEED_MPS, 0.0) - dyn) <= 0.5
    f0 = bilinear(speed, accel, force, 0.0, 0.0)
    assert abs(f0 - t["breakaway_factor"] * dyn) <= 1e-4 * dyn + 1.0


def test_surrogate_force_against_speed(fmu_dir):
    path = fmu_or_skip(fmu_dir, "FeederLoadSurrogate.fmu")
    t, speed, accel, force = load_table(ROOT / "models" / "load_surrogate.toml")
    inp = np.array([(0.0, 0.0), (1.0, 0.0), (2.0, FULL_SPEED_MPS), (4.0, FULL_SPEED_MPS)],
                   dtype=[("time", float), ("belt_speed_mps", float)])
    r = fmpy.simulate_fmu(str(path), stop_time=4.0, step_size=1e-2, input=inp,
                          output=["belt_speed_mps", "shear_force_n", "belt_accel_mps2"])
    tt, v, f, a = r["time"], r["belt_speed_mps"], r["shear_force_n"], r["belt_accel_mps2"]
    # every sample: the table at the speed input and the estimated acceleration
    expect = np.array([bilinear(speed, accel, force, vi, ai) for vi, ai in zip(v, a)])
    assert np.allclose(f, expect, rtol=1e-9, atol=1e-6), np.abs(f - expect).max()
    # at rest: the breakaway level, not accelerating (the factor is written with 4 decimals:
    # ± 0.5e-4 of the dynamic level, + 1 N for the kN rounding of the table)
    standstill = tt < 0.95
    assert np.all(v[standstill] == 0.0) and np.all(a[standstill] == 0.0)
    dyn = t["dynamic_shear_kn"] * 1e3
    assert np.allclose(f[standstill], t["breakaway_factor"] * dyn, rtol=0.0,
                       atol=0.5e-4 * dyn + 1.0)
    # running at full speed (acceleration decayed): the dynamic level
    running = tt > 2.5
    assert np.allclose(v[running], FULL_SPEED_MPS, rtol=1e-12)
    assert np.allclose(a[running], 0.0, atol=1e-6)
    assert np.allclose(f[running], t["dynamic_shear_kn"] * 1e3, rtol=1e-9, atol=0.5)
    # during the ramp the estimate follows the input's acceleration (filter τ = 0.02 s)
    ramp = (tt > 1.3) & (tt < 1.9)
    assert np.allclose(a[ramp], RAMP_ACCEL_MPS2, rtol=1e-3), a[ramp]
    # and the force passes through the table's intermediate speeds
    assert v[ramp].min() < 0.35 < v[ramp].max()


def test_surrogate_scale_parameter(fmu_dir):
    path = fmu_or_skip(fmu_dir, "FeederLoadSurrogate.fmu")
    _, speed, accel, force = load_table(ROOT / "models" / "load_surrogate.toml")
    inp = np.array([(0.0, FULL_SPEED_MPS), (1.0, FULL_SPEED_MPS)],
                   dtype=[("time", float), ("belt_speed_mps", float)])
    r = fmpy.simulate_fmu(str(path), stop_time=1.0, step_size=0.1, input=inp,
                          start_values={"scale": 0.5}, output=["shear_force_n"])
    running = bilinear(speed, accel, force, FULL_SPEED_MPS, 0.0)
    assert np.allclose(r["shear_force_n"], 0.5 * running, rtol=1e-9)


def test_fmi3_build_runs_as_the_fmi2_build(fmu_dir):
    """FeederLoadSurrogate_fmi3.fmu: the same variables and, under fmpy's FMI 3.0 master, the
    same trajectory as the FMI 2.0 archive to the last bit (one library, one model)."""
    p2 = fmu_or_skip(fmu_dir, "FeederLoadSurrogate.fmu")
    p3 = fmu_or_skip(fmu_dir, "FeederLoadSurrogate_fmi3.fmu")
    md2, md3 = fmpy.read_model_description(str(p2)), fmpy.read_model_description(str(p3))
    assert md3.fmiVersion == "3.0"
    v2 = {v.name: (v.causality, v.unit) for v in md2.modelVariables}
    v3 = {v.name: (v.causality, v.unit) for v in md3.modelVariables if v.name != "time"}
    assert v2 == v3
    inp = np.array([(0.0, 0.0), (1.0, 0.0), (2.0, FULL_SPEED_MPS), (4.0, FULL_SPEED_MPS)],
                   dtype=[("time", float), ("belt_speed_mps", float)])
    out = ["shear_force_n", "belt_accel_mps2"]
    r2 = fmpy.simulate_fmu(str(p2), stop_time=4.0, step_size=1e-2, input=inp, output=out)
    r3 = fmpy.simulate_fmu(str(p3), stop_time=4.0, step_size=1e-2, input=inp, output=out)
    assert len(r2) == len(r3)
    for name in out:
        assert np.array_equal(r2[name], r3[name]), name
    assert r3["shear_force_n"].max() > 0.0
