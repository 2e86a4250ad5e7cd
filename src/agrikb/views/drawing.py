"""Pictures of a run: the 3D scene and the world graph, drawn with matplotlib and networkx.

The plotting libraries are an optional extra (``pip install 'agrikb[plot]'``) and are imported only
when a picture is drawn; :func:`require_plotting` says which extra is missing. Figures are drawn on
matplotlib's Agg canvas, without pyplot, so no window or global state is involved.

What is drawn comes from public data only: the simulator's true positions, disturbances and moves,
the run's trace, and the world model's objects and relations (values read with ``WorldModel.values``).
"""

from __future__ import annotations

import importlib
import io
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from rdflib import RDF

from ..decision.machine import Step
from ..errors import InputError, MissingExtraError
from ..kb.namespace import AGK
from ..kb.relations import format_vector
from ..kb.world import ASSERTED, INFERRED, WorldModel
from ..sim.campaign import CampaignResult
from ..sim.simulation import Disturbance, Move, Simulator

if TYPE_CHECKING:  # only for annotations; the libraries are imported lazily
    import networkx as nx
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.axes3d import Axes3D

PLOT_EXTRA = "pip install 'agrikb[plot]'"
PLOT_MODULES = ("matplotlib", "networkx", "scipy")  # scipy: networkx's Kamada-Kawai layout
LAYOUT_EXACT = 80  # parts of the graph up to this many objects get the Kamada-Kawai layout
FORMATS = (".svg", ".png")

ORIGIN_COLOURS = {"nominal": "#1f77b4", "measured": "#ff7f0e", "derived": "#9467bd"}
KIND_COLOURS = {"VisualOcclusion": "#7fc97f", "SpatialOcclusion": "#a6761d", "StemObstruction": "#e7298a"}
MORE_COLOURS = ("#66a61e", "#e6ab02", "#666666", "#1b9e77", "#7570b3", "#d95f02")
CATEGORY_STYLE = {  # node colour and marker per kind of object
    "robot": ("#4d4d4d", "s"),
    "plant organ": ("#2ca02c", "o"),
    "environment": ("#bcbd22", "D"),
    "other": ("#17becf", "^"),
}
ROUTE_COLOUR, BLOCKED_COLOUR = "#000000", "#d62728"
HYPOTHESIS_COLOUR = "#b15928"  # an undecided detection and its candidates
PART_COLOUR, CONNECTION_COLOUR, PHYSICAL_COLOUR = "#7f7f7f", "#8c564b", "#000000"


def require_plotting() -> None:
    """Import matplotlib, networkx and scipy, or raise :class:`MissingExtraError` naming the extra to install."""
    missing = []
    for module in PLOT_MODULES:
        try:
            importlib.import_module(module)
        except ImportError:
            missing.append(module)
    if missing:
        verb = "is" if len(missing) == 1 else "are"
        raise MissingExtraError(f"drawing needs {', '.join(missing)}, which {verb} not installed; install the "
                                f"plot extra: {PLOT_EXTRA}")


def check_format(path: str | Path) -> str:
    """The image format of ``path`` (``svg`` or ``png``) from its extension, or an :class:`InputError`."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise InputError(f"{path}: unknown image format {suffix or '(no extension)'!r}; expected .svg or .png")
    return suffix[1:]


def _figure(width: float, height: float) -> Figure:
    require_plotting()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)  # the Agg canvas, explicitly: no pyplot, no display
    return fig


def _key_colours() -> list[tuple[int, int, int]]:
    named = [*ORIGIN_COLOURS.values(), *KIND_COLOURS.values(), *MORE_COLOURS,
             *(c for c, _ in CATEGORY_STYLE.values()), ROUTE_COLOUR, BLOCKED_COLOUR, PART_COLOUR, CONNECTION_COLOUR,
             "#ffffff", "#333333"]
    return list(dict.fromkeys((int(c[1:3], 16), int(c[3:5], 16), int(c[5:7], 16)) for c in named))


def _to_palette(im: Any) -> Any:
    """``im`` with 256 colours: every colour the legends use, exactly, and the image's own most
    representative others (median cut), so that a colour drawn on only a few pixels keeps its hue."""
    from PIL import Image

    keys = _key_colours()
    rest = im.quantize(colors=256 - len(keys), method=Image.Quantize.MEDIANCUT).getpalette() or []
    others = [tuple(rest[i:i + 3]) for i in range(0, min(len(rest), 3 * (256 - len(keys))), 3)]
    palette = Image.new("P", (1, 1))
    palette.putpalette([c for rgb in keys + others for c in rgb] + [0] * 3 * (256 - len(keys) - len(others)))
    return im.quantize(palette=palette, dither=Image.Dither.NONE)


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 100) -> Path:
    """Write ``fig`` as SVG or PNG, chosen by the extension of ``path``; a PNG is reduced to a
    256-colour palette (with Pillow, which matplotlib depends on), about a third of the size, keeping
    the colours of the legend exact."""
    fmt = check_format(path)
    path = Path(path)
    try:
        if fmt == "png":
            from PIL import Image

            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=dpi)
            buf.seek(0)
            with Image.open(buf) as im:
                _to_palette(im.convert("RGB")).save(path, optimize=True)
        else:
            fig.savefig(path, format=fmt, dpi=dpi)
    except OSError as e:
        raise InputError(f"{path}: cannot write: {e.strerror or e}") from None
    return path


# --------------------------------------------------------------------------- what the scene shows


@dataclass(frozen=True, eq=False, kw_only=True)
class Leg(Move):
    """One commanded motion of the robot as the simulator ran it, with the query step that ran it."""

    step: int
    crossing: np.ndarray | None = None  # where a blocked motion meets its blocking disturbance


@dataclass(frozen=True, eq=False)
class Belief:
    """A topographic relation value the robot held, drawn from where its source truly was."""

    source: str
    target: str
    anchor: np.ndarray
    vector: np.ndarray
    origin: str
    step: int | None  # the query step that wrote it; None for prior knowledge
    covariance: np.ndarray | None = None  # of the value, world axes, m^2


#: How many standard deviations a belief's drawn uncertainty spans.
SIGMAS = 2.0


def ellipsoid_rings(centre: np.ndarray, covariance: np.ndarray, sigmas: float = SIGMAS,
                    points: int = 48) -> list[np.ndarray]:
    """Three rings (``points`` x 3 arrays) outlining the ellipsoid of ``covariance`` at ``sigmas``
    standard deviations around ``centre``: one in each plane of two of its principal axes."""
    values, vectors = np.linalg.eigh((covariance + covariance.T) / 2)
    radii = sigmas * np.sqrt(np.clip(values, 0.0, None))
    t = np.linspace(0.0, 2 * np.pi, points)
    rings = []
    for i, j in ((0, 1), (1, 2), (0, 2)):
        ring = (np.outer(np.cos(t), vectors[:, i] * radii[i]) + np.outer(np.sin(t), vectors[:, j] * radii[j]))
        rings.append(centre + ring)
    return rings


def crossing_point(d: Disturbance, a: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """Where the segment from ``a`` to ``b`` meets the disturbance's plane, if it does within both."""
    m = np.column_stack([b - a, -d.u, -d.v])
    if abs(np.linalg.det(m)) < 1e-12:
        return None
    lam, s, t = np.linalg.solve(m, d.p0 - a)
    if not all(-1e-9 <= x <= 1 + 1e-9 for x in (lam, s, t)):
        return None
    return a + lam * (b - a)


def route(simulator: Simulator, steps: Sequence[Step]) -> list[Leg]:
    """The robot's motions in order, each paired with the E step of the trace that commanded it."""
    acts = [s for s in steps if s.query == "E"]
    blockers = {d.name: d for d in simulator.disturbances}
    legs = []
    for step, move in zip(acts, simulator.moves, strict=False):
        cross = None
        if move.blocked_by is not None and move.blocked_by in blockers:
            cross = crossing_point(blockers[move.blocked_by], move.start, move.end)
        legs.append(Leg(step=step.step, crossing=cross, **{f.name: getattr(move, f.name) for f in fields(Move)}))
    return legs


def standing(simulator: Simulator, steps: Sequence[Step]) -> Iterator[tuple[Step, np.ndarray]]:
    """Each step with where the robot truly stood during it (after the motions of the steps before)."""
    here = simulator.start.copy()
    moves = iter(simulator.moves)
    for s in steps:
        if s.query == "E":
            move = next(moves, None)
            if move is not None and move.success:
                here = move.end.copy()
        yield s, here.copy()


def beliefs(world: WorldModel, simulator: Simulator, steps: Sequence[Step]) -> list[Belief]:
    """The relation values that informed the run: the prior (nominal) value of every topographic
    relation, from its source's true starting position, and every value a detection measured or
    derived (query C), from where the robot truly stood at that step.

    Values rewritten only because the robot moved (the shift after each E) are left out: the route
    shows that motion, and the provenance section lists every revision."""
    out = []
    for rel in world.relations("topographic"):
        oldest = world.values(rel.source, rel.target)[-1]
        anchor = simulator.start if rel.source == simulator.robot else simulator.positions.get(rel.source)
        if oldest.origin == "nominal" and oldest.vector is not None and anchor is not None:
            out.append(Belief(rel.source, rel.target, np.array(anchor), oldest.vector, "nominal", None,
                              world.covariance_of(oldest.iri)))
    for s, here in standing(simulator, steps):
        if s.query == "C" and s.conclusion == "successful" and s.relation and s.vector is not None:
            out.append(Belief(*s.relation, here, np.array(s.vector), "measured", s.step,
                              np.array(s.covariance) if s.covariance is not None else None))
            if s.derived:
                source, target = s.derived["relation"]
                cov = s.derived.get("covariance")
                out.append(Belief(source, target, here, np.array(s.derived["vector"]), "derived", s.step,
                                  np.array(cov) if cov is not None else None))
    return out


@dataclass(frozen=True, eq=False)
class Discovery:
    """An object a scan made: where the robot believed it was when it found it (drawn from where the
    robot truly stood), and the step."""

    name: str
    position: np.ndarray
    covariance: np.ndarray | None
    step: int


@dataclass(frozen=True, eq=False)
class OpenHypothesis:
    """An ambiguous detection still undecided: where it was seen (its target's true position plus
    its offset from the believed target) and its candidates with their weights."""

    position: np.ndarray
    candidates: tuple[tuple[str, float], ...]


def discoveries(world: WorldModel, simulator: Simulator, steps: Sequence[Step]) -> list[Discovery]:
    """The objects the run's scans made, each where its first (measured) value put it."""
    out = []
    for s, here in standing(simulator, steps):
        for name in (s.scan or {}).get("created", []):
            first = world.values(simulator.robot, name)[-1] if world.has_object(name) else None
            if first is not None and first.vector is not None:
                out.append(Discovery(name, here + first.vector, world.covariance_of(first.iri), s.step))
    return out


def open_hypotheses(world: WorldModel, simulator: Simulator) -> list[OpenHypothesis]:
    """Every ambiguous detection no later one has decided, with its weighted candidates."""
    from rdflib import Literal

    from ..kb.namespace import AGK
    from ..kb.world import PROVENANCE

    prov = world.graph(PROVENANCE)
    by_detection: dict[Any, list[tuple[str, float]]] = {}
    for h in world.hypotheses():
        by_detection.setdefault(h.detection, []).append((h.candidate, h.weight))
    out = []
    for det, candidates in sorted(by_detection.items()):
        target = prov.value(det, AGK.relativeTo)
        parts = [prov.value(det, p) for p in (AGK.offsetX, AGK.offsetY, AGK.offsetZ)]
        if target is None or not all(isinstance(p, Literal) for p in parts):
            continue
        anchor = simulator.positions.get(world.name(target))
        if anchor is None:
            continue
        offset = np.array([float(p) for p in parts if isinstance(p, Literal)])
        out.append(OpenHypothesis(anchor + offset, tuple(candidates)))
    return out


def kind_names(d: Disturbance) -> str:
    """The disturbance's kinds as one label, e.g. ``SpatialOcclusion + VisualOcclusion``."""
    return " + ".join(sorted(k.fragment or str(k) for k in d.kinds))


def kind_colours(disturbances: Sequence[Disturbance]) -> dict[str, str]:
    """A colour for each combination of kinds that occurs, the same one for the same kinds."""
    out: dict[str, str] = {}
    spare = iter(MORE_COLOURS * 4)
    for d in disturbances:
        label = kind_names(d)
        if label not in out:
            out[label] = KIND_COLOURS.get(label) or next(spare)
    return out


# --------------------------------------------------------------------------- the 3D scene


def _same_segment(a: np.ndarray, v: np.ndarray, b: np.ndarray, w: np.ndarray) -> bool:
    """Whether ``a + [0, 1] v`` and ``b + [0, 1] w`` are the same segment, either way round."""
    return bool(np.allclose(a, b) and np.allclose(v, w) or np.allclose(a, b + w) and np.allclose(v, -w))


def scene_figure(world: WorldModel, simulator: Simulator, steps: Sequence[Step], title: str = "") -> Figure:
    """The scene in 3D: objects at their true positions, the disturbances, the robot's route step by
    step (blocked motions dashed, up to where they were stopped) and the relation values of
    :func:`beliefs`, coloured by origin."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = _figure(11, 8.5)
    ax: Axes3D = fig.add_axes((0.0, 0.02, 0.68, 0.92), projection="3d")  # typed as the 2D Axes it derives from
    legs = route(simulator, steps)
    believed = beliefs(world, simulator, steps)
    robot = simulator.robot
    points = [p for n, p in simulator.positions.items() if n != robot] + simulator.route()
    for d in simulator.disturbances:
        points += [d.p0, d.p0 + d.u, d.p0 + d.v, d.p0 + d.u + d.v]
    pts = np.array(points)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = float(max(np.max(hi - lo), 1.0))
    nudge = 0.025 * span

    colours = kind_colours(simulator.disturbances)
    for d in simulator.disturbances:
        corners = [d.p0, d.p0 + d.u, d.p0 + d.u + d.v, d.p0 + d.v]
        colour = colours[kind_names(d)]
        ax.add_collection3d(Poly3DCollection([corners], facecolors=colour, edgecolors=colour, alpha=0.35,
                                             linewidths=1.5))

    # Route legs first: a relation value along the same segment is then shifted aside, so both show.
    drawn: list[tuple[np.ndarray, np.ndarray]] = [(leg.start, leg.end - leg.start) for leg in legs]
    for b in believed:
        if float(np.linalg.norm(b.vector)) < 1e-9:
            continue
        start, shifts = b.anchor.copy(), 0
        for a, v in drawn:  # the same segment drawn already: shift this one aside so both show
            if _same_segment(a, v, start, b.vector):
                shifts += 1
                side = np.cross(b.vector, [0.0, 0.0, 1.0])
                side = side if np.linalg.norm(side) > 1e-9 else np.array([1.0, 0.0, 0.0])
                start = start + 2 * nudge * side / np.linalg.norm(side)
        drawn.append((start, b.vector))
        colour = ORIGIN_COLOURS.get(b.origin, "#999999")
        ax.quiver(*start, *b.vector, color=colour, linewidth=1.6, arrow_length_ratio=min(0.3, 0.35 / max(
            float(np.linalg.norm(b.vector)), 1e-9)))
        mid = start + (0.55, 0.3, 0.75)[shifts % 3] * b.vector  # labels of parallel arrows apart
        when = f", step {b.step}" if b.step is not None else ""
        ax.text(*mid, f"{b.source}→{b.target}{when}", fontsize=7, color=colour)
        if b.covariance is not None:  # where the target may be, at 2 sigma, around the arrow's tip
            for ring in ellipsoid_rings(start + b.vector, b.covariance):
                ax.plot(*ring.T, color=colour, linewidth=0.7, alpha=0.7, gid="uncertainty")

    found = discoveries(world, simulator, steps)
    for made in found:
        ax.scatter(*made.position, color="white", marker="D", s=60, depthshade=False, edgecolors=ORIGIN_COLOURS.get(
            "measured", "#333333"), linewidths=1.5, gid="discovered")
        ax.text(*(made.position + [nudge, -nudge, -nudge]), f"{made.name} (found, step {made.step})", fontsize=8,
                color=ORIGIN_COLOURS.get("measured", "#333333"))
        if made.covariance is not None:
            for ring in ellipsoid_rings(made.position, made.covariance):
                ax.plot(*ring.T, color=ORIGIN_COLOURS.get("measured", "#333333"), linewidth=0.7, alpha=0.7,
                        gid="uncertainty")
    pending = open_hypotheses(world, simulator)
    for h in pending:
        ax.scatter(*h.position, color=HYPOTHESIS_COLOUR, marker="o", s=50, depthshade=False, gid="hypothesis")
        for name, weight in h.candidates:
            other = simulator.positions.get(name)
            if other is not None:
                ax.plot(*np.column_stack([h.position, other]), color=HYPOTHESIS_COLOUR, linewidth=1,
                        linestyle=":", gid="hypothesis")
                ax.text(*((h.position + other) / 2), f"{weight:.2f}", fontsize=7, color=HYPOTHESIS_COLOUR)

    waypoints = simulator.route()
    for leg in legs:
        if leg.success:
            ax.plot(*np.column_stack([leg.start, leg.end]), color=ROUTE_COLOUR, linewidth=2.6, alpha=0.8)
            ax.quiver(*leg.start, *(leg.end - leg.start), color=ROUTE_COLOUR, linewidth=0,
                      arrow_length_ratio=min(0.35, 0.4 / max(float(np.linalg.norm(leg.end - leg.start)), 1e-9)))
            label_at = leg.start + 0.4 * (leg.end - leg.start)
            ax.text(*(label_at + [0, 0, nudge]), f"{leg.step}: {leg.skill} → {leg.target}", fontsize=8,
                    fontweight="bold", color=ROUTE_COLOUR)
        else:
            stop = leg.crossing if leg.crossing is not None else leg.end
            ax.plot(*np.column_stack([leg.start, stop]), color=BLOCKED_COLOUR, linewidth=2.2, linestyle="--")
            ax.plot(*np.column_stack([stop, leg.end]), color=BLOCKED_COLOUR, linewidth=1, linestyle=":")
            ax.scatter(*stop, color=BLOCKED_COLOUR, marker="X", s=90, depthshade=False)
            ax.text(*(stop + [0, 0, -2.5 * nudge]), f"{leg.step}: {leg.skill} → {leg.target} blocked",
                    fontsize=8, fontweight="bold", color=BLOCKED_COLOUR)

    for name, p in sorted(simulator.positions.items()):
        if name == robot:
            continue
        colour, marker = CATEGORY_STYLE[category(world, name)]
        ax.scatter(*p, color=colour, marker=marker, s=70, depthshade=False, edgecolors="black")
        ax.text(*(p + [nudge, nudge, nudge]), name, fontsize=10, fontweight="bold")
    ax.scatter(*waypoints[0], color=CATEGORY_STYLE["robot"][0], marker="s", s=90, depthshade=False,
               edgecolors="black")
    ax.text(*(waypoints[0] + [nudge, nudge, -3 * nudge]), f"{robot} (start)", fontsize=10, fontweight="bold")
    if len(waypoints) > 1:
        ax.scatter(*waypoints[-1], color="white", marker="*", s=260, depthshade=False, edgecolors="black")

    lo, hi = lo - 2 * nudge, hi + 2 * nudge
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo), zoom=1.05)  # metres are metres along every axis
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.view_init(elev=16, azim=-140)

    handles: list[Any] = []
    if any(leg.success for leg in legs):
        handles.append(Line2D([], [], color=ROUTE_COLOUR, linewidth=2.6, label="robot's route (step: skill)"))
    if any(not leg.success for leg in legs):
        handles.append(Line2D([], [], color=BLOCKED_COLOUR, linewidth=2.2, linestyle="--", marker="X",
                              label="blocked motion, stopped at ×"))
    handles += [Line2D([], [], color=c, linewidth=2, label=f"{o} relation value") for o, c in ORIGIN_COLOURS.items()]
    if any(b.covariance is not None for b in believed):
        handles.append(Line2D([], [], color="#555555", linewidth=0.7, label=f"its uncertainty ({SIGMAS:g} sigma)"))
    if found:
        handles.append(Line2D([], [], color="white", marker="D", markeredgecolor=ORIGIN_COLOURS.get("measured"),
                              linestyle="", label="object a scan found"))
    if pending:
        handles.append(Line2D([], [], color=HYPOTHESIS_COLOUR, marker="o", linestyle=":",
                              label="undecided detection: its candidates (weight)"))
    handles += [Patch(facecolor=colours[kind_names(d)], edgecolor=colours[kind_names(d)], alpha=0.5,
                      label=f"{kind_names(d)}:\n  {d.name}") for d in simulator.disturbances]
    cats = sorted({category(world, n) for n in simulator.positions if world.has_object(n)} | {"robot"})
    handles += [Line2D([], [], color=CATEGORY_STYLE[c][0], marker=CATEGORY_STYLE[c][1], linestyle="",
                       markeredgecolor="black", markersize=8, label=c) for c in cats]
    if len(waypoints) > 1:
        handles.append(Line2D([], [], color="white", marker="*", markersize=14, markeredgecolor="black",
                              linestyle="", label=f"{robot} at the end"))
    fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.68, 0.9), fontsize=9, frameon=True,
               title="legend", title_fontsize=10)
    fig.text(0.69, 0.16, "Objects at their true (simulated) positions.\nRelation values: the prior ones, and those\n"
             "each detection wrote (step number), drawn\nfrom where the robot truly stood. Values\n"
             "rewritten when the robot moved are in\nthe provenance, not drawn.", fontsize=8, va="top",
             color="#333333")
    if title:
        fig.suptitle(title, fontsize=13, x=0.05, ha="left")
    return fig


# --------------------------------------------------------------------------- the world graph


def category(world: WorldModel, name: str) -> str:
    """Which kind of object for styling: robot, plant organ, environment or other."""
    if not world.has_object(name):
        return "other"
    if world.is_a(name, AGK.RobotComponent):
        return "robot"
    if world.is_a(name, AGK.PlantOrgan):
        return "plant organ"
    if world.is_a(name, AGK.EnvironmentObject):
        return "environment"
    return "other"


def _class_label(world: WorldModel, name: str) -> str:
    cls = world.graph(ASSERTED).value(world.iri(name), RDF.type)
    return getattr(cls, "fragment", "") or ""


def world_graph(world: WorldModel) -> nx.MultiDiGraph:
    """The world model as a networkx graph: a node per object (``category``, ``cls``), and edges of
    ``kind`` partOf (part to whole; ``inferred`` when only the reasoner concluded it, reduced to the
    nearest whole), connection (``label`` attachedTo or connects, ``origin``), topographic (``vector``,
    ``origin``) and physical (``model``)."""
    require_plotting()
    import networkx as nx
    from rdflib import URIRef

    world.ensure_inferred()
    g = nx.MultiDiGraph()
    for name in world.objects():
        g.add_node(name, category=category(world, name), cls=_class_label(world, name))
    asserted, inferred = world.graph(ASSERTED), world.graph(INFERRED)

    def pairs(graph: Any) -> set[tuple[str, str]]:
        out = set()
        for part, whole in graph.subject_objects(AGK.partOf):
            out.add((part, whole))
        for whole, part in graph.subject_objects(AGK.hasPart):
            out.add((part, whole))
        names = set()
        for part, whole in out:
            if isinstance(part, URIRef) and isinstance(whole, URIRef) and (part, AGK.name, None) in asserted \
                    and (whole, AGK.name, None) in asserted:
                names.add((world.name(part), world.name(whole)))
        return names

    stated = pairs(asserted)
    every = stated | pairs(inferred)
    parts = nx.DiGraph(list(every))
    if nx.is_directed_acyclic_graph(parts):
        parts = nx.transitive_reduction(parts)
    for part, whole in sorted(set(parts.edges()) | stated):
        g.add_edge(part, whole, kind="partOf", inferred=(part, whole) not in stated)
    for rel in world.relations("topological"):
        prop = asserted.value(rel.iri, AGK.connection)
        label = getattr(prop, "fragment", None) or "connects"
        g.add_edge(rel.source, rel.target, kind="connection", label=label, origin=rel.origin)
    for rel in world.relations("topographic"):
        g.add_edge(rel.source, rel.target, kind="topographic", vector=rel.vector, origin=rel.origin)
    for rel in world.relations("physical"):
        model = getattr(rel.model, "fragment", None) or str(rel.model)
        g.add_edge(rel.source, rel.target, kind="physical", model=model, origin=rel.origin)
    return g


def _layout(g: nx.MultiDiGraph) -> dict[str, np.ndarray]:
    """Node positions: a spring layout per connected part of the graph (seeded, so the same world
    gives the same picture), the parts side by side, largest first, each scaled by its size."""
    import networkx as nx

    simple = nx.Graph()
    simple.add_nodes_from(g.nodes)
    simple.add_edges_from(g.edges())  # one spring per pair of objects, however many edges join them
    parts = sorted((sorted(c) for c in nx.connected_components(simple)), key=lambda c: (-len(c), c[0]))
    pos: dict[str, np.ndarray] = {}
    x = 0.0
    for nodes in parts:
        sub = simple.subgraph(nodes)
        size = float(np.sqrt(len(nodes)))
        if len(nodes) == 1:
            local = {nodes[0]: np.zeros(2)}
        else:
            # Kamada-Kawai spreads small graphs evenly; it is quadratic, so big parts get a spring layout.
            local = nx.kamada_kawai_layout(sub, scale=size / 2) if len(nodes) <= LAYOUT_EXACT else \
                nx.spring_layout(sub, k=2.0 / size, iterations=100, seed=7, scale=size / 2)
        xs = [float(p[0]) for p in local.values()]
        shift = x - min(xs)
        for n, p in local.items():
            pos[n] = np.array([float(p[0]) + shift, float(p[1])])
        x += (max(xs) - min(xs)) + 1.2
    return pos


def graph_figure(world: WorldModel, title: str = "") -> Figure:
    """The world graph: objects coloured by kind, part-of edges grey (dashed where inferred),
    connections brown, topographic relations coloured by origin and labelled with their vector,
    physical relations black."""
    import networkx as nx
    from matplotlib.lines import Line2D

    g = world_graph(world)
    n = max(len(g), 1)
    fig = _figure(min(16, 7 + 0.35 * n), min(12, 5.5 + 0.25 * n))
    ax = fig.add_axes((0.01, 0.01, 0.72, 0.9))
    ax.set_axis_off()
    ax.margins(0.1)
    pos = _layout(g)
    for cat, (colour, marker) in CATEGORY_STYLE.items():
        nodes = [v for v, d in g.nodes(data=True) if d["category"] == cat]
        if nodes:
            nx.draw_networkx_nodes(g, pos, nodelist=nodes, node_color=colour, node_shape=marker, node_size=700,
                                   edgecolors="black", alpha=0.9, ax=ax)
    labels = {v: f"{v}\n({d['cls']})" if d["cls"] else v for v, d in g.nodes(data=True)}
    ys = [float(p[1]) for p in pos.values()] or [0.0]
    below = 0.055 * max(max(ys) - min(ys), 1.0)  # names under the markers, so both stay visible
    label_pos = {v: (float(p[0]), float(p[1]) - below) for v, p in pos.items()}
    nx.draw_networkx_labels(g, label_pos, labels=labels, font_size=8, ax=ax, verticalalignment="top",
                            bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})

    seen: dict[frozenset[str], int] = {}
    edge_labels: dict[float, dict[tuple[str, str], str]] = {}
    edge_label_colours: dict[float, str] = {}
    for a, b, data in g.edges(data=True):
        key = frozenset((a, b))
        i = seen.get(key, 0)
        seen[key] = i + 1
        rad = [0.0, 0.25, -0.25, 0.45, -0.45][i % 5]
        style = f"arc3,rad={rad}"
        kind = data["kind"]
        if kind == "partOf":
            colour, line, arrow, width = PART_COLOUR, "dashed" if data["inferred"] else "solid", "-|>", 1.4
            text = ""
        elif kind == "connection":
            colour, line, arrow, width = CONNECTION_COLOUR, "solid", "-", 2.5
            text = f"{data['label']} ({data['origin']})" if data["origin"] else data["label"]
        elif kind == "topographic":
            colour, line, arrow, width = ORIGIN_COLOURS.get(data["origin"], "#999999"), "solid", "-|>", 1.8
            text = format_vector(data["vector"]) if data["vector"] is not None else ""
        else:
            colour, line, arrow, width = PHYSICAL_COLOUR, "dotted", "-|>", 1.8
            text = data["model"]
        nx.draw_networkx_edges(g, pos, edgelist=[(a, b)], edge_color=colour, style=line, width=width,
                               arrows=True, arrowstyle=arrow, arrowsize=14, connectionstyle=style, node_size=700,
                               ax=ax)
        if text:
            edge_labels.setdefault(rad, {})[(a, b)] = text
            edge_label_colours[rad] = "#333333"
    for rad, lab in edge_labels.items():
        nx.draw_networkx_edge_labels(g, pos, edge_labels=lab, font_size=7, connectionstyle=f"arc3,rad={rad}",
                                     font_color=edge_label_colours[rad], ax=ax,
                                     bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.8})

    handles: list[Any] = [Line2D([], [], color=PART_COLOUR, linewidth=1.4, marker=">", label="partOf (asserted)"),
                          Line2D([], [], color=PART_COLOUR, linewidth=1.4, linestyle="--", marker=">",
                                 label="partOf (inferred)"),
                          Line2D([], [], color=CONNECTION_COLOUR, linewidth=2.5, label="connection (label: kind)")]
    handles += [Line2D([], [], color=c, linewidth=1.8, marker=">", label=f"topographic, {o}\n  [x, y, z] in m")
                for o, c in ORIGIN_COLOURS.items()]
    if any(d["kind"] == "physical" for _, _, d in g.edges(data=True)):
        handles.append(Line2D([], [], color=PHYSICAL_COLOUR, linestyle=":", label="physical (model)"))
    cats = sorted({d["category"] for _, d in g.nodes(data=True)})
    handles += [Line2D([], [], color=CATEGORY_STYLE[c][0], marker=CATEGORY_STYLE[c][1], linestyle="",
                       markeredgecolor="black", markersize=9, label=c) for c in cats]
    fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.74, 0.92), fontsize=9, title="legend",
               title_fontsize=10)
    if title:
        fig.suptitle(title, fontsize=13, x=0.02, ha="left")
    return fig


# --------------------------------------------------------------------------- a campaign

#: How the map marks what became of a truss: harvested, given up (a ripe truss), or an unripe one
#: left on the plant.
OUTCOME_COLOURS = {"harvested": "#2ca02c", "given up": "#d62728", "unripe": "#bcbd22"}
POLICY_COLOURS = ("#1f77b4", "#ff7f0e", "#7f7f7f", "#2ca02c", "#9467bd", "#8c564b")


def campaign_map_figure(result: CampaignResult) -> Figure:
    """The row seen from the aisle, one panel per policy: each plant's stem and its trusses at
    their true heights, a truss green where the policy harvested it, red where it gave it up and
    yellow-green where it was unripe (and not harvested), and what stood in the way (leaves,
    another stem, an intertwined plant) in their colours."""
    row = result.row
    panels = list(result.results.items())
    fig = _figure(max(8.0, 0.22 * row.campaign.plants + 3), 1.7 * len(panels) + 0.8)
    ys = [float(p[1]) for p in row.positions.values()]
    for k, (policy, res) in enumerate(panels, 1):
        ax = fig.add_subplot(len(panels), 1, k)
        done = {o.truss: o for o in res.outcomes if o.own}
        for t in row.trusses:
            stem, truss = row.positions[t.stem], row.positions[t.name]
            ax.plot([stem[1], stem[1]], [0, truss[2] + 0.1], color="#8c6d31", linewidth=1, zorder=1)
            o = done.get(t.name)
            kind = "harvested" if o is not None and o.harvested else "given up" if t.ripe else "unripe"
            colour = OUTCOME_COLOURS[kind]
            ax.scatter([truss[1]], [truss[2]], color=colour, s=28, zorder=3, edgecolors="#333333", linewidths=0.4)
        for d in row.disturbances:
            kind = sorted(str(c).rsplit("#", 1)[-1] for c in d.kinds)[0]
            corners = np.array([d.p0, d.p0 + d.u, d.p0 + d.u + d.v, d.p0 + d.v, d.p0])
            ax.plot(corners[:, 1], corners[:, 2], color=KIND_COLOURS.get(kind, "#666666"), linewidth=1.5, zorder=2)
        lost = res.given_up()
        words = ", ".join(f"{n} {r}" for r, n in lost.items()) or "nothing given up"
        ripe = sum(1 for t in row.trusses if t.ripe)
        ax.set_title(f"{policy}: {res.harvested} of {ripe} ripe harvested ({words})", fontsize=9, loc="left")
        ax.set_xlim(min(ys) - 0.3, max(ys) + 0.3)
        ax.set_ylabel("height (m)", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.axes[-1].set_xlabel("along the row (m)", fontsize=8)
    handles = [_marker(c, label) for label, c in OUTCOME_COLOURS.items()]
    handles += [_line(c, k) for k, c in KIND_COLOURS.items()]
    fig.legend(handles=handles, loc="upper right", fontsize=7, ncol=len(handles))
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    return fig


def _marker(colour: str, label: str) -> Any:
    from matplotlib.lines import Line2D

    return Line2D([], [], marker="o", linestyle="", color=colour, markeredgecolor="#333333", label=label)


def _line(colour: str, label: str) -> Any:
    from matplotlib.lines import Line2D

    return Line2D([], [], color=colour, linewidth=1.5, label=label)


def harvest_curve_figure(result: CampaignResult) -> Figure:
    """Trusses harvested against simulated time, one line per policy."""
    fig = _figure(8.0, 3.6)
    ax = fig.add_subplot(1, 1, 1)
    for k, (policy, res) in enumerate(result.results.items()):
        times, counts, n = [0.0], [0], 0
        for o in res.outcomes:
            n += o.harvested
            times.append(o.finished_s / 60)
            counts.append(n)
        ax.step(times, counts, where="post", color=POLICY_COLOURS[k % len(POLICY_COLOURS)], label=str(policy))
    ax.set_xlabel("simulated time (min)", fontsize=8)
    ax.set_ylabel("trusses harvested", fontsize=8)
    ax.tick_params(labelsize=7)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def draw_world(world: WorldModel, path: str | Path, title: str = "") -> Path:
    """Draw the world graph of ``world`` to ``path`` (.svg or .png)."""
    check_format(path)
    return save_figure(graph_figure(world, title), path)


__all__ = ["PLOT_EXTRA", "MissingExtraError", "require_plotting", "check_format", "save_figure", "Leg", "Belief",
           "route", "beliefs", "crossing_point", "scene_figure", "world_graph", "graph_figure", "draw_world",
           "category", "campaign_map_figure",
           "harvest_curve_figure"]
