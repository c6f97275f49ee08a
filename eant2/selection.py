"""EANT2's selection: rank-based, greedy, with explicit diversity (paper, section 2.2).

"Our selection in the outer, structural exploration loop is rank-based and 'greedy', preferring
individuals that have a larger fitness. In order to maintain diversity in the population, it
also compares individuals by structure, ignoring their parameters. The operator makes sure that
not more than 1 copy of an individual and not more than 2 similar individuals are kept."

Here: candidates are ranked by fitness (best first; non-finite fitness ranks last; ties keep
the candidates' order, so the result is deterministic) and taken greedily while

- no more than ``max_copies`` of one structure (``genome.structure_key()``, weights ignored),
- no more than ``max_similar`` structures with the same hidden-neuron set
  (``genome.hidden_neurons()``: derived from each other by connection changes only)

are in the population, until ``size`` individuals are selected. A structure's copies count
towards its similarity group.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from collections.abc import Hashable, Sequence

from eant2.genome import Genome


@dataclasses.dataclass(frozen=True)
class Individual:
    """A population member: a genome with optimised weights and its training fitness."""

    genome: Genome
    fitness: float


def rank(candidates: Sequence[Individual]) -> list[Individual]:
    """Best fitness first; non-finite fitness last; ties in the given order."""
    return sorted(candidates, key=lambda c: -c.fitness if math.isfinite(c.fitness) else math.inf)


def select(
    candidates: Sequence[Individual], size: int = 30, max_copies: int = 1, max_similar: int = 2
) -> tuple[Individual, ...]:
    """Greedy diverse selection of up to ``size`` individuals (see the module docstring)."""
    for name, value in (("size", size), ("max_copies", max_copies), ("max_similar", max_similar)):
        if value < 1:
            raise ValueError(f"selection: {name} must be >= 1, got {value}")
    copies: Counter[Hashable] = Counter()
    similar: Counter[frozenset[int]] = Counter()
    chosen: list[Individual] = []
    for candidate in rank(candidates):
        if len(chosen) == size:
            break
        key = candidate.genome.structure_key()
        hidden = candidate.genome.hidden_neurons()
        if copies[key] >= max_copies or similar[hidden] >= max_similar:
            continue
        copies[key] += 1
        similar[hidden] += 1
        chosen.append(candidate)
    return tuple(chosen)
