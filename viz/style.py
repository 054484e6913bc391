"""Colours, class names and sizes of the dashboard, defined once and used by every view.

Identity: every pedestrian has one hue (``ped_rgb``: its id modulo the palette), shared by its
observed track, ground truth, samples, best sample and mean; the kinds differ by brightness, width
and markers (``KIND``). Attention, the focal pedestrian, proxy gaze and visual fields have fixed
colours. Every drawn entity also carries a class id of ``annotation_context()`` (logged once, at
the root) so that hovering names the kind; the legend view draws each kind once.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import rerun as rr

RGBA = tuple[int, int, int, int]

# one hue per pedestrian (id modulo the palette): saturated, distinct on a light or faded photo background
PALETTE = np.array([(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (255, 127, 14), (23, 190, 207),
                    (140, 86, 75), (227, 119, 194), (188, 189, 34), (60, 60, 200), (0, 128, 128), (200, 80, 0)],
                   dtype=np.float64)


@dataclass(frozen=True)
class Kind:
    """One kind of drawing: class id (hover name), tint of the pedestrian's hue (>0 toward white, <0 toward
    black), line or point radius in UI points (negative radii are screen-space in Rerun), draw order."""

    id: int
    label: str
    tint: float
    radius: float
    order: float


KIND = {
    "observed": Kind(1, "observed track (8 steps)", -0.5, 3.0, 4.0),
    "ground_truth": Kind(2, "ground truth (12 steps, dots)", -0.25, 1.0, 5.0),
    "ground_truth_steps": Kind(3, "ground truth positions", -0.25, 3.0, 5.1),
    "samples": Kind(4, "sampled futures", 0.62, 0.7, 2.0),
    "best": Kind(5, "best of the samples (lowest ADE)", 0.35, 1.6, 3.0),
    "mean": Kind(6, "mean prediction (z = mu_z)", 0.0, 2.2, 3.5),
    "pedestrian": Kind(7, "pedestrian (id)", -0.2, 5.0, 8.0),
    "velocity": Kind(8, "last observed velocity (1 s)", -0.45, 1.2, 6.0),
}
ATTENTION = Kind(20, "attention used (after the visual field)", 0.0, 0.0, 7.0)
NETWORK = Kind(21, "attention network (before the visual field)", 0.0, 0.0, 6.5)
FOCAL = Kind(22, "FOCAL pedestrian", 0.0, 9.0, 9.0)
PROXY = Kind(23, "PROXY gaze point (not human gaze)", 0.0, 1.5, 8.5)
FIELD = Kind(24, "visual field (angle only)", 0.0, 0.8, 1.0)
LABEL = Kind(25, "label", 0.0, 0.0, 9.5)
GRID = Kind(26, "1 m grid", 0.0, 0.5, -5.0)
SCALE = Kind(27, "scale bar (1 m)", 0.0, 2.0, 9.0)
READOUT = Kind(28, "step and time", 0.0, 0.0, 9.5)
COLLISION = Kind(29, "sample colliding with another pedestrian's (closer than 0.2 m)", 0.0, 4.5, 8.8)
PHOTO_ORDER = -10.0

ATTENTION_RGB = (205, 20, 20)
NETWORK_RGB = (250, 170, 150)
FOCAL_RGB = (220, 0, 150)
PROXY_RGB = (235, 170, 0)
FIELD_RGB = (120, 120, 120)
GRID_RGB = (205, 205, 205)
TEXT_RGB = (30, 30, 30)
COLLISION_RGB = (230, 0, 0)
# attention line width (UI points) = ATTENTION_MIN + ATTENTION_WIDTH * weight: a 0.02 weight stays visible
ATTENTION_MIN, ATTENTION_WIDTH = 0.8, 14.0
SHOWN_WEIGHT = 0.005  # weights below this (outside the visual field) get no line and no value
STAR_RADIUS = 0.28  # m: outer radius of a proxy-gaze star
STATIONARY_RING = 0.5  # m: radius of the all-round field of a standing pedestrian
FIELD_ARC_POINTS = 25  # points on a cone's arc (drawn at the view's edge)
BACKGROUND = (248, 248, 248, 255)  # of the 2D views (the colours are chosen for a light one)
PHOTO_OPACITY = 0.55  # the photo is faded so that the tracks stay readable on it
# colours of the models' time series (model i), and of the difference series
MODEL_PALETTE: tuple[tuple[str, tuple[int, int, int]], ...] = (
    ("blue", (30, 100, 230)), ("orange", (235, 120, 20)), ("purple", (150, 60, 200)), ("teal", (0, 150, 150)))


def tint(rgb, amount: float) -> RGBA:
    """``rgb`` moved toward white (amount > 0) or black (amount < 0), opaque."""
    target = 255 if amount > 0 else 0
    return tuple(int(round(c + (target - c) * abs(amount))) for c in rgb) + (255,)


def ped_rgb(ped_ids: np.ndarray) -> np.ndarray:
    """(P, 3) the hue of each pedestrian id."""
    return PALETTE[np.asarray(ped_ids).astype(np.int64) % len(PALETTE)]


def ped_colors(ped_ids: np.ndarray, kind: str) -> np.ndarray:
    """(P, 4) uint8 colours of ``kind`` for these pedestrians (their hue, tinted per kind)."""
    rgb = ped_rgb(ped_ids)
    amount = KIND[kind].tint
    target = 255.0 if amount > 0 else 0.0
    out = np.round(rgb + (target - rgb) * abs(amount))
    return np.concatenate([out, np.full((len(out), 1), 255.0)], 1).astype(np.uint8)


def ui(radius: float) -> float:
    """A radius in UI points (Rerun reads negative radii as screen-space): widths stay the same whatever
    a window's zoom."""
    return -abs(radius)


def series_color(model_index: int, mean: bool) -> RGBA:
    """Time-series colour of a model's best-of-K series (its colour) or mean-prediction series (lighter)."""
    if not 0 <= model_index < len(MODEL_PALETTE):
        raise ValueError(f"at most {len(MODEL_PALETTE)} models per recording")
    return tint(MODEL_PALETTE[model_index][1], 0.45 if mean else 0.0)


def annotation_context() -> rr.AnnotationContext:
    """The one annotation context of a recording: class id -> name (and the fixed colours)."""
    fixed = {ATTENTION.id: ATTENTION_RGB, NETWORK.id: NETWORK_RGB, FOCAL.id: FOCAL_RGB, PROXY.id: PROXY_RGB,
             FIELD.id: FIELD_RGB, GRID.id: GRID_RGB, SCALE.id: TEXT_RGB, READOUT.id: TEXT_RGB, LABEL.id: TEXT_RGB,
             COLLISION.id: COLLISION_RGB}
    kinds = list(KIND.values()) + [ATTENTION, NETWORK, FOCAL, PROXY, FIELD, LABEL, GRID, SCALE, READOUT, COLLISION]
    return rr.AnnotationContext([rr.ClassDescription(info=rr.AnnotationInfo(
        id=k.id, label=k.label, color=fixed.get(k.id, (90, 90, 90)))) for k in kinds])
