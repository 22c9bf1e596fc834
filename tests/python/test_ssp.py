"""FeederStartup.ssp (written by `feeder fmu build`) as fmpy reads it: the SSD and every
parameter set validate against the SSP 1.0 schemas that ship with fmpy; every connector is a
variable of its FMU with the same causality and unit, and the two ends of each connection
carry the same unit; `fmpy.ssp.simulate_ssp` runs every parameter set and reproduces the
start-up figures of `feeder startup` for the same scenario within 0.5 % (inrush peak,
running current; the time to full speed within two 2 ms steps). fmpy's master is Jacobi
(both FMUs from the values at the start of the step), `feeder startup`'s Gauss-Seidel: the
difference is one macro step of lag in the shear force, which moves these figures by less
than the bound."""

import csv
import subprocess
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd, read_ssv

from conftest import ROOT, fmu_or_skip

SSP = "FeederStartup.ssp"
H = 2e-3
T_FULL = 15.0
T_EMPTY = 8.0
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
# parameter set -> (scenario argument of `feeder startup`, which of its two runs)
SETS = {
    "cv014_full_hopper": (None, "startup.csv"),
    "cv014_empty_belt": (None, "startup_empty.csv"),
    "cv013_before_full_hopper": ("models/cv013_before.toml", "startup.csv"),
}


@pytest.fixture(scope="module")
def ssp(fmu_dir):
    return fmu_or_skip(fmu_dir, SSP)


def ssv_names(path):
    with zipfile.ZipFile(path) as z:
        return sorted(n for n in z.namelist() if n.endswith(".ssv"))


def test_ssd_and_parameter_sets_validate(ssp):
    ssd = read_ssd(str(ssp), validate=True)
    assert ssd.version == "1.0"
    assert sorted(e.name for e in ssd.system.elements) == ["drive", "load"]
    names = ssv_names(ssp)
    assert sorted(f"resources/{s}.ssv" for s in SETS) == names
    for n in names:
        ps = read_ssv(str(ssp), resource=n, validate=True)
        assert ps.parameters, n
    # the default binding is the default scenario's full hopper
    binding = ssd.system.parameterBindings[0]
    assert binding.source == "resources/cv014_full_hopper.ssv"


def _fmu_variables(ssp, tmp_path, source):
    with zipfile.ZipFile(ssp) as z:
        z.extract(source, tmp_path)
    md = read_model_description(str(tmp_path / source), validate=False)
    units = {u.name: u for u in md.unitDefinitions}
    return {v.name: v for v in md.modelVariables}, units


def test_connectors_units_and_parameters_match_the_fmus(ssp, tmp_path):
    with zipfile.ZipFile(ssp) as z:
        root = ET.fromstring(z.read("SystemStructure.ssd"))
        ssvs = {n: ET.fromstring(z.read(n)) for n in ssv_names(ssp)}
    ssd_units = {u.get("name"): u.find("ssc:BaseUnit", NS).attrib
                 for u in root.findall("ssd:Units/ssc:Unit", NS)}
    unit_of = {}
    tables = {}
    for comp in root.findall("ssd:System/ssd:Elements/ssd:Component", NS):
        name = comp.get("name")
        vars_, fmu_units = _fmu_variables(ssp, tmp_path, comp.get("source"))
        tables[name] = vars_
        for con in comp.findall("ssd:Connectors/ssd:Connector", NS):
            v = vars_[con.get("name")]
            assert v.causality == con.get("kind"), (name, con.get("name"))
            real = con.find("ssc:Real", NS)
            unit = real.get("unit") if real is not None else None
            assert (unit or None) == (v.unit or None), (name, con.get("name"), unit, v.unit)
            if unit:
                # the SSD's unit definition is the FMU's
                bu = fmu_units[unit].baseUnit
                for k, e in ssd_units[unit].items():
                    got = float(getattr(bu, k))
                    assert got == pytest.approx(float(e), rel=1e-12), (unit, k)
            unit_of[(name, con.get("name"))] = unit
    conns = root.findall("ssd:System/ssd:Connections/ssd:Connection", NS)
    assert len(conns) == 2
    for c in conns:
        a = (c.get("startElement"), c.get("startConnector"))
        b = (c.get("endElement"), c.get("endConnector"))
        assert unit_of[a] == unit_of[b], (a, b)
    # belt speed drive -> load, shear force load -> drive
    pairs = {((c.get("startElement"), c.get("startConnector")), (c.get("endElement"), c.get("endConnector")))
             for c in conns}
    assert pairs == {(("drive", "belt_speed_mps"), ("load", "belt_speed_mps")),
                     (("load", "shear_force_n"), ("drive", "belt_shear_force_n"))}
    # every parameter value names a settable variable of its FMU, in its unit and range
    for n, ps in ssvs.items():
        for p in ps.findall("ssv:Parameters/ssv:Parameter", NS):
            comp, var = p.get("name").split(".", 1)
            v = tables[comp][var]
            assert v.causality in ("parameter", "input"), (n, p.get("name"))
            real = p.find("ssv:Real", NS)
            assert (real.get("unit") or None) == (v.unit or None), (n, p.get("name"))
            x = float(real.get("value"))
            if v.min is not None:
                assert x >= float(v.min), (n, p.get("name"))
            if v.max is not None:
                assert x <= float(v.max), (n, p.get("name"))


def _startup(scenario, fmu_dir, out):
    cmd = ["cargo", "run", "--release", "--quiet", "--", "startup", "--drive", "fmu",
           "--fmu-dir", str(fmu_dir), "--out", str(out), "--quiet", "--no-site-curve",
           "--t-end", str(T_FULL), "--t-end-empty", str(T_EMPTY), "--macro-step", str(H)]
    if scenario:
        cmd.insert(6, str(ROOT / scenario))
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, text=True)


def _figures(t, i_rms, i_cycle, v):
    full = np.nonzero(v >= 0.95 * 0.70)[0]
    last = t > t[-1] - 2.0
    return {"inrush_a": float(i_cycle.max()), "running_a": float(i_rms[last].mean()),
            "full_speed_s": float(t[full[0]]) if len(full) else np.inf}


@pytest.mark.parametrize("name", sorted(SETS))
def test_simulate_ssp_reproduces_feeder_startup(ssp, fmu_dir, tmp_path, name):
    scenario, csv_name = SETS[name]
    t_end = T_EMPTY if "empty" in name else T_FULL
    ps = read_ssv(str(ssp), resource=f"resources/{name}.ssv")
    r = simulate_ssp(str(ssp), stop_time=t_end, step_size=H, parameter_set=ps)
    # fmpy labels each row with the time at the start of the step it has just completed
    t_py = r["time"] + H
    py = _figures(t_py, r["drive.motor_current_rms_a"], r["drive.motor_current_cycle_rms_a"],
                  r["drive.belt_speed_mps"])
    _startup(scenario, fmu_dir, tmp_path)
    with open(tmp_path / csv_name, newline="") as f:
        rows = list(csv.DictReader(f))
    col = lambda k: np.array([float(x[k]) for x in rows])
    rs = _figures(col("t_s"), col("i_motor_a"), col("i_rms_cycle_a"), col("v_belt_mps"))
    for k in ("inrush_a", "running_a"):
        assert abs(py[k] / rs[k] - 1) < 0.005, (name, k, py[k], rs[k])
    assert np.isfinite(rs["full_speed_s"]), rs
    assert abs(py["full_speed_s"] - rs["full_speed_s"]) <= 2 * H + 1e-9, (name, py, rs)


SSP_DEM = "FeederStartupDEM.ssp"


def test_dem_package_validates_and_runs_as_the_fmpy_master(fmu_dir):
    """FeederStartupDEM.ssp (the drive coupled to FeederLoadDEM.fmu, the tests' soft-coal
    scenario) validates, and `simulate_ssp` over the first 0.7 s — switch-on, breakaway, the
    shear building up — gives the current of the Gauss-Seidel fmpy master of
    test_load_dem_fmu.py within 0.5 % sample by sample, the shear within 2 % of its largest
    value (fmpy's SSP master is Jacobi: the load sees the belt speed one 2 ms step later;
    measured 1.0 %)."""
    from test_load_dem_fmu import fmpy_master

    ssp = fmu_or_skip(fmu_dir, SSP_DEM)
    ssd = read_ssd(str(ssp), validate=True)
    assert sorted(e.name for e in ssd.system.elements) == ["drive", "load"]
    [name] = ssv_names(ssp)
    ps = read_ssv(str(ssp), resource=name, validate=True)
    r = simulate_ssp(str(ssp), stop_time=0.7, step_size=H, parameter_set=ps)
    py, _ = fmpy_master(fmu_dir, t_end=0.7, h=H)
    n = len(r)
    assert n == len(py["t"]) - 1
    i_ssp, i_ref = r["drive.motor_current_rms_a"], py["i_a"][1:]
    di = np.abs(i_ssp - i_ref) / np.maximum(i_ref, 1.0)
    assert di.max() < 0.005, (di.max(), di.argmax())
    f_ssp, f_ref = r["load.shear_force_n"], py["f_n"][1:]
    assert f_ref.max() > 5e3, "the belt broke away and the DEM shear built up"
    assert np.abs(f_ssp - f_ref).max() < 0.02 * f_ref.max()
