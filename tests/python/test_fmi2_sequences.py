"""FMI 2.0 state machine and argument checks through raw ctypes calls, for every FMI 2.0 FMU:
out-of-order calls and bad arguments return fmi2Error with a logged message and leave the
instance usable; instances are independent; fmi2Reset restores the initial state."""

import ctypes as C
import math

import pytest

from conftest import FMI2_FMUS, fmu_or_skip
from fmi2_ctypes import CS, ERROR, ME, OK, Fmu2


@pytest.fixture(params=FMI2_FMUS)
def fmu(request, fmu_dir, tmp_path):
    return Fmu2(fmu_or_skip(fmu_dir, request.param), tmp_path / "unpacked")


def first(fmu, **crit):
    for name, v in fmu.vars.items():
        if all(v.get(k) == x for k, x in crit.items()):
            return name
    return None


def real_input(fmu):
    return first(fmu, causality="input", type="Real")


def real_output(fmu):
    return first(fmu, causality="output", type="Real")


def fixed_real_param(fmu):
    return first(fmu, causality="parameter", variability="fixed", type="Real")


def in_range_value(v):
    lo = float(v["min"]) if v["min"] is not None else -1.0
    hi = float(v["max"]) if v["max"] is not None else 1.0
    return lo + 0.25 * (hi - lo)


def test_instantiate_checks_arguments(fmu):
    assert fmu.instantiate(guid="{wrong}") is None
    assert any("GUID" in m for s, m in fmu.messages), fmu.messages
    assert fmu.instantiate(fmu_type=ME) is None
    assert fmu.instantiate(name=None) is None
    assert fmu.instantiate(resources=b"http://host/x") is None
    assert fmu.lib.fmi2Instantiate(b"x", CS, fmu.guid.encode(), None, None, 0, 0) is None
    c = fmu.instantiate()
    assert c
    fmu.lib.fmi2FreeInstance(c)
    assert fmu.lib.fmi2GetVersion() == b"2.0"
    assert fmu.lib.fmi2GetTypesPlatform() == b"default"


def test_out_of_order_calls_are_errors(fmu):
    L = fmu.lib
    c = fmu.instantiate()
    out = real_output(fmu)
    assert L.fmi2DoStep(c, 0.0, 1e-3, 1) == ERROR
    assert fmu.get_real(c, [out])[0] == ERROR
    assert L.fmi2ExitInitializationMode(c) == ERROR
    assert L.fmi2Terminate(c) == ERROR
    fmu.to_step_mode(c)
    assert L.fmi2EnterInitializationMode(c) == ERROR
    assert L.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == ERROR
    p = fixed_real_param(fmu)
    if p:
        assert fmu.set_real(c, {p: in_range_value(fmu.vars[p])}) == ERROR
        assert any(p in m for s, m in fmu.messages), fmu.messages
    assert fmu.set_real(c, {out: 1.0}) == ERROR
    # still usable
    assert L.fmi2DoStep(c, 0.0, 1e-3, 1) == OK
    assert L.fmi2Terminate(c) == OK
    assert L.fmi2DoStep(c, 1e-3, 1e-3, 1) == ERROR
    assert fmu.get_real(c, [out])[0] == OK
    L.fmi2FreeInstance(c)
    assert all(m for s, m in fmu.messages)


def test_bad_arguments_are_errors(fmu):
    L = fmu.lib
    c = fmu.instantiate()
    fmu.to_step_mode(c)
    inp, out = real_input(fmu), real_output(fmu)
    n_msgs = len(fmu.messages)
    assert fmu.get_real(c, [987654])[0] == ERROR
    for x in (math.nan, math.inf, -math.inf):
        assert fmu.set_real(c, {inp: x}) == ERROR
    if fmu.vars[inp]["max"] is not None:
        assert fmu.set_real(c, {inp: float(fmu.vars[inp]["max"]) * 2 + 1}) == ERROR
    vr = (C.c_uint * 1)(fmu.vr(out))
    assert L.fmi2GetReal(c, vr, 1, None) == ERROR
    assert L.fmi2GetReal(c, None, 1, (C.c_double * 1)()) == ERROR
    assert L.fmi2GetReal(c, None, 0, None) == OK
    for h in (0.0, -1e-3, math.nan, math.inf):
        assert L.fmi2DoStep(c, 0.0, h, 1) == ERROR
    assert L.fmi2DoStep(c, 5.0, 1e-3, 1) == ERROR, "communication point must be the instance time"
    assert L.fmi2DoStep(None, 0.0, 1e-3, 1) == ERROR
    assert L.fmi2SetFMUstate(c, C.c_void_p(0x1234)) == ERROR
    assert L.fmi2CancelStep(c) == ERROR
    assert len(fmu.messages) > n_msgs
    assert L.fmi2DoStep(c, 0.0, 1e-3, 1) == OK
    L.fmi2FreeInstance(c)
    L.fmi2FreeInstance(c)  # a freed pointer is refused, not dereferenced
    assert L.fmi2DoStep(c, 0.0, 1e-3, 1) == ERROR


def drive_some_steps(fmu, c, n=50, h=1e-3, t0=0.0):
    inp = real_input(fmu)
    v = fmu.vars[inp]
    for k in range(n):
        assert fmu.set_real(c, {inp: in_range_value(v) * (k + 1) / n}) == OK
        assert fmu.lib.fmi2DoStep(c, t0 + k * h, h, 1) == OK
    outs = [n for n, v in fmu.vars.items() if v["causality"] == "output" and v["type"] == "Real"]
    st, vals = fmu.get_real(c, outs)
    assert st == OK
    return vals


def test_instances_are_independent_and_reset_restores(fmu):
    L = fmu.lib
    a, b = fmu.instantiate("a"), fmu.instantiate("b")
    fmu.to_step_mode(a)
    fmu.to_step_mode(b)
    outs = [n for n, v in fmu.vars.items() if v["causality"] == "output" and v["type"] == "Real"]
    initial = fmu.get_real(b, outs)[1]
    after_a = drive_some_steps(fmu, a)
    assert fmu.get_real(b, outs)[1] == initial, "stepping a changed b"
    after_b = drive_some_steps(fmu, b)
    assert after_a == after_b, "same inputs, same outputs"
    # reset a and run again: identical to the first run
    assert L.fmi2Reset(a) == OK
    fmu.to_step_mode(a)
    assert fmu.get_real(a, outs)[1] == initial
    assert drive_some_steps(fmu, a) == after_a
    L.fmi2FreeInstance(a)
    L.fmi2FreeInstance(b)


def test_fmu_state_round_trip(fmu):
    L = fmu.lib
    c = fmu.instantiate()
    fmu.to_step_mode(c)
    drive_some_steps(fmu, c, n=10)
    s = C.c_void_p()
    assert L.fmi2GetFMUstate(c, C.byref(s)) == OK and s.value
    first_run = drive_some_steps(fmu, c, n=20, t0=0.01)
    assert L.fmi2SetFMUstate(c, s) == OK
    assert drive_some_steps(fmu, c, n=20, t0=0.01) == first_run
    assert L.fmi2FreeFMUstate(c, C.byref(s)) == OK and not s.value
    L.fmi2FreeInstance(c)
