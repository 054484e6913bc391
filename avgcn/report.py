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

from avgcn.checkpoint import PACKAGE_CHECKPOINTS, seed_root
from avgcn.config import (COLLISION_DISTANCE, DATA_ENV, KDE_LOG_PDF_MIN, MISS_DISTANCE, PRED_LEN, PROTOCOLS,  # noqa: F401
                          SCENES)
from avgcn.data import DataError, check_scene, load_split, missing_splits
from avgcn.evaluate import evaluate
from avgcn.predictors import ModelError, ModelSpec, expand_specs, make_predictor
from avgcn.progress import Progress
from avgcn.reference import PAPER, STGCNN_OFFICIAL
from avgcn.seedstats import paired_difference, seed_stats
from avgcn.tables import text_table  # noqa: F401 (re-exported)
from avgcn.release import release_differences

PROTOCOL = "best-of-K, min per window (Social-GAN)"
PEDESTRIAN_PROTOCOL = "best-of-K, min per pedestrian (Social-STGCNN, Trajectron++)"
# published per-pedestrian figures shown beside a model in the per-pedestrian table
PEDESTRIAN_REFERENCE = {"stgcnn": ("official script", STGCNN_OFFICIAL)}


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


def parse_seeds(value: str) -> list[int]:
    """``"0,1,2"`` -> ``[0, 1, 2]``: non-negative integers, each once."""
    names = split_list(value)
    if not names or not all(n.isdigit() for n in names):
        raise ModelError(f"bad --train-seeds {value!r}: expected non-negative integers, comma-separated (e.g. 0,1,2)")
    return [int(n) for n in names]


def parse_options(items: Iterable[str], valid: Sequence[str] | None = None) -> dict[str, object]:
    """``["sgan_set=sgan-p-models", "x=0.5"]`` -> ``{"sgan_set": "sgan-p-models", "x": 0.5}``.

    Values are read as JSON literals where they parse (numbers, true/false, null), else kept as
    strings; dashes in keys become underscores. A key not in ``valid`` (when given) is an error
    listing them; which model takes which key is checked by ``avgcn.predictors.model_specs``.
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
        if valid is not None and key not in valid:
            raise ModelError(f"unknown model option {key!r} in -o {item}; valid keys: {', '.join(valid)}")
        options[key] = value
    return options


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


def check_inputs(specs: Sequence[ModelSpec], scenes: Sequence[str], data_dir: str | Path) -> list[ModelSpec]:
    """The model list expanded (see ``expand_specs``), once every input is there: the test splits
    of ``scenes`` and each model's checkpoints (of the first scene's fold). What is missing is
    reported all at once, in one line, each with how to get it."""
    problems: list[ValueError] = []
    missing = [s for s in missing_splits(data_dir) if s.endswith("/test") and s.split("/")[0] in scenes]
    if missing:
        problems.append(DataError(
            f"no ETH/UCY test data for {', '.join(m.split('/')[0] for m in missing)} in {data_dir}: get it with "
            f"`avgcn data download`, or point --data (or ${DATA_ENV}, or `avgcn data use DIR`) at a copy in the "
            "Social-GAN layout"))
    try:
        expanded = expand_specs(specs)
    except ModelError as e:
        problems.append(e)
        expanded = [s for s in specs if s.name != "sgan"]
    for spec in expanded:
        try:
            make_predictor(spec, scenes[0])
        except (ModelError, DataError) as e:
            problems.append(e)
    if len(problems) == 1:
        raise problems[0]
    if problems:
        raise DataError(f"{len(problems)} things are missing or wrong: "
                        + "; ".join(f"({i}) {p}" for i, p in enumerate(problems, 1)))
    return expanded


def run_eval(models: Sequence[ModelSpec | str], scenes: Sequence[str], data_dir: str | Path,
             samples: int, seeds: Sequence[int], progress: bool = False, metrics: Sequence[str] = (), kde_samples: int | None = None) -> dict:
    """Evaluate every model on the test split of every scene; returns the JSON document.

    ``{"protocol", "per_pedestrian_protocol", "samples", "seeds", "data", "scenes", "metrics",
    "results": {label: {scene: {...}, "average": {...}}}}``; a scene entry holds ``ade``/``fde``
    (best-of-K, min per window: the headline; mean over seeds), ``ade_std``/``fde_std``,
    ``windows``, ``pedestrians``, ``per_window`` and ``per_pedestrian`` (both protocols, always),
    the deterministic prediction's ``mean_ade``/``mean_fde`` where the model has one, the
    ``metrics`` asked for (``miss_rate``, ``collision``, ``kde_nll``: see avgcn.evaluate) and
    ``meta`` when the predictor exposes one; ``average`` is the unweighted mean over the scenes of
    every figure. The label is the predictor's ``label`` attribute if it has one, else its
    ``name``. ``progress`` draws a bar on stderr.
    """
    specs = [ModelSpec(m) if isinstance(m, str) else m for m in models]
    models = check_inputs(specs, scenes, data_dir)  # 'sgan' -> each checkpoint set
    total = len(models) * len(scenes) * len(seeds)
    per_seed: dict[str, dict[str, list[dict]]] = {}  # label -> scene -> one dict per seed
    labels: dict[str, str] = {}  # model name -> label
    metas: dict[tuple[str, str], dict] = {}
    healths: dict[tuple[str, str], dict] = {}  # test-split attention health (the first seed's: it has no noise)
    implausible: list[str] = []  # test files used although implausible (--force-data)
    with Progress(total, "eval") if progress else nullcontext() as bar:
        for scene in scenes:
            windows = load_split(data_dir, scene, "test")
            implausible.extend(windows.implausible)
            for model in models:
                predictor = make_predictor(model, scene)
                label = labels.setdefault(model.name, getattr(predictor, "label", None) or predictor.name)
                if getattr(predictor, "meta", None) is not None:
                    metas[(label, scene)] = dict(predictor.meta)
                for seed in seeds:
                    res = evaluate(predictor, windows, scene, num_samples=samples, seed=seed, metrics=metrics,
                                   kde_samples=kde_samples)
                    per_seed.setdefault(label, {}).setdefault(scene, []).append(res.as_dict())
                    if res.health is not None:
                        healths.setdefault((label, scene), res.health)
                    if bar is not None:
                        bar.update(1, model=label, scene=scene, seed=seed, ade=res.best.ade)
    results = {}
    for label, by_scene in per_seed.items():
        entry = {scene: _mean_std(runs) for scene, runs in by_scene.items()}
        for scene in entry:
            if (label, scene) in metas:
                entry[scene]["meta"] = metas[(label, scene)]
            if (label, scene) in healths:  # test split here; the val split's is in the checkpoint (meta)
                val = metas.get((label, scene), {}).get("val_health")
                entry[scene]["health"] = {"test": healths[(label, scene)], **({"val": val} if val else {})}
        # the average over scenes of each seed, then mean/std over seeds
        avg_runs = [_scene_mean([by_scene[s][i] for s in by_scene]) for i in range(len(seeds))]
        entry["average"] = _mean_std(avg_runs)
        paper = PAPER.get(label, {})
        for scene in by_scene:
            if scene in paper:
                entry[scene]["paper"] = dict(zip(("ade", "fde"), paper[scene]))
        if paper and all(scene in paper for scene in by_scene):  # the paper's mean over the same scenes
            entry["average"]["paper"] = {k: float(np.mean([paper[s][i] for s in by_scene])) for i, k in enumerate(("ade", "fde"))}
        if label in PEDESTRIAN_REFERENCE:
            source, figures = PEDESTRIAN_REFERENCE[label]
            for scene in [*by_scene, "average"]:
                if scene in figures and (scene != "average" or len(by_scene) == len(SCENES)):
                    entry[scene]["per_pedestrian"]["reference"] = {"source": source, **dict(zip(("ade", "fde"), figures[scene]))}
        results[label] = entry
    return {"protocol": PROTOCOL, "per_pedestrian_protocol": PEDESTRIAN_PROTOCOL, "samples": samples,
            "seeds": list(seeds), "data": str(data_dir),
            "data_matches_release": not release_differences(data_dir, scenes, ("test",)),
            "implausible_data": implausible,
            "scenes": list(scenes), "metrics": list(metrics),
            "kde_samples": kde_samples or samples if "kde" in metrics else None, "results": results}


def is_trained_model(model: ModelSpec | str) -> bool:
    """Whether ``model`` names trained AVGCN checkpoints (those that have training seeds)."""
    name = model if isinstance(model, str) else model.name
    return name == "avgcn" or name.startswith("avgcn:")


PAIRS = (("agcn", "gcn"), ("avgcn", "vgcn"))  # the paper's claims: attention helps, with and without the field


def run_train_seeds_eval(models: Sequence[ModelSpec], scenes: Sequence[str], data_dir: str | Path, samples: int,
                         seeds: Sequence[int], train_seeds: Sequence[int], progress: bool = False) -> dict:
    """Evaluate the AVGCN checkpoints of each training seed (layout: ROOT/SCENE-VARIANT.pt is seed 0,
    ROOT/seedN/SCENE-VARIANT.pt seed N; ROOT is the avgcn specs' ``checkpoint`` option, else the package's).

    Returns ``{"protocol", "samples", "seeds", "train_seeds", "checkpoints", "scenes", "results":
    {label: {scene | "average": {"ade": stats, "fde": stats}}}, "paired": {"agcn-gcn" | "avgcn-vgcn":
    {scene | "average": {"ade": diff, "fde": diff}}}, "baselines": {label: run_eval entry},
    "per_seed": {seed: run_eval document}}``: stats as :func:`avgcn.seedstats.seed_stats` over the
    training seeds (each seed's value: the mean over the evaluation ``seeds``), the average over
    scenes taken per training seed first; diffs as :func:`avgcn.seedstats.paired_difference` (a - b per
    seed). Other models (cv, sgan) have no training seed and are evaluated once into ``baselines``.
    """
    trained = [m for m in models if is_trained_model(m)]
    if not trained:
        raise ModelError("--train-seeds needs a trained model (avgcn); cv and sgan have no training seeds")
    roots = {str(m.options.get("checkpoint") or PACKAGE_CHECKPOINTS) for m in trained}
    if len(roots) > 1:
        raise ModelError(f"--train-seeds: one checkpoint folder for every avgcn model, not {', '.join(sorted(roots))}")
    root = Path(roots.pop())
    if not root.is_dir():
        raise ModelError(f"{root}: --train-seeds needs a checkpoint folder (ROOT/SCENE-VARIANT.pt, ROOT/seedN/...)")
    for s in train_seeds:  # every folder is checked before any evaluation
        if not seed_root(root, s).is_dir():
            raise ModelError(f"{seed_root(root, s)}: no checkpoints of training seed {s}")
    per_seed = {s: run_eval([m.with_options(checkpoint=seed_root(root, s)) for m in trained], scenes, data_dir, samples,
                            seeds, progress) for s in train_seeds}
    others = [m for m in models if not is_trained_model(m)]
    baselines = run_eval(others, scenes, data_dir, samples, seeds, progress)["results"] if others else {}
    labels = list(per_seed[train_seeds[0]]["results"])
    results: dict = {}
    for label in labels:
        entry = {}
        for scene in [*scenes, "average"]:
            docs = {s: d["results"][label][scene] for s, d in per_seed.items()}
            entry[scene] = {k: seed_stats({s: e[k] for s, e in docs.items()}) for k in ("ade", "fde")}
            entry[scene]["per_pedestrian"] = {k: seed_stats({s: e["per_pedestrian"][k] for s, e in docs.items()})
                                              for k in ("ade", "fde")}
        if health := _health_stats({s: d["results"][label] for s, d in per_seed.items()}, scenes):
            for scene, h in health.items():
                entry[scene]["health"] = h
        results[label] = entry
    paired, paired_ped = {}, {}
    for a, b in PAIRS:
        if a in results and b in results:
            paired[f"{a}-{b}"] = {scene: {k: paired_difference(results[a][scene][k]["seeds"], results[b][scene][k]["seeds"])
                                          for k in ("ade", "fde")} for scene in [*scenes, "average"]}
            paired_ped[f"{a}-{b}"] = {scene: {k: paired_difference(results[a][scene]["per_pedestrian"][k]["seeds"],
                                                                   results[b][scene]["per_pedestrian"][k]["seeds"])
                                              for k in ("ade", "fde")} for scene in [*scenes, "average"]}
    return {"protocol": PROTOCOL, "per_pedestrian_protocol": PEDESTRIAN_PROTOCOL, "samples": samples,
            "seeds": list(seeds), "train_seeds": list(train_seeds),
            "checkpoints": str(root), "data": str(data_dir), "scenes": list(scenes), "results": results,
            "paired": paired, "paired_per_pedestrian": paired_ped, "baselines": baselines, "per_seed": per_seed}


HEALTH_FIGURES = {  # name in the train-seeds report -> (split, part of the network, figure) in an eval entry's health
    "test_attention_tv": ("test", "attention", "tv_uniform"),
    "test_attention_max_other": ("test", "attention", "max_other"),
    "test_adjacency_tv": ("test", "adjacency", "tv_uniform"),
    "val_attention_tv": ("val", "attention", "tv_uniform"),
}


def _health_stats(by_seed: dict[int, dict], scenes: Sequence[str]) -> dict:
    """Attention health over training seeds, per scene and on average (the mean over scenes per seed):
    ``{scene | "average": {figure: seed_stats}}`` for the figures of HEALTH_FIGURES that every seed has
    (GCN and VGCN: only their adjacency's; empty for a model with no health figures)."""
    out: dict = {}
    for scene in scenes:
        figures = {}
        for name, (split, part, key) in HEALTH_FIGURES.items():
            values = {s: e[scene]["health"][split][part][key] for s, e in by_seed.items()
                      if part in e[scene].get("health", {}).get(split, {})}
            if len(values) == len(by_seed):
                figures[name] = seed_stats(values)
        if not figures:
            return {}
        out[scene] = figures
    out["average"] = {name: seed_stats({s: sum(out[sc][name]["seeds"][s] for sc in scenes) / len(scenes) for s in by_seed})
                      for name in out[scenes[0]] if all(name in out[sc] for sc in scenes)}
    return out


def train_seeds_table(report: dict, protocol: str = "window") -> str:
    """Mean ± std over training seeds per scene and on average, each seed's value, the paired
    differences (per window; per pedestrian too for ``protocol`` pedestrian or both), then the
    attention health of the models that have attention."""
    if protocol not in PROTOCOLS:
        raise ModelError(f"unknown protocol {protocol!r}; valid: {', '.join(PROTOCOLS)}")
    scenes, results, base = report["scenes"], report["results"], report["baselines"]
    labels = list(results)
    places = [*scenes, "average"]
    ts = report["train_seeds"]
    lines = []

    def name(scene: str) -> str:
        return "AVG" if scene == "average" else scene

    def section(pedestrian: bool) -> None:
        def fig(entry: dict) -> dict:
            return entry["per_pedestrian"] if pedestrian else entry
        how = ("minimum per pedestrian (Social-STGCNN, Trajectron++; not the headline)" if pedestrian
               else "minimum per window (Social-GAN protocol; the headline)")
        rows = [[name(scene), *(f"{fig(base[m][scene])['ade']:.3f}/{fig(base[m][scene])['fde']:.3f}" for m in base),
                 *(f"{_mean_pm(fig(results[m][scene])['ade'])} / {_mean_pm(fig(results[m][scene])['fde'])}" for m in labels)]
                for scene in places]
        lines.extend([f"ADE/FDE (m) on the test split, best-of-{report['samples']}, {how}; trained models: mean ± std "
                      f"over training seeds {','.join(map(str, ts))} (std over seeds, ddof 1), each the mean over "
                      f"evaluation seeds {','.join(map(str, report['seeds']))}; checkpoints {report['checkpoints']}",
                      text_table(["scene", *base, *labels], rows), "", "each training seed's ADE/FDE:"])
        seed_rows = [[name(scene), *(", ".join(f"s{s} {fig(results[m][scene])['ade']['seeds'][s]:.3f}/{fig(results[m][scene])['fde']['seeds'][s]:.3f}"
                                               for s in fig(results[m][scene])["ade"]["seeds"]) for m in labels)]
                     for scene in places]
        lines.append(text_table(["scene", *labels], seed_rows))
        paired = report.get("paired_per_pedestrian" if pedestrian else "paired") or {}
        if paired:
            lines.extend(["", "paired differences per fold (seed by seed, a - b; negative: a better), ADE and FDE: "
                          "mean ± std over seeds, and in how many seeds a wins"])
            prow = [[name(scene), *(f"{_diff(p[scene]['ade'])} / {_diff(p[scene]['fde'])}" for p in paired.values())]
                    for scene in places]
            lines.append(text_table(["scene", *(k.replace("-", " - ").upper() for k in paired)], prow))

    for i, pedestrian in enumerate(p for p in (False, True) if protocol in ("both", "pedestrian" if p else "window")):
        if i:
            lines.append("")
        section(pedestrian)
    healthy = [m for m in labels if "health" in results[m][scenes[0]]]
    if healthy:
        lines.extend(["", "attention health (mean ± std over training seeds): total-variation distance of the attention "
                      "rows from uniform, before the visual field (attn) and of the adjacency after it (adj), test split; "
                      "the attention's TV on the val split, from the checkpoint"])
        hrows = [[name(scene), *(" ".join(f"{_mean_pm(results[m][scene]['health'][k])}" if k in results[m][scene]["health"] else "n/a"
                                          for k in ("test_attention_tv", "test_adjacency_tv", "val_attention_tv")) for m in healthy)]
                 for scene in places]
        lines.append(text_table(["scene", *(f"{m}: test attn, test adj, val attn" for m in healthy)], hrows))
    return "\n".join(lines)


def _mean_pm(stats: dict) -> str:
    """``0.412 ± 0.013`` (a single seed: ``0.412``)."""
    return f"{stats['mean']:.3f}" + ("" if stats["std"] is None else f" ± {stats['std']:.3f}")


def _diff(d: dict | None) -> str:
    if d is None:
        return "n/a"
    spread = "" if d["std"] is None else f" ± {d['std']:.3f}"
    return f"{d['mean']:+.3f}{spread} ({d['wins']}/{d['n']})"


def _scene_mean(entries: list[dict]) -> dict:
    """The unweighted mean over scenes of every float figure present in all of them (nested dicts too)."""
    out: dict = {}
    for key, first in entries[0].items():
        if key in ("meta", "paper") or not all(key in e for e in entries):
            continue
        if isinstance(first, dict):
            if sub := _scene_mean([e[key] for e in entries]):
                out[key] = sub
        elif isinstance(first, float):
            out[key] = float(np.mean([e[key] for e in entries]))
    return out


def eval_table(report: dict, protocol: str = "window") -> str:
    """The text report: ADE/FDE under the ``protocol`` asked for (window, pedestrian or both; rows
    scenes and AVG, columns windows, pedestrians, then each model), then one table per other
    figure the report holds (mean prediction, miss rate, collisions, KDE-NLL)."""
    if protocol not in PROTOCOLS:
        raise ModelError(f"unknown protocol {protocol!r}; valid: {', '.join(PROTOCOLS)}")
    results, scenes, seeds = report["results"], report["scenes"], report["seeds"]
    labels = list(results)
    first = results[labels[0]] if labels else {}
    k = report["samples"]
    seed_txt = f"seed {seeds[0]}" if len(seeds) == 1 else f"mean over seeds {seeds[0]}..{seeds[-1]}"
    rows = [[scene, first[scene]["windows"], first[scene]["pedestrians"]] for scene in scenes] + [["AVG", "", ""]]
    places = [*scenes, "average"]

    def pair(r: dict | None, a: str = "ade", f: str = "fde") -> str:
        return "" if r is None or a not in r else f"{r[a]:.3f}/{r[f]:.3f}"

    def table(title: str, columns: list[tuple[str, object]]) -> str:
        """``columns``: (header, place -> cell text)."""
        body = [row + [get(place) for _, get in columns] for row, place in zip(rows, places)]
        return "\n".join([title, text_table(["scene", "windows", "peds", *(h for h, _ in columns)], body)])

    parts = []
    if protocol in ("window", "both"):
        columns = []
        for m in labels:
            columns.append((m, lambda p, m=m: pair(results[m][p])))
            if any("paper" in results[m][s] for s in scenes):
                columns.append((f"{m} (paper)", lambda p, m=m: pair(results[m][p].get("paper"))))
        parts.append(table(f"ADE/FDE (m) on the test split, best-of-{k}, minimum per window "
                           f"(Social-GAN protocol{', the headline' if protocol == 'both' else ''}), {seed_txt}", columns))
    if protocol in ("pedestrian", "both"):
        columns = []
        for m in labels:
            columns.append((m, lambda p, m=m: pair(results[m][p].get("per_pedestrian"))))
            if any("reference" in results[m][s].get("per_pedestrian", {}) for s in scenes):
                source = PEDESTRIAN_REFERENCE[m][0]
                columns.append((f"{m} ({source})", lambda p, m=m: pair(results[m][p].get("per_pedestrian", {}).get("reference"))))
        parts.append(table(f"ADE/FDE (m) on the test split, best-of-{k}, minimum per pedestrian "
                           f"(Social-STGCNN / Trajectron++ protocol), {seed_txt}", columns))
    parts += _metric_tables(report, labels, table, pair)
    notes = [note for m in labels if (note := model_note(m, results[m]))]
    notes += [f"IMPLAUSIBLE DATA used (--force-data): {line}" for line in report.get("implausible_data", ())]
    return "\n\n".join(parts) + ("\n" + "\n".join(notes) if notes else "")


def _metric_tables(report: dict, labels: list[str], table, pair) -> list[str]:
    """The tables of the figures beyond best-of-K ADE/FDE, for the models that have them."""
    results, k = report["results"], report["samples"]
    with_key = lambda key: [m for m in labels if key in results[m]["average"]]  # noqa: E731
    pct = lambda x: "" if x is None else f"{100 * x:.1f}"  # noqa: E731
    parts = []
    if "mean" in report.get("metrics", ()) and (models := with_key("mean_ade")):
        parts.append(table("ADE/FDE (m) of the deterministic prediction (constant velocity; Social-STGCNN: the "
                           "mean of its Gaussians; AVGCN: z = mu_z); Social-GAN has none",
                           [(m, lambda p, m=m: pair(results[m][p], "mean_ade", "mean_fde")) for m in models]))
    if models := with_key("miss_rate"):
        parts.append(table(f"Miss rate (%): no sample within {MISS_DISTANCE:g} m of the last true position; "
                           f"per window (the sample best-of-{k} per window picks) / per pedestrian (any sample)",
                           [(m, lambda p, m=m: f"{pct(results[m][p]['miss_rate']['per_window'])} / "
                                               f"{pct(results[m][p]['miss_rate']['per_pedestrian'])}") for m in models]))
    if models := with_key("collision"):
        gt = results[models[0]]
        columns = [(m, lambda p, m=m: f"{pct(results[m][p]['collision']['col_i'])} / "
                                      f"{pct(results[m][p]['collision']['col_ii'])}") for m in models]
        columns.append(("ground truth", lambda p: pct(gt[p]["collision"]["ground_truth"])))
        parts.append(table(f"Collisions (%) of (sample, pedestrian) pairs: closer than {COLLISION_DISTANCE:g} m to "
                           f"another pedestrian of the window at some time of the {PRED_LEN} predicted steps "
                           "(linear between steps); Col-I (vs the same sample's other predictions) / Col-II "
                           "(vs the others' ground truth); the ground truth's own rate is the floor", columns))
    if models := with_key("kde_nll"):
        m_kde = report.get("kde_samples") or k
        weak = f" ({m_kde}: a weak estimate; Trajectron++ uses 2000, see docs/fair_comparison.md)" if m_kde < 100 else ""
        parts.append(table(f"KDE-NLL (nats, lower is better) of the true position under a Gaussian KDE of "
                           f"{m_kde} samples per pedestrian and step{weak}, log-density clipped at "
                           f"{KDE_LOG_PDF_MIN:g}, mean over steps and pedestrians (Trajectron++)",
                           [(m, lambda p, m=m: f"{results[m][p]['kde_nll']:.3f}") for m in models]))
    return parts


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
