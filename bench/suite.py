#!/usr/bin/env python3
"""flatfit's benchmark suite: one command, one table.

    python3 bench/suite.py            # full run: writes docs/benchmarks.json and docs/benchmarks.md
    python3 bench/suite.py --quick    # two samples at 5 %, 2 perturbations: out/benchmarks_quick.*

Runs the command-line tool (build/flatfit, made by scripts/build.sh) on the bundled samples
(samples/*.obj, method direct) at the strain limits 1 %, 5 % and 10 %, and, when the benchmark
sample collection ($FLATFIT_BENCH_SAMPLES, default ../shared/samples beside the repository) has
dense_garment_shirt_front_gf_loop2.obj (114k faces), method multiscale on it. Baselines measured in the same run, on the same patches:
  - the FL-mesh baseline (`flatfit fit --method fl`: zero strain, the shape error it costs);
  - Blender's own unwrap, angle-based and conformal (bench/blender_unwrap.py): the shape is P
    itself (E = 0) and the strain is what the unwrap gives, at the least-squares best scale.
Per run: faces, wall time, the time of each stage (from the fit's --report), peak resident memory
of the CLI process (ru_maxrss of the child, os.wait4), and the metrics recomputed from the
written result by `flatfit metrics` (max and mean strain, E(M,P) over the bounding-box diagonal,
boundary gap over the diagonal, pattern validity). A fit that fails is a row with its message.
The machine (CPU model, nproc, memory, load average) goes into the files: timings are only
comparable on the same machine under the same load.
"""

import argparse
import datetime
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time

import collection

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUNDLED = ["garment_tshirt_front_diffavatar.obj", "shoe_boot_toecap_bootie.obj",
           "cap_hemisphere_bff.obj", "dev_half_cylinder_cgal.obj"]
# The dense sample lives in the benchmark sample collection, outside the repository.
DENSE = os.path.join(collection.default_dir(), "dense_garment_shirt_front_gf_loop2.obj")
LIMITS = [0.01, 0.05, 0.10]


def clean_env():
    """This environment without a pyenv interpreter in front: Blender's bundled-less Debian build
    then finds the system Python's packages (numpy) as it does from a plain shell."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYENV")}
    env["PATH"] = os.pathsep.join(d for d in env.get("PATH", "").split(os.pathsep) if ".pyenv" not in d)
    return env


def run_measured(cmd, timeout, env=None):
    """(exit code, stdout, stderr, wall seconds, peak RSS in MiB) of one child process."""
    t0 = time.perf_counter()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(cmd, stdout=out, stderr=err, env=env)
        deadline = t0 + timeout
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                proc.kill()
                pid, status, usage = os.wait4(proc.pid, 0)
                break
            time.sleep(0.05)
        proc.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - t0
        out.seek(0)
        err.seek(0)
        return (proc.returncode, out.read().decode(errors="replace"), err.read().decode(errors="replace"),
                wall, usage.ru_maxrss / 1024.0)


def last_line(text):
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def fit_case(flatfit, patch, method, limit, tmp, args, tag):
    result = os.path.join(tmp, f"{tag}.obj")
    report = os.path.join(tmp, f"{tag}.json")
    cmd = [flatfit, "fit", patch, "-o", result, "--method", method, "--report", report, "-q"]
    if method != "fl":
        cmd += ["--max-strain", str(limit), "--perturbations", str(args.perturbations)]
    rc, _, err, wall, rss = run_measured(cmd, args.timeout)
    row = {"sample": os.path.basename(patch), "method": method, "limit": limit if method != "fl" else None,
           "seconds": wall, "peak_mib": rss, "exit": rc}
    if wall >= args.timeout:
        row["error"] = f"stopped after the time limit of {args.timeout:g} s (--timeout)"
        return row
    if rc != 0:
        row["error"] = last_line(err) or f"exit status {rc}"
        return row
    with open(report, encoding="utf-8") as fh:
        rep = json.load(fh)
    row["stages"] = [{"name": s["name"], "seconds": s["seconds"], "iterations": s.get("iterations")}
                     for s in rep.get("stages", [])]
    rc, out, err, _, _ = run_measured([flatfit, "metrics", patch, result], args.timeout)
    if rc != 0:
        row["error"] = "metrics: " + (last_line(err) or f"exit status {rc}")
        return row
    m = json.loads(out)
    row.update(faces=m["faces"], max_strain=m["max_strain"], mean_strain=m["mean_strain"],
               e_over_diagonal=m["shape_error_over_diagonal"],
               boundary_gap_over_diagonal=m["boundary_gap_over_diagonal"],
               pattern_valid=m["pattern"]["valid"])
    return row


def blender_rows(patch, tmp, args):
    blender = shutil.which("blender")
    if not blender:
        return [{"sample": os.path.basename(patch), "method": "blender", "error": "blender not found"}]
    out = os.path.join(tmp, os.path.basename(patch) + ".unwrap.json")
    cmd = [blender, "--background", "--factory-startup", "--python-exit-code", "1",
           "--python", os.path.join(ROOT, "bench", "blender_unwrap.py"), "--", patch, out]
    rc, out_text, err, wall, rss = run_measured(cmd, args.timeout, env=clean_env())
    if rc != 0:  # Blender prints Python errors on stdout
        lines = [ln for ln in (out_text + err).splitlines() if "Error" in ln]
        return [{"sample": os.path.basename(patch), "method": "blender", "exit": rc,
                 "error": (lines[-1].strip() if lines else f"exit status {rc}")}]
    with open(out, encoding="utf-8") as fh:
        rep = json.load(fh)
    rows = []
    for name, m in rep["methods"].items():
        rows.append({"sample": os.path.basename(patch), "method": f"blender {name.replace('_', '-')}",
                     "limit": None, "faces": rep["faces"], "seconds": m["seconds"],
                     "stages": [{"name": "unwrap", "seconds": m["seconds"]}],
                     "peak_mib": rss, "max_strain": m["max_strain"], "mean_strain": m["mean_strain"],
                     "e_over_diagonal": 0.0, "boundary_gap_over_diagonal": 0.0,
                     "pattern_valid": m["flipped"] == 0 and m["collapsed_edges"] == 0,
                     "uv_scale": m["uv_scale"], "blender": rep["blender"]})
    return rows


def machine():
    info = {"platform": platform.platform(), "python": platform.python_version(),
            "nproc": os.cpu_count(), "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
    try:
        info["nproc"] = int(subprocess.run(["nproc"], capture_output=True, text=True).stdout)
    except (OSError, ValueError):
        pass
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            models = [ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")]
        info["cpu"] = models[0] if models else "unknown"
        info["logical_cpus"] = len(models)
    except OSError:
        info["cpu"] = "unknown"
    try:
        with open("/proc/meminfo", encoding="utf-8") as fh:
            for ln in fh:
                if ln.startswith("MemTotal"):
                    info["memory_gib"] = round(int(ln.split()[1]) / 1024 ** 2, 1)
    except OSError:
        pass
    info["load_average_at_start"] = list(os.getloadavg())
    try:
        info["commit"] = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"],
                                        capture_output=True, text=True).stdout.strip()
    except OSError:
        pass
    return info


def obj_faces(path):
    """Triangle count of an OBJ (each `f` line fanned), for rows whose fit failed."""
    n = 0
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if line.startswith("f "):
                n += max(0, len(line.split()) - 3)
    return n


def pct(x):
    return "" if x is None else ("inf" if x == float("inf") else f"{100 * x:.2f}")


def markdown(rows, info, args):
    lines = ["# Benchmarks", "",
             "Made by `python3 bench/suite.py` (see its docstring); do not edit by hand. The same figures are in",
             "`docs/benchmarks.json`.", "",
             f"Machine: {info.get('cpu')}, `nproc` {info.get('nproc')}, {info.get('memory_gib')} GiB, "
             f"{info.get('platform')}; load average at start "
             f"{', '.join(f'{x:.1f}' for x in info['load_average_at_start'])} (a shared, loaded machine: "
             "timings vary with the load). Commit "
             f"{info.get('commit', '?')}, {info.get('date')}. Settings: N* = {args.perturbations} "
             "perturbations, all cores.", "",
             "Columns: strain limit (fits; FL and Blender have none), wall time of the CLI process, the time of "
             "each stage from the fit report (direct: FL mesh, layout, fitting, relaxation of the winning "
             "candidate; multiscale: its own stages), peak resident memory of the process, max and mean edge "
             "strain, E(M,P) over P's bounding-box diagonal, boundary gap over the diagonal, all recomputed from "
             "the written result by `flatfit metrics`. Blender rows: `bpy.ops.uv.unwrap` on P itself (so E = 0), "
             "time of the operator alone, memory of the whole Blender process, strain after scaling the UV map "
             "to its least-squares best scale over the edges (Blender returns it normalised to 0-1).", "",
             "Samples run: " + ", ".join(f"`{n}`" for n in dict.fromkeys(r["sample"] for r in rows)) + "."
             + ("".join(f" Not run: `{n}`." for n in BUNDLED if n not in {r["sample"] for r in rows}))
             + (" " + info["note"] if info.get("note") else ""), "",
             "| sample | faces | method | limit % | time s | stages s | peak MiB | max strain % | mean strain % "
             "| E/diag | gap/diag | note |",
             "|---|---:|---|---:|---:|---|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        stages = ", ".join(f"{s['name']} {s['seconds']:.2f}" for s in r.get("stages", []))
        note = r.get("error", "")
        if not note and r.get("pattern_valid") is False:
            note = "pattern not valid (flipped/overlap)"
        e = r.get("e_over_diagonal")
        gap = r.get("boundary_gap_over_diagonal")
        lines.append("| " + " | ".join([
            r["sample"].replace(".obj", ""), str(r.get("faces", "")), r["method"],
            "" if r.get("limit") is None else f"{100 * r['limit']:g}", f"{r['seconds']:.2f}" if "seconds" in r else "", stages,
            f"{r['peak_mib']:.0f}" if "peak_mib" in r else "",
            pct(r.get("max_strain")), pct(r.get("mean_strain")),
            "" if e is None else f"{e:.2g}", "" if gap is None else f"{gap:.2g}",
            note.replace("|", "/")]) + " |")
    return "\n".join(lines) + "\n"


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true",
                   help="t-shirt and half cylinder at 5 %% only, N* = 2, no dense sample; writes out/benchmarks_quick.*")
    p.add_argument("--build", default=os.path.join(ROOT, "build"), help="build folder holding flatfit")
    p.add_argument("--perturbations", type=int, default=None, help="N* (default 10, quick 2)")
    p.add_argument("--no-dense", action="store_true", help="skip the dense multiscale sample")
    p.add_argument("--samples", help="comma-separated bundled sample names to run (default all four)")
    p.add_argument("--dense-limits", default="0.01,0.05,0.10", help="limits for the dense sample")
    p.add_argument("--timeout", type=float, default=1800.0, help="seconds per command")
    p.add_argument("--out", help="output stem (default docs/benchmarks, quick out/benchmarks_quick)")
    p.add_argument("--note", help="a sentence for the markdown (why a sample was left out, ...)")
    p.add_argument("--from-json", metavar="JSON", help="only rewrite the markdown table of an earlier run")
    args = p.parse_args()
    if args.from_json:
        with open(args.from_json, encoding="utf-8") as fh:
            data = json.load(fh)
        args.perturbations = data["perturbations"]
        if args.note:
            data["machine"]["note"] = args.note
        for r in data["rows"]:
            for where in (os.path.join(ROOT, "samples", r["sample"]), DENSE):
                if "faces" not in r and os.path.basename(where) == r["sample"] and os.path.exists(where):
                    r["faces"] = obj_faces(where)
        md = os.path.splitext(args.from_json)[0] + ".md"
        with open(md, "w", encoding="utf-8") as fh:
            fh.write(markdown(data["rows"], data["machine"], args))
        print(f"suite: rewrote {md}")
        return 0
    if args.perturbations is None:
        args.perturbations = 2 if args.quick else 10
    flatfit = os.path.join(args.build, "flatfit")
    if not os.access(flatfit, os.X_OK):
        raise SystemExit(f"suite: {flatfit} not found: build first (scripts/build.sh)")
    stem = args.out or os.path.join(ROOT, "out/benchmarks_quick" if args.quick else "docs/benchmarks")
    os.makedirs(os.path.dirname(stem), exist_ok=True)

    samples = ([BUNDLED[0], BUNDLED[3]] if args.quick else BUNDLED)
    if args.samples:
        samples = [n if n.endswith(".obj") else n + ".obj" for n in args.samples.split(",") if n]
    limits = [0.05] if args.quick else LIMITS
    cases = []
    for name in samples:
        patch = os.path.join(ROOT, "samples", name)
        cases.append(("blender", patch, None))
        cases.append(("fl", patch, None))
        cases += [("direct", patch, s) for s in limits]
    if not args.quick and not args.no_dense and not os.path.exists(DENSE):
        print(f"suite: the dense sample is skipped: {DENSE} is absent (set FLATFIT_BENCH_SAMPLES)")
    if not args.quick and not args.no_dense and os.path.exists(DENSE):
        cases.append(("blender", DENSE, None))
        cases.append(("fl", DENSE, None))
        cases += [("multiscale", DENSE, float(s)) for s in args.dense_limits.split(",") if s]

    info = machine()
    if args.note:
        info["note"] = args.note
    rows = []
    with tempfile.TemporaryDirectory(prefix="flatfit_bench_") as tmp:
        for k, (method, patch, limit) in enumerate(cases):
            label = f"{os.path.basename(patch)} {method}" + (f" {100 * limit:g} %" if limit else "")
            print(f"[{k + 1}/{len(cases)}] {label} ...", flush=True)
            if method == "blender":
                new = blender_rows(patch, tmp, args)
            else:
                new = [fit_case(flatfit, patch, method, limit, tmp, args, f"case{k}")]
            for r in new:
                print("    " + (f"failed: {r['error']}" if "error" in r else
                                f"{r['method']}: {r['seconds']:.2f} s, max strain {pct(r['max_strain'])} %, "
                                f"E/diag {r['e_over_diagonal']:.2g}, {r['peak_mib']:.0f} MiB"), flush=True)
            for r in new:
                r.setdefault("faces", obj_faces(patch))
            rows += new
    with open(stem + ".json", "w", encoding="utf-8") as fh:
        json.dump({"machine": info, "perturbations": args.perturbations, "quick": args.quick, "rows": rows},
                  fh, indent=1)
    text = markdown(rows, info, args)
    with open(stem + ".md", "w", encoding="utf-8") as fh:
        fh.write(text)
    print(text)
    print(f"suite: wrote {stem}.json and {stem}.md")


if __name__ == "__main__":
    sys.exit(main())
