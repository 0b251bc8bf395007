"""Fitting a drive to a record: the excitation that makes one (:mod:`~pneumanip.identification.excitation`),
the fit (:mod:`~pneumanip.identification.fit`) and its picture (:mod:`~pneumanip.identification.plot`).
"""

from pneumanip._face import lazy

_FACE = {
    "Excitation": "excitation",
    "Data": "record",
    "Fit": "fit",
    "identify": "fit",
    "read_data": "record",
}

__getattr__ = lazy(__name__, _FACE)


__all__ = ["Data", "Excitation", "Fit", "identify", "read_data"]
