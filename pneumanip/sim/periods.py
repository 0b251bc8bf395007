"""Control periods of one simulation in one C call: the controllers' compiled updates, then the layer and
MuJoCo's steps, then the axes' positions logged, period after period.

A period from Python costs about 20 us of interpreter on top of its 8 us of compiled work (the gantry: five
drives and ``mj_step``), so a run stepped one period per call runs at a third of the speed its C could.
Here the episode hands over what every period calls, each a compiled function and the row of its arguments
(:meth:`pneumanip._native.objects.NativeCall.bind`): the controllers' updates in their order, then the layer's loop
(the C function of :meth:`~pneumanip.actuators.layer.PneumaticLayer.steps_with_mujoco`, its own frame), and
:func:`control_periods` runs ``n`` periods of them. The same calls on the same rows as from Python, so the
same bits. It stops early where Python has work at the period's end: a controller or the layer failed (Python
raises as it would have), or MuJoCo reset the simulation (its time went back; Python's checks report it).
"""

import numpy as np

from pneumanip._native.jit import njit

# the frame control_periods reads and writes (int64[NFRAME])
(
    PF_N, PF_EVERY, PF_NCALL, PF_CALLS, PF_LOOP, PF_MODEL, PF_DATA, PF_LFRAME, PF_LDONE,
    PF_TIME, PF_QPOS, PF_NQ, PF_NAXIS, PF_QIDX, PF_POS, PF_TLOG, PF_ROW,
    PF_DONE, PF_STATUS, PF_WHICH,
    NFRAME,
) = range(21)
# PF_CALLS: an int64 table, three words per call: the C function (void(void*)), its argument row, and the index in
# that row of the word the function sets as it returns. PF_LOOP: the layer's loop (void(intp, intp, int32, intp))
# with its frame PF_LFRAME (for PF_EVERY steps a call) and the (1,) count of steps it did, PF_LDONE. PF_POS,
# PF_TLOG: the log (rows x naxis, rows), written from row PF_ROW + 1 on. Out: PF_DONE periods completed; PF_STATUS
# 0 (all done, or stopped at a reset), 1 (call PF_WHICH did not return: an exception in its compiled code), 2 (the
# layer's loop failed)
OK, CALL_RAISED, LAYER_FAILED = 0, 1, 2

_i64_at = _f64_at = _call_row = _call_loop = carray = None


def _bind() -> None:
    """The raw-memory reads and the two calls by address :func:`control_periods` needs (before it compiles)."""
    global _i64_at, _f64_at, _call_row, _call_loop, carray
    if _call_row is not None:
        return
    from llvmlite import ir
    from numba import carray, types
    from numba.extending import intrinsic

    def pointer(target):
        @intrinsic
        def at(typingctx, address):
            def codegen(context, builder, signature, args):
                return builder.inttoptr(args[0], context.get_value_type(target))

            return target(types.intp), codegen

        return at

    def codegen_call(context, builder, signature, values):  # values[0] the C function's address, then its arguments
        ty = ir.FunctionType(ir.VoidType(), [context.get_value_type(t) for t in signature.args[1:]])
        builder.call(builder.inttoptr(values[0], ty.as_pointer()), values[1:])
        return context.get_dummy_value()

    @intrinsic
    def call_row(typingctx, function, row):  # void f(void *row)
        return types.void(types.intp, types.intp), codegen_call

    @intrinsic
    def call_loop(typingctx, function, model, data, sim, frame):  # void f(const mjModel*, mjData*, int, void*)
        return types.void(types.intp, types.intp, types.intp, types.int32, types.intp), codegen_call

    _i64_at, _f64_at = pointer(types.CPointer(types.int64)), pointer(types.CPointer(types.float64))
    _call_row, _call_loop = call_row, call_loop


@njit("void(intp)", cfunc=True, cache=True, before=_bind)
def control_periods(frame_address):
    """``PF_N`` control periods of one simulation as the frame at ``frame_address`` describes them (see above)."""
    fr = carray(_i64_at(frame_address), (NFRAME,))
    ncall = fr[PF_NCALL]
    calls = carray(_i64_at(fr[PF_CALLS]), (3 * ncall + 1,))
    ldone = carray(_i64_at(fr[PF_LDONE]), (1,))
    time = carray(_f64_at(fr[PF_TIME]), (1,))
    naxis = fr[PF_NAXIS]
    qidx = carray(_i64_at(fr[PF_QIDX]), (naxis + 1,))
    qpos = carray(_f64_at(fr[PF_QPOS]), (fr[PF_NQ],))
    row0 = fr[PF_ROW]
    n = fr[PF_N]
    pos = carray(_f64_at(fr[PF_POS]), ((row0 + n + 1) * naxis,))
    tlog = carray(_f64_at(fr[PF_TLOG]), (row0 + n + 1,))
    fr[PF_STATUS] = OK
    for k in range(n):
        fr[PF_DONE] = k
        for c in range(ncall):
            row, word = calls[3 * c + 1], calls[3 * c + 2]
            done = carray(_i64_at(row + 8 * word), (1,))
            done[0] = 0
            _call_row(calls[3 * c], row)
            if done[0] == 0:
                fr[PF_STATUS], fr[PF_WHICH] = CALL_RAISED, c
                return
        t_before = time[0]
        ldone[0] = -1
        _call_loop(fr[PF_LOOP], fr[PF_MODEL], fr[PF_DATA], np.int32(0), fr[PF_LFRAME])
        if ldone[0] != fr[PF_EVERY]:  # a drive failed, or the loop raised
            fr[PF_STATUS] = LAYER_FAILED
            return
        r = row0 + k + 1
        tlog[r] = time[0]
        for a in range(naxis):
            pos[r * naxis + a] = qpos[qidx[a]]
        if time[0] < t_before:  # MuJoCo reset the simulation: Python's checks report it
            fr[PF_DONE] = k + 1
            return
    fr[PF_DONE] = n


class Periods:
    """:func:`control_periods` set up for one simulation's run: its calls, the layer's loop, the log.

    Args:
      layer: the PneumaticLayer (one simulation), its loop made (``_frame_for``).
      model, data: its MjModel and MjData.
      calls: every control period's compiled calls in order, ``(address, row, done_word, args, function)`` each
        (:meth:`pneumanip._native.objects.NativeCall.bind`); held here with their arguments.
      qidx: ``(naxis,)`` the logged axes' addresses in ``qpos``.
      t_log, pos: ``(rows,)`` and ``(rows, 1, naxis)`` float64, C-contiguous: the run's log, held.
    """

    def __init__(self, layer, model, data, calls: list, qidx, t_log: np.ndarray, pos: np.ndarray):
        from pneumanip._native.jit import compiled
        from pneumanip._native.mjbatch import field_offsets

        if not (t_log.flags.c_contiguous and pos.flags.c_contiguous and pos.shape[1] == 1):
            raise ValueError("control_periods logs one simulation into C-contiguous arrays")
        self._keep = (calls, model, data, t_log, pos)
        self.table = np.array([[a, row.ctypes.data, word] for a, row, word, *_ in calls] or np.zeros((0, 3)),
                              np.int64).reshape(-1)
        self.functions = [c[4] for c in calls]
        self.qidx = np.ascontiguousarray(qidx, np.int64)
        f = self.frame = np.zeros(NFRAME, np.int64)
        f[PF_NCALL], f[PF_CALLS] = len(calls), self.table.ctypes.data
        f[PF_LOOP], f[PF_LFRAME], f[PF_LDONE] = layer._loop.address, layer._frame.ctypes.data, layer._done.ctypes.data
        f[PF_MODEL], f[PF_DATA] = model._address, data._address
        f[PF_TIME] = data._address + field_offsets()["d.time"]
        f[PF_QPOS], f[PF_NQ] = data.qpos.ctypes.data, model.nq
        f[PF_NAXIS], f[PF_QIDX] = self.qidx.size, self.qidx.ctypes.data
        f[PF_POS], f[PF_TLOG] = pos.ctypes.data, t_log.ctypes.data
        self.rows = t_log.shape[0]
        self._c = compiled(control_periods).ctypes

    def run(self, n: int, every: int, row: int) -> tuple[int, int, int]:
        """``n`` periods of ``every`` steps (the layer's frame set for them) logged from ``row + 1`` on:
        ``(done, status, which)`` (see the frame above)."""
        if not (0 <= row and row + n < self.rows):
            raise ValueError(f"control_periods: {n} periods from row {row} overrun the log of {self.rows}")
        f = self.frame
        f[PF_N], f[PF_EVERY], f[PF_ROW] = n, every, row
        self._c(f.ctypes.data)
        return int(f[PF_DONE]), int(f[PF_STATUS]), int(f[PF_WHICH])
