#!/usr/bin/env bash
# The dashboard screenshots of docs/dashboard.md (and the README: docs/dashboard.png), made with the headless native
# viewer (software Vulkan): zara1 window 587 with the scene photo, attention and influence (pedestrian 147 focal),
# univ window 0 (57 pedestrians), compare AVGCN vs Social-GAN vs Social-STGCNN on zara1, and the annotated
# attention-vs-influence picture (docs/dashboard-influence.png, cut from the zara1 one).
# Needs the data ($AVGCN_DATA), the Social-GAN generators and Social-STGCNN weights ($AVGCN_SGAN_DIR) and the scene
# photos ($AVGCN_SCENES, or `avgcn data download --scenes`). Usage: scripts/dashboard_screenshots.sh [OUTDIR]
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-docs}
rec=$(mktemp -d)
trap 'rm -rf "$rec"' EXIT
py=${PYTHON:-python}
avgcn() { "$py" cli.py "$@"; }

# zara1, window 587: 6 pedestrians; pedestrian 147 focal throughout; step t_obs + 3
avgcn viz scene zara1 --window 587 --focal 147 --out "$rec/zara1.rrd"
avgcn viz screenshot "$rec/zara1.rrd" "$out/dashboard.png" --frame 10
# univ window 0 (57 pedestrians): the focal pedestrian's samples and those of the neighbours it weighs above uniform
avgcn viz scene univ --window 0 --samples-for neighbours --out "$rec/univ.rrd"
avgcn viz screenshot "$rec/univ.rrd" "$out/dashboard-univ.png" --frame 9
# AVGCN vs Social-GAN vs Social-STGCNN on the same zara1 window
avgcn compare sgan,stgcnn zara1 --window 587 --focal 147 --out "$rec/compare.rrd"
avgcn viz screenshot "$rec/compare.rrd" "$out/dashboard-compare.png" --frame 10 --size 2400x1100

# the annotated picture: the scene and the attention panel of dashboard.png, with numbered notes
"$py" - "$out/dashboard.png" "$out/dashboard-influence.png" <<'PY'
import sys
from PIL import Image, ImageDraw
shot = Image.open(sys.argv[1]).convert("RGB")
w, h = shot.size
scene = shot.crop((0, int(0.06 * h), int(0.625 * w), int(0.76 * h)))
panel = shot.crop((int(0.625 * w), int(0.13 * h), w, int(0.36 * h)))
notes = ["1  red halo on a neighbour's t_obs marker: AREA = attention weight (after the visual field)",
         "2  pale halo underneath: the attention network's own weight (before the field)",
         "3  dark ring: MEASURED influence, radius = how far the focal prediction moves without it (m)",
         "4  grey fan: the focal pedestrian's samples with every neighbour removed (same noise)",
         "5  panel: bars by the network's weight, 1/N dashed; influence in metres beside them"]
out = Image.new("RGB", (scene.width + panel.width + 20, max(scene.height, panel.height + 30 + 24 * len(notes))), "white")
out.paste(scene, (0, 0))
out.paste(panel, (scene.width + 20, 0))
draw = ImageDraw.Draw(out)
for i, text in enumerate(notes):
    draw.text((scene.width + 24, panel.height + 20 + 24 * i), text, fill=(20, 20, 20))
out.save(sys.argv[2])
PY

# full-colour PNGs, compressed (a 256-colour palette shifts the attention reds)
"$py" - "$out"/dashboard{,-univ,-compare,-influence}.png <<'PY'
import sys
from PIL import Image
for path in sys.argv[1:]:
    Image.open(path).convert("RGB").save(path, optimize=True)
    print(path)
PY
