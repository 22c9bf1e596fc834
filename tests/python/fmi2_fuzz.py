"""Randomized FMI 2.0 call sequences against one FMU (run in a subprocess by
test_fmi2_fuzz.py so that a crash of the process is detected, not suffered).

usage: python fmi2_fuzz.py FMU SEED N_CALLS
Prints one JSON line with the number of calls and the statuses seen. Exits 0 unless a call
returned a status outside 0..4 or an invariant was broken.
"""

import ctypes as C
import json
import math
import random
import sys

from fmi2_ctypes import CS, ERROR, FATAL, ME, OK, Fmu2

SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324]


def main():
    path, seed, n_calls = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    rng = random.Random(seed)
    f = Fmu2(path)
    L = f.lib
    known = [v["vr"] for v in f.vars.values()]
    reals = [v for v in f.vars.values() if v["type"] == "Real"]
    bools = [v for v in f.vars.values() if v["type"] == "Boolean"]
    live = []  # instances
    times = {}  # last time we believe each instance is at
    states = {}  # instance -> list of FMU states (c_void_p)
    stale = []  # freed instance pointers (the FMU must refuse them, not crash)
    counts = {}
    calls = 0

    def record(name, st):
        nonlocal calls
        calls += 1
        if st is None:
            st = -1
        if not (-1 <= st <= FATAL):
            raise SystemExit(f"{name} returned status {st}")
        counts.setdefault(name, {}).setdefault(str(st), 0)
        counts[name][str(st)] += 1

    def pick():
        r = rng.random()
        if live and r < 0.85:
            return rng.choice(live)
        if stale and r < 0.92:
            return rng.choice(stale)
        return None

    def rand_vrs():
        n = rng.choice([0, 1, 1, 2, 3, 5])
        return [rng.choice(known) if rng.random() < 0.85 else rng.choice([999999, 0, 2**32 - 1, 77])
                for _ in range(n)]

    def rand_real(v=None):
        r = rng.random()
        if r < 0.1:
            return rng.choice(SPECIAL)
        if v is not None and v["min"] is not None and v["max"] is not None and r < 0.8:
            lo, hi = float(v["min"]), float(v["max"])
            return rng.uniform(lo, hi)
        if v is not None and v["start"] is not None and r < 0.9:
            return float(v["start"]) * rng.uniform(0.5, 1.5)
        return rng.uniform(-1e3, 1e3)

    ops = []

    def op(weight):
        def deco(fn):
            ops.append((weight, fn))
            return fn
        return deco

    @op(3)
    def instantiate():
        if len(live) >= 4:
            return
        r = rng.random()
        kw = {}
        if r < 0.08:
            kw["guid"] = "{00000000-0000-0000-0000-000000000000}"
        elif r < 0.12:
            kw["fmu_type"] = ME
        elif r < 0.15:
            kw["name"] = None
        elif r < 0.18:
            kw["resources"] = b"http://example.invalid/x"
        elif r < 0.22:
            kw["resources"] = None  # built-in defaults
        c = f.instantiate(logging=rng.random() < 0.3, **kw)
        record("fmi2Instantiate", OK if c else ERROR)
        if c:
            if kw:
                assert "resources" in kw and kw["resources"] is None, f"accepted bad args {kw}"
            live.append(c)
            times[c] = 0.0
            states[c] = []

    @op(2)
    def free():
        c = pick()
        L.fmi2FreeInstance(c)
        record("fmi2FreeInstance", None)
        if c in live:
            live.remove(c)
            stale.append(c)
            del states[c]

    @op(3)
    def setup():
        c = pick()
        t0 = rng.choice([0.0, 0.0, 1.0, math.nan, -5.0])
        stop_def = rng.random() < 0.5
        stop = rng.choice([10.0, t0 - 1 if not math.isnan(t0) else 1.0, math.inf])
        st = L.fmi2SetupExperiment(c, 0, 0.0, t0, 1 if stop_def else 0, stop)
        record("fmi2SetupExperiment", st)
        if st == OK and c in times:
            times[c] = t0

    @op(4)
    def enter_init():
        record("fmi2EnterInitializationMode", L.fmi2EnterInitializationMode(pick()))

    @op(4)
    def exit_init():
        record("fmi2ExitInitializationMode", L.fmi2ExitInitializationMode(pick()))

    @op(4)
    def legal_initialization():
        # a well-behaved importer's sequence on a random instance, so that step mode is
        # reached often and the random calls below also hit running instances
        if not live:
            return
        c = rng.choice(live)
        for name, st in (
            ("fmi2SetupExperiment", L.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)),
            ("fmi2EnterInitializationMode", L.fmi2EnterInitializationMode(c)),
            ("fmi2ExitInitializationMode", L.fmi2ExitInitializationMode(c)),
        ):
            record(name, st)
            if name == "fmi2SetupExperiment" and st == OK:
                times[c] = 0.0

    @op(10)
    def do_step():
        c = pick()
        t = times.get(c, 0.0)
        r = rng.random()
        if r < 0.1:
            t = rng.choice(SPECIAL + [t + 1.0])
        h = rng.choice([1e-3, 1e-3, 2e-3, 0.01, 0.02]) if rng.random() < 0.8 else rng.choice(
            [0.0, -1e-3, math.nan, math.inf, -math.inf, 1e9])
        st = L.fmi2DoStep(c, t, h, 1)
        record("fmi2DoStep", st)
        if st == OK and c in times:
            times[c] = t + h

    @op(2)
    def terminate():
        record("fmi2Terminate", L.fmi2Terminate(pick()))

    @op(2)
    def reset():
        c = pick()
        st = L.fmi2Reset(c)
        record("fmi2Reset", st)
        if st == OK and c in times:
            times[c] = 0.0

    @op(12)
    def get_real():
        c = pick()
        vrs = rand_vrs()
        arr = (C.c_uint * max(1, len(vrs)))(*vrs)
        out = (C.c_double * max(1, len(vrs)))()
        if vrs and rng.random() < 0.05:
            st = L.fmi2GetReal(c, None, len(vrs), out)
        elif vrs and rng.random() < 0.05:
            st = L.fmi2GetReal(c, arr, len(vrs), None)
        else:
            st = L.fmi2GetReal(c, arr, len(vrs), out)
            if st == OK:
                for x in out[: len(vrs)]:
                    if not math.isfinite(x):
                        raise SystemExit(f"fmi2GetReal returned non-finite {x} for {vrs}")
        record("fmi2GetReal", st)

    @op(12)
    def set_real():
        c = pick()
        vs = [rng.choice(reals) for _ in range(rng.choice([0, 1, 1, 2]))]
        vrs = [v["vr"] if rng.random() < 0.9 else 424242 for v in vs]
        vals = [rand_real(v) for v in vs]
        arr = (C.c_uint * max(1, len(vrs)))(*vrs)
        val = (C.c_double * max(1, len(vals)))(*vals)
        if vrs and rng.random() < 0.05:
            st = L.fmi2SetReal(c, arr, len(vrs), None)
        else:
            st = L.fmi2SetReal(c, arr, len(vrs), val)
        record("fmi2SetReal", st)

    @op(4)
    def get_set_int_bool():
        c = pick()
        vrs = rand_vrs()
        arr = (C.c_uint * max(1, len(vrs)))(*vrs)
        ints = (C.c_int * max(1, len(vrs)))(*[rng.choice([0, 1, 2, -1, 2**31 - 1]) for _ in vrs])
        fn = rng.choice(["fmi2GetInteger", "fmi2SetInteger", "fmi2GetBoolean", "fmi2SetBoolean"])
        if bools and fn.endswith("Boolean") and rng.random() < 0.5:
            vrs = [rng.choice(bools)["vr"]]
            arr = (C.c_uint * 1)(*vrs)
        record(fn, getattr(L, fn)(c, arr, len(vrs), ints))

    @op(1)
    def strings():
        c = pick()
        vrs = rand_vrs()
        arr = (C.c_uint * max(1, len(vrs)))(*vrs)
        out = (C.c_char_p * max(1, len(vrs)))()
        fn = rng.choice(["fmi2GetString", "fmi2SetString"])
        record(fn, getattr(L, fn)(c, arr, len(vrs), out))

    @op(3)
    def fmu_state():
        c = pick()
        r = rng.random()
        if r < 0.4:
            s = C.c_void_p()
            st = L.fmi2GetFMUstate(c, C.byref(s))
            record("fmi2GetFMUstate", st)
            if st == OK:
                assert s.value, "null state with fmi2OK"
                states[c].append(s)
        elif r < 0.7:
            own = states.get(c) or []
            s = rng.choice(own) if own and rng.random() < 0.8 else C.c_void_p(0xdeadbeef)
            st = L.fmi2SetFMUstate(c, s)
            record("fmi2SetFMUstate", st)
            if st == OK and c in times:
                times[c] = float("nan")  # unknown now: next doStep will probe
        elif r < 0.95:
            own = states.get(c) or []
            if own and rng.random() < 0.8:
                s = own.pop(rng.randrange(len(own)))
            else:
                s = C.c_void_p(0xdeadbeef)
            record("fmi2FreeFMUstate", L.fmi2FreeFMUstate(c, C.byref(s)))
        else:
            record("fmi2GetFMUstate(null)", L.fmi2GetFMUstate(c, None))

    @op(2)
    def unsupported():
        c = pick()
        fn = rng.choice(["fmi2CancelStep", "fmi2SerializedFMUstateSize", "fmi2GetStatus",
                         "fmi2GetIntegerStatus", "fmi2GetStringStatus", "fmi2GetRealStatus",
                         "fmi2GetBooleanStatus"])
        if fn == "fmi2CancelStep":
            st = L.fmi2CancelStep(c)
        elif fn == "fmi2SerializedFMUstateSize":
            n = C.c_size_t()
            st = L.fmi2SerializedFMUstateSize(c, None, C.byref(n))
        elif fn == "fmi2GetRealStatus":
            x = C.c_double()
            st = L.fmi2GetRealStatus(c, rng.choice([0, 2, 3, 99]), C.byref(x) if rng.random() < 0.9 else None)
        elif fn == "fmi2GetStringStatus":
            x = C.c_char_p()
            st = L.fmi2GetStringStatus(c, 0, C.byref(x))
        else:
            x = C.c_int()
            st = getattr(L, fn)(c, rng.choice([0, 1, 2, 3]), C.byref(x))
        record(fn, st)

    @op(1)
    def debug_logging():
        c = pick()
        cats = rng.choice([[], [b"logStatusError"], [b"logAll"], [None], [b"logCalls", b"logStatusFatal"]])
        arr = (C.c_char_p * max(1, len(cats)))(*cats)
        if cats and rng.random() < 0.1:
            st = L.fmi2SetDebugLogging(c, 1, len(cats), None)
        else:
            st = L.fmi2SetDebugLogging(c, rng.choice([0, 1]), len(cats), arr)
        record("fmi2SetDebugLogging", st)

    total = sum(w for w, _ in ops)
    while calls < n_calls:
        x = rng.uniform(0, total)
        for w, fn in ops:
            x -= w
            if x <= 0:
                fn()
                break
        # If our time belief got lost (restored state), ask the FMU.
        for c in live:
            if math.isnan(times.get(c, 0.0)):
                t = C.c_double()
                if L.fmi2GetRealStatus(c, 2, C.byref(t)) == OK:
                    times[c] = t.value
                else:
                    times[c] = 0.0
    for c in list(live):
        L.fmi2FreeInstance(c)
    print(json.dumps(dict(calls=calls, counts=counts, messages=len(f.messages))))


if __name__ == "__main__":
    main()
