"""Every FMU passes `fmpy validate` and `fmutool -check` (FMU Manipulation Toolbox)."""

import subprocess
import sys
from pathlib import Path

import fmpy
import pytest
from fmpy.validation import validate_fmu

from conftest import FMI2_FMUS, FMI3_FMUS, fmu_or_skip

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
