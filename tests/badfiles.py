"""Hostile and broken files for the checkpoint loaders' tests."""
from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import pytest
import torch

MARKER_ENV = "AVGCN_TEST_MARKER"


class Payload:
    """Unpickling this would run code that writes the marker file named by $AVGCN_TEST_MARKER."""

    def __reduce__(self):
        return exec, (f"open({os.environ[MARKER_ENV]!r}, 'w').write('executed')",)


def evil_file(tmp_path: Path, monkeypatch, wrap: Callable[[Payload], object], legacy: bool) -> tuple[Path, Path]:
    """(file, marker): ``wrap(Payload())`` saved with torch (legacy pickle or zip); the marker must never appear."""
    marker = tmp_path / "marker"
    monkeypatch.setenv(MARKER_ENV, str(marker))
    path = tmp_path / "evil.pt"
    torch.save(wrap(Payload()), path, _use_new_zipfile_serialization=not legacy)
    assert not marker.exists()
    return path, marker


def assert_one_line(load: Callable[[Path], object], error: type[Exception], path: Path, match: str) -> None:
    """``load(path)`` fails with ``error``: one line that names ``path`` and contains ``match``."""
    with pytest.raises(error) as info:
        load(path)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg and match in msg, msg
