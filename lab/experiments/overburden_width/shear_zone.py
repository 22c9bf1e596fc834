"""The belt shear as the load through the outlet times an equivalent friction, from `feeder dem`
runs (feeder_dem.csv), beside Roberts / AS 3774 Method 2 (seed 8.4.2: Ff = μE·Vf).

Usage: python3 shear_zone.py OUT_DIR[:SITE_TPH] [OUT_DIR[:SITE_TPH] ...] [--window A B]
e.g.   python3 lab/experiments/overburden_width/shear_zone.py \
           out/dem-fw-cv014:2995 out/dem-fw-cv013_before:2374 out/dem-fw-cv404:3093

Each run: means over the window (default: the last 3 s, the prediction protocol's 15–18 s) of
the belt shear, the load through the outlet (CSV `outlet_load_kn`) and the gate flow, each ± the
standard error of 6 block means; the DEM's equivalent friction μE = mean shear / mean load; the
load at which that μE gives the site's 90.89 kN, beside Method 2's Vf (123.38 kN at BF 0.95 m) and
the servo's default target at the outlet width (110.25 kN at 0.89 m).
"""
import csv
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from dem_window import block_stats  # noqa: E402

BLOCKS = 6
SITE_SHEAR_KN = 90.89
METHOD2_VF_KN = 123.38
METHOD2_MU_E = 0.7037
KEYS = ["f_shear_kn", "outlet_load_kn", "mass_flow_gate_tph", "mass_flow_discharge_tph",
        "fx_skirts_kn", "fx_hopper_kn", "fx_gate_kn", "lid_gain"]


def stats(path, window):
    rows = list(csv.DictReader(open(path)))
    t_end = max(float(r["t_s"]) for r in rows)
    a, b = window if window else (t_end - 3.0, t_end)
    win = [r for r in rows if a - 1e-9 <= float(r["t_s"]) <= b + 1e-9]
    return (a, b), {k: block_stats(win, k, BLOCKS) for k in KEYS}


def main(argv):
    window = None
    if "--window" in argv:
        i = argv.index("--window")
        window = (float(argv[i + 1]), float(argv[i + 2]))
        argv = argv[:i] + argv[i + 3:]
    print(f"{'run':<28} {'window':>11} {'shear [kN]':>15} {'outlet load [kN]':>17} {'μE':>6} "
          f"{'load for 90.89':>14} {'gate flow [t/h]':>16} {'site':>6} {'diff':>7}")
    for arg in argv:
        d, _, site = arg.partition(":")
        (a, b), s = stats(f"{d}/feeder_dem.csv", window)
        f, fse, _ = s["f_shear_kn"]
        load, lse, _ = s["outlet_load_kn"]
        q, qse, qb = s["mass_flow_gate_tph"]
        mu = f / load
        need = SITE_SHEAR_KN / mu
        site_txt, diff_txt = "", ""
        if site:
            site_txt = f"{float(site):6.0f}"
            diff_txt = f"{100 * (q / float(site) - 1):+6.1f} %"
        print(f"{d:<28} {a:5.1f}–{b:4.1f} {f:8.2f} ± {fse:4.2f} {load:9.2f} ± {lse:4.2f} {mu:6.3f} "
              f"{need:14.1f} {q:9.0f} ± {qse:4.0f} {site_txt} {diff_txt}")
        print(f"{'':<28}   shear {100 * (f / SITE_SHEAR_KN - 1):+.1f} % of the site's {SITE_SHEAR_KN}; "
              f"μE {100 * (mu / METHOD2_MU_E - 1):+.1f} % of Method 2's {METHOD2_MU_E}; "
              f"load {100 * (load / METHOD2_VF_KN - 1):+.1f} % of Method 2's Vf {METHOD2_VF_KN}; "
              f"gate flow blocks {' / '.join(f'{x:.0f}' for x in qb)}; "
              f"Fx skirts / hopper / gate {s['fx_skirts_kn'][0]:.1f} / {s['fx_hopper_kn'][0]:.1f} / "
              f"{s['fx_gate_kn'][0]:.1f} kN; lid gain {s['lid_gain'][0]:.2f}")


if __name__ == "__main__":
    main(sys.argv[1:])
