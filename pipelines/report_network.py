"""A picture of an EANT2 network from its genome JSON (matplotlib only, no graphviz).

DESIGN.md, "Common Genetic Encoding: the linear genome": a genome is the concatenation of the
output neurons' sub-genomes; a neuron of arity k is followed by its k children (sub-genomes);
other genes are inputs, biases and forward/recurrent jumpers (a jumper's ``id`` is its source
neuron). Read back to front with a stack, as the evaluator does, the genes give each neuron its
incoming links. This module reads the JSON form directly (``{"n_inputs", "n_outputs",
"activation", "genes": [...]}``), so the report needs nothing but the artifact.

Layout: inputs (and one bias node, if any bias gene) in the bottom row, outputs in the top row,
each hidden neuron at 1 + the deepest of its children and forward-jumper sources; neurons in a row
are ordered by the mean x of what feeds them, then (top-down) of what they feed. Edge width grows
with |weight|.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch

from pipelines.report_figures import PAGE

KINDS = ("neuron", "input", "bias", "forward", "recurrent")
EDGE_STYLE: dict[str, dict[str, Any]] = {
    "input": {"color": "#4c72b0", "ls": "-", "rad": 0.0, "alpha": 0.4, "name": "input"},
    "neuron": {"color": "#333333", "ls": "-", "rad": 0.0, "alpha": 0.85, "name": "neuron → neuron"},
    "bias": {"color": "#55a868", "ls": "-", "rad": 0.0, "alpha": 0.85, "name": "bias"},
    "forward": {"color": "#dd8452", "ls": "--", "rad": 0.3, "alpha": 0.9, "name": "forward jumper"},
    "recurrent": {"color": "#8172b3", "ls": ":", "rad": -0.4, "alpha": 0.9, "name": "recurrent"},
}


@dataclasses.dataclass(frozen=True)
class Link:
    """An incoming link of a neuron: ``source`` is a neuron id, an input index, or None (bias)."""

    kind: str
    source: int | None
    weight: float


@dataclasses.dataclass(frozen=True)
class Structure:
    """A genome as neurons with incoming links; ``outputs[j]`` is the id of output neuron j."""

    n_inputs: int
    n_outputs: int
    activation: dict[str, str]
    genes: int
    links: dict[int, tuple[Link, ...]]
    outputs: tuple[int, ...]

    @property
    def hidden(self) -> list[int]:
        return sorted(set(self.links) - set(self.outputs))


def parse_genome(data: Any) -> Structure:
    """Genome JSON -> Structure; ValueError naming the gene and what is wrong if malformed."""
    if not isinstance(data, dict) or not isinstance(data.get("genes"), list):
        raise ValueError("genome JSON must be an object with a 'genes' list")
    n_inputs, n_outputs = data.get("n_inputs"), data.get("n_outputs")
    if not isinstance(n_inputs, int) or not isinstance(n_outputs, int) or n_outputs < 1:
        raise ValueError(f"n_inputs={n_inputs!r}, n_outputs={n_outputs!r}: need integers >= 1")
    links: dict[int, tuple[Link, ...]] = {}
    stack: list[Link] = []
    for index in reversed(range(len(data["genes"]))):
        gene = data["genes"][index]
        kind = gene.get("kind") if isinstance(gene, dict) else None
        weight = gene.get("weight") if isinstance(gene, dict) else None
        if kind not in KINDS or not isinstance(weight, int | float) or not math.isfinite(weight):
            raise ValueError(f"gene {index}: {gene!r}: need kind in {KINDS} and a finite weight")
        source = gene.get("id")
        if kind != "bias" and not isinstance(source, int):
            raise ValueError(f"gene {index}: {kind} gene needs an integer 'id', got {source!r}")
        if kind == "input" and not 0 <= source < n_inputs:
            raise ValueError(f"gene {index}: input {source} outside 0..{n_inputs - 1}")
        if kind == "neuron":
            arity = gene.get("arity")
            if not isinstance(arity, int) or not 1 <= arity <= len(stack):
                raise ValueError(
                    f"gene {index}: neuron {source} has arity {arity!r}; "
                    f"1..{len(stack)} children follow it"
                )
            if source in links:
                raise ValueError(f"gene {index}: neuron id {source} appears twice")
            links[source] = tuple(stack.pop() for _ in range(arity))
        stack.append(Link(kind, None if kind == "bias" else source, float(weight)))
    outputs = tuple(int(k.source or 0) for k in reversed(stack) if k.kind == "neuron")
    if len(stack) != n_outputs or len(outputs) != n_outputs:
        raise ValueError(
            f"the genes form {len(stack)} top-level sub-genomes, not {n_outputs} output neurons"
        )
    for neuron, incoming in links.items():
        for link in incoming:
            if link.kind in ("forward", "recurrent") and link.source not in links:
                raise ValueError(f"neuron {neuron}: {link.kind} jumper from unknown {link.source}")
    activation = data.get("activation") or {}
    return Structure(n_inputs, n_outputs, dict(activation), len(data["genes"]), links, outputs)


def _levels(structure: Structure) -> dict[int, int]:
    """Depth of every neuron: 1 + the deepest neuron feeding it forward (inputs are depth 0)."""
    level: dict[int, int] = {}
    for start in structure.links:
        path: set[int] = set()
        todo = [start]
        while todo:
            neuron = todo[-1]
            if neuron in level:
                todo.pop()
                continue
            feeders = [
                link.source
                for link in structure.links[neuron]
                if link.kind in ("neuron", "forward") and link.source is not None
            ]
            missing = [f for f in feeders if f not in level]
            if not missing:
                level[neuron] = 1 + max((level[f] for f in feeders), default=0)
                path.discard(neuron)
                todo.pop()
                continue
            if any(f in path for f in missing):
                raise ValueError(f"neuron {neuron}: forward jumpers form a cycle")
            path.add(neuron)
            todo.extend(missing)
    return level


def layout(structure: Structure) -> dict[tuple[str, int], tuple[float, float]]:
    """Positions of ``("input", i)``, ``("bias", 0)``, ``("neuron", id)`` in [0, 1] x [0, top]."""
    level = _levels(structure)
    top = max(level.values())  # reached by an output: a hidden neuron always has a parent
    position: dict[tuple[str, int], tuple[float, float]] = {}
    uses_bias = any(link.kind == "bias" for ls in structure.links.values() for link in ls)
    slots = structure.n_inputs + uses_bias
    for i in range(structure.n_inputs):
        position[("input", i)] = ((i + 0.5) / slots, 0.0)
    if uses_bias:
        position[("bias", 0)] = ((slots - 0.5) / slots, 0.0)
    rows = {row: [n for n in structure.hidden if level[n] == row] for row in range(1, top)}
    rows[top] = list(structure.outputs)

    def place(row: int, key: Any) -> None:
        rows[row].sort(key=key)
        for k, neuron in enumerate(rows[row]):
            position[("neuron", neuron)] = ((k + 0.5) / len(rows[row]), float(row))

    for row in range(1, top):  # bottom-up: under what feeds them (children, jumper sources)
        place(row, lambda n: _mean_x(structure.links[n], position))
    place(top, structure.outputs.index)
    users: dict[int, list[Link]] = {n: [] for n in structure.links}
    for neuron, incoming in structure.links.items():
        for link in incoming:
            if link.kind in ("neuron", "forward") and link.source is not None:
                users[link.source].append(Link("neuron", neuron, link.weight))
    for row in range(top - 1, 0, -1):  # then top-down: under what they feed, to uncross links
        place(row, lambda n: (_mean_x(users[n], position), _mean_x(structure.links[n], position)))
    return position


def _mean_x(links: Sequence[Link], position: dict[tuple[str, int], tuple[float, float]]) -> float:
    """Mean x of the placed ends of ``links`` (recurrent ones ignored); 0.5 if none."""
    xs = [position[_node(k)][0] for k in links if k.kind != "recurrent" and _node(k) in position]
    return sum(xs) / len(xs) if xs else 0.5


def _node(link: Link) -> tuple[str, int]:
    if link.kind == "input":
        return ("input", int(link.source or 0))
    if link.kind == "bias":
        return ("bias", 0)
    return ("neuron", int(link.source or 0))


def draw_network(ax: Axes, structure: Structure) -> dict[str, int]:
    """Draw nodes and links on ``ax``; returns the number of edges drawn of each kind."""
    position = layout(structure)
    heaviest = max((abs(k.weight) for ls in structure.links.values() for k in ls), default=1.0)
    counts = dict.fromkeys(EDGE_STYLE, 0)
    for neuron, incoming in structure.links.items():
        head = position[("neuron", neuron)]
        for link in incoming:
            style = EDGE_STYLE[link.kind]
            width = 0.4 + 2.4 * abs(link.weight) / (heaviest or 1.0)
            ax.add_patch(
                FancyArrowPatch(
                    position[_node(link)],
                    head,
                    arrowstyle="-|>",
                    mutation_scale=7,
                    connectionstyle=f"arc3,rad={style['rad']}",
                    color=style["color"],
                    ls=style["ls"],
                    lw=width,
                    alpha=style["alpha"],
                    shrinkA=7,
                    shrinkB=7,
                    zorder=1,
                    gid=f"edge:{link.kind}",
                )
            )
            counts[link.kind] += 1
    _nodes(ax, structure, position)
    top = int(max(y for _, y in position.values()))
    ax.set(xlim=(-0.1, 1.02), ylim=(-0.45, top + 0.45), xticks=[], yticks=[])
    for row in range(top + 1):
        name = "inputs" if row == 0 else "outputs" if row == top else f"hidden,\ndepth {row}"
        ax.text(-0.095, row, name, ha="left", va="center", fontsize=9, style="italic")
    for side in ("top", "right", "bottom", "left"):
        ax.spines[side].set_visible(False)
    handles = [
        Line2D([], [], color=s["color"], ls=s["ls"], lw=1.6, label=f"{s['name']} ({counts[k]})")
        for k, s in EDGE_STYLE.items()
        if counts[k]
    ]
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), title="links")
    return counts


def _nodes(
    ax: Axes, structure: Structure, position: dict[tuple[str, int], tuple[float, float]]
) -> None:
    outputs = {neuron: j for j, neuron in enumerate(structure.outputs)}
    # Hidden neurons are numbered h1, h2, ... bottom-up, left to right: their genome ids are
    # random 31-bit numbers (eant2.mutation), unreadable in a drawing.
    hidden = sorted(
        (xy[1], xy[0], key)
        for (kind, key), xy in position.items()
        if kind != "input" and kind != "bias" and key not in outputs
    )
    number = {key: n for n, (_, _, key) in enumerate(hidden, start=1)}
    for (kind, key), (x, y) in position.items():
        if kind == "input":
            text, face, marker = f"x{key}", "#dddddd", "s"
        elif kind == "bias":
            text, face, marker = "1", "#cce5cc", "s"
        elif key in outputs:
            text, face, marker = f"y{outputs[key]}", "#f2c45f", "o"
        else:
            text, face, marker = f"h{number[key]}", "#a6cbe3", "o"
        ax.plot(x, y, marker, ms=19, mfc=face, mec="black", mew=0.8, zorder=3, gid=f"node:{kind}")
        ax.text(x, y, text, ha="center", va="center", fontsize=7, zorder=4)


def network_figure(structure: Structure, caption: str) -> Figure:
    """The network page: the drawing, titled with ``caption`` and the genome's make-up."""
    fig = Figure(figsize=PAGE, layout="constrained")
    ax = fig.subplots()
    counts = draw_network(ax, structure)
    activation = ", ".join(f"{k} {v}" for k, v in sorted(structure.activation.items()))
    fig.suptitle(
        f"{caption}\n{structure.genes} genes, {len(structure.hidden)} hidden neurons, "
        f"{sum(counts.values())} links; activation: {activation or 'not stated'}"
    )
    return fig


def message_figure(title: str, message: str) -> Figure:
    """A page that says why something could not be drawn (instead of an empty page)."""
    fig = Figure(figsize=PAGE, layout="constrained")
    fig.suptitle(title)
    fig.text(0.5, 0.5, message, ha="center", va="center", wrap=True)
    return fig
