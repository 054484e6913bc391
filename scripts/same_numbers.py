"""Whether two `avgcn eval --format json` documents hold the same numbers, bit for bit.

    python scripts/same_numbers.py BEFORE.json AFTER.json

Every number at a key both documents hold is compared exactly (keys one of them lacks, and
strings such as checkpoint paths, are ignored); exit 1 if any differs. docs/architecture.md
uses it to show that a restructuring left the evaluation unchanged.
"""
from __future__ import annotations

import argparse
import json
import sys


def differences(a: object, b: object, path: str = "") -> tuple[int, list[tuple[str, object, object]]]:
    """(numbers compared, [(path, a, b)] of those that differ)."""
    if isinstance(a, dict) and isinstance(b, dict):
        found = [differences(a[k], b[k], f"{path}/{k}") for k in sorted(a.keys() & b.keys())]
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        found = [differences(x, y, f"{path}[{i}]") for i, (x, y) in enumerate(zip(a, b))]
    elif isinstance(a, (int, float)) and not isinstance(a, bool):
        return 1, [] if a == b else [(path, a, b)]
    else:
        return 0, []
    return sum(n for n, _ in found), [d for _, ds in found for d in ds]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after")
    args = ap.parse_args(argv)
    with open(args.before) as f, open(args.after) as g:
        n, diffs = differences(json.load(f), json.load(g))
    print(f"{n} numbers compared, {len(diffs)} differ")
    for path, a, b in diffs[:20]:
        print(f"  {path}: {a!r} -> {b!r}")
    return 1 if diffs or not n else 0


if __name__ == "__main__":
    sys.exit(main())
