"""Property-based tests (hypothesis) of three entry points: the world model's write API, the scenario
loader and the command line.

1. World model: random sequences of writes (objects with odd names and classes, relations with odd
   vectors and origins, connections, parts, derivations, shifts) on a copy of the thesis' prior world.
   Each write succeeds or raises an :class:`AgrikbError` with a message; a write that fails leaves the
   asserted, inferred and provenance graphs exactly as they were (compared as sorted N-Triples).
2. Scenario loader: mutants of a valid scenario file (dropped keys, wrong types, unknown keys, bad
   vectors and disturbance kinds, missing or malformed world files, garbage bytes, truncations) are
   loaded and prepared; each is accepted or refused with an :class:`AgrikbError` naming the file.
3. Command line: argv lists from a grammar of the real subcommands and options, with generated and
   often malformed files; the exit code is 0, 1 or 2 and stderr never shows a traceback nor the
   catch-all "internal error".

The examples per property come from the ``agrikb-properties`` settings profile below: 500 each
(``AGRIKB_HYPOTHESIS_EXAMPLES`` sets another number), derandomized so that CI is reproducible; the
property that also runs the query machine on each mutant gets a fiftieth of that (10), as a run
costs about half a second. The write property runs on the default store, its names mostly those of
known objects, and counts how often each write succeeds: a property whose writes nearly all end in
an early "unknown object" tests little.

To keep 500 examples cheap, each world-model example starts from a copy of a world loaded once (the
triples are copied; nothing is parsed), and the reasoner is agrikb's default (the OWL 2 RL rules run
inside Oxigraph, milliseconds a closure).

The bugs the properties found (all fixed) are each reproduced by a short test in
``tests/regressions/test_found_by_properties.py``.
"""

from __future__ import annotations

import contextlib
import copy
import io
import os
import re
import shutil
import tempfile
import tomllib
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from decimal import Decimal
from functools import cache, reduce
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, note, settings
from hypothesis import strategies as st
from rdflib import Graph, URIRef

import agrikb.kb.world as world_module
from agrikb.cli import build_parser, main
from agrikb.errors import AgrikbError
from agrikb.kb import provenance
from agrikb.kb.namespace import AGK, ID
from agrikb.kb.provenance import Derived, Measured, Nominal
from agrikb.kb.relations import as_vector
from agrikb.kb.store import OxigraphMemoryStore
from agrikb.kb.world import ASSERTED, INFERRED, ONTOLOGY, PROVENANCE, WorldModel
from agrikb.sim.scenario import load_scenario, prepare, run_scenario
from agrikb.skills.library import SKILL

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
PRIOR = SCENARIOS / "worlds" / "thesis-prior.ttl"

# --------------------------------------------------------------------------- settings


def _examples() -> int:
    raw = os.environ.get("AGRIKB_HYPOTHESIS_EXAMPLES", "500")
    try:
        n = int(raw)
    except ValueError:
        raise ValueError(f"AGRIKB_HYPOTHESIS_EXAMPLES must be a positive integer, got {raw!r}") from None
    if n < 1:
        raise ValueError(f"AGRIKB_HYPOTHESIS_EXAMPLES must be a positive integer, got {raw!r}")
    return n


EXAMPLES = _examples()
settings.register_profile(
    "agrikb-properties",
    max_examples=EXAMPLES,
    deadline=None,
    derandomize=True,
    database=None,  # derandomized: the same examples every run, no example database needed
    print_blob=False,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                           HealthCheck.data_too_large, HealthCheck.filter_too_much],
)
# Applied per test (not loaded globally), so that other test modules keep their own settings.
PROFILE = settings.get_profile("agrikb-properties")
# The machine itself is only run on a few scenario mutants: a run costs about half a second.
RUN_PROFILE = settings(PROFILE, max_examples=max(1, EXAMPLES // 50))

# --------------------------------------------------------------------------- shared helpers

def fast_reasoner() -> contextlib.AbstractContextManager:
    """World models created inside use the default reasoner, the OWL 2 RL rules run in Oxigraph
    (milliseconds a closure; owlrl, the reference, took most of the time of these properties)."""
    return contextlib.nullcontext()


def canonical(world: WorldModel) -> dict[str, list[str]]:
    """The asserted, inferred and provenance graphs as sorted N-Triples lines (as text: a line that
    cannot be encoded is caught by :func:`unencodable`, not here)."""
    return {str(name): sorted(f"{s.n3()} {p.n3()} {o.n3()} ." for s, p, o in world.graph(name))
            for name in (ASSERTED, INFERRED, PROVENANCE)}


def unencodable(snapshot: dict[str, list[str]]) -> list[str]:
    """The lines of a snapshot that no UTF-8 file can hold (text with lone surrogates)."""
    bad = []
    for lines in snapshot.values():
        for line in lines:
            try:
                line.encode("utf-8")
            except UnicodeEncodeError:
                bad.append(line)
    return bad


def changes(before: dict[str, list[str]], after: dict[str, list[str]]) -> str:
    lines = []
    for name in before:
        old, new = set(before[name]), set(after[name])
        lines += [f"  {name} - {t}" for t in sorted(old - new)[:5]]
        lines += [f"  {name} + {t}" for t in sorted(new - old)[:5]]
    return "\n".join(lines)


def _clock() -> datetime:
    return datetime(2026, 1, 1, 8, 0, tzinfo=UTC)


def weighted(*choices: tuple[int, st.SearchStrategy]) -> st.SearchStrategy:
    """one_of with weights: the common, valid inputs more often than the odd ones. (one_of drops
    repeated branches, so each repetition is a distinct strategy object.)"""
    return st.one_of(*[s.map(_same) for w, s in choices for _ in range(w)])


def _same(x: Any) -> Any:
    return x


# --------------------------------------------------------------------------- 1. the world model

# The connected pairs and the chains of topographic relations of thesis-prior.ttl: what disconnect
# and derive can succeed on (checked when the prototype is built).
CONNECTED = [("peduncle", "stem"), ("truss", "peduncle")]
CHAINED = ["peduncle", "stem", "truss"]
# The objects of thesis-prior.ttl (checked when the prototype is built).
KNOWN = ["arm", "base", "camera", "encoders", "gripper", "origin", "peduncle", "robot", "stem", "truss",
         "wrist-sensor"]


@dataclass(frozen=True)
class Prototype:
    ontology: tuple
    asserted: tuple
    inferred: tuple
    provenance: tuple
    values: tuple[URIRef, ...]


@cache
def prototype() -> Prototype:
    """The thesis' prior world, loaded and inferred once; examples start from copies of it."""
    w = WorldModel(clock=_clock)
    w.load(PRIOR)
    w.infer()
    assert w.objects() == KNOWN, "thesis-prior.ttl changed; update KNOWN in this file"
    assert [(r.source, r.target) for r in w.relations("topological")] == CONNECTED, "update CONNECTED"
    prov = w.graph(PROVENANCE)
    values = tuple(sorted(v for v in set(prov.subjects(world_module.RDF.type, None))
                          if provenance.is_relation_value(prov, v)))
    return Prototype(tuple(w.graph(ONTOLOGY)), tuple(w.graph(ASSERTED)), tuple(w.graph(INFERRED)),
                     tuple(w.graph(PROVENANCE)), values)


def fresh_world() -> WorldModel:
    """A copy of the prototype on the default store (Oxigraph in memory, its undo journal and the
    reasoner's incremental absorb and retract): the same quads, the closure current (milliseconds)."""
    p = prototype()
    store = OxigraphMemoryStore()
    store.add(ONTOLOGY, p.ontology)
    world = WorldModel(store, clock=_clock)
    store.add(ASSERTED, p.asserted)
    store.add(INFERRED, p.inferred)
    store.add(PROVENANCE, p.provenance)
    world.mark_inferred()  # the copied closure is the prototype's: later writes are absorbed or retracted
    return world


ROBOT_IRI = ID["robot"]
TRUSS_IRI = ID["truss"]
# Names that stress the naming rules: quotes, braces, '#', newlines, padding, unicode, IRIs of this
# and other namespaces, IRIs already in use for relations, percent-escapes.
ODD_NAMES = ["", " ", "robot ", " robot", "\nleaf", "a\"b", "it's", "{x}", "}{", "#", "a#b", "line\nbreak", "tab\tx",
             "cr\r", "ü", "🍅", "日本語", "\u200b", "\x00", "<>", "a b", "%2F", "a/b", "a%20b", "\\", '"""',
             "@en", "^^xsd:string", "_:b0", "origin-robot", "stem-peduncle", "relation/topographic/robot/truss",
             "relation%2Ftopographic%2Frobot%2Ftruss", "https://w3id.org/agrikb/id/robot",
             "http://example.org/other#thing", "urn:x:y", "agk:Stem", "execution/robot/1", "robot/value/1"]
# Text for files (scenarios, argv) cannot hold lone surrogates; names given to the API can.
TEXT = st.text(st.characters(exclude_categories=("Cs",)), max_size=10)
API_TEXT = st.one_of(TEXT, st.text(st.characters(exclude_categories=()), max_size=6),
                     st.sampled_from(["leaf-\ud800", "\udcff", "a\udfffb"]))
NEW_NAMES = st.one_of(st.sampled_from(ODD_NAMES), API_TEXT, st.from_regex(r"[a-z][a-z0-9-]{0,8}", fullmatch=True))
CLASSES = st.one_of(
    st.sampled_from(["Stem", "Leaf", "Truss", "Tomato", "Robot", "Camera", "PhysicalObject", "agk:Peduncle",
                     "https://w3id.org/agrikb/ontology#Plant", "Disturbance", "VisualOcclusion", "Task", "Plan",
                     "TopographicRelation", "Stalk", "", "agk:", "agk:Stem ", " Stem", "stem", "foaf:Person",
                     "http://example.org/Foo", "http://ex.org/a b", "urn:x", "agk:agk:Stem", "#Stem"]),
    st.sampled_from([AGK.Stem, AGK.Leaf, AGK.Robot, AGK.Disturbance, URIRef("http://example.org/Stem"),
                     URIRef("")]),
    API_TEXT,
)
FINITE = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e300, max_value=1e300)
COMPONENTS = st.one_of(
    FINITE, st.integers(-10**6, 10**6), st.integers(-10**300, 10**300), st.integers(10**308, 10**400),
    st.integers(-10**400, -10**308), st.booleans(), API_TEXT, st.none(),
    st.sampled_from([float("nan"), float("inf"), -float("inf"), "1.5", " 2 ", "nan", "1e999", Decimal("NaN"),
                     Decimal("sNaN"), Decimal("1e999"), Decimal("0.1"), 1 + 2j, np.float32(1.5), np.int64(3),
                     np.float64("nan"), [1.0], (), {}]),
)
ODD_VECTORS = st.one_of(
    st.tuples(FINITE, FINITE, FINITE),
    st.lists(FINITE, min_size=3, max_size=3).map(np.array),
    st.lists(st.integers(-5, 5), min_size=3, max_size=3),
    st.lists(COMPONENTS, min_size=3, max_size=3),
    st.lists(COMPONENTS, max_size=5),
    st.sampled_from(["1,2,3", "abc", "", "123", b"123", None, 5, 3.0, True, {"x": 1, "y": 2, "z": 3}, {1, 2, 3},
                     np.zeros((3, 1)), np.zeros((1, 3)), np.zeros(0), np.array([1, 2, 3], dtype=object),
                     np.array(["a", "b", "c"]), range(3), range(4)]),
    st.builds(lambda: iter([1.0, 2.0, 3.0])),
)
VECTORS = weighted((6, st.lists(st.floats(-10, 10), min_size=3, max_size=3)), (2, ODD_VECTORS))
EXECUTIONS = st.sampled_from([ID["execution/robot/1"], ID["execution/robot/2"], ID["execution/truss/1"],
                              URIRef("urn:agrikb:no-such-execution"), ID["origin-robot/value/1"], SKILL.look])


@st.composite
def value_iris(draw: st.DrawFn) -> URIRef:
    """A relation value: one of the prototype's, one a write will create, or none at all."""
    return draw(st.one_of(
        st.deferred(lambda: st.sampled_from(prototype().values)),
        st.sampled_from([ID["relation/topographic/robot/truss/value/1"], ID["origin-robot/value/2"],
                         ID["peduncle-truss/value/2"], URIRef("urn:agrikb:no-such-value"), ID["robot"]]),
    ))


ODD_ORIGINS = st.one_of(
    st.builds(Nominal, API_TEXT),
    st.builds(Measured, EXECUTIONS),
    st.builds(Derived, st.lists(value_iris(), max_size=3).map(tuple),
              # Methods with lone surrogates are a known bug (see the end).
              st.one_of(st.just("composition"), TEXT), st.one_of(st.none(), EXECUTIONS),
              st.one_of(st.none(), st.just(ROBOT_IRI))),
    st.sampled_from([None, "nominal", 42, Nominal, ("prior",)]),
)
ORIGINS = weighted((3, st.just(Nominal())), (2, ODD_ORIGINS))
MODELS = st.sampled_from([AGK.ForceBalance, AGK.MaximumPressure, AGK.Stem, URIRef("urn:model"), ID["robot"]])
FRAMES = st.sampled_from([AGK.WorldFrame, ID["robot"], URIRef("urn:frame")])
SKILLS = st.sampled_from([SKILL.look, SKILL.move, SKILL.shake, URIRef("urn:skill:x")])


@dataclass(frozen=True)
class Op:
    """One call of the world model's write API."""

    method: str
    args: tuple
    kwargs: tuple[tuple[str, Any], ...] = ()

    def __call__(self, world: WorldModel) -> Any:
        return getattr(world, self.method)(*self.args, **dict(self.kwargs))

    def __repr__(self) -> str:
        inner = [repr(a) for a in self.args] + [f"{k}={v!r}" for k, v in self.kwargs]
        return f"world.{self.method}({', '.join(inner)})"


def _kwargs(**kw: Any) -> tuple[tuple[str, Any], ...]:
    return tuple((k, v) for k, v in kw.items() if v is not _OMIT)


_OMIT = object()


def maybe(strategy: st.SearchStrategy) -> st.SearchStrategy:
    return st.one_of(st.just(_OMIT), strategy)


# A well-formed world file that adds leaves beside the prior's stem (a load that should succeed).
LEAF_FILES = st.lists(st.integers(0, 5), min_size=1, max_size=3, unique=True).map(lambda ks: "\n".join(
    ["@prefix agk: <https://w3id.org/agrikb/ontology#> .", "@prefix : <https://w3id.org/agrikb/id/> ."]
    + [f':leaf-{k} a agk:Leaf ; agk:name "leaf-{k}" .\n:rel-leaf-{k} a agk:TopographicRelation ; agk:source :stem ; '
       f'agk:target :leaf-{k} ; agk:x {k}.0 ; agk:y 0.5 ; agk:z 1.0 .' for k in ks]))


@st.composite
def programs(draw: st.DrawFn) -> list[Op]:
    """A sequence of writes over the known objects, some new names and some unknown ones."""
    pool = draw(st.lists(NEW_NAMES, max_size=4, unique=True))
    names = weighted((16, st.sampled_from(KNOWN)), (3, st.sampled_from(pool or ["ghost"])),
                     (1, st.sampled_from(["ghost", "", "Robot", ROBOT_IRI, TRUSS_IRI, URIRef("urn:x")])),
                     (1, NEW_NAMES))
    new_objects = st.builds(lambda n, c, p: Op("add_object", (n, c), _kwargs(part_of=p)),
                            weighted((4, st.sampled_from(pool or ["spare"])), (1, NEW_NAMES),
                                     (1, st.sampled_from([None, 5, 1.5, b"leaf", ("leaf",), ROBOT_IRI,
                                                          URIRef("x-new")]))),
                            weighted((3, st.sampled_from(["Stem", "Leaf", "Truss", "agk:Tomato", AGK.Peduncle])),
                                     (1, CLASSES)),
                            maybe(st.one_of(names, st.none())))
    origins = weighted((8, st.just(Nominal())), (1, ODD_ORIGINS))
    relations = st.builds(lambda a, b, v, o, f: Op("set_relation", (a, b, v, o), _kwargs(frame=f)),
                          names, names, VECTORS, origins, maybe(FRAMES))
    # Inline world files (the generators are those of the command-line tests, below).
    loads = weighted(
        (2, st.builds(lambda text: Op("load", ("leaves.ttl",), _kwargs(data=text)), LEAF_FILES)),
        (3, st.builds(lambda text, fmt: Op("load", ("generated.ttl",), _kwargs(data=text, fmt=fmt)),
                      st.one_of(st.deferred(world_texts), st.deferred(prior_mutants), API_TEXT),
                      maybe(st.sampled_from(["turtle", "trig", "nt", "json-ld", "bogus"])))))
    # Every kind of write once in each program, in a drawn order, then a few more: Hypothesis does
    # not draw one_of's branches evenly (it repeats what it found), and a kind drawn rarely would be
    # tested little.
    kinds = [
        new_objects, relations, loads,
        st.builds(lambda a, b: Op("add_part", (a, b)), names, names),
        st.builds(lambda a, b, at, o: Op("connect", (a, b), _kwargs(attached=at, origin=o)),
                  names, names, maybe(st.booleans()), maybe(ORIGINS)),
        st.one_of(st.builds(lambda a, b: Op("disconnect", (a, b)), names, names),
                  st.sampled_from(CONNECTED).flatmap(
                      lambda pair: st.permutations(pair).map(lambda ab: Op("disconnect", tuple(ab))))),
        st.builds(lambda ab, e: Op("derive", ab, _kwargs(execution=e)),
                  weighted((3, st.permutations(CHAINED).map(lambda p: (p[0], p[1]))), (1, st.tuples(names, names))),
                  maybe(st.one_of(st.none(), EXECUTIONS))),
        st.builds(lambda n, d, e, s: Op("shift", (n, d), _kwargs(execution=e, skip=s)), names, VECTORS,
                  maybe(st.one_of(st.none(), EXECUTIONS)), maybe(st.lists(names, max_size=3))),
        st.builds(lambda a, b, m, o: Op("add_physical_relation", (a, b, m, o)), names, names,
                  weighted((4, st.sampled_from([AGK.ForceBalance, AGK.MaximumPressure])), (1, MODELS)), ORIGINS),
        st.builds(lambda s, t, r, i, out: Op("record_execution", (s, t, r), _kwargs(instruments=i, outcome=out)),
                  SKILLS, names, st.one_of(st.just("robot"), names),
                  maybe(weighted((3, st.sampled_from([["camera"], ["camera", "gripper"], []])),
                                 (1, st.lists(names, max_size=2)))),
                  maybe(weighted((4, st.sampled_from(["successful", "failed"])), (1, API_TEXT)))),
    ]
    every = [draw(kinds[k]) for k in draw(st.permutations(range(len(kinds))))]
    # New objects first, so that the later writes can use them.
    return (draw(st.lists(new_objects, max_size=len(pool))) + every
            + draw(st.lists(weighted((1, new_objects), (2, relations), (2, st.sampled_from(kinds).flatmap(_same))),
                            max_size=4)))


def _same_vector(got: np.ndarray | None, given: Any) -> bool:
    return got is not None and bool(np.allclose(got, as_vector(given), rtol=1e-12, atol=0))


def check_success(world: WorldModel, op: Op, result: Any) -> None:
    """What a write that succeeded must have done."""
    args = op.args
    if op.method == "add_object":
        assert world.has_object(args[0]) and world.iri(args[0]) == result, op
    elif op.method == "add_part":
        assert (world.iri(args[0]), AGK.partOf, world.iri(args[1])) in world.graph(ASSERTED), op
    elif op.method == "set_relation":
        assert result.kind == "topographic" and result.source == args[0] and result.target == args[1], op
        if not isinstance(args[2], Iterator):
            assert _same_vector(result.vector, args[2]), (op, result.vector)
    elif op.method == "connect":
        assert world.relation(args[0], args[1], "topological") is not None, op
    elif op.method == "disconnect":
        assert world.relation(args[0], args[1], "topological") is None, op
    elif op.method == "derive":
        assert result.origin == "derived", op
    elif op.method == "shift":
        assert all(r.origin == "derived" for r in result), op
    elif op.method == "add_physical_relation":
        assert result.model == args[2] and result.kind == "physical", op
    elif op.method == "record_execution":
        assert (result, world_module.RDF.type, AGK.SkillExecution) in world.graph(PROVENANCE), op


# How often each write succeeded and failed over the examples of the property below (it would test
# little if nearly every write ended in an early "unknown object").
WRITES: Counter[tuple[str, bool]] = Counter()


@PROFILE
@given(programs())
def test_world_writes_succeed_or_fail_with_the_world_unchanged(program: list[Op]) -> None:
    world = fresh_world()
    before = canonical(world)
    for op in program:
        note(repr(op))
        try:
            result = op(world)
        except AgrikbError as e:
            event(f"{op.method}: {type(e).__name__}")
            WRITES[(op.method, False)] += 1
            assert str(e).strip(), f"{op}: {type(e).__name__} without a message"
            after = canonical(world)
            assert after == before, f"{op} failed ({type(e).__name__}: {e}) but changed the world:\n" \
                                    f"{changes(before, after)}"
        else:
            event(f"{op.method}: ok")
            WRITES[(op.method, True)] += 1
            check_success(world, op, result)
            before = canonical(world)
            assert not unencodable(before), f"{op} wrote text no file can hold: {unencodable(before)[:2]}"


def test_the_write_property_succeeds_often_enough_with_every_write() -> None:
    """Of the writes the property above made (it runs first, in this module's order), each kind
    succeeded often enough to test what a success must do, and failed often enough to test the undo."""
    if EXAMPLES < 100 or sum(WRITES.values()) < 10 * EXAMPLES // 10:
        pytest.skip("the write property did not run in this session, or ran too few examples to count")
    methods = {m for m, _ in WRITES}
    assert methods == {"add_object", "add_part", "set_relation", "connect", "disconnect", "derive", "shift",
                       "add_physical_relation", "record_execution", "load"}, methods
    shares = {m: round(WRITES[(m, True)] / (WRITES[(m, True)] + WRITES[(m, False)]), 3) for m in methods}
    assert all(WRITES[(m, ok)] >= 10 for m in methods for ok in (True, False)), str(sorted(WRITES.items()))
    assert min(shares.values()) >= 0.1, shares


def test_the_prototype_copy_is_the_loaded_world() -> None:
    w = WorldModel(clock=_clock)
    w.load(PRIOR)
    w.infer()
    assert canonical(fresh_world()) == canonical(w)


# --------------------------------------------------------------------------- 2. the scenario loader

BASE_SCENARIO_FILE = SCENARIOS / "extension-rfid-clip.toml"
# Where the mutants' files are: the scenario's world and skill files under short names, the task
# world without blank nodes (its plan lists skolemized once), and malformed files.
RENAMES = {"worlds/thesis-prior.ttl": "prior.ttl", "worlds/thesis-task.ttl": "task.ttl",
           "extensions/clip.ttl": "clip.ttl", "extensions/rfid-scan.ttl": "rfid-scan.ttl"}


def _base_scenario() -> tuple[dict[str, Any], str]:
    text = BASE_SCENARIO_FILE.read_text(encoding="utf-8")
    for old, new in RENAMES.items():
        text = text.replace(f'"{old}"', f'"{new}"')
    return tomllib.loads(text), text


BASE, BASE_TEXT = _base_scenario()
assert BASE["world"] == ["prior.ttl", "task.ttl", "clip.ttl"] and BASE["skills"] == ["rfid-scan.ttl"]

AGK_PREFIXES = b"@prefix agk: <https://w3id.org/agrikb/ontology#> .\n@prefix : <https://w3id.org/agrikb/id/> .\n"
BROKEN_FILES = {
    "bad.ttl": b"this is not turtle .\n",
    "unknown-class.ttl": AGK_PREFIXES + b":x a agk:Nope .\n",
    "dangling.ttl": AGK_PREFIXES + b":r a agk:TopographicRelation ; agk:source :robot ; agk:target :nowhere ; "
                                   b"agk:x 1 ; agk:y 2 ; agk:z 3 .\n",
    "nan.ttl": AGK_PREFIXES + b':r2 a agk:TopographicRelation ; agk:source :robot ; agk:target :truss ; '
                              b'agk:x "NaN" ; agk:y 2 ; agk:z 3 .\n',
    "latin1.ttl": "# caf\xe9\n".encode("latin-1"),
    "empty.ttl": b"",
    "notes.txt": b"not a world\n",
    "garbage.trig": b"\x00\x01{{{",
    "bad-skill.ttl": b"@prefix agk: <https://w3id.org/agrikb/ontology#> .\n"
                     b"<urn:s> a agk:DetectionSkill .\n",
}


def _bnode_free(path: Path) -> str:
    g = Graph()
    g.parse(path, format="turtle")
    return g.skolemize(authority=str(ID), basepath=".well-known/genid/fixed/").serialize(format="turtle")


@pytest.fixture(scope="session")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    ws = tmp_path_factory.mktemp("properties")
    shutil.copy(PRIOR, ws / "prior.ttl")
    shutil.copy(SCENARIOS / "extensions" / "clip.ttl", ws / "clip.ttl")
    shutil.copy(SCENARIOS / "extensions" / "rfid-scan.ttl", ws / "rfid-scan.ttl")
    (ws / "task.ttl").write_text(_bnode_free(SCENARIOS / "worlds" / "thesis-task.ttl"), encoding="utf-8")
    for name, data in BROKEN_FILES.items():
        (ws / name).write_bytes(data)
    (ws / "subdir").mkdir()
    (ws / "tiny.ttl").write_text(TINY_WORLD, encoding="utf-8")
    return ws


def toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else toml_string(key)


def toml_string(s: str) -> str:
    out = []
    for ch in s:
        o = ord(ch)
        if ch in '"\\':
            out.append("\\" + ch)
        elif o < 0x20 or o == 0x7F:
            out.append(f"\\u{o:04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == float("inf") else "-inf" if v == -float("inf") else repr(v))
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    return v.isoformat()  # dates, times, datetimes


def toml_document(d: dict[str, Any]) -> str:
    """A TOML document (tables inline) that tomllib reads back as ``d``."""
    return "".join(f"{toml_key(k)} = {toml_value(v)}\n" for k, v in d.items())


def _paths(obj: Any, prefix: tuple = ()) -> Iterator[tuple]:
    if prefix:
        yield prefix
    items = obj.items() if isinstance(obj, dict) else enumerate(obj) if isinstance(obj, list) else ()
    for k, v in items:
        yield from _paths(v, prefix + (k,))


PATHS = list(_paths(BASE))
TABLES = [()] + [p for p in PATHS if isinstance(reduce(lambda o, k: o[k], p, BASE), dict)]
VECTOR_PATHS = [p for p in PATHS
                if p[-1] in ("p0", "u", "v", "vector") or (p[:2] == ("truth", "positions") and len(p) == 3)]

TOML_SCALARS = st.one_of(TEXT, st.integers(-(2**63), 2**63 - 1), st.floats(), st.booleans(),
                         st.datetimes(), st.dates(), st.times())
TOML_VALUES = st.recursive(TOML_SCALARS, lambda c: st.lists(c, max_size=4) | st.dictionaries(TEXT, c, max_size=3),
                           max_leaves=6)
# Integers beyond TOML's 64 bits too: tomllib reads them.
TOML_COMPONENTS = st.one_of(st.floats(), st.integers(-(2**63), 2**63 - 1), st.booleans(), TEXT,
                            st.sampled_from([float("nan"), float("inf"), 1e308, -1e308, 2**63 - 1, 10**400, -10**309]))
TOML_VECTORS = weighted((3, st.lists(st.floats(-10, 10), min_size=3, max_size=3)),
                        (1, st.lists(TOML_COMPONENTS, max_size=5)),
                        (1, st.lists(TOML_COMPONENTS, min_size=3, max_size=3)), (1, TOML_SCALARS),
                        (1, st.lists(st.lists(st.integers(0, 3), max_size=3), min_size=3, max_size=3)))
FILE_REFS = weighted(
    (4, st.sampled_from(["prior.ttl", "task.ttl", "clip.ttl", "tiny.ttl", "rfid-scan.ttl", *BROKEN_FILES, "subdir",
                         "missing.ttl", "", ".", "..", "subdir/missing.ttl", "/nonexistent/world.ttl", "case.toml",
                         "PRIOR.TTL", "prior.ttl/"])),
    (1, TEXT),
)
KINDS = st.one_of(st.sampled_from(["VisualOcclusion", "SpatialOcclusion", "agk:VisualOcclusion", "Disturbance",
                                   "https://w3id.org/agrikb/ontology#SpatialOcclusion", "Stem", "Nope", "",
                                   "http://example.org/Occlusion", "agk:", "urn:x", "://"]), TEXT)
OBJECT_NAMES = st.one_of(st.sampled_from(["robot", "truss", "stem", "peduncle", "clip", "origin", "ghost", ""]), TEXT)
STEP_TEXTS = st.one_of(st.sampled_from(["A no", "B yes look", "C failed", "D yes clip", "Z yes", "A", "", "  ",
                                        "G yes B", "E successful extra words"]), TEXT)


@st.composite
def mutations(draw: st.DrawFn) -> tuple:
    kind = draw(st.sampled_from(["drop", "drop", "set", "add", "vector", "vector", "kinds", "kinds", "files",
                                 "files", "name", "name", "special", "special", "who"]))
    if kind == "drop":
        return ("drop", draw(st.sampled_from(PATHS)))
    if kind == "set":
        return ("set", draw(st.sampled_from(PATHS)), draw(TOML_VALUES))
    if kind == "add":
        return ("set", draw(st.sampled_from(TABLES)) + (draw(st.one_of(TEXT, st.just("extra"))),), draw(TOML_VALUES))
    if kind == "vector":
        return ("set", draw(st.sampled_from(VECTOR_PATHS)), draw(TOML_VECTORS))
    if kind == "kinds":
        i = draw(st.integers(0, len(BASE["disturbances"])))
        value = draw(st.one_of(st.lists(KINDS, max_size=3), KINDS, st.lists(TOML_SCALARS, max_size=2)))
        return ("set", ("disturbances", i, "kinds"), value)
    if kind == "files":
        key = draw(st.sampled_from(["world", "skills"]))
        if draw(st.booleans()):  # one file more or instead
            files = list(BASE[key])
            files.insert(draw(st.integers(0, len(files))), draw(FILE_REFS))
            if draw(st.booleans()):
                del files[draw(st.integers(0, len(files) - 1))]
            return ("set", (key,), files)
        return ("set", (key,), draw(st.one_of(st.lists(FILE_REFS, max_size=4), FILE_REFS)))
    if kind == "who":  # the robot and the task
        key = draw(st.sampled_from(["robot", "task"]))
        return ("set", (key,), draw(st.one_of(OBJECT_NAMES, st.sampled_from(["reach the truss", "Reach the truss",
                                                                             "https://w3id.org/agrikb/id/reach-truss"]),
                                              TOML_SCALARS)))
    if kind == "name":  # an object named where the world files may not define it
        where = draw(st.sampled_from([("truth", "positions"), ("expect", "relations", 0, "relation")]))
        if where[0] == "truth":
            return ("set", where + (draw(OBJECT_NAMES),), draw(st.one_of(TOML_VECTORS, st.just([1.0, 2.0, 3.0]))))
        return ("set", where, draw(st.lists(OBJECT_NAMES, max_size=3)))
    special = draw(st.sampled_from(["connections", "steps", "max_steps", "noise", "seed", "disturbance",
                                    "outcome", "origin", "no-disturbances", "no-expect"]))
    if special == "connections":
        return ("set", ("truth", "connections"),
                draw(st.one_of(st.lists(st.lists(OBJECT_NAMES, max_size=3), max_size=3), TOML_VALUES)))
    if special == "steps":
        return ("set", ("expect", "steps"), draw(st.lists(STEP_TEXTS, max_size=4)))
    if special == "max_steps":
        return ("set", ("max_steps",), draw(st.one_of(st.integers(-3, 3), st.integers(-(2**63), 2**63 - 1),
                                                      TOML_SCALARS)))
    if special in ("noise", "seed"):
        return ("set", ("truth", special), draw(st.one_of(st.floats(), st.integers(-(2**63), 2**63 - 1),
                                                          TOML_SCALARS)))
    if special == "disturbance":
        d = {"name": draw(TEXT), "kinds": draw(st.lists(KINDS, max_size=2)), "p0": draw(TOML_VECTORS),
             "u": [1.0, 0.0, 0.0], "v": draw(st.one_of(st.just([0.0, 0.0, 1.0]), st.just([2.0, 0.0, 0.0]),
                                                      TOML_VECTORS))}
        return ("append", ("disturbances",), d)
    if special == "outcome":
        return ("set", ("expect", "outcome"), draw(st.one_of(st.sampled_from(["success", "failed", "ok"]),
                                                             TOML_SCALARS)))
    if special == "origin":
        return ("set", ("expect", "relations", 0, "origin"),
                draw(st.one_of(st.sampled_from(["nominal", "measured", "derived", "guessed"]), TOML_SCALARS)))
    if special == "no-disturbances":
        return ("set", ("disturbances",), draw(st.one_of(st.just([]), TOML_VALUES)))
    return ("drop", ("expect",))


def apply_mutation(doc: dict[str, Any], mutation: tuple) -> None:
    op, path = mutation[0], mutation[1]
    parent: Any = doc
    for key in path[:-1]:
        try:
            parent = parent[key]
        except (KeyError, IndexError, TypeError):
            return  # an earlier mutation removed or replaced the way there
    last = path[-1]
    if isinstance(parent, dict) and isinstance(last, str):
        if op == "drop":
            parent.pop(last, None)
        elif op == "append":
            if isinstance(parent.get(last), list):
                parent[last].append(mutation[2])
        else:
            parent[last] = mutation[2]
    elif isinstance(parent, list) and isinstance(last, int):
        if op == "drop" and last < len(parent):
            del parent[last]
        elif op == "set":
            if last < len(parent):
                parent[last] = mutation[2]
            else:
                parent.append(mutation[2])


@st.composite
def scenario_files(draw: st.DrawFn) -> bytes:
    """A scenario file: the valid one, mutated as data and/or as bytes."""
    if draw(st.integers(0, 4)) == 0:
        text = BASE_TEXT  # the file as written: comments, [tables] and [[arrays of tables]]
    else:
        doc = copy.deepcopy(BASE)
        for m in draw(st.lists(mutations(), min_size=1, max_size=draw(st.sampled_from([1, 1, 1, 2, 2, 4])))):
            apply_mutation(doc, m)
        text = toml_document(doc)
    data = text.encode("utf-8")
    corruption = draw(st.sampled_from(["none"] * 16 + ["truncate", "insert", "replace", "duplicate", "garbage", "bom",
                                                      "latin1"]))
    if corruption == "truncate":
        data = data[:draw(st.integers(0, len(data)))]
    elif corruption == "insert":
        k = draw(st.integers(0, len(data)))
        data = data[:k] + draw(st.one_of(st.binary(min_size=1, max_size=8),
                                         st.sampled_from([b"[", b"]", b"=", b'"', b"\n", b"\n[truth]\n", b"\xff",
                                                          b"#", b"\n[[disturbances]]\n", b"\x00"]))) + data[k:]
    elif corruption == "replace" and data:
        k = draw(st.integers(0, len(data) - 1))
        data = data[:k] + bytes([draw(st.integers(0, 255))]) + data[k + 1:]
    elif corruption == "duplicate":
        lines = data.split(b"\n")
        k = draw(st.integers(0, len(lines) - 1))
        data = b"\n".join(lines[:k + 1] + lines[k:])
    elif corruption == "garbage":
        data = draw(st.binary(max_size=64))
    elif corruption == "bom":
        data = b"\xef\xbb\xbf" + data
    elif corruption == "latin1":
        data = data + b'\ntitle2 = "caf\xe9"\n'
    return data


def load_and_prepare(path: Path) -> Any:
    """load_scenario + prepare: the machine, or an AgrikbError that names the file."""
    stage = "load_scenario"
    try:
        scenario = load_scenario(path)
        stage = "prepare"
        machine = prepare(scenario)
        event("prepared")
        return scenario, machine
    except AgrikbError as e:
        event(f"{stage}: {type(e).__name__}")
        assert str(e).strip(), f"{type(e).__name__} without a message"
        assert str(path) in str(e), f"{type(e).__name__} does not name the scenario file: {e}"
        return None


@PROFILE
@given(scenario_files())
def test_scenario_files_are_accepted_or_refused_naming_the_file(workspace: Path, data: bytes) -> None:
    path = workspace / "case.toml"
    path.write_bytes(data)
    note(data.decode("utf-8", "replace"))
    with fast_reasoner():
        prepared = load_and_prepare(path)
    if prepared is not None:
        prepared[1].world.close()


@RUN_PROFILE
@given(scenario_files())
def test_scenario_mutants_that_prepare_also_run(workspace: Path, data: bytes) -> None:
    path = workspace / "case.toml"
    path.write_bytes(data)
    with fast_reasoner():
        prepared = load_and_prepare(path)
        assume(prepared is not None)
        scenario, machine = prepared
        try:
            result = run_scenario(scenario, machine)
        except AgrikbError as e:
            assert str(e).strip()
        else:
            assert result.run.outcome in ("success", "failed")


def test_the_unmutated_scenario_meets_its_expectations(workspace: Path) -> None:
    path = workspace / "base.toml"
    path.write_text(toml_document(BASE), encoding="utf-8")
    with fast_reasoner():
        result = run_scenario(load_scenario(path))
    assert result.met, result.mismatches


# --------------------------------------------------------------------------- 3. the command line

# A small world without blank nodes: a robot with a camera, a truss, a relation, and a task whose plan
# list is written out with IRIs.
TINY_WORLD = """\
@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix skill: <https://w3id.org/agrikb/skills#> .
@prefix task: <https://w3id.org/agrikb/tasks#> .
@prefix rdf: <http://www.w3.org/1999/02/22-rdf-syntax-ns#> .
@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .
@prefix : <https://w3id.org/agrikb/id/> .
:robot a agk:Robot .
:camera a agk:Camera ; agk:partOf :robot .
:truss a agk:Truss .
:robot-truss a agk:TopographicRelation ; agk:source :robot ; agk:target :truss ; agk:x 3.0 ; agk:y 3.0 ; agk:z 3.5 .
:plan-A a agk:Plan ; rdfs:label "A" ; agk:actions :plan-A-1 .
:plan-A-1 rdf:first :move-truss ; rdf:rest rdf:nil .
:move-truss a agk:Action ; agk:skill skill:move ; agk:actionTarget :truss .
:reach-truss a agk:Task ; rdfs:label "reach the truss" ; agk:taskObject :truss ;
    agk:initialState task:ReachInitial ; agk:desiredState task:ReachDesired ; agk:initialPlan :plan-A .
"""
TINY_SCENARIO = """\
name = "tiny"
world = ["tiny.ttl"]
task = "reach the truss"
max_steps = 8

[truth]
positions = { robot = [1, 1, 3], truss = [4, 4, 6.5] }

[expect]
outcome = "success"
"""
PREFIXES = ("PREFIX agk: <https://w3id.org/agrikb/ontology#>\nPREFIX id: <https://w3id.org/agrikb/id/>\n"
            "PREFIX rdfs: <http://www.w3.org/2000/01/rdf-schema#>\n")


@dataclass(frozen=True)
class File:
    """A file argument, made in the example's own directory when the argv is run.

    ``kind``: ``prior`` (thesis-prior.ttl), ``text`` / ``bytes`` (written with ``suffix``), ``missing``,
    ``dir``, ``out`` (a fresh path, not created), ``scenario`` (a scenario text beside tiny.ttl)."""

    kind: str
    content: Any = None
    suffix: str = ".ttl"

    def make(self, where: Path, n: int) -> str:
        if self.kind == "prior":
            return str(PRIOR)
        if self.kind == "missing":
            return str(where / f"missing{self.suffix}")
        if self.kind == "dir":
            return str(where)
        if self.kind == "out":
            return str(where / f"out-{n}{self.suffix}")
        path = where / f"f{n}{self.suffix}"
        if self.kind == "bytes":
            path.write_bytes(self.content)
        else:
            path.write_text(self.content, encoding="utf-8")
        if self.kind == "scenario":
            (where / "tiny.ttl").write_text(TINY_WORLD, encoding="utf-8")
        return str(path)


# Text in argv cannot hold NUL (a C string) nor, as a user types it, lone surrogates.
ARG_TEXT = st.text(st.characters(exclude_categories=("Cs",), exclude_characters="\x00"), max_size=12)
TURTLE_LITERALS = st.sampled_from(["1.0", "-2", "0", "1e300", "1e400", '"abc"', '"NaN"^^xsd:double',
                                   '"INF"^^xsd:double', "true", '"3"', "<urn:x>", '""', "3.5"])
LOCALS = st.sampled_from(["robot", "truss", "stem", "peduncle", "camera", "a", "b-c", "origin"])
WORLD_CLASSES = st.sampled_from(["Robot", "Truss", "Stem", "Camera", "Leaf", "Origin", "Nope", "Task",
                                 "PhysicalObject", "TopographicRelation"])


def turtle_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\r", "\\r") + '"'


@st.composite
def world_texts(draw: st.DrawFn) -> str:
    """A small world file in the agrikb vocabulary, often wrong in one way or another."""
    lines = ["@prefix agk: <https://w3id.org/agrikb/ontology#> .", "@prefix : <https://w3id.org/agrikb/id/> .",
             "@prefix xsd: <http://www.w3.org/2001/XMLSchema#> ."]
    if draw(st.booleans()):
        lines.append(":robot a agk:Robot .")
    for local in draw(st.lists(LOCALS, max_size=4)):
        parts = [f":{local} a agk:{draw(WORLD_CLASSES)}"]
        if draw(st.booleans()):
            parts.append(f"agk:name {turtle_string(draw(st.one_of(ARG_TEXT, st.sampled_from(['robot', 'truss']))))}")
        for prop in ("partOf", "connects", "attachedTo"):
            if draw(st.integers(0, 3)) == 0:
                parts.append(f"agk:{prop} :{draw(LOCALS)}")
        lines.append(" ; ".join(parts) + " .")
    for i in range(draw(st.integers(0, 2))):
        parts = [f":rel-{i} a agk:{draw(st.sampled_from(['TopographicRelation', 'PhysicalRelation']))}",
                 f"agk:source :{draw(LOCALS)}", f"agk:target :{draw(LOCALS)}"]
        for axis in ("x", "y", "z"):
            if draw(st.integers(0, 5)):
                parts.append(f"agk:{axis} {draw(TURTLE_LITERALS)}")
        if draw(st.integers(0, 3)) == 0:
            parts.append("agk:model agk:ForceBalance")
        lines.append(" ; ".join(parts) + " .")
    if draw(st.integers(0, 4)) == 0:
        lines.append(draw(st.sampled_from(["<http://ex.org/a b> a agk:Stem .", ":x agk:unknownTerm :y .",
                                           ":q a agk:Stem ; agk:name \" padded \" .", "_:b a agk:Leaf .",
                                           ":truss agk:partOf :truss .", ":z a agk:Stem ; agk:name \"a\", \"b\" ."])))
    text = "\n".join(lines) + "\n"
    if draw(st.integers(0, 5)) == 0:
        text = text[:draw(st.integers(0, len(text)))]
    return text


def _prior_text() -> str:
    return PRIOR.read_text(encoding="utf-8")


@st.composite
def prior_mutants(draw: st.DrawFn) -> str:
    """thesis-prior.ttl with one line dropped or doubled, or truncated."""
    lines = _prior_text().split("\n")
    k = draw(st.integers(0, len(lines) - 1))
    how = draw(st.sampled_from(["drop", "double", "truncate"]))
    if how == "drop":
        return "\n".join(lines[:k] + lines[k + 1:])
    if how == "double":
        return "\n".join(lines[:k + 1] + lines[k:])
    return "\n".join(lines)[:draw(st.integers(0, len(_prior_text())))]


GARBAGE_FILES = st.one_of(
    st.builds(File, st.just("bytes"), st.binary(max_size=40), st.sampled_from([".ttl", ".trig", ".nt", ".jsonld"])),
    st.builds(File, st.just("text"), ARG_TEXT, st.sampled_from([".ttl", ".txt", "", ".rq", ".toml", ".TTL"])),
    st.just(File("bytes", "# caf\xe9\n".encode("latin-1"))),
    st.just(File("missing")),
    st.just(File("dir")),
)
WORLDS = weighted(
    (4, st.just(File("prior"))),
    (2, st.just(File("text", TINY_WORLD))),
    (2, st.builds(File, st.just("text"), world_texts())),
    (1, st.builds(File, st.just("text"), prior_mutants())),
    (1, GARBAGE_FILES),
)
# Graph patterns to combine, some that rdflib cannot evaluate (a bad regular expression, arithmetic on
# IRIs, a sum of IRIs).
PATTERNS = ["?s agk:name ?n", "?s a agk:Robot", "?s agk:partOf ?w", "?r agk:source ?s ; agk:target ?o",
            "?s ?p ?o", "?r agk:x ?x", "?s agk:partOf+ ?w", "?s agk:connects|agk:attachedTo ?o",
            "OPTIONAL { ?s rdfs:label ?l }", "FILTER(?s != id:robot)", "BIND(1/0 AS ?zero)",
            "VALUES ?s { id:robot id:truss }", "MINUS { ?s a agk:Robot }", "FILTER NOT EXISTS { ?s agk:partOf ?w }",
            'FILTER(CONTAINS(STR(?s), "ro"))', "?s a/rdfs:subClassOf* agk:PhysicalObject",
            'FILTER(REGEX(STR(?s), "["))', "BIND(?s + 1 AS ?t)"]


@st.composite
def queries(draw: st.DrawFn) -> str:
    body = " . ".join(draw(st.lists(st.sampled_from(PATTERNS), min_size=0, max_size=3)))
    form = draw(st.sampled_from(["select", "select", "ask", "construct", "describe", "count", "sum",
                                 "construct where"]))
    if form == "ask":
        q = f"ASK {{ {body} }}"
    elif form == "construct":
        q = f"CONSTRUCT {{ ?s agk:name ?n }} WHERE {{ {body} }}"
    elif form == "describe":
        q = f"DESCRIBE {draw(st.sampled_from(['id:robot', '<urn:nothing>', '?s']))} WHERE {{ {body} }}"
    elif form == "count":
        q = f"SELECT (COUNT(*) AS ?count) WHERE {{ {body} }}"
    elif form == "sum":
        q = f"SELECT (SUM(?s) AS ?total) (AVG(?x) AS ?mean) WHERE {{ {body} }}"
    elif form == "construct where":
        q = f"CONSTRUCT WHERE {{ {body or '?s ?p ?o'} }} LIMIT {draw(st.integers(0, 3))}"
    else:
        q = f"SELECT {draw(st.sampled_from(['*', '?s', '?s ?n', 'DISTINCT ?s']))} WHERE {{ {body} }}"
        if draw(st.booleans()):
            q += f" ORDER BY {draw(st.sampled_from(['?s', 'DESC(?n)', '?x', '(?s + 1)', 'STRLEN(?s)']))}"
        if draw(st.booleans()):
            q += f" LIMIT {draw(st.integers(0, 5))}"
        if draw(st.integers(0, 3)) == 0:
            q += f" OFFSET {draw(st.one_of(st.integers(0, 5), st.just(10**20)))}"
    prefixes = draw(st.sampled_from([PREFIXES, PREFIXES, PREFIXES, "", "PREFIX agk: <urn:other#>\n"]))
    return prefixes + q


# A loopback port nothing listens on: a request to it is refused at once.
CLOSED = "http://127.0.0.1:9"
QUERY_TEXTS = weighted((5, queries()), (1, ARG_TEXT),
                       (1, st.sampled_from(["", "ASK {}", "SELECT", "ASK { ?s ?p }", "{", "SELECT * WHERE { ?s ?p ?o",
                                            "DROP ALL", "INSERT DATA { <a> <b> <c> }"])))
# Federated queries (run with --federation, refused without): to a port no HTTP client may use, to
# a local file, silently to nothing.
SERVICE_QUERIES = st.sampled_from([f"SELECT * WHERE {{ SERVICE <{CLOSED}/sparql> {{ ?s ?p ?o }} }}",
                                   "ASK { SERVICE <file:///etc/passwd> { ?s ?p ?o } }",
                                   f"SELECT * WHERE {{ SERVICE SILENT <{CLOSED}/q> {{ ?s ?p ?o }} }}",
                                   f"{PREFIXES}SELECT ?n WHERE {{ ?o agk:name ?n "
                                   f"SERVICE <{CLOSED}/s> {{ ?o ?p ?x }} }}"])
# Constraints for the skills' shapes; the second half is malformed SHACL.
CONSTRAINTS = ["sh:node cond:KnownObject", "sh:node cond:RobotLocatesFocus", "sh:class agk:Truss",
               "sh:class agk:Robot", "sh:property [ sh:path agk:name ; sh:minCount 1 ]",
               "sh:property [ sh:path agk:partOf ; sh:maxCount 0 ]", "sh:not [ sh:class agk:Leaf ]",
               "sh:in ( <https://w3id.org/agrikb/id/truss> )", "sh:node ext:undefined",
               "sh:property [ sh:minCount 1 ]", 'sh:property [ sh:path "x" ; sh:minCount 1 ]', "sh:minCount 1",
               "sh:or ( )", 'sh:pattern "["', "sh:node ext:probe-pre", "sh:xone ext:probe-pre",
               'sh:sparql [ sh:select "SELECT $this WHERE { garbage" ]', "sh:datatype 5",
               "sh:property [ sh:path agk:name ; sh:minCount -1 ]"]


@st.composite
def skill_texts(draw: st.DrawFn) -> str:
    """A skill file: a skill of some kind (or none, or two), its classes, and its shapes."""
    label = draw(st.one_of(st.sampled_from(["probe", "look", "move", ""]), ARG_TEXT))
    kinds = draw(st.sampled_from([["agk:DetectionSkill"], ["agk:ActionSkill"],
                                  ["agk:DetectionSkill", "agk:ActionSkill"], []]))
    parts = ["ext:probe a " + (", ".join(kinds) or "agk:Skill")]
    if draw(st.integers(0, 5)):
        parts.append(f"rdfs:label {turtle_string(label)}")
    classes = draw(st.lists(st.sampled_from(["agk:Truss", "agk:Stem", "agk:Robot", "ext:Nothing"]), max_size=2))
    if classes:
        parts.append("agk:appliesTo " + ", ".join(classes))
    pre = draw(st.sampled_from(["ext:probe-pre", "ext:undefined-shape", "cond:KnownObject"]))
    parts.append(f"agk:precondition {pre}")
    if draw(st.booleans()):
        parts.append("agk:postcondition ext:probe-post")
    for extra in ("agk:blockedBy agk:VisualOcclusion", "agk:usesSensor agk:Camera",
                  "agk:obtains agk:RobotTargetRelation", "agk:anchor agk:Stem"):
        if draw(st.booleans()):
            parts.append(extra)
    lines = ["@prefix agk: <https://w3id.org/agrikb/ontology#> .",
             "@prefix cond: <https://w3id.org/agrikb/conditions#> .",
             "@prefix ext: <https://w3id.org/agrikb/examples/probe#> .",
             "@prefix sh: <http://www.w3.org/ns/shacl#> .",
             "@prefix rdfs: <http://www.w3.org/2000/01/rdf-schema#> .",
             " ;\n    ".join(parts) + " ."]
    for shape in ("ext:probe-pre", "ext:probe-post"):
        if draw(st.integers(0, 5)):
            constraints = draw(st.lists(st.sampled_from(CONSTRAINTS), min_size=1, max_size=2))
            lines.append(f"{shape} a sh:NodeShape ; " + " ; ".join(constraints) + " .")
    return "\n".join(lines) + "\n"


RFID_SKILL = File("text", (SCENARIOS / "extensions" / "rfid-scan.ttl").read_text("utf-8"))
SKILL_FILES = weighted((3, st.builds(File, st.just("text"), skill_texts())), (1, GARBAGE_FILES),
                       (1, st.just(RFID_SKILL)))


@st.composite
def scenario_texts(draw: st.DrawFn) -> str:
    text = TINY_SCENARIO
    how = draw(st.sampled_from(["as is", "as is", "truncate", "position", "replace"]))
    if how == "truncate":
        text = text[:draw(st.integers(0, len(text)))]
    elif how == "position":
        position = draw(st.sampled_from(["[4, 4]", "[4, 4, nan]", "[1, 1, 3]", '"x"', "[4, 4, 1e400]"]))
        text = text.replace("truss = [4, 4, 6.5]", f"truss = {position}")
    elif how == "replace":
        text = text.replace(draw(st.sampled_from(['"tiny.ttl"', "8", "success", "truss = "])),
                            draw(st.sampled_from(['"missing.ttl"', "0", '"x"', "[]", "-1", "ghost = "])))
    return text


SCENARIO_FILES = weighted((4, st.builds(File, st.just("scenario"), scenario_texts(), st.just(".toml"))),
                          (1, GARBAGE_FILES))
OUT = weighted((4, st.builds(File, st.just("out"), st.none(), st.sampled_from([".trig", ".ttl", "", " x.trig"]))),
               (1, st.sampled_from([File("dir"), File("out", None, "/missing/x.trig"), File("text", "old", ".trig"),
                                    File("out", None, "/"), File("missing", suffix="/x.ttl")])))
OBJECTS = weighted((4, st.sampled_from(["robot", "truss", "origin", "stem", "peduncle", "camera", "ghost", ""])),
                   (1, ARG_TEXT))
SKILL_NAMES = weighted((4, st.sampled_from(["look", "move", "follow", "shake", "rfid-scan", "probe", "LOOK",
                                            "https://w3id.org/agrikb/skills#look"])), (1, ARG_TEXT))
GARBAGE_TOKENS = st.one_of(ARG_TEXT, st.sampled_from(["--help", "-h", "--bogus", "-", "--", "-w", "--format",
                                                      "--json", "--post", "--quiet", "--kind", "=", "--world="]))


VALID_WORLDS = weighted((4, st.just(File("prior"))), (2, st.just(File("text", TINY_WORLD))),
                        (1, st.builds(File, st.just("text"), world_texts())))
VALID_SKILL_FILES = weighted((3, st.builds(File, st.just("text"), skill_texts())), (1, st.just(RFID_SKILL)))
KNOWN_OBJECTS = st.sampled_from(["robot", "truss", "origin", "stem", "peduncle", "camera"])
KNOWN_SKILLS = st.sampled_from(["look", "move", "follow", "shake"])


@st.composite
def command_lines(draw: st.DrawFn) -> list[Any]:
    """argv for one subcommand (tokens are text or :class:`File` placeholders).

    Half the examples are clean (every option valid, files well-formed or at least plausible), so that
    the commands get to do their work; the others mix in garbage values, files and tokens."""
    clean = draw(st.booleans())

    def pick(valid: st.SearchStrategy, messy: st.SearchStrategy) -> Any:
        return draw(valid if clean else weighted((3, valid), (1, messy)))

    def maybe_option(flag: str, valid: st.SearchStrategy, messy: st.SearchStrategy) -> list[Any]:
        return [flag, pick(valid, messy)] if draw(st.booleans()) else []

    def worlds(minimum: int = 1) -> list[Any]:
        out: list[Any] = []
        for _ in range(draw(st.integers(minimum, 2))):
            out += [draw(st.sampled_from(["--world", "-w"])), pick(VALID_WORLDS, WORLDS)]
        return out

    def stores(oxigraph: bool = True) -> list[Any]:
        # memory:oxigraph is left out of user queries when it was a separate engine (its errors were a
        # bug, pinned at the end); "memory", the default, is the same Oxigraph store now.
        # A server at a closed port (refused at once), with and without a timeout in the spec.
        odd = ["bogus", "disk:", "sparql:", "memory:x", "memory:rdflib", f"sparql:{CLOSED}",
               f"sparql:{CLOSED}?timeout=0.5", f"sparql:{CLOSED}?timeout=abc", f"sparql:{CLOSED}?timeout=-1",
               f"sparql:{CLOSED}?timeout=nan"] + (["memory:oxigraph"] if oxigraph else [])
        spec = pick(st.sampled_from(["", "", "", "", "memory", "disk"]), st.sampled_from(odd))
        if not spec:
            return []
        if spec == "disk":
            return ["--store", File("out", None, "-db")]
        return ["--store", spec] + (["--dataset", draw(ARG_TEXT)] if draw(st.integers(0, 3)) == 0 else [])

    cmd = draw(st.sampled_from(["query", "query", "explain", "validate", "validate", "scenarios run", "infer", "check",
                                "skills", "generate", "load", "scenarios list", "pddl", "draw", "repair",
                                "garbage"]))
    argv: list[Any]
    if cmd == "query":
        argv = ["query"]
        how = pick(st.sampled_from(["text", "text", "file"]), st.sampled_from(["both", "neither"]))
        federated = draw(st.integers(0, 3)) == 0
        if how in ("text", "both"):
            argv.append(pick(SERVICE_QUERIES if federated else queries(), QUERY_TEXTS))
        if how in ("file", "both"):
            argv += ["--file", pick(st.builds(File, st.just("text"), queries(), st.just(".rq")),
                                    st.one_of(st.builds(File, st.just("text"), QUERY_TEXTS, st.just(".rq")),
                                              GARBAGE_FILES))]
        argv += worlds()
        argv += maybe_option("--format", st.sampled_from(["table", "json", "csv"]), ARG_TEXT)
        if federated:
            argv.append("--federation")
        argv += stores(oxigraph=False)
    elif cmd == "explain":
        argv = ["explain", pick(KNOWN_OBJECTS, OBJECTS), pick(KNOWN_OBJECTS, OBJECTS), *worlds()]
        argv += maybe_option("--kind", st.sampled_from(["topographic", "physical", "topological"]), ARG_TEXT)
        argv += maybe_option("--format", st.sampled_from(["text", "provn", "json"]), ARG_TEXT)
        argv += stores()
    elif cmd == "validate":
        argv = ["validate", "--skill", pick(KNOWN_SKILLS, SKILL_NAMES), "--target", pick(KNOWN_OBJECTS, OBJECTS)]
        with_scenario = draw(st.integers(0, 3)) == 0
        if with_scenario:
            argv += ["--scenario", pick(st.just(File("scenario", TINY_SCENARIO, ".toml")), SCENARIO_FILES)]
        argv += worlds(minimum=0 if with_scenario else 1)
        for _ in range(draw(st.integers(0, 2))):
            argv += ["--skills", pick(VALID_SKILL_FILES, SKILL_FILES)]
        if draw(st.booleans()):
            argv.append("--post")
        argv += stores()
    elif cmd == "scenarios run":
        argv = ["scenarios", "run", pick(st.just(File("scenario", TINY_SCENARIO, ".toml")), SCENARIO_FILES)]
        if draw(st.booleans()):
            argv.append("--json")
        if draw(st.booleans()):
            argv += ["--save", draw(OUT)]
        for flag in ("--planner", "--explain"):
            if draw(st.booleans()):
                argv.append(flag)
        if draw(st.booleans()):
            argv += ["--replace", *stores()]
        if draw(st.integers(0, 3)) == 0:  # drawings cost a second: a quarter of the runs
            argv += ["--report", pick(st.just(File("out", None, "-report")),
                                      st.sampled_from([File("prior"), File("out", None, "/x/y")]))]
    elif cmd == "repair":
        argv = ["repair", *stores()]
    elif cmd == "pddl":
        argv = ["pddl", "--scenario", pick(st.just(File("scenario", TINY_SCENARIO, ".toml")), SCENARIO_FILES),
                "--out", pick(st.just(File("dir")), st.sampled_from([File("out", None, "/missing/x"), File("prior")]))]
        if draw(st.booleans()):
            argv.append("--solve")
    elif cmd == "draw":
        argv = ["draw", *worlds(), "--out", pick(st.builds(File, st.just("out"), st.none(), st.sampled_from([".svg"])),
                                                 st.one_of(OUT, st.just(File("out", None, ".gif"))))]
        argv += stores()
    elif cmd == "scenarios list":
        argv = ["scenarios", pick(st.just("list"), st.sampled_from(["lst", "", "LIST"]))]
    elif cmd == "infer":
        argv = ["infer", *worlds()]
        if draw(st.booleans()):
            argv += ["--out", draw(weighted((3, OUT), (1, st.just("-"))))]
        argv += stores()
    elif cmd == "check":
        argv = ["check", *worlds()]
        argv += maybe_option("--tolerance", st.sampled_from(["0", "1e-6", "0.5", "1e300"]),
                             st.one_of(st.sampled_from(["-1", "nan", "inf", "-inf", "x", ""]), st.floats().map(repr)))
        argv += stores()
    elif cmd == "skills":
        argv = ["skills"]
        for _ in range(draw(st.integers(0, 2))):
            argv += ["--skills", pick(VALID_SKILL_FILES, SKILL_FILES)]
    elif cmd == "generate":
        argv = ["generate", "--plants", pick(st.integers(0, 3).map(str),
                                             st.sampled_from(["-1", "-2", "", "x", "1.5", "1e3", "--quiet"])),
                "--out", draw(OUT)]
        argv += maybe_option("--seed", st.integers(0, 2**70).map(str),
                             st.one_of(ARG_TEXT, st.integers(-(2**70), -1).map(str)))
        if draw(st.booleans()):
            argv.append("--quiet")
    elif cmd == "load":
        argv = ["load", *[pick(VALID_WORLDS, WORLDS) for _ in range(draw(st.integers(1, 2)))], *stores()]
    else:
        argv = draw(st.lists(GARBAGE_TOKENS, max_size=4))
    if clean:
        return argv
    # Mangle: drop a token, insert a garbage one, or shuffle them all.
    how = draw(st.sampled_from(["none"] * 4 + ["drop", "insert", "shuffle"]))
    if how == "drop" and len(argv) > 1:
        del argv[draw(st.integers(0, len(argv) - 1))]
    elif how == "insert":
        argv.insert(draw(st.integers(0, len(argv))), draw(GARBAGE_TOKENS))
    elif how == "shuffle":
        argv = draw(st.permutations(argv))
    return argv


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """main(argv) in-process: (exit code, stdout, stderr); argparse's exits count as their code."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), fast_reasoner():
        try:
            code = main(argv)
        except SystemExit as e:
            code = 0 if e.code is None else e.code
    return code, out.getvalue(), err.getvalue()


def cheap(argv: list[str]) -> bool:
    """Whether an argv stays cheap: no packaged suite, no default world, no big greenhouse."""
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            args = build_parser().parse_args(argv)
    except SystemExit:
        return True
    if getattr(args, "command", None) == "scenarios" and getattr(args, "action", None) == "run":
        return bool(args.files)
    if getattr(args, "command", None) == "generate":
        return args.plants <= 5
    if hasattr(args, "world") and args.store.startswith("memory"):
        return bool(args.world or getattr(args, "scenario", None))
    return True


def assert_clean(code: Any, err: str, argv: list[str]) -> None:
    assert code in (0, 1, 2), f"exit code {code!r} for {argv}"
    assert "Traceback" not in err, f"traceback for {argv}:\n{err}"
    assert "internal error" not in err, f"internal error for {argv}:\n{err}"


@pytest.fixture(scope="session")
def cli_root(workspace: Path) -> Path:
    root = workspace / "cli"
    root.mkdir()
    return root


@PROFILE
@given(command_lines())
def test_command_lines_exit_cleanly(cli_root: Path, tokens: list[Any]) -> None:
    where = Path(tempfile.mkdtemp(dir=cli_root))
    try:
        argv = [t.make(where, i) if isinstance(t, File) else t for i, t in enumerate(tokens)]
        assume(cheap(argv))
        note(repr(argv))
        code, _, err = run_cli(argv)
        command = " ".join(t for t in argv[:2] if t in ("scenarios", "run", "list")) or (argv[:1] or ["(none)"])[0]
        event(f"{command[:20]}: exit {code}")
        assert_clean(code, err, argv)
    finally:
        shutil.rmtree(where, ignore_errors=True)
