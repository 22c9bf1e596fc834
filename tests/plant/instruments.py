"""Instrument models applied to the fine-grid (0.5 ms) plant signals.

Channel kinds: "rms" channels (current, voltage) are the true RMS of the instantaneous signal over
the sample interval ending at the sample time; "mean" channels (speeds, power, force) the interval
mean. Integrals use the trapezoid rule on the fine grid (exact for the harmonics below 1 kHz).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter

COLUMNS = ("i_motor_a", "v_line_v", "n_motor_rpm", "v_belt_mps", "p_kw", "f_shear_kn")
KIND = {"i_motor_a": "rms", "v_line_v": "rms", "n_motor_rpm": "mean", "v_belt_mps": "mean",
        "p_kw": "mean", "f_shear_kn": "mean"}
NOISE = {"i_motor_a": 1.3, "v_line_v": 1.5, "n_motor_rpm": 1.5, "v_belt_mps": 0.003, "p_kw": 0.3,
         "f_shear_kn": 0.5}
QUANT = {"i_motor_a": 0.1, "v_line_v": 0.1, "n_motor_rpm": 1.0, "v_belt_mps": 0.001, "p_kw": 0.1,
         "f_shear_kn": 0.1}
DECIMALS = {"i_motor_a": 1, "v_line_v": 1, "n_motor_rpm": 0, "v_belt_mps": 3, "p_kw": 1, "f_shear_kn": 1}


def _cumtrapz(x, dt):
    c = np.empty_like(x)
    c[0] = 0.0
    np.cumsum(0.5 * (x[1:] + x[:-1]) * dt, out=c[1:])
    return c


def interval_stat(x, dt, n_sub, kind):
    """x on the fine grid (first point = start of the first interval); one value per interval."""
    y = x * x if kind == "rms" else x
    c = _cumtrapz(y, dt)
    ends = np.arange(n_sub, len(x), n_sub)
    m = (c[ends] - c[ends - n_sub]) / (n_sub * dt)
    return np.sqrt(np.maximum(m, 0.0)) if kind == "rms" else m


def rms_detector(x, dt, n_sub, tau):
    """Exponential RMS detector (clamp meter): mean square through a first-order lag of time
    constant tau, then the square root; read at the sample instants. Exact discretisation for a
    piecewise-linear mean square between the fine-grid points."""
    q = x * x
    a = math.exp(-dt / tau)
    b1 = 1.0 - tau / dt * (1.0 - a)           # weight of the new point
    b0 = (1.0 - a) - b1                        # weight of the old point
    m = np.empty_like(q)
    m[0] = 0.0
    # first-order recursion: y[k+1] = a*y[k] + b0*q[k] + b1*q[k+1]
    u = b0 * q[:-1] + b1 * q[1:]
    m[1:] = lfilter([1.0], [1.0, -a], u)
    ends = np.arange(n_sub, len(x), n_sub)
    return np.sqrt(np.maximum(m[ends], 0.0))


def measure(fine, dt, n_sub, columns, rng, noise, meter_tau=None, quantise=True):
    """fine: dict of fine-grid physical signals keyed by column name (SI-ish display units).
    Returns dict column -> noisy, quantised samples (rng None: noise-free; quantise False: the
    instrument's reading before its display resolution)."""
    out = {}
    for col in columns:
        x = fine[col]
        if col == "i_motor_a" and meter_tau:
            v = rms_detector(x, dt, n_sub, meter_tau)
        else:
            v = interval_stat(x, dt, n_sub, KIND[col])
        if rng is not None:
            v = v + rng.normal(0.0, noise[col], size=v.shape)
        if KIND[col] == "rms":
            v = np.maximum(v, 0.0)
        if quantise:
            q = QUANT[col]
            v = np.round(v / q) * q + 0.0
        out[col] = v
    return out


def write_csv(path, t, data, columns):
    fmt_t = "{:.3f}"
    fmts = ["{:.%df}" % DECIMALS[c] for c in columns]
    lines = [",".join(("t_s",) + tuple(columns))]
    cols = [data[c] for c in columns]
    for k in range(len(t)):
        row = [fmt_t.format(t[k])] + [f.format(col[k]) for f, col in zip(fmts, cols)]
        lines.append(",".join(s if s not in ("-0", "-0.0", "-0.00", "-0.000") else s[1:] for s in row))
    with open(path, "w", newline="\n") as fh:
        fh.write("\n".join(lines) + "\n")
