"""The ``agrikb`` command line.

Exit codes: 0 success; 1 a negative answer (an empty query result, a false ASK, preconditions
that do not hold, a scenario that missed its expectations, no such relation); 2 bad input or
usage (a malformed file, an unknown name, a SPARQL syntax error). Errors are one line on stderr,
never a traceback.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import logging
import math
import os
import shutil
import sys
import warnings
from collections.abc import Sequence
from contextlib import closing
from pathlib import Path
from typing import NoReturn

from rdflib import Literal, URIRef
from rdflib.query import Result

from .errors import AgrikbError, InputError
from .output import PrintableStream, check_writable, printable

EXIT_OK, EXIT_NO, EXIT_BAD = 0, 1, 2

EPILOG = ("exit codes: 0 success; 1 a negative answer (no result, false, not met); "
          "2 bad input or usage")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # argparse's own exit code is 2 already; keep one line
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD, f"agrikb: error: {message}\n")


def _metres(text: str) -> float:
    """A tolerance in metres: a finite number, 0 or more."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of metres, got {text!r}") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"expected a finite number of metres, 0 or more, got {text!r}")
    return value


def default_world_files() -> list[Path]:
    """The world used when no ``--world`` is given: the thesis' prior world set in its plant."""
    from .resources import data_dir

    worlds = data_dir("scenarios") / "worlds"
    return [Path(str(worlds / n)) for n in ("thesis-prior.ttl", "thesis-plant.ttl", "thesis-task.ttl")]


def open_world(files: Sequence[str] | None, scenario: str | None = None, store: str = "memory",
               dataset: str | None = None, *, create: bool = False, drop_incomplete: bool = False):  # noqa: ANN201
    """A world model on ``store`` with ``--world`` files (or a scenario's) added, inferred; an empty
    in-memory store gets the default world."""
    from .kb.world import WorldModel

    world = WorldModel.open(store, dataset=dataset, create=create, drop_incomplete=drop_incomplete)
    paths: list[Path] = []
    if scenario is not None:
        from .sim.scenario import load_scenario, scenario_path

        paths += load_scenario(scenario_path(scenario)).worlds
    paths += [Path(f) for f in files or []]
    if not paths and store.startswith("memory"):
        paths = default_world_files()
    try:
        if paths:
            world.load_files(paths)  # one transaction: a bad file leaves the store as it was
        world.ensure_inferred()
    except BaseException:
        world.close()  # a disk store is released (its lock with it) whatever went wrong
        raise
    return world


def _short(world, term) -> str:  # noqa: ANN001
    if term is None:
        return ""
    if isinstance(term, URIRef):
        try:
            return world.store.dataset().namespace_manager.normalizeUri(term)
        except Exception:  # rdflib cannot always abbreviate; the full IRI is fine
            return f"<{term}>"
    if isinstance(term, Literal):
        return str(term)
    return term.n3()


def _json(result: Result) -> str:
    """The result as SPARQL 1.1 JSON results."""
    data = result.serialize(format="json")
    assert data is not None  # rdflib returns the bytes when given no destination
    return data.decode()


def _print_result(world, result: Result, fmt: str) -> int:  # noqa: ANN001
    from .kb.sparql import rows as result_rows

    if result.type == "ASK":
        if fmt == "json":
            print(_json(result))
        else:
            print("yes" if result.askAnswer else "no")
        return EXIT_OK if result.askAnswer else EXIT_NO
    if result.type in ("CONSTRUCT", "DESCRIBE"):
        graph = result.graph
        assert graph is not None  # the graph a CONSTRUCT or DESCRIBE query made
        print(graph.serialize(format="json-ld" if fmt == "json" else "turtle"))
        return EXIT_OK if len(graph) else EXIT_NO
    rows = result_rows(result)
    variables = [str(v) for v in result.vars or []]
    if fmt == "json":
        print(_json(result))
    elif fmt == "csv":
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(variables)
        for row in rows:
            writer.writerow(["" if v is None else str(v) for v in row])
        sys.stdout.write(buf.getvalue())
    else:
        cells = [[_short(world, v) for v in row] for row in rows]
        widths = [max([len(h)] + [len(r[i]) for r in cells]) for i, h in enumerate(variables)]
        print("  ".join(h.ljust(w) for h, w in zip(variables, widths, strict=True)).rstrip())
        print("  ".join("-" * w for w in widths))
        for r in cells:
            print("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
        print(f"({len(rows)} row{'s' if len(rows) != 1 else ''})", file=sys.stderr)
    return EXIT_OK if rows else EXIT_NO


def cmd_query(args: argparse.Namespace) -> int:
    if (args.query is None) == (args.file is None):
        raise InputError("give either a QUERY or --file Q.rq, not both or neither")
    if args.file is not None:
        path = Path(args.file)
        if not path.is_file():
            raise InputError(f"{path}: no such query file")
        try:
            text, where = path.read_text(encoding="utf-8"), str(path)
        except (OSError, UnicodeDecodeError) as e:
            raise InputError(f"{path}: cannot read: {e}") from None
    else:
        text, where = args.query, "query"
    from .kb.sparql import check_syntax

    check_syntax(text, where, federation=args.federation)  # before any store is opened (and perhaps upgraded)
    with closing(open_world(args.world, store=args.store, dataset=args.dataset)) as world:
        return _print_result(world, world.query(text, where=where, federation=args.federation), args.format)


def cmd_infer(args: argparse.Namespace) -> int:
    from .kb.world import INFERRED

    to_file = args.out is not None and args.out != "-"  # "-" is the standard output, as usual
    if to_file:
        check_writable(args.out, "--out")  # before the work
    with closing(open_world(args.world, store=args.store, dataset=args.dataset)) as world:
        n = len(world.graph(INFERRED))
        if to_file:
            world.save(args.out)
            print(f"inferred {n} triples; world model written to {args.out}", file=sys.stderr)
        else:
            sys.stdout.write(world.serialize("trig"))
        return EXIT_OK


def cmd_explain(args: argparse.Namespace) -> int:
    from .views.explain import explain

    with closing(open_world(args.world, store=args.store, dataset=args.dataset)) as world:
        world.iri(args.source), world.iri(args.target)
        if world.relation(args.source, args.target, args.kind) is None:
            print(f"agrikb: no {args.kind} relation between {args.source!r} and {args.target!r}", file=sys.stderr)
            return EXIT_NO
        if args.format == "provn":
            print(world.prov_document(args.source, args.target).get_provn())
        elif args.format == "json":
            print(world.prov_document(args.source, args.target).serialize(format="json"))
        else:
            print(explain(world, args.source, args.target, args.kind))
        return EXIT_OK


def cmd_scenarios_run(args: argparse.Namespace) -> int:
    from .sim.scenario import load_scenario, packaged_scenarios, prepare, run_scenario, scenario_path
    from .views import trace

    if args.report:  # a missing extra or an unusable directory is said before anything runs
        from .views.drawing import require_plotting
        from .views.report import report_dir

        require_plotting()
        report_dir(args.report)
    files = [scenario_path(f) for f in args.files] or packaged_scenarios()
    scenarios = [load_scenario(f) for f in files]
    saves = _save_targets(args.save, [sc.name for sc in scenarios]) if args.save is not None else []
    planner = True if args.planner else None
    # Every file is read and checked before any scenario runs.
    machines = [prepare(sc, args.store, planner, replace=args.replace) for sc in scenarios]
    results, sections = [], []
    anchors: set[str] = set()  # the report's section anchors so far
    for i, (sc, machine) in enumerate(zip(scenarios, machines, strict=True)):
        res = run_scenario(sc, machine)
        results.append(res)
        if args.json:
            doc = res.to_json()
            if args.explain:
                for step, lines in zip(doc["steps"], trace.explanations(res), strict=True):
                    step["explanation"] = lines
            print(json.dumps(doc))
        else:
            print(trace.table(res, args.explain))
            print()
        if saves:
            target = saves[i]
            res.world.save(target)
            print(f"world model of {sc.name} saved to {target}", file=sys.stderr)
        if args.report:
            from .views.report import section

            sections.append(section(res, args.report, anchors))
        res.world.close()
    if args.report:
        from .views.report import write_report

        print(f"report written to {write_report(sections, args.report)}", file=sys.stderr)
    met = sum(r.met is True for r in results)
    missed = sum(r.met is False for r in results)
    free = sum(r.met is None for r in results)
    summary = (f"{len(results)} scenario{'s' if len(results) != 1 else ''}: {met} met their expectations, "
               f"{missed} did not, {free} without expectations")
    print(summary, file=sys.stderr if args.json else sys.stdout)
    return EXIT_NO if missed else EXIT_OK


def _save_targets(save: str, names: list[str]) -> list[Path]:
    """Where ``--save`` writes the world model of each scenario (one file a scenario when there are
    several), checked before any scenario runs."""
    target = check_writable(save, "--save")
    if len(names) == 1:
        return [target]
    return [target.with_name(f"{target.stem}-{name}{target.suffix or '.trig'}") for name in names]


def cmd_draw(args: argparse.Namespace) -> int:
    from .views.drawing import check_format, draw_world, require_plotting

    require_plotting()
    check_format(args.out)  # before loading anything
    with closing(open_world(args.world, store=args.store, dataset=args.dataset)) as world:
        path = draw_world(world, args.out)
        print(f"world graph of {len(world.objects())} objects written to {path}", file=sys.stderr)
        return EXIT_OK


def cmd_pddl(args: argparse.Namespace) -> int:
    from .decision import planning
    from .decision.pddl import export
    from .sim.scenario import load_scenario, prepare, scenario_path

    machine = prepare(load_scenario(scenario_path(args.scenario)), planner=True)
    done = export(machine, args.out)
    print(f"wrote {done.domain} and {done.problem}", file=sys.stderr)
    if args.solve:
        steps = planning.solve(done.compiled)
        if steps is None:
            print("no plan")
            return EXIT_NO
        for s in steps:
            print(f"{s.skill.name} {s.target} (from {s.place})")
    return EXIT_OK


def cmd_scenarios_list(args: argparse.Namespace) -> int:
    from .sim.scenario import load_scenario, packaged_scenarios

    rows = [(load_scenario(f), f) for f in packaged_scenarios()]
    width = max((len(sc.name) for sc, _ in rows), default=0)
    files = max((len(f.name) for _, f in rows), default=0)
    for sc, f in rows:
        print(f"{sc.name:{width}}  {f.name:{files}}  {sc.title}")
    return EXIT_OK


def cmd_validate(args: argparse.Namespace) -> int:
    from .skills.library import SkillLibrary

    extra: list[Path] = [Path(s) for s in args.skills or []]
    if args.scenario:
        from .sim.scenario import load_scenario, scenario_path

        extra = load_scenario(scenario_path(args.scenario)).skills + extra
    with closing(open_world(args.world, args.scenario, args.store, args.dataset)) as world:
        library = SkillLibrary.load(extra)
        skill = library.skill(args.skill)
        report = library.check(world, skill, args.target, "post" if args.post else "pre")
        which = "postconditions" if args.post else "preconditions"
        if report:
            print(f"{skill.name} on {args.target}: {which} hold")
            return EXIT_OK
        print(f"{skill.name} on {args.target}: {which} do not hold")
        for f in report.failures:
            print(f"  - {f}")
        return EXIT_NO


def cmd_check(args: argparse.Namespace) -> int:
    from .skills.library import check_integrity

    with closing(open_world(args.world, store=args.store, dataset=args.dataset)) as world:
        report = check_integrity(world)
        problems = [f"integrity: {f}" for f in report.failures]
        problems += [f"inconsistent: {i.describe()}" for i in world.inconsistencies(args.tolerance)]
        problems += [f"conflict: {c.describe()}" for c in world.conflicts()]
        for line in problems:
            print(line)
        if not problems:
            print("the world model conforms to its integrity shapes, its topographic relations agree and no "
                  "measurement conflicted with a belief")
        return EXIT_NO if problems else EXIT_OK


def cmd_load(args: argparse.Namespace) -> int:
    from .kb.specs import StoreSpec

    path = StoreSpec.parse(args.store).directory(args.dataset)
    new = path if path is not None and not path.exists() else None  # a failed load does not leave it behind
    try:
        world = open_world(args.files, store=args.store, dataset=args.dataset, create=True,
                           drop_incomplete=args.drop_incomplete)
    except BaseException:
        if new is not None and new.is_dir():
            shutil.rmtree(new, ignore_errors=True)
        raise
    print(f"{len(world.objects())} objects, {len(world.relations())} topographic relations in {args.store}",
          file=sys.stderr)
    world.close()
    return EXIT_OK


def cmd_repair(args: argparse.Namespace) -> int:
    from .kb.world import WorldModel

    world = WorldModel.open(args.store, dataset=args.dataset)
    try:
        repairs = world.transact(world.repair)
    finally:
        world.close()
    for r in repairs:
        print(f"repaired {r.describe()}")
    if not repairs:
        print("no relation has more than one current value: nothing to repair")
    return EXIT_OK


def cmd_generate(args: argparse.Namespace) -> int:
    from .sim.generate import generate

    if args.campaign is not None:
        return _generate_campaign(args)
    if args.plants is None:
        raise InputError("give --plants N (a greenhouse) or --campaign FILE (a campaign's row)")
    if args.plants < 0:
        raise InputError(f"--plants must be 0 or more, got {args.plants}")
    path = generate(args.out, args.plants, args.seed, progress=not args.quiet)
    print(f"{args.plants} plants written to {path}", file=sys.stderr)
    return EXIT_OK


def _generate_campaign(args: argparse.Namespace) -> int:
    from .output import atomic_text
    from .sim.campaign import campaign_path, generate_row, load_campaign

    if args.plants is not None:
        raise InputError("--plants and --campaign do not go together: a campaign file gives its plants")
    campaign = load_campaign(campaign_path(args.campaign))
    out = Path(args.out)
    if not out.is_dir():
        raise InputError(f"--out {out}: with --campaign, a directory that exists (the survey and the truth go there)")
    row = generate_row(campaign)
    prior, truth = out / f"{campaign.name}-survey.ttl", out / f"{campaign.name}-truth.json"
    with atomic_text(prior) as f:
        f.write(row.prior)
    with atomic_text(truth) as f:
        f.write(json.dumps(row.truth(), indent=1) + "\n")
    print(f"{len(row.trusses)} trusses on {campaign.plants} plants: the robot's survey in {prior}, "
          f"the truth in {truth}", file=sys.stderr)
    return EXIT_OK


def cmd_campaign_run(args: argparse.Namespace) -> int:
    from .sim.campaign import Policy, campaign_path, load_campaign, prepare_row, run_campaign

    campaign = load_campaign(campaign_path(args.file))
    try:
        policies = [Policy(p) for p in (args.policy or [p.value for p in Policy])]
    except ValueError as e:
        raise InputError(f"--policy: {e}; known: {', '.join(p.value for p in Policy)}") from None
    if args.report:  # a missing extra or an unusable directory is said before anything runs
        from .views.drawing import require_plotting
        from .views.report import report_dir

        require_plotting()
        report_dir(args.report)
    if args.jobs is not None and args.jobs < 1:
        raise InputError(f"--jobs {args.jobs}: at least 1")
    jobs = args.jobs if args.jobs is not None else min(len(policies), os.cpu_count() or 1)
    prepared = prepare_row(campaign)
    bar = None
    if not args.quiet and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=len(prepared[0].trusses) * len(policies), unit="truss", file=sys.stderr)
    def tell(policy: Policy, truss: str) -> None:
        if bar is not None:
            bar.set_description(str(policy))
            bar.update()

    try:
        result = run_campaign(campaign, policies, progress=tell, prepared=prepared, jobs=jobs)
    finally:
        if bar is not None:
            bar.close()
    doc = result.to_json()
    if args.report:
        from .views.report import write_campaign_report

        print(f"report written to {write_campaign_report(result, args.report)}", file=sys.stderr)
    if args.json:
        print(json.dumps(doc))
        return EXIT_OK
    print(f"campaign {campaign.name} (seed {campaign.seed}): {doc['trusses']} trusses")
    print(f"{'policy':8} {'harvested':>9} {'of':>4} {'sim s/truss':>11} {'step ms':>8} {'p95 ms':>8} {'triples':>8}"
          "  given up")
    for name, p in doc["policies"].items():
        given = ", ".join(f"{k} {v}" for k, v in p["given_up"].items()) or "-"
        cells = [p["sim_s_per_truss"], p["step_ms_median"], p["step_ms_p95"]]
        sim_s, median, p95 = ("-" if c is None else f"{c:.1f}" for c in cells)
        triples = "-" if p["triples_end"] is None else f"{p['triples_end']:,}"
        print(f"{name:8} {p['harvested']:9d} {p['harvestable']:4d} {sim_s:>11} {median:>8} {p95:>8} {triples:>8}"
              f"  {given}")
    return EXIT_OK


def cmd_campaign_list(args: argparse.Namespace) -> int:
    from .sim.campaign import load_campaign, packaged_campaigns

    for path in packaged_campaigns():
        c = load_campaign(path)
        print(f"{path.stem:12} {c.plants:4d} plants  {c.title}")
    return EXIT_OK


def cmd_skills(args: argparse.Namespace) -> int:
    from .skills.library import SkillLibrary

    library = SkillLibrary.load(args.skills or [])
    for s in library.skills.values():
        applies = ", ".join(c.fragment for c in s.applies_to)
        print(f"{s.name:8} {s.kind:9} applies to {applies}; {s.description}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="agrikb", description="A knowledge-based world model for a tomato-harvesting robot.",
                epilog=EPILOG)
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    # The options several commands share, defined once.
    world = _Parser(add_help=False)
    world.add_argument("--world", "-w", action="append",
                       help="world file (Turtle, or TriG saved by --save/--out) to add; repeatable; default, on an "
                            "empty memory store: the thesis' prior world in its plant. On a disk or sparql store "
                            "the files are added to the stored world model")
    store = _Parser(add_help=False)
    store.add_argument("--store", default="memory", metavar="SPEC",
                       help="memory (default: Oxigraph in memory), memory:rdflib (rdflib, the reference), "
                            "disk:PATH (an Oxigraph database) or sparql:URL (a SPARQL 1.1 server, e.g. "
                            "sparql:http://127.0.0.1:7878)")
    dataset = _Parser(add_help=False)
    dataset.add_argument("--dataset", metavar="NAME", help="which world model of a shared store")
    on_world = [world, store, dataset]

    q = sub.add_parser("query", help="run SPARQL over a world model", epilog=EPILOG, parents=on_world)
    q.add_argument("query", nargs="?", help="the SPARQL query text")
    q.add_argument("--file", "-f", help="read the query from a .rq file")
    q.add_argument("--format", choices=("table", "json", "csv"), default="table",
                   help="json is the SPARQL 1.1 JSON results format")
    q.add_argument("--federation", action="store_true",
                   help="let SERVICE patterns send parts of the query to other endpoints (off: no network)")
    q.set_defaults(func=cmd_query)

    i = sub.add_parser("infer", help="compute the OWL 2 RL closure and print or save the world model",
                       epilog=EPILOG, parents=on_world)
    i.add_argument("--out", "-o", help="write the world model (TriG) here instead of stdout (\"-\": stdout)")
    i.set_defaults(func=cmd_infer)

    e = sub.add_parser("explain", help="say where a relation's value came from", epilog=EPILOG, parents=on_world)
    e.add_argument("source")
    e.add_argument("target")
    e.add_argument("--kind", choices=("topographic", "physical", "topological"), default="topographic")
    e.add_argument("--format", choices=("text", "provn", "json"), default="text",
                   help="text, or the relation's history as PROV-N or PROV-JSON")
    e.set_defaults(func=cmd_explain)

    s = sub.add_parser("scenarios", help="run the scenario suite", epilog=EPILOG)
    ssub = s.add_subparsers(dest="action", required=True, parser_class=_Parser)
    r = ssub.add_parser("run", help="run scenario files (default: the packaged suite)", epilog=EPILOG,
                        parents=[store])
    r.add_argument("files", nargs="*", metavar="FILE")
    r.add_argument("--json", action="store_true", help="one JSON object per scenario, per line")
    r.add_argument("--save", metavar="FILE", help="write the final world model, provenance included, as TriG")
    r.add_argument("--report", metavar="DIR", help="write DIR/index.html: per run the trace, the 3D scene, the "
                                                   "world graph and the provenance (needs the plot extra)")
    r.add_argument("--planner", action="store_true",
                   help="planner mode for every file: plans composed by the planner from the skills' conditions, "
                        "replanning after a failure (a thesis file's step expectations are then not checked)")
    r.add_argument("--replace", action="store_true",
                   help="on a disk or sparql store, overwrite a dataset of a scenario's name that another run or "
                        "robot made (without it such a dataset is left alone and the run refused)")
    r.add_argument("--explain", action="store_true",
                   help="for every step, the facts it used and where they came from (PROV)")
    r.set_defaults(func=cmd_scenarios_run)
    ls = ssub.add_parser("list", help="list the packaged scenarios")
    ls.set_defaults(func=cmd_scenarios_list)

    pd = sub.add_parser("pddl", help="write a scenario's planning problem as PDDL (domain.pddl, problem.pddl)",
                        epilog=EPILOG)
    pd.add_argument("--scenario", required=True, metavar="FILE", help="the scenario file (its world, task, skills)")
    pd.add_argument("--out", required=True, metavar="DIR", help="directory for domain.pddl and problem.pddl")
    pd.add_argument("--solve", action="store_true", help="also print the plan Fast Downward finds for it")
    pd.set_defaults(func=cmd_pddl)

    v = sub.add_parser("validate", help="check a skill's preconditions on a target with SHACL", epilog=EPILOG,
                       parents=on_world)
    v.add_argument("--scenario", help="take the world and extra skills of this scenario file")
    v.add_argument("--skills", action="append", help="extra skill file (Turtle); repeatable")
    v.add_argument("--skill", required=True)
    v.add_argument("--target", required=True)
    v.add_argument("--post", action="store_true", help="check the postconditions instead")
    v.set_defaults(func=cmd_validate)

    c = sub.add_parser("check", help="check integrity shapes and the consistency of topographic relations",
                       epilog=EPILOG, parents=on_world)
    c.add_argument("--tolerance", type=_metres, default=1e-6, help="metres, per component (default 1e-6)")
    c.set_defaults(func=cmd_check)

    ld = sub.add_parser("load", help="add world files to a persistent or shared store", epilog=EPILOG,
                        parents=[store, dataset])
    ld.add_argument("files", nargs="+", metavar="FILE")
    ld.add_argument("--drop-incomplete", action="store_true",
                    help="first empty a disk store or a server's dataset of an import that never finished "
                         "(it is refused otherwise)")
    ld.set_defaults(func=cmd_load)

    rp = sub.add_parser("repair", help="give each relation that two writers left with two current values "
                        "one again (the newest)", epilog=EPILOG, parents=[store, dataset])
    rp.set_defaults(func=cmd_repair)

    g = sub.add_parser("generate", help="write a synthetic greenhouse (Turtle) for benchmarks, or a campaign's row",
                       epilog=EPILOG)
    g.add_argument("--plants", type=int)
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--campaign", metavar="FILE", help="a campaign file: write the robot's survey of its row "
                                                      "(Turtle) and the truth (JSON) into the directory --out")
    g.add_argument("--out", required=True, metavar="FILE", help="the file (with --campaign: the directory)")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    g.set_defaults(func=cmd_generate)

    cp = sub.add_parser("campaign", help="harvest campaigns over a greenhouse row", epilog=EPILOG)
    csub = cp.add_subparsers(dest="action", required=True, parser_class=_Parser)
    cr = csub.add_parser("run", help="run a campaign's policies on its row and compare them", epilog=EPILOG)
    cr.add_argument("file", metavar="FILE", help="a campaign file, or the name of a packaged one")
    cr.add_argument("--json", action="store_true", help="one JSON object: every policy's figures")
    cr.add_argument("--policy", action="append", metavar="NAME",
                    help="thesis, planner, fixed or oracle; repeatable (default: all four)")
    cr.add_argument("--quiet", action="store_true", help="no progress bar")
    cr.add_argument("--jobs", type=int, metavar="N", help="run N policies at once, each in a process of its own "
                                                        "(default: one per core, at most one per policy)")
    cr.add_argument("--report", metavar="DIR", help="write DIR/index.html: the figures, a map of the row with what "
                                                   "became of each truss, the harvest over time (needs the plot extra)")
    cr.set_defaults(func=cmd_campaign_run)
    cl = csub.add_parser("list", help="list the packaged campaigns")
    cl.set_defaults(func=cmd_campaign_list)

    dr = sub.add_parser("draw", help="draw the world graph as SVG or PNG (needs the plot extra)", epilog=EPILOG,
                        parents=on_world)
    dr.add_argument("--out", "-o", required=True, metavar="FILE", help="FILE.svg or FILE.png")
    dr.set_defaults(func=cmd_draw)

    k = sub.add_parser("skills", help="list the skills")
    k.add_argument("--skills", action="append", help="extra skill file (Turtle); repeatable")
    k.set_defaults(func=cmd_skills)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code. What it prints has its control characters
    escaped (a name cannot drive the terminal), an error is one line, and the libraries' warnings
    are not printed beside it."""
    out, err = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = PrintableStream(out), PrintableStream(err)
    rdflib_log = logging.getLogger("rdflib")
    level = rdflib_log.level
    rdflib_log.setLevel(logging.ERROR)  # "does not look like a valid URI": the command's own check says it
    own_log = logging.getLogger("agrikb")  # what agrikb tells the user on the way: "agrikb: note: ..."
    told = logging.StreamHandler(sys.stderr)
    told.setFormatter(logging.Formatter("agrikb: note: %(message)s"))
    own_log.addHandler(told)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return _run(argv)
    finally:
        own_log.removeHandler(told)
        sys.stdout, sys.stderr = out, err
        rdflib_log.setLevel(level)


def _run(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except AgrikbError as e:
        print(f"agrikb: error: {printable(str(e), one_line=True)}", file=sys.stderr)
        return EXIT_BAD
    except LookupError as e:
        print(f"agrikb: {printable(str(e), one_line=True)}", file=sys.stderr)
        return EXIT_NO
    except BrokenPipeError:
        return EXIT_OK
    except Exception as e:  # a bug; say so in one line unless asked for the traceback
        if os.environ.get("AGRIKB_DEBUG"):
            raise
        text = printable(f"{type(e).__name__}: {e}", one_line=True)
        print(f"agrikb: internal error: {text} (set AGRIKB_DEBUG=1 for the traceback)", file=sys.stderr)
        return EXIT_BAD


if __name__ == "__main__":
    sys.exit(main())
