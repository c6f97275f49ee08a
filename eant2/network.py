"""Evaluating linear genomes fast: ``compile(genome) -> Network``, batched over weight vectors.

One of two evaluators kept equal by tests; the other is the paper's stack interpreter
(``reference_forward``, ``reference_sequence``; in ``eant2.interpreter``, re-exported here). A
``Network`` is built once per structure (CMA-ES changes only weights) and ``forward(W, X)``
evaluates a batch of weight vectors on all inputs with a few numpy operations per topological
level of nonlinear neurons, no Python loop over candidates or samples. How it computes, and how
recurrent jumpers are stepped: docs/design.md, "The two evaluators".
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from eant2.activations import activate
from eant2.genes import BIAS, INPUT, RECURRENT
from eant2.genome import Genome
from eant2.inputs import InputBasis, input_basis, plain_basis
from eant2.interpreter import check_inputs, reference_forward, reference_sequence

__all__ = ["Network", "StepState", "compile", "reference_forward", "reference_sequence"]

FloatArray = NDArray[np.float64]


@dataclasses.dataclass(frozen=True)
class _Level:
    """Nonlinear neuron rows ``[start, stop)`` of one level; ``[split, stop)`` are outputs."""

    start: int
    split: int
    stop: int


@dataclasses.dataclass(frozen=True, eq=False)
class StepState:
    """An episode in progress for ``lam`` weight vectors (``Network.start``, ``Network.step``):
    ``weights (lam, n_weights)``, their ``rows`` (built once per episode), and ``previous
    (lam, n_recurrent, N)``: the recurrent sources' outputs at the last step (None: zero state).
    """

    weights: FloatArray
    rows: FloatArray
    previous: FloatArray | None = None

    def take(self, keep: NDArray[np.intp]) -> StepState:
        """The state of candidates ``keep`` only (an episodic loop drops finished ones)."""
        previous = None if self.previous is None else self.previous[keep]
        return StepState(self.weights[keep], self.rows[keep], previous)


@dataclasses.dataclass(frozen=True, eq=False)
class Network:
    """A compiled structure; ``forward`` evaluates weight vectors of it. Build with ``compile``.

    Holds index arrays only, no weights (picklable). Columns of ``rows``: ``n_inputs + 1``
    inputs and bias, ``n_recurrent`` recurrent sources, then one per neuron row (a neuron's
    own column holds the unit entry; identity neurons are read only through folding).
    """

    n_weights: int
    n_inputs: int
    n_outputs: int
    n_neurons: int
    n_nonlinear: int
    n_recurrent: int
    hidden_activation: str
    output_activation: str
    gene_order: NDArray[np.intp]  # non-root genes, sorted by slot
    slot_starts: NDArray[np.intp]  # first position in gene_order of each used slot
    slots: NDArray[np.intp]  # used slots: rows (n_neurons, n_columns), links (n_neurons, n_id)
    shared_slots: bool  # do several genes add into one slot (else each slot has one gene)?
    unit_slots: NDArray[np.intp]  # each row's own column, as slots
    fold_order: tuple[int, ...]  # identity rows that read identity rows, topologically
    fold_nonlinear: bool  # does any nonlinear row read an identity row?
    levels: tuple[_Level, ...]
    root_index: NDArray[np.intp]  # (n_outputs,) row of each output neuron
    root_slice: slice | None  # root_index as a slice, when it is one
    root_gene: NDArray[np.intp]  # (n_outputs,) gene of each output neuron
    recurrent_rows: NDArray[np.intp]  # (n_recurrent,) rows of the recurrent sources
    n_final: int  # identity rows evaluated: the outputs, all if recurrent jumpers read them
    scaled_outputs: bool  # identity outputs that no recurrent jumper reads: rows carry w_root

    @property
    def n_columns(self) -> int:
        return self.n_inputs + 1 + self.n_recurrent + self.n_neurons

    def forward(self, W: ArrayLike, X: ArrayLike | InputBasis) -> FloatArray:
        """Outputs ``(..., N, n_out)`` of weights ``W (..., n_weights)`` on inputs ``X (N, n_in)``.

        ``W (lam, n_weights) -> (lam, N, n_out)``; ``W (n_weights,) -> (N, n_out)``. One step
        from the zero recurrent state. Non-finite W or X propagate to the outputs. The result is
        a view of an output-major ``(n_out, ..., N)`` array, so ``result[..., j]`` is contiguous
        (what the task's arithmetic wants). ``X`` may be ``eant2.inputs.input_basis(X)``,
        prepared once for many calls.
        """
        if isinstance(X, InputBasis):
            check_inputs(self.n_inputs, X.x, ndim=2)
            return self._run(W, [X])[..., 0, :, :]
        x = check_inputs(self.n_inputs, X, ndim=2)
        return self._run(W, [input_basis(x)])[..., 0, :, :]

    def forward_sequence(self, W: ArrayLike, X: ArrayLike) -> FloatArray:
        """Outputs ``(..., T, N, n_out)`` over an episode ``X (T, N, n_in)``, state reset first."""
        x = check_inputs(self.n_inputs, X, ndim=3)
        return self._run(W, [plain_basis(step) for step in x])

    def start(self, W: ArrayLike) -> StepState:
        """The zero state of an episode for weights ``W (lam, n_weights)`` (rows built once)."""
        weights = np.asarray(W, dtype=np.float64)
        if weights.ndim != 2 or weights.shape[1] != self.n_weights:
            raise ValueError(
                f"start: W must have shape (lam, {self.n_weights}) for this genome, "
                f"got {weights.shape}"
            )
        with np.errstate(over="ignore", invalid="ignore"):
            return StepState(weights, self.rows(weights))

    def step(self, state: StepState, X: ArrayLike | InputBasis) -> tuple[StepState, FloatArray]:
        """One step of an episode: ``(new state, outputs (lam, N, n_out))``.

        ``X``: each candidate's observations ``(lam, N, n_in)`` (N episodes per candidate), or
        ``(N, n_in)`` shared by all, or ``input_basis`` of those (then the first step equals
        ``forward`` bit for bit). Recurrent jumpers read ``state``'s previous step. Steps from
        ``start(W)`` equal ``forward_sequence`` and the interpreter's ``reference_sequence``.
        """
        basis = X if isinstance(X, InputBasis) else None
        x = X.x if isinstance(X, InputBasis) else np.asarray(X, dtype=np.float64)
        lam, k = state.rows.shape[0], self.n_inputs + 1
        if not (x.ndim == 2 or (x.ndim == 3 and x.shape[0] == lam)) or x.shape[-1] != k - 1:
            raise ValueError(
                f"step: X must have shape ({lam}, N, {k - 1}) or (N, {k - 1}), got {x.shape}"
            )
        n = x.shape[-2]
        if state.previous is not None and state.previous.shape[2] != n:
            raise ValueError(f"step: the episode has {state.previous.shape[2]} rows, X has {n}")
        out = np.empty((self.n_outputs, lam, n))
        step_out = out.transpose(1, 0, 2)  # (lam, n_out, N)
        with np.errstate(over="ignore", invalid="ignore"):
            if x.ndim == 2:
                values = self._step(state.rows, basis or plain_basis(x), state.previous, step_out)
            else:
                augmented = np.empty((lam, k, n))
                augmented[:, :-1] = x.transpose(0, 2, 1)
                augmented[:, -1] = 1.0
                values = np.matmul(state.rows[:, :, :k], augmented)
                values = self._propagate(state.rows, values, state.previous, step_out)
            if not self.scaled_outputs:
                roots = (
                    values[:, self.root_slice] if self.root_slice else values[:, self.root_index]
                )
                np.multiply(roots, state.weights[:, self.root_gene, None], out=step_out)
        previous = values[:, self.recurrent_rows] if self.n_recurrent else None
        return StepState(state.weights, state.rows, previous), np.moveaxis(out, 0, -1)

    def rows(self, weights: FloatArray) -> FloatArray:
        """Weights ``(lam, n_weights)`` -> ``rows (lam, n_neurons, n_columns)``.

        Folded (identity neurons read through), identity outputs scaled by ``w_root`` when
        ``scaled_outputs``, and 1.0 on each row's own column (the unit block).
        """
        lam, nh, nc, nl = weights.shape[0], self.n_neurons, self.n_columns, self.n_nonlinear
        flat = np.zeros((lam, nh * nc + nh * (nh - nl)))
        if self.shared_slots:
            flat[:, self.slots] = np.add.reduceat(
                weights[:, self.gene_order], self.slot_starts, axis=1
            )
        else:
            flat[:, self.slots] = weights[:, self.gene_order]
        rows = np.reshape(flat[:, : nh * nc], (lam, nh, nc), copy=False)  # a view of flat
        if self.fold_order or self.fold_nonlinear:
            # links[:, r, i]: weight with which row r reads identity row nl + i. Fold each
            # identity row into its readers, identity readers in topological order first.
            links = flat[:, nh * nc :].reshape(lam, nh, nh - nl)
            for r in self.fold_order:
                rows[:, r] += np.matmul(links[:, r, None], rows[:, nl:])[:, 0]
            if self.fold_nonlinear:
                rows[:, :nl] += np.matmul(links[:, :nl], rows[:, nl:])
        if self.scaled_outputs:
            rows[:, nl : nl + self.n_outputs] *= weights[:, self.root_gene, None]
        flat[:, self.unit_slots] = 1.0
        return rows

    def _run(self, W: ArrayLike, steps: list[InputBasis]) -> FloatArray:
        # Huge or non-finite weights and inputs propagate (inf, nan) to the outputs by design;
        # the task maps those to its maximal badness, so numpy's warnings are noise here.
        with np.errstate(over="ignore", invalid="ignore"):
            return self._evaluate(W, steps)

    def _evaluate(self, W: ArrayLike, steps: list[InputBasis]) -> FloatArray:
        weights = np.asarray(W, dtype=np.float64)
        if weights.ndim < 1 or weights.shape[-1] != self.n_weights:
            raise ValueError(
                f"forward: W must have shape (..., {self.n_weights}) for this genome, "
                f"got {weights.shape}"
            )
        batch, weights = weights.shape[:-1], weights.reshape(-1, self.n_weights)
        lam, n = weights.shape[0], steps[0].x.shape[0]
        rows = self.rows(weights)
        # Output-major, so each output is one contiguous (lam, N) block for the task's arithmetic.
        out = np.empty((self.n_outputs, lam, len(steps), n))
        previous: FloatArray | None = None
        for t, basis in enumerate(steps):
            step_out = out[:, :, t].transpose(1, 0, 2)  # (lam, n_out, N)
            values = self._step(rows, basis, previous, step_out)
            if not self.scaled_outputs:
                root_weights = weights[:, self.root_gene, None]  # (lam, n_out, 1)
                roots = (
                    values[:, self.root_slice] if self.root_slice else values[:, self.root_index]
                )
                np.multiply(roots, root_weights, out=step_out)
            if self.n_recurrent:
                previous = values[:, self.recurrent_rows]
        return np.moveaxis(out.reshape(self.n_outputs, *batch, len(steps), n), 0, -1)

    def _step(
        self,
        rows: FloatArray,
        inputs: InputBasis,
        previous: FloatArray | None,
        outputs: FloatArray,
    ) -> FloatArray:
        """Neuron outputs ``values (lam, n_neurons, N)`` of one step (identity rows only those
        ``n_final`` needed); with ``scaled_outputs``, the outputs ``(lam, n_out, N)`` go to
        ``outputs`` instead."""
        lam, nh, n, k = rows.shape[0], self.n_neurons, inputs.x.shape[0], self.n_inputs + 1
        c_in = rows[:, :, :k].reshape(lam * nh, k)
        if inputs.mix is not None:
            c_in = c_in @ inputs.mix
        values = np.empty((lam, nh, n))
        np.matmul(c_in, inputs.factor, out=values.reshape(lam * nh, n))
        return self._propagate(rows, values, previous, outputs)

    def _propagate(
        self,
        rows: FloatArray,
        values: FloatArray,
        previous: FloatArray | None,
        outputs: FloatArray,
    ) -> FloatArray:
        """``_step`` after the input sums ``values (lam, n_neurons, N)``: recurrent sums,
        levels, identity rows (in place in ``values``, which it returns)."""
        k = self.n_inputs + 1
        if previous is not None:
            values += np.matmul(rows[:, :, k : k + self.n_recurrent], previous)
        first = k + self.n_recurrent  # column of neuron row 0
        for level in self.levels:
            a, m, b = level.start, level.split, level.stop
            pre = values[:, a:b] if a == 0 else rows[:, a:b, first : first + b] @ values[:, :b]
            if m > a:
                activate(self.hidden_activation, pre[:, : m - a], out=values[:, a:m])
            if b > m:
                activate(self.output_activation, pre[:, m - a :], out=values[:, m:b])
        nl, b = self.n_nonlinear, self.n_nonlinear + self.n_final
        if self.scaled_outputs:
            if nl:
                np.matmul(rows[:, nl:b, first : first + b], values[:, :b], out=outputs)
            else:
                outputs[...] = values[:, :b]
        elif nl and self.n_final:
            values[:, nl:b] = rows[:, nl:b, first : first + b] @ values[:, :b]
        return values


def compile(genome: Genome) -> Network:
    """Compile the structure of ``genome`` (its weights are not used)."""
    layout, n_in = genome.layout, genome.n_inputs
    output_of = {int(genome.id[r]): j for j, r in enumerate(layout.roots)}
    linear = {
        nid
        for nid in layout.position
        if (genome.output_activation if nid in output_of else genome.hidden_activation)
        == "identity"
    }
    topological = sorted(layout.position, key=lambda i: (layout.level[i], layout.position[i]))

    # Nonlinear sources of each neuron, reading through identity neurons; folded levels.
    through: dict[int, set[int]] = {}
    level: dict[int, int] = {}
    for nid in topological:
        through[nid] = set()
        for s in layout.reads[nid]:
            through[nid] |= through[s] if s in linear else {s}
        if nid not in linear:
            level[nid] = 1 + max((level[s] for s in through[nid]), default=-1)
    nonlinear = sorted(level, key=lambda i: (level[i], i in output_of, layout.position[i]))
    identity = sorted(linear, key=lambda i: (output_of.get(i, len(output_of)), layout.position[i]))
    row = {nid: r for r, nid in enumerate(nonlinear + identity)}
    nl, nh = len(nonlinear), len(row)

    levels = []
    for r in range(nl):
        if r == 0 or level[nonlinear[r]] != level[nonlinear[r - 1]]:
            stop = r
            while stop < nl and level[nonlinear[stop]] == level[nonlinear[r]]:
                stop += 1
            split = r + sum(nonlinear[q] not in output_of for q in range(r, stop))
            levels.append(_Level(r, split, stop))

    recurrent = sorted({int(i) for i in genome.id[genome.kind == RECURRENT]}, key=row.__getitem__)
    n_rec = len(recurrent)
    n_cols = n_in + 1 + n_rec + nh
    column = {nid: n_in + 1 + n_rec + row[nid] for nid in nonlinear}
    genes, gene_slots = [], []
    fold_nonlinear = False
    for g in np.flatnonzero(layout.parent >= 0):
        reader, kind, ident = (
            row[int(genome.id[layout.parent[g]])],
            genome.kind[g],
            int(genome.id[g]),
        )
        if kind == INPUT:
            slot = reader * n_cols + ident
        elif kind == BIAS:
            slot = reader * n_cols + n_in
        elif kind == RECURRENT:
            slot = reader * n_cols + n_in + 1 + recurrent.index(ident)
        elif ident in linear:  # a neuron child or forward jumper reading an identity neuron
            slot = nh * n_cols + reader * (nh - nl) + row[ident] - nl
            fold_nonlinear |= reader < nl
        else:
            slot = reader * n_cols + column[ident]
        genes.append(int(g))
        gene_slots.append(slot)
    by_slot = np.argsort(gene_slots, kind="stable")
    sorted_slots = np.asarray(gene_slots, dtype=np.intp)[by_slot]
    first = np.flatnonzero(np.r_[True, sorted_slots[1:] != sorted_slots[:-1]])
    fold_order = tuple(
        row[i] for i in topological if i in linear and any(s in linear for s in layout.reads[i])
    )
    root_index = np.array([row[int(genome.id[r])] for r in layout.roots], dtype=np.intp)
    reads_identity = any(i in linear for i in recurrent)
    identity_outputs = genome.n_outputs if genome.output_activation == "identity" else 0
    contiguous = np.array_equal(root_index, np.arange(root_index[0], root_index[-1] + 1))
    return Network(
        n_weights=len(genome),
        n_inputs=n_in,
        n_outputs=genome.n_outputs,
        n_neurons=nh,
        n_nonlinear=nl,
        n_recurrent=n_rec,
        hidden_activation=genome.hidden_activation,
        output_activation=genome.output_activation,
        gene_order=np.asarray(genes, dtype=np.intp)[by_slot],
        slot_starts=first.astype(np.intp),
        slots=sorted_slots[first],
        shared_slots=len(first) < len(sorted_slots),
        unit_slots=np.arange(nh, dtype=np.intp) * (n_cols + 1) + n_in + 1 + n_rec,
        fold_order=fold_order,
        fold_nonlinear=fold_nonlinear,
        levels=tuple(levels),
        root_index=root_index,
        root_slice=slice(int(root_index[0]), int(root_index[-1]) + 1) if contiguous else None,
        root_gene=np.array(layout.roots, dtype=np.intp),
        recurrent_rows=np.array([row[i] for i in recurrent], dtype=np.intp),
        n_final=len(identity) if reads_identity else identity_outputs,
        scaled_outputs=bool(identity_outputs) and not reads_identity,
    )
