"""Recording runs to rerun: an ``.rrd`` file written as the run goes, a live viewer, or both.

The only part of pneumanip that imports rerun; nothing imports it unless a recorder is
asked for. :class:`RerunRecorder` (:mod:`.recorder`) is the ``recorder`` of
:func:`pneumanip.episode.loop.run`; :mod:`.series` says what is logged, :mod:`.geometry` draws the
model's geoms and frames the camera, :mod:`.blueprint` lays out the panels, :mod:`.reading` reads
a recording back, :mod:`.viewer` renders one in rerun's viewer headless (``make screenshots``).

What a recording holds (timeline ``sim_time``, a duration in s). The data are SI (``m``, ``rad``,
``Pa``; the valve current in mA, as its name says); ``display/`` holds what the panels draw, in the
units an engineer reads (mm, deg, bar), derived from the data:

==========================================  ==========  ====================================
entity                                      unit        what
==========================================  ==========  ====================================
``world/<body>``                            m, quat     the body's world pose, at ``display_hz``
``world/<body>/<geom>``                     m           the geom (static), posed in its body
``axes/<axis>/position``                    m or rad    the true axis position
``axes/<axis>/target``                      m or rad    the move's target
``axes/<axis>/error``                       m or rad    ``target - position``
``axes/<axis>/velocity``                    m/s, rad/s  the axis joint's velocity
``drives/<drive>/pressure_a``, ``_b``       Pa          absolute chamber pressures
``drives/<drive>/current_ma``               mA          valve current incl. dither (proportional valves)
``drives/<drive>/dac_code``                 code        the DAC code commanded (proportional valves)
``drives/<drive>/command``                  -1, 0, 1    the valve position commanded (on/off valves)
``controllers/<axis>/<signal>``             as named    every signal of ``controller.signals()`` (1)
``air/consumption_nl``                      NL          air drawn so far, normal litres (DIN 1343)
``display/axes/<axis>/position``            mm or deg   two series: position, target
``display/axes/<axis>/error``               mm or deg   three series: error, +band, -band (settling band)
``display/drives/<drive>/pressure``         bar abs     two series: chamber A, chamber B
==========================================  ==========  ====================================

(1) Under the axis for a controller of one axis, under its key in the scene's controllers dict
for a group (e.g. ``controllers/point-to-point/command_0``); a signal with several values per
simulation becomes ``<signal>_<k>``.

Series are sampled at ``scalar_hz`` (the first control instant of each ``1/scalar_hz``
interval, and the initial state), body poses at ``display_hz``. Geoms of groups 0-2 are drawn, meshes
as MuJoCo compiled them (scaled, in the geom's frame; once, static); height fields and SDFs are not;
an infinite floor is drawn as a slab reaching a quarter of the machine's size beyond it. The properties
are ``run`` (scene, controller, seed, nsim, sim_index, axes, units, targets, settling bands, the axes'
drives, which controller drives which axes) and ``parameters``: every config leaf as two aligned lists,
``path`` (dotted, e.g. ``drives.x.cylinder.bore_m``) and ``value`` (JSON text); :func:`read_parameters`
gives them as a dict.
"""

from pneumanip.recording._names import APPLICATION_ID as APPLICATION_ID
from pneumanip.recording._names import TIMELINE
from pneumanip.recording.reading import (
    read_entity_paths,
    read_parameters,
    read_poses,
    read_properties,
    read_scalars,
    read_static,
)
from pneumanip.recording.recorder import SEND_PERIOD_S, SEND_WALL_S, RerunRecorder
from pneumanip.recording.recorder import VIEWER_PORT as VIEWER_PORT

__all__ = [
    "SEND_PERIOD_S", "SEND_WALL_S", "TIMELINE", "RerunRecorder",
    "read_entity_paths", "read_parameters", "read_poses", "read_properties", "read_scalars", "read_static",
]
