"""The version of agrikb, in one place (the package, the report and the wheel's metadata read it)."""

VERSION = "0.1.0"
