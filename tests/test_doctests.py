"""The examples in the package's docstrings run and print what they show."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import agrikb

NAMES = sorted(m.name for m in pkgutil.walk_packages(agrikb.__path__, "agrikb.") if m.name != "agrikb.__main__")
WITH_EXAMPLES = [n for n in ["agrikb", *NAMES]
                 if any(t.examples for t in doctest.DocTestFinder().find(importlib.import_module(n)))]


def test_the_public_imports_users_write_work() -> None:
    from agrikb import Measured, Nominal, QueryMachine, Simulator, SkillLibrary, WorldModel
    from agrikb.skills import SKILL
    from agrikb.skills import SkillLibrary as Library

    assert SkillLibrary is Library and SKILL.look.endswith("#look")
    assert {c.__name__ for c in (Measured, Nominal, QueryMachine, Simulator, WorldModel)} == {
        "Measured", "Nominal", "QueryMachine", "Simulator", "WorldModel"}
    with pytest.raises(AttributeError, match="no attribute 'Nothing'"):
        agrikb.Nothing  # noqa: B018


def test_some_modules_have_examples() -> None:
    assert {"agrikb", "agrikb.errors", "agrikb.kb.naming", "agrikb.kb.rendering", "agrikb.kb.topology",
            "agrikb.kb.loading.rules", "agrikb.kb.specs"} <= set(WITH_EXAMPLES)


@pytest.mark.parametrize("name", WITH_EXAMPLES)
def test_docstring_examples(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted and not result.failed
