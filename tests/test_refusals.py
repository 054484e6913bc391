"""Issue 14, part 1: wrong combinations are refused (one line), not silently evaluated."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from avgcn.checkpoint import PACKAGE_CHECKPOINTS
from avgcn.config import SGAN_DIR_ENV
from tests.test_cli import assert_one_line_error, run

SGAN_DIR = Path(os.environ.get(SGAN_DIR_ENV) or Path(__file__).resolve().parents[2] / "shared" / "external")
ETH_VGCN = str(PACKAGE_CHECKPOINTS / "eth-vgcn.pt")


def needs_sgan() -> None:
    if not (SGAN_DIR / "sgan-p-models" / "zara1_12_model.pt").is_file():
        pytest.skip(f"Social-GAN checkpoints not in {SGAN_DIR}")


@pytest.mark.parametrize("command", [
    ["eval", "--model", "avgcn", "--scene", "zara1", "--checkpoint", ETH_VGCN],
    ["viz", "scene", "zara1", "--window", "0", "--checkpoint", ETH_VGCN],
    ["compare", "sgan", "zara1", "--window", "0", "--checkpoint", ETH_VGCN],
])
def test_checkpoint_of_another_fold_refused(data_dir, tmp_path, command):
    result = run(*command, "--data", str(data_dir), *(["--out", str(tmp_path / "x.rrd")] if command[0] != "eval" else []))
    assert_one_line_error(result, "eth-vgcn.pt", "checkpoint of the eth fold", "--allow-other-fold")
    assert not (tmp_path / "x.rrd").exists()


def test_checkpoint_of_another_fold_with_override(data_dir, tmp_path):
    result = run("eval", "--model", "avgcn", "--scene", "zara1", "--checkpoint", ETH_VGCN, "--allow-other-fold",
                 "--data", str(data_dir), "--format", "json")
    assert result.exit_code == 0, result.output
    assert json.loads(result.stdout)["results"]["vgcn"]["zara1"]["meta"]["train_config"]["scene"] == "eth"
    out = tmp_path / "x.rrd"
    viz = run("viz", "scene", "zara1", "--window", "0", "--checkpoint", ETH_VGCN, "--allow-other-fold",
              "--data", str(data_dir), "--out", str(out))
    assert viz.exit_code == 0, viz.output
    assert out.is_file()


def test_variant_and_checkpoint_variant_must_agree(data_dir, tmp_path):
    zara1_gcn = str(PACKAGE_CHECKPOINTS / "zara1-gcn.pt")
    result = run("eval", "--model", "avgcn", "--variant", "avgcn", "--scene", "zara1", "--checkpoint", zara1_gcn,
                 "--data", str(data_dir))
    assert_one_line_error(result, "holds variant gcn, not avgcn", "--variant gcn")
    viz = run("viz", "scene", "zara1", "-w", "0", "--variant", "vgcn", "--checkpoint", zara1_gcn, "--data",
              str(data_dir), "--out", str(tmp_path / "x.rrd"))
    assert_one_line_error(viz, "holds variant gcn, not vgcn")
    same = run("eval", "--model", "avgcn", "--scene", "zara1", "--checkpoint", zara1_gcn, "--data", str(data_dir),
               "--format", "json")  # no --variant: the file's variant
    assert same.exit_code == 0, same.output
    assert list(json.loads(same.stdout)["results"]) == ["gcn"]


def test_unknown_model_option_lists_the_valid_ones(data_dir):
    result = run("eval", "--model", "cv", "--scene", "eth", "-o", "device=cuda", "--data", str(data_dir))
    assert_one_line_error(result, "unknown model option 'device'", "sgan_set", "sgan_checkpoint")
    assert "device=cuda" not in " ".join(run("eval", "--help").stdout.split())


def test_window_not_a_number_is_a_usage_error(data_dir, tmp_path):
    result = run("viz", "scene", "zara1", "--window", "abc", "--data", str(data_dir), "--out", str(tmp_path / "x.rrd"))
    assert result.exit_code == 2
    assert "abc" in result.stderr and "Traceback" not in result.output


def test_sgan_dir_may_be_one_set_folder(data_dir, tmp_path):
    needs_sgan()
    one_set = str(SGAN_DIR / "sgan-p-models")
    out = tmp_path / "cmp.rrd"
    result = run("compare", "sgan", "zara1", "-w", "0", "--sgan-dir", one_set, "--data", str(data_dir), "--out", str(out))
    assert result.exit_code == 0, result.output
    assert out.is_file()
    doc = run("eval", "--model", "sgan", "--scene", "zara1", "--sgan-dir", one_set, "--data", str(data_dir),
              "--format", "json")
    assert doc.exit_code == 0, doc.output
    assert list(json.loads(doc.stdout)["results"]) == ["sgan-p-models"]
