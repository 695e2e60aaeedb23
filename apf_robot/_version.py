"""The package's version: its one home (hatch reads it for the build; modules import it from
here, never from the package root, so that no module needs ``apf_robot/__init__`` first)."""

__version__ = "0.3.0"
