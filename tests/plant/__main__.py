"""python -m plant generate OUTDIR [--only NAME ...] [--jobs 2] [--seed N]
python -m plant signal OUTDIR [--only NAME ...] [--jobs 2] [--seed N]
python -m plant list"""
import argparse
import sys
import time

from . import suite


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m plant", description="belt-feeder drive test-recording generator")
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="write OUTDIR/rec_NN.csv + .toml and OUTDIR/truth.json")
    g.add_argument("outdir")
    g.add_argument("--only", nargs="+", metavar="NAME", help="case names or rec_NN file names")
    g.add_argument("--jobs", type=int, default=2)
    g.add_argument("--seed", type=int, default=suite.BASE_SEED,
                   help=f"base seed of every draw (default {suite.BASE_SEED}: the scored suite; "
                        "another seed gives a development suite with fresh draws)")
    sg = sub.add_parser("signal", help="write OUTDIR/signal.json: each hidden effect's noise-free signal "
                                       "in its recording, in units of the noise (chi2), against the "
                                       "oracle detection limit")
    sg.add_argument("outdir")
    sg.add_argument("--only", nargs="+", metavar="NAME")
    sg.add_argument("--jobs", type=int, default=2)
    sg.add_argument("--seed", type=int, default=suite.BASE_SEED)
    sub.add_parser("list", help="print the case table (with the hidden truth)")
    a = ap.parse_args(argv)
    if a.cmd == "list":
        print(suite.list_cases())
        return 0
    t0 = time.time()
    suite.BASE_SEED = a.seed
    if a.cmd == "signal":
        res = suite.signals(a.outdir, a.only, a.jobs)
        print(f"{len(res)} case(s) in {time.time() - t0:.1f} s -> {a.outdir}/signal.json")
        return 0
    res = suite.generate(a.outdir, a.only, a.jobs)
    print(f"{len(res)} recording(s) in {time.time() - t0:.1f} s -> {a.outdir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
