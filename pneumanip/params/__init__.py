"""A scene's parameters: the dotted tree of frozen dataclasses (:mod:`~pneumanip.params.config`), values
with units (:mod:`~pneumanip.params.units`) and the checks every field goes through (:mod:`~pneumanip.params.checks`).
"""

