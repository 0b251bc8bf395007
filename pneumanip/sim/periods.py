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

This module is over 400 lines because one simulation's loop, a batch's and the pressure extremes they sample
read one frame, whose words are defined here once with the loops that read them.
"""

import ctypes

import mujoco
import numpy as np

from pneumanip._native.jit import njit
from pneumanip._native.objects import data_address

# the frame control_periods reads and writes (int64[NFRAME])
(
    PF_N, PF_EVERY, PF_NCALL, PF_CALLS, PF_LOOP, PF_MODEL, PF_DATA, PF_LFRAME, PF_LDONE,
    PF_TIME, PF_QPOS, PF_NQ, PF_NAXIS, PF_QIDX, PF_POS, PF_TLOG, PF_ROW,
    PF_DONE, PF_STATUS, PF_WHICH,
    PF_BATCH, PF_APPLY, PF_NSIM, PF_STRIDE, PF_NEXTRA, PF_EXTRA, PF_XLOG, PF_NFAILED,
    PF_D_TIME, PF_D_QPOS, PF_SIM_DONE, PF_SIM_STATUS, PF_SIM_WHICH,
    PF_CHECK_EVERY, PF_SINCE, PF_WARN, PF_WSTRIDE, PF_NWARN, PF_NFATAL, PF_FATAL, PF_D_WARN,
    PF_XT_EVERY, PF_XT_COUNT, PF_XT_NCOL, PF_XT_COLS, PF_XT_NDRIVE, PF_XT_LO, PF_XT_HI,
    PF_ROWS, PF_POS_RS, PF_POS_SS, PF_XLOG_RS, PF_XLOG_SS,
    NFRAME,
) = range(54)
# PF_CALLS: an int64 table, three words per call: the C function (void(void*)), its argument row, and the index in
# that row of the word the function sets as it returns. PF_LOOP: the layer's loop (void(intp, intp, int32, intp))
# with its frame PF_LFRAME (for PF_EVERY steps a call) and the (nsim,) count of steps it did, PF_LDONE. PF_POS,
# PF_TLOG: the log (rows x nsim x naxis, rows), written from row PF_ROW + 1 on; PF_ROWS its rows, PF_POS_RS and
# PF_POS_SS the doubles from one row and one simulation to the next (a simulation's samples lie together where
# a batch logs: a period's write then follows its last one, not a row of every simulation on). PF_BATCH: MuJoCo's
# batch (``mjBatch*``) whose simulations the loop steps through PF_APPLY (``mjb_apply``), or 0 for one simulation
# (PF_MODEL, PF_DATA); PF_TIME and PF_QPOS then address simulation 0's time and qpos, each next simulation's
# PF_STRIDE bytes on. PF_EXTRA: PF_NEXTRA more doubles logged each period, two words each (simulation 0's address,
# the bytes to the next one's), into PF_XLOG (rows x nsim x nextra; PF_XLOG_RS, PF_XLOG_SS as for PF_POS). Out:
# PF_DONE periods completed; PF_STATUS 0 (all done, or stopped at a reset), 1 (call PF_WHICH did not return: an
# exception in its compiled code), 2 (the layer's loop failed), 3 (the batch reported PF_NFAILED simulations failed
# in the loop).
# :func:`batch_periods` reads the same frame, for each simulation on its own: PF_CALLS then holds nsim tables of
# ncall calls (each simulation's), PF_D_TIME and PF_D_QPOS are the offsets in mjData of its time and of its qpos
# pointer, and each simulation's PF_DONE, PF_STATUS and PF_WHICH go to the (nsim,) int64 arrays PF_SIM_DONE,
# PF_SIM_STATUS, PF_SIM_WHICH.
# MuJoCo's warnings are read where Simulation.step reads them, every PF_CHECK_EVERY steps (PF_SINCE steps since the
# last check at the start): the counts (int32) of the PF_NFATAL warnings PF_FATAL (int64) at PF_WARN + 8 x warning
# (+ PF_WSTRIDE x simulation), against those of the last check, PF_NWARN ((nsim, nfatal) int64); a new one stops
# the loop after its period with status 4, for Python's check to raise. batch_periods reads them in mjData, at
# PF_D_WARN, against their counts at its start.
# Extremes: after every period whose number in the run (PF_XT_COUNT periods before this call) is a multiple of
# PF_XT_EVERY (0: never), the running minimum and maximum over PF_XT_NCOL columns of state into PF_XT_LO and
# PF_XT_HI ((nsim, PF_XT_NDRIVE) float64, C-contiguous) as np.minimum and np.maximum take them (a NaN stays);
# PF_XT_COLS holds three words a column: simulation 0's drive 0's address, the bytes to the next simulation's
# and to the next drive's. A period that stops the loop (a reset, a warning, a failure) is not sampled.
OK, CALL_RAISED, LAYER_FAILED, BATCH_FAILED, WARNED = 0, 1, 2, 3, 4
_NWARNING = mujoco.mjtWarning.mjNWARNING.value

_i64_at = _f64_at = _i32_at = _call_row = _call_loop = _call_apply = carray = None


def _bind() -> None:
    """The raw-memory reads and the calls by address :func:`control_periods` needs (before it compiles)."""
    global _i64_at, _f64_at, _i32_at, _call_row, _call_loop, _call_apply, carray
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

    def codegen_call_int(context, builder, signature, values):  # as codegen_call, for a function returning int
        ty = ir.FunctionType(ir.IntType(32), [context.get_value_type(t) for t in signature.args[1:]])
        return builder.call(builder.inttoptr(values[0], ty.as_pointer()), values[1:])

    @intrinsic
    def call_row(typingctx, function, row):  # void f(void *row)
        return types.void(types.intp, types.intp), codegen_call

    @intrinsic
    def call_loop(typingctx, function, model, data, sim, frame):  # void f(const mjModel*, mjData*, int, void*)
        return types.void(types.intp, types.intp, types.intp, types.int32, types.intp), codegen_call

    @intrinsic
    def call_apply(typingctx, function, batch, sims, nsims, func, arg, save):  # mjb_apply
        return types.int32(types.intp, types.intp, types.intp, types.int32, types.intp, types.intp,
                           types.int32), codegen_call_int

    _i64_at, _f64_at = pointer(types.CPointer(types.int64)), pointer(types.CPointer(types.float64))
    _i32_at = pointer(types.CPointer(types.int32))
    _call_row, _call_loop, _call_apply = call_row, call_loop, call_apply


@njit(inline="always")  # into the loops below, after _bind
def _extremes(fr, cols, i):
    """Simulation ``i``'s extremes sampled (see the frame above): its running minimum and maximum of each column."""
    ndrive = fr[PF_XT_NDRIVE]
    lo = carray(_f64_at(fr[PF_XT_LO] + 8 * ndrive * i), (ndrive,))
    hi = carray(_f64_at(fr[PF_XT_HI] + 8 * ndrive * i), (ndrive,))
    for c in range(fr[PF_XT_NCOL]):
        for j in range(ndrive):
            x = carray(_f64_at(cols[3 * c] + i * cols[3 * c + 1] + j * cols[3 * c + 2]), (1,))[0]
            if x < lo[j] or x != x:  # np.minimum: a NaN on either side gives NaN
                lo[j] = x
            if x > hi[j] or x != x:
                hi[j] = x


@njit(inline="always")  # into the loops below, after _bind
def _logs(fr):
    """The position and extra logs as flat arrays over their whole span, each with its row and simulation
    strides (doubles)."""
    rows, nsim, naxis, nextra = fr[PF_ROWS], fr[PF_NSIM], fr[PF_NAXIS], fr[PF_NEXTRA]
    prs, pss, xrs, xss = fr[PF_POS_RS], fr[PF_POS_SS], fr[PF_XLOG_RS], fr[PF_XLOG_SS]
    pos = carray(_f64_at(fr[PF_POS]), ((rows - 1) * prs + (nsim - 1) * pss + naxis,))
    xlog = carray(_f64_at(fr[PF_XLOG]), ((rows - 1) * xrs + (nsim - 1) * xss + nextra + 1,))
    return pos, prs, pss, xlog, xrs, xss


@njit("void(intp)", cfunc=True, cache=True, before=_bind)
def control_periods(frame_address):
    """``PF_N`` control periods of one simulation or a batch as the frame at ``frame_address`` describes them
    (see above)."""
    fr = carray(_i64_at(frame_address), (NFRAME,))
    ncall = fr[PF_NCALL]
    calls = carray(_i64_at(fr[PF_CALLS]), (3 * ncall + 1,))
    nsim, stride, batch = fr[PF_NSIM], fr[PF_STRIDE], fr[PF_BATCH]
    ldone = carray(_i64_at(fr[PF_LDONE]), (nsim,))
    naxis, nextra = fr[PF_NAXIS], fr[PF_NEXTRA]
    qidx = carray(_i64_at(fr[PF_QIDX]), (naxis + 1,))
    extra = carray(_i64_at(fr[PF_EXTRA]), (2 * nextra + 1,))
    row0 = fr[PF_ROW]
    n = fr[PF_N]
    pos, prs, pss, xlog, xrs, xss = _logs(fr)
    tlog = carray(_f64_at(fr[PF_TLOG]), (fr[PF_ROWS],))
    nfatal = fr[PF_NFATAL]
    fatal = carray(_i64_at(fr[PF_FATAL]), (nfatal + 1,))
    nwarn = carray(_i64_at(fr[PF_NWARN]), (nsim * nfatal + 1,))
    since = fr[PF_SINCE]
    xt_every = fr[PF_XT_EVERY]
    cols = carray(_i64_at(fr[PF_XT_COLS]), (3 * fr[PF_XT_NCOL] + 1,))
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
        t_before = carray(_f64_at(fr[PF_TIME]), (1,))[0]  # a batch's time: its simulations' earliest
        for i in range(1, nsim):
            t_before = min(t_before, carray(_f64_at(fr[PF_TIME] + i * stride), (1,))[0])
        for i in range(nsim):
            ldone[i] = -1
        if batch:
            failed = _call_apply(fr[PF_APPLY], batch, 0, np.int32(0), fr[PF_LOOP], fr[PF_LFRAME], np.int32(1))
            if failed:
                fr[PF_STATUS], fr[PF_NFAILED] = BATCH_FAILED, failed
                return
        else:
            _call_loop(fr[PF_LOOP], fr[PF_MODEL], fr[PF_DATA], np.int32(0), fr[PF_LFRAME])
        for i in range(nsim):
            if ldone[i] != fr[PF_EVERY]:  # a drive failed, or the loop raised
                fr[PF_STATUS] = LAYER_FAILED
                return
        r = row0 + k + 1
        t_after = carray(_f64_at(fr[PF_TIME]), (1,))[0]
        for i in range(1, nsim):
            t_after = min(t_after, carray(_f64_at(fr[PF_TIME] + i * stride), (1,))[0])
        tlog[r] = t_after
        for i in range(nsim):
            qpos = carray(_f64_at(fr[PF_QPOS] + i * stride), (fr[PF_NQ],))
            for a in range(naxis):
                pos[r * prs + i * pss + a] = qpos[qidx[a]]
            for e in range(nextra):
                xlog[r * xrs + i * xss + e] = carray(_f64_at(extra[2 * e] + i * extra[2 * e + 1]), (1,))[0]
        if t_after < t_before:  # MuJoCo reset a simulation: Python's checks report it
            fr[PF_DONE] = k + 1
            return
        since += fr[PF_EVERY]
        if since >= fr[PF_CHECK_EVERY]:  # Simulation.step's check of MuJoCo's warnings
            since = 0
            for i in range(nsim):
                counts = carray(_i32_at(fr[PF_WARN] + i * fr[PF_WSTRIDE]), (2 * _NWARNING,))
                for w in range(nfatal):
                    if counts[2 * fatal[w] + 1] > nwarn[i * nfatal + w]:
                        fr[PF_DONE], fr[PF_STATUS] = k + 1, WARNED
                        return
        if xt_every and (fr[PF_XT_COUNT] + k + 1) % xt_every == 0:
            for i in range(nsim):
                _extremes(fr, cols, i)
    fr[PF_DONE] = n


@njit("void(intp, intp, int32, intp)", cfunc=True, cache=True, before=_bind)
def batch_periods(model, data, sim, frame_address):
    """``PF_N`` control periods of simulation ``sim`` of a batch, as :func:`control_periods` makes them but with
    its own calls, on its own: MuJoCo's ``mjfBatchFunc``, which ``mjb_apply`` runs on the batch's threads with the
    simulation's state in ``data``. Each period's time and ``qpos`` are written to the simulation's state row (what
    its calls read) before its calls; the row's whole state is saved after the last period."""
    fr = carray(_i64_at(frame_address), (NFRAME,))
    ncall, nsim, stride = fr[PF_NCALL], fr[PF_NSIM], fr[PF_STRIDE]
    calls = carray(_i64_at(fr[PF_CALLS] + 8 * 3 * ncall * sim), (3 * ncall + 1,))
    ldone = carray(_i64_at(fr[PF_LDONE]), (nsim,))
    naxis, nextra = fr[PF_NAXIS], fr[PF_NEXTRA]
    qidx = carray(_i64_at(fr[PF_QIDX]), (naxis + 1,))
    extra = carray(_i64_at(fr[PF_EXTRA]), (2 * nextra + 1,))
    row0, n = fr[PF_ROW], fr[PF_N]
    pos, prs, pss, xlog, xrs, xss = _logs(fr)
    tlog = carray(_f64_at(fr[PF_TLOG]), (fr[PF_ROWS],))
    time = carray(_f64_at(data + fr[PF_D_TIME]), (1,))
    qpos = carray(_f64_at(carray(_i64_at(data + fr[PF_D_QPOS]), (1,))[0]), (fr[PF_NQ],))
    row_time = carray(_f64_at(fr[PF_TIME] + sim * stride), (1,))
    nq = fr[PF_NQ]
    row_qpos = carray(_f64_at(fr[PF_QPOS] + sim * stride), (nq,))
    done = carray(_i64_at(fr[PF_SIM_DONE]), (nsim,))
    status = carray(_i64_at(fr[PF_SIM_STATUS]), (nsim,))
    which = carray(_i64_at(fr[PF_SIM_WHICH]), (nsim,))
    nfatal = fr[PF_NFATAL]
    fatal = carray(_i64_at(fr[PF_FATAL]), (nfatal + 1,))
    counts = carray(_i32_at(data + fr[PF_D_WARN]), (2 * _NWARNING,))
    start = np.empty(nfatal, np.int64)
    for w in range(nfatal):
        start[w] = counts[2 * fatal[w] + 1]
    since = fr[PF_SINCE]
    xt_every = fr[PF_XT_EVERY]
    cols = carray(_i64_at(fr[PF_XT_COLS]), (3 * fr[PF_XT_NCOL] + 1,))
    status[sim] = OK
    for k in range(n):
        done[sim] = k
        row_time[0] = time[0]
        for q in range(nq):
            row_qpos[q] = qpos[q]
        for c in range(ncall):
            row, word = calls[3 * c + 1], calls[3 * c + 2]
            flag = carray(_i64_at(row + 8 * word), (1,))
            flag[0] = 0
            _call_row(calls[3 * c], row)
            if flag[0] == 0:
                status[sim], which[sim] = CALL_RAISED, c
                return
        t_before = time[0]
        ldone[sim] = -1
        _call_loop(fr[PF_LOOP], model, data, sim, fr[PF_LFRAME])
        if ldone[sim] != fr[PF_EVERY]:  # a drive failed, or the loop raised
            status[sim] = LAYER_FAILED
            return
        r = row0 + k + 1
        if sim == 0:
            tlog[r] = time[0]
        for a in range(naxis):
            pos[r * prs + sim * pss + a] = qpos[qidx[a]]
        for e in range(nextra):
            xlog[r * xrs + sim * xss + e] = carray(_f64_at(extra[2 * e] + sim * extra[2 * e + 1]), (1,))[0]
        if time[0] < t_before:  # MuJoCo reset the simulation: Python's checks report it
            done[sim] = k + 1
            return
        since += fr[PF_EVERY]
        if since >= fr[PF_CHECK_EVERY]:
            since = 0
            for w in range(nfatal):
                if counts[2 * fatal[w] + 1] > start[w]:
                    done[sim], status[sim] = k + 1, WARNED
                    return
        if xt_every and (fr[PF_XT_COUNT] + k + 1) % xt_every == 0:
            _extremes(fr, cols, sim)
    done[sim] = n


class Periods:
    """:func:`control_periods` set up for a run: its calls, the layer's loop, the log.

    Args:
      sim: the :class:`~pneumanip.sim.simulation.Simulation` (one, or a batch), its layer's loop made
        (``_frame_for``).
      calls: every control period's compiled calls in order, ``(address, row, done_word, args, function)`` each
        (:meth:`pneumanip._native.objects.NativeCall.bind`); held here with their arguments. For a batch, a list
        of such lists, one per simulation, each making its own simulation's period alone, steps each simulation
        through its periods on its own (:func:`batch_periods`); one list steps them together, a period at a
        time (:func:`control_periods`).
      qidx: ``(naxis,)`` the logged axes' addresses in ``qpos``.
      t_log, pos: ``(rows,)`` and ``(rows, nsim, naxis)`` float64, C-contiguous: the run's log, held.
      extra, xlog: more doubles logged each period, ``(address, stride)`` each (simulation 0's address, the bytes
        to the next simulation's), into ``(rows, nsim, len(extra))`` float64 C-contiguous; held.
    """

    def __init__(self, sim, calls: list, qidx, t_log: np.ndarray, pos: np.ndarray, extra=(), xlog=None, *,
                 fatal=()):
        from pneumanip._native.jit import compiled
        from pneumanip._native.mjbatch import _lib, field_offsets

        nsim = sim.nsim
        xlog = np.zeros((t_log.shape[0], nsim, 0)) if xlog is None else xlog
        if not (t_log.flags.c_contiguous and t_log.dtype == np.float64 and t_log.flags.writeable):
            raise ValueError("control_periods logs its times into a writeable C-contiguous float64 array")
        for a in (pos, xlog):
            if not (a.dtype == np.float64 and a.ndim == 3 and a.shape[0] == t_log.shape[0] and a.flags.writeable
                    and (a.shape[2] < 2 or a.strides[2] == 8) and min(a.strides) >= 0
                    and all(st % 8 == 0 for st in a.strides)):
                raise ValueError("control_periods logs into writeable float64 arrays (rows, simulations, "
                                 "columns) of the times' rows, each row's columns adjacent")
        if pos.shape[1] != nsim or xlog.shape[1:] != (nsim, len(extra)):
            raise ValueError(f"control_periods logs {nsim} simulations: pos {pos.shape}, xlog {xlog.shape}")
        layer = sim.layer
        self.extra = np.array(list(extra) or np.zeros((0, 2)), np.int64).reshape(-1)
        self._keep = (calls, sim, t_log, pos, xlog)
        self.per_sim = sim.batch is not None and bool(calls) and isinstance(calls[0], list)
        tables = calls if self.per_sim else [calls]
        if self.per_sim and (len(tables) != nsim or len({len(t) for t in tables}) != 1):
            raise ValueError(f"control_periods: {nsim} simulations need as many lists of calls, of one length")
        self.table = np.array([[[a, data_address(row), word] for a, row, word, *_ in t] for t in tables]
                              if tables[0] else np.zeros((0, 3)), np.int64).reshape(-1)
        self.functions = [c[4] for c in tables[0]]
        ncall = len(tables[0])
        self.qidx = np.ascontiguousarray(qidx, np.int64)
        f = [0] * NFRAME  # the frame's words, made one array at the end (a list's item costs a tenth of an array's)
        f[PF_NCALL], f[PF_CALLS] = ncall, data_address(self.table)
        f[PF_LOOP], f[PF_LFRAME] = layer._loop.address, data_address(layer._frame)
        f[PF_LDONE] = data_address(layer._done)
        f[PF_NSIM], f[PF_NQ] = nsim, sim.model.nq
        if sim.batch is None:
            f[PF_MODEL], f[PF_DATA] = sim.model._address, sim.data._address
            f[PF_TIME] = sim.data._address + field_offsets()["d.time"]
            f[PF_QPOS] = data_address(sim.data.qpos)
        else:
            b = sim.batch
            f[PF_BATCH], f[PF_APPLY] = b.address, ctypes.cast(_lib().mjb_apply, ctypes.c_void_p).value
            f[PF_TIME], f[PF_QPOS] = data_address(b.bind("time")), data_address(b.bind("qpos"))
            f[PF_STRIDE] = b.state.strides[0]
            offsets = field_offsets()
            f[PF_D_TIME], f[PF_D_QPOS] = offsets["d.time"], offsets["d.qpos"]
            self.sim_out = np.zeros((3, nsim), np.int64)  # each simulation's done, status, which
            f[PF_SIM_DONE], f[PF_SIM_STATUS], f[PF_SIM_WHICH] = (data_address(self.sim_out) + 8 * nsim * k
                                                                  for k in range(3))
            self._batch = b
        self.fatal = np.asarray(fatal, np.int64)
        f[PF_CHECK_EVERY], f[PF_NWARN], f[PF_NFATAL], f[PF_FATAL] = (sim.check_every, data_address(sim._nwarn),
                                                                     self.fatal.size, data_address(self.fatal))
        if sim.batch is None:
            f[PF_WARN] = data_address(sim.data.warning.number) - 4  # the counts: each warning's second int32
        else:
            t = sim.batch._template
            f[PF_WARN], f[PF_WSTRIDE] = data_address(sim.batch.warning), sim.batch.warning.strides[0]
            f[PF_D_WARN] = data_address(t.warning.number) - 4 - t._address
        f[PF_NAXIS], f[PF_QIDX] = self.qidx.size, data_address(self.qidx)
        f[PF_NEXTRA], f[PF_EXTRA], f[PF_XLOG] = len(extra), data_address(self.extra), data_address(xlog)
        f[PF_POS], f[PF_TLOG] = data_address(pos), data_address(t_log)
        self.rows = f[PF_ROWS] = t_log.shape[0]
        f[PF_POS_RS], f[PF_POS_SS] = pos.strides[0] // 8, pos.strides[1] // 8
        f[PF_XLOG_RS], f[PF_XLOG_SS] = xlog.strides[0] // 8, xlog.strides[1] // 8
        self.count = 0
        self._xt = np.zeros(1, np.int64)  # no extremes: an empty table of columns (sample_extremes)
        f[PF_XT_COLS] = data_address(self._xt)
        self.frame = np.array(f, np.int64)
        self._address = data_address(self.frame)
        self._c = compiled(control_periods).ctypes
        if self.per_sim:
            self._each = compiled(batch_periods).address

    def sample_extremes(self, lo: np.ndarray, hi: np.ndarray, columns, *, every: int, count: int) -> None:
        """From the next period on, after every period whose number in the run is a multiple of ``every`` (the
        run has done ``count`` so far), fold each of ``columns`` into its running extremes as ``np.minimum(lo,
        column, out=lo)`` and ``np.maximum(hi, column, out=hi)`` would, in the order given.

        Args:
          lo, hi: ``(nsim, ndrive)`` float64, C-contiguous; held.
          columns: ``(nsim, ndrive)`` float64 arrays, any strides (views of the layer's state); held.
          every: periods between samples, >= 1.
          count: the periods the run has done before the next :meth:`run`.
        """
        shape = (int(self.frame[PF_NSIM]), len(self._keep[1].layer.names))
        for name, a in (("lo", lo), ("hi", hi), *((f"columns[{k}]", c) for k, c in enumerate(columns))):
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == shape):
                got = f"{a.dtype}{a.shape}" if isinstance(a, np.ndarray) else type(a).__name__
                raise ValueError(f"sample_extremes: {name} must be a float64 array of shape {shape} (simulations, "
                                 f"drives), got {got}")
        if not (lo.flags.c_contiguous and hi.flags.c_contiguous and lo.flags.writeable and hi.flags.writeable):
            raise ValueError("sample_extremes: lo and hi must be writeable C-contiguous arrays (C writes them in "
                             "place)")
        if not (isinstance(every, int) and every >= 1):
            raise ValueError(f"sample_extremes: every must be an int >= 1, got {every!r}")
        self._xt = np.array([[data_address(c), c.strides[0], c.strides[1]] for c in columns] or np.zeros((0, 3)),
                            np.int64).reshape(-1)
        self._xt_keep = (lo, hi, tuple(columns))
        f = self.frame
        f[PF_XT_EVERY], f[PF_XT_NCOL], f[PF_XT_COLS] = every, len(columns), data_address(self._xt)
        f[PF_XT_NDRIVE], f[PF_XT_LO], f[PF_XT_HI] = shape[1], data_address(lo), data_address(hi)
        self.count = count

    def run(self, n: int, every: int, row: int, since: int = 0) -> tuple[int, int, int]:
        """``n`` periods of ``every`` steps (the layer's frame set for them, ``since`` steps since the last
        warnings check) logged from ``row + 1`` on:
        ``(done, status, which)`` (see the frame above; ``which`` the failed simulations' count for
        ``BATCH_FAILED``)."""
        if not (0 <= row and row + n < self.rows):
            raise ValueError(f"control_periods: {n} periods from row {row} overrun the log of {self.rows}")
        f = self.frame
        f[PF_N], f[PF_EVERY], f[PF_ROW], f[PF_SINCE], f[PF_XT_COUNT] = n, every, row, since, self.count
        if self.per_sim:
            from pneumanip._native.mjbatch import _lib

            self.sim_out[:] = 0
            failed = _lib().mjb_apply(self._batch.address, None, 0, self._each, self._address, 1)
            done, status, which = self.sim_out
            bad = np.flatnonzero(status)
            f[PF_DONE], f[PF_STATUS] = done.min(), BATCH_FAILED if failed else status[bad[0]] if bad.size else OK
            f[PF_WHICH], f[PF_NFAILED] = which[bad[0]] if bad.size else 0, failed
        else:
            self._c(self._address)
        status = int(f[PF_STATUS])
        self.count += int(f[PF_DONE])
        return int(f[PF_DONE]), status, int(f[PF_NFAILED] if status == BATCH_FAILED else f[PF_WHICH])
