"""Train the attention networks and the predictors of every fold and training seed (issue #11).

Jobs, seed by seed in the order given: the attention network of every fold, then the predictors of
every fold (GCN, AGCN, VGCN, AVGCN; AGCN and AVGCN with the fold's attention network of the same
seed), skipping the ``--keep`` jobs (default: seed 0's GCN and VGCN, committed and not changed by the
attention work). Recipe ``fast`` by default (its attention part: sigma, epochs, early stopping); ``--recipe as-written``
trains the fidelity row (learned sigma, Adam 1e-4, 200 epochs, no variety loss).
Output in the checkpoint layout: OUT/SCENE-attention.pt, OUT/SCENE-agcn.pt, ... for seed 0 and
OUT/seedN/... for seed N. Several workers may run at once: each takes the next job that is neither
done, nor taken by a live worker, nor waiting for its attention network (a claim is a file
OUT/.claims/JOB holding the worker's pid). Every training resumes from its .last file, so a killed
worker loses at most one epoch; rerun the same command to continue.

    PYTHONPATH=. nice -n 10 python scripts/attention_grid.py --data DATA --out staging/att-grid \
        --committed avgcn/checkpoints     # one per worker; --committed: the checkpoints already committed are done
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import torch

from avgcn.checkpoint import seed_root
from avgcn.config import ATTENTION_VARIANTS, SCENES, VARIANTS
from avgcn.train import (ATTENTION_RECIPES, RECIPES, AttentionTrainConfig, PredictorTrainConfig, last_path,
                         recipe_settings, stops_early, train_attention, train_predictor, training_finished)

LOG_FIELDS = ("epoch", "val_loss", "val_motion_mae", "val_ade", "val_fde")


def jobs(scenes: list[str], seeds: list[int], keep: set[str] = frozenset()) -> list[tuple[str, str, int]]:
    """(kind, scene, seed) in the order of the module doc; kind: attention | gcn | vgcn | agcn | avgcn.
    ``keep`` holds jobs to leave out, as "SEED:KIND" or "SEED:KIND:SCENE"."""
    out = []
    for seed in seeds:
        out += [("attention", s, seed) for s in scenes]
        out += [(v, s, seed) for s in scenes for v in VARIANTS]
    return [j for j in out if f"{j[2]}:{j[0]}" not in keep and f"{j[2]}:{j[0]}:{j[1]}" not in keep]


def path_of(out: Path, kind: str, scene: str, seed: int) -> Path:
    return seed_root(out, seed) / f"{scene}-{kind}.pt"


def committed(root: Path | None, kind: str, scene: str, seed: int) -> bool:
    """Whether the job's checkpoint is already in the committed tree ``root`` (same layout)."""
    return root is not None and path_of(root, kind, scene, seed).is_file()


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        return True
    except OSError:
        return False


def claim(claims: Path, name: str) -> bool:
    """Take job ``name`` unless a live worker holds it (atomic: O_EXCL on the claim file)."""
    f = claims / name
    if f.exists():
        try:
            holder = int(f.read_text() or 0)
        except (OSError, ValueError):
            holder = 0
        if holder and alive(holder):
            return False
        f.unlink(missing_ok=True)  # a dead worker's claim
    try:
        fd = os.open(f, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return False
    os.write(fd, str(os.getpid()).encode())
    os.close(fd)
    return True


def run_job(args, kind: str, scene: str, seed: int) -> dict:
    out = Path(args.out)
    path = path_of(out, kind, scene, seed)
    resume = last_path(path).exists()
    if kind == "attention":
        cfg = AttentionTrainConfig(scene, seed=seed, **recipe_settings(args.recipe, ATTENTION_RECIPES))
        return train_attention(cfg, args.data, path, resume=resume, quiet=True)
    att_root = args.committed if committed(args.committed, "attention", scene, seed) else out
    att = str(path_of(att_root, "attention", scene, seed)) if kind in ATTENTION_VARIANTS else ""
    cfg = PredictorTrainConfig(scene, variant=kind, seed=seed, attention_checkpoint=att, extra={"recipe": args.recipe},
                               **recipe_settings(args.recipe, RECIPES))
    return train_predictor(cfg, args.data, path, resume=resume, quiet=True)


def job_record(out: Path, kind: str, scene: str, seed: int, root: Path | None = None) -> dict:
    """What a job's files say: state (complete, early stop, partial, not started; ``committed`` when only the
    checkpoint in ``root`` is left, without its .last file), epochs done, the best epoch and its val figures
    and health, the training pass's seconds per epoch."""
    path = path_of(out, kind, scene, seed)
    rec: dict = {"kind": kind, "scene": scene, "seed": seed, "state": "not started"}
    if last_path(path).is_file():
        ck = torch.load(last_path(path), map_location="cpu", weights_only=True)
        done, tc, best = ck["meta"]["epoch"], ck["meta"]["train_config"], ck["best"]
        rec["state"] = ("complete" if done >= tc["epochs"] else
                        "early stop" if stops_early(tc.get("patience", 0), done, best.get("epoch", 0)) else "partial")
        spe = ck["meta"].get("seconds_per_epoch")
    elif committed(root, kind, scene, seed):  # the best epoch's checkpoint only: how many epochs ran is not kept
        best = torch.load(path_of(root, kind, scene, seed), map_location="cpu", weights_only=True)["meta"]
        done, tc, spe = None, best["train_config"], best.get("seconds_per_epoch")
        rec["state"] = "committed"
    else:
        return rec
    health = best.get("val_health") or {}
    health = health.get("attention", health)  # a predictor's: its attention before the field
    rec.update(epochs_done=done, epochs=tc["epochs"], best_epoch=best.get("epoch"),
               val=best.get("val_motion_mae") if kind == "attention" else best.get("val_ade"),
               val_tv=health.get("tv_uniform"), sigma_q50=health.get("sigma_q50"), seconds_per_epoch=spe)
    return rec


def report(out: Path, todo: list[tuple[str, str, int]], stem: str, root: Path | None = None) -> None:
    """Print and write (STEM.json, STEM.md) the state of every job of the grid (``root``: the committed tree)."""
    from avgcn.report import text_table
    from avgcn.results import markdown, write_result

    recs = [job_record(out, *j, root=root) for j in todo]
    def f(x, fmt):
        return "" if x is None else format(x, fmt)
    rows = [[r["kind"], r["scene"], r["seed"], r["state"],
             f"{'?' if r.get('epochs_done') is None and 'epochs' in r else r.get('epochs_done', '')}/{r.get('epochs', '')}",
             r.get("best_epoch", ""), f(r.get("val"), ".4f"), f(r.get("val_tv"), ".3f"), f(r.get("sigma_q50"), ".2f"),
             f(r.get("seconds_per_epoch"), ".1f")] for r in recs]
    table = text_table(["job", "scene", "seed", "state", "epochs", "best", "val (motion MAE | ADE)", "val TV",
                        "sigma q50", "s/epoch"], rows)
    title = ("Every job of the grid from its .last file: val = the attention network's motion MAE or the "
             "predictor's best-of-20 ADE at the best epoch; val TV = the attention's distance from uniform (before "
             "the field); s/epoch = the last epoch's training pass (wall clock, machine shared); state committed: only "
             "the committed checkpoint is left (its best epoch; how many epochs ran is not kept)")
    print(title + "\n" + table)
    write_result(stem, {"out": str(out), "jobs": recs},
                 markdown("python scripts/attention_grid.py " + " ".join(sys.argv[1:]), table, title))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", help="the ETH/UCY folder (to train)")
    p.add_argument("--out", required=True)
    p.add_argument("--scenes", nargs="+", default=list(SCENES))
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--keep", nargs="*", default=["0:gcn", "0:vgcn"],
                   help="SEED:KIND or SEED:KIND:SCENE jobs not to train (default: seed 0's committed GCN and VGCN)")
    p.add_argument("--committed", type=Path, default=None, metavar="ROOT",
                   help="a checkpoint tree (e.g. avgcn/checkpoints): its jobs are done, its attention networks used")
    p.add_argument("--recipe", default="fast", choices=list(RECIPES), help="the training recipe (avgcn.train.RECIPES)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--report", metavar="STEM", help="train nothing: print the state of every job (with --committed, a job without its .last file from its committed checkpoint), write STEM.json/.md")
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    todo = jobs(args.scenes, args.seeds, set(args.keep))
    if args.report:  # every job, the committed ones from their checkpoint where no .last file is left
        return report(out, todo, args.report, args.committed)
    todo = [j for j in todo if not committed(args.committed, *j)]
    if not args.data:
        p.error("--data is needed to train")
    claims = out / ".claims"
    claims.mkdir(parents=True, exist_ok=True)
    while True:
        pending = [j for j in todo if not training_finished(path_of(out, *j))]
        if not pending:
            break
        ready = [j for j in pending if j[0] not in ATTENTION_VARIANTS or training_finished(path_of(out, "attention", j[1], j[2]))
                 or committed(args.committed, "attention", j[1], j[2])]
        job = next((j for j in ready if claim(claims, "-".join(map(str, j)))), None)
        if job is None:  # every ready job is another worker's: wait for one to finish
            time.sleep(30)
            continue
        t0 = time.perf_counter()
        best = run_job(args, *job)
        (claims / "-".join(map(str, job))).unlink(missing_ok=True)
        print(json.dumps({"job": list(job), "seconds": round(time.perf_counter() - t0), "pid": os.getpid(),
                          "best": {k: best.get(k) for k in LOG_FIELDS if k in best},
                          "val_health": best.get("val_health")}), flush=True)


if __name__ == "__main__":
    main()
