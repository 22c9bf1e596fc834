"""Raw FMI 2.0 Co-Simulation calls through ctypes, for tests that need to make calls an
importer library would refuse to make (null pointers, NaN, unknown value references, calls
out of order). Used in-process by test_fmi2_sequences.py and in a subprocess by fmi2_fuzz.py.
"""

import ctypes as C
import os
import shutil
import tempfile
import weakref
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
ME, CS = 0, 1

Logger = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p, C.c_char_p)
Alloc = C.CFUNCTYPE(C.c_void_p, C.c_size_t, C.c_size_t)
Free = C.CFUNCTYPE(None, C.c_void_p)
StepFinished = C.CFUNCTYPE(None, C.c_void_p, C.c_int)


class Callbacks(C.Structure):
    _fields_ = [
        ("logger", Logger),
        ("allocateMemory", Alloc),
        ("freeMemory", Free),
        ("stepFinished", C.c_void_p),
        ("componentEnvironment", C.c_void_p),
    ]


class Fmu2:
    """An unpacked FMI 2.0 FMU: its model description and its shared library."""

    def __init__(self, fmu_path, unpack_dir=None):
        self.fmu_path = Path(fmu_path)
        self.dir = Path(unpack_dir or tempfile.mkdtemp(prefix="fmu2_"))
        if unpack_dir is None:
            # the unpacked archive goes with this object (the loaded library stays mapped)
            weakref.finalize(self, shutil.rmtree, self.dir, ignore_errors=True)
        with zipfile.ZipFile(self.fmu_path) as z:
            z.extractall(self.dir)
        root = ET.parse(self.dir / "modelDescription.xml").getroot()
        self.guid = root.get("guid")
        cs = root.find("CoSimulation")
        self.model_identifier = cs.get("modelIdentifier")
        self.vars = {}
        for sv in root.find("ModelVariables"):
            typ = sv[0].tag
            self.vars[sv.get("name")] = dict(
                vr=int(sv.get("valueReference")),
                type=typ,
                causality=sv.get("causality"),
                variability=sv.get("variability"),
                start=sv[0].get("start"),
                min=sv[0].get("min"),
                max=sv[0].get("max"),
            )
        self.resources_uri = (self.dir / "resources").as_uri()
        self.lib = C.CDLL(str(self.dir / "binaries" / "linux64" / f"{self.model_identifier}.so"))
        self.messages = []
        self._logger = Logger(self._log)
        self.callbacks = Callbacks(
            self._logger, Alloc(lambda n, s: None), Free(lambda p: None), None, None
        )
        self._declare()

    def _log(self, env, name, status, category, fmt, msg):
        self.messages.append((status, (msg or b"").decode("utf-8", "replace")))

    def _declare(self):
        L = self.lib
        vp, u, sz, i, d, cp = C.c_void_p, C.c_uint, C.c_size_t, C.c_int, C.c_double, C.c_char_p

        def sig(name, res, *args):
            f = getattr(L, name)
            f.restype, f.argtypes = res, list(args)

        sig("fmi2GetTypesPlatform", cp)
        sig("fmi2GetVersion", cp)
        sig("fmi2Instantiate", vp, cp, i, cp, cp, C.POINTER(Callbacks), i, i)
        sig("fmi2FreeInstance", None, vp)
        sig("fmi2SetDebugLogging", i, vp, i, sz, C.POINTER(cp))
        sig("fmi2SetupExperiment", i, vp, i, d, d, i, d)
        sig("fmi2EnterInitializationMode", i, vp)
        sig("fmi2ExitInitializationMode", i, vp)
        sig("fmi2Terminate", i, vp)
        sig("fmi2Reset", i, vp)
        sig("fmi2DoStep", i, vp, d, d, i)
        for t, ct in (("Real", d), ("Integer", i), ("Boolean", i)):
            sig(f"fmi2Get{t}", i, vp, C.POINTER(u), sz, C.POINTER(ct))
            sig(f"fmi2Set{t}", i, vp, C.POINTER(u), sz, C.POINTER(ct))
        sig("fmi2GetString", i, vp, C.POINTER(u), sz, C.POINTER(cp))
        sig("fmi2SetString", i, vp, C.POINTER(u), sz, C.POINTER(cp))
        sig("fmi2GetFMUstate", i, vp, C.POINTER(vp))
        sig("fmi2SetFMUstate", i, vp, vp)
        sig("fmi2FreeFMUstate", i, vp, C.POINTER(vp))
        sig("fmi2SerializedFMUstateSize", i, vp, vp, C.POINTER(sz))
        sig("fmi2SerializeFMUstate", i, vp, vp, C.c_char_p, sz)
        sig("fmi2DeSerializeFMUstate", i, vp, C.c_char_p, sz, C.POINTER(vp))
        sig("fmi2GetDirectionalDerivative", i, vp, C.POINTER(u), sz, C.POINTER(u), sz,
            C.POINTER(d), C.POINTER(d))
        sig("fmi2SetRealInputDerivatives", i, vp, C.POINTER(u), sz, C.POINTER(i), C.POINTER(d))
        sig("fmi2GetRealOutputDerivatives", i, vp, C.POINTER(u), sz, C.POINTER(i), C.POINTER(d))
        sig("fmi2CancelStep", i, vp)
        sig("fmi2GetStatus", i, vp, i, C.POINTER(i))
        sig("fmi2GetRealStatus", i, vp, i, C.POINTER(d))
        sig("fmi2GetIntegerStatus", i, vp, i, C.POINTER(i))
        sig("fmi2GetBooleanStatus", i, vp, i, C.POINTER(i))
        sig("fmi2GetStringStatus", i, vp, i, C.POINTER(cp))

    # --- convenience wrappers --------------------------------------------------------------
    def instantiate(self, name="inst", guid=None, fmu_type=CS, resources=True, logging=False):
        g = (guid if guid is not None else self.guid)
        res = self.resources_uri.encode() if resources is True else resources
        return self.lib.fmi2Instantiate(
            name.encode() if isinstance(name, str) else name,
            fmu_type,
            g.encode() if isinstance(g, str) else g,
            res,
            C.byref(self.callbacks),
            0,
            1 if logging else 0,
        )

    def vr(self, name):
        return self.vars[name]["vr"]

    def get_real(self, c, names_or_vrs):
        vrs = [self.vr(n) if isinstance(n, str) else n for n in names_or_vrs]
        arr = (C.c_uint * len(vrs))(*vrs)
        out = (C.c_double * len(vrs))()
        st = self.lib.fmi2GetReal(c, arr, len(vrs), out)
        return st, list(out)

    def set_real(self, c, values):
        vrs = [self.vr(n) if isinstance(n, str) else n for n in values]
        arr = (C.c_uint * len(vrs))(*vrs)
        vals = (C.c_double * len(vrs))(*values.values())
        return self.lib.fmi2SetReal(c, arr, len(vrs), vals)

    def set_boolean(self, c, values):
        vrs = [self.vr(n) if isinstance(n, str) else n for n in values]
        arr = (C.c_uint * len(vrs))(*vrs)
        vals = (C.c_int * len(vrs))(*[1 if v else 0 for v in values.values()])
        return self.lib.fmi2SetBoolean(c, arr, len(vrs), vals)

    def to_step_mode(self, c, start=0.0):
        assert self.lib.fmi2SetupExperiment(c, 0, 0.0, start, 0, 0.0) == OK
        assert self.lib.fmi2EnterInitializationMode(c) == OK
        assert self.lib.fmi2ExitInitializationMode(c) == OK


def fmu_paths(fmu_dir):
    """The FMI 2.0 archives in fmu_dir (FMI 3.0 ones end in _fmi3.fmu)."""
    return sorted(p for p in Path(fmu_dir).glob("*.fmu") if not p.name.endswith("_fmi3.fmu"))


if __name__ == "__main__":  # pragma: no cover - manual use
    import sys

    f = Fmu2(sys.argv[1])
    print(f.model_identifier, f.guid, os.linesep.join(map(str, f.vars.items())))
