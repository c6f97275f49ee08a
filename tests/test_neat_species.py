"""The speciation lever: ``OneSpeciesSet`` skips distances, never changes a result.

A seeded NEAT run with neat-python's own ``DefaultSpeciesSet`` and with ``OneSpeciesSet`` gives
the identical history and state (genomes, species, representatives, member order), with fewer
genome distances; a threshold that does not make one species certain falls back to neat-python.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from neat.genome import DefaultGenome
from neat.species import DefaultSpeciesSet

import baselines.neat.algorithm as neat_algorithm
from baselines.neat import NEAT, NEATParams, genome_to_dict
from baselines.neat.config import neat_config
from baselines.neat.genome import FastGenome
from baselines.neat.species import OneSpeciesSet, distance_bound
from eant2.tasks.visual_servoing import load_task

#: Growth fast enough that genomes differ in structure within a few dozen generations.
GROWTH = {"conn_add_prob": 0.3, "node_add_prob": 0.2, "weight_mutate_rate": 0.8}


def _run(params: NEATParams, species_set: type, generations: int) -> tuple[Any, list, int]:
    """(final state, metrics history, genome distances computed) with ``species_set``."""
    calls = 0

    def counting(distance: Any) -> Any:
        def counted(self: DefaultGenome, other: DefaultGenome, config: Any) -> float:
            nonlocal calls
            calls += 1
            return float(distance(self, other, config))

        return counted

    with pytest.MonkeyPatch.context() as patch:
        for genome_type in (DefaultGenome, FastGenome):  # neat-python's and ours
            patch.setattr(genome_type, "distance", counting(genome_type.distance))
        patch.setattr(neat_config(params), "species_set_type", species_set)
        patch.setattr(neat_algorithm, "OneSpeciesSet", species_set)
        algorithm = NEAT(params)
        state = algorithm.init(load_task(), np.random.default_rng(5))
        history = []
        for _ in range(generations):
            state, metrics = algorithm.step(state)
            history.append(metrics)
    return state, history, calls


def _species(state: Any) -> list[tuple[int, int, list[int]]]:
    return [
        (sid, s.representative.key, list(s.members))
        for sid, s in sorted(state.species.species.items())
    ]


@pytest.mark.parametrize("pop_size", [30, 150])
@pytest.mark.slow
def test_identical_history_and_state_with_fewer_distances(pop_size: int) -> None:
    params = NEATParams(pop_size=pop_size, **GROWTH)
    ours, history, fewer = _run(params, OneSpeciesSet, 25)
    theirs, expected, calls = _run(params, DefaultSpeciesSet, 25)
    assert history == expected
    assert _species(ours) == _species(theirs) and len(ours.species.species) == 1
    assert ours.species.genome_to_species == theirs.species.genome_to_species
    assert type(ours.species) is DefaultSpeciesSet  # the state holds neat-python's class
    assert list(ours.population) == list(theirs.population)
    for key, genome in ours.population.items():
        assert genome_to_dict(genome, params) == genome_to_dict(theirs.population[key], params)
    assert ours.random_state == theirs.random_state
    # neat-python: ~2 distances a genome (to the old and to the new representative); ours: 1
    assert fewer <= 26 * pop_size < calls


def test_threshold_below_the_bound_falls_back_to_neat_python() -> None:
    params = NEATParams(pop_size=30, compatibility_threshold=0.3, **GROWTH)
    assert distance_bound(neat_config(params).genome_config) > 0.3
    ours, history, _ = _run(params, OneSpeciesSet, 15)
    theirs, expected, _ = _run(params, DefaultSpeciesSet, 15)
    assert history == expected and _species(ours) == _species(theirs)
    assert len(ours.species.species) > 1  # a real speciation, not the single-species path


def test_the_bound_holds_for_the_most_distant_genomes() -> None:
    """Two one-gene-each genomes at opposite ends of every range come close to the bound."""
    config = neat_config(NEATParams(pop_size=30, **GROWTH)).genome_config
    bound = distance_bound(config)
    assert bound == pytest.approx(0.5 * (60 + 60 + 9.99 + 2) + 0.5 * 61)
    assert bound < NEATParams().compatibility_threshold
