"""Controllers: the seed's LQR (eigenvector method) and two-phase controller, a stronger servo,
point-to-point control of end-stop axes, observers, and tuning on the simulator.

The lookups here load pneumanip's own controllers (and then any a package registers,
:mod:`pneumanip.registry`) the first time a name is asked for.
"""

import threading

from pneumanip import registry
from pneumanip.errors import ConfigError
from pneumanip.params.checks import did_you_mean

_loaded = False
_loading = threading.RLock()  # threads that look names up at once wait for one to register them


def load_builtin_controllers() -> None:
    """Register pneumanip's own controllers (once per process), then the entry points' (once, or again after
    :func:`pneumanip.registry.reload_plugins`)."""
    global _loaded
    with _loading:
        if not _loaded:
            from pneumanip.controllers import onoff, replay, servo, trajectory, twophase
            from pneumanip.controllers.arm import regulator

            for m in (twophase, servo, trajectory, onoff, regulator, replay):
                for spec in getattr(m, "SPECS", None) or (m.SPEC,):
                    registry.register_controller(spec)
            _loaded = True
        registry.load_plugins(registry.CONTROLLERS)


def controller_names() -> list[str]:
    """Every registered controller's name, sorted."""
    load_builtin_controllers()
    return sorted(registry.controllers)


def get_controller(name: str):
    """The :class:`~pneumanip.controllers.base.ControllerSpec` called ``name``."""
    load_builtin_controllers()
    if name not in registry.controllers:
        raise ConfigError(f"unknown controller {name!r} (controllers: {', '.join(controller_names())})"
                          f"{did_you_mean(name, registry.controllers)}")
    return registry.controllers[name]


def _main_valve(scene) -> str:
    """The kind of valve on ``scene``'s main axis: "proportional" or "on-off"."""
    from pneumanip.actuators.valves import PROPORTIONAL  # with numpy: not needed to list the built-in scenes

    drive = scene.default_config()["drives"][scene.axis(scene.main_axis).drive]
    return "proportional" if drive.valve.kind == PROPORTIONAL else "on-off"


def fits(spec, scene, valve: str | None = None) -> bool:
    """Whether controller ``spec`` can drive ``scene``'s main axis (``valve``: its kind, where known already)."""
    axis = scene.axis(scene.main_axis)
    kind = valve or _main_valve(scene)
    return (spec.valve in (None, kind) and spec.unit in (None, axis.unit)
            and (spec.scenes is None or scene.name in spec.scenes))


def why_not(spec, scene) -> str:
    """Why controller ``spec`` does not fit ``scene``'s main axis (:func:`fits` is False): one clause."""
    from pneumanip.actuators.valves import PROPORTIONAL

    axis = scene.axis(scene.main_axis)
    kind = "proportional" if scene.default_config()["drives"][axis.drive].valve.kind == PROPORTIONAL else "on-off"
    if spec.valve not in (None, kind):
        closed = [n for n in controllers_for(scene) if not registry.controllers[n].whole_scene]
        if kind == "on-off" and not closed:
            return (f"the main axis {axis.name!r} has an on/off valve, and no closed-loop controller fits an "
                    "on/off axis")
        has = "an on/off" if kind == "on-off" else f"a {kind}"
        drives = "an on/off" if spec.valve == "on-off" else f"a {spec.valve}"
        return f"the main axis {axis.name!r} has {has} valve, and {spec.name!r} drives {drives} one"
    if spec.unit not in (None, axis.unit):
        what = {"m": "a linear axis (m)", "rad": "a rotary axis (rad)"}
        return f"the main axis {axis.name!r} is {what.get(axis.unit, axis.unit)}, and {spec.name!r} drives " \
               f"{what.get(spec.unit, spec.unit)}"
    return f"{spec.name!r} is for the scenes {', '.join(spec.scenes)}"


def controller_specs_for(scene) -> list:
    """The specs of the registered controllers that fit ``scene``."""
    load_builtin_controllers()
    return [registry.controllers[n] for n in controllers_for(scene)]


def controllers_for(scene) -> tuple[str, ...]:
    """The registered controllers that fit ``scene``: the scene's default first, then by name, those that
    drive the whole scene (``replay``) last."""
    load_builtin_controllers()
    valve = _main_valve(scene)  # the scene's tree made once, not once a controller
    names = [n for n in sorted(registry.controllers, key=lambda n: (registry.controllers[n].whole_scene, n))
             if fits(registry.controllers[n], scene, valve)]
    if scene.default_controller in names:
        names.remove(scene.default_controller)
        names.insert(0, scene.default_controller)
    return tuple(names)


__all__ = ["controller_names", "controller_specs_for", "controllers_for", "fits", "get_controller",
           "load_builtin_controllers", "why_not"]
