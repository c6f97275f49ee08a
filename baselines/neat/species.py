"""Speciation without the genome distances that cannot change its outcome.

The paper's NEAT runs one species: ``compatibility_threshold`` (1e9) is far above any distance
two genomes can have, yet neat-python's ``DefaultSpeciesSet.speciate`` still computes about
2 x population genome distances a generation (a Python loop over both genomes' genes each), all
to learn that everyone joins the one species. ``OneSpeciesSet``, through neat-python's
documented extension point (``species_set_type``), skips them when the outcome is certain and
gives identical species; when it skips and why the result is the same: ``OneSpeciesSet``.
"""

from __future__ import annotations

from typing import Any

from neat.species import DefaultSpeciesSet, Species


def distance_bound(genome_config: Any) -> float:
    """The largest ``DefaultGenome.distance`` two genomes of ``genome_config`` can have.

    A homologous node differs by at most the ranges of bias, response and time constant plus 1
    each for activation and aggregation, a connection by the weight range plus 1 for the
    enabled flag (times ``compatibility_weight_coefficient``); each part (nodes, connections) is
    normalised by the larger genome, so it is at most the larger of that gene bound and twice
    ``compatibility_disjoint_coefficient``. neat-python clamps every value to its range.
    """
    gc = genome_config

    def spread(name: str) -> float:
        return float(getattr(gc, f"{name}_max_value")) - float(getattr(gc, f"{name}_min_value"))

    weight = float(gc.compatibility_weight_coefficient)
    disjoint = 2.0 * float(gc.compatibility_disjoint_coefficient)
    node = weight * (spread("bias") + spread("response") + spread("time_constant") + 2.0)
    connection = weight * (spread("weight") + 1.0)
    return max(node, disjoint) + max(connection, disjoint)


class OneSpeciesSet(DefaultSpeciesSet):
    """``DefaultSpeciesSet`` that skips the distances of a certain single species.

    It is ``neat.Config``'s ``species_set_type`` and changes nothing else. When one species is
    certain (at most one species exists, no reporter is listening, since neat-python reports
    the mean and sd of the distances it computed, and ``distance_bound``, the largest distance
    the genome config allows, is below the threshold) it does what
    ``DefaultSpeciesSet.speciate`` does with the distances it needs and no more: the new
    representative is still the genome closest to the old one (those distances are computed,
    ties to the lowest key, as ``min`` breaks them there), and every other genome joins in
    ascending key order. Species keys, representatives, members and their order, and
    ``genome_to_species`` come out identical; otherwise it calls neat-python's own
    ``speciate``. Tested: a seeded run gives the identical history and state with either class.
    """

    def speciate(self, config: Any, population: dict[int, Any], generation: int) -> None:
        threshold = self.species_set_config.compatibility_threshold
        listening = bool(getattr(self.reporters, "reporters", ()))
        certain = distance_bound(config.genome_config) < threshold
        if len(self.species) > 1 or listening or not certain or not population:
            super().speciate(config, population, generation)
            return
        unspeciated = sorted(population)
        if self.species:  # the new representative: the genome closest to the old one
            ((sid, old),) = self.species.items()
            rep = old.representative
            distances = [rep.distance(population[gid], config.genome_config) for gid in unspeciated]
            new_rid = unspeciated[distances.index(min(distances))]
        else:  # the first genome founds the species
            sid, new_rid = next(self.indexer), unspeciated[0]
        members = [new_rid, *(gid for gid in unspeciated if gid != new_rid)]
        s = self.species.get(sid)
        if s is None:
            s = Species(sid, generation)
            self.species[sid] = s
        self.genome_to_species = dict.fromkeys(members, sid)
        s.update(population[new_rid], {gid: population[gid] for gid in members})
