"""The fixtures of the property tests, for the regression tests of what they found."""

from ..test_properties import cli_root, workspace

__all__ = ["cli_root", "workspace"]
