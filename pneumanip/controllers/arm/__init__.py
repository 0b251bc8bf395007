"""The seed's LQR for the Tsiclon angle manipulator: its parameters (:mod:`~pneumanip.controllers.arm.params`),
the seed's model and design (:mod:`~pneumanip.controllers.arm.model`, :mod:`~pneumanip.controllers.arm.design`,
:mod:`~pneumanip.controllers.arm.riccati`), the compiled law (:mod:`~pneumanip.controllers.arm.law`), the encoder-only
observer (:mod:`~pneumanip.controllers.arm.observers`) and the controllers
(:mod:`~pneumanip.controllers.arm.regulator`).
"""

_FACE = {
    "ArmLQRParams": "params",
    "ArmObserverParams": "params",
    "ArmLQR": "regulator",
    "ArmNonlinearLQR": "regulator",
    "SPECS": "regulator",
}


def __getattr__(name: str):
    # the names load with their module when first asked for: importing the package loads none of them
    if name in _FACE:
        import importlib

        return getattr(importlib.import_module(f"pneumanip.controllers.arm.{_FACE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ['ArmLQR', 'ArmLQRParams', 'ArmNonlinearLQR', 'ArmObserverParams', 'SPECS']
