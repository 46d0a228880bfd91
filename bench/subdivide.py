#!/usr/bin/env python3
"""Dense test patches for the multiscale benchmark: midpoint 1-to-4 subdivision of a sample.

    python3 bench/subdivide.py IN.obj TIMES OUT.obj

Every triangle is split into four at its edge midpoints (boundary edges included), TIMES times,
so the face count grows by 4^TIMES and the surface keeps its shape (a piecewise-flat copy of IN).
Reads and writes plain `v` / `f` OBJ (polygons are fanned; texture and normal indices dropped).
"""

import sys

import numpy as np


def read_obj(path):
    verts, faces = [], []
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            if line.startswith("v "):
                verts.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                idx = [int(tok.split("/")[0]) for tok in line.split()[1:]]
                idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
                faces += [[idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1)]
    return np.array(verts, dtype=float), np.array(faces, dtype=np.int64)


def subdivide(V, F):
    nv = len(V)
    e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])  # edges ab, bc, ca of every face
    key = np.minimum(e[:, 0], e[:, 1]) * nv + np.maximum(e[:, 0], e[:, 1])
    uniq, inverse = np.unique(key, return_inverse=True)
    a, b = uniq // nv, uniq % nv
    V2 = np.vstack([V, 0.5 * (V[a] + V[b])])
    m = nv + inverse.reshape(3, -1).T  # midpoints of ab, bc, ca per face
    x, y, z = F[:, 0], F[:, 1], F[:, 2]
    ab, bc, ca = m[:, 0], m[:, 1], m[:, 2]
    F2 = np.concatenate([np.stack([x, ab, ca], 1), np.stack([ab, y, bc], 1),
                         np.stack([ca, bc, z], 1), np.stack([ab, bc, ca], 1)])
    return V2, F2


def write_obj(path, V, F):
    with open(path, "w", encoding="utf-8") as fh:
        np.savetxt(fh, V, fmt="v %.9g %.9g %.9g")
        np.savetxt(fh, F + 1, fmt="f %d %d %d")


def main(argv):
    if len(argv) != 3:
        raise SystemExit(__doc__)
    V, F = read_obj(argv[0])
    for _ in range(int(argv[1])):
        V, F = subdivide(V, F)
    write_obj(argv[2], V, F)
    print(f"subdivide: {argv[2]}: {len(V)} vertices, {len(F)} faces")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
