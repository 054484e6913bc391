"""What the dashboard commands accept, checked without rerun or torch (the command line imports it at start)."""
from __future__ import annotations

from avgcn.errors import DataError


class VizError(DataError):
    """Bad dashboard input (window out of range, unknown pedestrian, ...); one-line message."""


def parse_window_list(values: list[str]) -> list[int]:
    """Window numbers from repeated and/or comma-separated values ('3', '5,7')."""
    out = []
    for v in values:
        for part in str(v).split(","):
            if part.strip():
                try:
                    out.append(int(part))
                except ValueError:
                    raise VizError(f"--window {part!r}: not a window number") from None
    return out


DEFAULT_WINDOWS = 10
DEFAULT_RULE = ("the 10 most informative windows: the 4 with most pedestrians, the 3 with the largest "
                "best-of-K ADE of the first model and the 3 with the most concentrated attention (highest mean "
                "over pedestrians of the largest weight given to another pedestrian), ties to the earlier "
                "window, duplicates replaced by the next of the same kind, shown in window order")
