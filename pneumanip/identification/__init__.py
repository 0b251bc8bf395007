"""Fitting a drive to a record: the excitation that makes one (:mod:`~pneumanip.identification.excitation`),
the fit (:mod:`~pneumanip.identification.fit`) and its picture (:mod:`~pneumanip.identification.plot`).
"""

_FACE = {
    "Excitation": "excitation",
    "Data": "record",
    "Fit": "fit",
    "identify": "fit",
    "read_data": "record",
}


def __getattr__(name: str):
    # the names load with their module when first asked for: importing the package loads none of them
    if name in _FACE:
        import importlib

        return getattr(importlib.import_module(f"pneumanip.identification.{_FACE[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ['Data', 'Excitation', 'Fit', 'identify', 'read_data']
