"""Ctrl-C that lands where Python can only print an exception, delivered again.

Python runs a signal's handler between two lines of Python code, wherever they run: inside a finaliser
(``__del__``), a weak reference's callback or a C library's callback into Python (numba compiling through
llvmlite's), the ``KeyboardInterrupt`` the handler raises cannot propagate, is printed through
``sys.unraisablehook``, and the work goes on as if no key had been pressed. :func:`interrupts_kept` raises it again
in the main thread at its next line of Python. The command line keeps its own hook, which does the same for its
stop signals (:mod:`pneumanip.cli.common`); this one stands in where no hook but Python's own is installed (a
script or a notebook calling :func:`pneumanip.episode.run`).
"""

import contextlib
import signal
import sys
import threading

_in_hook = threading.Event()  # set while the main thread is in the hook, where a raise would be printed again
_scheduled = threading.Event()  # an interrupt is on its way (one a block)


def _delivered_again(info) -> None:
    if not isinstance(info.exc_value, KeyboardInterrupt):
        return sys.__unraisablehook__(info)
    if _scheduled.is_set():  # one is on its way: a second would break the clean-up the first starts
        return
    _scheduled.set()
    _in_hook.set()
    try:
        threading.Thread(target=_interrupt_main_once_out, name="pneumanip-ctrl-c", daemon=True).start()
    finally:
        _in_hook.clear()


def _interrupt_main_once_out() -> None:
    """The interrupt, from another thread once the main thread has left the hook: raised inside it, the
    ``KeyboardInterrupt`` would be unraisable once more."""
    import _thread
    import time

    time.sleep(0.001)
    while _in_hook.is_set():
        time.sleep(0.001)
    _thread.interrupt_main(signal.SIGINT)  # at the main thread's next line of Python, as the key itself


@contextlib.contextmanager
def interrupts_kept():
    """For the block, a ``KeyboardInterrupt`` that could only be printed is raised again in the main thread. Only
    where Python's own hook is in place (another's, such as the command line's or pytest's, is left to its owner)
    and only from the main thread, whose signals these are."""
    if threading.current_thread() is not threading.main_thread() or sys.unraisablehook is not sys.__unraisablehook__:
        yield
        return
    sys.unraisablehook = _delivered_again
    _scheduled.clear()
    try:
        yield
    finally:
        if sys.unraisablehook is _delivered_again:
            sys.unraisablehook = sys.__unraisablehook__
