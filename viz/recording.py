"""The dashboard recording: one .rrd with a scene's windows and one or more models' predictions.

Everything is sent column-wise (``send_columns``, one call per entity) on two timelines:

- ``frame``: the scene plays window after window. Each window takes steps 0..19 (8 observed, 12
  future; crowded windows hold the last frame a few more steps, see ``SceneWindows.steps``).
  The observed tracks appear at step 0 and the pedestrians walk along them; at the last observed
  step (t_obs = 7) the model's inputs and outputs appear (velocity, visual field, attention,
  ground truth, samples, mean, metrics); the pedestrians then walk their true futures, and from
  t_obs on the focal pedestrian of the attention circles changes every step.
- ``window``: the window's number in the test split (every row carries both).

Entity tree (``<m>`` = a model's label; ``<id>`` = a pedestrian id)::

    /scene/world                      static y-up flip (metres)
    /scene/world/data/{observed, ground_truth, pedestrians, velocity}
    /scene/world/<m>/samples/ped_<id>  20 strips of 12 points per row
    /scene/world/<m>/mean             one 12-point strip per pedestrian
    /scene/world/<m>/attention/{circles, values, focal}
    /scene/world/<m>/visual_field/{outline, fill}
    /metrics/{ade, fde}/<m>/{best_of_K, mean}
    /notes/summary, /notes/window
"""
from __future__ import annotations

import hashlib
import math
import os
import socket
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlparse

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb
import torch

import avgcn
from avgcn.config import OBS_LEN, PRED_LEN, SEQ_LEN, STATIONARY_SPEED
from avgcn.models.visual_field import heading
from viz import DEFAULT_VIEWER_URL, style
from viz.runs import ModelRun, SceneWindows, VizError

APP_ID = "avgcn_dashboard"
SCENE = "/scene"
WORLD = f"{SCENE}/world"
DATA = f"{WORLD}/data"
T_OBS = OBS_LEN - 1  # step at which the model's inputs and outputs appear


@dataclass
class Settings:
    """How a recording was made (shown in the notes and stored as properties)."""

    samples: int
    seed: int
    focal: float | None = None
    selection: str = ""  # how the windows were chosen, in words


# ----------------------------------------------------------------------------- helpers


def model_root(label: str) -> str:
    """Entity path of a model's subtree in the scene."""
    return f"{WORLD}/{rr.escape_entity_path_part(label)}"


def ped_name(pid: float) -> str:
    """'12' for pedestrian id 12.0."""
    return f"{pid:g}"


def data_name(sw: SceneWindows, file: str = "") -> str:
    """The data folder (or a file in it) by a portable name: ``eth_ucy``, ``eth_ucy/zara1/test/x.txt``."""
    root = Path(sw.data_dir).name if sw.data_dir else "data"
    return f"{root}/{file}" if file else root


def window_times(sw: SceneWindows, step: int, win: np.ndarray | None = None) -> list[rr.TimeColumn]:
    """Both timelines at step ``step`` of every window (or of the windows ``win``), one row each."""
    win = np.arange(sw.num_windows) if win is None else win
    return step_times(sw, win, np.full(len(win), step))


def step_grid(sw: SceneWindows, first: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """One row per step >= ``first`` of every window: (window position, step) of each row."""
    win = np.repeat(np.arange(sw.num_windows), sw.steps - first)
    step = np.concatenate([np.arange(first, s) for s in sw.steps.tolist()]).astype(np.int64)
    return win, step


def step_times(sw: SceneWindows, win: np.ndarray, step: np.ndarray) -> list[rr.TimeColumn]:
    """Both timelines of the rows of ``step_grid``."""
    return [rr.TimeColumn("frame", sequence=sw.frame_start[win] + step), rr.TimeColumn("window", sequence=sw.index[win])]


def row_peds(sw: SceneWindows, win: np.ndarray) -> np.ndarray:
    """The pedestrian rows of the windows ``win``, concatenated: the instances of rows showing one window each."""
    start = sw.windows.start
    return np.concatenate([np.arange(start[w], start[w + 1]) for w in win.tolist()])


def strips(points: np.ndarray, length: int) -> np.ndarray:
    """Validate a (S, length, 2) float32 strip array (LineStrips2D accepts bad shapes silently)."""
    points = np.ascontiguousarray(points, dtype=np.float32)
    if points.ndim != 3 or points.shape[1:] != (length, 2):
        raise ValueError(f"expected strips of shape (S, {length}, 2), got {points.shape}")
    return points


def send(rec: rr.RecordingStream, path: str, times: list[rr.TimeColumn], lengths, *columns) -> None:
    """send_columns of one entity: ``columns`` (ComponentColumnLists) cut into rows of ``lengths`` instances.
    (AnyValues columns get pyarrow arrays: from numpy they are converted value by value.)"""
    lengths = np.asarray(lengths, dtype=np.int64)
    rec.send_columns(path, indexes=times, columns=[c for cols in columns for c in cols.partition(lengths)])


def static_style(rec: rr.RecordingStream, path: str, archetype, kind: str, class_id: int,
                 show_labels: bool = False) -> None:
    """Class id, size and draw order of an entity (``kind`` names them in ``style``), logged once
    (static) so that the rows carry only geometry."""
    size = "line_radii" if archetype is rr.Ellipses2D else "radii"
    rec.log(path, archetype.from_fields(class_ids=class_id, draw_order=style.DRAW_ORDER[kind], show_labels=show_labels,
                                        **{size: style.RADIUS[kind]}), static=True)


# ----------------------------------------------------------------------------- shared data


def log_world(rec: rr.RecordingStream, labels: list[str]) -> None:
    """Annotation context (colours and class names of every view) and the y-up flip of the scene."""
    rec.log("/", style.annotation_context(labels), static=True)
    rec.log(WORLD, rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)


def log_clears(rec: rr.RecordingStream, sw: SceneWindows, labels: list[str]) -> None:
    """Clear the scene at the start of every window (pedestrians that leave must not linger)."""
    for root in [DATA] + [model_root(m) for m in labels]:
        rec.send_columns(root, indexes=window_times(sw, 0),
                         columns=rr.Clear.columns(is_recursive=np.ones(sw.num_windows, bool)))


def log_observed(rec: rr.RecordingStream, sw: SceneWindows) -> None:
    """The 8 observed positions of each pedestrian, one strip each, from step 0."""
    path = f"{DATA}/observed"
    static_style(rec, path, rr.LineStrips2D, "observed", style.OBSERVED.id)
    send(rec, path, window_times(sw, 0), sw.windows.sizes,
         rr.LineStrips2D.columns(strips=strips(sw.windows.obs, OBS_LEN)))


def log_ground_truth(rec: rr.RecordingStream, sw: SceneWindows) -> None:
    """The 12 true future positions of each pedestrian, from t_obs."""
    path = f"{DATA}/ground_truth"
    static_style(rec, path, rr.LineStrips2D, "ground_truth", style.GROUND_TRUTH.id)
    send(rec, path, window_times(sw, T_OBS), sw.windows.sizes,
         rr.LineStrips2D.columns(strips=strips(sw.windows.fut, PRED_LEN)))


def log_pedestrians(rec: rr.RecordingStream, sw: SceneWindows) -> None:
    """Every pedestrian as a labelled point (its id) walking its track, one row per step."""
    path = f"{DATA}/pedestrians"
    static_style(rec, path, rr.Points2D, "pedestrian", style.PEDESTRIAN.id, show_labels=True)
    track = np.concatenate([sw.windows.obs, sw.windows.fut], axis=1)  # (P, 20, 2)
    win, step = step_grid(sw)
    sizes = sw.windows.sizes[win]
    ped = row_peds(sw, win)
    names = np.array([ped_name(p) for p in sw.windows.ped_ids], dtype=object)
    send(rec, path, step_times(sw, win, step), sizes,
         rr.Points2D.columns(positions=track[ped, np.minimum(np.repeat(step, sizes), SEQ_LEN - 1)],
                             labels=names[ped].tolist()))


def velocities(sw: SceneWindows) -> np.ndarray:
    """(P, 2) last observed velocity (m/s): the heading the visual field is centred on."""
    return heading(torch.from_numpy(sw.windows.obs)).numpy()


def log_velocity(rec: rr.RecordingStream, sw: SceneWindows) -> None:
    """Velocity arrows at t_obs (length = distance covered in 1 s)."""
    path = f"{DATA}/velocity"
    static_style(rec, path, rr.Arrows2D, "velocity", style.VELOCITY.id)
    send(rec, path, window_times(sw, T_OBS), sw.windows.sizes,
         rr.Arrows2D.columns(origins=sw.windows.obs[:, -1], vectors=velocities(sw)))


# ----------------------------------------------------------------------------- one model


def log_samples(rec: rr.RecordingStream, sw: SceneWindows, run: ModelRun, model_index: int) -> None:
    """The K sampled futures of each pedestrian: one entity per pedestrian, K strips of 12 points per row."""
    cls = style.model_class(model_index, style.SAMPLES)
    k = run.samples.shape[1]
    window_of = np.repeat(np.arange(sw.num_windows), sw.windows.sizes)
    ids = sw.windows.ped_ids
    order = np.argsort(ids, kind="stable")
    bounds = np.nonzero(np.diff(ids[order]))[0] + 1
    for rows in np.split(order, bounds):
        path = f"{model_root(run.label)}/samples/ped_{rr.escape_entity_path_part(ped_name(ids[rows[0]]))}"
        static_style(rec, path, rr.LineStrips2D, "samples", cls)
        send(rec, path, window_times(sw, T_OBS, window_of[rows]), np.full(len(rows), k),
             rr.LineStrips2D.columns(strips=strips(run.samples[rows].reshape(-1, PRED_LEN, 2), PRED_LEN)))


def log_mean(rec: rr.RecordingStream, sw: SceneWindows, run: ModelRun, model_index: int) -> None:
    """The deterministic prediction (z = mu_z), one strip per pedestrian, when the model has one."""
    if run.mean is None:
        return
    path = f"{model_root(run.label)}/mean"
    static_style(rec, path, rr.LineStrips2D, "mean", style.model_class(model_index, style.MEAN))
    send(rec, path, window_times(sw, T_OBS), sw.windows.sizes,
         rr.LineStrips2D.columns(strips=strips(run.mean, PRED_LEN)))


def focal_slots(sw: SceneWindows, win: np.ndarray, step: np.ndarray, focal: float | None) -> np.ndarray:
    """Position in its window of the focal pedestrian of each step row (steps >= t_obs): each
    pedestrian in turn, one per step; with ``focal``, the pedestrian with that id throughout."""
    if focal is None:
        return (step - T_OBS) % sw.windows.sizes[win]
    slot = np.array([int(np.nonzero(sw.windows.ped_ids[sw.windows.window_slice(w)] == focal)[0][0])
                     for w in range(sw.num_windows)])
    return slot[win]


def attention_rows(sw: SceneWindows, run: ModelRun, focal: float | None) -> dict[str, np.ndarray]:
    """Step rows from t_obs on: window, step, the focal pedestrian's row; per instance: pedestrian row and
    the focal pedestrian's attention weight on it (the adjacency row the model used)."""
    win, step = step_grid(sw, T_OBS)
    slots = focal_slots(sw, win, step, focal)
    weights = np.concatenate([run.adjacency[w][s] for w, s in zip(win.tolist(), slots.tolist())])
    return {"win": win, "step": step, "focal": sw.windows.start[win] + slots, "ped": row_peds(sw, win),
            "weight": weights.astype(np.float32)}


def log_attention(rec: rr.RecordingStream, sw: SceneWindows, run: ModelRun, model_index: int,
                  focal: float | None = None) -> None:
    """Attention of the focal pedestrian from t_obs (the adjacency row the model used, after the visual
    field): a circle around every pedestrian, radius = weight x ATTENTION_RADIUS, the weight beside it
    (left blank below 0.005: those are outside the visual field)."""
    if run.adjacency is None:
        return
    root = f"{model_root(run.label)}/attention"
    cls = style.model_class(model_index, style.ATTENTION)
    rows = attention_rows(sw, run, focal)
    weights, sizes = rows["weight"], sw.windows.sizes[rows["win"]]
    centers = sw.windows.obs[rows["ped"], -1]
    radius = weights * style.ATTENTION_RADIUS
    times = step_times(sw, rows["win"], rows["step"])
    static_style(rec, f"{root}/circles", rr.Ellipses2D, "attention", cls)
    send(rec, f"{root}/circles", times, sizes,
         rr.Ellipses2D.columns(centers=centers, half_sizes=np.stack([radius, radius], 1)),
         rr.AnyValues.columns(weight=pa.array(weights)))
    static_style(rec, f"{root}/values", rr.Points2D, "value", cls, show_labels=True)
    send(rec, f"{root}/values", times, sizes,
         rr.Points2D.columns(positions=centers + np.stack([radius + 0.1, np.zeros_like(radius)], 1),
                             labels=[f"{w:.2f}" if w >= 0.005 else "" for w in weights.tolist()]))
    static_style(rec, f"{root}/focal", rr.Points2D, "focal", style.model_class(model_index, style.FOCAL), show_labels=True)
    ids = sw.windows.ped_ids[rows["focal"]]
    send(rec, f"{root}/focal", times, np.ones(len(ids), np.int64),
         rr.Points2D.columns(positions=sw.windows.obs[rows["focal"], -1],
                             labels=[f"focal {ped_name(p)}" for p in ids]),
         rr.AnyValues.columns(focal_id=pa.array(ids)))


def cones(pos: np.ndarray, vel: np.ndarray, angle_deg: float) -> dict[str, np.ndarray]:
    """Visual-field sectors of R = FIELD_RADIUS around ``vel``; a full circle where the speed is below
    STATIONARY_SPEED (the model keeps everyone for those). Outline (P, ARC + 2, 2): apex, arc, apex;
    fill (P * RINGS, RING_POINTS, 2): concentric arcs; angle (P,) degrees."""
    r = style.FIELD_RADIUS
    theta = np.arctan2(vel[:, 1], vel[:, 0])
    moving = np.linalg.norm(vel, axis=1) >= STATIONARY_SPEED
    span = np.where(moving, math.radians(angle_deg), 2 * math.pi)

    def arc(radius, n):
        t = theta[:, None] + span[:, None] * (np.linspace(0.0, 1.0, n)[None] - 0.5)
        return pos[:, None] + radius[..., None] * np.stack([np.cos(t), np.sin(t)], -1)

    outline = np.concatenate([pos[:, None], arc(np.full((len(pos), 1), r), style.FIELD_ARC_POINTS), pos[:, None]], 1)
    rings = (np.arange(style.FIELD_RINGS) + 0.5) * r / style.FIELD_RINGS
    fill = np.stack([arc(np.full((len(pos), 1), ring), style.FIELD_RING_POINTS) for ring in rings], 1)
    return {"outline": outline, "fill": fill.reshape(-1, style.FIELD_RING_POINTS, 2),
            "angle": np.where(moving, float(angle_deg), 360.0)}


def log_visual_field(rec: rr.RecordingStream, sw: SceneWindows, run: ModelRun, model_index: int) -> None:
    """Visual-field cones at t_obs: the checkpoint's field angle around each pedestrian's heading."""
    if run.field_angle is None:
        return
    root = f"{model_root(run.label)}/visual_field"
    geo = cones(sw.windows.obs[:, -1], velocities(sw), run.field_angle)
    times = window_times(sw, T_OBS)
    static_style(rec, f"{root}/outline", rr.LineStrips2D, "visual_field", style.model_class(model_index, style.VISUAL_FIELD))
    send(rec, f"{root}/outline", times, sw.windows.sizes,
         rr.LineStrips2D.columns(strips=strips(geo["outline"], style.FIELD_ARC_POINTS + 2)),
         rr.AnyValues.columns(angle_deg=pa.array(geo["angle"])))
    static_style(rec, f"{root}/fill", rr.LineStrips2D, "visual_field_fill",
                 style.model_class(model_index, style.VISUAL_FIELD_FILL))
    send(rec, f"{root}/fill", times, sw.windows.sizes * style.FIELD_RINGS,
         rr.LineStrips2D.columns(strips=strips(geo["fill"], style.FIELD_RING_POINTS)))


def metric_series(run: ModelRun, num_samples: int) -> list[tuple[str, str, np.ndarray, bool]]:
    """(entity path, legend name, per-window values, is the mean prediction) of a run's time series."""
    per = run.per_window()
    out = []
    for metric in ("ade", "fde"):
        out.append((f"/metrics/{metric}/{rr.escape_entity_path_part(run.label)}/best_of_{num_samples}",
                    f"{run.label} best-of-{num_samples} {metric.upper()}", per[metric], False))
        if f"mean_{metric}" in per:
            out.append((f"/metrics/{metric}/{rr.escape_entity_path_part(run.label)}/mean",
                        f"{run.label} mean {metric.upper()}", per[f"mean_{metric}"], True))
    return out


def log_metrics(rec: rr.RecordingStream, sw: SceneWindows, runs: list[ModelRun], num_samples: int) -> None:
    """Per-window ADE/FDE (best-of-K and mean prediction) of every model as time series, at t_obs."""
    for i, run in enumerate(runs):
        for path, name, values, is_mean in metric_series(run, num_samples):
            rec.log(path, rr.SeriesLines(colors=style.series_color(i, is_mean), names=name, widths=2.0), static=True)
            rec.send_columns(path, indexes=window_times(sw, T_OBS), columns=rr.Scalars.columns(scalars=values))


# ----------------------------------------------------------------------------- notes and properties


def gaze_note(source: str) -> str:
    """The gaze source in words; PROXY gaze is flagged as not being human gaze."""
    if source == "proxy":
        return ("**PROXY gaze - NOT human gaze.** The attention network was trained against gaze points computed "
                "from the observed trajectories (own position + collision-risk neighbours), not recorded eye gaze.")
    if source.startswith("file:"):
        return f"recorded gaze from `{source[5:]}`"
    return source


def ascii_only(text: str) -> str:
    """``text`` with every non-ASCII character replaced by '?': the viewer's font (Inter) lacks many
    glyphs and the 0.41 viewer aborts on a missing one (e.g. U+221D)."""
    return text.encode("ascii", "replace").decode("ascii")


def fmt(x: float | None) -> str:
    """A metric with 3 decimals, '-' when there is none."""
    return "-" if x is None else f"{x:.3f}"


def metrics_table(runs: list[ModelRun], num_samples: int) -> str:
    """Markdown table: ADE/FDE of every model over the recorded windows."""
    lines = [f"| model | windows | pedestrians | ADE (best-of-{num_samples}) | FDE (best-of-{num_samples}) "
             "| mean ADE | mean FDE |", "|---|---:|---:|---:|---:|---:|---:|"]
    for run in runs:
        t = run.totals()
        lines.append(f"| {run.label} | {len(run.sizes)} | {int(run.sizes.sum())} | {fmt(t['ade'])} | {fmt(t['fde'])} "
                     f"| {fmt(t.get('mean_ade'))} | {fmt(t.get('mean_fde'))} |")
    return "\n".join(lines)


def ranking(sw: SceneWindows, runs: list[ModelRun], count: int = 10) -> str:
    """Markdown: the windows where the first model wins (and loses) most against the second, by best-of-K ADE."""
    a, b = runs[0].per_window()["ade"], runs[1].per_window()["ade"]
    diff = a - b
    head = (f"| window | frame (t_obs) | pedestrians | {runs[0].label} ADE | {runs[1].label} ADE | difference |\n"
            "|---:|---:|---:|---:|---:|---:|")

    def rows(order):
        return "\n".join(f"| {sw.index[p]} | {sw.frame_start[p] + T_OBS} | {sw.windows.sizes[p]} | {a[p]:.3f} "
                         f"| {b[p]:.3f} | {diff[p]:+.3f} |" for p in order)

    order = np.argsort(diff, kind="stable")
    wins, losses = order[:count][diff[order[:count]] < 0], order[::-1][:count][diff[order[::-1][:count]] > 0]
    return (f"### Where {runs[0].label} wins most (ADE lower than {runs[1].label})\n\n{head}\n{rows(wins)}\n\n"
            f"### Where {runs[0].label} loses most\n\n{head}\n{rows(losses)}\n\n"
            "Jump to a window: pick the `window` timeline and enter its number, or the `frame` timeline and its frame.")


def summary_markdown(sw: SceneWindows, runs: list[ModelRun], settings: Settings, data_sha256: str) -> str:
    """The notes panel: scene, models, checkpoints, gaze source, seed and the scene's metrics."""
    scope = ("all windows of the test split, so the table is the scene's result" if sw.num_windows == sw.total
             else f"{sw.num_windows} of its {sw.total} windows ({settings.selection})")
    parts = [f"# {sw.scene}: {' vs '.join(r.label for r in runs)}",
             f"**Scene** {sw.scene}, test split ({sw.total} windows); shown: {scope}.  \n"
             f"**Seed** {settings.seed}, **samples** {settings.samples} per pedestrian, "
             f"**data** `{data_name(sw)}` (sha256 `{data_sha256[:16]}...`), **avgcn** {avgcn.__version__}.",
             "## Models"]
    for i, run in enumerate(runs):
        info = run.info
        field = f"{info['field_angle']:g} degrees" if "field_angle" in info else "not used"
        parts.append(f"**{run.label}** ({style.MODEL_PALETTE[i][0]}): model {info['model']}, variant "
                     f"{info['variant']}  \ncheckpoint `{info['checkpoint']}`  \nsha256 `{info['checkpoint_sha256']}`"
                     f"  \nvisual field: {field}  \ngaze source: {gaze_note(info['gaze_source'])}"
                     + (f"  \ncoordinate frame: {info['frame']}" if "frame" in info else ""))
    parts += ["## Metrics over the shown windows", metrics_table(runs, settings.samples)]
    if len(runs) > 1:
        parts.append(ranking(sw, runs))
    parts.append("## Reading the scene\nGrey: observed track (8 steps); green: ground truth (12); light fan: the "
                 f"{settings.samples} samples per pedestrian; dark line: mean prediction (z = mu_z); red circles: "
                 "attention of the focal pedestrian (magenta), radius proportional to the weight, value beside it; cones: visual "
                 "field along the last observed velocity (arrows, 1 s). Timelines: `frame` plays the windows "
                 "(observed steps, then futures; the focal pedestrian changes every step from t_obs), `window` "
                 "jumps between windows.")
    return "\n\n".join(parts)


def log_notes(rec: rr.RecordingStream, sw: SceneWindows, runs: list[ModelRun], settings: Settings) -> None:
    """The static notes panel and, per window, a short description of the window."""
    rec.log("/notes/summary", rr.TextDocument(ascii_only(summary_markdown(sw, runs, settings, sw.windows.data_sha256)),
                                              media_type=rr.MediaType.MARKDOWN), static=True)
    per = [run.per_window() for run in runs]
    texts = []
    for k in range(sw.num_windows):
        frames = sw.windows.frames[k]
        ids = ", ".join(ped_name(p) for p in sw.windows.ped_ids[sw.windows.window_slice(k)])
        rows = "\n".join(f"| {run.label} | {p['ade'][k]:.3f} | {p['fde'][k]:.3f} | {fmt(p.get('mean_ade', [None] * (k + 1))[k])} "
                         f"| {fmt(p.get('mean_fde', [None] * (k + 1))[k])} |" for run, p in zip(runs, per))
        texts.append(f"### window {sw.index[k]} of {sw.total}\nframes {frames[0]:g}-{frames[-1]:g} "
                     f"(t_obs {frames[OBS_LEN - 1]:g}) of `{data_name(sw, sw.windows.files[sw.windows.source[k]])}`; "
                     f"{sw.windows.sizes[k]} pedestrians: {ids}\n\n| model | ADE | FDE | mean ADE | mean FDE |\n"
                     f"|---|---:|---:|---:|---:|\n{rows}")
    rec.log("/notes/window", rr.TextDocument.from_fields(media_type=rr.MediaType.MARKDOWN), static=True)
    rec.send_columns("/notes/window", indexes=window_times(sw, 0), columns=rr.TextDocument.columns(text=[ascii_only(t) for t in texts]))


def property_key(label: str) -> str:
    """A property name for a model label ('sgan-models' -> 'model_sgan_models')."""
    return "model_" + "".join(c if c.isalnum() else "_" for c in label)


def log_properties(rec: rr.RecordingStream, sw: SceneWindows, runs: list[ModelRun], settings: Settings) -> None:
    """Recording properties: the run (scene, seed, samples, data sha256, version, the first model) and each model."""
    first = runs[0].info
    rec.send_recording_name(ascii_only(f"{sw.scene}: {' vs '.join(r.label for r in runs)}"))
    rec.send_property("run", rr.AnyValues(
        scene=sw.scene, split="test", windows=sw.num_windows, windows_in_split=sw.total, seed=settings.seed,
        samples=settings.samples, data_sha256=sw.windows.data_sha256, package_version=avgcn.__version__,
        models=",".join(r.label for r in runs), model=first["model"], variant=first["variant"],
        checkpoint=first["checkpoint"], checkpoint_sha256=first["checkpoint_sha256"],
        focal="each in turn" if settings.focal is None else ped_name(settings.focal)))
    for run in runs:
        rec.send_property(property_key(run.label), rr.AnyValues(label=run.label, **run.info))


def recording_id(sw: SceneWindows, runs: list[ModelRun], settings: Settings) -> str:
    """A recording id fixed by the content (same inputs -> same id)."""
    key = "|".join([sw.scene, sw.windows.data_sha256, ",".join(map(str, sw.index.tolist())), str(settings.seed),
                    str(settings.samples), str(settings.focal)] + [f"{r.label}:{r.info['checkpoint_sha256']}" for r in runs])
    return str(uuid.uuid5(uuid.NAMESPACE_URL, "avgcn-dashboard:" + hashlib.sha256(key.encode()).hexdigest()))


# ----------------------------------------------------------------------------- blueprint


def scene_bounds(sw: SceneWindows, margin: float = 1.0) -> rrb.VisualBounds2D:
    """View bounds covering every shown track (in the flipped, y-up frame of /scene/world)."""
    pts = np.concatenate([sw.windows.obs.reshape(-1, 2), sw.windows.fut.reshape(-1, 2)])
    lo, hi = pts.min(0) - margin, pts.max(0) + margin
    return rrb.VisualBounds2D(x_range=[float(lo[0]), float(hi[0])], y_range=[float(-hi[1]), float(-lo[1])])


def build_blueprint(sw: SceneWindows, labels: list[str]) -> rrb.Blueprint:
    """One 2D view per model (shared data + that model), ADE and FDE time series, the window and the notes."""
    bounds = scene_bounds(sw)
    views = []
    for label in labels:
        hide = [f"- {model_root(other)}/**" for other in labels if other != label]
        views.append(rrb.Spatial2DView(origin=SCENE, contents=[f"+ {SCENE}/**", *hide], name=f"{label}: scene (m)",
                                       background=style.BACKGROUND, visual_bounds=bounds))
    side = rrb.Vertical(
        rrb.TimeSeriesView(origin="/metrics/ade", name="ADE per window (m)"),
        rrb.TimeSeriesView(origin="/metrics/fde", name="FDE per window (m)"),
        rrb.TextDocumentView(origin="/notes/window", name="window"),
        rrb.TextDocumentView(origin="/notes/summary", name="notes"),
        row_shares=[1, 1, 1.3, 1.7])
    return rrb.Blueprint(
        rrb.Horizontal(*views, side, column_shares=[3] * len(views) + [2]),
        rrb.TimePanel(timeline="frame", state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


# ----------------------------------------------------------------------------- writing


def temp_output(out: Path) -> Path:
    """The temporary file a recording is written to before it is renamed to ``out`` (checked writable)."""
    if out.suffix != ".rrd":
        raise VizError(f"{out}: the output must be a .rrd file")
    if out.is_dir():
        raise VizError(f"{out}: is a folder; give a .rrd file path")
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb"):
            pass
    except OSError as e:
        raise VizError(f"cannot write {out}: {e.strerror or e}") from None
    return tmp


def check_viewer(url: str) -> None:
    """Fail with one line unless a Rerun viewer listens at ``url`` (rerun+http://HOST:PORT/proxy)."""
    parsed = urlparse(url)
    if parsed.scheme not in ("rerun", "rerun+http", "rerun+https") or not parsed.hostname or parsed.path != "/proxy":
        raise VizError(f"--connect {url!r}: expected a viewer URL like {DEFAULT_VIEWER_URL}")
    try:
        with socket.create_connection((parsed.hostname, parsed.port or 9876), timeout=3):
            pass
    except OSError:
        raise VizError(f"no Rerun viewer at {url}; start one with `rerun` (or leave out --connect)") from None


def log_everything(rec: rr.RecordingStream, sw: SceneWindows, runs: list[ModelRun], settings: Settings) -> None:
    """All entities of the recording, column-wise."""
    labels = [r.label for r in runs]
    log_properties(rec, sw, runs, settings)
    log_world(rec, labels)
    log_clears(rec, sw, labels)  # first: a window's own rows must come after its clear
    log_notes(rec, sw, runs, settings)
    log_observed(rec, sw)
    log_ground_truth(rec, sw)
    log_pedestrians(rec, sw)
    log_velocity(rec, sw)
    for i, run in enumerate(runs):
        log_visual_field(rec, sw, run, i)
        log_attention(rec, sw, run, i, settings.focal)
        log_samples(rec, sw, run, i)
        log_mean(rec, sw, run, i)
    log_metrics(rec, sw, runs, settings.samples)


def write_recording(out: Path | None, sw: SceneWindows, runs: list[ModelRun], settings: Settings,
                    connect: str | None = None) -> dict:
    """Write the recording to ``out`` (via a temporary file, renamed at the end) and/or stream it to
    the viewer at ``connect``; returns {'path', 'bytes', 'seconds', 'recording_id'}."""
    if len({r.label for r in runs}) != len(runs):
        raise VizError("model labels must differ")
    if out is None and connect is None:
        raise VizError("nothing to do: give an output file or --connect")
    for run in runs:
        if run.samples.shape[0] != sw.windows.num_peds:
            raise VizError(f"{run.label}: outputs for {run.samples.shape[0]} pedestrians, windows hold {sw.windows.num_peds}")
    t0 = time.perf_counter()
    tmp = temp_output(Path(out)) if out is not None else None
    if connect is not None:
        check_viewer(connect)
    rid = recording_id(sw, runs, settings)
    rec = rr.RecordingStream(APP_ID, recording_id=rid)
    sinks = ([rr.FileSink(str(tmp))] if tmp is not None else []) + ([rr.GrpcSink(connect)] if connect else [])
    try:
        rec.set_sinks(*sinks, default_blueprint=build_blueprint(sw, [r.label for r in runs]))
        log_everything(rec, sw, runs, settings)
        rec.flush()
        rec.disconnect()  # writes the footer
        size = 0
        if tmp is not None:
            size = tmp.stat().st_size
            os.replace(tmp, out)
        return {"path": out, "bytes": size, "seconds": time.perf_counter() - t0, "recording_id": rid}
    finally:
        rec.disconnect()
        if tmp is not None:
            tmp.unlink(missing_ok=True)
