"""A co-simulation master in Python with fmpy: FeederDrive.fmu + FeederLoadSurrogate.fmu,
fixed macro step, Gauss-Seidel (drive first: belt speed → load; load force → drive for the
next step). The same exchange as the Rust master of `feeder startup --fidelity surrogate`.

usage: python cosim.py FMU_DIR [T_END] [STEP]  → prints t, current, belt speed, shear
"""

import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


class Slave:
    def __init__(self, path, name):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path), unzipdir=tempfile.mkdtemp(prefix=name))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def set(self, **values):
        self.fmu.setReal([self.vr[n] for n in values], list(values.values()))

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def run_cosim(fmu_dir, t_end=8.0, h=1e-3):
    """Returns a dict of arrays: t, i_a (RMS current), v_mps (belt speed), f_shear_n."""
    fmu_dir = Path(fmu_dir)
    drive = Slave(fmu_dir / "FeederDrive.fmu", "drive")
    load = Slave(fmu_dir / "FeederLoadSurrogate.fmu", "load")
    n = int(round(t_end / h))
    out = {k: np.empty(n + 1) for k in ("t", "i_a", "v_mps", "f_shear_n")}
    try:
        for k in range(n + 1):
            t = k * h
            i_a, v = drive.get("motor_current_rms_a", "belt_speed_mps")
            load.set(belt_speed_mps=v)
            (f,) = load.get("shear_force_n")
            out["t"][k], out["i_a"][k], out["v_mps"][k], out["f_shear_n"][k] = t, i_a, v, f
            if k == n:
                break
            drive.set(belt_shear_force_n=f)
            drive.fmu.doStep(t, h)
            load.fmu.doStep(t, h)
    finally:
        drive.close()
        load.close()
    return out


if __name__ == "__main__":
    r = run_cosim(sys.argv[1], *(float(a) for a in sys.argv[2:4]))
    for k in range(0, len(r["t"]), max(1, len(r["t"]) // 40)):
        print(f'{r["t"][k]:8.3f} {r["i_a"][k]:9.2f} {r["v_mps"][k]:7.4f} {r["f_shear_n"][k]:10.1f}')
