"""The ``agrikb`` command line as a user drives it: exit codes, output formats, error messages.

Most tests call :func:`agrikb.cli.main` in-process (it returns the exit code); a few run the
installed console script in a subprocess to check what a shell user sees. Every file a test reads
or writes is a real file, the packaged ones under the repository or copies in ``tmp_path``.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from rdflib import Dataset, URIRef

from agrikb.cli import main
from agrikb.sim.scenario import packaged_scenarios

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
THESIS = {
    "thesis-1": SCENARIOS / "thesis-1-no-disturbance.toml",
    "thesis-2": SCENARIOS / "thesis-2-visual-occlusion.toml",
    "thesis-3": SCENARIOS / "thesis-3-spatial-occlusion.toml",
    "thesis-4": SCENARIOS / "thesis-4-stem-obstruction.toml",
}
ID = "https://w3id.org/agrikb/id/"
PREFIX = "PREFIX agk: <https://w3id.org/agrikb/ontology#>\n"
PARTS_OF_PLANT = PREFIX + 'SELECT ?part WHERE { ?part agk:partOf ?plant . ?plant agk:name "plant" }'
ASSERTED = "urn:agrikb:graph:asserted"
INFERRED = "urn:agrikb:graph:inferred"

# The query steps of the thesis' tables 3.3 to 3.6, as (query, conclusion).
TRACES = {
    "thesis-1": "A no, B yes, C successful, A yes, E successful",
    "thesis-2": "A no, B yes, C failed, D yes, B no, D yes, B yes, C successful, A yes, E successful",
    "thesis-3": "A no, B yes, C failed, D yes, B no, D yes, B yes, C successful, A yes, E failed, "
                "F yes, G no, F yes, G yes, A yes, E successful, A no, B yes, C successful, A yes, "
                "E successful, A yes, E successful",
    "thesis-4": "A no, B yes, C failed, D yes, B no, D yes, B yes, C successful, A yes, E failed, "
                "F yes, G no, F yes, G yes, A yes, E successful, A no, B yes, C successful, A yes, "
                "E failed, F yes, G no, F yes, G yes, A yes, E successful",
}


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Run the command line in-process: (exit code, stdout, stderr). Usage errors exit too."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as e:  # argparse's own usage errors
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err


def run_quiet(argv: list[str]) -> tuple[int, str, str]:
    """Like :func:`run`, for module-scoped fixtures, where capsys is not available."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def assert_one_line_error(err: str) -> None:
    assert "Traceback" not in err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("agrikb:"), err


def local_names(bindings: list[dict], var: str) -> set[str]:
    return {b[var]["value"].removeprefix(ID) for b in bindings}


def scenario_copy(tmp_path: Path, source: Path, name: str | None = None,
                  edits: list[tuple[str, str]] = ()) -> Path:
    """A copy of a scenario file in tmp_path, its world and skill paths made absolute, edited."""
    text = source.read_text(encoding="utf-8")
    text = re.sub(r'"((?:worlds|extensions)/[^"]+)"', lambda m: json.dumps((SCENARIOS / m.group(1)).as_posix()),
                  text)
    for old, new in edits:
        assert old in text, f"{source.name} no longer contains {old!r}; update the test"
        text = text.replace(old, new, 1)
    path = tmp_path / (name or source.name)
    path.write_text(text, encoding="utf-8")
    return path


def console_script() -> str:
    script = Path(sysconfig.get_path("scripts")) / "agrikb"
    if script.is_file():
        return str(script)
    found = shutil.which("agrikb")
    assert found, "the agrikb console script is not installed (pip install -e .)"
    return found


def shell(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "AGRIKB_DEBUG"}
    return subprocess.run([console_script(), *args], capture_output=True, text=True, cwd=cwd, env=env,
                          timeout=120)


# ------------------------------------------------------------------------------------------- query


def test_query_default_world_lists_the_inferred_parts_of_the_plant(capsys):
    code, out, _ = run(["query", "--format", "json", PARTS_OF_PLANT], capsys)
    assert code == 0
    parts = local_names(json.loads(out)["results"]["bindings"], "part")
    assert {"stem", "peduncle", "truss", "tomato-1", "tomato-2", "tomato-3", "leaf"} <= parts
    assert not parts & {"pot", "ground", "robot", "greenhouse"}


def test_query_default_world_parts_other_than_the_stem_are_inferred_only(capsys):
    asserted = PREFIX + f'SELECT ?part WHERE {{ GRAPH <{ASSERTED}> {{ ?part agk:partOf ?plant . ' \
                        f'?plant agk:name "plant" }} }}'
    code, out, _ = run(["query", "--format", "json", asserted], capsys)
    assert code == 0
    assert local_names(json.loads(out)["results"]["bindings"], "part") == {"stem"}
    inferred = PREFIX + f"SELECT ?part WHERE {{ GRAPH <{INFERRED}> {{ ?part agk:partOf <{ID}plant> }} }}"
    code, out, _ = run(["query", "--format", "json", inferred], capsys)
    assert code == 0
    assert {"peduncle", "truss", "tomato-1", "leaf"} <= local_names(json.loads(out)["results"]["bindings"], "part")


def test_query_table_format_shows_short_names_and_row_count(capsys):
    code, out, err = run(["query", PARTS_OF_PLANT], capsys)
    assert code == 0
    lines = out.splitlines()
    assert lines[0].strip() == "part"
    assert set(lines[1].strip()) == {"-"}
    assert {"id:leaf", "id:truss", "id:peduncle"} <= {line.strip() for line in lines[2:]}
    assert "(7 rows)" in err


def test_query_json_is_sparql_results_json(capsys):
    code, out, _ = run(["query", "--format", "json", PARTS_OF_PLANT], capsys)
    assert code == 0
    doc = json.loads(out)
    assert doc["head"]["vars"] == ["part"]
    bindings = doc["results"]["bindings"]
    assert len(bindings) == 7
    assert all(b["part"]["type"] == "uri" and b["part"]["value"].startswith(ID) for b in bindings)


def test_query_csv_has_a_header_row(capsys):
    code, out, _ = run(["query", "--format", "csv", PARTS_OF_PLANT], capsys)
    assert code == 0
    rows = list(csv.reader(io.StringIO(out)))
    assert rows[0] == ["part"]
    assert len(rows) == 8
    assert f"{ID}leaf" in {r[0] for r in rows[1:]}


def test_query_from_file(tmp_path, capsys):
    q = tmp_path / "parts.rq"
    q.write_text(PARTS_OF_PLANT + "\n", encoding="utf-8")
    code, out, _ = run(["query", "--file", q, "--format", "csv"], capsys)
    assert code == 0
    assert {r[0] for r in list(csv.reader(io.StringIO(out)))[1:]} >= {f"{ID}leaf", f"{ID}truss"}


def test_query_missing_file_exits_2(tmp_path, capsys):
    code, _, err = run(["query", "--file", tmp_path / "nosuch.rq"], capsys)
    assert code == 2
    assert "nosuch.rq" in err
    assert_one_line_error(err)


def test_query_ask_true_exits_0_and_false_exits_1(capsys):
    code, out, _ = run(["query", PREFIX + 'ASK { ?x agk:name "truss" }'], capsys)
    assert (code, out.strip()) == (0, "yes")
    code, out, _ = run(["query", PREFIX + 'ASK { ?x agk:name "no-such-name" }'], capsys)
    assert (code, out.strip()) == (1, "no")


def test_query_ask_false_as_json(capsys):
    code, out, _ = run(["query", "--format", "json", PREFIX + 'ASK { ?x agk:name "no-such-name" }'], capsys)
    assert code == 1
    assert json.loads(out)["boolean"] is False


def test_query_empty_select_exits_1(capsys):
    code, out, _ = run(["query", "--format", "csv", PREFIX + 'SELECT ?x WHERE { ?x agk:name "no-such-name" }'],
                       capsys)
    assert code == 1
    assert out.splitlines() == ["x"]


def test_query_syntax_error_names_line_and_column(capsys):
    text = PREFIX + "SELECT ?x WHERE {\n  ?x agk:name ?n ?m .\n}"
    code, out, err = run(["query", text], capsys)
    assert code == 2
    assert out == ""
    assert_one_line_error(err)
    assert "line 3, column 18" in err


def test_query_syntax_error_in_file_names_the_file(tmp_path, capsys):
    q = tmp_path / "broken.rq"
    q.write_text("SELEKT ?x WHERE { ?x ?p ?o }\n", encoding="utf-8")
    code, _, err = run(["query", "--file", q], capsys)
    assert code == 2
    assert_one_line_error(err)
    assert "broken.rq" in err
    assert re.search(r"line 1, column \d+", err)


def test_query_text_and_file_together_exit_2(tmp_path, capsys):
    q = tmp_path / "q.rq"
    q.write_text("ASK {}\n", encoding="utf-8")
    code, out, err = run(["query", "ASK {}", "--file", q], capsys)
    assert code == 2
    assert out == ""
    assert_one_line_error(err)


def test_query_without_text_or_file_exits_2(capsys):
    code, _, err = run(["query"], capsys)
    assert code == 2
    assert_one_line_error(err)


# ------------------------------------------------------------------------------------------- infer


def test_infer_out_writes_trig_that_loads_back(tmp_path, capsys):
    saved = tmp_path / "world.trig"
    code, out, _ = run(["infer", "--out", saved], capsys)
    assert code == 0
    assert out == ""
    ds = Dataset()
    ds.parse(saved, format="trig")
    graphs = {str(g.identifier) for g in ds.graphs() if len(g)}
    assert {ASSERTED, INFERRED} <= graphs
    code, out, _ = run(["query", "--world", saved, "--format", "json", PARTS_OF_PLANT], capsys)
    assert code == 0
    assert local_names(json.loads(out)["results"]["bindings"], "part") == {
        "stem", "peduncle", "truss", "tomato-1", "tomato-2", "tomato-3", "leaf"}


def test_infer_without_out_prints_trig(capsys):
    code, out, _ = run(["infer"], capsys)
    assert code == 0
    ds = Dataset()
    ds.parse(data=out, format="trig")
    assert len(ds.graph(URIRef(INFERRED))) > 0


# ----------------------------------------------------------------------------------------- explain


def test_explain_nominal_relation_names_its_world_file(capsys):
    code, out, _ = run(["explain", "truss", "peduncle"], capsys)
    assert code == 0
    first = out.splitlines()[0]
    assert first.startswith("truss -> peduncle")
    assert "[-1.0, 1.0, 0.5]" in first  # oriented as asked: the file gives peduncle -> truss
    assert "nominal" in out
    assert "thesis-prior.ttl" in out


def test_explain_no_relation_exits_1(capsys):
    code, out, err = run(["explain", "robot", "truss"], capsys)
    assert code == 1
    assert out == ""
    assert "robot" in err and "truss" in err


def test_explain_unknown_object_exits_2(capsys):
    code, out, err = run(["explain", "robot", "nosuch"], capsys)
    assert code == 2
    assert out == ""
    assert_one_line_error(err)
    assert "nosuch" in err


def test_explain_provn(capsys):
    code, out, err = run(["explain", "truss", "peduncle", "--format", "provn"], capsys)
    assert code == 0, err
    assert out.lstrip().startswith("document")
    assert out.rstrip().endswith("endDocument")
    assert "entity(id:peduncle-truss/value/1" in out
    assert "wasAttributedTo(id:peduncle-truss/value/1, id:source/thesis-prior.ttl)" in out


def test_explain_prov_json(capsys):
    code, out, err = run(["explain", "truss", "peduncle", "--format", "json"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    entity = doc["entity"]["id:peduncle-truss/value/1"]
    assert float(entity["agk:x"]["$"]) == 1.0
    assert "id:source/thesis-prior.ttl" in doc["agent"]
    assert [a["prov:agent"] for a in doc["wasAttributedTo"].values()] == ["id:source/thesis-prior.ttl"]


# --------------------------------------------------------------------------------------- scenarios


@pytest.fixture(scope="module")
def suite() -> dict[str, dict]:
    """The packaged suite, run once: each scenario's JSON trace by name."""
    code, out, err = run_quiet(["scenarios", "run", "--json"])
    assert code == 0, err
    lines = out.splitlines()
    traces = [json.loads(line) for line in lines]
    assert len(traces) == len(lines) == len(packaged_scenarios())
    return {t["scenario"]: t for t in traces}


def test_scenarios_run_packaged_suite(suite):
    assert {"thesis-1", "thesis-2", "thesis-3", "thesis-4", "rfid-clip", "nothing-works"} <= set(suite)
    expected_failures = {n for n in suite if n in ("nothing-works", "out-of-reach") or n.endswith(("-impossible",
                                                                                                 "-unripe"))}
    assert suite["nothing-works"]["outcome"] == "failed"
    assert all(suite[n]["outcome"] == "failed" for n in expected_failures)
    assert all(suite[n]["outcome"] == "success" for n in suite if n not in expected_failures)


def test_scenarios_json_trace_contract(suite):
    for trace in suite.values():
        assert {"scenario", "outcome", "steps"} <= set(trace)
        assert trace["steps"]
        for i, step in enumerate(trace["steps"], 1):
            assert {"step", "query", "conclusion"} <= set(step)
            assert step["step"] == i
            assert step["query"] in set("ABCDEFG")
            assert isinstance(step["conclusion"], str) and step["conclusion"]


@pytest.mark.parametrize("name", sorted(TRACES))
def test_scenarios_thesis_traces(suite, name):
    want = [tuple(s.split()) for s in TRACES[name].split(", ")]
    got = [(s["query"], s["conclusion"]) for s in suite[name]["steps"]]
    assert len(got) == {"thesis-1": 5, "thesis-2": 10, "thesis-3": 23, "thesis-4": 27}[name]
    assert got == want


def test_scenarios_thesis_2_derives_robot_truss(suite):
    steps = suite["thesis-2"]["steps"]
    derived = [s["derived"] for s in steps if s["query"] == "C" and "derived" in s]
    assert [{k: d[k] for k in ("relation", "vector")} for d in derived] == [
        {"relation": ["robot", "truss"], "vector": [3.0, 3.0, 3.5]}]
    assert len(derived[0]["covariance"]) == 3, "with its covariance (world axes, m^2)"


def test_scenarios_thesis_3_measures_peduncle_and_reads_truss(suite):
    steps = suite["thesis-3"]["steps"]
    assert any(s["query"] == "C" and s.get("relation") == ["robot", "peduncle"] and s.get("vector") == [0, 0, 4]
               for s in steps)
    assert any(s["query"] == "A" and s.get("relation") == ["robot", "truss"]
               and s.get("vector") == [1, -1, -0.5] for s in steps)


def test_scenarios_list(capsys):
    code, out, _ = run(["scenarios", "list"], capsys)
    assert code == 0
    assert len(out.splitlines()) == len(packaged_scenarios())
    assert "thesis-1-no-disturbance.toml" in out


@pytest.mark.parametrize("old,new", [
    ('"E successful"]', '"E failed"]'),
    ("vector = [3, 3, 3.5]", "vector = [3, 3, 9]"),
], ids=["wrong-step", "wrong-relation"])
def test_scenarios_wrong_expectations_exit_1(tmp_path, capsys, old, new):
    path = scenario_copy(tmp_path, THESIS["thesis-1"], edits=[(old, new)])
    code, out, _ = run(["scenarios", "run", "--json", path], capsys)
    assert code == 1
    trace = json.loads(out)
    assert trace["expectations_met"] is False
    assert trace["mismatches"]
    code, out, _ = run(["scenarios", "run", path], capsys)
    assert code == 1
    assert "EXPECTATIONS NOT MET" in out


def test_scenarios_copy_with_right_expectations_exits_0(tmp_path, capsys):
    path = scenario_copy(tmp_path, THESIS["thesis-1"])
    code, out, _ = run(["scenarios", "run", "--json", path], capsys)
    assert code == 0
    assert json.loads(out)["expectations_met"] is True


def test_scenarios_without_expectations_exit_0(tmp_path, capsys):
    src = scenario_copy(tmp_path, THESIS["thesis-1"], name="src.toml")
    text = src.read_text(encoding="utf-8")
    path = tmp_path / "free.toml"
    path.write_text(text[: text.index("[expect]")], encoding="utf-8")
    code, out, err = run(["scenarios", "run", "--json", path], capsys)
    assert code == 0, err
    trace = json.loads(out)
    assert trace["expectations_met"] is None
    assert trace["outcome"] == "success"


BROKEN = {
    "malformed-toml": [("[truth]", "[truth")],
    "unknown-key": [('name = "thesis-1"', 'name = "thesis-1"\ncolour = "red"')],
    "short-vector": [("robot = [1, 1, 3]", "robot = [1, 1]")],
    "unknown-disturbance-kind": [("[expect]", '[[disturbances]]\nname = "fog"\nkinds = ["Fog"]\n'
                                              'p0 = [0, 0, 0]\nu = [1, 0, 0]\nv = [0, 0, 1]\n\n[expect]')],
    "missing-world": [("world = [", 'world = ["nosuch-world.ttl", ')],
    "position-of-unknown-object": [("truss = [4, 4, 6.5] }", "truss = [4, 4, 6.5], ghost = [1, 2, 3] }")],
}
WHAT = {"malformed-toml": "TOML", "unknown-key": "colour", "short-vector": "robot",
        "unknown-disturbance-kind": "Fog", "missing-world": "nosuch-world.ttl",
        "position-of-unknown-object": "ghost"}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_scenarios_broken_file_exits_2_with_the_problem(tmp_path, capsys, case):
    path = scenario_copy(tmp_path, THESIS["thesis-1"], name=f"{case}.toml", edits=BROKEN[case])
    code, out, err = run(["scenarios", "run", path], capsys)
    assert code == 2
    assert_one_line_error(err)
    assert WHAT[case] in err


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_scenarios_broken_file_message_names_the_scenario_file(tmp_path, capsys, case):
    path = scenario_copy(tmp_path, THESIS["thesis-1"], name=f"{case}.toml", edits=BROKEN[case])
    code, _, err = run(["scenarios", "run", path], capsys)
    assert code == 2
    assert f"{case}.toml" in err


def test_scenarios_broken_world_file_stops_the_suite_before_any_run(tmp_path, capsys):
    good = scenario_copy(tmp_path, THESIS["thesis-1"], name="good.toml")
    bad = scenario_copy(tmp_path, THESIS["thesis-1"], name="bad.toml", edits=BROKEN["missing-world"])
    code, out, _ = run(["scenarios", "run", "--json", good, bad], capsys)
    assert code == 2
    assert out == ""


@pytest.fixture(scope="module")
def thesis_2_saved(tmp_path_factory) -> Path:
    saved = tmp_path_factory.mktemp("saved") / "thesis-2.trig"
    code, _, err = run_quiet(["scenarios", "run", THESIS["thesis-2"], "--save", saved])
    assert code == 0, err
    assert saved.is_file()
    return saved


def test_explain_saved_scenario_world_traces_the_derivation(thesis_2_saved, capsys):
    code, out, err = run(["explain", "--world", thesis_2_saved, "robot", "truss"], capsys)
    assert code == 0, err
    lines = out.splitlines()
    derived = next(i for i, line in enumerate(lines) if "[3.0, 3.0, 3.5]" in line)
    assert "derived" in lines[derived]
    depth = len(lines[derived]) - len(lines[derived].lstrip())
    sources = []
    for line in lines[derived + 1:]:
        if len(line) - len(line.lstrip()) <= depth:
            break
        sources.append(line.strip())
    stem = next(s for s in sources if s.startswith("robot -> stem"))
    assert "measured" in stem and "look" in stem and "camera" in stem
    assert any(s.startswith("stem -> peduncle") and "nominal" in s for s in sources)
    assert any(s.startswith("peduncle -> truss") and "nominal" in s for s in sources)


def test_explain_saved_scenario_world_as_provn(thesis_2_saved, capsys):
    code, out, err = run(["explain", "--world", thesis_2_saved, "robot", "truss", "--format", "provn"], capsys)
    assert code == 0, err
    derived = re.findall(r"wasDerivedFrom\(id:relation/topographic/robot/truss/value/1, ([^,]+),", out)
    assert sorted(derived) == ["id:peduncle-truss/value/1", "id:relation/topographic/robot/stem/value/1",
                               "id:stem-peduncle/value/1"]
    assert re.search(r"used\(id:execution/robot/\d+, id:camera, -\)", out)


def test_saved_scenario_world_answers_queries(thesis_2_saved, capsys):
    q = PREFIX + 'ASK { ?r agk:source ?s ; agk:target ?t . ?s agk:name "robot" . ?t agk:name "stem" }'
    code, out, _ = run(["query", "--world", thesis_2_saved, q], capsys)
    assert (code, out.strip()) == (0, "yes")


# ---------------------------------------------------------------------------------------- validate


def test_validate_move_to_truss_fails_in_words(capsys):
    code, out, _ = run(["validate", "--skill", "move", "--target", "truss"], capsys)
    assert code == 1
    assert "preconditions do not hold" in out
    assert "no topographic relation between the robot and the target is known" in out


def test_validate_look_at_truss_holds(capsys):
    code, out, _ = run(["validate", "--skill", "look", "--target", "truss"], capsys)
    assert code == 0
    assert "preconditions hold" in out


@pytest.mark.parametrize("argv,name", [
    (["--skill", "fly", "--target", "truss"], "fly"),
    (["--skill", "look", "--target", "nosuch"], "nosuch"),
], ids=["unknown-skill", "unknown-target"])
def test_validate_unknown_name_exits_2(capsys, argv, name):
    code, out, err = run(["validate", *argv], capsys)
    assert code == 2
    assert out == ""
    assert_one_line_error(err)
    assert name in err


def test_validate_skill_from_scenario_data_files(capsys):
    scenario = SCENARIOS / "extension-rfid-clip.toml"
    code, out, err = run(["validate", "--scenario", scenario, "--skill", "rfid-scan", "--target", "clip"], capsys)
    assert code == 0, err
    assert "preconditions hold" in out
    code, _, err = run(["validate", "--skill", "rfid-scan", "--target", "clip"], capsys)
    assert code == 2  # without the scenario, neither the skill nor the clip exist


# ------------------------------------------------------------------------------ the console script


def test_console_script_runs_a_scenario(tmp_path):
    proc = shell("scenarios", "run", "--json", str(THESIS["thesis-1"]), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    trace = json.loads(proc.stdout)
    assert trace["scenario"] == "thesis-1" and trace["outcome"] == "success"


def test_console_script_module_entry(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "agrikb", "query", "ASK {}"], capture_output=True, text=True,
                          cwd=tmp_path, timeout=120)
    assert (proc.returncode, proc.stdout.strip()) == (0, "yes")


BAD_TURTLE = """@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix : <https://w3id.org/agrikb/id/> .
:a a agk:Stem ;
   agk:partOf .
"""


@pytest.mark.parametrize("argv", [
    ["query", "SELEKT"],
    ["explain", "robot", "nosuch"],
    ["query", "--world", "missing.ttl", "ASK {}"],
    ["query", "--world", "bad.ttl", "ASK {}"],
    ["scenarios", "run", "missing.toml"],
    ["query", "--format", "xml", "ASK {}"],
], ids=lambda a: " ".join(a))
def test_bad_input_exits_2_without_traceback(tmp_path, argv):
    (tmp_path / "bad.ttl").write_text(BAD_TURTLE, encoding="utf-8")
    proc = shell(*argv, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "internal error" not in proc.stderr
    assert proc.stderr.strip()


def test_malformed_turtle_names_file_and_line(tmp_path, capsys):
    (tmp_path / "bad.ttl").write_text(BAD_TURTLE, encoding="utf-8")
    code, _, err = run(["query", "--world", tmp_path / "bad.ttl", "ASK {}"], capsys)
    assert code == 2
    assert_one_line_error(err)
    assert "bad.ttl, line 4" in err


DISAGREEING = """@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix : <https://w3id.org/agrikb/id/> .
:stem-truss a agk:TopographicRelation ; agk:source :stem ; agk:target :truss ; agk:x 1.0 ; agk:y -1.0 ; agk:z 3.6 .
"""


@pytest.mark.parametrize("tolerance", ["nan", "inf", "-1", "near"])
def test_check_refuses_a_tolerance_that_is_no_distance(tmp_path: Path, capsys, tolerance: str) -> None:
    extra = tmp_path / "disagreeing.ttl"
    extra.write_text(DISAGREEING, encoding="utf-8")
    worlds = [*(f for w in ("thesis-prior.ttl", "thesis-plant.ttl") for f in ("--world", SCENARIOS / "worlds" / w)),
              "--world", extra]
    code, out, _ = run(["check", *worlds], capsys)
    assert code == 1 and "inconsistent: stem -> truss [1.0, -1.0, 3.6]" in out  # the world disagrees ...
    code, out, err = run(["check", *worlds, "--tolerance", tolerance], capsys)
    assert code == 2 and not out  # ... and no tolerance makes that go away
    assert "--tolerance: expected a" in err.splitlines()[-1]


def test_infer_out_dash_is_the_standard_output(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(["infer", "--out", "-"], capsys)
    assert code == 0 and out.startswith("@prefix") and not (tmp_path / "-").exists()


@pytest.mark.parametrize("save", ["", "{tmp}", "{tmp}/no/such/dir/w.trig"],
                         ids=["empty", "a directory", "no directory"])
def test_a_bad_save_path_is_refused_before_anything_runs(tmp_path: Path, capsys, save: str) -> None:
    code, out, err = run(["scenarios", "run", SCENARIOS / "thesis-1-no-disturbance.toml", "--save",
                          save.format(tmp=tmp_path)], capsys)
    assert code == 2 and out == ""  # no trace printed: nothing ran
    assert_one_line_error(err)
    assert "--save" in err or str(tmp_path) in err


def test_an_interrupted_generate_leaves_no_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from agrikb.sim import generate as module

    def interrupted(out, plants, seed, **_):  # noqa: ANN001, ANN003, ANN202
        out.write("@prefix agk: <https://w3id.org/agrikb/ontology#> .\n")
        raise KeyboardInterrupt

    monkeypatch.setattr(module, "write_greenhouse", interrupted)
    target = tmp_path / "g.ttl"
    with pytest.raises(KeyboardInterrupt):
        module.generate(target, 10, progress=False)
    assert list(tmp_path.iterdir()) == []


def test_generate_replaces_a_file_only_when_it_is_whole(tmp_path: Path) -> None:
    from agrikb.sim.generate import generate

    target = tmp_path / "g.ttl"
    target.write_text("old", encoding="utf-8")
    generate(target, 2, progress=False)
    assert target.read_text(encoding="utf-8").count("agk:Stem") >= 2 and list(tmp_path.iterdir()) == [target]


def test_query_federation_is_an_explicit_option(capsys) -> None:
    query = "ASK { SERVICE <http://127.0.0.1:9/sparql> { ?s ?p ?o } }"
    code, _, err = run(["query", query], capsys)
    assert code == 2 and "federated queries are off" in err
    assert_one_line_error(err)
    code, _, err = run(["query", query, "--federation"], capsys)  # allowed: the closed port is the error now
    assert code == 2 and "federated queries are off" not in err and "internal error" not in err


HOSTILE = """@prefix agk: <https://w3id.org/agrikb/ontology#> .
@prefix : <https://w3id.org/agrikb/id/> .
:leaf-x a agk:Leaf ; agk:name "leaf\\u001b]0;owned\\u0007\\u001b[2J" .
"""


def test_control_characters_in_names_do_not_reach_the_terminal(tmp_path: Path, capsys) -> None:
    world = tmp_path / "hostile.ttl"
    world.write_text(HOSTILE, encoding="utf-8")
    query = PREFIX + "SELECT ?n WHERE { ?x a agk:Leaf ; agk:name ?n }"
    code, out, err = run(["query", query, "--world", world], capsys)
    assert code == 0 and "leaf\\u001b]0;owned\\u0007" in out
    assert not re.search("[\x00-\x08\x0b-\x1f\x7f-\x9f]", out + err)
    code, out, err = run(["explain", "leaf\x1b]0;owned\x07", "truss", "--world", world], capsys)
    assert code == 2 and not re.search("[\x00-\x08\x0b-\x1f\x7f-\x9f]", out + err)
    assert_one_line_error(err)


def test_an_error_message_is_one_line_even_when_its_term_is_not(capsys) -> None:
    code, _, err = run(["explain", "robot", "line\nbreak"], capsys)
    assert code == 2 and "line\\nbreak" in err
    assert_one_line_error(err)


def test_a_query_nested_thousands_deep_is_a_clean_error(capsys) -> None:
    query = "SELECT * WHERE " + "{ " * 3000 + "?s ?p ?o" + " }" * 3000
    code, _, err = run(["query", query], capsys)
    assert code == 2 and "internal error" not in err
    assert_one_line_error(err)



def test_skills_lists_each_skill_with_its_kind_and_classes(tmp_path: Path, capsys) -> None:
    code, out, _ = run(["skills"], capsys)
    rows = {line.split()[0]: line.split()[1] for line in out.splitlines()}
    assert code == 0 and rows["look"] == "detection" and rows["move"] == "action" and rows["shake"] == "detection"
    assert "applies to Stem, Truss" in next(line for line in out.splitlines() if line.startswith("look"))
    code, out, _ = run(["skills", "--skills", SCENARIOS / "extensions" / "rfid-scan.ttl"], capsys)
    assert code == 0 and any(line.startswith("rfid-scan") for line in out.splitlines())
