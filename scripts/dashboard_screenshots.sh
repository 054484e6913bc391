#!/usr/bin/env bash
# The dashboard screenshots of docs/dashboard.md (and the README: docs/dashboard.png), made with the headless native viewer (software Vulkan):
# zara1 with the scene photo and attention, univ window 0 (its most crowded start), compare sgan zara1.
# Needs the data ($AVGCN_DATA), the Social-GAN generators ($AVGCN_SGAN_DIR) and the scene photos
# ($AVGCN_SCENES, or `avgcn data download --scenes`). Usage: scripts/dashboard_screenshots.sh [OUTDIR]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-docs}
rec=$(mktemp -d)
trap 'rm -rf "$rec"' EXIT
py=${PYTHON:-python}
avgcn() { "$py" cli.py "$@"; }

# zara1, window 587: 6 pedestrians; step t_obs + 3, pedestrian 147 focal (3 of the others in its field)
avgcn viz scene zara1 --window 587 --focal 147 --out "$rec/zara1.rrd"
avgcn viz screenshot "$rec/zara1.rrd" "$out/dashboard.png" --frame 10
# univ window 0: the focal pedestrian's samples and those of the neighbours it weighs above uniform
avgcn viz scene univ --window 0 --samples-for neighbours --out "$rec/univ.rrd"
avgcn viz screenshot "$rec/univ.rrd" "$out/dashboard-univ.png" --frame 9
# AVGCN vs Social-GAN on the same zara1 window
avgcn compare sgan zara1 --window 587 --focal 147 --out "$rec/compare.rrd"
avgcn viz screenshot "$rec/compare.rrd" "$out/dashboard-compare.png" --frame 10 --size 2000x1000

# 256-colour PNGs (well under 1 MB each)
"$py" - "$out"/dashboard{,-univ,-compare}.png <<'PY'
import sys
from PIL import Image
for path in sys.argv[1:]:
    Image.open(path).convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
    print(path)
PY
