"""scripts/attention_grid.py: the job list of the seed grid (order, --keep, --committed)."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
import attention_grid as grid  # noqa: E402


def test_jobs_order_keep_and_committed(tmp_path):
    todo = grid.jobs(["eth", "zara1"], [0, 1], {"0:gcn", "0:vgcn", "0:attention:eth"})
    assert todo[:3] == [("attention", "zara1", 0), ("agcn", "eth", 0), ("avgcn", "eth", 0)]
    assert ("gcn", "eth", 0) not in todo and ("gcn", "eth", 1) in todo
    assert todo.index(("attention", "eth", 1)) > todo.index(("avgcn", "zara1", 0))  # seed by seed
    (tmp_path / "seed1").mkdir()
    (tmp_path / "seed1" / "eth-gcn.pt").write_bytes(b"")
    assert grid.committed(tmp_path, "gcn", "eth", 1) and not grid.committed(tmp_path, "gcn", "eth", 0)
    assert not grid.committed(None, "gcn", "eth", 1)
    assert grid.path_of(tmp_path, "agcn", "zara1", 0) == tmp_path / "zara1-agcn.pt"
