"""A picture of a network, drawn from its genome with matplotlib (no graphviz, no pyplot).

``draw_network(genome)`` returns a matplotlib ``Figure`` (``fig.savefig("net.png")``), or draws
on a given ``Axes``. matplotlib is needed only here and imported when drawing: ``pip install
'eant2[draw]'``. ``from_genome`` turns a genome into a ``Structure``, each neuron with its
incoming links, so other encodings (the report's NEAT networks) can be drawn by building a
``Structure`` of their own; where each node goes: ``layout``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from eant2.genes import KIND_NAMES
from eant2.genome import Genome

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["Link", "Structure", "draw_network", "draw_structure", "from_genome", "layout"]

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
    """A genome as neurons with incoming links; ``outputs[j]`` is the id of output neuron j;
    ``levels[n]`` the row of neuron n: 1 + the deepest neuron feeding it (inputs are row 0)."""

    n_inputs: int
    n_outputs: int
    activation: dict[str, str]
    genes: int
    links: dict[int, tuple[Link, ...]]
    outputs: tuple[int, ...]
    levels: dict[int, int]

    @property
    def hidden(self) -> list[int]:
        return sorted(set(self.links) - set(self.outputs))


def from_genome(genome: Genome) -> Structure:
    """The drawing's view of ``genome``: each neuron's children (in gene order) as its links.

    A genome is the concatenation of the output neurons' sub-genomes; a neuron of arity k is
    followed by its k children; other genes are inputs, biases and forward/recurrent jumpers (a
    jumper's ``id`` is its source neuron; docs/design.md, "The genome").

    The genome's own parse (``Genome.layout``) gives each gene's parent neuron and each neuron's
    topological level, so what is drawn is what the evaluator computes."""
    layout = genome.layout
    links: dict[int, list[Link]] = {int(genome.id[p]): [] for p in layout.position.values()}
    for gene, parent in enumerate(layout.parent):
        if parent < 0:
            continue
        kind = KIND_NAMES[int(genome.kind[gene])]
        source = None if kind == "bias" else int(genome.id[gene])
        links[int(genome.id[parent])].append(Link(kind, source, float(genome.weight[gene])))
    return Structure(
        n_inputs=int(genome.n_inputs),
        n_outputs=int(genome.n_outputs),
        activation={"hidden": genome.hidden_activation, "output": genome.output_activation},
        genes=len(genome),
        links={neuron: tuple(incoming) for neuron, incoming in links.items()},
        outputs=tuple(int(genome.id[root]) for root in layout.roots),
        levels={int(neuron): 1 + int(level) for neuron, level in layout.level.items()},
    )


def layout(structure: Structure) -> dict[tuple[str, int], tuple[float, float]]:
    """Positions of ``("input", i)``, ``("bias", 0)``, ``("neuron", id)`` in [0, 1] x [0, top].

    Inputs (and one bias node, if any bias gene) in the bottom row, outputs in the top row,
    each hidden neuron at 1 + the deepest of its children and forward-jumper sources; neurons
    in a row are ordered by the mean x of what feeds them, then (top-down) of what they feed.
    """
    level = structure.levels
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


def draw_structure(ax: Axes, structure: Structure) -> dict[str, int]:
    """Draw nodes and links on ``ax``; returns the number of edges drawn of each kind."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import FancyArrowPatch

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


def _matplotlib() -> Any:
    try:
        import matplotlib.figure
    except ImportError:
        raise ImportError("drawing a network needs matplotlib: pip install 'eant2[draw]'") from None
    return matplotlib.figure


def draw_network(
    network: Genome | Structure,
    ax: Axes | None = None,
    title: str | None = None,
    figsize: tuple[float, float] = (8.0, 5.0),
) -> Figure:
    """Draw a genome's network (or a ``Structure``) on ``ax``, or on a new ``Figure`` of
    ``figsize`` inches; returns the figure. The title (the figure's, or on a given ``ax`` the
    axes') is ``title`` above the network's make-up: genes, hidden neurons, links, activations."""
    structure = from_genome(network) if isinstance(network, Genome) else network
    new = ax is None
    if ax is None:
        fig = _matplotlib().Figure(figsize=figsize, layout="constrained")
        ax = fig.subplots()
    counts = draw_structure(ax, structure)
    activation = ", ".join(f"{k} {v}" for k, v in sorted(structure.activation.items()))
    text = (
        f"{structure.genes} genes, {len(structure.hidden)} hidden neurons, "
        f"{sum(counts.values())} links; activation: {activation or 'not stated'}"
    )
    text = text if title is None else f"{title}\n{text}"
    if new:
        fig.suptitle(text)
    else:
        ax.set_title(text)
    return ax.figure  # type: ignore[return-value]
