"""NEAT genomes (``best/neat_genome.json``) to ONNX: the network neat-python builds, one step.

``genome_to_onnx(data)`` exports what ``neat.nn.FeedForwardNetwork.create`` makes of the
genome, or with ``recurrent=True`` what ``neat.nn.RecurrentNetwork.create`` makes (for a genome
evolved with ``feed_forward = False``), so the model computes what neat-python computes.
``python -m eant2.export`` finds this through ``FORMAT``'s exporter (``baselines.neat.load``),
so ``eant2`` imports nothing from here. What each network's model holds, and which functions
are exported: ``genome_to_onnx``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import neat
import numpy as np

from baselines.neat.config import neat_config
from baselines.neat.load import genome_from_dict
from eant2.onnx_export import Graph

__all__ = ["ACTIVATIONS", "AGGREGATIONS", "genome_to_onnx"]


def _clip(g: Graph, z: str, low: float, high: float) -> str:
    return g.op("Clip", z, g.constant(low), g.constant(high))


def _scaled(g: Graph, z: str, factor: float) -> str:
    return g.op("Mul", z, g.constant(factor))


def _negative_part(g: Graph, z: str, negative: str) -> str:
    """``z`` where ``z > 0``, else ``negative``."""
    return g.op("Where", g.op("Greater", z, g.constant(0.0)), z, negative)


def _expm1_of_min0(g: Graph, z: str) -> str:
    return g.op("Sub", g.op("Exp", g.op("Min", z, g.constant(0.0))), g.constant(1.0))


_SELU_LAMBDA = 1.0507009873554804934193349852946
_SELU_ALPHA = 1.6732632423543772848170429916717

#: neat-python's activations (neat/activations.py) as ONNX nodes on a value ``z``.
ACTIVATIONS: dict[str, Callable[[Graph, str], str]] = {
    "sigmoid": lambda g, z: g.op("Sigmoid", _clip(g, _scaled(g, z, 5.0), -60.0, 60.0)),
    "tanh": lambda g, z: g.op("Tanh", _clip(g, _scaled(g, z, 2.5), -60.0, 60.0)),
    "sin": lambda g, z: g.op("Sin", _clip(g, _scaled(g, z, 5.0), -60.0, 60.0)),
    "gauss": lambda g, z: g.op("Exp", _scaled(g, g.op("Mul", *[_clip(g, z, -3.4, 3.4)] * 2), -5.0)),
    "relu": lambda g, z: _negative_part(g, z, g.constant(0.0)),
    "elu": lambda g, z: _negative_part(g, z, _expm1_of_min0(g, z)),
    "lelu": lambda g, z: _negative_part(g, z, _scaled(g, z, 0.005)),
    "selu": lambda g, z: _scaled(
        g, _negative_part(g, z, _scaled(g, _expm1_of_min0(g, z), _SELU_ALPHA)), _SELU_LAMBDA
    ),
    "softplus": lambda g, z: _scaled(
        g,
        g.op(
            "Log",
            g.op("Add", g.constant(1.0), g.op("Exp", _clip(g, _scaled(g, z, 5.0), -60.0, 60.0))),
        ),
        0.2,
    ),
    "identity": lambda g, z: z,
    "clamped": lambda g, z: _clip(g, z, -1.0, 1.0),
    "inv": lambda g, z: g.op(
        "Where",
        g.op("Equal", z, g.constant(0.0)),
        g.constant(0.0),
        g.op("Div", g.constant(1.0), z),
    ),
    "log": lambda g, z: g.op("Log", g.op("Max", z, g.constant(1e-7))),
    "exp": lambda g, z: g.op("Exp", _clip(g, z, -60.0, 60.0)),
    "abs": lambda g, z: g.op("Abs", z),
    "hat": lambda g, z: g.op("Max", g.constant(0.0), g.op("Sub", g.constant(1.0), g.op("Abs", z))),
    "square": lambda g, z: g.op("Mul", z, z),
    "cube": lambda g, z: g.op("Mul", g.op("Mul", z, z), z),
}

#: Exported aggregations: the ONNX reduction over the weighted terms and its empty value.
AGGREGATIONS: dict[str, tuple[str, float]] = {
    "sum": ("ReduceSum", 0.0),
    "product": ("ReduceProd", 1.0),
    "max": ("ReduceMax", 0.0),
    "min": ("ReduceMin", 0.0),
    "mean": ("ReduceMean", 0.0),
}


def _invalid(what: str) -> ValueError:
    return ValueError(f"NEAT genome cannot be exported to ONNX: {what}")


def genome_to_onnx(data: Mapping[str, Any], dtype: str = "float64", recurrent: bool = False) -> Any:
    """The ONNX model of one step of the NEAT genome JSON ``data``.

    Feed-forward: neat-python's node evaluations, the required nodes in layer order, each
    ``act(bias + response * agg(w * source))``, and 0 for an unreachable output. With
    ``recurrent=True`` every link reads its source's value of the previous step (inputs: this
    step's), so the state is the values of the evaluated nodes: input ``state (N, S)`` and
    output ``state_out (N, S)`` in the model's metadata order ``state_nodes``, zeros at an
    episode's start. neat-python's functions are transcribed as in
    ``baselines.neat.functions`` (e.g. sigmoid of ``5 z`` clamped, tanh of ``2.5 z``);
    aggregations ``sum``, ``product``, ``max``, ``min`` and ``mean`` are exported (``maxabs``
    and ``median`` are refused with one line).
    """
    genome, params = genome_from_dict(data)
    config = neat_config(params)
    network_class = neat.nn.RecurrentNetwork if recurrent else neat.nn.FeedForwardNetwork
    try:
        network = network_class.create(genome, config)
    except (KeyError, ValueError, RecursionError) as error:
        raise _invalid(f"the network cannot be built: {error}") from None
    g = Graph(dtype)
    n_in, n_out = len(network.input_nodes), len(network.output_nodes)
    column = {key: c for c, key in enumerate(network.input_nodes)}
    state_nodes = [node for node, *_ in network.node_evals] if recurrent else []
    state_column = {key: c for c, key in enumerate(state_nodes)}
    values: dict[int, str] = {}

    def source(key: int) -> tuple[str, int] | None:
        """The tensor and column a link reads (None: a node that is never evaluated: 0)."""
        if key in column:
            return "inputs", column[key]
        if recurrent:
            return ("state", state_column[key]) if key in state_column else None
        return (values[key], 0) if key in values else None

    for node, _, _, bias, response, links in network.node_evals:
        gene = genome.nodes[node]
        if gene.aggregation not in AGGREGATIONS or gene.activation not in ACTIVATIONS:
            raise _invalid(
                f"node {node} has aggregation {gene.aggregation!r}, activation "
                f"{gene.activation!r}; exported: aggregations {', '.join(AGGREGATIONS)}"
            )
        reduce, empty = AGGREGATIONS[gene.aggregation]
        read: list[tuple[tuple[str, int], float]] = []
        for i, w in links:
            where = source(i)
            if where is not None:
                read.append((where, w))
            elif gene.aggregation != "sum":  # a term 0 * w counts (a product, a max, ...)
                read.append((("zero", 0), w))
        if read:
            terms = g.op("Concat", *[_column(g, s, values) for s, _ in read], axis=1)
            weighted = g.op("Mul", terms, g.constant(np.array([[w for _, w in read]])))
            if reduce == "ReduceSum":  # its axes are an input (opset 13), the others' attributes
                total = g.op("ReduceSum", weighted, g.constant_int([1]), keepdims=1)
            else:
                total = g.op(reduce, weighted, axes=[1], keepdims=1)
        else:
            total = g.op("MatMul", "inputs", g.constant(np.full((n_in, 1), 0.0)))
            total = g.op("Add", total, g.constant(empty))
        pre = g.op("Add", g.constant(bias), g.op("Mul", g.constant(response), total))
        values[node] = ACTIVATIONS[gene.activation](g, pre)

    zero = g.op("MatMul", "inputs", g.constant(np.zeros((n_in, 1))))
    outputs = g.op("Concat", *[values.get(k, zero) for k in network.output_nodes], axis=1)
    inputs, results = [("inputs", n_in)], [("outputs", outputs, n_out)]
    if state_nodes:
        inputs.append(("state", len(state_nodes)))
        state_out = g.op("Concat", *[values[k] for k in state_nodes], axis=1)
        results.append(("state_out", state_out, len(state_nodes)))
    metadata = {
        "format": "NEAT genome",
        "network": "RecurrentNetwork" if recurrent else "FeedForwardNetwork",
        "n_inputs": str(n_in),
        "n_outputs": str(n_out),
        "state_nodes": ",".join(map(str, state_nodes)),
    }
    doc = "One step of a neat-python network (docs/export.md)."
    return g.model(inputs, results, doc, metadata)


def _column(g: Graph, where: tuple[str, int], values: dict[int, str]) -> str:
    """Column ``(N, 1)`` of a source: an input's or the state's, a node value, or zeros."""
    tensor, c = where
    if tensor == "zero":
        return g.op("Mul", g.op("Gather", "inputs", g.constant_int([0]), axis=1), g.constant(0.0))
    if tensor in ("inputs", "state"):
        return g.op("Gather", tensor, g.constant_int([c]), axis=1)
    return tensor
