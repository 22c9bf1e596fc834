"""Every FMU passes `fmpy validate` and `fmutool -check` (FMU Manipulation Toolbox)."""

import subprocess
import sys
from pathlib import Path

import fmpy
import pytest
from fmpy.validation import validate_fmu

from conftest import DEM_FMU, DEM_FMU3, FMI2_FMUS, FMI3_FMUS, fmu_or_skip

ALL = FMI2_FMUS + FMI3_FMUS


def built(fmu_dir):
    return sorted(p.name for p in Path(fmu_dir).glob("*.fmu"))


def test_every_expected_fmu_is_built(fmu_dir):
    names = built(fmu_dir)
    missing = [n for n in ALL if n not in names]
    assert not missing, f"not built: {missing} (built: {names})"


@pytest.mark.parametrize("name", ALL)
def test_fmpy_validate(fmu_dir, name):
    path = fmu_or_skip(fmu_dir, name)
    problems = validate_fmu(str(path))
    assert problems == [], "\n".join(problems)
    md = fmpy.read_model_description(str(path))
    assert md.coSimulation is not None
    expected = "3.0" if name in FMI3_FMUS else "2.0"
    assert md.fmiVersion == expected


@pytest.mark.parametrize("name", ALL)
def test_fmutool_check(fmu_dir, name):
    path = fmu_or_skip(fmu_dir, name)
    fmutool = Path(sys.executable).parent / "fmutool"
    r = subprocess.run([str(fmutool), "-input", str(path), "-check"], capture_output=True, text=True)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out
    assert "seems to be compliant" in out, out
    assert "ERROR" not in out, out


@pytest.mark.parametrize("name", ALL)
def test_fmpy_cli_validate(fmu_dir, name):
    path = fmu_or_skip(fmu_dir, name)
    fmpy_cli = Path(sys.executable).parent / "fmpy"
    r = subprocess.run([str(fmpy_cli), "validate", str(path)], capture_output=True, text=True)
    assert r.returncode == 0 and "No problems found" in r.stdout, r.stdout + r.stderr


# SI value of one unit of each quantity, derived independently of the FMU's table:
# (kg, m, s, A, K, rad) exponents, factor, offset
SI = {
    "rpm": ((0, 0, -1, 0, 0, 1), 2 * 3.141592653589793 / 60, 0.0),
    "degC": ((0, 0, 0, 0, 1, 0), 1.0, 273.15),
    "deg": ((0, 0, 0, 0, 0, 1), 3.141592653589793 / 180, 0.0),
    "t/h": ((1, 0, -1, 0, 0, 0), 1000 / 3600, 0.0),
    "N": ((1, 1, -2, 0, 0, 0), 1.0, 0.0),
    "W": ((1, 2, -3, 0, 0, 0), 1.0, 0.0),
    "V": ((1, 2, -3, -1, 0, 0), 1.0, 0.0),
    "A": ((0, 0, 0, 1, 0, 0), 1.0, 0.0),
    "m/s": ((0, 1, -1, 0, 0, 0), 1.0, 0.0),
}


@pytest.mark.parametrize("name", ALL + [DEM_FMU, DEM_FMU3])
def test_units_convert_as_fmpy_reads_them(fmu_dir, name):
    """Every variable's unit has a BaseUnit as fmpy parses it; the non-SI units convert."""
    md = fmpy.read_model_description(str(fmu_or_skip(fmu_dir, name)))
    units = {u.name: u for u in md.unitDefinitions}
    for v in md.modelVariables:
        if v.unit is None:
            continue
        u = units[v.unit]
        assert u.baseUnit is not None, f"{v.name}: unit {v.unit} without BaseUnit"
        if v.displayUnit is not None:
            assert v.displayUnit in [d.name for d in u.displayUnits], (v.name, v.displayUnit)
    for uname, (exps, factor, offset) in SI.items():
        if uname not in units:
            continue
        b = units[uname].baseUnit
        got = tuple(int(getattr(b, k)) for k in ("kg", "m", "s", "A", "K", "rad"))
        assert got == exps, (uname, got)
        assert abs(b.factor - factor) <= 1e-12 * factor, (uname, b.factor)
        assert abs(b.offset - offset) <= 1e-9, (uname, b.offset)


@pytest.mark.parametrize("name", ALL + [DEM_FMU, DEM_FMU3])
def test_each_archive_documents_itself(fmu_dir, name):
    """documentation/index.html names every variable, each variable has a description, and the
    icon is where its FMI version puts it (2.0: model.png, 3.0: terminalsAndIcons/icon.png)."""
    import zipfile

    path = fmu_or_skip(fmu_dir, name)
    md = fmpy.read_model_description(str(path))
    with zipfile.ZipFile(path) as z:
        html = z.read("documentation/index.html").decode()
        icon = "terminalsAndIcons/icon.png" if md.fmiVersion == "3.0" else "model.png"
        assert z.read(icon)[:8] == b"\x89PNG\r\n\x1a\n"
    for v in md.modelVariables:
        if v.name == "time":
            continue
        assert v.description and v.description.strip(), f"{v.name} has no description"
        assert f"<code>{v.name}</code>" in html, f"{v.name} missing from documentation/index.html"
