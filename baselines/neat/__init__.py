"""The NEAT baseline (paper section 4.1; docs/design.md, "The NEAT baseline"): neat-python
2.0.0 as an ``Algorithm``, registered as ``"neat"`` on import.

One concept per module: ``algorithm`` (``NEAT``, one neat-python generation per ``step``, and
``NEATState``), ``config`` (``NEATParams``, the paper's NEAT4J settings mapped onto neat-python,
and the INI file), ``evaluate`` (a population on all tasks at once, equal to
``neat.nn.FeedForwardNetwork.activate``), ``plan`` (one structure compiled to dense numpy),
``genome`` (``FastGenome``) and ``species`` (``OneSpeciesSet``), which give neat-python's
results faster, and ``functions`` (neat-python's activations and aggregations on arrays).
"""

from baselines.neat.algorithm import (
    NEAT,
    STATE_CLASSES,
    NEATParams,
    NEATState,
    compile_genome,
    genome_to_dict,
    write_ini,
)

__all__ = [
    "NEAT",
    "STATE_CLASSES",
    "NEATParams",
    "NEATState",
    "compile_genome",
    "genome_to_dict",
    "write_ini",
]
