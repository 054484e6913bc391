"""The dashboard recording: one .rrd with a scene's windows and one or more models' predictions.

Everything is sent column-wise (``send_columns``, one call per entity) on two timelines:

- ``frame``: the scene plays window after window. Each window takes steps 0..19 (8 observed, 12
  future; crowded windows hold the last frame a few more steps, see ``SceneWindows.steps``).
  The observed tracks appear at step 0 and the pedestrians walk along them; at the last observed
  step (t_obs = 7) the model's outputs appear (ground truth, samples, best sample, mean, metrics);
  from t_obs on one pedestrian per step is the FOCAL one (each in turn, or ``--focal``): its
  attention, proxy gaze points and visual field are drawn where the pedestrians are at that step
  (the values are the model's at t_obs).
- ``window``: the window's number in the test split (every row carries both).

Each window is re-centred and zoomed to fit its tracks and predictions (a per-window transform of
``/scene/world``; metres stay metres: the 1 m grid and the photo move with it).

Entity tree (``<m>`` = a model's label; ``<id>`` = a pedestrian id)::

    /scene/world                      per window: re-centre, zoom, y-up flip
    /scene/world/photo                static scene photo (metres), when found
    /scene/world/grid                 1 m grid of the window
    /scene/world/data/{observed, ground_truth, ground_truth/steps, pedestrians, velocity}
    /scene/world/<m>/samples/ped_<id>  20 strips per row (--samples-for all), or samples/shown per step
    /scene/world/<m>/{best, mean}     one 12-point strip per pedestrian
    /scene/world/<m>/attention/{labels, lines, network, focal, proxy_gaze}
    /scene/world/<m>/labels           pedestrian ids from t_obs (models without attention)
    /scene/world/<m>/visual_field/outline
    /scene/overlay/{readout, scale_bar}, /scene/overlay/<m>/score   (view coordinates)
    /legend/...                       static legend view
    /metrics/{ade, fde}/<m>/{best_of_K, mean}, /metrics/ade_difference/<m>
    /notes/summary, /notes/window, /notes/attention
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
from avgcn.config import DT, OBS_LEN, PRED_LEN, SEQ_LEN, STATIONARY_SPEED
from avgcn.data import make_batch
from avgcn.gaze import proxy_gaze
from avgcn.metrics import collision_times
from avgcn.models.visual_field import heading
from avgcn.scenes import CREDIT, ScenePhoto
from viz import DEFAULT_VIEWER_URL, style
from viz.photo import photo_layer
from viz.runs import ModelRun, SceneWindows, VizError

APP_ID = "avgcn_dashboard"
SCENE = "/scene"
WORLD = f"{SCENE}/world"
DATA = f"{WORLD}/data"
OVERLAY = f"{SCENE}/overlay"
LEGEND = "/legend"
T_OBS = OBS_LEN - 1  # step at which the model's inputs and outputs appear
VIEW = (16.0, 10.0)  # view box (view units) every window is fitted into
MIN_EXTENT = (7.0, 4.5)  # m: the smallest area a window is shown at
MARGIN = 0.8  # m around a window's tracks
CONES = ("all", "focal", "none")
SAMPLES_FOR = ("all", "focal", "neighbours")


@dataclass
class Settings:
    """How a recording was made (shown in the notes and stored as properties)."""

    samples: int
    seed: int
    focal: float | None = None
    selection: str = ""  # how the windows were chosen, in words
    cones: str = "focal"  # visual fields: of every pedestrian, of the focal one, none
    samples_for: str = "all"  # whose samples are drawn: all, the focal one, the focal one and its neighbours
    relative: bool = False  # attention values as w x N (1 = uniform) instead of w
    photo: ScenePhoto | None = None
    photo_note: str = ""  # where the photo came from, or that none was found

    def check(self) -> None:
        if self.cones not in CONES:
            raise VizError(f"--cones {self.cones!r}: expected one of {', '.join(CONES)}")
        if self.samples_for not in SAMPLES_FOR:
            raise VizError(f"--samples-for {self.samples_for!r}: expected one of {', '.join(SAMPLES_FOR)}")


# ----------------------------------------------------------------------------- helpers


def model_root(label: str) -> str:
    """Entity path of a model's subtree in the scene."""
    return f"{WORLD}/{rr.escape_entity_path_part(label)}"


def overlay_root(label: str) -> str:
    """Entity path of a model's readouts in view coordinates."""
    return f"{OVERLAY}/{rr.escape_entity_path_part(label)}"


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
    if not len(win):
        return np.zeros(0, np.int64)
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


def static_style(rec: rr.RecordingStream, path: str, archetype, kind: style.Kind, color=None,
                 show_labels: bool = False, radius: float | None | bool = None) -> None:
    """Class id, size, draw order (and a fixed colour) of an entity, logged once (static) so that the rows
    carry only geometry. Radii are UI points; ``radius=False`` leaves them to the rows (static data would
    shadow them)."""
    size = "line_radii" if archetype is rr.Ellipses2D else "radii"
    fields = {"class_ids": kind.id, "draw_order": kind.order, "show_labels": show_labels}
    if radius is not False:
        fields[size] = style.ui(kind.radius if radius is None else radius)
    if color is not None:
        fields["colors"] = [color]
    rec.log(path, archetype.from_fields(**fields), static=True)


def positions_at(sw: SceneWindows, ped: np.ndarray, step: np.ndarray) -> np.ndarray:
    """(n, 2) where pedestrians ``ped`` are at ``step`` (steps past the window's end hold its last frame)."""
    track = np.concatenate([sw.windows.obs, sw.windows.fut], axis=1)  # (P, 20, 2)
    return track[ped, np.minimum(step, SEQ_LEN - 1)]


def velocities(sw: SceneWindows) -> np.ndarray:
    """(P, 2) last observed velocity (m/s): the heading the visual field is centred on."""
    return heading(torch.from_numpy(sw.windows.obs)).numpy()


def best_samples(sw: SceneWindows, run: ModelRun) -> np.ndarray:
    """(P, 12, 2) each pedestrian's sample with the lowest ADE to its ground truth (best-of-K)."""
    err = np.linalg.norm(run.samples - sw.windows.fut[:, None], axis=-1).mean(-1)  # (P, K)
    return run.samples[np.arange(len(err)), err.argmin(1)]


# ----------------------------------------------------------------------------- framing


@dataclass
class Framing:
    """Per window: the centre (m) and zoom (view units per metre) that fit its tracks and predictions."""

    center: np.ndarray  # (W, 2)
    scale: np.ndarray  # (W,)

    def half_extent(self) -> np.ndarray:
        """(W, 2) half the shown area in metres."""
        return np.array(VIEW)[None] / 2 / self.scale[:, None]


def framing(sw: SceneWindows, runs: list[ModelRun]) -> Framing:
    """Bounds of each window: observed, ground truth, means and best samples of every model, and the
    5-95 % range of the samples (outliers do not shrink the window), plus a margin."""
    centers, scales = [], []
    for k in range(sw.num_windows):
        rows = sw.windows.window_slice(k)
        pts = [sw.windows.obs[rows].reshape(-1, 2), sw.windows.fut[rows].reshape(-1, 2)]
        for run in runs:
            samples = run.samples[rows].reshape(-1, 2)
            pts.append(np.percentile(samples, [5, 95], axis=0))
            if run.mean is not None:
                pts.append(run.mean[rows].reshape(-1, 2))
        pts = np.concatenate(pts)
        lo, hi = pts.min(0) - MARGIN, pts.max(0) + MARGIN
        size = np.maximum(hi - lo, MIN_EXTENT)
        centers.append((lo + hi) / 2)
        scales.append(min(VIEW[0] / size[0], VIEW[1] / size[1]))
    return Framing(np.array(centers, np.float64), np.array(scales, np.float64))


def log_framing(rec: rr.RecordingStream, sw: SceneWindows, frame: Framing) -> None:
    """Per window at step 0: the world transform (re-centre, zoom, y-up flip), the 1 m grid and the scale bar."""
    s, c = frame.scale, frame.center
    times = window_times(sw, 0)
    rec.send_columns(WORLD, indexes=times, columns=rr.Transform3D.columns(
        translation=np.stack([-s * c[:, 0], s * c[:, 1], np.zeros_like(s)], 1),
        scale=np.stack([s, -s, np.ones_like(s)], 1)))
    # grid: integer metres over the shown area
    half = frame.half_extent()
    grid, counts = [], []
    for k in range(sw.num_windows):
        lo, hi = c[k] - half[k], c[k] + half[k]
        xs, ys = np.arange(np.ceil(lo[0]), hi[0]), np.arange(np.ceil(lo[1]), hi[1])
        lines = [[(x, lo[1]), (x, hi[1])] for x in xs] + [[(lo[0], y), (hi[0], y)] for y in ys]
        grid += lines
        counts.append(len(lines))
    static_style(rec, f"{WORLD}/grid", rr.LineStrips2D, style.GRID, style.GRID_RGB)
    send(rec, f"{WORLD}/grid", times, counts, rr.LineStrips2D.columns(strips=strips(np.array(grid), 2)))
    # scale bar in view coordinates, bottom left: 1 m long at the window's zoom
    x0, y0 = -VIEW[0] / 2 + 0.4, VIEW[1] / 2 - 0.35
    bars = np.array([[[x0, y0], [x0 + sk, y0]] for sk in s])
    static_style(rec, f"{OVERLAY}/scale_bar", rr.LineStrips2D, style.SCALE, style.TEXT_RGB + (255,))
    send(rec, f"{OVERLAY}/scale_bar", times, np.ones(sw.num_windows),
         rr.LineStrips2D.columns(strips=strips(bars, 2)))
    static_style(rec, f"{OVERLAY}/scale_bar/label", rr.Points2D, style.SCALE, style.TEXT_RGB + (255,),
                 show_labels=True, radius=0.1)
    send(rec, f"{OVERLAY}/scale_bar/label", times, np.ones(sw.num_windows),
         rr.Points2D.columns(positions=np.stack([x0 + s + 0.75, np.full_like(s, y0)], 1),
                             labels=["1 m (grid 1 m)"] * sw.num_windows))


def log_readout(rec: rr.RecordingStream, sw: SceneWindows) -> None:
    """Every step: the window, the step and the time relative to t_obs, top centre of each view."""
    win, step = step_grid(sw)
    frames = sw.windows.frames.tolist()
    steps, index = sw.steps.tolist(), sw.index.tolist()
    text = []
    for w, k in zip(win.tolist(), step.tolist()):
        shown = min(k, SEQ_LEN - 1)
        phase = "observed" if shown <= T_OBS else "future"
        hold = f", holding frame {frames[w][-1]:g}" if k >= SEQ_LEN else ""
        text.append(f"window {index[w]} · step {k + 1} of {steps[w]} ({phase}{hold}) · "
                    f"t - t_obs = {(shown - T_OBS) * DT:+.1f} s · frame {frames[w][shown]:g}")
    static_style(rec, f"{OVERLAY}/readout", rr.Points2D, style.READOUT, style.TEXT_RGB + (255,), show_labels=True,
                 radius=0.1)
    send(rec, f"{OVERLAY}/readout", step_times(sw, win, step), np.ones(len(win)),
         rr.Points2D.columns(positions=np.tile([[0.0, -VIEW[1] / 2 + 0.3]], (len(win), 1)), labels=text))


# ----------------------------------------------------------------------------- shared data


def log_world(rec: rr.RecordingStream, photo: ScenePhoto | None, extent: np.ndarray | None) -> None:
    """Annotation context (class names of every view) and the scene photo (static, its own entity)."""
    rec.log("/", style.annotation_context(), static=True)
    if photo is None:
        return
    ext = extent if extent is not None else np.array([[-10.0, -10.0], [30.0, 30.0]])
    layer = photo_layer(photo, ext, style.BACKGROUND[:3])
    mat = np.eye(3)
    mat[:2, :2] = layer.A
    rec.log(f"{WORLD}/photo", rr.Transform3D(translation=[float(layer.t[0]), float(layer.t[1]), 0.0], mat3x3=mat),
            static=True)
    rec.log(f"{WORLD}/photo", rr.EncodedImage(contents=layer.jpeg(), media_type="image/jpeg",
                                              opacity=style.PHOTO_OPACITY, draw_order=style.PHOTO_ORDER), static=True)


def log_clears(rec: rr.RecordingStream, sw: SceneWindows, labels: list[str]) -> None:
    """Clear the scene at the start of every window (pedestrians that leave must not linger)."""
    for root in [DATA] + [model_root(m) for m in labels] + [overlay_root(m) for m in labels]:
        rec.send_columns(root, indexes=window_times(sw, 0),
                         columns=rr.Clear.columns(is_recursive=np.ones(sw.num_windows, bool)))


def ped_colors(sw: SceneWindows, kind: str, rows: np.ndarray | None = None) -> np.ndarray:
    """(n, 4) colours of ``kind`` for the pedestrian rows ``rows`` (default: all)."""
    ids = sw.windows.ped_ids if rows is None else sw.windows.ped_ids[rows]
    return style.ped_colors(ids, kind)


def log_observed(rec: rr.RecordingStream, sw: SceneWindows) -> None:
    """The 8 observed positions of each pedestrian, one strip each, from step 0 (dark shade of its hue)."""
    path = f"{DATA}/observed"
    static_style(rec, path, rr.LineStrips2D, style.KIND["observed"])
    send(rec, path, window_times(sw, 0), sw.windows.sizes,
         rr.LineStrips2D.columns(strips=strips(sw.windows.obs, OBS_LEN), colors=ped_colors(sw, "observed")))


def log_ground_truth(rec: rr.RecordingStream, sw: SceneWindows) -> None:
    """The 12 true future positions of each pedestrian from t_obs: a thin line with a dot per step."""
    path = f"{DATA}/ground_truth"
    static_style(rec, path, rr.LineStrips2D, style.KIND["ground_truth"])
    send(rec, path, window_times(sw, T_OBS), sw.windows.sizes,
         rr.LineStrips2D.columns(strips=strips(sw.windows.fut, PRED_LEN), colors=ped_colors(sw, "ground_truth")))
    static_style(rec, f"{path}/steps", rr.Points2D, style.KIND["ground_truth_steps"])
    send(rec, f"{path}/steps", window_times(sw, T_OBS), sw.windows.sizes * PRED_LEN,
         rr.Points2D.columns(positions=sw.windows.fut.reshape(-1, 2),
                             colors=np.repeat(ped_colors(sw, "ground_truth"), PRED_LEN, axis=0)))


def log_pedestrians(rec: rr.RecordingStream, sw: SceneWindows) -> None:
    """Every pedestrian as a dot of its hue walking its track, one row per step; its id as label before
    t_obs (from t_obs each model's view labels them, with the attention weight)."""
    path = f"{DATA}/pedestrians"
    static_style(rec, path, rr.Points2D, style.KIND["pedestrian"], show_labels=True)
    win, step = step_grid(sw)
    sizes = sw.windows.sizes[win]
    ped = row_peds(sw, win)
    names = np.array([ped_name(p) for p in sw.windows.ped_ids], dtype=object)
    labelled = np.repeat(step < T_OBS, sizes)
    geometry = rr.Points2D.columns(positions=positions_at(sw, ped, np.repeat(step, sizes)),
                                   colors=ped_colors(sw, "pedestrian", ped)).partition(sizes)
    labels = rr.Points2D.columns(labels=names[ped][labelled].tolist()).partition(np.where(step < T_OBS, sizes, 0))
    rec.send_columns(path, indexes=step_times(sw, win, step), columns=[*geometry, *labels])


def log_velocity(rec: rr.RecordingStream, sw: SceneWindows) -> None:
    """Velocity arrows (length = distance covered in 1 s) on the t_obs step only."""
    path = f"{DATA}/velocity"
    static_style(rec, path, rr.Arrows2D, style.KIND["velocity"])
    send(rec, path, window_times(sw, T_OBS), sw.windows.sizes,
         rr.Arrows2D.columns(origins=sw.windows.obs[:, -1], vectors=velocities(sw), colors=ped_colors(sw, "velocity")))
    none = np.zeros((0, 2), np.float32)  # every component emptied: latest-at would combine old vectors with no origins
    rec.send_columns(path, indexes=window_times(sw, T_OBS + 1),
                     columns=rr.Arrows2D.columns(origins=none, vectors=none, colors=np.zeros((0, 4), np.uint8)).partition(
                         np.zeros(sw.num_windows, np.int64)))


# ----------------------------------------------------------------------------- focal pedestrian


def focal_slots(sw: SceneWindows, win: np.ndarray, step: np.ndarray, focal: float | None) -> np.ndarray:
    """Position in its window of the focal pedestrian of each step row (steps >= t_obs): each
    pedestrian in turn, one per step; with ``focal``, the pedestrian with that id throughout."""
    if focal is None:
        return (step - T_OBS) % sw.windows.sizes[win]
    slot = np.array([int(np.nonzero(sw.windows.ped_ids[sw.windows.window_slice(w)] == focal)[0][0])
                     for w in range(sw.num_windows)])
    return slot[win]


@dataclass
class FocalRows:
    """Step rows from t_obs on: window position, step, the focal pedestrian's row (and its slot); per
    instance (every pedestrian of the row's window): pedestrian row and slot."""

    win: np.ndarray
    step: np.ndarray
    focal: np.ndarray
    slot: np.ndarray
    ped: np.ndarray
    ped_slot: np.ndarray
    sizes: np.ndarray


def focal_rows(sw: SceneWindows, focal: float | None) -> FocalRows:
    win, step = step_grid(sw, T_OBS)
    slots = focal_slots(sw, win, step, focal)
    sizes = sw.windows.sizes[win]
    ped = row_peds(sw, win)
    ped_slot = ped - np.repeat(sw.windows.start[win], sizes)
    return FocalRows(win, step, sw.windows.start[win] + slots, slots, ped, ped_slot, sizes)


def focal_weights(rows: FocalRows, matrices: list[np.ndarray]) -> np.ndarray:
    """Per instance of ``rows``: the focal pedestrian's row of ``matrices`` (one (N, N) per window)."""
    if not len(rows.win):
        return np.zeros(0, np.float32)
    return np.concatenate([matrices[w][s] for w, s in zip(rows.win.tolist(), rows.slot.tolist())]).astype(np.float32)


def proxy_targets(sw: SceneWindows) -> list[np.ndarray]:
    """Per window (N, N) bool: [i, j] = j is a proxy gaze point of i (``avgcn.gaze.proxy_gaze``: the
    collision-risk neighbours)."""
    out = []
    for s in range(0, sw.num_windows, 64):
        batch = make_batch(sw.windows, np.arange(s, min(s + 64, sw.num_windows)))
        mask = proxy_gaze(batch.obs, batch.mask).mask.numpy()
        out += [mask[b, :n, :n] for b, n in enumerate(batch.mask.sum(1).tolist())]
    return out


def star(center: np.ndarray, radius: np.ndarray | float) -> np.ndarray:
    """(n, 11, 2) closed five-pointed stars around ``center`` (n, 2), outer radius ``radius`` (n,) or scalar."""
    t = np.pi / 2 + np.arange(11) * np.pi / 5
    shape = np.where(np.arange(11) % 2 == 0, 1.0, 0.42)  # outer and inner points
    r = np.broadcast_to(np.asarray(radius, np.float64), (len(center),))[:, None] * shape[None]  # (n, 11)
    return center[:, None] + np.stack([r * np.cos(t), r * np.sin(t)], -1)


def weight_text(w: float, n: int, relative: bool) -> str:
    """'0.33' or, relative to uniform, '1.6x'."""
    return f"{w * n:.1f}x" if relative else f"{w:.2f}"


def log_attention(rec: rr.RecordingStream, sw: SceneWindows, run: ModelRun, settings: Settings,
                  frame_scale: np.ndarray, targets: list[np.ndarray] | None) -> None:
    """The focal pedestrian's attention from t_obs, drawn where everyone is at that step.

    ``labels``: every pedestrian's id with the weight the model used ("89 · 0.33"; the focal one
    "FOCAL 89 · self 0.20"), the plain row as ``weight`` (after the visual field) and
    ``network_weight`` (before it); ``lines``: focal -> neighbour, width by the weight used (none for
    the self-weight or weights below 0.005); ``network``: the attention network's own weights above uniform
    (w > 1/N; light, underneath); ``focal``: a ring and ``focal_id``; ``proxy_gaze``: stars on the proxy gaze points
    (when the attention network was trained against proxy gaze; their labels end in "PROXY")."""
    root = f"{model_root(run.label)}/attention"
    rows = focal_rows(sw, settings.focal)
    times = step_times(sw, rows.win, rows.step)
    step_of = np.repeat(rows.step, rows.sizes)
    pos = positions_at(sw, rows.ped, step_of)
    focal_pos = positions_at(sw, rows.focal, rows.step)
    focal_of = np.repeat(focal_pos, rows.sizes, axis=0)
    weight = focal_weights(rows, run.adjacency)
    network = focal_weights(rows, run.network) if run.network is not None else None
    is_self = rows.ped_slot == np.repeat(rows.slot, rows.sizes)
    n_of = np.repeat(rows.sizes, rows.sizes)
    names = [ped_name(p) for p in sw.windows.ped_ids[rows.ped].tolist()]
    gazed = np.concatenate([targets[w][s] for w, s in zip(rows.win.tolist(), rows.slot.tolist())]) \
        if targets is not None and len(rows.win) else np.zeros(len(rows.ped), bool)
    labels = []
    for name, w, n, me, g in zip(names, weight.tolist(), n_of.tolist(), is_self.tolist(), gazed.tolist()):
        if me:
            text = f"FOCAL {name} · self {weight_text(w, n, settings.relative)}"
        else:
            text = f"{name} · {weight_text(w, n, settings.relative)}" if w >= style.SHOWN_WEIGHT else name
        labels.append(text + (" · PROXY" if g else ""))
    static_style(rec, f"{root}/labels", rr.Points2D, style.LABEL, style.TEXT_RGB + (255,), show_labels=True,
                 radius=0.1)
    values = {"weight": pa.array(weight)}
    if network is not None:
        values["network_weight"] = pa.array(network)
    send(rec, f"{root}/labels", times, rows.sizes,
         rr.Points2D.columns(positions=pos, labels=labels),
         rr.AnyValues.columns(**values))

    def lines(path: str, w: np.ndarray, kind: style.Kind, rgb, floor: np.ndarray | float) -> None:
        keep = ~is_self & (w >= floor)
        counts = np.add.reduceat(keep.astype(np.int64), np.concatenate([[0], np.cumsum(rows.sizes)[:-1]])) \
            if len(keep) else np.zeros(0, np.int64)
        static_style(rec, path, rr.LineStrips2D, kind, rgb + (255,), radius=False)
        send(rec, path, times, counts,
             rr.LineStrips2D.columns(strips=strips(np.stack([focal_of[keep], pos[keep]], 1), 2),
                                     radii=style.ui(1) * (style.ATTENTION_MIN + style.ATTENTION_WIDTH * w[keep])),
             rr.AnyValues.columns(weight=pa.array(w[keep])))

    lines(f"{root}/lines", weight, style.ATTENTION, style.ATTENTION_RGB, style.SHOWN_WEIGHT)
    if network is not None:  # only above uniform: in a crowd, 50 near-uniform lines would hide everything
        lines(f"{root}/network", network, style.NETWORK, style.NETWORK_RGB, np.maximum(style.SHOWN_WEIGHT, 1.0 / n_of))
    ids = sw.windows.ped_ids[rows.focal]
    static_style(rec, f"{root}/focal", rr.Ellipses2D, style.FOCAL, style.FOCAL_RGB + (255,), radius=2.5)
    ring = 0.45 / np.sqrt(frame_scale[rows.win])  # m: about the same size on screen whatever the zoom
    send(rec, f"{root}/focal", times, np.ones(len(ids), np.int64),
         rr.Ellipses2D.columns(centers=focal_pos, half_sizes=np.stack([ring, ring], 1)),
         rr.AnyValues.columns(focal_id=pa.array(ids)))
    if targets is None:
        return
    counts = np.add.reduceat(gazed.astype(np.int64), np.concatenate([[0], np.cumsum(rows.sizes)[:-1]])) \
        if len(gazed) else np.zeros(0, np.int64)
    r = style.STAR_RADIUS / np.sqrt(np.repeat(frame_scale[rows.win], rows.sizes))[gazed]
    stars = star(pos[gazed], r)
    static_style(rec, f"{root}/proxy_gaze", rr.LineStrips2D, style.PROXY, style.PROXY_RGB + (255,))
    send(rec, f"{root}/proxy_gaze", times, counts, rr.LineStrips2D.columns(strips=strips(stars, 11)))


def log_labels(rec: rr.RecordingStream, sw: SceneWindows, run: ModelRun) -> None:
    """Pedestrian ids from t_obs for a model without attention (its view's only labels)."""
    win, step = step_grid(sw, T_OBS)
    sizes = sw.windows.sizes[win]
    ped = row_peds(sw, win)
    path = f"{model_root(run.label)}/labels"
    static_style(rec, path, rr.Points2D, style.LABEL, style.TEXT_RGB + (255,), show_labels=True, radius=0.1)
    send(rec, path, step_times(sw, win, step), sizes,
         rr.Points2D.columns(positions=positions_at(sw, ped, np.repeat(step, sizes)),
                             labels=[ped_name(p) for p in sw.windows.ped_ids[ped].tolist()]))


def cones(pos: np.ndarray, vel: np.ndarray, angle_deg: float, reach: np.ndarray | float) -> dict[str, np.ndarray]:
    """Visual fields as angles only: two rays of length ``reach`` (beyond the view's edge) around ``vel``
    joined by an arc out there; a full ring of STATIONARY_RING where the speed is below STATIONARY_SPEED
    (the model keeps everyone for those). Outline (P, ARC + 2, 2): apex, arc, apex; angle (P,) degrees."""
    theta = np.arctan2(vel[:, 1], vel[:, 0])
    moving = np.linalg.norm(vel, axis=1) >= STATIONARY_SPEED
    span = np.where(moving, math.radians(angle_deg), 2 * math.pi)
    radius = np.where(moving, np.broadcast_to(reach, theta.shape), style.STATIONARY_RING)
    t = theta[:, None] + span[:, None] * (np.linspace(0.0, 1.0, style.FIELD_ARC_POINTS)[None] - 0.5)
    arc = pos[:, None] + radius[:, None, None] * np.stack([np.cos(t), np.sin(t)], -1)
    outline = np.concatenate([pos[:, None], arc, pos[:, None]], 1)
    return {"outline": outline, "angle": np.where(moving, float(angle_deg), 360.0)}


def log_visual_field(rec: rr.RecordingStream, sw: SceneWindows, run: ModelRun, settings: Settings,
                     frame: Framing) -> None:
    """Visual fields from t_obs, at the pedestrians' positions of each step, around their t_obs heading:
    the focal pedestrian's (--cones focal) or everyone's (--cones all)."""
    if run.field_angle is None or settings.cones == "none":
        return
    rows = focal_rows(sw, settings.focal)
    if settings.cones == "focal":
        ped, counts, step = rows.focal, np.ones(len(rows.win), np.int64), rows.step
        win = rows.win
    else:
        ped, counts, step = rows.ped, rows.sizes, np.repeat(rows.step, rows.sizes)
        win = np.repeat(rows.win, rows.sizes)
    reach = 2.5 * np.linalg.norm(frame.half_extent()[win], axis=1)
    geo = cones(positions_at(sw, ped, step), velocities(sw)[ped], run.field_angle, reach)
    path = f"{model_root(run.label)}/visual_field/outline"
    static_style(rec, path, rr.LineStrips2D, style.FIELD, style.FIELD_RGB + (255,))
    send(rec, path, step_times(sw, rows.win, rows.step), counts,
         rr.LineStrips2D.columns(strips=strips(geo["outline"], style.FIELD_ARC_POINTS + 2)),
         rr.AnyValues.columns(angle_deg=pa.array(geo["angle"])))


# ----------------------------------------------------------------------------- predictions


def shown_samples(sw: SceneWindows, runs: list[ModelRun], settings: Settings) -> np.ndarray | None:
    """Per instance of the focal rows: whether its samples are drawn (None: everyone's, at t_obs).
    neighbours: the focal pedestrian and those it weighs above uniform (w > 1/N) in the first model with
    attention."""
    if settings.samples_for == "all":
        return None
    rows = focal_rows(sw, settings.focal)
    is_focal = rows.ped_slot == np.repeat(rows.slot, rows.sizes)
    if settings.samples_for == "focal":
        return is_focal
    with_attention = [r for r in runs if r.adjacency is not None]
    if not with_attention:
        raise VizError("--samples-for neighbours needs a model with attention (use focal or all)")
    weight = focal_weights(rows, with_attention[0].adjacency)
    return is_focal | (weight > 1.0 / np.repeat(rows.sizes, rows.sizes))


def log_samples(rec: rr.RecordingStream, sw: SceneWindows, run: ModelRun, shown: np.ndarray | None,
                focal: float | None) -> None:
    """The K sampled futures (light tint of each pedestrian's hue). All pedestrians: one entity per
    pedestrian, K strips per row at t_obs; otherwise ``samples/shown``, per step, of the pedestrians
    ``shown`` selects."""
    k = run.samples.shape[1]
    kind = style.KIND["samples"]
    if shown is not None:
        rows = focal_rows(sw, focal)
        counts = np.add.reduceat(shown.astype(np.int64), np.concatenate([[0], np.cumsum(rows.sizes)[:-1]]))
        ped = rows.ped[shown]
        path = f"{model_root(run.label)}/samples/shown"
        static_style(rec, path, rr.LineStrips2D, kind)
        send(rec, path, step_times(sw, rows.win, rows.step), counts * k,
             rr.LineStrips2D.columns(strips=strips(run.samples[ped].reshape(-1, PRED_LEN, 2), PRED_LEN),
                                     colors=np.repeat(ped_colors(sw, "samples", ped), k, axis=0)))
        return
    window_of = np.repeat(np.arange(sw.num_windows), sw.windows.sizes)
    ids = sw.windows.ped_ids
    order = np.argsort(ids, kind="stable")
    bounds = np.nonzero(np.diff(ids[order]))[0] + 1
    for rows in np.split(order, bounds):
        path = f"{model_root(run.label)}/samples/ped_{rr.escape_entity_path_part(ped_name(ids[rows[0]]))}"
        static_style(rec, path, rr.LineStrips2D, kind, tuple(ped_colors(sw, "samples", rows[:1])[0]))
        send(rec, path, window_times(sw, T_OBS, window_of[rows]), np.full(len(rows), k),
             rr.LineStrips2D.columns(strips=strips(run.samples[rows].reshape(-1, PRED_LEN, 2), PRED_LEN)))


def log_prediction_lines(rec: rr.RecordingStream, sw: SceneWindows, run: ModelRun) -> None:
    """The best sample of each pedestrian (lowest ADE: the one best-of-K scores) and the deterministic
    prediction (z = mu_z, when the model has one), one strip per pedestrian, from t_obs."""
    root = model_root(run.label)
    static_style(rec, f"{root}/best", rr.LineStrips2D, style.KIND["best"])
    send(rec, f"{root}/best", window_times(sw, T_OBS), sw.windows.sizes,
         rr.LineStrips2D.columns(strips=strips(best_samples(sw, run), PRED_LEN), colors=ped_colors(sw, "best")))
    if run.mean is None:
        return
    static_style(rec, f"{root}/mean", rr.LineStrips2D, style.KIND["mean"])
    send(rec, f"{root}/mean", window_times(sw, T_OBS), sw.windows.sizes,
         rr.LineStrips2D.columns(strips=strips(run.mean, PRED_LEN), colors=ped_colors(sw, "mean")))


def collision_steps(sw: SceneWindows, run: ModelRun, chunk: int = 256) -> np.ndarray:
    """(P, K) int: for each sample of each pedestrian, the predicted step (0 .. PRED_LEN - 1) nearest to
    when it first comes closer than COLLISION_DISTANCE to another pedestrian's prediction in the same
    sample (Col-I, avgcn.metrics.collision_times); -1 if it never does."""
    sizes, start = sw.windows.sizes, sw.windows.start
    k = run.samples.shape[1]
    out = np.full((run.samples.shape[0], k), -1, np.int64)
    by_size = np.argsort(sizes, kind="stable")  # windows of similar size together: little padding
    for group in np.array_split(by_size, max(1, math.ceil(sw.num_windows / chunk))):
        n = int(sizes[group].max()) if len(group) else 0
        pad = np.zeros((k, len(group), n, PRED_LEN, 2), np.float32)
        mask = np.zeros((len(group), n), bool)
        for b, w in enumerate(group.tolist()):
            pad[:, b, :sizes[w]] = run.samples[start[w]:start[w + 1]].transpose(1, 0, 2, 3)
            mask[b, :sizes[w]] = True
        tracks = torch.from_numpy(pad)
        when = collision_times(tracks, tracks, torch.from_numpy(mask)).numpy()  # (K, b, n), inf: never
        steps = np.where(np.isfinite(when), np.rint(np.nan_to_num(when, posinf=0.0)), -1).astype(np.int64)
        for b, w in enumerate(group.tolist()):
            out[start[w]:start[w + 1]] = steps[:, b, :sizes[w]].T
    return out


def log_collisions(rec: rr.RecordingStream, sw: SceneWindows, run: ModelRun) -> None:
    """Colliding samples (Col-I) marked where and when they collide: a red dot on the sample at the step of
    ``collision_steps``, from that step to the window's end."""
    steps = collision_steps(sw, run)
    ped, sample = np.nonzero(steps >= 0)
    step = steps[ped, sample]
    window_of = np.repeat(np.arange(sw.num_windows), sw.windows.sizes)[ped]
    order = np.lexsort((step, window_of))  # by window, then by step
    ped, sample, step, window_of = ped[order], sample[order], step[order], window_of[order]
    bounds = np.searchsorted(window_of, np.arange(sw.num_windows + 1))
    win, at = step_grid(sw, T_OBS + 1)  # one row per shown step of every window
    picked = [np.arange(bounds[w], bounds[w] + np.searchsorted(step[bounds[w]:bounds[w + 1]], s - T_OBS - 1, "right"))
              for w, s in zip(win.tolist(), at.tolist())]
    rows = np.concatenate(picked) if picked else np.zeros(0, np.int64)
    path = f"{model_root(run.label)}/collisions"
    static_style(rec, path, rr.Points2D, style.COLLISION, style.COLLISION_RGB)
    send(rec, path, step_times(sw, win, at), [len(p) for p in picked],
         rr.Points2D.columns(positions=run.samples[ped[rows], sample[rows], step[rows]].reshape(-1, 2)))


# ----------------------------------------------------------------------------- metrics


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
    """Per-window ADE/FDE (best-of-K and mean prediction) of every model as points (one per window, at
    its t_obs on ``frame`` and at its number on ``window``); with several models, the per-window ADE
    difference (first model - each other: below 0, the first model is better)."""
    times = window_times(sw, T_OBS)
    for i, run in enumerate(runs):
        for path, name, values, is_mean in metric_series(run, num_samples):
            rec.log(path, rr.SeriesPoints(colors=style.series_color(i, is_mean), names=name,
                                          markers="circle" if not is_mean else "diamond", marker_sizes=5.0),
                    static=True)
            rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=values))
    first = runs[0].per_window()["ade"]
    for i, run in enumerate(runs[1:], start=1):
        path = f"/metrics/ade_difference/{rr.escape_entity_path_part(run.label)}"
        rec.log(path, rr.SeriesPoints(colors=style.series_color(i, False), markers="circle", marker_sizes=5.0,
                                      names=f"{runs[0].label} - {run.label} (best-of-{num_samples} ADE)"), static=True)
        rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=first - run.per_window()["ade"]))


def log_scores(rec: rr.RecordingStream, sw: SceneWindows, runs: list[ModelRun], num_samples: int) -> None:
    """Per window, under the readout of each model's view: its ADE/FDE there and, in a comparison, who wins."""
    per = [r.per_window() for r in runs]
    for i, run in enumerate(runs):
        text = []
        for k in range(sw.num_windows):
            t = f"{run.label}: ADE {per[i]['ade'][k]:.2f} m, FDE {per[i]['fde'][k]:.2f} m (best of {num_samples})"
            if len(runs) > 1:
                others = [j for j in range(len(runs)) if j != i]
                best = min(range(len(runs)), key=lambda j: per[j]["ade"][k])
                t += " · best ADE here" if best == i and all(per[j]["ade"][k] > per[i]["ade"][k] for j in others) \
                    else f" · {runs[best].label} better here" if best != i else " · tie"
            text.append(t)
        path = f"{overlay_root(run.label)}/score"
        static_style(rec, path, rr.Points2D, style.READOUT, style.TEXT_RGB + (255,), show_labels=True, radius=0.1)
        send(rec, path, window_times(sw, T_OBS), np.ones(sw.num_windows),
             rr.Points2D.columns(positions=np.tile([[0.0, -VIEW[1] / 2 + 0.85]], (sw.num_windows, 1)),
                                 labels=text))


# ----------------------------------------------------------------------------- legend


LEGEND_ROWS = 5  # entries per column
LEGEND_COLUMN = 6.6  # legend units per column
LEGEND_CHAR = 0.17  # legend units per label character (centred labels are placed right of their drawing)


def log_legend(rec: rr.RecordingStream, runs: list[ModelRun], settings: Settings) -> None:
    """A static drawing of every kind beside its name (its own small 2D view, visible on the first screen),
    in the colours of one pedestrian."""
    hue = np.array([7.0])

    def color(kind):
        return tuple(int(c) for c in style.ped_colors(hue, kind)[0])

    entries = ["observed (8 steps)", "ground truth (dots)", f"{settings.samples} samples (pale)", "best sample",
               "mean (z = mu_z)", "attention used (width)", "network (above 1/N)", "FOCAL (ring)",
               "PROXY gaze (not human)", "visual field (angle)"]
    lines, line_colors, line_radii = [], [], []
    dots, stars_, rays = [], [], []
    for i, text in enumerate(entries):
        x0, y = LEGEND_COLUMN * (i // LEGEND_ROWS), 0.9 * (i % LEGEND_ROWS)
        x = np.linspace(x0, x0 + 1.4, 8)

        def add(c, r, bend=0.0):
            lines.append(np.stack([x, y + bend * ((x - x0) / 1.4) ** 2], 1)), line_colors.append(c), line_radii.append(r)

        if i == 0:
            add(color("observed"), 3.0)
        elif i == 1:
            add(color("ground_truth"), 1.0)
            dots += [(xx, y) for xx in x[::2]]
        elif i == 2:
            for bend in (-0.3, 0.0, 0.3):
                add(color("samples"), 0.7, bend)
        elif i == 3:
            add(color("best"), 1.6)
        elif i == 4:
            add(color("mean"), 2.2)
        elif i == 5:
            add(style.ATTENTION_RGB + (255,), 6.0)
        elif i == 6:
            add(style.NETWORK_RGB + (255,), 6.0)
        elif i == 7:
            rec.log(f"{LEGEND}/focal", rr.Ellipses2D(centers=[[x0 + 0.7, y]], half_sizes=[[0.3, 0.3]],
                                                     colors=[style.FOCAL_RGB], line_radii=style.ui(2.5)), static=True)
        elif i == 8:
            stars_.append(star(np.array([[x0 + 0.7, y]]), 0.32)[0])
        else:
            rays += [np.array([[x0 + 1.4, y - 0.35], [x0, y], [x0 + 1.4, y + 0.35]])]
    rec.log(f"{LEGEND}/lines", rr.LineStrips2D(lines, colors=line_colors, radii=[style.ui(r) for r in line_radii]),
            static=True)
    rec.log(f"{LEGEND}/dots", rr.Points2D(dots, colors=[color("ground_truth_steps")], radii=style.ui(3.0)), static=True)
    rec.log(f"{LEGEND}/proxy", rr.LineStrips2D(stars_, colors=[style.PROXY_RGB], radii=style.ui(1.5)), static=True)
    rec.log(f"{LEGEND}/field", rr.LineStrips2D(rays, colors=[style.FIELD_RGB], radii=style.ui(1.0)), static=True)
    centres = [[LEGEND_COLUMN * (i // LEGEND_ROWS) + 1.7 + LEGEND_CHAR * len(t) / 2, 0.9 * (i % LEGEND_ROWS)]
               for i, t in enumerate(entries)]
    rec.log(f"{LEGEND}/text", rr.Points2D(centres, labels=entries, radii=0.01, colors=[style.TEXT_RGB],
                                          show_labels=True), static=True)


# ----------------------------------------------------------------------------- notes and properties


def gaze_note(source: str) -> str:
    """The gaze source in words; PROXY gaze is flagged as not being human gaze."""
    if source == "proxy":
        return ("**PROXY gaze - NOT human gaze.** The attention network was trained against gaze points computed "
                "from the observed trajectories (collision-risk neighbours), not recorded eye gaze.")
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


def win_loss(sw: SceneWindows, runs: list[ModelRun], num_samples: int) -> str:
    """Markdown: per other model, the windows where the first model's best-of-K ADE is lower, higher, equal."""
    a = runs[0].per_window()["ade"]
    lines = [f"| {runs[0].label} vs | better in | worse in | tied | mean ADE difference (m) |",
             "|---|---:|---:|---:|---:|"]
    for run in runs[1:]:
        d = a - run.per_window()["ade"]
        lines.append(f"| {run.label} | {int((d < -1e-9).sum())} | {int((d > 1e-9).sum())} | "
                     f"{int((abs(d) <= 1e-9).sum())} | {d.mean():+.3f} |")
    return (f"**Win/loss over the {sw.num_windows} shown windows** (best-of-{num_samples} ADE per window; "
            f"difference = {runs[0].label} - other, below 0 = {runs[0].label} better)\n\n" + "\n".join(lines))


def summary_markdown(sw: SceneWindows, runs: list[ModelRun], settings: Settings, data_sha256: str) -> str:
    """The notes panel: (comparison: win/loss first) scene, photo, models, checkpoints, gaze source, seed,
    the scene's metrics and how to read the drawing."""
    scope = ("all windows of the test split, so the table is the scene's result" if sw.num_windows == sw.total
             else f"{sw.num_windows} of its {sw.total} windows ({settings.selection})")
    parts = [f"# {sw.scene}: {' vs '.join(r.label for r in runs)}"]
    if len(runs) > 1:
        parts.append(win_loss(sw, runs, settings.samples))
    parts += [f"**Scene** {sw.scene}, test split ({sw.total} windows); shown: {scope}.  \n"
             f"**Seed** {settings.seed}, **samples** {settings.samples} per pedestrian, "
             f"**data** `{data_name(sw)}` (sha256 `{data_sha256[:16]}...`), **avgcn** {avgcn.__version__}.  \n"
             f"**Drawn**: cones {settings.cones}, samples for {settings.samples_for}, attention values "
             f"{'relative to uniform (w x N)' if settings.relative else 'as weights w'}.",
             f"**Photo**: {settings.photo_note}"]
    if settings.photo is not None:
        parts.append(f"_{CREDIT}_")
    parts.append("## Models")
    for i, run in enumerate(runs):
        info = run.info
        field = f"{info['field_angle']:g} degrees" if "field_angle" in info else "not used"
        parts.append(f"**{run.label}** (plots: {style.MODEL_PALETTE[i][0]}): model {info['model']}, variant "
                     f"{info['variant']}  \ncheckpoint `{info['checkpoint']}`  \nsha256 `{info['checkpoint_sha256']}`"
                     f"  \nvisual field: {field}  \ngaze source: {gaze_note(info['gaze_source'])}"
                     + (f"  \ncoordinate frame: {info['frame']}" if "frame" in info else ""))
    parts += ["## Metrics over the shown windows", metrics_table(runs, settings.samples)]
    if len(runs) > 1:
        parts.append(ranking(sw, runs))
    parts.append(
        "## Reading the scene\nOne colour per pedestrian (its id modulo 12 hues): dark thick line = observed track "
        f"(8 steps); thin line with dots = ground truth (12 steps); pale fan = the {settings.samples} samples; "
        "medium line = the best sample (lowest ADE, the one best-of-K scores); dark line = mean prediction "
        "(z = mu_z). From t_obs one pedestrian per step is FOCAL (magenta ring; each in turn unless --focal): "
        "labels read `id . weight` (the weight the focal pedestrian gives that neighbour, after the visual "
        "field; the focal label carries its self-weight, which gets no line); red lines from the focal "
        "pedestrian, width by that weight; light red lines underneath = the attention network's own weights "
        "before the visual field, where above uniform (1/N); gold stars = PROXY gaze points (computed from the "
        "trajectories: the collision-risk neighbours; NOT human gaze); grey rays = the visual field's angle (the model's field has no "
        "range). Attention, stars and cones are drawn where the pedestrians are at that step; the values are "
        "those the model computed at t_obs. Each window is re-centred and zoomed to fit its tracks and "
        "predictions; the grid is 1 m. Timelines: `frame` plays the windows, `window` jumps between them "
        "(and plots the metrics against window numbers).")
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
    log_attention_notes(rec, sw, [r for r in runs if r.adjacency is not None], settings)


def log_attention_notes(rec: rr.RecordingStream, sw: SceneWindows, runs: list[ModelRun], settings: Settings,
                        top: int = 6) -> None:
    """Per step from t_obs: the focal pedestrian's self-weight and its largest weights, before and after
    the visual field, for every model with attention."""
    if not runs:
        return
    rows = focal_rows(sw, settings.focal)
    ends = np.cumsum(rows.sizes)
    per_run = [(r, focal_weights(rows, r.adjacency), focal_weights(rows, r.network) if r.network is not None else None)
               for r in runs]
    texts, done = [], {}
    for i in range(len(rows.win)):
        key = (int(rows.win[i]), int(rows.slot[i]))
        if key in done:
            texts.append(done[key])
            continue
        a, b = ends[i] - rows.sizes[i], ends[i]
        ids = sw.windows.ped_ids[rows.ped[a:b]]
        me = int(rows.slot[i])
        n = int(rows.sizes[i])
        parts = [f"**FOCAL {ped_name(ids[me])}** ({n} pedestrians, uniform weight 1/N = {1 / n:.2f})"]
        for run, used, net in per_run:
            u, w = used[a:b], (net[a:b] if net is not None else None)
            head = f"**{run.label}**: self-weight {u[me]:.2f}" + (f" (network {w[me]:.2f})" if w is not None else "")
            order = [j for j in np.argsort(-u, kind="stable") if j != me][:top]
            table = "| neighbour | used | x N |" + (" network |" if w is not None else "") + "\n|---:|---:|---:|" + \
                ("---:|" if w is not None else "")
            for j in order:
                table += f"\n| {ped_name(ids[j])} | {u[j]:.2f} | {u[j] * n:.1f} |" + (f" {w[j]:.2f} |" if w is not None else "")
            parts.append(head + "\n\n" + table)
        done[key] = ascii_only("\n\n".join(parts))
        texts.append(done[key])
    rec.log("/notes/attention", rr.TextDocument.from_fields(media_type=rr.MediaType.MARKDOWN), static=True)
    rec.send_columns("/notes/attention", indexes=step_times(sw, rows.win, rows.step),
                     columns=rr.TextDocument.columns(text=texts))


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
        focal="each in turn" if settings.focal is None else ped_name(settings.focal), cones=settings.cones,
        samples_for=settings.samples_for, relative_attention=settings.relative,
        photo=",".join(f"{k} {v}" for k, v in settings.photo.sha256.items()) if settings.photo else "none"))
    for run in runs:
        rec.send_property(property_key(run.label), rr.AnyValues(label=run.label, **run.info))


def recording_id(sw: SceneWindows, runs: list[ModelRun], settings: Settings) -> str:
    """A recording id fixed by the content (same inputs -> same id)."""
    key = "|".join([sw.scene, sw.windows.data_sha256, ",".join(map(str, sw.index.tolist())), str(settings.seed),
                    str(settings.samples), str(settings.focal), settings.cones, settings.samples_for,
                    str(settings.relative), str(settings.photo.sha256 if settings.photo else None)] + [f"{r.label}:{r.info['checkpoint_sha256']}" for r in runs])
    return str(uuid.uuid5(uuid.NAMESPACE_URL, "avgcn-dashboard:" + hashlib.sha256(key.encode()).hexdigest()))


# ----------------------------------------------------------------------------- blueprint


def view_bounds() -> rrb.VisualBounds2D:
    """The fixed view box every window is fitted into (see ``framing``)."""
    return rrb.VisualBounds2D(x_range=[-VIEW[0] / 2, VIEW[0] / 2], y_range=[-VIEW[1] / 2, VIEW[1] / 2])


def build_blueprint(sw: SceneWindows, labels: list[str], with_attention: bool = True) -> rrb.Blueprint:
    """One 2D view per model (shared data + that model), then the legend, ADE and FDE points (and their
    difference in a comparison), the focal pedestrian's attention, the window and the notes."""
    views = []
    for label in labels:
        hide = [f"- {root(other)}/**" for other in labels if other != label for root in (model_root, overlay_root)]
        views.append(rrb.Spatial2DView(origin=SCENE, contents=[f"+ {SCENE}/**", *hide], name=f"{label}: scene (m)",
                                       background=style.BACKGROUND, visual_bounds=view_bounds()))
    panels = [rrb.Spatial2DView(origin=LEGEND, name="legend", background=style.BACKGROUND,
                                visual_bounds=rrb.VisualBounds2D(x_range=[-0.3, 2 * LEGEND_COLUMN - 0.2],
                                                                 y_range=[-0.5, 0.9 * LEGEND_ROWS])),
              rrb.TimeSeriesView(origin="/metrics/ade", name="ADE per window (m)"),
              rrb.TimeSeriesView(origin="/metrics/fde", name="FDE per window (m)")]
    shares = [1.7, 0.9, 0.9]
    if len(labels) > 1:
        panels.append(rrb.TimeSeriesView(origin="/metrics/ade_difference", name=f"ADE {labels[0]} - other (m)"))
        shares.append(1)
    if with_attention:
        panels.append(rrb.TextDocumentView(origin="/notes/attention", name="attention of the focal pedestrian"))
        shares.append(1.6)
    panels += [rrb.TextDocumentView(origin="/notes/window", name="window"),
               rrb.TextDocumentView(origin="/notes/summary", name="notes")]
    shares += [1.2, 1.6]
    side = rrb.Vertical(*panels, row_shares=shares)
    return rrb.Blueprint(
        rrb.Horizontal(*views, side, column_shares=[3] * len(views) + [1.6 if len(views) == 1 else 2.2]),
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
    log_world(rec, settings.photo, sw.extent)
    log_clears(rec, sw, labels)  # first: a window's own rows must come after its clear
    frame = framing(sw, runs)
    log_framing(rec, sw, frame)
    log_readout(rec, sw)
    log_legend(rec, runs, settings)
    log_notes(rec, sw, runs, settings)
    log_observed(rec, sw)
    log_ground_truth(rec, sw)
    log_pedestrians(rec, sw)
    log_velocity(rec, sw)
    shown = shown_samples(sw, runs, settings)
    targets = None
    for run in runs:
        log_visual_field(rec, sw, run, settings, frame)
        if run.adjacency is not None:
            if targets is None and run.info.get("gaze_source") == "proxy":
                targets = proxy_targets(sw)
            log_attention(rec, sw, run, settings, frame.scale, targets if run.info.get("gaze_source") == "proxy" else None)
        else:
            log_labels(rec, sw, run)
        log_samples(rec, sw, run, shown, settings.focal)
        log_prediction_lines(rec, sw, run)
        log_collisions(rec, sw, run)
    log_metrics(rec, sw, runs, settings.samples)
    log_scores(rec, sw, runs, settings.samples)


def write_recording(out: Path | None, sw: SceneWindows, runs: list[ModelRun], settings: Settings,
                    connect: str | None = None) -> dict:
    """Write the recording to ``out`` (via a temporary file, renamed at the end) and/or stream it to
    the viewer at ``connect``; returns {'path', 'bytes', 'seconds', 'recording_id'}."""
    if len({r.label for r in runs}) != len(runs):
        raise VizError("model labels must differ")
    if len(runs) > len(style.MODEL_PALETTE):
        raise VizError(f"at most {len(style.MODEL_PALETTE)} models per recording")
    settings.check()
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
        rec.set_sinks(*sinks, default_blueprint=build_blueprint(sw, [r.label for r in runs],
                                                                 any(r.adjacency is not None for r in runs)))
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
