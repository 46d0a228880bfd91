"""Pattern export (export_core + mesh.flatfit_export_pattern): files read back with ezdxf
(python3-ezdxf: entity count, layer names, $INSUNITS) and xml.etree (SVG sizes in mm / in
matching the viewBox, one <g> per piece, seam and cut groups), the PDF's page box. The
bpy-free tests also run under plain python3; the operator tests need Blender."""

import math
import os
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import helpers

try:
    import bpy
except ImportError:
    bpy = None

ezdxf = pytest.importorskip("ezdxf")  # python3-ezdxf (scripts/setup.sh)

SVG_NS = "{http://www.w3.org/2000/svg}"
blender = pytest.mark.blender


def export_core():
    helpers.add_addon_to_path()
    from flatfit import core, export_core as ec
    if not core.native_available():
        pytest.skip("the native module is not built")
    return ec


def two_rectangles():
    """Two grid rectangles (300 x 200 mm and 100 x 150 mm, in metres) lying on top of each
    other in UV: the export must place them apart."""
    Va, qa = helpers.grid(3, 2, 1.0)
    Va[:, 0] *= 0.3
    Va[:, 1] *= 0.2
    Vb, qb = helpers.grid(2, 3, 1.0)
    Vb[:, 0] *= 0.1
    Vb[:, 1] *= 0.15
    F = np.array(helpers.triangles_of(qa) + [tuple(i + len(Va) for i in t) for t in helpers.triangles_of(qb)])
    V = np.vstack([Va, Vb])
    return V, V[:, :2].copy(), F.astype(np.int32)


def svg_root(path):
    root = ET.parse(path).getroot()
    assert root.tag == SVG_NS + "svg"
    return root


def svg_size(root):
    (w, wu), (h, hu) = [re.fullmatch(r"([0-9.]+)([a-z]+)", root.get(k)).groups() for k in ("width", "height")]
    vb = [float(x) for x in root.get("viewBox").split()]
    return float(w), wu, float(h), hu, vb


def polygon_points(el):
    return np.array([[float(c) for c in p.split(",")] for p in el.get("points").split()])


def closed_length(P):
    return float(np.linalg.norm(np.roll(P, -1, axis=0) - P, axis=1).sum())


def test_svg_dxf_pdf_read_back(tmp_path):
    ec = export_core()
    V, U, F = two_rectangles()
    base = str(tmp_path / "two")
    r = ec.export_pattern(U, F, V, svg=base + ".svg", dxf=base + ".dxf", pdf=base + ".pdf",
                          name_prefix="panel", strain_colours=True)
    assert [p["name"] for p in r["pieces"]] == ["panel_1", "panel_2"]
    assert r["written"] == [base + ".svg", base + ".dxf", base + ".pdf"]

    # SVG: XML, sizes in mm equal to the sheet and to the viewBox, groups per piece.
    root = svg_root(base + ".svg")
    w, wu, h, hu, vb = svg_size(root)
    assert (wu, hu) == ("mm", "mm") and vb[:2] == [0, 0]
    assert w == pytest.approx(r["sheet_width"], abs=1e-5) and h == pytest.approx(r["sheet_height"], abs=1e-5)
    assert vb[2:] == [w, h]
    groups = {g.get("id"): g for g in root.iter(SVG_NS + "g")}
    for name, size in (("panel_1", (300, 200)), ("panel_2", (100, 150))):
        assert name in groups and name + "_cut" in groups and name + "_seam" in groups
        seam = [polygon_points(p) for p in groups[name + "_seam"].iter(SVG_NS + "polygon")]
        assert len(seam) == 1
        assert closed_length(seam[0]) == pytest.approx(2 * sum(size), rel=1e-6)
        # Round-joined 10 mm allowance around a rectangle: 2 (w + h) + 2 pi 10.
        cut = [polygon_points(p) for p in groups[name + "_cut"].iter(SVG_NS + "polygon")]
        assert closed_length(cut[0]) == pytest.approx(2 * sum(size) + 2 * math.pi * 10, rel=1e-4)
        assert len(list(groups[name + "_strain"].iter(SVG_NS + "polygon"))) == (12 if name == "panel_1" else 12)
    assert "test_rectangle" in groups

    # DXF: R12, units, one layer per piece, entity counts.
    doc = ezdxf.readfile(base + ".dxf")
    assert doc.dxfversion == "AC1009"
    assert doc.header["$INSUNITS"] == 4
    layers = {layer.dxf.name for layer in doc.layers}
    assert {"panel_1", "panel_2", "TEST_RECTANGLE"} <= layers
    msp = doc.modelspace()
    for name in ("panel_1", "panel_2"):
        ents = msp.query(f'*[layer=="{name}"]')
        kinds = sorted(e.dxftype() for e in ents)
        # cut + seam + 2 arrow heads (POLYLINE), the grain shaft (LINE), the name (TEXT)
        assert kinds == ["LINE", "POLYLINE", "POLYLINE", "POLYLINE", "POLYLINE", "TEXT"], kinds
        closed = [e for e in ents if e.dxftype() == "POLYLINE" and e.is_closed]
        assert len(closed) == 2
        seam = [e for e in closed if e.dxf.color == 1]
        assert len(seam) == 1
        pts = np.array([(v.dxf.location.x, v.dxf.location.y) for v in seam[0].vertices])
        size = (300, 200) if name == "panel_1" else (100, 150)
        assert closed_length(pts) == pytest.approx(2 * sum(size), rel=1e-9)
    assert len(msp) == 2 * 6 + 2
    # Pieces apart: bounding boxes of the cut lines do not intersect.
    boxes = []
    for name in ("panel_1", "panel_2"):
        cut = [e for e in msp.query(f'POLYLINE[layer=="{name}"]') if e.is_closed and e.dxf.color == 7][0]
        pts = np.array([(v.dxf.location.x, v.dxf.location.y) for v in cut.vertices])
        boxes.append((pts.min(axis=0), pts.max(axis=0)))
    (lo1, hi1), (lo2, hi2) = boxes
    assert np.any(hi1 < lo2) or np.any(hi2 < lo1)

    # PDF: one page of the sheet's size in points.
    text = open(base + ".pdf", "rb").read().decode("latin-1")
    boxes = re.findall(r"/MediaBox \[ *0 0 ([0-9.]+) ([0-9.]+) *\]", text)
    assert len(boxes) == 1 and r["pdf_pages"] == 1
    assert float(boxes[0][0]) == pytest.approx(r["sheet_width"] * 72 / 25.4, abs=1e-3)


def test_inches_and_tiles(tmp_path):
    ec = export_core()
    V, U, F = two_rectangles()
    base = str(tmp_path / "inch")
    r = ec.export_pattern(U, F, None, svg=base + ".svg", dxf=base + ".dxf", pdf=base + ".pdf",
                          unit="in", tile="letter", seam_allowance=0.0)
    w, wu, h, hu, vb = svg_size(svg_root(base + ".svg"))
    assert (wu, hu) == ("in", "in") and w == pytest.approx(r["sheet_width"] / 25.4, abs=1e-5)
    doc = ezdxf.readfile(base + ".dxf")
    assert doc.header["$INSUNITS"] == 1
    # No allowance: cut line only (no seam polyline), coordinates in inches.
    closed = [e for e in doc.modelspace().query('POLYLINE[layer=="piece_1"]') if e.is_closed]
    assert len(closed) == 1
    pts = np.array([(v.dxf.location.x, v.dxf.location.y) for v in closed[0].vertices])
    assert closed_length(pts) * 25.4 == pytest.approx(1000.0, rel=1e-9)
    text = open(base + ".pdf", "rb").read().decode("latin-1")
    boxes = re.findall(r"/MediaBox \[ *0 0 ([0-9.]+) ([0-9.]+) *\]", text)
    assert len(boxes) == r["pdf_pages"] > 1
    assert all(float(bw) == pytest.approx(612, abs=0.01) and float(bh) == pytest.approx(792, abs=0.01)
               for bw, bh in boxes)


def test_corners_split_at_uv_seams_and_validators():
    ec = export_core()
    # Two triangles sharing vertices 0 and 2, but with different UVs on each side: two pieces.
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.array([[[0, 0], [1, 0], [1, 1]], [[5, 5], [6, 6], [5, 6]]], float)
    U, F, Vp = ec.pattern_from_corners(V, tris, uv)
    assert U.shape == (6, 2) and F.shape == (2, 3) and Vp.shape == (6, 3)
    assert np.allclose(U[F], uv) and np.allclose(Vp[F], V[tris])
    same = np.array([[[0, 0], [1, 0], [1, 1]], [[0, 0], [1, 1], [0, 1]]], float)
    U, F, _ = ec.pattern_from_corners(V, tris, same)
    assert U.shape == (4, 2)
    with pytest.raises(ValueError):
        ec.pattern_from_corners(V, tris, uv[:, :2])
    with pytest.raises(ValueError):
        ec.export_pattern(U, F, svg="/tmp/x.svg", unit="cm")
    with pytest.raises(ValueError):
        ec.export_pattern(U, F)  # nothing to write
    with pytest.raises(ValueError):
        ec.export_pattern(U, F, svg="/tmp/x.svg", strain_colours=True)
    with pytest.raises(ValueError):
        ec.export_pattern(U, F, svg="/tmp/x.svg", seam_allowance=-1)
    with pytest.raises(ValueError):
        ec.export_pattern(U, F, svg="/tmp/x.svg", bogus=1)
    assert ec.unit_from_scene('IMPERIAL', 1.0) == ("in", 1.0)
    assert ec.unit_from_scene('METRIC', 0.01) == ("mm", 0.01)
    with pytest.raises(ValueError):
        ec.unit_from_scene('METRIC', 0.0)


def test_shared_seams_get_notches_and_labels(tmp_path):
    """A 0.4 m x 0.3 m sheet cut down its middle by a UV seam: two pieces sharing a 300 mm
    seam. The DXF read back: one closed cut line per piece, a notch LINE on NOTCHES at 0, 100,
    200, 300 mm on each side, the label A on LABELS on both; the SVG has the two groups."""
    ec = export_core()
    V, quads = helpers.grid(4, 3, 1.0)
    V[:, 0] *= 0.4
    V[:, 1] *= 0.3
    tris = np.array(helpers.triangles_of(quads))
    uv = V[tris][:, :, :2].copy()
    right = V[tris][:, :, 0].mean(axis=1) > 0.2
    uv[right, :, 0] += 0.1  # the right half's pattern apart from the left's: a UV seam at x = 0.2
    U, F, Vp = ec.pattern_from_corners(V, tris, uv)
    base = str(tmp_path / "sheet")
    result = ec.export_pattern(U, F, Vp, svg=base + ".svg", dxf=base + ".dxf", names=["Left", "Right"])
    assert [s["label"] for s in result["seams"]] == ["A"]
    seam = result["seams"][0]
    assert seam["length"] == pytest.approx(300.0)
    assert seam["notch_arc"] == pytest.approx([0.0, 100.0, 200.0, 300.0])
    assert sorted(side["piece"] for side in seam["sides"]) == ["Left", "Right"]
    for side in seam["sides"]:
        assert side["pattern_length"] == pytest.approx(300.0)
        arc = np.linalg.norm(np.array(side["notches"]) - side["notches"][0], axis=1)
        assert arc == pytest.approx([0.0, 100.0, 200.0, 300.0])
    doc = ezdxf.readfile(base + ".dxf")
    msp = doc.modelspace()
    assert {"NOTCHES", "LABELS"} <= {layer.dxf.name for layer in doc.layers}
    for piece in ("Left", "Right"):
        cut = [e for e in msp.query(f'POLYLINE[layer=="{piece}"]') if e.is_closed and e.dxf.color == 7]
        assert len(cut) == 1
    assert len(msp.query('LINE[layer=="NOTCHES"]')) == 8
    assert [e.dxf.text for e in msp.query('TEXT[layer=="LABELS"]')] == ["A", "A"]
    root = svg_root(base + ".svg")
    groups = {g.get("id"): g for g in root.iter(SVG_NS + "g")}
    assert len(list(groups["notches"])) == 8 and len(list(groups["labels"])) == 2
    ends = ec.export_pattern(U, F, Vp, svg=base + "_ends.svg", notch_spacing=0)
    assert ends["seams"][0]["notch_arc"] == pytest.approx([0.0, 300.0])
    assert ec.export_pattern(U, F, Vp, svg=base + "_none.svg", seam_marks=False)["seams"] == []
    assert ec.export_pattern(U, F, svg=base + "_no_v.svg")["seams"] == []  # no 3D: nothing shared


# --- the operator -----------------------------------------------------------------------------

def pattern_object(name="Panel", size=(0.4, 0.25)):
    V, quads = helpers.grid(4, 2, 1.0)
    V[:, 0] *= size[0]
    V[:, 1] *= size[1]
    obj = helpers.make_object(name, V, quads)
    from flatfit import mesh_io
    mesh_io.write_uv_per_vertex(obj.data, "Pattern", V[:, :2])
    return obj


def run_export(**kwargs):
    try:
        return bpy.ops.mesh.flatfit_export_pattern(**kwargs), ""
    except RuntimeError as err:
        return {'CANCELLED'}, str(err)


@blender
def test_operator_writes_all_three_in_scene_units(addon, tmp_path):
    obj = pattern_object()
    before = helpers.snapshot(obj.data)
    base = str(tmp_path / "panel")
    result, message = run_export(filepath=base + ".svg", strain_colours=True, tile='A4')
    assert result == {'FINISHED'}, message
    for ext in (".svg", ".dxf", ".pdf"):
        assert os.path.isfile(base + ext)
    assert helpers.same_geometry(before, helpers.snapshot(obj.data))
    w, wu, h, hu, vb = svg_size(svg_root(base + ".svg"))
    assert wu == "mm"
    doc = ezdxf.readfile(base + ".dxf")
    assert doc.header["$INSUNITS"] == 4
    assert "Panel" in {layer.dxf.name for layer in doc.layers}
    seam = [e for e in doc.modelspace().query('POLYLINE[layer=="Panel"]') if e.is_closed and e.dxf.color == 1]
    pts = np.array([(v.dxf.location.x, v.dxf.location.y) for v in seam[0].vertices])
    assert closed_length(pts) == pytest.approx(2 * (400 + 250), rel=1e-6)  # float32 UVs
    shafts = list(doc.modelspace().query('LINE[layer=="Panel"]'))
    assert shafts and all(abs(e.dxf.end.x - e.dxf.start.x) < 1e-6 for e in shafts)  # Grain: Up, along +v

    # An imperial scene in centimetres: inches in the files, lengths still true.
    units = bpy.context.scene.unit_settings
    units.system, units.scale_length = 'IMPERIAL', 0.01
    try:
        result, message = run_export(filepath=base + "_in.svg", write_pdf=False)
    finally:
        units.system, units.scale_length = 'METRIC', 1.0
    assert result == {'FINISHED'}, message
    doc = ezdxf.readfile(base + "_in.dxf")
    assert doc.header["$INSUNITS"] == 1
    seam = [e for e in doc.modelspace().query('POLYLINE[layer=="Panel"]') if e.is_closed and e.dxf.color == 1]
    pts = np.array([(v.dxf.location.x, v.dxf.location.y) for v in seam[0].vertices])
    assert closed_length(pts) * 25.4 == pytest.approx(2 * (4.0 + 2.5), rel=1e-6)  # 0.4 units = 4 mm


@blender
def test_operator_refuses_a_mesh_without_pattern(addon, tmp_path):
    V, quads = helpers.grid(2, 2)
    helpers.make_object("Bare", V, quads)
    result, message = run_export(filepath=str(tmp_path / "bare.svg"))
    assert result == {'CANCELLED'} and "Pattern" in message
    assert not os.path.exists(tmp_path / "bare.svg")
