"""Randomized FMI 3.0 call sequences against an FMI 3.0 FMU (FeederDrive_fmi3.fmu,
FeederLoadSurrogate_fmi3.fmu; run in a subprocess by test_fmi3.py so that a crash is
detected). usage: python fmi3_fuzz.py FMU SEED N_CALLS
Prints one JSON line with the number of calls and the statuses seen."""

import ctypes as C
import json
import math
import random
import sys

from fmi3_ctypes import Fmu3

SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308]


def main():
    path, seed, n_calls = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    rng = random.Random(seed)
    f = Fmu3(path)
    L = f.L
    floats = [(int(v.get("valueReference")), v) for v in f.vars.values() if v.tag == "Float64"]
    known = [int(v.get("valueReference")) for v in f.vars.values()]
    live, stale, times, states, counts = [], [], {}, {}, {}
    calls = 0

    def record(name, st):
        nonlocal calls
        calls += 1
        if st is not None and not (0 <= st <= 4):
            raise SystemExit(f"{name} returned {st}")
        d = counts.setdefault(name, {})
        d[str(st)] = d.get(str(st), 0) + 1

    def pick():
        r = rng.random()
        if live and r < 0.85:
            return rng.choice(live)
        if stale and r < 0.93:
            return rng.choice(stale)
        return None

    def value(v):
        if rng.random() < 0.1:
            return rng.choice(SPECIAL)
        lo, hi = v.get("min"), v.get("max")
        if lo is not None and hi is not None and rng.random() < 0.8:
            return rng.uniform(float(lo), float(hi))
        return rng.uniform(-1e3, 1e5)

    def vrs():
        return [rng.choice(known) if rng.random() < 0.9 else rng.choice([99999, 2**32 - 1])
                for _ in range(rng.choice([0, 1, 1, 2, 4]))]

    def op_instantiate():
        if len(live) < 3:
            c = f.instantiate(b"{bad}" if rng.random() < 0.1 else None)
            record("fmi3InstantiateCoSimulation", 0 if c else 3)
            if c:
                live.append(c)
                times[c], states[c] = 0.0, []

    def op_free():
        c = pick()
        L.fmi3FreeInstance(c)
        record("fmi3FreeInstance", None)
        if c in live:
            live.remove(c)
            stale.append(c)
            del states[c]

    def op_init():
        c = pick()
        st = L.fmi3EnterInitializationMode(c, False, 0.0, rng.choice([0.0, 0.0, math.nan]),
                                           rng.random() < 0.5, rng.choice([10.0, -1.0]))
        record("fmi3EnterInitializationMode", st)
        if st == 0 and c in times:
            times[c] = 0.0
        record("fmi3ExitInitializationMode", L.fmi3ExitInitializationMode(pick()))

    def op_step():
        c = pick()
        t = times.get(c, 0.0) if rng.random() < 0.9 else rng.choice(SPECIAL)
        h = rng.choice([1e-3, 2e-3, 0.01]) if rng.random() < 0.85 else rng.choice(
            [0.0, -1e-3, math.nan, math.inf, 1e9])
        st, _, _ = f.step(c, t, h)
        record("fmi3DoStep", st)
        if st == 0 and c in times:
            times[c] = t + h

    def op_get():
        c = pick()
        v = vrs()
        arr = (C.c_uint32 * max(1, len(v)))(*v)
        out = (C.c_double * max(1, len(v)))()
        n_values = len(v) if rng.random() < 0.9 else len(v) + 1
        st = L.fmi3GetFloat64(c, arr, len(v), out, n_values)
        record("fmi3GetFloat64", st)
        if st == 0:
            assert all(math.isfinite(x) for x in out[: len(v)]), list(out)

    def op_set():
        c = pick()
        chosen = [rng.choice(floats) for _ in range(rng.choice([1, 1, 2]))]
        arr = (C.c_uint32 * len(chosen))(*[vr for vr, _ in chosen])
        vals = (C.c_double * len(chosen))(*[value(v) for _, v in chosen])
        record("fmi3SetFloat64", L.fmi3SetFloat64(c, arr, len(chosen), vals, len(chosen)))

    def op_bool_int():
        c = pick()
        v = vrs()
        arr = (C.c_uint32 * max(1, len(v)))(*v)
        if rng.random() < 0.5:
            buf = (C.c_bool * max(1, len(v)))()
            fn = rng.choice(["fmi3GetBoolean", "fmi3SetBoolean"])
        else:
            buf = (C.c_int32 * max(1, len(v)))()
            fn = rng.choice(["fmi3GetInt32", "fmi3SetInt32"])
        record(fn, getattr(L, fn)(c, arr, len(v), buf, len(v)))

    def op_state():
        c = pick()
        r = rng.random()
        if r < 0.4:
            s = C.c_void_p()
            st = L.fmi3GetFMUState(c, C.byref(s))
            record("fmi3GetFMUState", st)
            if st == 0:
                states[c].append(s)
        elif r < 0.7:
            own = states.get(c) or []
            s = rng.choice(own) if own and rng.random() < 0.8 else C.c_void_p(0xbad)
            st = L.fmi3SetFMUState(c, s)
            record("fmi3SetFMUState", st)
            if st == 0 and c in times:
                st2, (t,) = f.get(c, "time")
                times[c] = t if st2 == 0 else 0.0
        else:
            own = states.get(c) or []
            s = own.pop(rng.randrange(len(own))) if own and rng.random() < 0.8 else C.c_void_p(0xbad)
            record("fmi3FreeFMUState", L.fmi3FreeFMUState(c, C.byref(s)))

    def op_misc():
        c = pick()
        fn = rng.choice(["fmi3Terminate", "fmi3Reset", "fmi3EnterEventMode", "fmi3EnterStepMode"])
        st = getattr(L, fn)(c)
        record(fn, st)
        if fn == "fmi3Reset" and st == 0 and c in times:
            times[c] = 0.0

    ops = [(3, op_instantiate), (1, op_free), (5, op_init), (12, op_step), (10, op_get),
           (10, op_set), (3, op_bool_int), (3, op_state), (3, op_misc)]
    total = sum(w for w, _ in ops)
    while calls < n_calls:
        x = rng.uniform(0, total)
        for w, fn in ops:
            x -= w
            if x <= 0:
                fn()
                break
    for c in live:
        L.fmi3FreeInstance(c)
    print(json.dumps(dict(calls=calls, counts=counts, messages=len(f.messages))))


if __name__ == "__main__":
    main()
