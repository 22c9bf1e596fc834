"""FeederDrive.fmu simulated by fmpy (the importer users have) against `feeder drive` (the
drivetrain stepped in process by the CLI) for the same prescribed load: the current traces
agree within 0.5 %. And the FMI 3.0 build gives the same trace as the FMI 2.0 one."""

import csv
import os
import subprocess

import numpy as np
import fmpy

from conftest import ROOT, fmu_or_skip

SHEAR_KN = 90.89  # site horizontal shear (reference-data §4)
RESISTANCE_KN = 45.82  # conveyor resistances (reference-data §3)
T_END = 8.0


def feeder_drive_csv(tmp_path):
    out = tmp_path / "drive.csv"
    # FEEDER_BIN: an already built `feeder` binary (else cargo runs the current source)
    exe = [os.environ["FEEDER_BIN"]] if os.environ.get("FEEDER_BIN") else [
        "cargo", "run", "--release", "--quiet", "--"]
    r = subprocess.run(
        exe + ["drive", "--shear-kn", str(SHEAR_KN), "--resistance-kn", str(RESISTANCE_KN),
               "--t-end", str(T_END), "--dt", "0.01", "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True,
    )
    assert r.returncode == 0, f"feeder drive failed:\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["t_s"]) for r in rows])
    i = np.array([float(r["i_motor_a"]) for r in rows])
    v = np.array([float(r["v_belt_mps"]) for r in rows])
    return t, i, v


def simulate(path, step=1e-3):
    # the shear force is an input of the FMU: prescribe it as a signal (constant here, the
    # load `feeder drive` applies)
    signal = np.array([(0.0, SHEAR_KN * 1e3), (T_END, SHEAR_KN * 1e3)],
                      dtype=[("time", float), ("belt_shear_force_n", float)])
    return fmpy.simulate_fmu(
        str(path), stop_time=T_END, step_size=step, output_interval=0.01, input=signal,
        start_values={"load_resistance_n": RESISTANCE_KN * 1e3},
        output=["motor_current_rms_a", "belt_speed_mps", "power_factor"],
    )


def test_fmpy_current_trace_matches_feeder_drive(fmu_dir, tmp_path):
    t_cli, i_cli, v_cli = feeder_drive_csv(tmp_path)
    r = simulate(fmu_or_skip(fmu_dir, "FeederDrive.fmu"))
    t, i = r["time"], r["motor_current_rms_a"]
    i_on_cli = np.interp(t_cli, t, i)
    mask = t_cli >= 0.02  # after the first mains cycle (the RMS window)
    rel = np.abs(i_on_cli[mask] - i_cli[mask]) / np.maximum(np.abs(i_cli[mask]), 1.0)
    assert rel.max() <= 0.005, f"max deviation {rel.max():.4%} at t = {t_cli[mask][rel.argmax()]} s"
    # and the run is the physical start, not two equal zeros: an inrush of several times the
    # rated current (≈ 147 A, reference-data §8) and a belt that reaches running speed
    assert i_cli.max() > 4 * 147.0
    assert np.interp(T_END, t, r["belt_speed_mps"]) > 0.6


def test_fmi3_build_gives_the_same_trace(fmu_dir):
    r2 = simulate(fmu_or_skip(fmu_dir, "FeederDrive.fmu"), step=2e-3)
    r3 = simulate(fmu_or_skip(fmu_dir, "FeederDrive_fmi3.fmu"), step=2e-3)
    for name in ("motor_current_rms_a", "belt_speed_mps", "power_factor"):
        assert np.allclose(r2[name], r3[name], rtol=1e-12, atol=1e-9), name
