"""Shear carried by the skirts past the gate, from `feeder dem` runs that differ only in how far
past the gate the skirts (and the discharge plane) reach.

Usage: python3 skirt_drag.py OUT_DIR:DISTANCE_M [OUT_DIR:DISTANCE_M ...]
e.g.   python3 lab/experiments/skirt_length/skirt_drag.py out/dem-ds2:2 out/dem-ds4:4 out/dem-ds6.28:6.28

Each run: means over the last 2.5 s (the calibration's window) of the belt shear and the wall
forces, standard errors from 10 block means. Then the least-squares line shear = a + q·d over the
runs: q is the drag of one metre of skirts on the stream past the gate, beside DIN 22101's
skirt-board estimate μ2·ρ·g·h²·l (`feeder calc`: 24.787 kN over 7.28 m, μ2 0.6, ρ 800, h 0.850 m).
"""
import csv
import math
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from dem_window import block_stats  # noqa: E402

WINDOW_S = 2.5
BLOCKS = 10
DIN_KN_PER_M = 24.787 / 7.28
SITE_SKIRTS_M = 7.28
SITE_SHEAR_KN = 90.89
KEYS = ["f_shear_kn", "fx_skirts_kn", "fx_hopper_kn", "fx_gate_kn", "mass_flow_gate_tph",
        "mass_flow_discharge_tph", "bed_height_m", "particles"]


def window_stats(path):
    rows = list(csv.DictReader(open(path)))
    t_end = max(float(r["t_s"]) for r in rows)
    win = [r for r in rows if float(r["t_s"]) > t_end - WINDOW_S + 1e-9]
    return t_end, {k: block_stats(win, k, BLOCKS)[:2] for k in KEYS}


def main(args):
    runs = []
    for a in args:
        d, dist = a.rsplit(":", 1)
        t_end, s = window_stats(f"{d}/feeder_dem.csv")
        runs.append((float(dist), d, t_end, s))
    runs.sort()
    print(f"{'skirts past gate [m]':>20} {'shear [kN]':>16} {'skirts Fx [kN]':>16} "
          f"{'gate flow [t/h]':>16} {'discharge [t/h]':>16} {'bed [m]':>8} {'spheres':>8}  run")
    for dist, d, t_end, s in runs:
        f, fse = s["f_shear_kn"]
        k, kse = s["fx_skirts_kn"]
        print(f"{dist:20.2f} {f:9.2f} ± {fse:4.2f} {k:9.2f} ± {kse:4.2f} "
              f"{s['mass_flow_gate_tph'][0]:16.0f} {s['mass_flow_discharge_tph'][0]:16.0f} "
              f"{s['bed_height_m'][0]:8.3f} {s['particles'][0]:8.0f}  {d} ({t_end - WINDOW_S:.1f}–{t_end:.1f} s)")
    if len(runs) < 2:
        return
    # weighted least squares y = a + q·d
    def line(key):
        w = [1.0 / max(r[3][key][1], 1e-6) ** 2 for r in runs]
        x = [r[0] for r in runs]
        y = [r[3][key][0] for r in runs]
        sw = sum(w)
        xm = sum(wi * xi for wi, xi in zip(w, x)) / sw
        ym = sum(wi * yi for wi, yi in zip(w, y)) / sw
        sxx = sum(wi * (xi - xm) ** 2 for wi, xi in zip(w, x))
        q = sum(wi * (xi - xm) * (yi - ym) for wi, xi, yi in zip(w, x, y)) / sxx
        return ym - q * xm, q, math.sqrt(1.0 / sxx), sw, xm, sxx

    a, q, q_se, sw, xm, sxx = line("f_shear_kn")
    _, qk, qk_se, _, _, _ = line("fx_skirts_kn")
    print(f"\ndrag of the skirts past the gate: from the belt shear q = {q:.2f} ± {q_se:.2f} kN/m, "
          f"from the skirts' own Fx {qk:.2f} ± {qk_se:.2f} kN/m "
          f"(DIN 22101 skirt-board estimate {DIN_KN_PER_M:.2f} kN/m)")
    ext = a + q * SITE_SKIRTS_M
    ext_se = math.sqrt(1.0 / sw + (SITE_SKIRTS_M - xm) ** 2 / sxx)
    print(f"shear at the site's {SITE_SKIRTS_M} m of skirts: {ext:.2f} ± {ext_se:.2f} kN "
          f"(site {SITE_SHEAR_KN}: {100 * (ext / SITE_SHEAR_KN - 1):+.1f} %); "
          f"at the DEM's 2 m: {a + 2 * q:.2f} kN ({100 * ((a + 2 * q) / SITE_SHEAR_KN - 1):+.1f} %)")


if __name__ == "__main__":
    main(sys.argv[1:])
