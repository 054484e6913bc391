"""Colours, class names and sizes of the dashboard, defined once and used by every view.

Every drawn entity refers to a class id of ``annotation_context()`` (logged once, static, at the
root); the time series take their colours from the same table through ``color_of``.
"""
from __future__ import annotations

from dataclasses import dataclass

import rerun as rr

RGBA = tuple[int, int, int, int]


@dataclass(frozen=True)
class Style:
    """One class: id, name shown in the viewer, colour (RGBA)."""

    id: int
    label: str
    color: RGBA


# data shared by every model
OBSERVED = Style(1, "observed (8 steps)", (40, 40, 40, 255))
GROUND_TRUTH = Style(2, "ground truth (12 steps)", (0, 150, 60, 255))
PEDESTRIAN = Style(3, "pedestrian", (20, 20, 20, 255))
VELOCITY = Style(4, "velocity (1 s)", (120, 60, 170, 255))

# per model: samples, mean, attention, visual field; model i uses MODEL_BASE + MODEL_STRIDE * i + offset
MODEL_BASE, MODEL_STRIDE = 100, 10
SAMPLES, MEAN, ATTENTION, FOCAL, VISUAL_FIELD, VISUAL_FIELD_FILL = range(6)
MODEL_PALETTE: tuple[tuple[str, tuple[int, int, int]], ...] = (
    ("blue", (30, 100, 230)),
    ("orange", (235, 120, 20)),
    ("purple", (150, 60, 200)),
    ("teal", (0, 150, 150)),
)
# the viewer does not blend translucent lines (alpha only darkens them): "light" is a tint toward white
TINT = {SAMPLES: 0.55, MEAN: -0.35, ATTENTION: 0.0, FOCAL: 0.0, VISUAL_FIELD: 0.35, VISUAL_FIELD_FILL: 0.86}
NAMES = {SAMPLES: "samples", MEAN: "mean (z = mu_z)", ATTENTION: "attention weight", FOCAL: "focal pedestrian",
         VISUAL_FIELD: "visual field", VISUAL_FIELD_FILL: "visual field (fill)"}
ATTENTION_COLOR = (220, 30, 30)  # circles are red for every model; the view tells the models apart
FOCAL_COLOR = (220, 0, 150)
# sizes in metres
ATTENTION_RADIUS = 1.0  # circle radius (m) of an attention weight of 1 (radius = weight x this)
FIELD_RADIUS = 1.5  # length (m) of a visual-field cone
FIELD_ARC_POINTS = 25  # points on a cone's arc
FIELD_RINGS = 5  # concentric arcs (stroke width R / rings) that fill a cone without overlapping
FIELD_RING_POINTS = 13
RADIUS = {"observed": 0.045, "ground_truth": 0.045, "samples": 0.018, "mean": 0.035, "pedestrian": 0.12,
          "velocity": 0.03, "attention": 0.025, "value": 0.01, "focal": 0.18, "visual_field": 0.015,
          "visual_field_fill": FIELD_RADIUS / FIELD_RINGS / 2}
# draw order (higher on top): fills under the fan, the fan under tracks and labels
DRAW_ORDER = {"visual_field_fill": 0.0, "visual_field": 1.0, "samples": 2.0, "observed": 3.0, "ground_truth": 4.0,
              "mean": 5.0, "velocity": 6.0, "attention": 7.0, "value": 7.5, "pedestrian": 8.0, "focal": 9.0}
BACKGROUND = (248, 248, 248, 255)  # of the 2D views (the colours above are chosen for a light one)


def model_class(model_index: int, kind: int) -> int:
    """Class id of ``kind`` (SAMPLES, MEAN, ...) for the ``model_index``-th model of a recording."""
    if not 0 <= model_index < len(MODEL_PALETTE):
        raise ValueError(f"at most {len(MODEL_PALETTE)} models per recording")
    return MODEL_BASE + MODEL_STRIDE * model_index + kind


def tint(rgb: tuple[int, int, int], amount: float) -> RGBA:
    """``rgb`` moved toward white (amount > 0) or black (amount < 0), opaque."""
    target = 255 if amount > 0 else 0
    return (*(round(c + (target - c) * abs(amount)) for c in rgb), 255)


def _model_styles(model_index: int, model_label: str) -> list[Style]:
    _, rgb = MODEL_PALETTE[model_index]
    styles = []
    for kind, name in NAMES.items():
        base = ATTENTION_COLOR if kind == ATTENTION else FOCAL_COLOR if kind == FOCAL else rgb
        styles.append(Style(model_class(model_index, kind), f"{model_label}: {name}", tint(base, TINT[kind])))
    return styles


def all_styles(model_labels: list[str]) -> list[Style]:
    """Every class of a recording with these models, in class-id order."""
    styles = [OBSERVED, GROUND_TRUTH, PEDESTRIAN, VELOCITY]
    for i, label in enumerate(model_labels):
        styles += _model_styles(i, label)
    return styles


def series_color(model_index: int, mean: bool) -> RGBA:
    """Time-series colour of a model's best-of-K series (its colour) or mean-prediction series (lighter)."""
    _, rgb = MODEL_PALETTE[model_index]
    return tint(rgb, 0.45 if mean else 0.0)


def annotation_context(model_labels: list[str]) -> rr.AnnotationContext:
    """The one annotation context of a recording: class id -> name and colour."""
    return rr.AnnotationContext([rr.ClassDescription(info=rr.AnnotationInfo(id=s.id, label=s.label, color=s.color))
                                 for s in all_styles(model_labels)])
