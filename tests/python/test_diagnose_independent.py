"""`feeder diagnose` on recordings from the independent plant (tests/plant): a simulator of
the same machine that shares no code with the drivetrain crate (another motor model and fit,
another coupling fill law, elastic shafts, instrument models).

Default tier: one control and one catalogue effect of the development suite (seed 2026).
Slow tier (`tests/run --slow`, FEEDER_SLOW=1): the scored suite (seed 20261230, 40 recordings)
against the targets of docs/diagnose.md — ≥ 90 % right names, no false name on a control,
residual ≤ 3σ on ≥ 90 % of the right cases.
"""

import json
import os
import subprocess
import sys

import pytest

from conftest import ROOT

TESTS = ROOT / "tests"
FEEDER = ROOT / "target" / "release" / "feeder"
SLOW = os.environ.get("FEEDER_SLOW") == "1"


def _generate(out, seed, only=None):
    cmd = [sys.executable, "-m", "plant", "generate", str(out), "--jobs", "2", "--seed", str(seed)]
    if only:
        cmd += ["--only", *only]
    subprocess.run(cmd, cwd=TESTS, check=True, capture_output=True)
    with open(out / "truth.json") as f:
        truth = json.load(f)
    cases = truth["cases"] if "cases" in truth else truth
    return list(cases.values()) if isinstance(cases, dict) else cases


def _diagnose(csv, out_json):
    p = subprocess.run([str(FEEDER), "diagnose", str(csv), "--json", str(out_json)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    with open(out_json) as f:
        return json.load(f)


@pytest.fixture(scope="module")
def dev_cases(tmp_path_factory):
    out = tmp_path_factory.mktemp("plant_dev")
    cases = _generate(out, 2026, ["ctrl_loaded_3", "cold_2"])
    return out, {c["case"]: c for c in cases}


def test_control_from_the_plant_gets_no_finding(dev_cases):
    out, cases = dev_cases
    c = cases["ctrl_loaded_3"]
    d = _diagnose(out / c["file"], out / "ctrl.json")
    assert d["mode"] == "loaded"
    assert d["findings"] == [], d["findings"]
    # nothing the calibrated machine leaves: the residual at the noise — the data-sheet model
    # of another motor misses its run-up by a few A, so 3σ over the whole recording
    sigma = c["noise"]["i_motor_a"]
    assert d["rms_after_a"] <= 3.0 * sigma, (d["rms_after_a"], sigma)


def test_cold_oil_in_the_plant_is_named(dev_cases):
    out, cases = dev_cases
    c = cases["cold_2"]
    d = _diagnose(out / c["file"], out / "cold.json")
    assert [f["effect"] for f in d["findings"]] == ["cold_coupling_oil"], d["findings"]
    assert d["rms_after_a"] < d["rms_before_a"]
    assert d["rms_after_a"] <= 3.0 * c["noise"]["i_motor_a"]


@pytest.mark.skipif(not SLOW, reason="slow tier: tests/run --slow (≈ 50 min)")
def test_scored_suite_meets_the_targets(tmp_path):
    out = tmp_path / "plant_test"
    _generate(out, 20261230)
    p = subprocess.run([sys.executable, "-m", "plant.score", str(out), "--jobs", "1",
                        "--feeder", str(FEEDER)], cwd=TESTS, capture_output=True, text=True)
    print(p.stdout)
    assert p.returncode == 0, p.stderr[-2000:]
    with open(out / "score.json") as f:
        s = json.load(f)["summary"]
    assert s["errors"] == 0, s
    assert s["false_names_on_controls"] == 0, s
    assert s["right_fraction"] >= 0.9, s
    assert s["explained_at_noise_fraction"] >= 0.9, s
    assert s["foreign_wrong_name"] == 0, s
