#!/usr/bin/env bash
# The README's main command: set up, build, and fit the bundled t-shirt panel at 5 % strain.
# Writes to out/: the result mesh + pattern (OBJ: v = M, vt = D), the pattern as an SVG
# cutting pattern at true scale, a JSON report with every metric, and a picture (PNG).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/build.sh
mkdir -p out
sample=samples/garment_tshirt_front_diffavatar.obj
build/flatfit check "$sample"
build/flatfit fit "$sample" -o out/tshirt_fit.obj --max-strain 0.05 \
  --report out/tshirt_fit.json --svg out/tshirt_pattern.svg --unit-scale 0.01  # the model is in cm
build/flatfit metrics "$sample" out/tshirt_fit.obj > out/tshirt_metrics.json
blender --background --factory-startup --python-exit-code 1 --python scripts/render.py -- \
  out/tshirt_fit.obj out/tshirt_fit.png --patch "$sample" --max-strain 0.05 --unit-scale 0.01 >/dev/null 2>&1 ||
  { echo "demo: rendering the picture failed (see scripts/render.py)" >&2; exit 1; }
echo "demo: wrote out/tshirt_fit.obj, out/tshirt_pattern.svg, out/tshirt_fit.json, out/tshirt_metrics.json, out/tshirt_fit.png"
