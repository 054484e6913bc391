"""scripts/table1.py: which beta = 0 networks --train (re)trains."""
from __future__ import annotations

import sys
from pathlib import Path

import torch

from avgcn.train import last_path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import table1  # noqa: E402


def test_needs_training_missing_other_schedule_or_interrupted(tmp_path):
    cfg = table1.beta0_config("zara1", "fast")
    path = tmp_path / "zara1-attention-beta0.pt"
    assert table1.needs_training(path, cfg)  # missing
    schedule = {"epochs": cfg.epochs, "lr": cfg.lr, "patience": cfg.patience}
    torch.save({"meta": {"train_config": {**schedule, "epochs": 20}}}, path)
    assert table1.needs_training(path, cfg)  # v0.3.0's 20 epochs
    torch.save({"meta": {"train_config": schedule}}, path)
    assert not table1.needs_training(path, cfg)  # the recipe's schedule, no .last file: done
    torch.save({"meta": {"epoch": 13, "train_config": schedule}, "best": {"epoch": 13}}, last_path(path))
    assert table1.needs_training(path, cfg)  # killed after 13 epochs: its best checkpoint is no result
    torch.save({"meta": {"epoch": 13 + cfg.patience, "train_config": schedule}, "best": {"epoch": 13}}, last_path(path))
    assert not table1.needs_training(path, cfg)  # stopped early
    torch.save({"meta": {"epoch": cfg.epochs, "train_config": schedule}, "best": {"epoch": cfg.epochs}}, last_path(path))
    assert not table1.needs_training(path, cfg)  # all epochs
