#!/usr/bin/env python3
"""Darts on doubly curved caps: E/diagonal with none, two and three darts, at one limit.

    python3 bench/dart_bench.py [--samples DIR] [--only NAME ...] [--limit 0.05] [--reach 0.6]

For each cap of the benchmark collection: core.fit_mesh without darts, then with 2 and 3 darts,
each the shortest edge path from a boundary vertex (equally spaced by angle about the cap's
centroid, seen along its mean normal) toward the apex (the vertex farthest from the boundary),
cut at `reach` of the way. Prints E/diagonal, the max principal strain of the result (from its
pattern and mesh) and the wall time, and E with darts over E without.
"""

import argparse
import heapq
import os
import sys
import time
from collections import defaultdict

import numpy as np

import collection
from subdivide import read_obj

sys.path.insert(0, os.path.join(collection.ROOT, "addon"))
from flatfit import core  # noqa: E402

CAPS = ["cap_hemisphere_bff", "cap_paraboloid_cgal", "shoe_boot_toecap_bootie"]


def dart_edges(V, F, count, reach):
    """(k, 2) vertex pairs of `count` darts (see the module's docstring)."""
    uses = defaultdict(int)
    for a, b, c in F:
        for e in ((a, b), (b, c), (c, a)):
            uses[tuple(sorted(e))] += 1
    boundary = sorted({v for e, n in uses.items() if n == 1 for v in e})
    neighbours = defaultdict(list)
    for a, b in uses:
        length = float(np.linalg.norm(V[a] - V[b]))
        neighbours[a].append((b, length))
        neighbours[b].append((a, length))

    def shortest(sources):
        dist, prev, heap = {s: 0.0 for s in sources}, {}, [(0.0, s) for s in sources]
        while heap:
            d, v = heapq.heappop(heap)
            if d > dist[v]:
                continue
            for w, length in neighbours[v]:
                if d + length < dist.get(w, np.inf):
                    dist[w], prev[w] = d + length, v
                    heapq.heappush(heap, (d + length, w))
        return dist, prev
    from_boundary, _ = shortest(boundary)
    apex = max(from_boundary, key=from_boundary.get)
    from_apex, toward_apex = shortest([apex])
    B = np.array(boundary)
    centre = V[B].mean(axis=0)
    normal = np.linalg.svd(V[B] - centre)[2][2]
    x = np.cross(normal, [1.0, 0, 0] if abs(normal[0]) < 0.9 else [0, 1.0, 0])
    x /= np.linalg.norm(x)
    y = np.cross(normal, x)
    angle = np.arctan2((V[B] - centre) @ y, (V[B] - centre) @ x)
    edges = []
    for k in range(count):
        start = B[np.argmin(np.abs(np.angle(np.exp(1j * (angle - 2 * np.pi * k / count)))))]
        path = [start]
        while path[-1] != apex:
            path.append(toward_apex[path[-1]])
        total = from_apex[start]
        path = [v for v in path if from_apex[v] >= (1 - reach) * total]
        edges += list(zip(path, path[1:]))
    return np.array(edges, dtype=np.int64)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", default=collection.default_dir())
    parser.add_argument("--only", nargs="*")
    parser.add_argument("--limit", type=float, default=0.05)
    parser.add_argument("--reach", type=float, default=0.6)
    args = parser.parse_args(argv)
    if collection.absent(args.samples, "dart_bench"):
        return 0
    print(f"darts at {100 * args.limit:g} %, each {100 * args.reach:g} % of the way to the apex")
    print(f"{'sample':34} {'faces':>6} {'darts':>5} {'E/diag':>10} {'max prin':>9} {'s':>7} {'E/E(none)':>9}")
    for name in args.only or CAPS:
        path = os.path.join(args.samples, name + ".obj")
        if not os.path.exists(path):
            continue
        V, F = read_obj(path)
        plain = None
        for count in (0, 2, 3):
            darts = dart_edges(V, F, count, args.reach) if count else None
            start = time.perf_counter()
            try:
                r = core.fit_mesh(V, F, darts=darts, max_strain=args.limit)
            except (core.FitError, ValueError) as err:
                print(f"{name:34} {len(F):6d} {count:5d} failed: {err}")
                continue
            seconds = time.perf_counter() - start
            e = r.metrics["shape_error_over_diagonal"]
            plain = e if count == 0 else plain
            ratio = f"{e / plain:9.3f}" if plain else ""
            print(f"{name:34} {len(F):6d} {count:5d} {e:10.3e} {100 * r.metrics['max_principal_strain']:8.3f}% "
                  f"{seconds:7.1f} {ratio}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
