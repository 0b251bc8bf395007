"""pneumanip: servo-pneumatic manipulators for construction automation, simulated on MuJoCo.

Subpackages: :mod:`pneumanip.actuators` (the pneumatic drives and the layer that couples them
to MuJoCo), :mod:`pneumanip.controllers`, :mod:`pneumanip.scenes`; models in ``pneumanip/mjcf``.
"""

from pneumanip.errors import ConfigError, PneumanipError, SimulationDiverged

__version__ = "0.1.0"
__all__ = ["ConfigError", "PneumanipError", "SimulationDiverged", "__version__"]
