"""Train every fold (attention network + four predictor variants) into avgcn/checkpoints/.

    python scripts/train_all.py --data ../shared/datasets/eth_ucy --scenes eth hotel [--resume]
    python scripts/train_all.py --data DATA --out staging --attention-dir avgcn/checkpoints  # predictors only
    python scripts/train_all.py --data DATA --out avgcn/checkpoints/seed1 --seed 1 --variants gcn vgcn

One CPU thread per process (two processes share a 2-core machine well).
"""
from __future__ import annotations

import argparse
import json
import time

import torch

from avgcn.checkpoint import PACKAGE_CHECKPOINTS
from avgcn.config import SCENES, VARIANTS
from avgcn.train import train_fold


def main(argv: list[str] | None = None) -> None:
    """Train the folds, one JSON line per fold."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--data", required=True)
    p.add_argument("--scenes", nargs="+", default=list(SCENES))
    p.add_argument("--variants", nargs="+", default=list(VARIANTS))
    p.add_argument("--recipe", default="fast")
    p.add_argument("--out", default=str(PACKAGE_CHECKPOINTS))
    p.add_argument("--resume", action="store_true")
    p.add_argument("--attention-dir", default=None, help="reuse the attention networks there (train predictors only)")
    p.add_argument("--seed", type=int, default=0, help="training seed (weights init, batch order, noise)")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    for scene in args.scenes:
        t0 = time.perf_counter()
        res = train_fold(scene, args.data, args.out, args.recipe, tuple(args.variants), resume=args.resume,
                         attention_dir=args.attention_dir, seed=args.seed)
        summary = {k: {m: v.get(m) for m in ("epoch", "val_ade", "val_fde", "val_loss", "val_motion_mae")} for k, v in res.items()}
        print(json.dumps({"scene": scene, "seconds": time.perf_counter() - t0, "best": summary}), flush=True)


if __name__ == "__main__":
    main()
