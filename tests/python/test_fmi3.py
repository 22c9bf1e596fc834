"""FMI 3.0 interface of FeederDrive_fmi3.fmu through raw ctypes: token check, call order,
bad arguments, the independent variable `time`, reset, FMU state; and fmpy's FMU3Slave."""

import ctypes as C
import math

import pytest
from fmpy import read_model_description, simulate_fmu

from conftest import fmu_or_skip
from fmi3_ctypes import ERROR, OK, Fmu3


@pytest.fixture
def f3(fmu_dir):
    return Fmu3(fmu_or_skip(fmu_dir, "FeederDrive_fmi3.fmu"))


def test_fmi3_call_order_and_arguments(f3):
    L = f3.L
    assert f3.instantiate(b"{wrong}") is None
    assert any("instantiationToken" in m for _, m in f3.messages)
    assert L.fmi3InstantiateModelExchange(b"x", f3.token, f3.res, False, False, None, f3._log) is None
    c = f3.instantiate()
    assert c
    assert f3.step(c, 0.0, 1e-3)[0] == ERROR
    assert L.fmi3EnterInitializationMode(c, False, 0.0, 0.0, False, 0.0) == OK
    assert L.fmi3ExitInitializationMode(c) == OK
    assert L.fmi3EnterEventMode(c) == ERROR  # hasEventMode = false
    assert f3.set(c, belt_shear_force_n=math.nan) == ERROR
    assert f3.set(c, belt_shear_force_n=-1.0) == ERROR  # min 0
    assert f3.set(c, **{"motor.rated_power_w": 1e5}) == ERROR  # fixed after init
    vrs = (C.c_uint32 * 1)(f3.vr["power_w"])
    out = (C.c_double * 2)()
    assert L.fmi3GetFloat64(c, vrs, 1, out, 2) == ERROR  # nValues != nvr
    assert L.fmi3GetFloat32(c, vrs, 1, (C.c_float * 1)(), 1) == ERROR  # no Float32 variables
    assert f3.step(c, 0.0, -1e-3)[0] == ERROR
    st, flags, last = f3.step(c, 0.0, 1e-2)
    assert st == OK and flags == [False, False, False] and abs(last - 1e-2) < 1e-15
    st, (t,) = f3.get(c, "time")
    assert st == OK and abs(t - 1e-2) < 1e-15
    L.fmi3FreeInstance(c)
    assert f3.step(c, 1e-2, 1e-2)[0] == ERROR  # freed: refused


def test_fmi3_reset_and_state(f3):
    L = f3.L
    c = f3.instantiate()

    def init_and_run(n, t0=0.0):
        for k in range(n):
            assert f3.step(c, t0 + k * 1e-2, 1e-2)[0] == OK
        return f3.get(c, "motor_current_rms_a", "motor_speed_rpm")[1]

    assert L.fmi3EnterInitializationMode(c, False, 0.0, 0.0, False, 0.0) == OK
    assert L.fmi3ExitInitializationMode(c) == OK
    first = init_and_run(50)
    s = C.c_void_p()
    assert L.fmi3GetFMUState(c, C.byref(s)) == OK
    later = init_and_run(20, 0.5)
    assert L.fmi3SetFMUState(c, s) == OK
    assert init_and_run(20, 0.5) == later
    assert L.fmi3FreeFMUState(c, C.byref(s)) == OK
    assert L.fmi3Reset(c) == OK
    assert L.fmi3EnterInitializationMode(c, False, 0.0, 0.0, False, 0.0) == OK
    assert L.fmi3ExitInitializationMode(c) == OK
    assert init_and_run(50) == first
    L.fmi3FreeInstance(c)


def test_fmpy_reads_and_simulates_fmi3(fmu_dir):
    path = fmu_or_skip(fmu_dir, "FeederDrive_fmi3.fmu")
    md = read_model_description(str(path))
    assert md.fmiVersion == "3.0"
    r = simulate_fmu(str(path), stop_time=1.0, step_size=1e-3, output=["motor_speed_rpm"])
    # 1 s after a direct-on-line start the motor runs close to synchronous speed (1500 rpm)
    # while the coupling is still filling (the belt is held): within 1 % of it
    assert abs(r["motor_speed_rpm"][-1] - 1500.0) < 15.0


@pytest.mark.parametrize("seed", [1, 2026])
def test_fmi3_random_call_sequences_never_crash(fmu_dir, seed):
    import json
    import subprocess
    import sys
    from pathlib import Path

    here = Path(__file__).resolve().parent
    path = fmu_or_skip(fmu_dir, "FeederDrive_fmi3.fmu")
    r = subprocess.run([sys.executable, str(here / "fmi3_fuzz.py"), str(path), str(seed), "10000"],
                       capture_output=True, text=True, timeout=600, cwd=here)
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stderr[-4000:]}"
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["calls"] >= 10_000
    assert s["counts"]["fmi3DoStep"].get("0", 0) > 50
    assert all("4" not in v for v in s["counts"].values()), s["counts"]
