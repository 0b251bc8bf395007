"""Standard errors of a least-squares fit whose model cannot reproduce its record exactly."""

import numpy as np
from scipy.fft import irfft, next_fast_len, rfft


def covariance(J: np.ndarray, r: np.ndarray, nt: int) -> tuple[np.ndarray, np.ndarray, int]:
    """The parameters' covariance from residuals a model cannot fit exactly: Newey and West's sandwich.

    ``J`` ``(nres, nth)`` the weighted residuals' Jacobian and ``r`` ``(nres,)`` the residuals at the optimum,
    ``nres = nt (1 + nchan)``: the position at the ``nt`` samples, then ``nchan`` pressures per sample. With
    ``g_t`` the score of sample ``t`` (its rows of ``J`` times its residuals)::

        cov = (J'J)^+ S (J'J)^+,   S = sum_{|l| <= L} (1 - |l| / (L + 1)) sum_t g_t g_{t+l}'

    which is ``s^2 (J'J)^-1`` for white residuals and wider where they are correlated, as a model error makes
    them. ``L`` (returned) is the residuals' correlation length: the first lag at which their autocorrelation,
    channel by channel, falls to zero. Directions of ``theta`` the Jacobian does not see (singular values below
    ``1e-9`` of the largest) are left out of the inverse and returned as ``unseen`` ``(nunseen, nth)``.
    Source: W. K. Newey, K. D. West, Econometrica 55 (1987) 703-708.
    """
    nth = J.shape[1]
    nchan = r.size // nt - 1
    chans = [np.arange(nt)] + [nt + np.arange(nt) * nchan + c for c in range(nchan)]
    lag = 1
    for idx in chans:  # the correlation length: the first zero of each channel's autocorrelation
        e = r[idx] - r[idx].mean()
        f = np.fft.rfft(e, 2 * nt)
        acf = np.fft.irfft(f * np.conj(f))[:nt]
        if acf[0] > 0:
            zero = np.nonzero(acf <= 0)[0]
            lag = max(lag, int(zero[0]) if zero.size else nt // 2)
    lag = min(lag, max(1, nt // 2))
    g = np.zeros((nt, nth))
    for idx in chans:
        g += J[idx] * r[idx, None]
    S = g.T @ g
    if lag:  # the lagged sums sum_t g_t g_{t+l}' for every l at once, by FFT (a loop over l costs l x nt x nth^2)
        nfft = next_fast_len(2 * nt, real=True)  # zero-padded past 2 nt: no wrap-around
        F = rfft(np.ascontiguousarray(g.T), nfft, axis=1)
        C = irfft(F[:, None, :] * np.conj(F[None, :, :]), nfft, axis=2)[:, :, 1:lag + 1]  # sum_t g_{t+l} g_t'
        G = C @ (1.0 - np.arange(1, lag + 1) / (lag + 1))
        S += G + G.T
    inv, unseen = normal_inverse(J)
    return inv @ S @ inv, unseen, lag


def normal_inverse(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(J'J)^+`` ``(nth, nth)`` on the directions ``J`` ``(nres, nth)`` sees, and those it does not (singular values
    below ``1e-9`` of the largest), ``(nunseen, nth)``: from the singular values of the triangle of ``J``'s QR
    factors, which are ``J``'s own."""
    R = np.linalg.qr(J, mode="r") if J.shape[0] >= J.shape[1] else J
    _, sv, Vt = np.linalg.svd(R, full_matrices=False)
    seen = sv > 1e-9 * sv[0] if sv.size and sv[0] > 0 else np.zeros(sv.size, bool)
    return (Vt[seen].T / sv[seen] ** 2) @ Vt[seen], Vt[~seen]


def block_jackknife(J: np.ndarray, r: np.ndarray, nt: int, nblock: int) -> np.ndarray:
    """The parameters' covariance ``(nth, nth)`` from the spread of fits to the record with one of ``nblock``
    contiguous blocks of samples left out in turn: Kuensch's delete-a-block jackknife, each fit one Gauss-Newton step
    from the whole record's optimum (``J`` ``(nres, nth)``, ``r`` ``(nres,)`` laid out as for :func:`covariance`)::

        d_k = -(J_k'J_k)^+ J_k' r_k,   cov = (K - 1) / K sum_k (d_k - mean d)(d_k - mean d)'

    with ``J_k``, ``r_k`` the rows of every channel outside block ``k``. Where the model cannot fit the record, what it
    gets wrong differs along the record (a friction that varies along the stroke, a load that moves), and so do the
    fits of its parts: their spread measures the model error that a sampling error's estimate from the residuals'
    correlation does not. Source: H. R. Kuensch, Ann. Statist. 17 (1989) 1217-1241; B. Efron, C. Stein, Ann. Statist.
    9 (1981) 586-596.
    """
    if not 2 <= nblock <= nt:
        raise ValueError(f"nblock: {nblock} (allowed: 2 .. nt = {nt})")
    nchan = r.size // nt - 1
    block = np.minimum(np.arange(nt) * nblock // nt, nblock - 1)  # the block of each sample
    rows = np.concatenate([block, np.repeat(block, nchan)])  # the position's rows, then the interleaved channels'
    d = np.empty((nblock, J.shape[1]))
    for k in range(nblock):
        out = rows != k
        inv, _ = normal_inverse(J[out])
        d[k] = -inv @ (J[out].T @ r[out])
    e = d - d.mean(axis=0)
    return (nblock - 1) / nblock * (e.T @ e)
