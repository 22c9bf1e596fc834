"""fmpy as the co-simulation master of FeederDrive.fmu + FeederLoadSurrogate.fmu
(tests/python/cosim.py). Physics checks, independent of the code: at running speed the
surrogate gives the site shear, so the running current equals that of the drive alone under
a constant 90.89 kN; the breakaway level (1.25 × at standstill) holds the belt longer.
The comparison with the Rust master (`feeder startup`) is test_cosim_fmpy.py."""

import numpy as np
import fmpy

from conftest import fmu_or_skip
from cosim import run_cosim

T_END = 8.0


def breakaway_time(t, v, v_min=1e-3):
    moving = np.nonzero(v > v_min)[0]
    return t[moving[0]] if len(moving) else np.inf


def test_fmpy_master_drive_plus_surrogate(fmu_dir):
    fmu_or_skip(fmu_dir, "FeederDrive.fmu")
    fmu_or_skip(fmu_dir, "FeederLoadSurrogate.fmu")
    co = run_cosim(fmu_dir, t_end=T_END, h=1e-3)
    const = fmpy.simulate_fmu(str(fmu_dir / "FeederDrive.fmu"), stop_time=T_END, step_size=1e-3,
                              output=["motor_current_rms_a", "belt_speed_mps"])
    # the exchange happened: standstill at the breakaway level, running at the site level
    assert np.isclose(co["f_shear_n"][0], 1.25 * 90.89e3, rtol=1e-9)
    assert np.isclose(co["f_shear_n"][-1], 90.89e3, rtol=1e-9)
    # running current (last second) equal to the constant-shear run's
    last = co["t"] > T_END - 1.0
    last_c = const["time"] > T_END - 1.0
    i_co, i_c = co["i_a"][last].mean(), const["motor_current_rms_a"][last_c].mean()
    assert abs(i_co - i_c) < 0.005 * i_c, (i_co, i_c)
    # the higher static force delays the breakaway
    tb_co = breakaway_time(co["t"], co["v_mps"])
    tb_c = breakaway_time(const["time"], const["belt_speed_mps"])
    assert tb_c < tb_co < T_END, (tb_c, tb_co)
    assert co["v_mps"][-1] > 0.6

