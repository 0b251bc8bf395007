"""Testing a controller with pytest: assertions that read like the requirement, and the pytest plugin's fixtures.

``assert_settles(result, "x", band="0.3mm", within="0.5s")`` and
``assert_sweep(runs, "x.steady_state_error", percentile=95, below="0.05mm")``; the plugin
(:mod:`pneumanip.testing.plugin`, active once pneumanip is installed) gives the ``pneumanip_run`` and
``pneumanip_sweep`` fixtures and draws a failed run's step response. ``docs/testing.md`` walks through it.
"""

from pneumanip.testing.assertions import RequirementFailed, SweepRun, assert_settles, assert_sweep
from pneumanip.testing.invocation import Invocation

__all__ = ["Invocation", "RequirementFailed", "SweepRun", "assert_settles", "assert_sweep"]
