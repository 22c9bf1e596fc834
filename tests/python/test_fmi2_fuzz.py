"""Randomized FMI 2.0 call sequences (>= 10,000 calls, fixed seeds) in a subprocess: the
process must never crash (a crash shows as a signal exit code)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import FMI2_FMUS, fmu_or_skip

HERE = Path(__file__).resolve().parent


@pytest.mark.parametrize("name", FMI2_FMUS)
@pytest.mark.parametrize("seed", [1, 2026])
def test_random_call_sequences_never_crash(fmu_dir, name, seed):
    path = fmu_or_skip(fmu_dir, name)
    n = 10_000
    r = subprocess.run(
        [sys.executable, str(HERE / "fmi2_fuzz.py"), str(path), str(seed), str(n)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=HERE,
    )
    assert r.returncode == 0, f"exit {r.returncode}\n{r.stdout[-2000:]}\n{r.stderr[-4000:]}"
    summary = json.loads(r.stdout.strip().splitlines()[-1])
    assert summary["calls"] >= n
    counts = summary["counts"]
    # the sequences reached every phase: steps succeeded and bad calls were refused
    assert counts["fmi2DoStep"].get("0", 0) > 50, counts["fmi2DoStep"]
    assert counts["fmi2DoStep"].get("3", 0) > 50, counts["fmi2DoStep"]
    assert counts["fmi2SetReal"].get("0", 0) > 0
    # no call was fatal: there is no panic to catch in these models
    for fn, by_status in counts.items():
        assert "4" not in by_status, (fn, by_status)
