"""Sweep of the visual-field angle on the validation splits (paper II.C.2: 120° was best there).

    python scripts/sweep_field_angle.py --data ../shared/datasets/eth_ucy [--angles 60 90 120 150 180]

Inference-time sweep: each fold's trained ``vgcn`` and ``avgcn`` checkpoints (trained at 120°)
are evaluated with the filter set to each angle; best-of-20 ADE/FDE, seed 0, val split.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from avgcn.checkpoint import default_checkpoint
from avgcn.config import SCENES
from avgcn.data import load_split
from avgcn.report import text_table
from avgcn.train import load_predictor, validate

p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
p.add_argument("--data", required=True)
p.add_argument("--scenes", nargs="+", default=list(SCENES))
p.add_argument("--variants", nargs="+", default=["vgcn", "avgcn"])
p.add_argument("--angles", nargs="+", type=float, default=[60, 90, 120, 150, 180, 360])
p.add_argument("--out", default="results/field_angle_sweep")
args = p.parse_args()
torch.set_num_threads(1)

doc: dict = {}
for variant in args.variants:
    for scene in args.scenes:
        model, _ = load_predictor(default_checkpoint(scene, variant))
        val = load_split(args.data, scene, "val")
        for angle in args.angles:
            model.cfg.field_angle = angle
            doc.setdefault(variant, {}).setdefault(scene, {})[str(int(angle))] = validate(model, val, 20)
lines = []
for variant, by_scene in doc.items():
    rows = [[scene, *(f"{r[str(int(a))]['ade']:.3f}/{r[str(int(a))]['fde']:.3f}" for a in args.angles)]
            for scene, r in by_scene.items()]
    rows.append(["AVG", *(f"{sum(r[str(int(a))]['ade'] for r in by_scene.values()) / len(by_scene):.3f}/"
                          f"{sum(r[str(int(a))]['fde'] for r in by_scene.values()) / len(by_scene):.3f}" for a in args.angles)])
    lines += [f"{variant} (trained at 120°), validation best-of-20 ADE/FDE by field angle", "",
              text_table(["fold", *(f"{int(a)}°" for a in args.angles)], rows), ""]
text = "\n".join(lines)
print(text)
out = Path(args.out)
out.parent.mkdir(parents=True, exist_ok=True)
out.with_suffix(".md").write_text(f"`python scripts/sweep_field_angle.py --data DATA`\n\n```\n{text}```\n")
out.with_suffix(".json").write_text(json.dumps(doc, indent=2))
