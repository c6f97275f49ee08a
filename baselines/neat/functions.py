"""neat-python's activation and aggregation functions, transcribed to numpy arrays.

The same formulas, clamps and slopes as ``neat/activations.py`` (e.g. sigmoid(5 z), tanh(2.5 z))
and ``neat/aggregations.py`` (the same value for a node without inputs), so that the vectorised
evaluator (``baselines.neat.plan``) equals ``neat.nn.FeedForwardNetwork.activate``; the tests
check every entry against neat-python's own function.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

_SELU_LAMBDA = 1.0507009873554804934193349852946
_SELU_ALPHA = 1.6732632423543772848170429916717


def _inv(z: FloatArray) -> FloatArray:
    out = np.zeros_like(z)  # neat-python: 1/0 -> 0.0
    return np.divide(1.0, z, out=out, where=z != 0.0)


#: neat-python's activation functions (neat/activations.py), elementwise on arrays.
ACTIVATIONS: dict[str, Callable[[FloatArray], FloatArray]] = {
    "sigmoid": lambda z: 1.0 / (1.0 + np.exp(-np.clip(5.0 * z, -60.0, 60.0))),
    # neat-python clamps 2.5 z to [-60, 60] first; tanh is exactly +-1.0 beyond |x| ~ 19.1
    # already, so for finite z the clamp changes nothing (``plan`` evaluates it in place).
    "tanh": lambda z: np.tanh(2.5 * z),
    "sin": lambda z: np.sin(np.clip(5.0 * z, -60.0, 60.0)),
    "gauss": lambda z: np.exp(-5.0 * np.clip(z, -3.4, 3.4) ** 2),
    "relu": lambda z: np.where(z > 0.0, z, 0.0),
    "elu": lambda z: np.where(z > 0.0, z, np.exp(np.minimum(z, 0.0)) - 1.0),
    "lelu": lambda z: np.where(z > 0.0, z, 0.005 * z),
    "selu": lambda z: np.where(
        z > 0.0, _SELU_LAMBDA * z, _SELU_LAMBDA * _SELU_ALPHA * (np.exp(np.minimum(z, 0.0)) - 1.0)
    ),
    "softplus": lambda z: 0.2 * np.log(1.0 + np.exp(np.clip(5.0 * z, -60.0, 60.0))),
    "identity": lambda z: z,
    "clamped": lambda z: np.clip(z, -1.0, 1.0),
    "inv": _inv,
    "log": lambda z: np.log(np.maximum(z, 1e-7)),
    "exp": lambda z: np.exp(np.clip(z, -60.0, 60.0)),
    "abs": np.abs,
    "hat": lambda z: np.maximum(0.0, 1.0 - np.abs(z)),
    "square": lambda z: z**2,
    "cube": lambda z: z**3,
}


def _maxabs(terms: FloatArray) -> FloatArray:
    first = np.argmax(np.abs(terms), axis=-1)[..., None]  # first of the largest, as max(key=abs)
    return np.take_along_axis(terms, first, axis=-1)[..., 0]


#: neat-python's aggregation functions (neat/aggregations.py) over the last axis, and the value
#: each gives for a node without inputs.
AGGREGATIONS: dict[str, tuple[Callable[[FloatArray], FloatArray], float]] = {
    "sum": (lambda t: np.sum(t, axis=-1), 0.0),
    "product": (lambda t: np.prod(t, axis=-1), 1.0),
    "max": (lambda t: np.max(t, axis=-1), 0.0),
    "min": (lambda t: np.min(t, axis=-1), 0.0),
    "maxabs": (_maxabs, 0.0),
    "median": (lambda t: np.median(t, axis=-1), 0.0),
    "mean": (lambda t: np.mean(t, axis=-1), 0.0),
}
