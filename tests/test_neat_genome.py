"""``FastGenome`` is neat-python's ``DefaultGenome``, bit for bit, only faster.

Seeded NEAT runs with either genome class give the identical history, population (every node
and connection attribute, the genes' attribute order, keys, fitness) and ``random`` state; so
do single crossovers, mutations and distances of seeded evolved genomes under settings that
exercise every branch (node and connection growth, disabling, bias/response mutation and
replacement, clamping, uniform initialisation). Uncovered configs are refused.
"""

from __future__ import annotations

import random
from typing import Any

import neat
import numpy as np
import pytest
from neat.genome import DefaultGenome
from neat.innovation import InnovationTracker

from baselines.neat import NEAT, NEATParams
from baselines.neat.config import neat_config
from baselines.neat.genome import FastGenome, check_config
from eant2.tasks.visual_servoing import load_task

#: Growth, disabling and perturbation far above the paper's rates: every branch is taken.
GROWTH = {
    "conn_add_prob": 0.4,
    "node_add_prob": 0.25,
    "enabled_mutate_rate": 0.1,
    "weight_mutate_rate": 0.5,
}
#: Also bias and response drawn, perturbed (clamped at a tight range) and replaced; uniform init.
EVERYTHING = GROWTH | {
    "bias_init_stdev": 1.0,
    "bias_mutate_rate": 0.3,
    "bias_replace_rate": 0.1,
    "bias_mutate_power": 0.8,
    "bias_min_value": -1.0,
    "bias_max_value": 1.0,
    "response_init_stdev": 0.5,
    "response_mutate_rate": 0.2,
    "response_replace_rate": 0.2,
    "response_mutate_power": 0.3,
    "weight_init_type": "uniform",
    "weight_min_value": -1.5,
    "weight_max_value": 1.5,
    "weight_mutate_power": 2.0,
}


def genes(genome: Any) -> tuple[Any, ...]:
    """Everything a genome holds, with dict order and gene classes (``==`` on floats: exact)."""

    def gene(g: Any) -> tuple[Any, ...]:
        return (type(g), tuple(g.__dict__.items()))

    return (
        genome.key,
        genome.fitness,
        tuple((k, gene(g)) for k, g in genome.nodes.items()),
        tuple((k, gene(g)) for k, g in genome.connections.items()),
    )


def _run(params: NEATParams, genome_type: type, generations: int) -> tuple[Any, list[Any]]:
    algorithm = NEAT(params, genome_type)
    state = algorithm.init(load_task(), np.random.default_rng(11))
    history = []
    for _ in range(generations):
        state, metrics = algorithm.step(state)
        history.append(metrics)
    return state, history


def assert_same_run(params: NEATParams, generations: int) -> Any:
    ours, history = _run(params, FastGenome, generations)
    theirs, expected = _run(params, DefaultGenome, generations)
    assert history == expected
    assert ours.random_state == theirs.random_state
    assert list(ours.population) == list(theirs.population)
    for key, genome in ours.population.items():
        assert type(genome) is FastGenome and type(theirs.population[key]) is DefaultGenome
        assert genes(genome) == genes(theirs.population[key])
    assert genes(ours.best) == genes(theirs.best)
    assert (ours.next_genome_key, ours.next_node_key, ours.innovations) == (
        theirs.next_genome_key,
        theirs.next_node_key,
        theirs.innovations,
    )
    return ours


@pytest.mark.parametrize(("pop_size", "generations"), [(30, 60), (150, 15)])
def test_grown_runs_are_identical(pop_size: int, generations: int) -> None:
    state = assert_same_run(NEATParams(pop_size=pop_size, **GROWTH), generations)
    sizes = [len(g.nodes) for g in state.population.values()]
    assert max(sizes) > 6  # hidden nodes were added: the structural paths ran
    disabled = sum(not c.enabled for g in state.population.values() for c in g.connections.values())
    assert disabled > 0


@pytest.mark.slow
@pytest.mark.parametrize("pop_size", [150, 30])
def test_paper_settings_300_generations_are_identical(pop_size: int) -> None:
    assert_same_run(NEATParams(pop_size=pop_size), 300)


def test_every_attribute_branch_is_identical() -> None:
    assert_same_run(NEATParams(pop_size=30, **EVERYTHING), 40)


def _evolved(params: NEATParams, generations: int) -> tuple[list[Any], Any]:
    """Seeded evolved genomes (stock classes) with distinct fitness, and the genome config."""
    state, _ = _run(params, DefaultGenome, generations)
    genomes = list(state.population.values())
    for genome, fitness in zip(genomes, np.random.default_rng(0).random(len(genomes)), strict=True):
        genome.fitness = -float(fitness)  # the next generation is not evaluated yet
    return genomes, neat_config(params, DefaultGenome).genome_config


@pytest.mark.parametrize("settings", [GROWTH, EVERYTHING], ids=["growth", "everything"])
def test_single_crossover_mutate_distance_are_identical(settings: dict[str, Any]) -> None:
    params = NEATParams(pop_size=40, **settings)
    genomes, config = _evolved(params, 25)
    pick = random.Random(3)
    for trial in range(150):
        a, b = pick.choice(genomes), pick.choice(genomes)
        if trial % 5 == 0:  # equal fitness: neat-python takes genome2 as the fitter parent
            b.fitness = a.fitness
        seed = pick.getrandbits(64)
        children = []
        for cls in (DefaultGenome, FastGenome):
            random.seed(seed)
            config.node_indexer = None
            config.innovation_tracker = InnovationTracker(10_000)
            child = cls(trial)
            child.configure_crossover(a, b, config)
            crossed = genes(child)
            child.mutate(config)
            children.append((crossed, genes(child), random.getstate(), child))
        (c1, m1, r1, g1), (c2, m2, r2, g2) = children
        assert c1 == c2 and m1 == m2 and r1 == r2
        other = pick.choice(genomes)
        assert FastGenome.distance(g2, other, config) == DefaultGenome.distance(g1, other, config)
        assert FastGenome.distance(a, b, config) == DefaultGenome.distance(a, b, config)


def test_a_cyclic_parent_takes_neat_pythons_cycle_tests() -> None:
    """Never made by feed-forward NEAT; if given one, FastGenome drops what neat-python drops."""
    params = NEATParams(pop_size=30, **GROWTH)
    genomes, config = _evolved(params, 20)
    parent = max(genomes, key=lambda g: len(g.connections))
    (i, o), gene = next((k, g) for k, g in parent.connections.items() if k[0] >= 0)
    back = gene.copy()
    back.key, back.innovation = (o, i), 99_999
    parent.connections[(o, i)] = back  # a 2-cycle
    parent.fitness = 1.0
    results = []
    for cls in (DefaultGenome, FastGenome):
        random.seed(1)
        child = cls(0)
        child.configure_crossover(parent, genomes[0], config)
        results.append((genes(child), random.getstate()))
    assert results[0] == results[1]
    assert len(results[0][0][3]) < len(parent.connections)  # neat-python dropped a gene


def test_uncovered_configs_are_refused_in_one_line() -> None:
    params = NEATParams(single_structural_mutation=True)
    with pytest.raises(ValueError, match=r"single_structural_mutation=True") as info:
        neat_config(params)
    assert "\n" not in str(info.value)
    assert neat_config(params, DefaultGenome).genome_type is DefaultGenome  # stock still runs
    config = neat_config(NEATParams(), DefaultGenome).genome_config

    class OtherNode(neat.genes.DefaultNodeGene):
        pass

    config.node_gene_type = OtherNode
    try:
        with pytest.raises(ValueError, match="gene types OtherNode"):
            check_config(config)
    finally:
        config.node_gene_type = neat.genes.DefaultNodeGene
    with pytest.raises(ValueError, match="allowed: FastGenome"):
        neat_config(NEATParams(), object)


def test_neat_runs_on_fast_genome_by_default() -> None:
    assert neat_config(NEATParams()).genome_type is FastGenome
    state = NEAT(NEATParams(pop_size=10)).init(load_task(), np.random.default_rng(0))
    assert all(type(g) is FastGenome for g in state.population.values())


def test_acyclic_agrees_with_neat_pythons_creates_cycle() -> None:
    from neat.graphs import creates_cycle

    from baselines.neat.genome import _acyclic

    rng = random.Random(0)
    for _ in range(500):
        edges = [(rng.randrange(-2, 6), rng.randrange(0, 6)) for _ in range(rng.randrange(9))]
        edges = list(dict.fromkeys(edges))
        built: list[tuple[int, int]] = []
        expected = True
        for edge in edges:  # acyclic iff no edge closes a cycle with those before it
            if creates_cycle(built, edge):
                expected = False
            built.append(edge)
        assert _acyclic({e: None for e in edges}) is expected


def test_bench_side_by_side_agrees_and_restores_what_it_times() -> None:
    from baselines.neat.species import OneSpeciesSet
    from pipelines.bench.neat import our_generation_ms, stock_vs_fast

    originals = (neat.DefaultReproduction.reproduce, OneSpeciesSet.speciate)
    figures = stock_vs_fast(load_task(), 30, evolved=5, measured=3)  # raises if they diverge
    assert (neat.DefaultReproduction.reproduce, OneSpeciesSet.speciate) == originals
    for name in ("stock", "fast"):
        parts = figures[name]
        assert parts["reproduction_cpu_ms"] > 0 and parts["evaluation_cpu_ms"] > 0
        split = sum(parts[f"{k}_cpu_ms"] for k in ("reproduction", "speciation", "evaluation"))
        assert 0 < split < 1.5 * parts["step_cpu_ms"]  # medians of parts: near the step's
    assert our_generation_ms(load_task(), 10, evolved=2, measured=2)["step_cpu_ms"] > 0
