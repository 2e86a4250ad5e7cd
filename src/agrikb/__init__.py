"""agrikb: a knowledge-based world model and decision engine for a tomato-harvesting robot.

The world model (:class:`WorldModel`) keeps the robot's beliefs as RDF with provenance; skills are
SHACL shapes (:class:`SkillLibrary`); the query machine (:class:`QueryMachine`) decides which skill to
run; the simulator (:class:`Simulator`) is the greenhouse it runs in.

The package is layered; each layer imports only the ones below it:

* :mod:`agrikb.kb`: the knowledge base (terms, stores, SPARQL, reasoning, SHACL, provenance,
  relations, topology, the world model) and :mod:`agrikb.kb.loading` (world files);
* :mod:`agrikb.skills`: the skill library and the effects of actions;
* :mod:`agrikb.decision`: the query machine, the planner and the :class:`~agrikb.decision.Executor`
  seam that runs skills;
* :mod:`agrikb.sim`: the simulator, scenarios and the greenhouse generator;
* :mod:`agrikb.views`: explanations, trace tables, drawings and reports;
* :mod:`agrikb.cli`: the command line.

>>> from agrikb import Nominal, WorldModel
>>> world = WorldModel()
>>> _ = world.add_object("robot", "Robot"), world.add_object("stem", "Stem")
>>> world.set_relation("robot", "stem", [2.0, 4.0, 0.0], Nominal("survey")).describe()
'robot -> stem [2.0, 4.0, 0.0] (nominal)'
"""

from typing import TYPE_CHECKING, Any

from .errors import (
    AgrikbError,
    ConflictError,
    InputError,
    IntegrityError,
    NotInvertibleError,
    StoreUnavailableError,
    StoreWriteError,
    UnknownTermError,
)
from .kb.provenance import Derived, Measured, Nominal
from .kb.world import WorldModel
from .version import VERSION

if TYPE_CHECKING:
    from .decision.machine import QueryMachine
    from .sim.simulation import Simulator
    from .skills.library import SkillLibrary

__version__ = VERSION

# Imported when first asked for: the planner behind the query machine is slow to import.
_LAZY = {"QueryMachine": "agrikb.decision.machine", "Simulator": "agrikb.sim.simulation",
         "SkillLibrary": "agrikb.skills.library"}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'agrikb' has no attribute {name!r}")


__all__ = ["AgrikbError", "ConflictError", "Derived", "InputError", "IntegrityError", "Measured", "Nominal",
           "NotInvertibleError", "QueryMachine", "Simulator", "SkillLibrary", "StoreUnavailableError",
           "StoreWriteError", "UnknownTermError", "WorldModel", "__version__"]
