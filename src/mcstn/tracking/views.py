"""Symmetric views of a network step (design §3.10): the same step also seen half a turn
about the reference box's vertical axis and/or mirrored (design §1.2), each answer turned back
into the step's own frame, and the answers that agree with the step's own averaged.

A network trained on one kind of car may read a car's front and back, or its left and right,
by shapes of that kind; on another sensor's cars that reading can pull the box along the car.
The views ask the same question with the car turned round: a pull that turns with the car
cancels in the mean, while the answer itself, which turns with the car, does not.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from mcstn.config import TrackerConfig
from mcstn.geometry.boxes import normalize_angle
from mcstn.geometry.symmetry import VIEWS, view_offsets, view_points
from mcstn.tracking.state import StepInputs

View = tuple[bool, bool]  # (half_turn, mirror)


def configured_views(tracker: TrackerConfig) -> list[View]:
    """The views ``tracker.views`` asks for, the step's own first; only it with the section
    off or ``network_only``."""
    cfg = tracker.views
    if tracker.network_only or not cfg.enabled:
        return [VIEWS["identity"]]
    views = [VIEWS["identity"]]
    if cfg.half_turn:
        views.append(VIEWS["half_turn"])
    if cfg.mirror:
        views.append(VIEWS["mirror"])
    if cfg.half_turn and cfg.mirror:
        views.append(VIEWS["half_turn_mirror"])
    return views


def viewed_inputs(inputs: list[StepInputs], views: list[View]) -> list[StepInputs]:
    """The K x B inputs of K views of B steps, view by view (view k: rows k*B .. k*B+B-1)."""
    return [
        replace(
            step,
            template=view_points(step.template, *view),
            search=view_points(step.search, *view),
        )
        for view in views
        for step in inputs
    ]


def turned_back(offsets: np.ndarray, views: list[View]) -> np.ndarray:
    """``offsets`` (K*B, 4) of :func:`viewed_inputs`' rows, each in its view's frame -> (K, B, 4)
    in the steps' own frames."""
    b = len(offsets) // len(views)
    return np.stack(
        [view_offsets(offsets[i * b : (i + 1) * b], *view) for i, view in enumerate(views)]
    )


def agreeing(back: np.ndarray, agree_m: float) -> np.ndarray:
    """(K, B) bool: the views of :func:`turned_back` whose BEV centre lies within ``agree_m``
    metres of the step's own view's (row 0, always True)."""
    return np.linalg.norm(back[:, :, :2] - back[0][None, :, :2], axis=2) <= agree_m


def combine_views(
    offsets: np.ndarray, scores: np.ndarray, views: list[View], agree_m: float
) -> tuple[np.ndarray, np.ndarray]:
    """``offsets`` (K*B, 4) (dx, dy, dz m, dyaw rad; each in its view's frame) and ``scores``
    (K*B,) of :func:`viewed_inputs`' rows -> (B, 4) offsets in the steps' own frames and (B,)
    scores. Each step's answer is the mean of its views whose centre lies within ``agree_m``
    metres (BEV) of its own view's (so a view that found another peak is left out); yaw is a
    circular mean. The score is the step's own view's, so the lost threshold keeps its meaning."""
    back = turned_back(offsets, views)  # (K, B, 4) in the steps' frames
    return mean_of_agreeing(back, agreeing(back, agree_m)), scores[: back.shape[1]]


def mean_of_agreeing(back: np.ndarray, near: np.ndarray) -> np.ndarray:
    """(B, 4): each step's mean of its views of :func:`turned_back` that :func:`agreeing` keeps
    (``near`` (K, B)); yaw a circular mean."""
    weight = near.astype(np.float64)
    weight /= weight.sum(axis=0, keepdims=True)  # the own view is always near
    mean = np.einsum("kb,kbd->bd", weight, back[:, :, :3])
    yaw = np.arctan2(
        np.einsum("kb,kb->b", weight, np.sin(back[:, :, 3])),
        np.einsum("kb,kb->b", weight, np.cos(back[:, :, 3])),
    )
    return np.concatenate([mean, normalize_angle(yaw)[:, None]], axis=1)
