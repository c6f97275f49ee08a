"""Selection keeps the fittest, at most one copy of a structure and at most two similar ones."""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from typing import Any

import hypothesis.strategies as st
from hypothesis import given

from eant2.genome import Genome
from eant2.selection import Individual, rank, select


def genome(hidden: dict[int, list[int]], extra_inputs: tuple[int, ...] = ()) -> Genome:
    """One output neuron on inputs (0, *extra_inputs) plus hidden neurons ``id -> inputs``."""
    genes: list[dict[str, Any]] = [{"kind": "input", "id": 0, "weight": 0.5}]
    genes += [{"kind": "input", "id": i, "weight": 0.1} for i in extra_inputs]
    for neuron_id, inputs in hidden.items():
        genes.append({"kind": "neuron", "id": neuron_id, "weight": 0.0, "arity": len(inputs)})
        genes += [{"kind": "input", "id": i, "weight": 1.0} for i in inputs]
    root = {"kind": "neuron", "id": 0, "weight": 1.0, "arity": 1 + len(extra_inputs) + len(hidden)}
    return Genome.from_dict(
        {
            "n_inputs": 3,
            "n_outputs": 1,
            "activation": {"hidden": "tanh", "output": "identity"},
            "genes": [root, *genes],
        }
    )


#: hidden-neuron inputs giving five different structures
INPUT_SETS = ([0], [1], [2], [0, 1], [0, 2])


def test_ranks_by_fitness_and_caps_the_size() -> None:
    structures = [genome({10 + i: inputs}) for i, inputs in enumerate(INPUT_SETS)]
    fitness = [-0.5, -0.2, -0.9, -0.1, -0.3]
    candidates = [Individual(g, f) for g, f in zip(structures, fitness, strict=True)]
    chosen = select(candidates, size=3)
    assert [c.fitness for c in chosen] == [-0.1, -0.2, -0.3]


def test_one_copy_of_a_structure_whatever_its_weights() -> None:
    g = genome({7: [0, 1]})
    better = g.with_weights(g.weights + 0.25)
    neuron_ids_differ = genome({99: [0, 1]})  # same structure, other neuron id
    chosen = select(
        [Individual(g, -0.4), Individual(better, -0.3), Individual(neuron_ids_differ, -0.2)]
    )
    assert len(chosen) == 1 and chosen[0].fitness == -0.2


def test_at_most_two_similar_structures() -> None:
    # same hidden-neuron set {7}, different connections -> similar
    similar = [genome({7: [0, 1]}), genome({7: [0, 2]}), genome({7: [1]}, extra_inputs=(2,))]
    other = genome({8: [1, 2]})
    candidates = [
        Individual(similar[0], -0.1),
        Individual(similar[1], -0.2),
        Individual(similar[2], -0.3),
        Individual(other, -0.4),
    ]
    chosen = select(candidates)
    assert [c.fitness for c in chosen] == [-0.1, -0.2, -0.4]
    assert len(select(candidates, max_similar=1)) == 2
    assert len(select(candidates, max_similar=3)) == 4


def test_non_finite_fitness_ranks_last_and_ties_keep_order() -> None:
    gs = [genome({20 + i: inputs}) for i, inputs in enumerate(INPUT_SETS[:4])]
    candidates = [
        Individual(gs[0], math.nan),
        Individual(gs[1], -0.5),
        Individual(gs[2], -math.inf),
        Individual(gs[3], -0.5),
    ]
    ranked = rank(candidates)
    assert [c.genome for c in ranked[:2]] == [gs[1], gs[3]]
    assert not any(math.isfinite(c.fitness) for c in ranked[2:])
    assert [c.genome for c in select(candidates, size=2)] == [gs[1], gs[3]]


@dataclasses.dataclass(frozen=True)
class FakeGenome:
    key: int
    hidden: frozenset[int]

    def structure_key(self) -> int:
        return self.key

    def hidden_neurons(self) -> frozenset[int]:
        return self.hidden


candidate_lists = st.lists(
    st.tuples(
        st.integers(0, 8),
        st.floats(-2, 0, allow_nan=False) | st.sampled_from([math.nan, -math.inf]),
    ),
    max_size=40,
)


@given(candidate_lists, st.integers(1, 10), st.integers(1, 3))
def test_selection_is_greedy_diverse_and_maximal(
    raw: list[tuple[int, float]], size: int, max_similar: int
) -> None:
    # the hidden set is a function of the structure, as for real genomes
    candidates = [Individual(FakeGenome(k, frozenset({k % 3})), f) for k, f in raw]  # type: ignore[arg-type]
    chosen = select(candidates, size=size, max_similar=max_similar)
    keys = Counter(c.genome.structure_key() for c in chosen)
    groups = Counter(c.genome.hidden_neurons() for c in chosen)
    assert len(chosen) <= size
    assert max(keys.values(), default=0) <= 1
    assert max(groups.values(), default=0) <= max_similar
    picked = {id(c) for c in chosen}
    assert [id(c) for c in chosen] == [id(c) for c in rank(candidates) if id(c) in picked]
    if len(chosen) < size:  # every candidate left out would break a rule
        for c in candidates:
            if id(c) not in picked:
                assert (
                    keys[c.genome.structure_key()] >= 1
                    or groups[c.genome.hidden_neurons()] >= max_similar
                )
