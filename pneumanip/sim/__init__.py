"""The pneumatic layer stepped with MuJoCo: one or many simulations (:mod:`~pneumanip.sim.simulation`), their
control periods in compiled code (:mod:`~pneumanip.sim.periods`) and a drive's finite-difference linearisation
(:mod:`~pneumanip.sim.linearisation`).
"""

_FACE = {
    "Simulation": "simulation",
    "Linearisation": "linearisation",
    "linearise": "linearisation",
}


def __getattr__(name: str):
    # the names load with their module when first asked for: importing the package loads none of them
    if name in _FACE:
        import importlib

        return getattr(importlib.import_module(f"pneumanip.sim.{_FACE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ['Linearisation', 'Simulation', 'linearise']
