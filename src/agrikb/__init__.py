"""agrikb: a knowledge-based world model and decision engine for a tomato-harvesting robot.

The world model (:class:`WorldModel`) keeps the robot's beliefs as RDF with provenance; skills are
SHACL shapes (:class:`SkillLibrary`); the query machine (:class:`QueryMachine`) decides which skill to
run; the simulator (:class:`Simulator`) is the greenhouse it runs in.
"""

from .errors import AgrikbError, InputError, IntegrityError, NotInvertibleError, UnknownTermError
from .provenance import Derived, Measured, Nominal
from .world import WorldModel

__version__ = "0.1.0"

__all__ = ["AgrikbError", "Derived", "InputError", "IntegrityError", "Measured", "Nominal",
           "NotInvertibleError", "UnknownTermError", "WorldModel", "__version__"]
