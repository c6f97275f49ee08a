"""The structure key is canonical: gene order and neuron names do not matter, structure does."""

from __future__ import annotations

import dataclasses

import numpy as np
from genomes import genome_from
from hypothesis import given, settings
from hypothesis import strategies as st

from eant2.genes import FORWARD, NEURON, RECURRENT
from eant2.genome import Genome, minimal
from eant2.mutation import MutationParams, add_connection, mutate, remove_connection
from eant2.network import reference_sequence
from eant2.selection import Individual, select


def permuted(genome: Genome, rng: np.random.Generator) -> Genome:
    """A twin of ``genome``: every neuron's children in a random order, neurons renamed.

    The output sub-genomes keep their order; weights travel with their genes.
    """
    children: dict[int, list[int]] = {}
    for c, p in enumerate(genome.layout.parent.tolist()):
        children.setdefault(p, []).append(c)

    def emit(g: int) -> list[int]:
        kids = children.get(g, [])
        return [g, *(p for k in rng.permutation(len(kids)) for p in emit(kids[k]))]

    order = [p for root in genome.layout.roots for p in emit(root)]
    names = rng.choice(10**6, size=len(genome.layout.position), replace=False)
    rename = dict(zip(genome.layout.position, names.tolist(), strict=True))
    ids = [
        rename[int(i)] if k in (NEURON, FORWARD, RECURRENT) else int(i)
        for k, i in zip(genome.kind.tolist(), genome.id.tolist(), strict=True)
    ]
    return dataclasses.replace(
        genome,
        kind=genome.kind[order],
        id=np.array(ids)[order],
        weight=genome.weight[order],
        arity=genome.arity[order],
    )


def grown(seed: int, steps: int, n_inputs: int = 4, n_outputs: int = 2) -> Genome:
    """A random genome: ``steps`` mutations (recurrent jumpers included) from minimal."""
    rng = np.random.default_rng(seed)
    genome = minimal(n_inputs, n_outputs)
    for _ in range(steps):
        genome = mutate(genome, rng, MutationParams(add_recurrent=0.15))
    return genome.with_weights(rng.normal(size=len(genome)))


def test_a_neuron_on_permuted_inputs_has_the_same_key() -> None:
    forward = genome_from(3, 1, [("neuron", 0, 1.0, 3), *(("input", i, 1.0) for i in (0, 1, 2))])
    backward = genome_from(3, 1, [("neuron", 0, 1.0, 3), *(("input", i, 1.0) for i in (2, 1, 0))])
    assert forward.to_dict() != backward.to_dict()
    assert forward.structure_key() == backward.structure_key()
    assert hash(forward.structure_key()) == hash(backward.structure_key())


def test_nested_permutations_and_reordered_sub_genomes_have_the_same_key() -> None:
    hidden_a = [("neuron", 5, 0.5, 2), ("input", 0, 1.0), ("bias", 0.1)]
    hidden_b = [("neuron", 6, 0.5, 3), ("input", 1, 1.0), ("forward", 5, 1.0), ("input", 2, 1.0)]
    one = [("neuron", 0, 1.0, 3), *hidden_a, *hidden_b, ("input", 0, 1.0)]
    # children of neuron 6 permuted, the root's sub-genomes reordered, neurons renamed
    hidden_b2 = [("neuron", 9, 0.5, 3), ("input", 2, 1.0), ("input", 1, 1.0), ("forward", 8, 1.0)]
    hidden_a2 = [("neuron", 8, 0.5, 2), ("bias", 0.1), ("input", 0, 1.0)]
    two = [("neuron", 0, 1.0, 3), ("input", 0, 1.0), *hidden_b2, *hidden_a2]
    output = [("neuron", 1, 1.0, 1), ("input", 2, 1.0)]
    assert genome_from(3, 2, one + output).structure_key() == (
        genome_from(3, 2, two + output).structure_key()
    )


def test_really_different_structures_have_different_keys() -> None:
    def key(genes: list[tuple[object, ...]], n_outputs: int = 1) -> tuple[object, ...]:
        return genome_from(3, n_outputs, genes).structure_key()

    root = ("neuron", 0, 1.0, 2)
    assert key([root, ("input", 0, 1.0), ("input", 1, 1.0)]) != key(
        [root, ("input", 0, 1.0), ("input", 2, 1.0)]  # another input set
    )
    # two identical hidden neurons 5 and 6 under output 0; output 1 reads one of them
    hidden = [("neuron", 5, 1.0, 1), ("input", 0, 1.0), ("neuron", 6, 1.0, 1), ("input", 1, 1.0)]
    base = [("neuron", 0, 1.0, 2), *hidden, ("neuron", 1, 1.0, 2), ("input", 2, 1.0)]
    assert key([*base, ("forward", 5, 1.0)], 2) != key([*base, ("forward", 6, 1.0)], 2)
    # output j is positional: swapping two different outputs is another network
    out_a = [("neuron", 0, 1.0, 1), ("input", 0, 1.0)]
    out_b = [("neuron", 1, 1.0, 1), ("bias", 1.0)]
    assert key(out_a + out_b, 2) != key(out_b + out_a, 2)
    # a jumper read in the same step or one step late
    jumper = [("neuron", 0, 1.0, 2), ("forward", 5, 1.0), ("neuron", 5, 1.0, 1), ("input", 0, 1.0)]
    assert key(jumper) != key([*jumper[:1], ("recurrent", 5, 1.0), *jumper[2:]])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), steps=st.integers(0, 25), twin=st.integers(0, 2**32 - 1))
def test_any_permuted_twin_has_the_same_key_and_function(seed: int, steps: int, twin: int) -> None:
    genome = grown(seed, steps)
    other = permuted(genome, np.random.default_rng(twin))
    assert other.structure_key() == genome.structure_key()
    X = np.random.default_rng(seed).normal(size=(3, 5, genome.n_inputs))  # 3 steps: recurrence
    np.testing.assert_allclose(reference_sequence(other, X), reference_sequence(genome, X))


def test_a_connection_removed_then_re_added_elsewhere_has_the_key_of_before() -> None:
    genome = minimal(3, 1)  # output 0 on inputs 0, 1, 2
    orders = set()
    for seed in range(20):
        removed = remove_connection(genome, np.random.default_rng(seed))
        # one neuron, one missing input: add_connection can only re-add that input, as the
        # neuron's first child (not where it was)
        back = add_connection(removed, np.random.default_rng(seed))
        assert back.structure_key() == genome.structure_key()
        orders.add(tuple(back.id.tolist()))
    assert len(orders) == 3  # each input was removed and came back in first position


def test_selection_keeps_one_of_two_permuted_twins_and_fills_the_similar_slot() -> None:
    genome = genome_from(
        3,
        1,
        [
            *[("neuron", 0, 1.0, 3), ("neuron", 7, 1.0, 2), ("input", 0, 1.0), ("input", 1, 1.0)],
            *[("input", 2, 1.0), ("bias", 0.5)],
        ],
    )
    twin = permuted(genome, np.random.default_rng(3))
    assert twin.to_dict() != genome.to_dict()
    variant = remove_connection(genome, np.random.default_rng(0))  # same hidden set {7}
    assert variant.hidden_neurons() == genome.hidden_neurons() == {7}
    chosen = select(
        [Individual(twin, -0.4), Individual(genome, -0.5), Individual(variant, -0.6)],
        max_copies=1,
        max_similar=2,
    )
    assert [c.fitness for c in chosen] == [-0.4, -0.6]  # the copy gives its slot to the variant
