"""Raw FMI 3.0 Co-Simulation calls through ctypes (test_fmi3.py, fmi3_fuzz.py)."""

import ctypes as C
import shutil
import tempfile
import weakref
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

OK, ERROR = 0, 3
Log = C.CFUNCTYPE(None, C.c_void_p, C.c_int, C.c_char_p, C.c_char_p)


class Fmu3:
    def __init__(self, path):
        d = Path(tempfile.mkdtemp(prefix="fmu3_"))
        # the unpacked archive goes with this object (the loaded library stays mapped)
        weakref.finalize(self, shutil.rmtree, d, ignore_errors=True)
        with zipfile.ZipFile(path) as z:
            z.extractall(d)
        root = ET.parse(d / "modelDescription.xml").getroot()
        self.token = root.get("instantiationToken").encode()
        self.vr = {v.get("name"): int(v.get("valueReference")) for v in root.find("ModelVariables")}
        self.res = str(d / "resources").encode()
        ident = root.find("CoSimulation").get("modelIdentifier")
        self.vars = {v.get("name"): v for v in root.find("ModelVariables")}
        self.L = C.CDLL(str(d / "binaries" / "x86_64-linux" / f"{ident}.so"))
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
        L.fmi3GetBoolean.argtypes = [vp, C.POINTER(C.c_uint32), sz, C.POINTER(b), sz]
        L.fmi3SetBoolean.argtypes = [vp, C.POINTER(C.c_uint32), sz, C.POINTER(b), sz]
        L.fmi3GetInt32.argtypes = [vp, C.POINTER(C.c_uint32), sz, C.POINTER(C.c_int32), sz]
        L.fmi3SetInt32.argtypes = [vp, C.POINTER(C.c_uint32), sz, C.POINTER(C.c_int32), sz]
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
