#!/usr/bin/env python3
"""Runs every CLI command the documentation shows, so README.md and docs/*.md stay true.

    python3 scripts/test_docs_commands.py [--build build] [--list]

Which commands: the lines of fenced ```sh / ```bash blocks in README.md and docs/*.md that start
with `build/flatfit ` or `flatfit ` (lines ending in `\\` are joined with the next; a trailing
`# comment` is dropped). Other lines (scripts, blender) are not run here.

How they run (the convention the docs follow):
  - Each command runs with bash in one scratch folder, a fresh temporary directory holding
    `build/flatfit` (a link to the real binary of --build), a copy of `samples/`, an empty
    `out/`, and the placeholder files below. Relative output paths therefore land in the
    scratch folder: the docs may write `-o out/x.obj`, `--report R.json`, `> M.json` freely.
  - `flatfit ...` is run as `build/flatfit ...`.
  - Usage notation is made concrete: `[--...]` optional parts are KEPT (brackets removed, so
    every option shown is exercised), a bracketed word that is not an option (`[options]`) is
    dropped, and `a|b|c` alternatives take the FIRST one (`--method fl|direct`
    runs `--method fl`, `--unit mm|in` runs `--unit mm`).
  - Placeholders: every upper-case file name with a mesh extension (PATCH.obj, INPUT.obj,
    RESULT.obj, P.obj, ...) exists before the commands run: a copy of a flatfit result of the
    bundled half cylinder (a result OBJ is also a valid patch: v and f lines). Commands that
    write one of them overwrite it with another valid result.
  - A command passes when it exits 0. The script exits 1 if any command fails (or none is found).
"""

import argparse
import glob
import os
import re
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FENCE = re.compile(r"^\s*```(\w*)\s*$")
PLACEHOLDER = re.compile(r"\b[A-Z][A-Z0-9_]*\.(?:obj|ply|off|stl)\b")


def documented_files():
    return [os.path.join(ROOT, "README.md")] + sorted(glob.glob(os.path.join(ROOT, "docs", "*.md")))


def commands_in(path):
    """[(line number, command)] of the flatfit lines in the sh/bash fences of one Markdown file."""
    found, lang, pending, start = [], None, "", 0
    with open(path, encoding="utf-8") as fh:
        for no, raw in enumerate(fh, 1):
            m = FENCE.match(raw)
            if m:
                lang = None if lang is not None else m.group(1).lower()
                pending = ""
                continue
            if lang not in ("sh", "bash"):
                continue
            line = raw.rstrip("\n")
            if not pending:
                start = no
            if line.rstrip().endswith("\\"):
                pending += line.rstrip()[:-1] + " "
                continue
            line = (pending + line).strip()
            pending = ""
            line = re.sub(r"\s+#.*$", "", line)
            if line.startswith("build/flatfit ") or line.startswith("flatfit "):
                found.append((start, line))
    return found


def concrete(cmd):
    """The usage notation made runnable: [optional] kept, a|b -> a, flatfit -> build/flatfit."""
    if cmd.startswith("flatfit "):
        cmd = "build/" + cmd
    cmd = re.sub(r"\s*\[(?!-)[^\]]*\]", "", cmd)  # [options]: a word, not an option: dropped
    cmd = cmd.replace("[", "").replace("]", "")
    # a|b alternatives inside one word (not shell pipes, which have spaces around them).
    return re.sub(r"(?<=\S)\|\S+", "", cmd)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--build", default=os.path.join(ROOT, "build"), help="build folder holding flatfit")
    p.add_argument("--list", action="store_true", help="only print the commands found")
    args = p.parse_args()
    cases = [(os.path.relpath(f, ROOT), no, cmd) for f in documented_files() for no, cmd in commands_in(f)]
    if args.list:
        for f, no, cmd in cases:
            print(f"{f}:{no}: {concrete(cmd)}")
        return 0
    if not cases:
        print("test_docs_commands: no documented flatfit command found", file=sys.stderr)
        return 1
    flatfit = os.path.abspath(os.path.join(args.build, "flatfit"))
    if not os.access(flatfit, os.X_OK):
        print(f"test_docs_commands: {flatfit} not found: build first", file=sys.stderr)
        return 1
    failed = 0
    with tempfile.TemporaryDirectory(prefix="flatfit_docs_") as tmp:
        os.makedirs(os.path.join(tmp, "build"))
        os.symlink(flatfit, os.path.join(tmp, "build", "flatfit"))
        shutil.copytree(os.path.join(ROOT, "samples"), os.path.join(tmp, "samples"))
        os.makedirs(os.path.join(tmp, "out"))
        seed = os.path.join(tmp, "seed_result.obj")
        subprocess.run([flatfit, "fit", "samples/dev_half_cylinder_cgal.obj", "-o", seed,
                        "--perturbations", "0", "-q"], cwd=tmp, check=True)
        names = sorted({n for _, _, cmd in cases for n in PLACEHOLDER.findall(cmd)})
        for name in names:
            shutil.copy(seed, os.path.join(tmp, name))
        for f, no, cmd in cases:
            run = concrete(cmd)
            r = subprocess.run(["bash", "-o", "pipefail", "-c", run], cwd=tmp,
                               capture_output=True, text=True, timeout=900)
            status = "ok  " if r.returncode == 0 else "FAIL"
            print(f"{status} {f}:{no}: {run}", flush=True)
            if r.returncode != 0:
                failed += 1
                print("     exit %d: %s" % (r.returncode, (r.stderr or r.stdout).strip()[-600:]))
    print(f"test_docs_commands: {len(cases) - failed} of {len(cases)} documented commands ran")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
