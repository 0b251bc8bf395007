"""The seed's LQR for the Tsiclon angle manipulator: its parameters (:mod:`~pneumanip.controllers.arm.params`),
the seed's model and design (:mod:`~pneumanip.controllers.arm.model`, :mod:`~pneumanip.controllers.arm.design`,
:mod:`~pneumanip.controllers.arm.riccati`), the compiled law (:mod:`~pneumanip.controllers.arm.law`), the encoder-only
observer (:mod:`~pneumanip.controllers.arm.observers`) and the controllers
(:mod:`~pneumanip.controllers.arm.regulator`).
"""

from pneumanip._face import lazy

_FACE = {
    "ArmLQRParams": "params",
    "ArmObserverParams": "params",
    "ArmLQR": "regulator",
    "ArmNonlinearLQR": "regulator",
    "SPECS": "regulator",
}

__getattr__ = lazy(__name__, _FACE)


__all__ = ["ArmLQR", "ArmLQRParams", "ArmNonlinearLQR", "ArmObserverParams", "SPECS"]
