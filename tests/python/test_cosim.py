"""fmpy as the co-simulation master of FeederDrive.fmu + FeederLoadSurrogate.fmu
(tests/python/cosim.py). Physics checks, independent of the code: the load the drive sees is
the table of models/load_surrogate.toml read here with its documented bilinear rule; at
running speed the running current equals that of the drive alone under a constant shear of
the table's running level; a standstill level above the running level holds the belt longer,
one below it lets it go sooner. The comparison with the Rust master (`feeder startup`) is
test_cosim_fmpy.py."""

import tomllib
from pathlib import Path

import numpy as np
import fmpy

from conftest import fmu_or_skip
from cosim import run_cosim

T_END = 8.0


def breakaway_time(t, v, v_min=1e-3):
    moving = np.nonzero(v > v_min)[0]
    return t[moving[0]] if len(moving) else np.inf


TABLE = Path(__file__).resolve().parents[2] / "models" / "load_surrogate.toml"


def table_force_n(v, a=0.0):
    """Bilinear in (|speed|, acceleration), constant beyond the end points (the file's
    stated layout)."""
    t = tomllib.loads(TABLE.read_text())
    sp, ac = np.array(t["speed_mps"], float), np.array(t["accel_mps2"], float)
    f = np.array(t["force_kn"], float) * 1e3
    by_speed = [np.interp(abs(v), sp, f[:, j]) for j in range(len(ac))]
    return float(np.interp(a, ac, by_speed))


def test_fmpy_master_drive_plus_surrogate(fmu_dir):
    fmu_or_skip(fmu_dir, "FeederDrive.fmu")
    fmu_or_skip(fmu_dir, "FeederLoadSurrogate.fmu")
    co = run_cosim(fmu_dir, t_end=T_END, h=1e-3)
    f_run = table_force_n(co["v_mps"][-1])
    const = fmpy.simulate_fmu(str(fmu_dir / "FeederDrive.fmu"), stop_time=T_END, step_size=1e-3,
                              start_values={"belt_shear_force_n": f_run},
                              output=["motor_current_rms_a", "belt_speed_mps"])
    # the exchange happened: the table's standstill level at rest, its running level at speed
    f_rest = table_force_n(0.0)
    assert np.isclose(co["f_shear_n"][0], f_rest, rtol=1e-6, atol=1.0)
    assert np.isclose(co["f_shear_n"][-1], f_run, rtol=1e-3)
    # running current (last second) equal to the constant-shear run's
    last = co["t"] > T_END - 1.0
    last_c = const["time"] > T_END - 1.0
    i_co, i_c = co["i_a"][last].mean(), const["motor_current_rms_a"][last_c].mean()
    assert abs(i_co - i_c) < 0.005 * i_c, (i_co, i_c)
    # a static level above the running level delays the breakaway, one below advances it
    tb_co = breakaway_time(co["t"], co["v_mps"])
    tb_c = breakaway_time(const["time"], const["belt_speed_mps"])
    assert tb_co < T_END, tb_co
    if f_rest > 1.02 * f_run:
        assert tb_c < tb_co, (tb_c, tb_co)
    elif f_rest < 0.98 * f_run:
        assert tb_co < tb_c, (tb_c, tb_co)
    assert co["v_mps"][-1] > 0.6

