#!/usr/bin/env python3
"""Dense patches other than the dense samples: every disk sample subdivided until it has at
least 100,000 faces, fitted with method auto (multiscale) at 1 % and 5 %.

    python3 bench/dense_sweep.py [--samples DIR] [--only NAME ...] [--limits 0.05 0.01]
                                 [--timeout 900] [--keep DIR]

Each sample of DIR (default $FLATFIT_BENCH_SAMPLES, else the sample collection beside the
repository; closed_* and dense_* skipped) is split 1-to-4
at its edge midpoints (bench/subdivide.py) TIMES times, the fewest that reach 100k faces, so
the surface and its boundary polygon keep their shape: a staircase boundary stays a staircase.
Then build/flatfit fit runs on it; per run the table gives the wall time and peak memory of the
CLI process (reading and writing included) and the metrics the CLI recomputes from the written
result (its --report), or the first words of the failure message. Needs numpy
(python3-numpy, installed by scripts/setup.sh); use /usr/bin/python3.
"""

import argparse
import json
import os
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import collection  # noqa: E402
import subdivide  # noqa: E402
from suite import ROOT, run_measured  # noqa: E402

MIN_FACES = 100_000


def dense_copy(sample, out_dir):
    """Path of the sample subdivided to >= MIN_FACES faces, and the number of splits."""
    V, F = subdivide.read_obj(sample)
    times = 0
    while len(F) < MIN_FACES:
        V, F = subdivide.subdivide(V, F)
        times += 1
    name = os.path.splitext(os.path.basename(sample))[0]
    path = os.path.join(out_dir, f"{name}_x{times}.obj")
    subdivide.write_obj(path, V, F)
    return path, times, len(F)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", default=collection.default_dir())
    ap.add_argument("--only", nargs="*", help="sample names (without .obj) to run")
    ap.add_argument("--limits", nargs="*", type=float, default=[0.05, 0.01])
    ap.add_argument("--timeout", type=float, default=900)
    ap.add_argument("--keep", help="write the dense copies and the results here")
    args = ap.parse_args()
    if collection.absent(args.samples, "dense_sweep"):
        return 0
    flatfit = os.path.join(ROOT, "build", "flatfit")
    names = collection.disk_samples(args.samples, args.only)
    work = args.keep or tempfile.mkdtemp(prefix="dense_sweep_")
    os.makedirs(work, exist_ok=True)
    print(f"{'patch':<42} {'faces':>8} {'limit':>5} {'wall s':>7} {'MiB':>6}  result")
    failed = 0
    for name in names:
        patch, times, faces = dense_copy(os.path.join(args.samples, name), work)
        label = os.path.basename(patch)
        for limit in args.limits:
            tag = f"{os.path.splitext(label)[0]}-{limit:g}"
            result, report = os.path.join(work, tag + ".obj"), os.path.join(work, tag + ".json")
            rc, _, err, wall, mib = run_measured(
                [flatfit, "fit", patch, "-o", result, "--max-strain", str(limit), "--report", report, "-q"],
                args.timeout)
            if rc == 0:
                with open(report, encoding="utf-8") as fh:
                    m = json.load(fh)["metrics"]
                ok = (m["max_strain"] <= limit and m["pattern"]["valid"] and m["boundary_gap_over_diagonal"] <= 1e-9)
                text = (f"{'ok  ' if ok else 'BAD '} max strain {100 * m['max_strain']:.2f} %, "
                        f"E/diag {m['shape_error_over_diagonal']:.2g}, gap {m['boundary_gap_over_diagonal']:.1g}, "
                        f"D valid {m['pattern']['valid']}, {m['faces']} faces")
                failed += not ok
            else:
                lines = [ln for ln in err.strip().splitlines() if ln.strip()]
                text = "FAIL " + (lines[-1][:110] if lines else f"exit status {rc}")
                failed += 1
            print(f"{label:<42} {faces:>8} {100 * limit:>4g}% {wall:>7.1f} {mib:>6.0f}  {text}", flush=True)
            if not args.keep:
                for path in (result, report):
                    if os.path.exists(path):
                        os.remove(path)
        if not args.keep:
            os.remove(patch)
    print(f"{failed} of {len(names) * len(args.limits)} runs failed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
