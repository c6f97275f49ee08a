"""Controller files: the JSON formats a saved controller comes in, and their loaders.

A controller JSON file is told apart by its top-level keys: an EANT2 genome (what an EANT2
run logs as ``best/genome.json``, ``Genome.to_dict``) or a format another installed package
declares as an entry point of the group ``eant2.controller_formats`` (this project's pyproject
declares NEAT's ``best/neat_genome.json``), loaded when a file is read, so this library names
no other package. Every problem with a file is one ``ValueError`` naming the file and the
fault. This module is imported, never run: ``python -m eant2.evaluate`` runs as ``__main__``,
and a ``Format`` declared by another package must be the very class checked here.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from eant2.genome import Genome, read_json
from eant2.protocol import Controller

__all__ = [
    "EANT2_FORMAT",
    "ENTRY_POINTS",
    "Format",
    "LoadedController",
    "LoadedPolicy",
    "formats",
    "load_controller",
    "load_genome",
    "load_policy",
]


@dataclasses.dataclass(frozen=True)
class LoadedController:
    """A controller read from JSON: its format, the callable, its shape, size and hidden."""

    kind: str
    controller: Controller
    n_inputs: int
    n_outputs: int
    size: int
    hidden: int


@dataclasses.dataclass(frozen=True)
class LoadedPolicy:
    """A network read from JSON as an episodic policy (``eant2.episodic.Policy``) and the
    weights to run it with (``(n_weights,)``; empty for a format whose genome holds them)."""

    kind: str
    policy: Any
    weights: Any
    n_inputs: int
    n_outputs: int
    size: int


@dataclasses.dataclass(frozen=True)
class Format:
    """A controller JSON format: the top-level keys that identify it and its loader, a
    ``"module:function"`` taking the parsed JSON and returning a ``LoadedController``;
    ``exporter`` (optional), one taking the parsed JSON and a dtype and returning its ONNX
    model (``python -m eant2.export``); ``policy`` (optional), one taking the parsed JSON and
    returning a ``LoadedPolicy``, for episodic tasks (``python -m eant2.evaluate --task``)."""

    kind: str
    keys: tuple[str, ...]
    loader: str
    exporter: str | None = None
    policy: str | None = None


#: EANT2's own controller JSON format.
EANT2_FORMAT = Format(
    "EANT2 genome",
    ("genes",),
    "eant2.controllers:load_genome",
    policy="eant2.controllers:genome_policy",
)
#: The entry-point group through which installed packages declare their formats.
ENTRY_POINTS = "eant2.controller_formats"


def formats() -> tuple[Format, ...]:
    """EANT2's format, then every format installed packages declare (``ENTRY_POINTS``, by
    name), tried in this order; a declared object that is not a ``Format`` -> ValueError."""
    declared = []
    for point in sorted(importlib.metadata.entry_points(group=ENTRY_POINTS), key=lambda p: p.name):
        try:
            value = point.load()
        except (ImportError, AttributeError) as error:
            raise ValueError(f"controller format {point.name} ({point.value}): {error}") from None
        if not isinstance(value, Format):
            raise ValueError(f"controller format {point.name} ({point.value}) is not a Format")
        declared.append(value)
    return (EANT2_FORMAT, *declared)


def load_genome(data: Mapping[str, Any]) -> LoadedController:
    """An EANT2 genome in its JSON form (docs/design.md), validated by ``Genome.from_dict``."""
    from eant2.algorithm import GenomeController

    genome = Genome.from_dict(data)
    return LoadedController(
        "EANT2 genome",
        GenomeController(genome),
        genome.n_inputs,
        genome.n_outputs,
        len(genome),
        len(genome.hidden_neurons()),
    )


def genome_policy(data: Mapping[str, Any]) -> LoadedPolicy:
    """An EANT2 genome in its JSON form as an episodic policy: its compiled network."""
    from eant2.network import compile

    genome = Genome.from_dict(data)
    return LoadedPolicy(
        "EANT2 genome",
        compile(genome),
        genome.weights,
        genome.n_inputs,
        genome.n_outputs,
        len(genome),
    )


def _loader(format: Format, name: str | None = None) -> Callable[[Mapping[str, Any]], Any]:
    target = format.loader if name is None else name
    module, _, function = target.partition(":")
    try:
        loader: Callable[[Mapping[str, Any]], Any] = getattr(
            importlib.import_module(module), function
        )
    except (ImportError, AttributeError) as error:
        raise ValueError(f"the {format.kind} loader {target} is not available: {error}") from None
    return loader


def _format_of(path: Path, data: Any) -> Format:
    known_formats = formats()
    for format in known_formats:
        if isinstance(data, Mapping) and all(key in data for key in format.keys):
            return format
    known = "; ".join(f"{f.kind} (keys {', '.join(f.keys)})" for f in known_formats)
    raise ValueError(f"genome file {str(path)!r} is no controller JSON; known: {known}")


def load_controller(path: Path) -> LoadedController:
    """The controller of a JSON file of one of ``formats()``; ValueError (one line) otherwise."""
    data = read_json(path)
    format = _format_of(path, data)
    try:
        loaded: LoadedController = _loader(format)(data)
    except ValueError as error:
        raise ValueError(f"genome file {str(path)!r}: {error}") from None
    return loaded


def load_policy(path: Path) -> LoadedPolicy:
    """The network of a JSON file of one of ``formats()`` as an episodic policy; ValueError
    (one line) for a file of no format, or of one that declares no ``policy`` loader."""
    data = read_json(path)
    format = _format_of(path, data)
    if format.policy is None:
        raise ValueError(f"genome file {str(path)!r}: a {format.kind} cannot run episodes")
    try:
        loaded: LoadedPolicy = _loader(format, format.policy)(data)
    except ValueError as error:
        raise ValueError(f"genome file {str(path)!r}: {error}") from None
    return loaded
