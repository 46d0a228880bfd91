"""The bpy-free layer for several patches (patches.py, core.fit_mesh, core.write_result_obj).
Runs under plain python3 too."""

import numpy as np
import pytest

import helpers

helpers.add_addon_to_path()
from flatfit import core, patches  # noqa: E402


def test_connected_labels():
    assert patches.connected_labels(6, [[0, 1], [4, 5], [1, 3]]).tolist() == [0, 0, 1, 0, 2, 2]
    assert patches.connected_labels(3, np.empty((0, 2))).tolist() == [0, 1, 2]
    # A long chain given backwards: still one component.
    n = 1000
    chain = np.column_stack([np.arange(n - 1, 0, -1), np.arange(n - 2, -1, -1)])
    assert set(patches.connected_labels(n, chain).tolist()) == {0}


def _bowtie_loops():
    loop_poly = np.array([0, 0, 0, 1, 1, 1])
    loop_vert = np.array([0, 1, 2, 0, 3, 4])
    edges = np.array([[0, 1], [1, 2], [2, 0], [0, 3], [3, 4], [4, 0]])
    return loop_poly, loop_vert, np.arange(6), edges


def test_polygon_patches_seams_and_lone_vertices():
    loop_poly, loop_vert, loop_edge, edges = _bowtie_loops()
    no_seam = np.zeros(6, dtype=bool)
    # Faces meeting at a lone vertex stay one patch (the check then names that vertex) ...
    assert patches.polygon_patches(2, loop_poly, loop_edge, no_seam, loop_vert, edges).tolist() == [0, 0]
    # ... unless a seam touches the vertex.
    seam = no_seam.copy()
    seam[0] = True
    assert patches.polygon_patches(2, loop_poly, loop_edge, seam, loop_vert, edges).tolist() == [0, 1]


def test_pack_offsets_never_overlap():
    rng = np.random.default_rng(3)
    pieces = [rng.random((20, 2)) * rng.uniform(0.1, 3.0, 2) + rng.uniform(-5, 5, 2) for _ in range(9)]
    offsets = patches.pack_offsets(pieces, gap=0.1)
    placed = [p + o for p, o in zip(pieces, offsets)]
    assert not patches.boxes_overlap(placed)
    lo = np.min(np.vstack(placed), axis=0)
    assert np.allclose(lo, 0.0)
    with pytest.raises(ValueError):
        patches.pack_offsets(pieces, gap=-1)


def two_patch_grid():
    """An 8 x 4 quad grid, gently curved, cut in two at x = 0.5 (labels per triangle)."""
    V, quads = helpers.grid(8, 4, 1.0)
    V[:, 2] = 0.2 * (V[:, 0] - 0.5) ** 2 + 0.1 * V[:, 1] ** 2
    F = np.array(helpers.triangles_of(quads), dtype=np.int32)
    label = (V[F].mean(axis=1)[:, 0] > 0.5).astype(int)
    return V, F, label


def corner_strain(V, F, corner_U):
    """Strain of every triangle edge from positions and per-corner pattern points."""
    out = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        lv = np.linalg.norm(V[F[:, a]] - V[F[:, b]], axis=1)
        lu = np.linalg.norm(corner_U[:, a] - corner_U[:, b], axis=1)
        out.append(np.abs(lv / lu - 1.0))
    return np.concatenate(out)


def test_fit_mesh_two_patches(tmp_path):
    V, F, label = two_patch_grid()
    r = core.fit_mesh(V, F, label, names=["left", "right"], method="direct", max_strain=0.05)
    assert [pf.name for pf in r.patches] == ["left", "right"]
    seam = np.flatnonzero(np.isclose(V[:, 0], 0.5))
    assert np.array_equal(r.V[seam], V[seam])  # shared and unmoved
    assert corner_strain(r.V, F, r.corner_U).max() <= 0.05 + 1e-9
    assert r.metrics["max_strain"] == pytest.approx(corner_strain(r.V, F, r.corner_U).max(), abs=1e-12)
    pieces = [pf.pattern()[np.unique(pf.patch.F)] for pf in r.patches]
    assert not patches.boxes_overlap(pieces)
    again = core.mesh_metrics(V, F, [pf.patch for pf in r.patches], r.V, r.corner_U)
    assert again["max_strain"] == pytest.approx(r.metrics["max_strain"], abs=1e-12)
    assert again["shape_error"] == pytest.approx(r.metrics["shape_error"], rel=1e-9)

    path = tmp_path / "two.obj"
    core.write_result_obj(path, r.V, F, r.corner_U, [pf.patch for pf in r.patches])
    text = path.read_text().splitlines()
    assert sum(line.startswith("g ") for line in text) == 2
    assert sum(line.startswith("vt ") for line in text) == len(V) + len(seam)


def test_fit_mesh_errors_name_the_patch():
    V, F, label = two_patch_grid()
    with pytest.raises(core.Cancelled):
        core.fit_mesh(V, F, label, progress=lambda *a: False, method="direct")
    calls = []

    def progress(stage, fraction, candidate, candidates, patch, num):
        calls.append((patch, num))
        return True

    core.fit_mesh(V, F, label, progress=progress, workers=1, method="fl")
    assert {p for p, _ in calls} == {0, 1} and {n for _, n in calls} == {2}


def test_normalised_layout():
    corner = np.array([[[2.0, 1.0], [4.0, 1.0], [2.0, 2.0]]])
    uv, scale = core.normalised_layout(corner)
    assert scale == 2.0 and uv.min() == 0.0 and uv.max() == 1.0
    assert np.allclose(uv * scale + [2.0, 1.0], corner)


def test_error_in_one_patch_names_it_and_maps_indices(monkeypatch):
    V, F, label = two_patch_grid()
    real = core._native_fit
    native = core.native()

    def fail_on_right(Vp, Fp, options, progress):
        if Vp[:, 0].min() >= 0.5 - 1e-12:
            raise native.FitError("could not reach the strain limit")
        return real(Vp, Fp, options, progress)

    monkeypatch.setattr(core, "_native_fit", fail_on_right)
    with pytest.raises(core.FitError, match="^right: could not reach"):
        core.fit_mesh(V, F, label, names=["left", "right"], method="direct", workers=2)


def subdivide(V, U, F):
    """1-to-4 midpoint split of (V, U, F): each small triangle is an affine image of its parent
    in both V and U, so every edge keeps its parent edge's strain."""
    F = np.asarray(F, dtype=np.int64)
    e = np.sort(np.vstack([F[:, [1, 2]], F[:, [2, 0]], F[:, [0, 1]]]), axis=1)
    uniq, inv = np.unique(e, axis=0, return_inverse=True)
    mid = len(V) + inv.reshape(3, -1).T  # midpoint opposite corner 0, 1, 2
    V2 = np.vstack([V, (V[uniq[:, 0]] + V[uniq[:, 1]]) / 2])
    U2 = np.vstack([U, (U[uniq[:, 0]] + U[uniq[:, 1]]) / 2])
    a, b, c = F.T
    ma, mb, mc = mid.T
    F2 = np.vstack([np.column_stack([a, mc, mb]), np.column_stack([mc, b, ma]),
                    np.column_stack([mb, ma, c]), np.column_stack([ma, mb, mc])])
    return V2, U2, F2.astype(np.int32)


def remeshing_fit(real):
    """A stand-in for a topology-changing native fit (like multiscale): the real fit, then
    subdivided; metrics recomputed natively for the new mesh."""
    def fit(V, F, options, progress):
        out = real(V, F, options, progress)
        V2, U2, F2 = subdivide(np.asarray(out["V"]), np.asarray(out["U"]), np.asarray(out["F"]))
        out = dict(out, V=V2, U=U2, F=F2)
        out["metrics"] = core.native().metrics(V, F, V2, U2, F2)
        return out
    return fit


def test_fit_mesh_remeshed_patches_still_meet(monkeypatch):
    V, F, label = two_patch_grid()
    monkeypatch.setattr(core, "_native_fit", remeshing_fit(core._native_fit))
    r = core.fit_mesh(V, F, label, names=["left", "right"], method="direct", max_strain=0.05)
    assert r.remeshed and len(r.F) == 4 * len(F)
    seam_in = np.flatnonzero(np.isclose(V[:, 0], 0.5))
    # The seam: 5 input vertices + 4 midpoints, each one vertex of the result, shared.
    used = [set(pf.patch.vertices.tolist()) for pf in r.patches]
    shared = np.array(sorted(used[0] & used[1]))
    assert len(shared) == 2 * len(seam_in) - 1
    s = V[seam_in[np.argsort(V[seam_in, 1])]]
    expected = np.vstack([s, (s[:-1] + s[1:]) / 2])
    assert sorted(map(tuple, r.V[shared])) == sorted(map(tuple, expected))
    assert sorted(r.source_vertex[r.source_vertex >= 0].tolist())[:1] == [0]
    assert np.array_equal(r.V[r.source_vertex >= 0], V[r.source_vertex[r.source_vertex >= 0]])
    assert corner_strain(r.V, r.F, r.corner_U).max() <= 0.05 + 1e-9
    again = core.mesh_metrics(V, F, r.input_patches, r.V, r.corner_U, [pf.patch for pf in r.patches])
    assert again["max_strain"] == pytest.approx(r.metrics["max_strain"], abs=1e-12)
    pieces = [pf.pattern()[np.unique(pf.patch.F)] for pf in r.patches]
    assert not patches.boxes_overlap(pieces)


def _cap_with_darts(n=12, radius=1.6):
    """A 2 x 2 grid lifted onto a sphere of the given radius, and four darts from the middle of
    each side a third of the way in: doubly curved cloth that darts flatten."""
    V, quads = helpers.grid(n, n, 2.0)
    V[:, :2] -= 1.0
    V[:, 2] = np.sqrt(radius ** 2 - V[:, 0] ** 2 - V[:, 1] ** 2)
    F = np.array(helpers.triangles_of(quads))
    mid = n // 2

    def at(i, j):
        return j * (n + 1) + i
    paths = ([at(mid, j) for j in range(mid - 1)], [at(mid, n - j) for j in range(mid - 1)],
             [at(i, mid) for i in range(mid - 1)], [at(n - i, mid) for i in range(mid - 1)])
    darts = np.array([e for path in paths for e in zip(path, path[1:])])
    return V, F, darts


def test_cut_open_splits_a_dart_but_not_its_tip():
    V, quads = helpers.grid(6, 6, 1.0)
    F = np.array(helpers.triangles_of(quads))
    whole = patches.split_triangles(F, np.zeros(len(F), dtype=np.int64))[0]
    # From the middle of the bottom edge (vertex 3) to the centre (24).
    cut = patches.cut_open(whole, [(10, 3), (10, 17), (17, 24)])
    assert sorted(cut.vertices[len(whole.vertices):].tolist()) == [3, 10, 17]
    assert np.array_equal(cut.vertices[cut.F], whole.vertices[whole.F])  # the same triangles
    assert core.check_patch(V[cut.vertices], cut.F).ok  # still a disk
    # Edges on the boundary or outside the patch cut nothing.
    assert patches.cut_open(whole, [(0, 1), (100, 101)]) is whole


def test_darts_bring_a_cap_closer_and_open_in_the_pattern():
    V, F, darts = _cap_with_darts()
    plain = core.fit_mesh(V, F, max_strain=0.05)
    darted = core.fit_mesh(V, F, darts=darts, max_strain=0.05)
    e_plain = plain.metrics["shape_error_over_diagonal"]
    e_darted = darted.metrics["shape_error_over_diagonal"]
    assert e_darted < 0.1 * e_plain  # measured 1.7e-5 against 1.3e-3
    assert darted.metrics["max_principal_strain"] <= 0.05
    assert len(darted.patches) == 1
    assert np.array_equal(darted.V[np.unique(darts)], V[np.unique(darts)])  # the darts stay sewn in 3D
    # Corners on the two sides of a dart's first edge have different pattern points there.
    a, b = darts[0]
    tris = [t for t in range(len(F)) if a in F[t] and b in F[t]]
    uv = [darted.corner_U[t][list(F[t]).index(a)] for t in tris]
    assert len(tris) == 2 and np.linalg.norm(uv[0] - uv[1]) > 1e-3


def _seams_of(result, F, tmp_path):
    """The seams export_pattern finds in a fit_mesh result (lengths in mm, the mesh in metres)."""
    from flatfit import export_core
    U, Fp, Vp = export_core.pattern_from_corners(result.V, F, result.corner_U)
    return export_core.export_pattern(U, Fp, Vp, svg=str(tmp_path / "seams.svg"), notch_spacing=100)["seams"]


def test_sewn_seams_match_within_a_tenth_of_a_percent(tmp_path):
    """Two halves of a spherical cap sharing a seam, and the cap with darts: every seam side's
    pattern length within 0.04 % of the seam's 3D length, so the two sides agree within 0.1 %,
    and so does every stretch between consecutive notches."""
    V, F, darts = _cap_with_darts()
    V = V * 0.3  # a 60 cm cap
    halves = (V[F].mean(axis=1)[:, 0] > 0).astype(np.int64)
    for label, cut in ((halves, None), (np.zeros(len(F), dtype=np.int64), darts)):
        r = core.fit_mesh(V, F, triangle_patch=label, darts=cut, max_strain=0.05)
        assert r.metrics["max_principal_strain"] <= 0.05
        seams = _seams_of(r, F, tmp_path)
        assert len(seams) == (1 if cut is None else 4)
        for seam in seams:
            a, b = seam["sides"]
            for side in (a, b):
                assert abs(side["pattern_length"] / seam["length"] - 1) <= 4e-4 + 1e-9
            assert abs(a["pattern_length"] - b["pattern_length"]) <= 1e-3 * seam["length"]
            stretch = [np.diff(s["notch_pattern_arc"]) for s in (a, b)]
            assert np.all(np.abs(stretch[0] - stretch[1]) <= 1e-3 * np.diff(seam["notch_arc"]) + 1e-9)


def test_sewing_is_refused_where_the_fit_cannot_keep_it():
    V, F, _ = _cap_with_darts()
    with pytest.raises(ValueError, match="seam"):
        core.fit_patch(V, F, seam_edges=[[14, 15]], max_strain=0.05)  # an inner edge
    with pytest.raises(ValueError, match="seams are kept"):
        core.fit_patch(V, F, seam_edges=[[0, 1]], max_strain=0.05, warp=0.01)


@pytest.mark.parametrize("limit", [0.01, 0.05])
@pytest.mark.parametrize("pieces", [2, 3])
def test_a_garment_panel_cut_by_seams_sews_together(tmp_path, limit, pieces):
    """The t-shirt front (cm) cut into 2 or 3 pieces by vertical seams along its triangles, fitted
    at 1 % and 5 %: every seam's sides within 0.1 % of each other, notch pairs within 1 mm of
    each other by arc length along their sides, each piece within the limit."""
    V, faces = helpers.read_obj(helpers.sample_path("garment_tshirt_front_diffavatar.obj"))
    F = np.array(faces)
    V = V * 0.01
    x = V[F].mean(axis=1)[:, 0]
    label = np.searchsorted(np.quantile(x, np.linspace(0, 1, pieces + 1)[1:-1]), x)
    r = core.fit_mesh(V, F, triangle_patch=label, max_strain=limit)
    assert r.metrics["max_principal_strain"] <= limit
    seams = _seams_of(r, F, tmp_path)
    assert len(seams) >= pieces - 1
    for seam in seams:
        a, b = seam["sides"]
        assert abs(a["pattern_length"] - b["pattern_length"]) <= 1e-3 * seam["length"]
        assert np.all(np.abs(np.array(a["notch_pattern_arc"]) - b["notch_pattern_arc"]) <= 1.0)  # mm
