#!/usr/bin/env python3
"""Packs the Blender add-on into an installable zip.

    python3 scripts/pack_addon.py ADDON_DIR OUT_ZIP

ADDON_DIR is addon/flatfit (with the built _flatfit_native*.so beside the Python files); the zip
holds it as flatfit/... so that Edit > Preferences > Add-ons > Install accepts it. __pycache__
folders and *.pyc files are left out. Fails (exit 1) when the compiled module is missing.
The CMake target `addon_zip` runs this script; tests import it and call `pack()`.
"""

import os
import sys
import zipfile
from pathlib import Path

EXCLUDED_DIRS = {"__pycache__", ".pytest_cache"}
EXCLUDED_SUFFIXES = {".pyc", ".pyo"}


class PackError(RuntimeError):
    pass


def pack(addon_dir, out_zip) -> list:
    """Writes OUT_ZIP; returns the archive names written. Raises PackError when ADDON_DIR is not
    an add-on folder or holds no compiled module."""
    addon_dir = Path(addon_dir).resolve()
    out_zip = Path(out_zip)
    if not (addon_dir / "__init__.py").is_file():
        raise PackError(f"{addon_dir} is not an add-on folder (no __init__.py)")
    natives = sorted(addon_dir.glob("_flatfit_native*.so")) + sorted(addon_dir.glob("_flatfit_native*.pyd"))
    if not natives:
        raise PackError(
            f"no compiled module _flatfit_native*.so in {addon_dir}: build it first, e.g.\n"
            "  cmake -S . -B build -DPython3_EXECUTABLE=/usr/bin/python3.11 && "
            "cmake --build build --target _flatfit_native -j2")
    package = addon_dir.name
    names = []
    out_zip.parent.mkdir(parents=True, exist_ok=True)
    tmp = out_zip.with_name(out_zip.name + ".part")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for root, dirs, files in os.walk(addon_dir):
            dirs[:] = sorted(d for d in dirs if d not in EXCLUDED_DIRS)
            for name in sorted(files):
                path = Path(root) / name
                if path.suffix in EXCLUDED_SUFFIXES or path.name.endswith(".part"):
                    continue
                arcname = (Path(package) / path.relative_to(addon_dir)).as_posix()
                zf.write(path, arcname)
                names.append(arcname)
    os.replace(tmp, out_zip)
    return names


def main(argv) -> int:
    if len(argv) != 3:
        print("usage: pack_addon.py ADDON_DIR OUT_ZIP", file=sys.stderr)
        return 2
    try:
        names = pack(argv[1], argv[2])
    except PackError as err:
        print(f"pack_addon: error: {err}", file=sys.stderr)
        return 1
    print(f"pack_addon: wrote {argv[2]} ({len(names)} files)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
