"""Vectorised evaluation of neat-python feed-forward genomes on all tasks at once.

neat-python's ``FeedForwardNetwork.activate`` evaluates one input row at a time in Python; one
fitness evaluation of the visual-servoing benchmark (1023 tasks) costs milliseconds that way
(DESIGN.md, "NEAT baseline"). Here a genome is compiled once per *structure* into a ``Plan``
that mirrors ``FeedForwardNetwork.create`` step by step - the same enabled connections, the same
``neat.graphs.feed_forward_layers`` node order and required-node pruning, the same links per node
(connection order included), activation, aggregation, bias and response - and is then evaluated
with numpy on all rows of ``X`` at once. Genomes that share a structure (most of a NEAT
population: structural mutation is rare) are evaluated together as one batch of weight vectors.

Activations and aggregations are numpy transcriptions of ``neat.activations`` and
``neat.aggregations`` (same clamps and slopes, e.g. tanh(2.5 z), same value for an empty input).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from neat.graphs import feed_forward_layers
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
StructureKey = tuple[tuple[tuple[int, int], ...], tuple[tuple[int, str, str], ...]]

_SELU_LAMBDA = 1.0507009873554804934193349852946
_SELU_ALPHA = 1.6732632423543772848170429916717


def _inv(z: FloatArray) -> FloatArray:
    out = np.zeros_like(z)  # neat-python: 1/0 -> 0.0
    return np.divide(1.0, z, out=out, where=z != 0.0)


#: neat-python's activation functions (neat/activations.py), elementwise on arrays.
ACTIVATIONS: dict[str, Callable[[FloatArray], FloatArray]] = {
    "sigmoid": lambda z: 1.0 / (1.0 + np.exp(-np.clip(5.0 * z, -60.0, 60.0))),
    "tanh": lambda z: np.tanh(np.clip(2.5 * z, -60.0, 60.0)),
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


@dataclasses.dataclass(frozen=True)
class NodeEval:
    """The links of one node whose aggregation is not a sum (evaluated term by term).

    ``input_columns``/``input_links``: column of ``X`` and position in the weight vector of each
    link from an input pin; ``node_sources``/``node_links``: the same for links from nodes of
    earlier layers (columns of the node values). ``order`` puts the concatenation
    inputs-then-nodes back into neat-python's link order (``median`` and friends care).
    """

    input_columns: IntArray
    input_links: IntArray
    node_sources: IntArray
    node_links: IntArray
    order: IntArray
    aggregation: str

    def aggregate(self, weights: FloatArray, values: FloatArray, X: FloatArray) -> FloatArray:
        """The aggregated input ``(G, N)`` of this node for ``G`` weight vectors."""
        reduce, empty = AGGREGATIONS[self.aggregation]
        if self.order.size == 0:
            return np.full((weights.shape[0], X.shape[0]), empty)
        from_inputs = X[None, :, self.input_columns] * weights[:, None, self.input_links]
        from_nodes = values[:, :, self.node_sources] * weights[:, None, self.node_links]
        terms = np.concatenate([from_inputs, from_nodes], axis=-1)
        return reduce(terms[:, :, self.order])


@dataclasses.dataclass(frozen=True)
class Layer:
    """One layer of ``feed_forward_layers``: its nodes are columns ``start:stop`` of the values.

    Summing nodes use dense weight matrices scattered from the weight vector: link
    ``input_links[i]`` runs from input ``input_rows[i]`` to layer column ``input_cols[i]``;
    ``node_rows`` are columns of earlier nodes. ``activations``: each activation function with
    the layer columns that use it; ``others``: non-sum nodes with their layer column.
    """

    start: int
    stop: int
    input_rows: IntArray
    input_cols: IntArray
    input_links: IntArray
    node_rows: IntArray
    node_cols: IntArray
    node_links: IntArray
    activations: tuple[tuple[str, IntArray], ...]
    others: tuple[tuple[int, NodeEval], ...]

    def forward(
        self,
        weights: FloatArray,
        affine: tuple[FloatArray, FloatArray] | None,
        values: FloatArray,
        X: FloatArray,
    ) -> None:
        """Fill ``values[:, :, start:stop]`` (``values (G, N, n_nodes)``) for this layer."""
        G, width = weights.shape[0], self.stop - self.start
        W_in = np.zeros((G, X.shape[1], width))
        W_in[:, self.input_rows, self.input_cols] = weights[:, self.input_links]
        s = X @ W_in  # (G, N, width)
        if self.node_links.size:
            W_nodes = np.zeros((G, self.start, width))
            W_nodes[:, self.node_rows, self.node_cols] = weights[:, self.node_links]
            s += values[:, :, : self.start] @ W_nodes
        for column, node in self.others:
            s[:, :, column] = node.aggregate(weights, values, X)
        if affine is not None:  # bias + response * s, skipped when it is 0 + 1 * s exactly
            bias, response = affine
            block = slice(self.start, self.stop)
            s = bias[:, None, block] + response[:, None, block] * s
        if len(self.activations) == 1:
            values[:, :, self.start : self.stop] = ACTIVATIONS[self.activations[0][0]](s)
        else:
            for name, columns in self.activations:
                values[:, :, self.start + columns] = ACTIVATIONS[name](s[:, :, columns])


@dataclasses.dataclass(frozen=True)
class Plan:
    """A compiled structure: ``FeedForwardNetwork.node_evals`` as layers of numpy operations.

    ``node_keys``: evaluated nodes in neat-python's order (layer by layer); ``outputs[j]``: the
    position in ``node_keys`` of output ``j`` (-1: never evaluated, ``activate`` returns 0.0).
    """

    n_links: int
    node_keys: tuple[int, ...]
    layers: tuple[Layer, ...]
    outputs: tuple[int, ...]

    def forward(
        self, weights: FloatArray, bias: FloatArray, response: FloatArray, X: FloatArray
    ) -> FloatArray:
        """Outputs ``(G, N, n_outputs)`` of ``G`` genomes of this structure on ``X (N, n_in)``.

        ``weights (G, n_links)``: enabled connection weights in genome order; ``bias`` and
        ``response (G, len(node_keys))``: per evaluated node.
        """
        G, N = weights.shape[0], X.shape[0]
        values = np.empty((G, N, len(self.node_keys)))
        trivial = not np.any(bias != 0.0) and not np.any(response != 1.0)
        affine = None if trivial else (bias, response)
        for layer in self.layers:
            layer.forward(weights, affine, values, X)
        if min(self.outputs, default=0) >= 0:
            return values[:, :, list(self.outputs)]
        out = np.zeros((G, N, len(self.outputs)))
        for o, position in enumerate(self.outputs):
            if position >= 0:
                out[:, :, o] = values[:, :, position]
        return out


def structure_key(genome: Any) -> tuple[StructureKey, list[float]]:
    """``(key, weights)``: what a ``Plan`` depends on, and the enabled weights in genome order."""
    links: list[tuple[int, int]] = []
    weights: list[float] = []
    for key, cg in genome.connections.items():
        if cg.enabled:
            links.append(key)
            weights.append(cg.weight)
    nodes = tuple((k, ng.activation, ng.aggregation) for k, ng in genome.nodes.items())
    return (tuple(links), nodes), weights


def _indices(values: list[int]) -> IntArray:
    return np.array(values, dtype=np.intp)


def _columns(triples: list[tuple[int, int, int]]) -> tuple[IntArray, IntArray, IntArray]:
    table = np.array(triples, dtype=np.intp).reshape(len(triples), 3)
    return table[:, 0], table[:, 1], table[:, 2]


@functools.lru_cache(maxsize=1 << 14)
def make_plan(key: StructureKey, input_keys: tuple[int, ...], output_keys: tuple[int, ...]) -> Plan:
    """Compile a structure exactly as ``FeedForwardNetwork.create`` builds its node_evals:
    ``feed_forward_layers`` on the enabled connections, then per node its links (in genome
    order) from inputs and required nodes."""
    links, nodes = key
    functions = {k: (activation, aggregation) for k, activation, aggregation in nodes}
    ff_layers, required = feed_forward_layers(list(input_keys), list(output_keys), list(links))
    required_with_inputs = required | set(input_keys)
    column = {k: i for i, k in enumerate(input_keys)}
    position: dict[int, int] = {}
    layers: list[Layer] = []
    for ff_layer in ff_layers:
        start = len(position)
        dense_inputs: list[tuple[int, int, int]] = []  # (input column, layer column, link)
        dense_nodes: list[tuple[int, int, int]] = []  # (node position, layer column, link)
        by_activation: dict[str, list[int]] = {}
        others: list[tuple[int, NodeEval]] = []
        for col, node in enumerate(ff_layer):
            node_links = [
                (j, i) for j, (i, o) in enumerate(links) if o == node and i in required_with_inputs
            ]
            from_inputs = [(j, i) for j, i in node_links if i in column]
            from_nodes = [(j, i) for j, i in node_links if i not in column]
            activation, aggregation = functions[node]
            by_activation.setdefault(activation, []).append(col)
            if aggregation == "sum":
                dense_inputs += [(column[i], col, j) for j, i in from_inputs]
                dense_nodes += [(position[i], col, j) for j, i in from_nodes]
            else:
                rank = {j: r for r, (j, _) in enumerate(from_inputs + from_nodes)}
                evaluation = NodeEval(
                    input_columns=_indices([column[i] for _, i in from_inputs]),
                    input_links=_indices([j for j, _ in from_inputs]),
                    node_sources=_indices([position[i] for _, i in from_nodes]),
                    node_links=_indices([j for j, _ in from_nodes]),
                    order=_indices([rank[j] for j, _ in node_links]),
                    aggregation=aggregation,
                )
                others.append((col, evaluation))
        for node in ff_layer:
            position[node] = len(position)
        input_rows, input_cols, input_links = _columns(dense_inputs)
        node_rows, node_cols, node_link_ids = _columns(dense_nodes)
        layers.append(
            Layer(
                start=start,
                stop=len(position),
                input_rows=input_rows,
                input_cols=input_cols,
                input_links=input_links,
                node_rows=node_rows,
                node_cols=node_cols,
                node_links=node_link_ids,
                activations=tuple((a, _indices(c)) for a, c in by_activation.items()),
                others=tuple(others),
            )
        )
    return Plan(
        n_links=len(links),
        node_keys=tuple(position),
        layers=tuple(layers),
        outputs=tuple(position.get(k, -1) for k in output_keys),
    )


def _check_inputs(X: FloatArray, n_inputs: int) -> FloatArray:
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] != n_inputs:
        raise ValueError(f"inputs must have shape (N, {n_inputs}), got {X.shape}")
    return X


def evaluate_genomes(genomes: Sequence[Any], genome_config: Any, X: FloatArray) -> FloatArray:
    """Outputs ``(P, N, n_outputs)`` of ``P`` genomes on inputs ``X (N, n_inputs)``.

    Row ``p`` equals ``FeedForwardNetwork.create(genomes[p], config).activate`` applied to each
    row of ``X``; genomes sharing a structure are evaluated as one batch.
    """
    input_keys = tuple(genome_config.input_keys)
    output_keys = tuple(genome_config.output_keys)
    X = _check_inputs(X, len(input_keys))
    groups: dict[StructureKey, tuple[list[int], list[list[float]]]] = {}
    for p, genome in enumerate(genomes):
        key, weights = structure_key(genome)
        members, rows = groups.setdefault(key, ([], []))
        members.append(p)
        rows.append(weights)
    out = np.empty((len(genomes), X.shape[0], len(output_keys)))
    for key, (members, rows) in groups.items():
        plan = make_plan(key, input_keys, output_keys)
        W = np.array(rows, dtype=np.float64).reshape(len(members), plan.n_links)
        node_genes = [[genomes[p].nodes[k] for k in plan.node_keys] for p in members]
        bias = np.array([[ng.bias for ng in row] for row in node_genes], dtype=np.float64)
        response = np.array([[ng.response for ng in row] for row in node_genes], dtype=np.float64)
        shape = (len(members), len(plan.node_keys))
        out[members] = plan.forward(W, bias.reshape(shape), response.reshape(shape), X)
    return out


def compile_genome(genome: Any, config: Any) -> Callable[[FloatArray], FloatArray]:
    """The genome's network as a function ``X (N, n_inputs) -> (N, n_outputs)``.

    Equals ``neat.nn.FeedForwardNetwork.create(genome, config).activate`` row by row; like
    ``create``, it takes a snapshot of the genome (later mutation of ``genome`` has no effect).
    """
    genome_config = config.genome_config
    snapshot = copy.deepcopy(genome)

    def network(X: FloatArray) -> FloatArray:
        return evaluate_genomes([snapshot], genome_config, X)[0]

    return network
