"""FeederLoadDEM.fmu: the feeder DEM (feeder::feeder_dem) as an FMI 2.0 Co-Simulation FMU.

- it passes `fmpy validate` and `fmutool -check`;
- alone: instantiation from the shipped fill is quick, the fill at rest carries the hopper's
  weight (vertical belt load between the material on the belt outlet and the whole hopper
  content), a moving belt drags material out (shear > 0, gate flow > 0), and steps shorter
  than the DEM step accumulate;
- with FeederDrive.fmu under an fmpy master (Gauss-Seidel as the Rust master: drive first,
  its new belt speed to the DEM, the DEM's shear to the drive for the next step), 0.7 s from
  switch-on (the belt breaks away at ≈ 0.3 s, the shear builds up from 0.4 s) reproduces
  the Rust master with the DEM in process (`feeder-load-dem-master`, feeder::cosim::run +
  DemLoad on the same cached fill) within 1 % on the motor current and the shear force.

The FMU under test ships models/seed_g/cv014.toml (conftest.DEM_SCENARIO: the seed's soft
coal, 10 × fewer DEM steps than the default G 1e8), as FMI behaviour does not depend on the
coal stiffness. Its fill is computed once by `feeder fmu build --dem-scenario` (≈ 80 s) into
out/dem-cv014/, the cache `feeder dem` shares; every run here is ≤ 0.7 s of DEM (≈ 6–9 s wall
each)."""

import csv
import json
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

import test_fmi2_sequences as seq
from conftest import DEM_FMU, DEM_FMU3, DEM_SCENARIO, ROOT, fmu_or_skip
from fmi2_ctypes import Fmu2

T_END = 0.7  # s after switch-on: breakaway ≈ 0.3 s, shear ≈ 10 kN by the end
H = 2e-3  # macro step [s], the Rust master's default
G = 9.81


class Slave:
    def __init__(self, path, name, **params):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path), unzipdir=tempfile.mkdtemp(prefix=name))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.start = {v.name: v.start for v in self.md.modelVariables}
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        t0 = time.perf_counter()
        self.fmu.instantiate()
        self.instantiate_s = time.perf_counter() - t0
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        if params:
            self.set(**params)
        self.fmu.exitInitializationMode()
        self.init_s = time.perf_counter() - t0

    def get(self, *names):
        return self.fmu.getReal([self.vr[n] for n in names])

    def set(self, **values):
        self.fmu.setReal([self.vr[n] for n in values], list(values.values()))

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def fmpy_master(fmu_dir, t_end=T_END, h=H):
    """FeederDrive.fmu + FeederLoadDEM.fmu, the exchange of feeder::cosim::run."""
    # t = 0: the DEM at rest gives the shear the drive is initialized with
    load = Slave(Path(fmu_dir) / DEM_FMU, "dem")
    (f,) = load.get("shear_force_n")
    drive = Slave(Path(fmu_dir) / "FeederDrive.fmu", "drive", belt_shear_force_n=f)
    n = int(round(t_end / h))
    out = {k: np.empty(n + 1) for k in ("t", "i_a", "v_mps", "f_n")}
    try:
        t = 0.0
        for k in range(n + 1):
            i_a, v = drive.get("motor_current_rms_a", "belt_speed_mps")
            out["t"][k], out["i_a"][k], out["v_mps"][k], out["f_n"][k] = t, i_a, v, f
            if k == n:
                break
            drive.set(belt_shear_force_n=f)
            drive.fmu.doStep(t, h)
            (v,) = drive.get("belt_speed_mps")
            load.set(belt_speed_mps=v)
            load.fmu.doStep(t, h)
            (f,) = load.get("shear_force_n")
            t = (k + 1) * h
        starts = {n: drive.start[n] for n in ("load_resistance_n", "conveyor.load_mass_kg_m")}
    finally:
        drive.close()
        load.close()
    return out, starts


def rust_master(fmu_dir, starts, out_csv, t_end=T_END, h=H):
    exe = ROOT / "target" / "release" / "feeder-load-dem-master"
    with zipfile.ZipFile(Path(fmu_dir) / DEM_FMU) as z:
        key = tomllib.loads(z.read("resources/fill.toml").decode())["fill_key"]
    r = subprocess.run(
        [str(exe), "--drive-fmu", str(Path(fmu_dir) / "FeederDrive.fmu"),
         "--expect-fill-key", key,
         "--resistance-n", str(starts["load_resistance_n"]),
         "--load-mass-kg-m", str(starts["conveyor.load_mass_kg_m"]),
         "--t-end", str(t_end), "--macro-step", str(h), "--root", str(ROOT),
         "--scenario", str(DEM_SCENARIO),
         "--out", str(out_csv)],
        cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    with open(out_csv, newline="") as f:
        rows = list(csv.DictReader(f))
    col = lambda k: np.array([float(x[k]) for x in rows])
    return r.stderr, {"t": col("t_s"), "i_a": col("i_rms_a"), "v_mps": col("v_belt_mps"),
                      "f_n": col("f_load_n")}


@pytest.fixture(scope="module")
def dem_fmu(fmu_dir):
    return fmu_or_skip(fmu_dir, DEM_FMU)


# The FMI 2.0 call-order, bad-argument, independence, reset and FMU-state checks of
# test_fmi2_sequences.py, on the DEM FMU (≈ 0.2 s of DEM in all).
@pytest.fixture
def fmu(dem_fmu, tmp_path):
    return Fmu2(dem_fmu, tmp_path / "unpacked")


test_dem_instantiate_checks_arguments = seq.test_instantiate_checks_arguments
test_dem_out_of_order_calls_are_errors = seq.test_out_of_order_calls_are_errors
test_dem_bad_arguments_are_errors = seq.test_bad_arguments_are_errors
test_dem_instances_are_independent_and_reset_restores = (
    seq.test_instances_are_independent_and_reset_restores)
test_dem_fmu_state_round_trip = seq.test_fmu_state_round_trip


def test_dem_random_call_sequences_never_crash(dem_fmu):
    """tests/python/fmi2_fuzz.py on the DEM FMU: 4,000 calls (≈ 17 s; the drive and the
    surrogate get 10,000 per seed in test_fmi2_fuzz.py)."""
    n = 4000
    r = subprocess.run([sys.executable, str(Path(__file__).parent / "fmi2_fuzz.py"),
                        str(dem_fmu), "2026", str(n)],
                       capture_output=True, text=True, timeout=600, cwd=Path(__file__).parent)
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-4000:]}"
    counts = json.loads(r.stdout.strip().splitlines()[-1])["counts"]
    assert counts["fmi2DoStep"].get("0", 0) > 20, counts["fmi2DoStep"]
    assert counts["fmi2DoStep"].get("3", 0) > 20, counts["fmi2DoStep"]
    for fn, by_status in counts.items():
        assert "4" not in by_status, (fn, by_status)


def test_fmpy_validate(dem_fmu):
    problems = validate_fmu(str(dem_fmu))
    assert problems == [], "\n".join(problems)
    md = fmpy.read_model_description(str(dem_fmu))
    assert md.fmiVersion == "2.0" and md.coSimulation is not None
    names = {v.name: v for v in md.modelVariables}
    assert names["belt_speed_mps"].causality == "input"
    for o in ("shear_force_n", "discharge_mass_flow_tph", "gate_mass_flow_tph", "bed_height_m",
              "particles"):
        assert names[o].causality == "output", o
    fmpy_cli = Path(sys.executable).parent / "fmpy"
    r = subprocess.run([str(fmpy_cli), "validate", str(dem_fmu)], capture_output=True, text=True)
    assert r.returncode == 0 and "No problems found" in r.stdout, r.stdout + r.stderr


def test_fmutool_check(dem_fmu):
    fmutool = Path(sys.executable).parent / "fmutool"
    r = subprocess.run([str(fmutool), "-input", str(dem_fmu), "-check"],
                       capture_output=True, text=True)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert "seems to be compliant" in out, out
    assert "ERROR" not in out, out


def test_resources_ship_the_fill_of_the_scenario(dem_fmu):
    with zipfile.ZipFile(dem_fmu) as z:
        names = set(z.namelist())
        for r in ("scenario.toml", "fill.ckpt", "fill.toml"):
            assert f"resources/{r}" in names, names
        info = tomllib.loads(z.read("resources/fill.toml").decode())
        scen = tomllib.loads(z.read("resources/scenario.toml").decode())
        cal_name = scen["dem"].get("calibration_file", "dem_calibration.toml")
        if (DEM_SCENARIO.parent / cal_name).exists():
            # the friction in the FMU is the calibration file's, whatever it is at build time
            cal = tomllib.loads(z.read(f"resources/{cal_name}").decode())
            assert info["friction"] == [cal["mu_s_coal_coal"], cal["mu_s_coal_steel"],
                                        cal["mu_s_coal_rubber"], cal["mu_r"]]
    # the fill ends at the scenario's fill time, within one DEM step
    assert abs(info["t_switch_on_s"] - scen["dem"]["fill_time_s"]) <= info["time_step_s"]
    assert info["particles"] > 1000


def test_alone_at_rest_and_moving(dem_fmu):
    load = Slave(dem_fmu, "dem")
    try:
        # instantiation restores the shipped fill: no fill is computed here
        assert load.init_s < 10.0, load.init_s
        n0 = load.fmu.getInteger([load.vr["particles"]])[0]
        with zipfile.ZipFile(dem_fmu) as z:
            info = tomllib.loads(z.read("resources/fill.toml").decode())
        assert n0 == info["particles"]
        f0, fz0, dem_t0 = load.get("shear_force_n", "belt_vertical_load_n", "dem_time_s")
        assert f0 >= 0.0 and dem_t0 == 0.0
        # at rest the belt carries material: more than the bed in the outlet alone would weigh
        # at a 0.3 m layer over 1 m x 1 m, less than the weight of 20 t
        assert 0.3 * 1.0 * 1.0 * 900 * G < fz0 < 20e3 * G, fz0
        # steps shorter than the DEM step accumulate: 40 x 0.1 ms = 4 ms of DEM time
        t = 0.0
        for _ in range(40):
            load.fmu.doStep(t, 1e-4)  # fmpy raises on a status other than OK
            t += 1e-4
        (dem_t,) = load.get("dem_time_s")
        assert abs(dem_t - t) <= 0.5 * info["time_step_s"] + 1e-12, (dem_t, t)
        # belt at 0.7 m/s for 0.3 s: the material is dragged along
        load.set(belt_speed_mps=0.7)
        for _ in range(150):
            load.fmu.doStep(t, H)
            t += H
        f, q_gate, bed, dem_t = load.get("shear_force_n", "gate_mass_flow_tph", "bed_height_m",
                                         "dem_time_s")
        assert abs(dem_t - t) <= 0.5 * info["time_step_s"] + 1e-12
        assert f > 1e3, f
        assert q_gate > 0.0, q_gate
        assert 0.0 < bed < 2.0, bed
        # nothing is lost within 0.3 s (material reaches the discharge plane 2 m on later)
        assert load.fmu.getInteger([load.vr["particles"]])[0] == n0
    finally:
        load.close()


def test_fmpy_master_reproduces_rust_master(fmu_dir, dem_fmu, tmp_path):
    fmu_or_skip(fmu_dir, "FeederDrive.fmu")
    t0 = time.perf_counter()
    py, starts = fmpy_master(fmu_dir)
    wall_py = time.perf_counter() - t0
    report, rs = rust_master(fmu_dir, starts, tmp_path / "rust.csv")
    print(f"fmpy master {wall_py:.1f} s wall; {report.strip()}")
    assert len(py["t"]) == len(rs["t"])
    assert np.allclose(py["t"], rs["t"], atol=1e-9)
    # the belt broke away within the run (else the shear would not be exercised)
    assert rs["v_mps"][-1] > 0.01, rs["v_mps"][-1]
    assert rs["f_n"].max() > 5e3
    # motor current, sample by sample, within 1 % (of the local value, 1 A floor)
    di = np.abs(py["i_a"] - rs["i_a"]) / np.maximum(np.abs(rs["i_a"]), 1.0)
    assert di.max() < 0.01, (di.max(), py["t"][di.argmax()])
    # shear force within 1 % of its largest value in the run, sample by sample
    df = np.abs(py["f_n"] - rs["f_n"]) / rs["f_n"].max()
    assert df.max() < 0.01, (df.max(), py["t"][df.argmax()])
    # and the belt speed
    assert np.max(np.abs(py["v_mps"] - rs["v_mps"])) < 0.01 * 0.70


def test_fmu_state_get_set_repeats_the_steps(dem_fmu):
    load = Slave(dem_fmu, "dem", belt_speed_mps=0.3)
    outs = ["shear_force_mean_n", "belt_vertical_load_n", "gate_mass_flow_tph", "dem_time_s"]
    try:
        t = 0.0
        for _ in range(10):
            load.fmu.doStep(t, H)
            t += H
        s = load.fmu.getFMUstate()
        t_saved = t

        def run():
            nonlocal t
            rows = []
            for _ in range(20):
                load.fmu.doStep(t, H)
                t += H
                rows.append(load.get(*outs))
            return np.array(rows)

        first = run()
        load.fmu.setFMUstate(s)
        t = t_saved
        second = run()
        load.fmu.freeFMUstate(s)
        # the DEM is restored from its checkpoint: the same steps give the same forces
        np.testing.assert_allclose(second, first, rtol=1e-9, atol=1e-6)
    finally:
        load.close()


def test_fmi3_build_runs_as_the_fmi2_build(fmu_dir):
    """FeederLoadDEM_fmi3.fmu (the same library through FMI 3.0): fmpy validates it, and with one
    DEM thread (a fixed summation order) fmpy's FMI 3.0 run of 0.03 s of belt start gives the
    FMI 2.0 run's outputs to the last bit; its FMI 3.0 fuzz of 2,000 calls never crashes."""
    p2, p3 = fmu_or_skip(fmu_dir, DEM_FMU), fmu_or_skip(fmu_dir, DEM_FMU3)
    assert validate_fmu(str(p3)) == []
    md3 = fmpy.read_model_description(str(p3))
    assert md3.fmiVersion == "3.0"
    v2 = {v.name for v in fmpy.read_model_description(str(p2)).modelVariables}
    assert {v.name for v in md3.modelVariables} - {"time"} == v2
    inp = np.array([(0.0, 0.0), (0.03, 0.3)], dtype=[("time", float), ("belt_speed_mps", float)])
    out = ["shear_force_n", "belt_vertical_load_n", "discharged_mass_kg"]
    kw = dict(stop_time=0.03, step_size=2e-3, input=inp, output=out,
              start_values={"dem_threads": 1})
    r2 = fmpy.simulate_fmu(str(p2), **kw)
    r3 = fmpy.simulate_fmu(str(p3), **kw)
    for name in out:
        assert np.array_equal(r2[name], r3[name]), name
    assert r3["shear_force_n"].max() > 0.0
    r = subprocess.run([sys.executable, str(Path(__file__).parent / "fmi3_fuzz.py"), str(p3),
                        "2026", "2000"], capture_output=True, text=True, timeout=600,
                       cwd=Path(__file__).parent)
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stderr[-4000:]}"
    counts = json.loads(r.stdout.strip().splitlines()[-1])["counts"]
    assert all("4" not in v for v in counts.values()), counts
