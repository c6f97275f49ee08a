"""The canonical form of a genome's structure: what EANT2's selection calls "the same structure".

Selection keeps "not more than 1 copy of an individual", comparing individuals "by structure,
ignoring their parameters" (paper Sec. 2.2). The key of a structure is the genome written in a
canonical gene order (children sorted by a colour from colour refinement), with neurons
numbered in that order and weights left out, so two paths to one structure give one key and
two structures never share a key. What counts as the same structure: docs/design.md, "The
genome"; how the colours are computed: ``colours``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from eant2.genes import BIAS, FORWARD, INPUT, NEURON, RECURRENT, Layout

__all__ = ["canonical_ids", "canonical_order", "colours"]


def _relabel(signatures: Sequence[tuple[Any, ...]]) -> list[int]:
    """Signatures -> their rank among the distinct ones (independent of the genes' order)."""
    rank = {s: r for r, s in enumerate(sorted(set(signatures)))}
    return [rank[s] for s in signatures]


def _children(parent: NDArray[np.int64]) -> list[list[int]]:
    children: list[list[int]] = [[] for _ in range(parent.shape[0])]
    for c, p in enumerate(parent.tolist()):
        if p >= 0:
            children[p].append(c)
    return children


def colours(kind: NDArray[np.int8], ids: NDArray[np.int64], layout: Layout) -> list[int]:
    """The stable colour of every gene ``(n_genes,)``, independent of gene order.

    Colour refinement (1-dimensional Weisfeiler-Leman) on the genome's graph: a gene starts
    coloured by its kind, input index and output position; each round a gene's colour becomes
    (its colour, its parent's, its children's as a multiset, its jumper source's, its readers'
    as a multiset) renamed to small integers by sorting, until no colour class splits. The
    canonical order sorts every neuron's children by colour and keeps siblings of one colour in
    gene order. For those the key is canonical whenever such siblings are interchangeable (an
    automorphism swaps them), which refinement guarantees for trees and for every structure the
    mutation operators make in practice; an exotic symmetric jumper graph that refinement
    cannot tell apart may at worst get two keys, never one key for two structures: the key
    always spells the whole structure out.
    """
    n = int(kind.shape[0])
    kinds, labels = kind.tolist(), ids.tolist()
    parent = layout.parent.tolist()
    children = _children(layout.parent)
    source = [
        layout.position[labels[g]] if kinds[g] in (FORWARD, RECURRENT) else -1 for g in range(n)
    ]
    readers: list[list[int]] = [[] for _ in range(n)]
    for g, s in enumerate(source):
        if s >= 0:
            readers[s].append(g)
    output = [-1] * n
    for j, r in enumerate(layout.roots):
        output[r] = j
    colour = _relabel(
        [(kinds[g], labels[g] if kinds[g] == INPUT else -1, output[g]) for g in range(n)]
    )
    count = len(set(colour))
    while True:  # each round keeps the old colour in the new: classes only split, <= n rounds
        new = _relabel(
            [
                (
                    colour[g],
                    colour[parent[g]] if parent[g] >= 0 else -1,
                    tuple(sorted(colour[c] for c in children[g])),
                    colour[source[g]] if source[g] >= 0 else -1,
                    tuple(sorted(colour[r] for r in readers[g])),
                )
                for g in range(n)
            ]
        )
        new_count = len(set(new))
        if new_count == count:
            return colour
        colour, count = new, new_count


def canonical_order(
    kind: NDArray[np.int8], ids: NDArray[np.int64], layout: Layout
) -> NDArray[np.int64]:
    """Gene positions ``(n_genes,)`` in canonical order: outputs in order, children by colour."""
    colour = colours(kind, ids, layout)
    children = _children(layout.parent)
    order: list[int] = []
    stack = list(reversed(layout.roots))
    while stack:  # pre-order: a neuron, then its children's sub-genomes, as in a genome
        g = stack.pop()
        order.append(g)
        stack.extend(sorted(children[g], key=lambda c: (colour[c], c), reverse=True))
    return np.array(order, dtype=np.int64)


def canonical_ids(
    kind: NDArray[np.int8], ids: NDArray[np.int64], order: NDArray[np.int64]
) -> NDArray[np.int64]:
    """The ``id`` column in ``order``, neurons numbered by it and jumpers naming those numbers."""
    kinds, labels = kind[order], ids[order]
    number = {int(i): r for r, i in enumerate(labels[kinds == NEURON].tolist())}
    return np.array(
        [
            int(i) if k in (INPUT, BIAS) else number[int(i)]
            for k, i in zip(kinds.tolist(), labels.tolist(), strict=True)
        ],
        dtype=np.int64,
    )
