"""Speed of the dashboard: a whole scene (``--all``) recorded, inference included.

``python -m viz.bench [SCENE] [--checkpoint PATH] [--compare] [--data DIR]`` (or ``avgcn viz bench``)
prints windows/s and bytes/window; docs/dashboard.md quotes it for zara1.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from avgcn.config import NUM_SAMPLES
from viz.commands import Result, Selection, compare_sgan, viz_scene


def bench(scene: str = "zara1", checkpoint: str | Path | None = None, compare: bool = False,
          sgan_dir: str | Path | None = None, data: str | Path | None = None, samples: int = NUM_SAMPLES,
          seed: int = 0) -> Result:
    """Record every window of ``scene`` into a temporary file (AVGCN, or AVGCN vs Social-GAN) and time it."""
    with tempfile.TemporaryDirectory(prefix="avgcn-viz-bench-") as tmp:
        out = Path(tmp) / "bench.rrd"
        if compare:
            return compare_sgan(scene, Selection(all=True), checkpoint=checkpoint, sgan_dir=sgan_dir,
                                samples=samples, seed=seed, out=out, data=data)
        return viz_scene(scene, Selection(all=True), checkpoint=checkpoint, samples=samples, seed=seed, out=out,
                         data=data)


def report(result: Result, label: str) -> str:
    """One line: windows, total seconds, windows/s, seconds spent writing, bytes/window."""
    return (f"{label}: {result.windows} windows in {result.seconds:.2f} s ({result.windows / result.seconds:.0f} "
            f"windows/s; writing the recording {result.record_seconds:.2f} s), {result.bytes / result.windows / 1e3:.1f} "
            f"kB/window, {result.bytes / 1e6:.1f} MB")


def main(argv: list[str] | None = None) -> None:
    """Command-line entry: print the benchmark line(s)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default="zara1")
    ap.add_argument("--checkpoint")
    ap.add_argument("--compare", action="store_true", help="also time `compare sgan SCENE --all`")
    ap.add_argument("--sgan-dir")
    ap.add_argument("--data")
    args = ap.parse_args(argv)
    print(report(bench(args.scene, args.checkpoint, data=args.data), f"viz scene {args.scene} --all"))
    if args.compare:
        print(report(bench(args.scene, args.checkpoint, True, args.sgan_dir, args.data),
                     f"compare sgan {args.scene} --all"))


if __name__ == "__main__":
    main()
