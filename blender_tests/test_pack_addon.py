"""scripts/pack_addon.py: zip layout, exclusions, clear failure without the compiled module."""

import glob
import importlib.util
import os
import shutil
import zipfile

import pytest

import helpers


def load_pack_module():
    path = os.path.join(helpers.REPO_ROOT, "scripts", "pack_addon.py")
    spec = importlib.util.spec_from_file_location("pack_addon", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_zip_layout(tmp_path):
    if not glob.glob(os.path.join(helpers.ADDON_DIR, "_flatfit_native*.so")):
        pytest.skip("the native module is not built")
    pack = load_pack_module()
    # A stray __pycache__ must stay out of the zip.
    cache = tmp_path / "addon" / "flatfit"
    shutil.copytree(helpers.ADDON_DIR, cache, ignore=shutil.ignore_patterns("__pycache__"))
    (cache / "__pycache__").mkdir()
    (cache / "__pycache__" / "core.cpython-311.pyc").write_bytes(b"x")
    out = tmp_path / "flatfit_addon.zip"
    names = pack.pack(cache, out)
    with zipfile.ZipFile(out) as zf:
        listed = zf.namelist()
    assert sorted(listed) == sorted(names)
    assert "flatfit/__init__.py" in listed and "flatfit/core.py" in listed
    assert any(n.startswith("flatfit/_flatfit_native") and n.endswith(".so") for n in listed)
    assert all(n.startswith("flatfit/") for n in listed)
    assert not any("__pycache__" in n or n.endswith(".pyc") for n in listed)


def test_missing_native_fails_clearly(tmp_path, capsys):
    pack = load_pack_module()
    addon = tmp_path / "flatfit"
    shutil.copytree(helpers.ADDON_DIR, addon, ignore=shutil.ignore_patterns("*.so", "__pycache__"))
    with pytest.raises(pack.PackError, match="_flatfit_native"):
        pack.pack(addon, tmp_path / "x.zip")
    assert pack.main(["pack_addon.py", str(addon), str(tmp_path / "x.zip")]) == 1
    assert "build it first" in capsys.readouterr().err
    assert not (tmp_path / "x.zip").exists()
    assert pack.main(["pack_addon.py"]) == 2
