"""The committed results/ files: one writer for every script and for scripts/make_results.sh.

A result is ``STEM.json`` (the document) and ``STEM.md`` (the command that made it, then its
table), both written atomically. ``python -m avgcn.results eval-table STEM PROTOCOL COMMAND`` writes
STEM.md for STEM.json, an ``avgcn eval --format json`` document (what make_results.sh runs; with
``--train-seeds`` too).
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from avgcn.checkpoint import atomic_write_text


def json_text(doc: dict, final_newline: bool = True) -> str:
    """The document as the results files hold it (indent 2)."""
    return json.dumps(doc, indent=2) + ("\n" if final_newline else "")


def markdown(command: str, table: str, title: str | None = None) -> str:
    """```command```, the title (if any) and the table in a code block."""
    head = f"`{command}`\n\n" + (f"{title}\n\n" if title else "")
    return f"{head}```\n{table}\n```\n"


def write_result(stem: str | Path, doc: dict | None, md: str, final_newline: bool = True) -> Path:
    """Write STEM.json (``doc``, unless None) and STEM.md (``md``); returns STEM.md."""
    stem = Path(stem)
    if doc is not None:
        atomic_write_text(stem.with_suffix(".json"), json_text(doc, final_newline))
    atomic_write_text(stem.with_suffix(".md"), md)
    return stem.with_suffix(".md")


def main(argv: list[str] | None = None) -> None:
    """``eval-table STEM PROTOCOL COMMAND``: STEM.md from the eval document STEM.json."""
    from avgcn.report import eval_table, train_seeds_table

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    table = sub.add_parser("eval-table", help="STEM.md (command and table) of the eval document STEM.json")
    table.add_argument("stem")
    table.add_argument("protocol")
    table.add_argument("command")
    args = ap.parse_args(argv)
    stem = Path(args.stem)
    doc = json.loads(stem.with_suffix(".json").read_text())
    if doc.get("kind") == "influence":  # an `avgcn explain` document
        from avgcn.explain import explain_table

        write_result(stem, None, markdown(args.command, explain_table(doc)))
        return
    render = train_seeds_table if "train_seeds" in doc else eval_table
    write_result(stem, None, markdown(args.command, render(doc, args.protocol)))


if __name__ == "__main__":
    main()
