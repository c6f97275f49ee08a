"""``FastGenome``: neat-python's ``DefaultGenome`` with its per-gene hot loops specialised.

Reproduction (``configure_crossover`` then ``mutate`` of every child) and speciation distances
are most of a NEAT generation; neat-python spends them in generic per-attribute machinery
(``getattr``/``setattr`` by attribute name, a config lookup per attribute per gene) and in
``creates_cycle`` tests that cannot fail. ``FastGenome`` does the same work with the same
results and the same draws from ``random``, bit for bit; what each method keeps and skips is
in its docstring (docs/design.md, "The NEAT baseline").
"""

from __future__ import annotations

import functools
from random import choice, gauss, random, uniform
from typing import Any

from neat.genes import DefaultConnectionGene, DefaultNodeGene
from neat.genome import DefaultGenome
from neat.graphs import creates_cycle

__all__ = ["FastGenome", "check_config"]

NODE_ATTRIBUTES = ("bias", "response", "activation", "aggregation", "time_constant")
CONNECTION_ATTRIBUTES = ("weight", "enabled")
_SPEC = "_fast_genome_spec"


def check_config(config: Any) -> None:
    """Refuse a genome config ``FastGenome`` does not reproduce exactly (one line)."""
    node, conn = config.node_gene_type, config.connection_gene_type
    names = (
        tuple(a.name for a in node._gene_attributes),
        tuple(a.name for a in conn._gene_attributes),
    )
    problem = None
    if node is not DefaultNodeGene or conn is not DefaultConnectionGene:
        problem = f"gene types {node.__name__}/{conn.__name__}"
    elif names != (NODE_ATTRIBUTES, CONNECTION_ATTRIBUTES):
        problem = f"gene attributes {names}"
    elif config.single_structural_mutation:
        problem = "single_structural_mutation=True"
    if problem is not None:
        raise ValueError(
            f"FastGenome does not cover {problem}; allowed: DefaultNodeGene {NODE_ATTRIBUTES}, "
            f"DefaultConnectionGene {CONNECTION_ATTRIBUTES}, single_structural_mutation=False"
        )


def _float_spec(config: Any, name: str) -> tuple[Any, ...]:
    g = lambda item: getattr(config, f"{name}_{item}")  # noqa: E731
    mutate, replace = g("mutate_rate"), g("replace_rate")
    init_type = g("init_type").lower()
    if "gauss" in init_type or "normal" in init_type:
        kind = "gauss"
    elif "uniform" in init_type:
        kind = "uniform"
    else:
        kind = "unknown"  # neat-python raises when it draws; so does _init_float
    low, high = g("min_value"), g("max_value")
    mean, stdev = g("init_mean"), g("init_stdev")
    ulow, uhigh = max(low, (mean - (2 * stdev))), min(high, (mean + (2 * stdev)))
    # neat-python's `r < replace_rate + mutate_rate`, the same float sum
    return (mutate, replace + mutate, g("mutate_power"), low, high, kind, mean, stdev, ulow, uhigh)


def _init_float(spec: tuple[Any, ...]) -> Any:
    """``FloatAttribute.init_value``."""
    _, _, _, low, high, kind, mean, stdev, ulow, uhigh = spec
    if kind == "gauss":
        return max(min(gauss(mean, stdev), high), low)
    if kind == "uniform":
        return uniform(ulow, uhigh)
    raise RuntimeError("FastGenome: unknown float init_type (neat-python raises here too)")


def _mutate_float(value: Any, spec: tuple[Any, ...]) -> Any:
    """``FloatAttribute.mutate_value``."""
    r = random()
    if r < spec[0]:
        return max(min(value + gauss(0.0, spec[2]), spec[4]), spec[3])
    if r < spec[1]:
        return _init_float(spec)
    return value


def _spec(config: Any) -> dict[str, Any]:
    """The config values the hot loops read, computed once per genome config and kept on it
    (neat-python never changes a parsed config's settings; only ``node_indexer`` and
    ``innovation_tracker``, which are read live). Refuses an uncovered config."""
    spec = config.__dict__.get(_SPEC)
    if spec is None:
        check_config(config)
        mutate = config.enabled_mutate_rate
        floats = ("weight", "bias", "response", "time_constant")
        spec = {name: _float_spec(config, name) for name in floats} | {
            "enabled_if_true": mutate + config.enabled_rate_to_false_add,
            "enabled_if_false": mutate + config.enabled_rate_to_true_add,
            "activation": (config.activation_mutate_rate, config.activation_options),
            "aggregation": (config.aggregation_mutate_rate, config.aggregation_options),
            "weight_coefficient": config.compatibility_weight_coefficient,
            # our config: bias, response, time constant never mutate, nor the strings
            "nodes_fixed": all(
                (mutate_rate, either) == (0.0, 0.0)
                for mutate_rate, either, *_ in (
                    _float_spec(config, name) for name in ("bias", "response", "time_constant")
                )
            )
            and config.activation_mutate_rate <= 0
            and config.aggregation_mutate_rate <= 0,
            "disjoint_coefficient": config.compatibility_disjoint_coefficient,
        }
        setattr(config, _SPEC, spec)
    return spec


@functools.lru_cache(maxsize=4096)
def _acyclic_keys(keys: tuple[tuple[int, int], ...]) -> bool:
    """``_acyclic`` of a genome's connection keys, cached: a generation's ~``pop_size / 5``
    parents each recombine several times (the key tuple is the whole input, so a hit is exact)."""
    return _acyclic(keys)


def _acyclic(connections: Any) -> bool:
    """Whether the graph of connection keys ``(in, out)`` has no cycle (self-loops count)."""
    successors: dict[int, list[int]] = {}
    for a, b in connections:
        successors.setdefault(a, []).append(b)
    state: dict[int, int] = {}  # 1 on the path, 2 done
    for root in successors:
        if root in state:
            continue
        state[root] = 1
        stack = [(root, iter(successors[root]))]
        while stack:
            node, children = stack[-1]
            for child in children:
                seen = state.get(child)
                if seen == 1:
                    return False
                if seen is None:
                    state[child] = 1
                    stack.append((child, iter(successors.get(child, ()))))
                    break
            else:
                state[node] = 2
                stack.pop()
    return True


_new = object.__new__


def _new_connection(key: Any, innovation: int, weight: Any, enabled: Any) -> Any:
    """A ``DefaultConnectionGene`` with neat-python's attribute order (``__init__``, then
    ``_gene_attributes``) and no ``__init__`` checks (the values come from valid genes)."""
    gene = _new(DefaultConnectionGene)
    gene.key = key
    gene.innovation = innovation
    gene.weight = weight
    gene.enabled = enabled
    return gene


def _cross_connection(g1: Any, g2: Any) -> Any:
    """``BaseGene.crossover`` of two connection genes (same key and innovation); the gene as
    ``_new_connection`` builds it (inlined: this runs once per inherited connection)."""
    gene = _new(DefaultConnectionGene)
    gene.key = g1.key
    gene.innovation = g1.innovation
    gene.weight = g1.weight if random() > 0.5 else g2.weight
    enabled = g1.enabled if random() > 0.5 else g2.enabled
    if not g1.enabled or not g2.enabled:
        if random() < 0.75:
            enabled = False
    gene.enabled = enabled
    return gene


def _copy_connection(g: Any) -> Any:
    return _new_connection(g.key, g.innovation, g.weight, g.enabled)


def _cross_node(n1: Any, n2: Any) -> Any:
    """``BaseGene.crossover`` of two node genes (same key); one draw per attribute, in order."""
    gene = _new(DefaultNodeGene)
    gene.key = n1.key
    gene.bias = n1.bias if random() > 0.5 else n2.bias
    gene.response = n1.response if random() > 0.5 else n2.response
    gene.activation = n1.activation if random() > 0.5 else n2.activation
    gene.aggregation = n1.aggregation if random() > 0.5 else n2.aggregation
    gene.time_constant = n1.time_constant if random() > 0.5 else n2.time_constant
    return gene


def _copy_node(n: Any) -> Any:
    gene = _new(DefaultNodeGene)
    gene.key = n.key
    gene.bias = n.bias
    gene.response = n.response
    gene.activation = n.activation
    gene.aggregation = n.aggregation
    gene.time_constant = n.time_constant
    return gene


class FastGenome(DefaultGenome):
    """``DefaultGenome`` with the same results and random draws, faster.

    It does the same work for the gene classes ``DefaultGenome`` uses (``DefaultNodeGene``:
    bias, response, activation, aggregation, time_constant; ``DefaultConnectionGene``: weight,
    enabled); the genes it creates are instances of those classes, and every call to Python's
    ``random`` is the same call, in the same order, with the same arguments. Not changed:
    neat-python itself, ``configure_new`` (the first population), the structural mutations,
    ``Population``/``DefaultReproduction``/stagnation, and every setting. Configs it does not
    cover (other gene classes or attributes, ``single_structural_mutation``) are refused with
    one line by ``check_config``; ``neat_config(params, neat.DefaultGenome)`` runs
    neat-python's own genome. ``tests/test_neat_genome.py`` tests it against ``DefaultGenome``:
    identical histories, populations (every attribute, in order), keys and ``random`` state
    over seeded runs, 300 paper generations at population 150 and 30 among them, and single
    crossovers, mutations and distances. Speed side by side: ``python -m pipelines.bench
    --only neat`` (``stock_vs_fast``).
    """

    def configure_crossover(self, genome1: Any, genome2: Any, config: Any) -> None:
        """neat-python's crossover without its ``creates_cycle`` tests that cannot fail.

        The same parent order (fitter first, ties to ``genome2``), the same set of innovation
        numbers iterated in the same order (built by the same expression), one ``random()`` per
        gene attribute (``> 0.5`` takes the fitter parent's value) and the 75 % disable draw
        when a parent's gene is disabled; genes are built with the attributes in neat-python's
        order. Skipped: ``creates_cycle`` for each inherited connection. Every inherited key is
        a connection of the fitter parent; when that parent's graph is acyclic (checked once
        per parent structure, cached by its tuple of keys) no subset of it has a cycle, so
        neat-python's test is False for every gene. A cyclic parent (never made by feed-forward
        NEAT) takes neat-python's own ``configure_crossover``. Genes are created with
        ``object.__new__`` and their attributes assigned in ``__init__``'s then
        ``_gene_attributes``' order (the same ``__dict__``, so the same pickle), without the
        constructor's asserts (keys and innovations come from valid genes).
        """
        _spec(config)  # refuses an uncovered config before any draw
        if genome1.fitness > genome2.fitness:
            parent1, parent2 = genome1, genome2
        else:
            parent1, parent2 = genome2, genome1
        if config.feed_forward and not _acyclic_keys(tuple(parent1.connections)):
            super().configure_crossover(genome1, genome2, config)  # neat-python's cycle tests
            return
        p1 = {cg.innovation: cg for cg in parent1.connections.values()}
        p2 = {cg.innovation: cg for cg in parent2.connections.values()}
        connections = self.connections
        for innovation in set(p1.keys()) | set(p2.keys()):  # neat-python's set, same order
            cg1 = p1.get(innovation)
            if cg1 is None:
                continue  # only in the less fit parent: not inherited
            cg2 = p2.get(innovation)
            if cg2 is not None and cg1.key == cg2.key:
                new_gene = _cross_connection(cg1, cg2)
            elif cg2 is not None:  # an innovation number reused: neat-python warns
                self._collision(cg1, cg2, config)
                continue
            else:
                new_gene = _copy_connection(cg1)
            connections[new_gene.key] = new_gene
        nodes2 = parent2.nodes
        for key, ng1 in parent1.nodes.items():
            ng2 = nodes2.get(key)
            self.nodes[key] = _copy_node(ng1) if ng2 is None else _cross_node(ng1, ng2)

    def _collision(self, cg1: Any, cg2: Any, config: Any) -> None:
        """neat-python's path for two genes with one innovation number and different keys."""
        import warnings

        warnings.warn(
            f"Innovation number collision: innovation {cg1.innovation} assigned to both "
            f"{cg1.key} and {cg2.key}. Treating as disjoint genes.",
            RuntimeWarning,
            stacklevel=3,
        )
        new_gene = cg1.copy()
        if config.feed_forward and creates_cycle(list(self.connections), new_gene.key):
            return
        self.connections[new_gene.key] = new_gene

    def mutate(self, config: Any) -> None:
        """neat-python's mutation with the config values read once.

        The four structural draws and neat-python's own structural methods
        (``mutate_add_node`` etc., rare, unchanged), then per connection and per node the
        attribute mutation of neat-python's ``attributes.py``: a float attribute always draws
        ``random()``, perturbs with ``gauss(0, power)`` and clamps, or redraws by its init
        type (``gauss``/``uniform``); a bool draws only if its rate is > 0, then
        ``random() < 0.5``; a string only if its rate is > 0, then ``choice(options)``. Where
        no node attribute can change (our config: bias, response, time constant with mutate
        and replace rate 0, string rates 0), a node's mutation is its three ``random()`` draws
        (``r < 0.0`` is never true), so only those are made.
        """
        spec = _spec(config)
        if random() < config.node_add_prob:
            self.mutate_add_node(config)
        if random() < config.node_delete_prob:
            self.mutate_delete_node(config)
        if random() < config.conn_add_prob:
            self.mutate_add_connection(config)
        if random() < config.conn_delete_prob:
            self.mutate_delete_connection()
        weight = spec["weight"]
        w_mutate, w_either, w_power, w_low, w_high = weight[:5]
        if_true, if_false = spec["enabled_if_true"], spec["enabled_if_false"]
        for cg in self.connections.values():
            r = random()
            if r < w_mutate:
                cg.weight = max(min(cg.weight + gauss(0.0, w_power), w_high), w_low)
            elif r < w_either:
                cg.weight = _init_float(weight)
            rate = if_true if cg.enabled else if_false
            if rate > 0 and random() < rate:
                cg.enabled = random() < 0.5
        bias, response, time_constant = spec["bias"], spec["response"], spec["time_constant"]
        act_rate, act_options = spec["activation"]
        agg_rate, agg_options = spec["aggregation"]
        if spec["nodes_fixed"]:  # each float draws random() and keeps its value (r >= 0.0)
            for _ in range(3 * len(self.nodes)):
                random()
            return
        for ng in self.nodes.values():
            ng.bias = _mutate_float(ng.bias, bias)
            ng.response = _mutate_float(ng.response, response)
            if act_rate > 0 and random() < act_rate:
                ng.activation = choice(act_options)
            if agg_rate > 0 and random() < agg_rate:
                ng.aggregation = choice(agg_options)
            ng.time_constant = _mutate_float(ng.time_constant, time_constant)

    def distance(self, other: Any, config: Any) -> float:
        """neat-python's genome distance: the same sums in the same order (floats are added
        exactly as neat-python adds them)."""
        spec = _spec(config)
        weight_c, disjoint_c = spec["weight_coefficient"], spec["disjoint_coefficient"]
        node_distance = 0.0
        nodes1, nodes2 = self.nodes, other.nodes
        if nodes1 or nodes2:
            disjoint = sum(1 for k in nodes2 if k not in nodes1)
            for k, n1 in nodes1.items():
                n2 = nodes2.get(k)
                if n2 is None:
                    disjoint += 1
                    continue
                d = abs(n1.bias - n2.bias) + abs(n1.response - n2.response)
                d += abs(n1.time_constant - n2.time_constant)
                if n1.activation != n2.activation:
                    d += 1.0
                if n1.aggregation != n2.aggregation:
                    d += 1.0
                node_distance += d * weight_c
            node_distance = (node_distance + (disjoint_c * disjoint)) / max(
                len(nodes1), len(nodes2)
            )
        connection_distance = 0.0
        conns1, conns2 = self.connections, other.connections
        if conns1 or conns2:
            disjoint = sum(1 for k in conns2 if k not in conns1)
            for k, c1 in conns1.items():
                c2 = conns2.get(k)
                if c2 is None:
                    disjoint += 1
                    continue
                d = abs(c1.weight - c2.weight)
                if c1.enabled != c2.enabled:
                    d += 1.0
                connection_distance += d * weight_c
            connection_distance = (connection_distance + (disjoint_c * disjoint)) / max(
                len(conns1), len(conns2)
            )
        return node_distance + connection_distance
