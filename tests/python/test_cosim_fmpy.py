"""fmpy as the master of FeederDrive.fmu + FeederLoadSurrogate.fmu (tests/python/cosim.py,
Gauss-Seidel) reproduces the Rust master of `feeder startup` (crates/feeder-cosim) within 1 %: the
current trace, the inrush peak, the breakaway, the time to full speed and the running
current. Both runs use the same archives (`--fmu-dir`) and the same 2 ms macro step; the
Rust run steps the surrogate table in process, fmpy through its FMU."""

import csv
import subprocess

import numpy as np

from conftest import ROOT, fmu_or_skip
from cosim import run_cosim

T_END = 8.0
H = 2e-3
V_FULL = 0.95 * 0.70  # m/s, "full speed" as in the report


def rust_master(fmu_dir, out):
    r = subprocess.run(
        ["cargo", "run", "--release", "--quiet", "--", "startup", "--drive", "fmu",
         "--fmu-dir", str(fmu_dir), "--out", str(out), "--quiet",
         "--t-end", str(T_END), "--macro-step", str(H)],
        cwd=ROOT, check=True, capture_output=True, text=True)
    with open(out / "startup.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    col = lambda k: np.array([float(x[k]) for x in rows])
    return r.stdout, {"t": col("t_s"), "i_a": col("i_motor_a"), "v_mps": col("v_belt_mps"),
                      "i_cycle_a": col("i_rms_cycle_a")}


def first(t, mask):
    k = np.nonzero(mask)[0]
    return t[k[0]] if len(k) else np.inf


def test_fmpy_master_reproduces_rust_master(fmu_dir, tmp_path):
    fmu_or_skip(fmu_dir, "FeederDrive.fmu")
    fmu_or_skip(fmu_dir, "FeederLoadSurrogate.fmu")
    report, rs = rust_master(fmu_dir, tmp_path)
    assert "FeederDrive FMU" in report
    py = run_cosim(fmu_dir, t_end=T_END, h=H)
    assert len(py["t"]) == len(rs["t"])
    assert np.allclose(py["t"], rs["t"], atol=1e-9)
    # inrush peak of the one-cycle RMS current (the reported current is that RMS)
    pk_py, pk_rs = py["i_a"].max(), rs["i_a"].max()
    assert abs(pk_py / pk_rs - 1) < 0.01, (pk_py, pk_rs)
    # breakaway and time to full speed
    tb_py, tb_rs = first(py["t"], py["v_mps"] > 1e-3), first(rs["t"], rs["v_mps"] > 1e-3)
    assert abs(tb_py / tb_rs - 1) < 0.01, (tb_py, tb_rs)
    tf_py, tf_rs = first(py["t"], py["v_mps"] >= V_FULL), first(rs["t"], rs["v_mps"] >= V_FULL)
    assert tf_rs < T_END and abs(tf_py / tf_rs - 1) < 0.01, (tf_py, tf_rs)
    # running current: mean of the last 2 s
    last = py["t"] > T_END - 2.0
    i_py, i_rs = py["i_a"][last].mean(), rs["i_a"][last].mean()
    assert abs(i_py / i_rs - 1) < 0.01, (i_py, i_rs)
    # the whole trace after the inrush, sample by sample, within 1 % of the rated current
    after = py["t"] > 0.5
    assert np.max(np.abs(py["i_a"][after] - rs["i_a"][after])) < 0.01 * 147.0
