"""Table 1 analogue: one-step motion error of the attention network with and without the attention loss.

    python scripts/table1.py --data ../shared/datasets/eth_ucy [--train] [--out results/table1]

``--train`` first trains the missing beta = 0 networks (``avgcn/checkpoints/<scene>-attention-beta0.pt``,
same recipe as the default attention networks). The metric is the mean absolute error of
[dx, dy, vx, vy] at t_obs + 1 on each fold's test split (lower is better).
"""
from __future__ import annotations

import argparse

import torch

from avgcn.checkpoint import PACKAGE_CHECKPOINTS, default_checkpoint
from avgcn.config import SCENES
from avgcn.data import load_split
from avgcn.models.attention import load_attention
from avgcn.reference import PAPER_TABLE1
from avgcn.report import text_table
from avgcn.results import markdown, write_result
from avgcn.train import ATTENTION_RECIPES, AttentionTrainConfig, motion_mae, train_attention


def main(argv: list[str] | None = None) -> None:
    """Measure Table 1 and write results/table1.{json,md}."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True)
    p.add_argument("--scenes", nargs="+", default=list(SCENES))
    p.add_argument("--train", action="store_true")
    p.add_argument("--recipe", default="fast")
    p.add_argument("--out", default="results/table1")
    args = p.parse_args(argv)
    torch.set_num_threads(1)

    for scene in args.scenes if args.train else []:
        beta0 = PACKAGE_CHECKPOINTS / f"{scene}-attention-beta0.pt"
        if not beta0.exists():
            train_attention(AttentionTrainConfig(scene, gaze="none", beta=0.0, **ATTENTION_RECIPES[args.recipe]), args.data, beta0)
    rows, doc = [], {}
    for scene in args.scenes:
        beta0 = PACKAGE_CHECKPOINTS / f"{scene}-attention-beta0.pt"
        test = load_split(args.data, scene, "test")
        with_net, with_meta = load_attention(default_checkpoint(scene, "attention"))
        without_net, _ = load_attention(beta0)
        ours = (motion_mae(with_net, test), motion_mae(without_net, test))
        doc[scene] = {"with_attention_loss": ours[0], "without_attention_loss": ours[1],
                      "gaze_source": with_meta["gaze_source"], "paper": PAPER_TABLE1[scene]}
        rows.append([scene, f"{ours[0]:.4f}", f"{ours[1]:.4f}", *(f"{v:.3f}" for v in PAPER_TABLE1[scene])])
    avg = [sum(doc[s][k] for s in doc) / len(doc) for k in ("with_attention_loss", "without_attention_loss")]
    rows.append(["AVG", f"{avg[0]:.4f}", f"{avg[1]:.4f}", *(f"{v:.3f}" for v in PAPER_TABLE1["average"])])
    table = text_table(["scene", "with (beta=0.5, proxy gaze)", "without (beta=0)", "paper with", "paper without"], rows)
    title = ("One-step motion MAE of the attention network on each test split ([dx, dy] in m per step, "
             "[vx, vy] in m/s); with = PROXY gaze (not human gaze), beta 0.5")
    print(title + "\n" + table)
    write_result(args.out, doc, markdown("python scripts/table1.py --data DATA", table, title), final_newline=False)


if __name__ == "__main__":
    main()
