"""Compiled code: numba applied lazily (:mod:`~pneumanip._native.jit`), its functions kept as objects and
loaded without numba (:mod:`~pneumanip._native.objects`, :mod:`~pneumanip._native.build`), and MuJoCo's C batch
with the layer's apply callback (:mod:`~pneumanip._native.mjbatch`).
"""

