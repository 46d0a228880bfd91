"""The bpy-free core: validators (ValueError) and the native check on cases a Blender mesh
cannot hold (index out of range). Runs inside Blender and under plain python3."""

import sys

import numpy as np
import pytest

import helpers

helpers.add_addon_to_path()
from flatfit import core  # noqa: E402

TRI_V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=np.float64)
TRI_F = np.array([[0, 1, 2]], dtype=np.int32)


def test_core_imports_without_bpy():
    import ast

    tree = ast.parse(open(core.__file__, encoding="utf-8").read())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module.split(".")[0])
    assert not imported & {"bpy", "bmesh", "mathutils", "addon_utils"}, imported
    if "bpy" not in sys.modules:  # plain python3: the package must not pull in the bpy parts
        assert "flatfit.operators" not in sys.modules


def test_valid_triangle():
    r = core.check_patch(TRI_V, TRI_F)
    assert r.ok and r.problem == "ok" and r.message == ""
    assert r.stats["num_vertices"] == 3 and r.stats["num_faces"] == 1 and r.stats["num_edges"] == 3
    assert r.stats["area"] == pytest.approx(0.5)
    assert r.stats["boundary_length"] == pytest.approx(2 + np.sqrt(2))
    assert r.vertices.size == 0 and r.faces.size == 0
    assert "3 vertices" in r.summary()


def test_conversions_accepted():
    # float32 positions, int64 indices and lists convert; Fortran order too.
    r = core.check_patch(TRI_V.astype(np.float32), TRI_F.astype(np.int64))
    assert r.ok
    assert core.check_patch(TRI_V.tolist(), [[0, 1, 2]]).ok
    assert core.check_patch(np.asfortranarray(TRI_V), np.asfortranarray(TRI_F)).ok


@pytest.mark.parametrize("V, what", [
    (np.zeros((3, 2)), "shape"),
    (np.zeros(9), "shape"),
    (np.zeros((3, 3, 1)), "shape"),
    (np.array([["a", "b", "c"]] * 3), "dtype"),
    (np.zeros((3, 3), dtype=complex), "dtype"),
    (np.zeros((3, 3), dtype=bool), "dtype"),
])
def test_bad_vertices_raise(V, what):
    with pytest.raises(ValueError, match="V must"):
        core.check_patch(V, TRI_F)


@pytest.mark.parametrize("F", [
    np.zeros((1, 4), dtype=np.int32),
    np.zeros(3, dtype=np.int32),
    np.array([[0.0, 1.0, 2.0]]),
    np.array([[True, False, True]]),
    np.array([[0, 1, 2**40]], dtype=np.int64),
])
def test_bad_faces_raise(F):
    with pytest.raises(ValueError, match="F"):
        core.check_patch(TRI_V, F)


def test_index_out_of_range():
    r = core.check_patch(TRI_V, np.array([[0, 1, 2], [0, 2, 7]], dtype=np.int32))
    assert not r.ok and r.problem == "index_out_of_range"
    assert r.faces.tolist() == [1]
    assert "outside" in r.message


def test_negative_index():
    r = core.check_patch(TRI_V, np.array([[0, 1, -1]], dtype=np.int32))
    assert r.problem == "index_out_of_range"


def test_empty():
    r = core.check_patch(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32))
    assert r.problem == "empty"


def test_require_patch_raises_patch_error():
    V, quads = helpers.grid(2, 2)
    F = np.array(helpers.triangles_of(quads))
    assert core.require_patch(V, F).ok
    with pytest.raises(core.PatchError) as info:
        core.require_patch(V, np.vstack([F, F[:1]]))
    assert isinstance(info.value, ValueError)
    assert info.value.result.problem == "duplicate_face"


def test_strain_fraction():
    assert core.strain_fraction(5.0) == pytest.approx(0.05)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError):
            core.strain_fraction(bad)


def test_native_features():
    assert core.native_available()
    assert core.has_native("check_patch")
    assert not core.has_native("no_such_function")
