"""FeederDrive.fmu serializes its FMU state (canSerializeFMUstate="true"): a state taken during
the inrush, serialized to bytes, deserialized into another instance (even one with other
parameters) and set there, continues exactly as the original instance did; bytes of another
kind are refused with fmi2Error and the instance stays usable. The other FMUs declare
canSerializeFMUstate="false" and refuse the call. FeederDrive_fmi3.fmu serializes through
fmpy's FMU3Slave the same way, and takes over a state serialized by the FMI 2.0 build (same
model, same bytes). Raw FMI 3 argument checks: test_fmi3.py."""

import shutil
import tempfile

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from conftest import fmu_or_skip

H = 1e-3
SHEAR_N = 30e3  # [N] a part-filled hopper (≈ the DEM's): the belt breaks away at ≈ 0.6 s


class Drive:
    def __init__(self, path, name, **params):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path), unzipdir=tempfile.mkdtemp(prefix=name))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        if params:
            self.fmu.setReal([self.vr[k] for k in params], list(params.values()))
        self.fmu.exitInitializationMode()
        self.t = 0.0

    def run(self, duration):
        """Steps `duration` at H with the full-hopper shear; returns (t, current, speed)."""
        rows = []
        for _ in range(int(round(duration / H))):
            self.fmu.setReal([self.vr["belt_shear_force_n"]], [SHEAR_N])
            self.fmu.doStep(self.t, H)
            self.t += H
            rows.append((self.t, *self.fmu.getReal([self.vr["motor_current_rms_a"],
                                                     self.vr["belt_speed_mps"]])))
        return np.array(rows)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


class Drive3(Drive):
    """FeederDrive_fmi3.fmu through fmpy's FMU3Slave, with the interface of `Drive`."""

    def __init__(self, path, name):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path), unzipdir=tempfile.mkdtemp(prefix=name))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate()
        self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()
        self.fmu.setReal = self.fmu.setFloat64
        self.fmu.getReal = self.fmu.getFloat64
        self.t = 0.0


@pytest.fixture
def drive_fmu(fmu_dir):
    return fmu_or_skip(fmu_dir, "FeederDrive.fmu")


def test_capability_flags(fmu_dir):
    md = fmpy.read_model_description(str(fmu_or_skip(fmu_dir, "FeederDrive.fmu")))
    assert md.coSimulation.canSerializeFMUstate
    md = fmpy.read_model_description(str(fmu_or_skip(fmu_dir, "FeederLoadSurrogate.fmu")))
    assert not md.coSimulation.canSerializeFMUstate


def test_serialize_continue_deserialize_reproduces_the_trajectory(drive_fmu):
    a = Drive(drive_fmu, "a")
    b = Drive(drive_fmu, "b", **{"conveyor.load_mass_kg_m": 10.0})  # other parameters
    try:
        a.run(0.3)  # inside the DOL inrush
        t_saved = a.t
        s = a.fmu.getFMUstate()
        blob = a.fmu.serializeFMUstate(s)
        a.fmu.freeFMUstate(s)
        assert len(blob) > 100
        ref = a.run(0.7)  # through the belt breakaway
        assert ref[:, 2].max() > 0.0, "the belt should move within the run"

        # the same instance, back to the saved point from the bytes
        s2 = a.fmu.deSerializeFMUstate(blob)
        a.fmu.setFMUstate(s2)
        a.fmu.freeFMUstate(s2)
        a.t = t_saved
        again = a.run(0.7)
        np.testing.assert_array_equal(again, ref)

        # another instance (with another load mass) takes over the whole state, parameters
        # included: the trajectory is the one of `a`
        s3 = b.fmu.deSerializeFMUstate(blob)
        b.fmu.setFMUstate(s3)
        b.fmu.freeFMUstate(s3)
        b.t = t_saved
        other = b.run(0.7)
        np.testing.assert_array_equal(other, ref)
    finally:
        a.close()
        b.close()


def test_foreign_or_corrupt_bytes_are_refused(drive_fmu):
    a = Drive(drive_fmu, "a")
    try:
        a.run(0.01)
        s = a.fmu.getFMUstate()
        blob = a.fmu.serializeFMUstate(s)
        bad = [b"", b"not a state", b"X" + blob[1:], blob[:20], blob[:-5],
               blob.replace(a.md.guid.encode(), b"{" + b"0" * (len(a.md.guid) - 2) + b"}")]
        for junk in bad:
            with pytest.raises(Exception):
                a.fmu.deSerializeFMUstate(junk)
        # still usable, and the good bytes still work
        s2 = a.fmu.deSerializeFMUstate(blob)
        a.fmu.setFMUstate(s2)
        a.fmu.freeFMUstate(s2)
        a.fmu.freeFMUstate(s)
        a.t = 0.01
        a.run(0.01)
    finally:
        a.close()


def test_a_model_without_serialization_refuses(fmu_dir):
    path = fmu_or_skip(fmu_dir, "FeederLoadSurrogate.fmu")
    md = read_model_description(str(path))
    d = extract(str(path), unzipdir=tempfile.mkdtemp(prefix="sur"))
    f = FMU2Slave(guid=md.guid, unzipDirectory=d,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="s")
    try:
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        s = f.getFMUstate()
        with pytest.raises(Exception):
            f.serializeFMUstate(s)
        f.setFMUstate(s)  # get/set still work
        f.freeFMUstate(s)
        f.doStep(0.0, H)
        f.terminate()
        f.freeInstance()
    finally:
        shutil.rmtree(d, ignore_errors=True)


def test_fmi3_serialization_through_fmpy_and_across_fmi_versions(fmu_dir, drive_fmu):
    path3 = fmu_or_skip(fmu_dir, "FeederDrive_fmi3.fmu")
    assert read_model_description(str(path3)).coSimulation.canSerializeFMUstate
    a2 = Drive(drive_fmu, "a2")
    a3 = Drive3(path3, "a3")
    try:
        a3.run(0.3)
        a2.run(0.3)
        t_saved = a3.t
        s = a3.fmu.getFMUState()
        blob3 = a3.fmu.serializeFMUState(s)
        a3.fmu.freeFMUState(s)
        s = a2.fmu.getFMUstate()
        blob2 = a2.fmu.serializeFMUstate(s)
        a2.fmu.freeFMUstate(s)
        ref3 = a3.run(0.7)
        ref2 = a2.run(0.7)
        # the two builds compute the same trajectory
        np.testing.assert_array_equal(ref3, ref2)

        # FMI 3: back to the saved point from its own bytes
        s = a3.fmu.deserializeFMUState(blob3)
        a3.fmu.setFMUState(s)
        a3.fmu.freeFMUState(s)
        a3.t = t_saved
        np.testing.assert_array_equal(a3.run(0.7), ref3)

        # FMI 3 from the bytes of the FMI 2 build
        s = a3.fmu.deserializeFMUState(blob2)
        a3.fmu.setFMUState(s)
        a3.fmu.freeFMUState(s)
        a3.t = t_saved
        np.testing.assert_array_equal(a3.run(0.7), ref2)

        # garbage is refused (fmpy raises on fmi3Error) and the instance stays usable
        for junk in [b"not a state", blob3[: len(blob3) // 2]]:
            with pytest.raises(Exception):
                a3.fmu.deserializeFMUState(junk)
        a3.run(0.01)
    finally:
        a2.close()
        a3.close()
