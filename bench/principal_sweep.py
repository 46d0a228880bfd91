#!/usr/bin/env python3
"""The per-triangle promise against the paper's edge measure, on every disk sample of the
benchmark collection (direct method's sizes: below --below faces; dense_* and closed_* left out).

    python3 bench/principal_sweep.py [--samples DIR] [--limits 0.01 0.05 0.10] [--below 20000]
                                     [--only NAME ...] [--out FILE.json]

Per sample and limit it runs build/flatfit fit with the default measure (triangle) and with
--strain-measure edge, plus the FL mesh once, and prints from each written result (the CLI's
--report, recomputed from the file): the max principal strain, the pattern area over the limit,
the max edge strain, E/diagonal and E over the FL mesh's, and the wall time. Where the
collection is absent it says so and exits 0.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from collection import ROOT
import collection


def faces_of(path):
    with open(path, encoding="utf-8", errors="replace") as fh:
        return sum(1 for line in fh if line.startswith("f "))


def run(flatfit, patch, out, extra, timeout):
    report = out + ".json"
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([flatfit, "fit", patch, "-o", out, "-q", "--report", report] + extra,
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"failure": f"timeout {timeout:g} s"}
    seconds = time.perf_counter() - t0
    if proc.returncode != 0 or not os.path.exists(report):
        return {"failure": (proc.stderr.strip().splitlines() or ["?"])[-1][:90], "seconds": seconds}
    with open(report, encoding="utf-8") as fh:
        r = json.load(fh)
    os.remove(report)
    m = r["metrics"]
    return {"seconds": seconds, "principal": m["principal_strain"]["max"], "edge": m["max_strain"],
            "over": r["area_fraction_over_limit"], "e": m["shape_error_over_diagonal"],
            "measure": r["strain_measure"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", default=collection.default_dir())
    ap.add_argument("--limits", nargs="*", type=float, default=[0.01, 0.05, 0.10])
    ap.add_argument("--below", type=int, default=20000)
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--timeout", type=float, default=900)
    ap.add_argument("--out", help="also write the rows as JSON")
    args = ap.parse_args()
    if collection.absent(args.samples, "principal_sweep"):
        return 0
    flatfit = os.path.join(ROOT, "build", "flatfit")
    names = collection.disk_samples(args.samples, args.only)
    rows = []
    work = tempfile.mkdtemp(prefix="principal_sweep_")
    print(f"{'sample':<40} {'faces':>6} {'limit':>5} | {'triangle: max %':>15} {'over %':>6} {'E/diag':>8} {'/FL':>5} {'s':>6}"
          f" | {'edge: max %':>11} {'over %':>6} {'E/diag':>8} {'/FL':>5} {'s':>6}", flush=True)
    for name in names:
        patch = os.path.join(args.samples, name)
        faces = faces_of(patch)
        if faces >= args.below:
            continue
        fl = run(flatfit, patch, os.path.join(work, "fl.obj"), ["--method", "fl"], args.timeout)
        for limit in args.limits:
            row = {"sample": name, "faces": faces, "limit": limit, "fl_e": fl.get("e")}
            for key, extra in (("triangle", []), ("edge", ["--strain-measure", "edge"])):
                row[key] = run(flatfit, patch, os.path.join(work, key + ".obj"),
                               ["--max-strain", str(limit)] + extra, args.timeout)
            rows.append(row)
            cells = []
            for key in ("triangle", "edge"):
                r = row[key]
                if "failure" in r:
                    cells.append(f"{r['failure'][:52]:<52}")
                    continue
                ratio = r["e"] / fl["e"] if fl.get("e") else float("nan")
                cells.append(f"{100 * r['principal']:>{15 if key == 'triangle' else 11}.3f} {100 * r['over']:>6.1f} "
                             f"{r['e']:>8.2g} {ratio:>5.2f} {r['seconds']:>6.1f}")
            print(f"{os.path.splitext(name)[0]:<40} {faces:>6} {100 * limit:>4.0f}% | {cells[0]} | {cells[1]}", flush=True)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
