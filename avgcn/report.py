"""What the CLI prints: evaluation reports (table and JSON document) and data-check tables.

The CLI only parses options and prints; everything here takes plain values, so a new model
plugs in through :func:`avgcn.predictors.make_predictor` without CLI changes.
"""
from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from avgcn.config import SCENES, SPLITS
from avgcn.data import DataError, check_scene, load_split
from avgcn.evaluate import evaluate
from avgcn.predictors import EXTRA_OPTIONS, ModelError, expand_models, make_predictor
from avgcn.progress import Progress
from avgcn.reference import PAPER
from avgcn.release import IDENTICAL, compare_with_release

PROTOCOL = "best-of-K, min per window (Social-GAN)"


# ----------------------------------------------------------------------------- parsing


def split_list(value: str) -> list[str]:
    """``"a, b,,a"`` -> ``["a", "b"]`` (order kept, duplicates and blanks dropped)."""
    return list(dict.fromkeys(v.strip() for v in value.split(",") if v.strip()))


def parse_scenes(value: str) -> list[str]:
    """``all`` or a comma-separated list of scene names, each checked."""
    names = split_list(value)
    if names == ["all"]:
        return list(SCENES)
    if not names:
        raise DataError(f"no scene given; use 'all' or some of: {', '.join(SCENES)}")
    return [check_scene(n) for n in names]


def parse_options(items: Iterable[str], valid: Sequence[str] = EXTRA_OPTIONS) -> dict[str, object]:
    """``["sgan_set=sgan-p-models", "x=0.5"]`` -> ``{"sgan_set": "sgan-p-models", "x": 0.5}``.

    Values are read as JSON literals where they parse (numbers, true/false, null), else kept as
    strings; dashes in keys become underscores. A key not in ``valid`` is an error listing them.
    """
    options: dict[str, object] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise ModelError(f"bad model option {item!r}: expected KEY=VALUE")
        try:
            value = json.loads(raw)
        except ValueError:
            value = raw
        key = key.strip().replace("-", "_")
        if key not in valid:
            raise ModelError(f"unknown model option {key!r} in -o {item}; valid keys: {', '.join(valid)}")
        options[key] = value
    return options


# ----------------------------------------------------------------------------- text tables


def text_table(headers: Sequence[str], rows: Iterable[Sequence[object]], left: int = 1) -> str:
    """Fixed-width table; the first ``left`` columns are left-aligned, the others right-aligned."""
    cells = [[str(h) for h in headers]] + [["" if c is None else str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = ["  ".join(c.ljust(w) if i < left else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
             for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(line.rstrip() for line in lines)


# ----------------------------------------------------------------------------- evaluation


def _mean_std(runs: list[dict]) -> dict:
    """Merge per-seed result dicts: floats -> mean plus ``<key>_std`` (over seeds, ddof=0);
    other values (counts, labels, nested dicts recursively) are taken from the first run."""
    out: dict = {}
    for key, first in runs[0].items():
        values = [r[key] for r in runs]
        if isinstance(first, dict):
            out[key] = _mean_std(values)
        elif isinstance(first, float):
            out[key] = float(np.mean(values))
            out[f"{key}_std"] = float(np.std(values))
        else:
            out[key] = first
    return out


def run_eval(models: Sequence[str], scenes: Sequence[str], data_dir: str | Path,
             samples: int, seeds: Sequence[int], options: dict | None = None,
             progress: bool = False) -> dict:
    """Evaluate every model on the test split of every scene; returns the JSON document.

    ``{"protocol", "samples", "seeds", "data", "scenes", "results": {label: {scene: {...},
    "average": {"ade", "fde", ...}}}}``; a scene entry holds ``ade``/``fde`` (mean over seeds),
    ``ade_std``/``fde_std``, ``windows``, ``pedestrians``, the per-pedestrian and deterministic
    (``mean_ade``) variants where available, and ``meta`` when the predictor exposes one. The
    label is the predictor's ``label`` attribute if it has one, else its ``name``. ``progress``
    draws a bar on stderr.
    """
    options = dict(options or {})
    models = expand_models(list(models), **options)  # 'sgan' -> each checkpoint set
    total = len(models) * len(scenes) * len(seeds)
    per_seed: dict[str, dict[str, list[dict]]] = {}  # label -> scene -> one dict per seed
    labels: dict[str, str] = {}  # model name -> label
    metas: dict[tuple[str, str], dict] = {}
    with Progress(total, "eval") if progress else nullcontext() as bar:
        for scene in scenes:
            windows = load_split(data_dir, scene, "test")
            for model in models:
                predictor = make_predictor(model, scene, **options)
                label = labels.setdefault(model, getattr(predictor, "label", None) or predictor.name)
                if getattr(predictor, "meta", None) is not None:
                    metas[(label, scene)] = dict(predictor.meta)
                for seed in seeds:
                    res = evaluate(predictor, windows, scene, num_samples=samples, seed=seed)
                    per_seed.setdefault(label, {}).setdefault(scene, []).append(res.as_dict())
                    if bar is not None:
                        bar.update(1, model=label, scene=scene, seed=seed, ade=res.best.ade)
    results = {}
    for label, by_scene in per_seed.items():
        entry = {scene: _mean_std(runs) for scene, runs in by_scene.items()}
        for scene in entry:
            if (label, scene) in metas:
                entry[scene]["meta"] = metas[(label, scene)]
        # the average over scenes of each seed, then mean/std over seeds
        avg_runs = [{k: float(np.mean([by_scene[s][i][k] for s in by_scene])) for k in ("ade", "fde")}
                    for i in range(len(seeds))]
        entry["average"] = _mean_std(avg_runs)
        paper = PAPER.get(label, {})
        for scene in by_scene:
            if scene in paper:
                entry[scene]["paper"] = dict(zip(("ade", "fde"), paper[scene]))
        if paper and all(scene in paper for scene in by_scene):  # the paper's mean over the same scenes
            entry["average"]["paper"] = {k: float(np.mean([paper[s][i] for s in by_scene])) for i, k in enumerate(("ade", "fde"))}
        results[label] = entry
    return {"protocol": PROTOCOL, "samples": samples, "seeds": list(seeds), "data": str(data_dir),
            "scenes": list(scenes), "results": results}


def eval_table(report: dict) -> str:
    """Rows: scenes and AVG; columns: windows, pedestrians, then ADE/FDE of each model."""
    results, scenes, seeds = report["results"], report["scenes"], report["seeds"]
    labels = list(results)
    first = results[labels[0]] if labels else {}
    columns = [(m, key) for m in labels for key in ("ours", "paper")
               if key == "ours" or any("paper" in results[m][s] for s in scenes)]

    def cell(m: str, key: str, scene: str) -> str:
        r = results[m][scene] if key == "ours" else results[m][scene].get("paper")
        return "" if r is None else f"{r['ade']:.3f}/{r['fde']:.3f}"

    rows = [[scene, first[scene]["windows"], first[scene]["pedestrians"], *(cell(m, k, scene) for m, k in columns)]
            for scene in scenes]
    rows.append(["AVG", "", "", *(cell(m, k, "average") for m, k in columns)])
    seed_txt = f"seed {seeds[0]}" if len(seeds) == 1 else f"mean over seeds {seeds[0]}..{seeds[-1]}"
    title = (f"ADE/FDE (m) on the test split, best-of-{report['samples']}, minimum per window "
             f"(Social-GAN protocol), {seed_txt}")
    headers = [m if k == "ours" else f"{m} (paper)" for m, k in columns]
    notes = [note for m in labels if (note := model_note(m, results[m]))]
    return "\n".join([title, text_table(["scene", "windows", "peds", *headers], rows), *notes])


def model_note(label: str, entry: dict) -> str:
    """One line on how a trained model was made: recipe, its options, frame per scene and the gaze source."""
    metas = {scene: e["meta"] for scene, e in entry.items()
             if isinstance(e, dict) and "train_config" in e.get("meta", {})}
    if not metas:
        return ""
    first = next(iter(metas.values()))
    tc = first["train_config"]
    recipe = tc.get("extra", {}).get("recipe", "custom")
    opts = ", ".join(f"{k} {tc[k]}" for k in ("lr", "epochs", "variety_k", "rotate", "residual_decoder", "shared_noise")
                     if k in tc)
    frames: dict[str, list[str]] = {}  # the frame each checkpoint used (auto resolves per fold)
    for scene, meta in metas.items():
        frames.setdefault(meta.get("frame") or meta["train_config"].get("frame", "world"), []).append(scene)
    frame = ("frame " + ", ".join(f"{f} ({', '.join(s)})" for f, s in frames.items()) if len(frames) > 1
             else f"frame {next(iter(frames))}")
    gaze = first.get("gaze_source", "")
    if gaze == "proxy":
        gaze = "proxy (computed from trajectories, NOT human gaze)"
    return f"{label}: recipe {recipe} ({opts}, {frame}); gaze source {gaze}"


def to_json(report: dict) -> str:
    """The report as one JSON document (paths and other objects as strings)."""
    return json.dumps(report, indent=2, default=str)


# ----------------------------------------------------------------------------- data check


def check_data(data_dir: str | Path) -> tuple[str, list[str], bool]:
    """Validate every fold/split and compare every file with the release.

    Returns (text report, one-line errors, whether every file is identical to the release).
    """
    if not Path(data_dir).is_dir():
        raise DataError(f"data folder {data_dir} does not exist; point --data (or $AVGCN_DATA) at "
                        "an ETH/UCY copy in the Social-GAN layout, or run `avgcn data download`")
    rows, errors = [], []
    for scene in SCENES:
        for split in SPLITS:
            try:
                w = load_split(data_dir, scene, split)
            except DataError as e:
                errors.append(str(e))
                rows.append([scene, split, "", "", "", "invalid"])
                continue
            rows.append([scene, split, len(w.files), w.num_windows, w.num_peds,
                         int(w.sizes.max()) if w.num_windows else 0])
    status = compare_with_release(data_dir)
    counts: dict[str, int] = {}
    for s in status.values():
        counts[s] = counts.get(s, 0) + 1
    width = max(len(k) for k in status)
    lines = ["", text_table(["fold", "split", "files", "windows", "pedestrians", "largest"], rows, left=2), "",
             *(f"{k.ljust(width)}  {v}" for k, v in status.items()), "",
             "files: " + ", ".join(f"{n} {s}" for s, n in counts.items())]
    return "\n".join(lines), errors, all(s == IDENTICAL for s in status.values())
