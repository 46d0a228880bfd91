#!/usr/bin/env bash
# Makes docs/images/addon_panel.png: Blender 3.4 with its UI under Xvfb (package xvfb), the
# t-shirt front fitted at 2 % in a centimetre scene, the sidebar at its default width
# (docs/panel_screenshot.py). Run it after changing the panel, and look at the picture.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v xvfb-run >/dev/null || { echo "make_panel_screenshot: xvfb-run missing (apt-get install xvfb xauth)" >&2; exit 2; }
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
# Opening a saved file skips the splash screen.
blender --background --factory-startup --python-expr \
  "import bpy; bpy.ops.wm.save_as_mainfile(filepath='$tmp/start.blend')" >/dev/null 2>&1
export BLENDER_USER_CONFIG="$tmp/config" BLENDER_USER_SCRIPTS="$tmp/scripts"
xvfb-run -a -s "-screen 0 1600x1500x24" blender --factory-startup --enable-event-simulate "$tmp/start.blend" \
  --python docs/panel_screenshot.py -- "$PWD/docs/images/addon_panel.png" > "$tmp/log" 2>&1 ||
  { cat "$tmp/log" >&2; echo "make_panel_screenshot: Blender failed" >&2; exit 1; }
grep '^panel_screenshot:' "$tmp/log"
