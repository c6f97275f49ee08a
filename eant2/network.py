"""Evaluating linear genomes: the paper's stack interpreter and a compiled, batched evaluator.

Siebel, Krause & Sommer (DAGM 2007), Sec. 2.2: a linear genome "can be evaluated, without
decoding, similar to the way mathematical expressions in postfix notation are evaluated".
DESIGN.md, "Common Genetic Encoding": two evaluators kept equal by tests.

- ``reference_forward`` / ``reference_sequence``: that stack interpreter, read back to front,
  one genome at a time, each stack entry a vector over the samples. Written for clarity.
- ``compile(genome) -> Network``: built once per structure (CMA-ES changes only weights).
  ``Network.forward(W, X)`` evaluates a batch of weight vectors on all inputs with a few numpy
  operations per topological level of neurons, no Python loop over candidates or samples.

How ``Network`` computes. Neurons are ordered by level (hidden before output within a level);
the activations of one step live in ``values (lam, n_neurons, N)``, samples last so every level
is a contiguous slice. The weights become per-candidate coefficient matrices by one gather and
one segment sum (genes that share a slot add up). Then

    values = C_in (lam * n_neurons, n_in + 1) @ [X.T; 1]        # inputs and biases, all neurons
    values[:, level] += C_level (lam, m, a) @ values[:, :a]     # neuron children + jumpers
    values[:, level] = phi(values[:, level])                    # per role, in place
    output_j = w_root_j * values[:, root_j]

where ``a`` is the number of neurons on lower levels. The one GEMM for inputs shares ``X``
across all candidates; this layout measured fastest (``pipelines/bench/network.py``).

Recurrent jumpers read the source's output of the previous step, 0 at the first step.
``forward`` is one step from that zero state (what the benchmark uses);
``forward_sequence`` runs an episode of steps, state reset at its start.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from eant2.activations import activate, reference
from eant2.genes import BIAS, FORWARD, INPUT, NEURON, RECURRENT
from eant2.genome import Genome
from eant2.inputs import InputBasis, input_basis, plain_basis

__all__ = ["Network", "compile", "reference_forward", "reference_sequence"]

FloatArray = NDArray[np.float64]


# -- the stack interpreter (clarity, not speed) ------------------------------------------------


def reference_forward(genome: Genome, X: ArrayLike) -> FloatArray:
    """Outputs ``(N, n_outputs)`` of ``genome`` on inputs ``X (N, n_inputs)``, one step."""
    return reference_sequence(genome, np.asarray(X, dtype=np.float64)[None])[0]


def reference_sequence(genome: Genome, X: ArrayLike) -> FloatArray:
    """Outputs ``(T, N, n_outputs)`` over an episode ``X (T, N, n_inputs)``; state starts at 0."""
    X = _check_inputs(genome.n_inputs, X, ndim=3)
    previous: dict[int, FloatArray] = {}  # neuron id -> its output at the previous step
    steps = []
    for x in X:
        outputs: dict[int, FloatArray] = {}
        stack = _interpret(genome, x, previous, outputs, 0, len(genome))
        steps.append(np.stack(stack[::-1], axis=-1))  # stack[-1] is output 0
        previous = outputs
    return np.stack(steps)


def _interpret(
    genome: Genome,
    x: FloatArray,
    previous: dict[int, FloatArray],
    outputs: dict[int, FloatArray],
    start: int,
    stop: int,
) -> list[FloatArray]:
    """Read genes ``[start, stop)`` back to front; return the stack of sub-genome values.

    Pushes ``w * x_i`` (input), ``w * 1`` (bias), ``w * out_s`` (jumpers); a neuron of arity
    k pops k values, sums them, applies phi, records its output and pushes ``w * output``. A
    forward jumper whose source is not evaluated yet (its gene lies before the jumper) first
    evaluates the source's sub-genome; validation guarantees this recursion ends.
    """
    roots = set(genome.layout.roots)
    stack: list[FloatArray] = []
    for i in range(stop - 1, start - 1, -1):
        kind, ident, w = int(genome.kind[i]), int(genome.id[i]), float(genome.weight[i])
        if kind == INPUT:
            stack.append(w * x[:, ident])
        elif kind == BIAS:
            stack.append(np.full(x.shape[0], w))
        elif kind == FORWARD:
            if ident not in outputs:
                source = genome.layout.position[ident]
                _interpret(genome, x, previous, outputs, source, int(genome.layout.end[source]))
            stack.append(w * outputs[ident])
        elif kind == RECURRENT:
            stack.append(w * previous.get(ident, np.zeros(x.shape[0])))
        else:
            assert kind == NEURON
            total = np.zeros(x.shape[0])
            for _ in range(int(genome.arity[i])):
                total = total + stack.pop()
            role = genome.output_activation if i in roots else genome.hidden_activation
            outputs[ident] = reference(role, total)
            stack.append(w * outputs[ident])
    return stack


# -- the compiled evaluator ----------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class _Level:
    """Neurons ``[start, stop)`` of one topological level; ``[split, stop)`` are outputs.

    Their coefficients on the neurons ``[0, stop)`` are ``coef[:, slots]`` as
    ``(stop - start, stop)``: weights on lower levels, then a unit block on themselves.
    """

    start: int
    split: int
    stop: int
    slots: slice


@dataclasses.dataclass(frozen=True, eq=False)
class Network:
    """A compiled structure; ``forward`` evaluates weight vectors of that structure.

    Build with ``compile(genome)``. Holds no weights, only index arrays (picklable).
    """

    n_weights: int
    n_inputs: int
    n_outputs: int
    n_neurons: int
    hidden_activation: str
    output_activation: str
    gene_order: NDArray[np.intp]  # non-root genes sorted by coefficient slot
    slot_starts: NDArray[np.intp]  # segment starts in gene_order (one per used slot)
    slots: NDArray[np.intp]  # the used coefficient slots
    n_slots: int
    levels: tuple[_Level, ...]
    root_index: NDArray[np.intp]  # (n_outputs,) neuron index of each output root
    root_gene: NDArray[np.intp]  # (n_outputs,) gene position of each output root
    root_slice: slice | None  # root_index as a slice, when it is a contiguous range
    recurrent_sources: NDArray[np.intp]  # neuron indices read by recurrent jumpers
    recurrent_slots: slice  # (n_neurons, len(recurrent_sources)) coefficients
    unit_slots: NDArray[np.intp]  # the unit blocks of the levels (constant 1.0)

    def forward(self, W: ArrayLike, X: ArrayLike) -> FloatArray:
        """Outputs ``(..., N, n_out)`` of weights ``W (..., n_weights)`` on inputs ``X (N, n_in)``.

        ``W (lam, n_weights) -> (lam, N, n_out)``; ``W (n_weights,) -> (N, n_out)``.
        One step from the zero recurrent state. Non-finite W or X propagate to the outputs.
        The result is a transposed view of a ``(..., n_out, N)`` array: each output is
        contiguous, as ``task.fitness`` reads them.
        """
        x = _check_inputs(self.n_inputs, X, ndim=2)
        return self._run(W, [input_basis(x)])[..., 0, :, :]

    def forward_sequence(self, W: ArrayLike, X: ArrayLike) -> FloatArray:
        """Outputs ``(..., T, N, n_out)`` over an episode ``X (T, N, n_in)``.

        Recurrent jumpers read the previous step's outputs, 0 at the first step.
        """
        x = _check_inputs(self.n_inputs, X, ndim=3)
        return self._run(W, [plain_basis(step) for step in x])

    def _run(self, W: ArrayLike, steps: list[InputBasis]) -> FloatArray:
        weights, batch = self._weights(W)
        lam, n = weights.shape[0], steps[0].x.shape[0]
        coef = self.coefficients(weights)
        root_weights = weights[:, self.root_gene, None]  # (lam, n_out, 1)
        out = np.empty((lam, len(steps), self.n_outputs, n))
        previous: FloatArray | None = None
        for t, basis in enumerate(steps):
            values = self._step(coef, basis, previous)
            roots = values[:, self.root_slice] if self.root_slice else values[:, self.root_index]
            np.multiply(roots, root_weights, out=out[:, t])
            if self.recurrent_sources.size:
                previous = values[:, self.recurrent_sources]
        return np.swapaxes(out.reshape(*batch, len(steps), self.n_outputs, n), -1, -2)

    def coefficients(self, weights: FloatArray) -> FloatArray:
        """Weights ``(lam, n_weights)`` -> coefficient slots ``(lam, n_slots)``."""
        coef = np.zeros((weights.shape[0], self.n_slots))
        coef[:, self.unit_slots] = 1.0
        gathered = weights[:, self.gene_order]
        coef[:, self.slots] = np.add.reduceat(gathered, self.slot_starts, axis=1)
        return coef

    def _step(
        self, coef: FloatArray, inputs: InputBasis, previous: FloatArray | None
    ) -> FloatArray:
        """Neuron outputs ``values (lam, n_neurons, N)`` of one step."""
        lam, nh, n, k = coef.shape[0], self.n_neurons, inputs.x.shape[0], self.n_inputs + 1
        c_in = coef[:, : nh * k].reshape(lam * nh, k)
        if inputs.mix is not None:
            c_in = c_in @ inputs.mix
        values = np.empty((lam, nh, n))
        np.matmul(c_in, inputs.factor, out=values.reshape(lam * nh, n))
        if previous is not None:
            values += np.matmul(coef[:, self.recurrent_slots].reshape(lam, nh, -1), previous)
        for level in self.levels:
            a, m, b = level.start, level.split, level.stop
            if a:
                # [C_level | I] @ values[:, :b]: the unit block carries the input sums already
                # in rows a..b, so the activation pass also writes the result back.
                pre = np.matmul(coef[:, level.slots].reshape(lam, b - a, b), values[:, :b])
            else:
                pre = values[:, :b]
            activate(self.hidden_activation, pre[:, : m - a], out=values[:, a:m])
            activate(self.output_activation, pre[:, m - a :], out=values[:, m:b])
        return values

    def _weights(self, W: ArrayLike) -> tuple[FloatArray, tuple[int, ...]]:
        weights = np.asarray(W, dtype=np.float64)
        if weights.ndim < 1 or weights.shape[-1] != self.n_weights:
            raise ValueError(
                f"forward: W must have shape (..., {self.n_weights}) for this genome, "
                f"got {weights.shape}"
            )
        return weights.reshape(-1, self.n_weights), weights.shape[:-1]


def _check_inputs(n_inputs: int, X: ArrayLike, ndim: int) -> FloatArray:
    x = np.asarray(X, dtype=np.float64)
    if x.ndim != ndim or x.shape[-1] != n_inputs:
        expected = "(N, n_inputs)" if ndim == 2 else "(T, N, n_inputs)"
        raise ValueError(
            f"inputs must have shape {expected} with n_inputs={n_inputs}, got {x.shape}"
        )
    return x


def compile(genome: Genome) -> Network:
    """Compile the structure of ``genome`` (its weights are not used)."""
    layout, n_in = genome.layout, genome.n_inputs
    roots = set(layout.roots)
    # Neuron order: by level, hidden before output within a level, then gene position.
    order = sorted(
        layout.position,
        key=lambda i: (layout.level[i], layout.position[i] in roots, layout.position[i]),
    )
    index = {nid: j for j, nid in enumerate(order)}
    nh = len(order)

    levels: list[_Level] = []
    slot = nh * (n_in + 1)  # input/bias coefficients come first
    level_of: dict[int, _Level] = {}
    units: list[int] = []
    j = 0
    while j < nh:
        lev = layout.level[order[j]]
        stop = j
        while stop < nh and layout.level[order[stop]] == lev:
            stop += 1
        split = j + sum(layout.position[order[q]] not in roots for q in range(j, stop))
        size = (stop - j) * stop if j else 0
        level = _Level(j, split, stop, slice(slot, slot + size))
        if j:
            units += [slot + q * stop + j + q for q in range(stop - j)]
        slot += size
        levels.append(level)
        level_of.update({order[q]: level for q in range(j, stop)})
        j = stop
    rec_ids = sorted({int(i) for i in genome.id[genome.kind == RECURRENT]}, key=index.__getitem__)
    rec_pos = {nid: r for r, nid in enumerate(rec_ids)}
    recurrent_slots = slice(slot, slot + nh * len(rec_ids))

    genes, gene_slots = [], []
    for g in range(len(genome)):
        p = int(layout.parent[g])
        if p < 0:
            continue  # an output root: its weight scales the output
        target, kind, ident = index[int(genome.id[p])], int(genome.kind[g]), int(genome.id[g])
        if kind == INPUT:
            s = target * (n_in + 1) + ident
        elif kind == BIAS:
            s = target * (n_in + 1) + n_in
        elif kind == RECURRENT:
            s = recurrent_slots.start + target * len(rec_ids) + rec_pos[ident]
        else:  # a neuron child or a forward jumper: a coefficient on a lower level's neuron
            level = level_of[int(genome.id[p])]
            s = level.slots.start + (target - level.start) * level.stop + index[ident]
        genes.append(g)
        gene_slots.append(s)
    root_index = np.array([index[int(genome.id[r])] for r in layout.roots], dtype=np.intp)
    by_slot = np.argsort(gene_slots, kind="stable")
    sorted_slots = np.asarray(gene_slots, dtype=np.intp)[by_slot]
    first = np.flatnonzero(np.r_[True, sorted_slots[1:] != sorted_slots[:-1]])

    return Network(
        n_weights=len(genome),
        n_inputs=n_in,
        n_outputs=genome.n_outputs,
        n_neurons=nh,
        hidden_activation=genome.hidden_activation,
        output_activation=genome.output_activation,
        gene_order=np.asarray(genes, dtype=np.intp)[by_slot],
        slot_starts=np.asarray(first, dtype=np.intp),
        slots=sorted_slots[first],
        n_slots=recurrent_slots.stop,
        levels=tuple(levels),
        root_index=root_index,
        root_slice=(
            slice(int(root_index[0]), int(root_index[-1]) + 1)
            if np.array_equal(root_index, np.arange(root_index[0], root_index[-1] + 1))
            else None
        ),
        root_gene=np.array(layout.roots, dtype=np.intp),
        recurrent_sources=np.array([index[i] for i in rec_ids], dtype=np.intp),
        recurrent_slots=recurrent_slots,
        unit_slots=np.array(units, dtype=np.intp),
    )
