"""Scenario files: YAML -> a checked, typed :class:`Scenario` (``docs/scenarios.md``).

- :mod:`cosim.scenario.schema`: the keys and value types, and how violations are worded;
- :mod:`cosim.scenario.semantics`: shapes, the time grid and consistency between sections;
- :mod:`cosim.scenario.loading`: defaults, paths, and the typed objects of :mod:`cosim.scenario.model`.
"""

from cosim.scenario.loading import load_scenario, validate
from cosim.scenario.model import Scenario

__all__ = ["Scenario", "load_scenario", "validate"]
