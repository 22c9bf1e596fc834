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


@pytest.mark.parametrize("name", ["FeederDrive_fmi3.fmu", "FeederLoadSurrogate_fmi3.fmu"])
@pytest.mark.parametrize("seed", [1, 2026])
def test_fmi3_random_call_sequences_never_crash(fmu_dir, seed, name):
    import json
    import subprocess
    import sys
    from pathlib import Path

    here = Path(__file__).resolve().parent
    path = fmu_or_skip(fmu_dir, name)
    r = subprocess.run([sys.executable, str(here / "fmi3_fuzz.py"), str(path), str(seed), "10000"],
                       capture_output=True, text=True, timeout=600, cwd=here)
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stderr[-4000:]}"
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["calls"] >= 10_000
    assert s["counts"]["fmi3DoStep"].get("0", 0) > 50
    assert all("4" not in v for v in s["counts"].values()), s["counts"]


# --- FMU state serialization (canSerializeFMUState="true") ------------------------------------

SHEAR_N = 30e3  # [N] a part-filled hopper: the belt breaks away at ≈ 0.6 s after switch-on
H = 1e-3


def _serialization_api(f3):
    L, vp, sz = f3.L, C.c_void_p, C.c_size_t
    L.fmi3SerializedFMUStateSize.argtypes = [vp, vp, C.POINTER(sz)]
    L.fmi3SerializeFMUState.argtypes = [vp, vp, C.POINTER(C.c_uint8), sz]
    L.fmi3DeserializeFMUState.argtypes = [vp, C.POINTER(C.c_uint8), sz, C.POINTER(vp)]
    return L


def _buf(data):
    return (C.c_uint8 * max(len(data), 1)).from_buffer_copy(data or b"\0")


class _Run:
    """One initialized FeederDrive instance stepped at H with the shear force SHEAR_N."""

    def __init__(self, f3, **params):
        self.f3, self.L = f3, _serialization_api(f3)
        self.c = f3.instantiate()
        assert self.c
        assert self.L.fmi3EnterInitializationMode(self.c, False, 0.0, 0.0, False, 0.0) == OK
        if params:
            assert f3.set(self.c, **params) == OK
        assert self.L.fmi3ExitInitializationMode(self.c) == OK
        self.t = 0.0

    def run(self, n):
        rows = []
        for _ in range(n):
            assert self.f3.set(self.c, belt_shear_force_n=SHEAR_N) == OK
            assert self.f3.step(self.c, self.t, H)[0] == OK
            self.t += H
            st, y = self.f3.get(self.c, "time", "motor_current_rms_a", "belt_speed_mps",
                                "motor_speed_rpm", "oil_temperature_degc")
            assert st == OK
            rows.append(tuple(y))
        return rows

    def state(self):
        s = C.c_void_p()
        assert self.L.fmi3GetFMUState(self.c, C.byref(s)) == OK
        return s

    def serialize(self, s):
        n = C.c_size_t()
        assert self.L.fmi3SerializedFMUStateSize(self.c, s, C.byref(n)) == OK
        buf = (C.c_uint8 * n.value)()
        assert self.L.fmi3SerializeFMUState(self.c, s, buf, n.value) == OK
        return bytes(buf)

    def deserialize(self, blob):
        s = C.c_void_p()
        st = self.L.fmi3DeserializeFMUState(self.c, _buf(blob), len(blob), C.byref(s))
        return st, s

    def free_state(self, s):
        assert self.L.fmi3FreeFMUState(self.c, C.byref(s)) == OK
        assert not s.value

    def close(self):
        self.L.fmi3FreeInstance(self.c)


def test_fmi3_declares_state_serialization(fmu_dir):
    import xml.etree.ElementTree as ET
    import zipfile

    with zipfile.ZipFile(fmu_or_skip(fmu_dir, "FeederDrive_fmi3.fmu")) as z:
        cs = ET.fromstring(z.read("modelDescription.xml")).find("CoSimulation")
    assert cs.get("canGetAndSetFMUState") == "true"
    assert cs.get("canSerializeFMUState") == "true"


def test_fmi3_deserialized_state_reproduces_the_trajectory(f3):
    a = _Run(f3)
    b = _Run(f3, **{"conveyor.load_mass_kg_m": 10.0})  # other parameters
    try:
        a.run(300)  # inside the direct-on-line inrush
        t_saved = a.t
        s = a.state()
        blob = a.serialize(s)
        a.free_state(s)
        assert len(blob) > 100
        ref = a.run(700)  # through the belt breakaway
        assert max(r[2] for r in ref) > 0.0, "the belt should move within the run"
        assert min(r[2] for r in ref) == 0.0, "… and be at rest at the start of it"

        # the same instance, back to the saved point from the bytes: bit for bit
        st, s2 = a.deserialize(blob)
        assert st == OK and s2.value
        assert a.L.fmi3SetFMUState(a.c, s2) == OK
        a.free_state(s2)
        assert f3.get(a.c, "time")[1] == [t_saved]
        a.t = t_saved
        assert a.run(700) == ref

        # another instance (other load mass) takes over the whole state, parameters included
        st, s3 = b.deserialize(blob)
        assert st == OK
        assert b.L.fmi3SetFMUState(b.c, s3) == OK
        b.free_state(s3)
        b.t = t_saved
        assert b.run(700) == ref
    finally:
        a.close()
        b.close()


def test_fmi3_serialization_refuses_bad_input_with_a_message(f3):
    import random

    r = _Run(f3)
    L = r.L
    try:
        r.run(10)
        s = r.state()
        blob = r.serialize(s)
        n = len(blob)

        def refused(status, call):
            assert status == ERROR, call
            st, msg = f3.messages.pop()
            assert st == ERROR and call in msg, msg

        # size: null size pointer, a state never handed out
        refused(L.fmi3SerializedFMUStateSize(r.c, s, None), "fmi3SerializedFMUStateSize")
        size = C.c_size_t(12345)
        refused(L.fmi3SerializedFMUStateSize(r.c, C.c_void_p(0x10), C.byref(size)),
                "fmi3SerializedFMUStateSize")
        assert size.value == 12345
        # serialize: a buffer one byte too small, a null buffer, a foreign state
        small = (C.c_uint8 * (n - 1))()
        refused(L.fmi3SerializeFMUState(r.c, s, small, n - 1), "fmi3SerializeFMUState")
        assert bytes(small) == bytes(n - 1), "nothing written into a too small buffer"
        refused(L.fmi3SerializeFMUState(r.c, s, None, n), "fmi3SerializeFMUState")
        refused(L.fmi3SerializeFMUState(r.c, C.c_void_p(0x10), _buf(blob), n),
                "fmi3SerializeFMUState")
        # deserialize: garbage, truncated, corrupted, another model's GUID, NULL
        guid = f3.token
        other_guid = b"{" + b"0" * (len(guid) - 2) + b"}"
        rng = random.Random(7)
        junk = [b"", b"not a state", bytes(rng.randrange(256) for _ in range(n)),
                b"X" + blob[1:], blob[:20], blob[: n // 2], blob[:-5],
                blob.replace(guid, other_guid)]
        for bad in junk:
            st, out = r.deserialize(bad)
            refused(st, "fmi3DeserializeFMUState")
            assert not out.value, "no state is made from bad bytes"
        out = C.c_void_p()
        refused(L.fmi3DeserializeFMUState(r.c, None, n, C.byref(out)), "fmi3DeserializeFMUState")
        refused(L.fmi3DeserializeFMUState(r.c, _buf(blob), n, None), "fmi3DeserializeFMUState")
        # a well-formed state with an input outside its range (shear force min 0)
        text = blob.decode("latin-1")
        key = '"shear_force_n":'
        i = text.index(key) + len(key)
        j = text.index(",", i)
        st, out = r.deserialize((text[:i] + "-5.0" + text[j:]).encode("latin-1"))
        refused(st, "fmi3DeserializeFMUState")

        # the instance is still usable and the good bytes still work
        st, s2 = r.deserialize(blob)
        assert st == OK
        assert L.fmi3SetFMUState(r.c, s2) == OK
        r.free_state(s2)
        r.free_state(s)
        r.t = 10 * H
        r.run(10)
        assert L.fmi3Terminate(r.c) == OK
    finally:
        r.close()
