"""The benchmark sample collection: a folder of sample meshes outside the repository (its files'
licences do not all allow shipping), named by $FLATFIT_BENCH_SAMPLES, else the one the team keeps
beside the repository. Benchmarks that need it say so and exit 0 where it is absent."""

import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def default_dir():
    return os.environ.get("FLATFIT_BENCH_SAMPLES") or os.path.join(os.path.dirname(ROOT), "shared", "samples")


def absent(directory, script):
    """True (after a skip message naming `script`) where `directory` does not exist."""
    if os.path.isdir(directory):
        return False
    print(f"{script}: skipped: {directory} is absent (give --samples DIR or set FLATFIT_BENCH_SAMPLES)")
    return True


def disk_samples(directory, only=None):
    """The disk patches of the collection (closed_* and dense_* left out), by name; `only`: names
    without .obj to keep."""
    names = sorted(f for f in os.listdir(directory)
                   if f.endswith(".obj") and not f.startswith(("closed_", "dense_")))
    return [f for f in names if os.path.splitext(f)[0] in only] if only else names
