#!/usr/bin/env bash
# Makes docs/images/pattern_export.png: fits the bundled t-shirt front at 5 % strain, exports
# its pattern as a cutting pattern (SVG with strain colours, 10 mm seam allowance, grain line,
# test rectangle; the sample is in centimetres, hence --unit-scale 0.01) and renders the SVG
# with rsvg-convert (librsvg2-bin). BUILD=folder picks the build (default: build).
set -euo pipefail
cd "$(dirname "$0")/.."
build="${BUILD:-build}"
[ -x "$build/flatfit" ] || { echo "make_export_picture: $build/flatfit missing: build first (scripts/build.sh)" >&2; exit 2; }
command -v rsvg-convert >/dev/null || { echo "make_export_picture: rsvg-convert missing (apt-get install librsvg2-bin)" >&2; exit 2; }
out="$(mktemp -d "${TMPDIR:-/tmp}/flatfit-export-picture.XXXXXX")"
trap 'rm -rf "$out"' EXIT
"$build/flatfit" fit samples/garment_tshirt_front_diffavatar.obj -o "$out/tshirt.obj" --max-strain 0.05 -q
"$build/flatfit" export "$out/tshirt.obj" --unit-scale 0.01 --name tshirt_front --strain-colours \
  --svg "$out/tshirt.svg" --dxf "$out/tshirt.dxf" --pdf "$out/tshirt.pdf"
mkdir -p docs/images
rsvg-convert --width 900 --background-color white "$out/tshirt.svg" -o docs/images/pattern_export.png
echo "make_export_picture: wrote docs/images/pattern_export.png"
