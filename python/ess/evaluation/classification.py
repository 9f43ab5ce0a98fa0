"""Shifted-object detection in x-y (§3.6.2, Tables 3.2, 4.1, 4.2, 4.7).

An object is *detected* as shifted when its estimated |dx| or |dy| exceeds the threshold (the
thesis uses one value for both coordinates) and is *truly* shifted when its real |dx| or |dy|
exceeds the border (§4.3.3: a N(0, σ) shift can be too small to see; border 0 counts every
real shift). Objects that could not be evaluated (too few points) are left out of the matrix
and counted apart: they have no estimate, so calling them either way would invent one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TRUE_SHIFT_EPS = 1e-6  # m: below this a "shift" is the float rounding of objects.csv


@dataclass(frozen=True)
class Confusion:
    tn: int
    fp: int
    fn: int
    tp: int
    not_evaluable: int = 0

    @property
    def accuracy(self) -> float:
        n = self.tn + self.fp + self.fn + self.tp
        return (self.tp + self.tn) / n if n else math.nan

    @property
    def sensitivity(self) -> float:
        """TP / (TP + FN), the thesis' formula (the recall of shifted objects)."""
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else math.nan

    @property
    def precision(self) -> float:
        """TP / (TP + FP): the thesis' prose ("out of all classified positive cases")."""
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else math.nan

    def as_dict(self) -> dict:
        return {"tn": self.tn, "fp": self.fp, "fn": self.fn, "tp": self.tp,
                "not_evaluable": self.not_evaluable, "accuracy": self.accuracy,
                "sensitivity": self.sensitivity, "precision": self.precision}


def detected(estimated_xy: np.ndarray, threshold: float) -> np.ndarray:
    """(K,) bool: the estimate says shifted (NaN estimates say nothing: False)."""
    with np.errstate(invalid="ignore"):
        return np.nan_to_num(np.abs(estimated_xy), nan=0.0).max(axis=1) > threshold


def truly_shifted(true_xy: np.ndarray, border: float = 0.0) -> np.ndarray:
    return np.abs(true_xy).max(axis=1) > max(border, TRUE_SHIFT_EPS)


def confusion(estimated_xy: np.ndarray, true_xy: np.ndarray, evaluable: np.ndarray,
              threshold: float, border: float = 0.0) -> Confusion:
    """The matrix over the evaluable objects at one threshold and border."""
    pred, real = detected(estimated_xy, threshold), truly_shifted(true_xy, border)
    ok = np.asarray(evaluable, bool)
    p, r = pred[ok], real[ok]
    return Confusion(tn=int(np.sum(~p & ~r)), fp=int(np.sum(p & ~r)), fn=int(np.sum(~p & r)),
                     tp=int(np.sum(p & r)), not_evaluable=int(np.sum(~ok)))


def confusion_table(estimated_xy, true_xy, evaluable, thresholds, borders) -> dict:
    """{border label: {threshold label: Confusion}}; border 'none' counts every real shift."""
    out = {}
    for border in [0.0, *borders]:
        label = "none" if border == 0.0 else f"{border:g}"
        out[label] = {f"{t:g}": confusion(estimated_xy, true_xy, evaluable, t, border)
                      for t in thresholds}
    return out
