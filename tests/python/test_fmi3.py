"""FMI 3.0 interface of FeederDrive_fmi3.fmu through raw ctypes: token check, call order,
bad arguments, the independent variable `time`, reset, FMU state; and fmpy's FMU3Slave."""

import ctypes as C
import math
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description, simulate_fmu

from conftest import fmu_or_skip

OK, ERROR = 0, 3
Log = C.CFUNCTYPE(None, C.c_void_p, C.c_int, C.c_char_p, C.c_char_p)


class Fmu3:
    def __init__(self, path):
        d = Path(tempfile.mkdtemp(prefix="fmu3_"))
        with zipfile.ZipFile(path) as z:
            z.extractall(d)
        root = ET.parse(d / "modelDescription.xml").getroot()
        self.token = root.get("instantiationToken").encode()
        self.vr = {v.get("name"): int(v.get("valueReference")) for v in root.find("ModelVariables")}
        self.res = str(d / "resources").encode()
        self.L = C.CDLL(str(d / "binaries" / "x86_64-linux" / "FeederDrive.so"))
        self.messages = []
        self._log = Log(lambda env, st, cat, msg: self.messages.append((st, msg.decode())))
        L, vp, sz, b, d_ = self.L, C.c_void_p, C.c_size_t, C.c_bool, C.c_double
        L.fmi3InstantiateCoSimulation.restype = vp
        L.fmi3InstantiateCoSimulation.argtypes = [C.c_char_p, C.c_char_p, C.c_char_p, b, b, b, b,
                                                  C.POINTER(C.c_uint32), sz, vp, Log, vp]
        L.fmi3InstantiateModelExchange.restype = vp
        L.fmi3InstantiateModelExchange.argtypes = [C.c_char_p, C.c_char_p, C.c_char_p, b, b, vp, Log]
        L.fmi3FreeInstance.argtypes = [vp]
        L.fmi3EnterInitializationMode.argtypes = [vp, b, d_, d_, b, d_]
        for f in ("fmi3ExitInitializationMode", "fmi3Terminate", "fmi3Reset", "fmi3EnterEventMode",
                  "fmi3EnterStepMode"):
            getattr(L, f).argtypes = [vp]
        L.fmi3DoStep.argtypes = [vp, d_, d_, b, C.POINTER(b), C.POINTER(b), C.POINTER(b), C.POINTER(d_)]
        L.fmi3GetFloat64.argtypes = [vp, C.POINTER(C.c_uint32), sz, C.POINTER(d_), sz]
        L.fmi3SetFloat64.argtypes = [vp, C.POINTER(C.c_uint32), sz, C.POINTER(d_), sz]
        L.fmi3GetFloat32.argtypes = [vp, C.POINTER(C.c_uint32), sz, C.POINTER(C.c_float), sz]
        L.fmi3GetFMUState.argtypes = [vp, C.POINTER(vp)]
        L.fmi3SetFMUState.argtypes = [vp, vp]
        L.fmi3FreeFMUState.argtypes = [vp, C.POINTER(vp)]

    def instantiate(self, token=None):
        return self.L.fmi3InstantiateCoSimulation(b"d", token or self.token, self.res, False, False,
                                                  False, False, None, 0, None, self._log, None)

    def get(self, c, *names):
        vrs = (C.c_uint32 * len(names))(*[self.vr[n] for n in names])
        out = (C.c_double * len(names))()
        st = self.L.fmi3GetFloat64(c, vrs, len(names), out, len(names))
        return st, list(out)

    def set(self, c, **kw):
        vrs = (C.c_uint32 * len(kw))(*[self.vr[n] for n in kw])
        vals = (C.c_double * len(kw))(*kw.values())
        return self.L.fmi3SetFloat64(c, vrs, len(kw), vals, len(kw))

    def step(self, c, t, h):
        flags = [C.c_bool(True) for _ in range(3)]
        last = C.c_double(-1)
        st = self.L.fmi3DoStep(c, t, h, True, *[C.byref(f) for f in flags], C.byref(last))
        return st, [f.value for f in flags], last.value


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
