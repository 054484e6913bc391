"""Peak resident memory of the official Social-GAN evaluation (agrimgupta92/sgan
scripts/evaluate_model.py, unchanged: 20 samples, test split of the five scenes), the reference
of `avgcn bench`'s eval_peak_mib targets (issue #26).

    git --git-dir SGAN_GIT archive HEAD | tar -x -C /tmp/sgan      # a copy of the official code, outside this repo
    python scripts/official_sgan_memory.py --sgan-code /tmp/sgan --data DATA --sgan-dir SGAN [--runs 3]

Each run is ``/usr/bin/time -v python SHIM --model_path MODELS`` with OMP_NUM_THREADS=1, MODELS a
temporary folder of links to the release's ``*_12_model.pt`` of one set. The shim (written to a
temporary folder, not into the official code) only lets the 2018 script run here: the abandoned
``attrdict`` package (broken on Python >= 3.10) as a dict with attribute access; ``.cuda()`` a no-op
for modules and ``contiguous()`` for tensors (a GPU copy is contiguous, and the script ``view``s
it); ``torch.load(..., weights_only=False, map_location="cpu")`` (the legacy pickles); and the
script's ``datasets/SCENE/test`` folder a link to DATA. The DataLoader keeps the checkpoints'
settings (4 workers; /usr/bin/time reports the largest process). Prints each run's maximum
resident set (kB) and ADE/FDE lines, the load average before it, then the median per set.
"""
from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

SETS = ("sgan-models", "sgan-p-models")
SHIM = '''import functools, runpy, sys, types
import torch

class AttrDict(dict):
    def __getattr__(self, k):
        try:
            return self[k]
        except KeyError as e:
            raise AttributeError(k) from e

sys.modules["attrdict"] = types.SimpleNamespace(AttrDict=AttrDict)
torch.nn.Module.cuda = lambda self, *a, **k: self
torch.Tensor.cuda = lambda self, *a, **k: self.contiguous()
torch.load = functools.partial(torch.load, weights_only=False, map_location="cpu")
sys.path.insert(0, {code!r})
sys.argv = ["evaluate_model.py", *sys.argv[1:]]
runpy.run_path({script!r}, run_name="__main__")
'''


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sgan-code", type=Path, required=True, help="a copy of agrimgupta92/sgan (its files)")
    ap.add_argument("--data", type=Path, required=True, help="ETH/UCY in the Social-GAN layout (SCENE/test/*.txt)")
    ap.add_argument("--sgan-dir", type=Path, required=True, help="folder of sgan-models/ and sgan-p-models/")
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args()
    code = args.sgan_code.resolve()
    script = code / "scripts" / "evaluate_model.py"
    if not script.is_file():
        sys.exit(f"{script}: not found (give --sgan-code a copy of agrimgupta92/sgan)")
    datasets = code / "datasets"  # where the script's get_dset_path looks
    if not datasets.exists():
        datasets.symlink_to(args.data.resolve())
    with tempfile.TemporaryDirectory(prefix="sgan-memory-") as tmp:
        shim = Path(tmp) / "shim.py"
        shim.write_text(SHIM.format(code=str(code), script=str(script)))
        peaks: dict[str, list[int]] = {s: [] for s in SETS}
        for run in range(1, args.runs + 1):
            for name in SETS:
                models = Path(tmp) / name
                models.mkdir(exist_ok=True)
                for pt in sorted((args.sgan_dir / name).glob("*_12_model.pt")):
                    if not (models / pt.name).exists():
                        (models / pt.name).symlink_to(pt.resolve())
                load = " ".join(f"{x:.2f}" for x in os.getloadavg())
                done = subprocess.run(["/usr/bin/time", "-v", sys.executable, str(shim), "--model_path", str(models),
                                       "--num_samples", "20"], capture_output=True, text=True,
                                      env={**os.environ, "OMP_NUM_THREADS": "1"})
                if done.returncode != 0:
                    sys.exit(f"{name} run {run} failed:\n{done.stderr[-2000:]}")
                kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", done.stderr).group(1))
                peaks[name].append(kb)
                results = "; ".join(line for line in done.stdout.splitlines() if line.startswith("Dataset"))
                print(f"{name} run {run}: max RSS {kb} kB (load before {load}): {results}", flush=True)
    for name, kbs in peaks.items():
        m = statistics.median(kbs)
        print(f"{name}: median {m:.0f} kB ({m / 1024:.1f} MiB), runs {', '.join(map(str, kbs))}")


if __name__ == "__main__":
    main()
