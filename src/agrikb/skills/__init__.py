"""Skills as data: the skill library (what each skill needs and obtains, as SHACL shapes) and the
effects a successful action writes into the world model."""

from .library import SKILL, Condition, Skill, SkillKind, SkillLibrary, check_integrity, focused_graph, validation_graph

__all__ = ["SKILL", "Condition", "Skill", "SkillKind", "SkillLibrary", "check_integrity", "focused_graph",
           "validation_graph"]
