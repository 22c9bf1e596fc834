"""Shared fixtures: the FMUs are built by the project's own command (`feeder fmu build`)
once per session, so `tests/run` works on a clean clone. Cargo makes it a no-op when the
archives are up to date. Set FEEDER_FMU_DIR to test prebuilt archives instead."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
ROOT = Path(os.environ.get("FEEDER_ROOT", HERE.parents[1]))
sys.path.insert(0, str(HERE))

FMI2_FMUS = ["FeederLoadSurrogate.fmu", "FeederDrive.fmu"]
FMI3_FMUS = ["FeederDrive_fmi3.fmu", "FeederLoadSurrogate_fmi3.fmu"]
# The DEM load (tests in test_load_dem_fmu.py only: its doStep runs the DEM).
DEM_FMU = "FeederLoadDEM.fmu"
DEM_FMU3 = "FeederLoadDEM_fmi3.fmu"
# The scenario the tests' FeederLoadDEM.fmu ships: CV014 with the seed's soft coal (G 1e6,
# Δt 10 × the default's), so the FMI behaviour checks cost seconds, not minutes. The default
# scenario's physics is checked by the Rust tests and `feeder dem` / `feeder calibrate`.
DEM_SCENARIO = ROOT / "models" / "seed_g" / "cv014.toml"


@pytest.fixture(scope="session")
def fmu_dir():
    prebuilt = os.environ.get("FEEDER_FMU_DIR")
    if prebuilt:
        return Path(prebuilt)
    out = ROOT / "target" / "fmu"
    subprocess.run(
        ["cargo", "run", "--release", "--quiet", "--", "fmu", "build", "--out", str(out),
         "--dem-scenario", str(DEM_SCENARIO)],
        cwd=ROOT,
        check=True,
    )
    return out


def fmu_or_skip(fmu_dir, name):
    p = Path(fmu_dir) / name
    if not p.exists():
        pytest.fail(f"{p} was not built by `feeder fmu build`")
    return p
