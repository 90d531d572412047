"""Calibration of Stage 1's P(together), so that a probability means what it says and a threshold carries
over between cameras: a monotone map fitted on held-out (out-of-fold or val) predictions and stored in the
checkpoint as plain numbers.

- ``platt``: ``sigmoid(a * logit(p) + b)`` (two numbers; also undoes the prior shift of class-balanced
  training, which a temperature alone cannot);
- ``temperature``: ``sigmoid(logit(p) / T)``;
- ``isotonic``: a non-decreasing step function through fitted breakpoints (linear between them);
- ``none``: the model's own probability.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

METHODS = ("none", "platt", "temperature", "isotonic")
EPS = 1e-6


def logit(p: np.ndarray) -> np.ndarray:
    p = np.clip(np.asarray(p, dtype=np.float64), EPS, 1 - EPS)
    return np.log(p) - np.log1p(-p)


LOGIT_LO, LOGIT_HI = float(logit(EPS)), float(logit(1 - EPS))


@dataclass
class Calibration:
    method: str = "none"
    a: float = 1.0
    b: float = 0.0
    knots_x: list[float] = field(default_factory=list)
    knots_y: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"calibration.method={self.method!r}: expected one of {METHODS}")
        if not all(np.isfinite([self.a, self.b])):
            raise ValueError(f"calibration: a={self.a!r}, b={self.b!r} must be finite numbers")
        if self.method == "isotonic" and not (
                len(self.knots_x) == len(self.knots_y) >= 1 and np.all(np.diff(self.knots_x) >= 0)
                and np.all(np.isfinite(self.knots_x)) and np.all(np.isfinite(self.knots_y))):
            raise ValueError("calibration.method=isotonic needs knots_x (non-decreasing) and knots_y of one length, "
                             f"finite, got {len(self.knots_x)} and {len(self.knots_y)}")

    def __call__(self, prob) -> np.ndarray:
        p = np.asarray(prob, dtype=np.float64)
        if self.method == "none" or p.size == 0:
            return p
        if self.method == "isotonic":
            return np.interp(p, self.knots_x, self.knots_y)
        return 1.0 / (1.0 + np.exp(-(self.a * logit(p) + self.b)))

    def from_logits(self, logits) -> np.ndarray:
        """The same map applied to the network's log-odds of P(together) instead of the probability: equal to
        ``self(sigmoid(logits))`` up to float rounding, without the probability's round trip (the hot path of
        a crowd: Pipeline.stage1_probabilities)."""
        z = np.asarray(logits, dtype=np.float64)
        if self.method in ("none", "isotonic"):
            p = 1.0 / (1.0 + np.exp(-np.clip(z, -500.0, 500.0)))  # exact in float64, and no overflow
            return p if self.method == "none" or p.size == 0 else np.interp(p, self.knots_x, self.knots_y)
        z = np.clip(z, LOGIT_LO, LOGIT_HI)  # where logit() clips the probability
        return 1.0 / (1.0 + np.exp(-(self.a * z + self.b)))

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict | None) -> Calibration:
        """The map a checkpoint stored; one whose numbers are missing is a ValueError (a platt map without its a
        and b would be the identity, silently)."""
        d = dict(d or {})
        needed = {"platt": ("a", "b"), "temperature": ("a", "b"), "isotonic": ("knots_x", "knots_y")}
        missing = [k for k in needed.get(str(d.get("method", "none")), ()) if k not in d]
        if missing:
            raise ValueError(f"calibration.method={d['method']} without its {' and '.join(missing)}")
        return cls(**d)
