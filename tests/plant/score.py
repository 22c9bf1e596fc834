"""Score `feeder diagnose` on a generated suite: run it on every recording, compare the named
effects with truth.json, print the score table (markdown) and write score.json.

    python -m plant.score SUITE_DIR [--feeder PATH] [--only rec_NN ...] [--jobs 1] [--reuse]

`--reuse` tabulates the diagnoses already in SUITE_DIR/diagnosis/ without running feeder. Where
SUITE_DIR/signal.json exists (`python -m plant signal SUITE_DIR`), each case also shows the
smallest signal of its hidden effects (chi2 in noise units, noise-free recording with against
without the effect) and the score is also given over the cases whose every hidden effect is
above the oracle detection limit: what no method can name is separated from what this one
misses.

Rules (a case is one recording):
- control (no hidden effect, nothing foreign): right if nothing is named;
- catalogue case: right if the named set equals the hidden set; wrong if anything named is
  not hidden; partial if a true subset is named; ambiguous if nothing wrong is named and a
  hidden effect is among the reported ambiguities; missed otherwise;
- out-of-catalogue case: right if nothing is named and `unexplained` is not empty; wrong if
  anything is named; missed if nothing is named and nothing is reported unexplained;
- residual: a right catalogue case is "at the noise" if rms_after_a <= 3 x the hidden
  current noise sigma.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor


def run_one(feeder, csv, out_json):
    t0 = time.time()
    env = dict(os.environ, RUST_BACKTRACE="0")
    p = subprocess.run([feeder, "diagnose", csv, "--json", out_json], capture_output=True, text=True,
                       env=env)
    dt = time.time() - t0
    if p.returncode != 0:
        lines = (p.stderr or p.stdout).strip().splitlines()
        msg = next((ln for ln in lines if ln.startswith("Error")), lines[-1] if lines else "?")
        return {"error": msg, "wall_s": dt}
    with open(out_json) as f:
        d = json.load(f)
    d["wall_s"] = dt
    return d


def classify(truth, d):
    hidden = sorted(e["name"] for e in truth["hidden_effects"])
    if "error" in d:
        return "error", [], hidden
    found = sorted(f["effect"] for f in d["findings"])
    amb = [name for a in d.get("ambiguous", []) for s in a["effects"] for name in s.split(" + ")]
    if truth["foreign"] is not None:
        if found:
            return "wrong", found, hidden
        return ("right" if d["unexplained"] else "missed"), found, hidden
    if not hidden:
        return ("right" if not found else "wrong"), found, hidden
    if any(f not in hidden for f in found):
        return "wrong", found, hidden
    if found == hidden:
        return "right", found, hidden
    if found:
        return "partial", found, hidden
    if any(h in amb for h in hidden):
        return "ambiguous", found, hidden
    return "missed", found, hidden


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m plant.score")
    ap.add_argument("suite")
    ap.add_argument("--feeder", default=os.path.join(os.path.dirname(__file__), "..", "..", "target",
                                                     "release", "feeder"))
    ap.add_argument("--only", nargs="+")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--reuse", action="store_true", help="tabulate the existing diagnosis/*.json")
    a = ap.parse_args(argv)
    with open(os.path.join(a.suite, "truth.json")) as f:
        truth = json.load(f)
    cases = truth["cases"] if "cases" in truth else truth
    if isinstance(cases, dict):
        cases = list(cases.values())
    cases = sorted(cases, key=lambda c: c["case"])
    if a.only:
        cases = [c for c in cases if c["file"][:-4] in a.only or c["case"] in a.only]
    out_dir = os.path.join(a.suite, "diagnosis")
    os.makedirs(out_dir, exist_ok=True)

    signal = {}
    sig_path = os.path.join(a.suite, "signal.json")
    if os.path.exists(sig_path):
        with open(sig_path) as f:
            signal = {r["file"]: r["effects"] for r in json.load(f)["cases"]}

    def work(c):
        csv = os.path.join(a.suite, c["file"])
        out = os.path.join(out_dir, c["file"][:-4] + ".json")
        if a.reuse:
            if not os.path.exists(out):
                return c, {"error": f"no diagnosis {out}", "wall_s": None}
            with open(out) as f:
                d = json.load(f)
            d.setdefault("wall_s", d.get("runtime_s"))
            return c, d
        return c, run_one(a.feeder, csv, out)

    rows = []
    with ThreadPoolExecutor(max_workers=a.jobs) as ex:
        for c, d in ex.map(work, cases):
            verdict, found, hidden = classify(c, d)
            sigma = c["noise"].get("i_motor_a", float("nan"))
            rms = d.get("rms_after_a", float("nan"))
            row = dict(file=c["file"], case=c["case"], mode=c["mode"], rate_hz=c["rate_hz"],
                       columns=len(c["columns"]), hidden=hidden,
                       foreign=(c["foreign"] or {}).get("name"), found=found,
                       ambiguous=[a["effects"] for a in d.get("ambiguous", [])],
                       unexplained=len(d.get("unexplained", [])), verdict=verdict,
                       rms_after_a=rms, noise_a=sigma, rms_over_sigma=rms / sigma,
                       wall_s=d.get("wall_s"), error=d.get("error"))
            sig = signal.get(c["file"])
            if sig and hidden:
                row["signal_chi2"] = min(e["signal_chi2"] for e in sig.values())
                row["detectable"] = all(e["oracle_detectable"] for e in sig.values())
            rows.append(row)
            print(f"{row['case']:<20} {verdict:<9} found={found} hidden={hidden} "
                  f"foreign={row['foreign']} rms/σ={row['rms_over_sigma']:.2f} "
                  f"{row['wall_s'] or 0:.0f}s {row['error'] or ''}", flush=True)
    print(table(rows))
    with open(os.path.join(a.suite, "score.json"), "w") as f:
        json.dump({"rows": rows, "summary": summary(rows)}, f, indent=1)
    return 0


def summary(rows):
    cat = [r for r in rows if r["hidden"]]
    ctrl = [r for r in rows if not r["hidden"] and not r["foreign"]]
    foreign = [r for r in rows if r["foreign"]]
    right = [r for r in cat if r["verdict"] == "right"]
    at_noise = [r for r in right if r["rms_over_sigma"] <= 3.0]
    return {
        "catalogue_cases": len(cat),
        "right": len(right),
        "wrong": sum(r["verdict"] == "wrong" for r in cat),
        "partial": sum(r["verdict"] == "partial" for r in cat),
        "ambiguous": sum(r["verdict"] == "ambiguous" for r in cat),
        "missed": sum(r["verdict"] == "missed" for r in cat),
        "errors": sum(r["verdict"] == "error" for r in rows),
        "right_fraction": len(right) / max(1, len(cat)),
        "controls": len(ctrl),
        "false_names_on_controls": sum(bool(r["found"]) for r in ctrl),
        "foreign": len(foreign),
        "foreign_unexplained": sum(r["verdict"] == "right" for r in foreign),
        "foreign_wrong_name": sum(r["verdict"] == "wrong" for r in foreign),
        "explained_at_noise": len(at_noise),
        "explained_at_noise_fraction": len(at_noise) / max(1, len(right)),
        "wall_s_max": max((r["wall_s"] or 0) for r in rows) if rows else 0,
        **_detectable_summary(cat),
    }


def _detectable_summary(cat):
    if not cat or any("detectable" not in r for r in cat):
        return {}
    det = [r for r in cat if r["detectable"]]
    count = {v: sum(r["verdict"] == v for r in det) for v in ("right", "wrong", "partial", "ambiguous", "missed")}
    return {"detectable_cases": len(det), "detectable": count,
            "below_limit_named_wrong": sum(r["verdict"] == "wrong" for r in cat if not r["detectable"])}


def table(rows):
    with_sig = any("signal_chi2" in r for r in rows)
    lines = ["| case | mode | Hz | cols | hidden | named | verdict | RMS after / σ |"
             + (" signal χ² |" if with_sig else "") + " s |",
             "|---|---|---|---|---|---|---|---|" + ("---|" if with_sig else "") + "---|"]
    for r in rows:
        hidden = " + ".join(r["hidden"]) or (f"({r['foreign']})" if r["foreign"] else "—")
        named = " + ".join(r["found"]) or ("ambiguous: " + "; ".join(" / ".join(a) for a in r["ambiguous"])
                                           if r["ambiguous"] else "—")
        if r["foreign"] and not r["found"]:
            named += f" (unexplained ×{r['unexplained']})"
        lines.append(f"| {r['case']} | {r['mode']} | {r['rate_hz']} | {r['columns']} | {hidden} | {named} | "
                     f"{r['verdict']} | {r['rms_over_sigma']:.2f} |"
                     + (f" {_sig(r)} |" if with_sig else "") + f" {r['wall_s'] or 0:.0f} |")
    s = summary(rows)
    lines.append("")
    lines.append(f"Catalogue cases: {s['right']}/{s['catalogue_cases']} right "
                 f"({100 * s['right_fraction']:.0f} %), {s['wrong']} wrong, {s['partial']} partial, "
                 f"{s['ambiguous']} ambiguous, {s['missed']} missed; controls: "
                 f"{s['false_names_on_controls']} false name(s) in {s['controls']}; outside the catalogue: "
                 f"{s['foreign_unexplained']}/{s['foreign']} reported unexplained, {s['foreign_wrong_name']} "
                 f"given a catalogue name; right cases at the noise (≤ 3σ): {s['explained_at_noise']}/"
                 f"{s['right']}; slowest diagnosis {s['wall_s_max']:.0f} s; errors {s['errors']}.")
    if "detectable_cases" in s:
        d = s["detectable"]
        lines.append(f"Cases whose every hidden effect is above the oracle detection limit (signal χ² ≥ 18.3): "
                     f"{d['right']}/{s['detectable_cases']} right, {d['wrong']} wrong, {d['partial']} partial, "
                     f"{d['ambiguous']} ambiguous, {d['missed']} missed; below the limit: "
                     f"{s['catalogue_cases'] - s['detectable_cases']} case(s), "
                     f"{s['below_limit_named_wrong']} given a wrong name.")
    return "\n".join(lines)


def _sig(r):
    if "signal_chi2" not in r:
        return ""
    v = r["signal_chi2"]
    return (f"{v:.3g}" if v < 1e4 else f"{v:.2e}") + ("" if r["detectable"] else " (below)")


if __name__ == "__main__":
    sys.exit(main())
