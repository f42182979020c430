"""Fused run-up kernel: the generalized-alpha step of :mod:`solvers.ode.newmark_kernels` for a
*linear* periodic system under a linear speed ramp, with the phase, the coefficient lookup and
the sampled outputs all in one compiled loop.

The phase is ``tau(t) = omega_0 t + alpha t^2 / 2`` (:meth:`solvers.ode.Phase.linear_sweep`
with ``t0 = tau0 = 0``); ``K(tau)`` and ``F(tau)`` are the trigonometric stacks of
:func:`solvers.ode.compile_system` (``K = D_0 + U (sum_m w_{1+m} Kc_m) V^T`` or the dense stack
``D``), exactly as the other integrators read them. For a linear system the step equation

.. math::

    [(1-\\alpha_m) M + (1-\\alpha_f)(\\beta h^2 K_{n+1} + \\gamma h C)] a_{n+1}
      = -\\alpha_m M a_n - \\alpha_f R_n - (1-\\alpha_f)(C \\tilde v + K_{n+1} \\tilde x
      - F_{n+1})

(``x~, v~`` the predictors) is solved directly -- the limit to which the Newton iteration of
:func:`~solvers.ode.newmark_kernels.newmark_advance` converges. With a low-rank periodic part the
solve is the Sherman-Morrison-Woodbury update of the mean-stiffness factorisation (``O(n^2)``
per step), otherwise a dense LU per step. The cosines and sines of the harmonics come from the
angle-addition recurrence on ``(cos tau, sin tau)`` (relative error ``~ H eps``).

The step grid is that of the newmark backend for a span ``[t0, t1]``: ``t0 + i h`` for
``i <= floor((t1 - t0) / h)``, then one shorter step to ``t1``. The acceleration at ``t0`` is the
consistent one (as the backend restarts). Outputs ``Y[p] = B x(t_out[p])`` come from the cubic
Hermite interpolant of each step, as in the backend.

Structured systems (:func:`sweep_advance_dlr`, chosen by :func:`sweep_integrate` where
:func:`diagonal_low_rank` finds the structure): ``M = I``, a diagonal ``D_0`` and a damping
``C = diag(c) + U C_c V^T`` in the span of the low-rank factors (modal coordinates with modal
damping and a damping proportional to the periodic stiffness) make the step matrix diagonal
plus low rank, so the Woodbury solve is about a diagonal and every product is ``O(n r)``; the
low-rank core and the forcing factor are summed as Fourier series in one recurrence pass
(:func:`fourier_table`). Same step, same results to round-off.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from solvers.ode.newmark_kernels import lu_factor, lu_solve
from solvers.ode.rhs_kernels import any_bad, phase_weights

#: Status codes of :func:`sweep_advance`.
DONE, DIVERGED = 0, 3


@njit(cache=True, fastmath=True)
def sweep_tau(t, omega0, alpha):
    """``tau(t) = omega0 t + alpha t^2 / 2``."""
    return omega0 * t + 0.5 * alpha * t * t


@njit(cache=True, fastmath=True)
def trig_weights(tau, orders, max_order, cs, w):
    """``w = [1, cos(h_0 tau), sin(h_0 tau), ...]`` by the angle-addition recurrence
    (``cs`` scratch (2, max_order + 1))."""
    c1 = np.cos(tau)
    s1 = np.sin(tau)
    cs[0, 0] = 1.0
    cs[1, 0] = 0.0
    for k in range(1, max_order + 1):
        cs[0, k] = cs[0, k - 1] * c1 - cs[1, k - 1] * s1
        cs[1, k] = cs[1, k - 1] * c1 + cs[0, k - 1] * s1
    w[0] = 1.0
    for k in range(orders.shape[0]):
        w[1 + 2 * k] = cs[0, orders[k]]
        w[2 + 2 * k] = cs[1, orders[k]]


@njit(cache=True, fastmath=True)
def _weights(tau, orders, use_rec, max_order, cs, w):
    if use_rec:
        trig_weights(tau, orders, max_order, cs, w)
    else:
        phase_weights(tau, orders, w)


@njit(cache=True, fastmath=True)
def _forcing(wf, Gf, Qf, g, F):
    """``F = Gf (Qf wf)`` (the forcing stack ``F_stack^T = Gf Qf``)."""
    for j in range(Qf.shape[0]):
        s = 0.0
        for m in range(Qf.shape[1]):
            s += Qf[j, m] * wf[m]
        g[j] = s
    for i in range(F.shape[0]):
        s = 0.0
        for j in range(Gf.shape[1]):
            s += Gf[i, j] * g[j]
        F[i] = s


@njit(cache=True, fastmath=True)
def _core(wk, KcT, W):
    """``W = sum_m wk[1+m] Kc[m]`` (the low-rank core of ``K(tau)``), from
    ``KcT[i q + k, m] = Kc[m, i, k]`` (one contiguous dot product per entry)."""
    r, q = W.shape
    nm = KcT.shape[1]
    for i in range(r):
        for k in range(q):
            row = i * q + k
            s = 0.0
            for m in range(nm):
                s += wk[1 + m] * KcT[row, m]
            W[i, k] = s


@njit(cache=True, fastmath=True)
def _force(wk, D, U, Kc, V, W, low, diag0, F, C, x, v, z, c, R):
    """``R = C v + K(tau) x - F`` (``W`` the core at ``tau`` when ``low``; ``diag0``: the mean
    stiffness ``D_0`` is diagonal, as in modal coordinates)."""
    n = x.shape[0]
    if low and diag0:
        for i in range(n):
            s = D[0, i, i] * x[i] - F[i]
            for j in range(n):
                s += C[i, j] * v[j]
            R[i] = s
    elif low:
        for i in range(n):
            s = -F[i]
            for j in range(n):
                s += D[0, i, j] * x[j] + C[i, j] * v[j]
            R[i] = s
    if low:
        r, q = W.shape
        for k in range(q):
            s = 0.0
            for j in range(n):
                s += V[j, k] * x[j]
            z[k] = s
        for i in range(r):
            s = 0.0
            for k in range(q):
                s += W[i, k] * z[k]
            c[i] = s
        for i in range(n):
            s = 0.0
            for k in range(r):
                s += U[i, k] * c[k]
            R[i] += s
    else:
        for i in range(n):
            s = -F[i]
            for j in range(n):
                kij = 0.0
                for m in range(D.shape[0]):
                    kij += wk[m] * D[m, i, j]
                s += kij * x[j] + C[i, j] * v[j]
            R[i] = s


@njit(cache=True, fastmath=True)
def _prepare(M, C, D, U, V, cm, ck, cc, Ji, Z, P):
    """Inverse ``Ji`` of the mean-stiffness step matrix ``cm M + ck D_0 + cc C``,
    ``Z = Ji U``, ``P = V^T Z`` (for the Woodbury solve)."""
    n = M.shape[0]
    J0 = np.empty((n, n))
    piv = np.zeros(n, dtype=np.int64)
    for i in range(n):
        for j in range(n):
            J0[i, j] = cm * M[i, j] + ck * D[0, i, j] + cc * C[i, j]
    lu_factor(J0, piv)
    col = np.empty(n)
    for k in range(n):
        for i in range(n):
            col[i] = 0.0
        col[k] = 1.0
        lu_solve(J0, piv, col)
        for i in range(n):
            Ji[i, k] = col[i]
    for k in range(U.shape[1]):
        for i in range(n):
            s = 0.0
            for j in range(n):
                s += Ji[i, j] * U[j, k]
            Z[i, k] = s
    for a in range(V.shape[1]):
        for b in range(U.shape[1]):
            s = 0.0
            for i in range(n):
                s += V[i, a] * Z[i, b]
            P[a, b] = s


@njit(cache=True, fastmath=True)
def _solve(rhs, y, wk, M, C, D, U, V, W, cm, ck, cc, Ji, Z, P, Jd, piv, low, s, t, G, gpiv):
    """``y = J(tau)^-1 rhs`` (``J = cm M + ck K(tau) + cc C``): Woodbury update of ``Ji``
    with the core ``W`` when ``low``, else a dense LU."""
    n = rhs.shape[0]
    if low:
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += Ji[i, j] * rhs[j]
            y[i] = acc
        r, q = W.shape
        for k in range(q):
            acc = 0.0
            for i in range(n):
                acc += V[i, k] * y[i]
            s[k] = acc
        for i in range(r):
            acc = 0.0
            for k in range(q):
                acc += W[i, k] * s[k]
            t[i] = ck * acc
            for b in range(r):
                g = 1.0 if i == b else 0.0
                for k in range(q):
                    g += ck * W[i, k] * P[k, b]
                G[i, b] = g
        lu_factor(G, gpiv)
        lu_solve(G, gpiv, t)
        for i in range(n):
            acc = 0.0
            for b in range(r):
                acc += Z[i, b] * t[b]
            y[i] -= acc
    else:
        for i in range(n):
            for j in range(n):
                acc = cm * M[i, j] + cc * C[i, j]
                for m in range(D.shape[0]):
                    acc += ck * wk[m] * D[m, i, j]
                Jd[i, j] = acc
            y[i] = rhs[i]
        lu_factor(Jd, piv)
        lu_solve(Jd, piv, y)


@njit(cache=True, fastmath=True)
def _outputs(Bout, x, Y, p):
    """``Y[p] = Bout x`` (the recorded outputs at one time)."""
    for o in range(Bout.shape[0]):
        s = 0.0
        for j in range(x.shape[0]):
            s += Bout[o, j] * x[j]
        Y[p, o] = s


@njit(cache=True, fastmath=True)
def _start_outputs(t_out, t0, Bout, x, Y):
    """Record the outputs due at or before ``t0`` from the start state; the next index."""
    p = 0
    while p < t_out.shape[0] and t_out[p] <= t0:
        _outputs(Bout, x, Y, p)
        p += 1
    return p


@njit(cache=True, fastmath=True)
def _time_grid(t0, t1, h):
    """``(n_grid, t_last, n_total)``: whole steps of ``h`` in ``[t0, t1]``, the time after
    them, and the steps with the short tail step (if the tail is over ``1e-9 h``)."""
    n_grid = int(np.floor((t1 - t0) / h * (1 + 1e-12)))
    t_last = t0 + n_grid * h
    return n_grid, t_last, n_grid + (1 if t1 - t_last > 1e-9 * h else 0)


@njit(cache=True, fastmath=True)
def _step_outputs(p, t_out, tn, t_next, hh, last, x, v, x1, v1, xo, Bout, Y):
    """Record the outputs due in the step ``(tn, t_next]`` (the last step also takes those
    within ``1e-9 hh`` past its end) by cubic Hermite interpolation of the displacement
    between ``(x, v)`` and ``(x1, v1)``; the next output index."""
    while p < t_out.shape[0] and t_out[p] <= t_next + (1e-9 * hh if last else 0.0):
        s_ = (t_out[p] - tn) / hh
        if s_ > 1.0:
            s_ = 1.0
        s2 = s_ * s_
        s3 = s2 * s_
        h00 = 2 * s3 - 3 * s2 + 1
        h10 = (s3 - 2 * s2 + s_) * hh
        h01 = -2 * s3 + 3 * s2
        h11 = (s3 - s2) * hh
        for i in range(x.shape[0]):
            xo[i] = h00 * x[i] + h10 * v[i] + h01 * x1[i] + h11 * v1[i]
        _outputs(Bout, xo, Y, p)
        p += 1
    return p


@njit(cache=True, fastmath=True)
def sweep_advance(t0, t1, h, omega0, alpha, x, v, M, m_identity, C, k_orders, D, U, Kc, V,
                  f_orders, Gf, Qf, params, t_out, Bout, Y, max_norm, info):
    """Integrate the linear system from ``t0`` to ``t1`` under the ramp phase, updating
    ``x, v`` in place; ``Y[p] = Bout x(t_out[p])`` for every ``t_out[p]`` in ``[t0, t1]``.

    The forcing stack is given factorised, ``F_stack^T = Gf Qf``; ``m_identity``: ``M = I``.
    The out-of-balance force of the new state follows from the step equation,
    ``(1-alpha_f) R_{n+1} = -M ((1-alpha_m) a_{n+1} + alpha_m a_n) - alpha_f R_n`` (exact;
    the recursion damps round-off by ``alpha_f / (1 - alpha_f) < 1``).
    ``params = [alpha_m, alpha_f, beta, gamma]``. ``info`` receives ``[steps, time of the
    failed step]``. Returns :data:`DONE` or :data:`DIVERGED` (non-finite state or
    ``max |x| > max_norm``).
    """
    n = x.shape[0]
    am, af, beta, gamma = params[0], params[1], params[2], params[3]
    cm = 1.0 - am
    H = k_orders.shape[0]
    same = f_orders.shape[0] == H
    if same:
        for k in range(H):
            if f_orders[k] != k_orders[k]:
                same = False
    max_order = 0
    for k in range(H):
        max_order = max(max_order, k_orders[k])
    for k in range(f_orders.shape[0]):
        max_order = max(max_order, f_orders[k])
    use_rec = max_order <= 4 * (H + f_orders.shape[0]) + 8
    cs = np.empty((2, max_order + 1))
    wk = np.empty(1 + 2 * H)
    wf = np.empty(1 + 2 * f_orders.shape[0])
    low = Kc.shape[0] > 0
    r = U.shape[1]
    q = V.shape[1]
    z = np.empty(q)
    cvec = np.empty(r)
    W = np.empty((r, q))
    Ji = np.empty((n, n))
    Z = np.empty((n, r))
    P = np.empty((q, r))
    Jd = np.empty((n, n))
    piv = np.zeros(n, dtype=np.int64)
    ssc = np.empty(q)
    tsc = np.empty(r)
    Gsc = np.empty((r, r))
    gpiv = np.zeros(r, dtype=np.int64)
    gf = np.empty(Qf.shape[0])
    a = np.empty(n)
    a1 = np.empty(n)
    R = np.empty(n)
    F = np.empty(n)
    xp = np.empty(n)
    vp = np.empty(n)
    x1 = np.empty(n)
    v1 = np.empty(n)
    rhs = np.empty(n)
    xo = np.empty(n)
    KcT = np.empty((r * q, Kc.shape[0]))
    for m in range(Kc.shape[0]):
        for i in range(r):
            for k in range(q):
                KcT[i * q + k, m] = Kc[m, i, k]
    # D_0 diagonal (modal coordinates: off-diagonal entries round-off, <= 1e-14 of the
    # largest diagonal one, taken as the zeros they stand for)
    diag0 = low
    big = 0.0
    for i in range(n):
        big = max(big, abs(D[0, i, i]))
    for i in range(n):
        for j in range(n):
            if i != j and abs(D[0, i, j]) > 1e-14 * big:
                diag0 = False
    # consistent start: M a = -(C v + K x - F)
    tau = sweep_tau(t0, omega0, alpha)
    _weights(tau, k_orders, use_rec, max_order, cs, wk)
    if not same:
        _weights(tau, f_orders, use_rec, max_order, cs, wf)
    _forcing(wk if same else wf, Gf, Qf, gf, F)
    if low:
        _core(wk, KcT, W)
    _force(wk, D, U, Kc, V, W, low, diag0, F, C, x, v, z, cvec, R)
    Mlu = M.copy()
    lu_factor(Mlu, piv)
    for i in range(n):
        a[i] = -R[i]
    lu_solve(Mlu, piv, a)
    p = _start_outputs(t_out, t0, Bout, x, Y)
    n_grid, t_last, n_total = _time_grid(t0, t1, h)
    hh = h
    if low:
        _prepare(M, C, D, U, V, cm, (1.0 - af) * beta * hh * hh, (1.0 - af) * gamma * hh,
                 Ji, Z, P)
    for k in range(n_total):
        if k < n_grid:
            tn = t0 + k * h
            t_next = t0 + (k + 1) * h
        else:
            tn = t_last
            t_next = t1
            hh = t1 - t_last
            if low:
                _prepare(M, C, D, U, V, cm, (1.0 - af) * beta * hh * hh,
                         (1.0 - af) * gamma * hh, Ji, Z, P)
        ck = (1.0 - af) * beta * hh * hh
        cc = (1.0 - af) * gamma * hh
        tau1 = sweep_tau(t_next, omega0, alpha)
        _weights(tau1, k_orders, use_rec, max_order, cs, wk)
        if not same:
            _weights(tau1, f_orders, use_rec, max_order, cs, wf)
        _forcing(wk if same else wf, Gf, Qf, gf, F)
        if low:
            _core(wk, KcT, W)
        for i in range(n):
            xp[i] = x[i] + hh * v[i] + hh * hh * (0.5 - beta) * a[i]
            vp[i] = v[i] + hh * (1.0 - gamma) * a[i]
        # rhs = -(am M a + af R + (1 - af) (C vp + K xp - F))
        _force(wk, D, U, Kc, V, W, low, diag0, F, C, xp, vp, z, cvec, rhs)
        for i in range(n):
            s = (1.0 - af) * rhs[i] + af * R[i]
            if m_identity:
                s += am * a[i]
            else:
                for j in range(n):
                    s += am * M[i, j] * a[j]
            rhs[i] = -s
        _solve(rhs, a1, wk, M, C, D, U, V, W, cm, ck, cc, Ji, Z, P, Jd, piv, low, ssc, tsc,
               Gsc, gpiv)
        for i in range(n):
            x1[i] = xp[i] + beta * hh * hh * a1[i]
            v1[i] = vp[i] + gamma * hh * a1[i]
        if any_bad(x1, max_norm) or any_bad(v1, 1e300):
            info[0] = k
            info[1] = tn
            return DIVERGED
        p = _step_outputs(p, t_out, tn, t_next, hh, k == n_total - 1, x, v, x1, v1, xo,
                          Bout, Y)
        for i in range(n):
            if m_identity:
                s = cm * a1[i] + am * a[i]
            else:
                s = 0.0
                for j in range(n):
                    s += M[i, j] * (cm * a1[j] + am * a[j])
            R[i] = -(s + af * R[i]) / (1.0 - af)
        for i in range(n):
            x[i] = x1[i]
            v[i] = v1[i]
            a[i] = a1[i]
    info[0] = n_total
    info[1] = t1
    return DONE


# ----------------------------------------------------------------- diagonal plus low rank
@njit(cache=True, fastmath=True)
def _fourier(tau, tab, acc):
    """``acc[j] = tab[0, j] + sum_o (tab[o, j] cos(o tau) + tab[o, nf + j] sin(o tau))``
    (``nf = acc.size``): every coefficient series of the step in one pass of the
    angle-addition recurrence (the same recurrence as :func:`trig_weights`)."""
    nf = acc.shape[0]
    c1 = np.cos(tau)
    s1 = np.sin(tau)
    for j in range(nf):
        acc[j] = tab[0, j]
    ck = 1.0
    sk = 0.0
    for o in range(1, tab.shape[0]):
        cn = ck * c1 - sk * s1
        sk = sk * c1 + ck * s1
        ck = cn
        for j in range(nf):
            acc[j] += tab[o, j] * ck + tab[o, nf + j] * sk


@njit(cache=True, fastmath=True)
def _fourier8(tau, tab, acc):
    """:func:`_fourier` for ``nf = 8`` series (the table padded to 8) with the sums in
    registers: the same recurrence and terms, twice as fast as the general loop."""
    c1 = np.cos(tau)
    s1 = np.sin(tau)
    a0 = tab[0, 0]
    a1 = tab[0, 1]
    a2 = tab[0, 2]
    a3 = tab[0, 3]
    a4 = tab[0, 4]
    a5 = tab[0, 5]
    a6 = tab[0, 6]
    a7 = tab[0, 7]
    ck = 1.0
    sk = 0.0
    for o in range(1, tab.shape[0]):
        cn = ck * c1 - sk * s1
        sk = sk * c1 + ck * s1
        ck = cn
        a0 += tab[o, 0] * ck + tab[o, 8] * sk
        a1 += tab[o, 1] * ck + tab[o, 9] * sk
        a2 += tab[o, 2] * ck + tab[o, 10] * sk
        a3 += tab[o, 3] * ck + tab[o, 11] * sk
        a4 += tab[o, 4] * ck + tab[o, 12] * sk
        a5 += tab[o, 5] * ck + tab[o, 13] * sk
        a6 += tab[o, 6] * ck + tab[o, 14] * sk
        a7 += tab[o, 7] * ck + tab[o, 15] * sk
    acc[0] = a0
    acc[1] = a1
    acc[2] = a2
    acc[3] = a3
    acc[4] = a4
    acc[5] = a5
    acc[6] = a6
    acc[7] = a7


@njit(cache=True, fastmath=True)
def _solve_small(G, t, gpiv):
    """``t = G^-1 t`` for the Woodbury capacitance matrix (closed form for ``r <= 2``)."""
    r = t.shape[0]
    if r == 1:
        t[0] = t[0] / G[0, 0]
    elif r == 2:
        det = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
        t0 = (G[1, 1] * t[0] - G[0, 1] * t[1]) / det
        t[1] = (G[0, 0] * t[1] - G[1, 0] * t[0]) / det
        t[0] = t0
    elif r > 2:
        lu_factor(G, gpiv)
        lu_solve(G, gpiv, t)


@njit(cache=True, fastmath=True)
def sweep_advance_dlr(t0, t1, h, omega0, alpha, x, v, k0, cd, UT, VT, Cc, tab, Gf, params,
                      t_out, Bout, Y, max_norm, info):
    """:func:`sweep_advance` for ``M = I``, a diagonal mean stiffness ``D_0 = diag(k0)`` and a
    damping matrix ``C = diag(cd) + U Cc V^T`` in the span of the low-rank stiffness factors
    (modal damping on the mean modes plus a damping proportional to the periodic low-rank
    stiffness, as in modal coordinates): ``J(tau) = Lambda + U (c_k W(tau) + c_c Cc) V^T`` with ``Lambda``
    diagonal, so the step is the Woodbury solve about ``Lambda`` and the forces are ``O(n r)``
    (against ``O(n^2)`` for the dense ``C`` and ``D_0^-1``). The core ``W(tau)`` (``r q``
    entries) and the forcing factor ``g(tau) = Qf w(tau)`` (``F = Gf g``) are Fourier series
    in ``tau`` evaluated together by :func:`_fourier` from ``tab`` (:func:`fourier_table`).
    Same step, same grid and the same outputs as :func:`sweep_advance` (to round-off);
    ``UT = U^T``, ``VT = V^T`` (contiguous rows)."""
    n = x.shape[0]
    am, af, beta, gamma = params[0], params[1], params[2], params[3]
    cm = 1.0 - am
    r = UT.shape[0]
    q = VT.shape[0]
    nf = tab.shape[1] // 2
    kf = Gf.shape[1]
    acc = np.empty(nf)
    W = np.empty((r, q))
    Gm = np.empty((r, q))
    zx = np.empty(q)
    zv = np.empty(q)
    cvec = np.empty(r)
    lam = np.empty(n)
    ZT = np.empty((r, n))
    P = np.empty((q, r))
    ssc = np.empty(q)
    tsc = np.empty(r)
    Gsc = np.empty((r, r))
    gpiv = np.zeros(r, dtype=np.int64)
    a = np.empty(n)
    a1 = np.empty(n)
    R = np.empty(n)
    F = np.empty(n)
    xp = np.empty(n)
    vp = np.empty(n)
    x1 = np.empty(n)
    v1 = np.empty(n)
    rhs = np.empty(n)
    xo = np.empty(n)
    # consistent start: a = -(C v + K x - F)
    _coefficients(sweep_tau(t0, omega0, alpha), tab, acc, W, Gf, kf, F)
    _force_dlr(k0, cd, UT, VT, W, Cc, F, x, v, zx, zv, cvec, R)
    for i in range(n):
        a[i] = -R[i]
    p = _start_outputs(t_out, t0, Bout, x, Y)
    n_grid, t_last, n_total = _time_grid(t0, t1, h)
    hh = h
    _prepare_dlr(k0, cd, UT, VT, cm, (1.0 - af) * beta * hh * hh, (1.0 - af) * gamma * hh,
                 lam, ZT, P)
    for k in range(n_total):
        if k < n_grid:
            tn = t0 + k * h
            t_next = t0 + (k + 1) * h
        else:
            tn = t_last
            t_next = t1
            hh = t1 - t_last
            _prepare_dlr(k0, cd, UT, VT, cm, (1.0 - af) * beta * hh * hh,
                         (1.0 - af) * gamma * hh, lam, ZT, P)
        ck = (1.0 - af) * beta * hh * hh
        cc = (1.0 - af) * gamma * hh
        _coefficients(sweep_tau(t_next, omega0, alpha), tab, acc, W, Gf, kf, F)
        c1 = hh * hh * (0.5 - beta)
        c2 = hh * (1.0 - gamma)
        for i in range(n):
            xp[i] = x[i] + hh * v[i] + c1 * a[i]
            vp[i] = v[i] + c2 * a[i]
        # rhs = -(am a + af R + (1 - af) (C vp + K xp - F))
        _force_dlr(k0, cd, UT, VT, W, Cc, F, xp, vp, zx, zv, cvec, rhs)
        for i in range(n):
            rhs[i] = -((1.0 - af) * rhs[i] + af * R[i] + am * a[i])
        # a1 = J^-1 rhs, J = Lambda + U Gm V^T, Gm = ck W + cc Cc (Woodbury about Lambda)
        for i in range(r):
            for kk in range(q):
                Gm[i, kk] = ck * W[i, kk] + cc * Cc[i, kk]
        for i in range(n):
            a1[i] = rhs[i] / lam[i]
        for kk in range(q):
            s = 0.0
            for i in range(n):
                s += VT[kk, i] * a1[i]
            ssc[kk] = s
        for i in range(r):
            s = 0.0
            for kk in range(q):
                s += Gm[i, kk] * ssc[kk]
            tsc[i] = s
            for b in range(r):
                g = 1.0 if i == b else 0.0
                for kk in range(q):
                    g += Gm[i, kk] * P[kk, b]
                Gsc[i, b] = g
        _solve_small(Gsc, tsc, gpiv)
        for b in range(r):
            tb = tsc[b]
            for i in range(n):
                a1[i] -= ZT[b, i] * tb
        c3 = beta * hh * hh
        c4 = gamma * hh
        for i in range(n):
            x1[i] = xp[i] + c3 * a1[i]
            v1[i] = vp[i] + c4 * a1[i]
        if any_bad(x1, max_norm):      # v1 = vp + (gamma / beta h) (x1 - xp): bad with x1
            info[0] = k
            info[1] = tn
            return DIVERGED
        p = _step_outputs(p, t_out, tn, t_next, hh, k == n_total - 1, x, v, x1, v1, xo,
                          Bout, Y)
        for i in range(n):
            R[i] = -(cm * a1[i] + am * a[i] + af * R[i]) / (1.0 - af)
            x[i] = x1[i]
            v[i] = v1[i]
            a[i] = a1[i]
    info[0] = n_total
    info[1] = t1
    return DONE


@njit(cache=True, fastmath=True)
def _coefficients(tau, tab, acc, W, Gf, kf, F):
    """The core ``W(tau)`` and the forcing ``F(tau) = Gf g(tau)`` from one :func:`_fourier`
    pass (``acc = [W.ravel(), g, padding]``)."""
    if acc.shape[0] == 8:
        _fourier8(tau, tab, acc)
    else:
        _fourier(tau, tab, acc)
    r, q = W.shape
    for i in range(r):
        for k in range(q):
            W[i, k] = acc[i * q + k]
    rq = r * q
    for i in range(F.shape[0]):
        s = 0.0
        for j in range(kf):
            s += Gf[i, j] * acc[rq + j]
        F[i] = s


@njit(cache=True, fastmath=True)
def _force_dlr(k0, cd, UT, VT, W, Cc, F, x, v, zx, zv, c, R):
    """``R = C v + K(tau) x - F`` with ``C = diag(cd) + U Cc V^T``,
    ``K = diag(k0) + U W V^T``."""
    n = x.shape[0]
    r, q = W.shape
    for k in range(q):
        sx = 0.0
        sv = 0.0
        for j in range(n):
            sx += VT[k, j] * x[j]
            sv += VT[k, j] * v[j]
        zx[k] = sx
        zv[k] = sv
    for i in range(r):
        s = 0.0
        for k in range(q):
            s += W[i, k] * zx[k] + Cc[i, k] * zv[k]
        c[i] = s
    for i in range(n):
        R[i] = k0[i] * x[i] + cd[i] * v[i] - F[i]
    for k in range(r):
        ck_ = c[k]
        for i in range(n):
            R[i] += UT[k, i] * ck_


@njit(cache=True, fastmath=True)
def _prepare_dlr(k0, cd, UT, VT, cm, ck, cc, lam, ZT, P):
    """``Lambda = cm + ck k0 + cc cd`` (the diagonal of the step matrix),
    ``Z = Lambda^-1 U`` (as ``ZT``), ``P = V^T Z``."""
    n = k0.shape[0]
    for i in range(n):
        lam[i] = cm + ck * k0[i] + cc * cd[i]
    for b in range(UT.shape[0]):
        for i in range(n):
            ZT[b, i] = UT[b, i] / lam[i]
    for a_ in range(VT.shape[0]):
        for b in range(UT.shape[0]):
            s = 0.0
            for i in range(n):
                s += VT[a_, i] * ZT[b, i]
            P[a_, b] = s


def fourier_table(k_orders, Kc, f_orders, Qf):
    """Coefficients of :func:`_fourier` for the core ``W(tau) = sum_m w_{1+m}(tau) Kc_m``
    (entries ``i q + k``) and the forcing factor ``g(tau) = Qf w_f(tau)`` (after them):
    ``tab[o] = [cos coefficients of order o, sin coefficients]``, ``o = 0..max order``
    (the weights ``w = [1, cos(o_0 tau), sin(o_0 tau), ...]`` of :func:`trig_weights`); up
    to 8 series are padded with zeros to 8 (:func:`_fourier8`)."""
    Kc = np.asarray(Kc, float)
    Qf = np.asarray(Qf, float)
    k_orders = np.asarray(k_orders, np.int64)
    f_orders = np.asarray(f_orders, np.int64)
    rq = Kc.shape[1] * Kc.shape[2] if Kc.ndim == 3 else 0
    kf = Qf.shape[0]
    nf = rq + kf
    nf = 8 if nf <= 8 else nf
    top = int(max([0, *k_orders.tolist(), *f_orders.tolist()]))
    tab = np.zeros((top + 1, 2 * nf))
    core = Kc.reshape(Kc.shape[0], -1)
    for k, o in enumerate(k_orders):
        tab[o, :rq] += core[2 * k]
        tab[o, nf:nf + rq] += core[2 * k + 1]
    if kf:
        tab[0, rq:rq + kf] = Qf[:, 0]
        for k, o in enumerate(f_orders):
            tab[o, rq:rq + kf] += Qf[:, 1 + 2 * k]
            tab[o, nf + rq:nf + rq + kf] += Qf[:, 2 + 2 * k]
    return tab


def diagonal_low_rank(model, tol: float = 1e-12):
    """``(k0, cd, Cc)`` with ``D_0 = diag(k0)`` and ``C = diag(cd) + U Cc V^T`` to ``tol``
    (relative to the largest entry of each) when ``M = I`` and the system has a low-rank
    periodic stiffness, else None. ``Cc`` is the least-squares fit of the off-diagonal
    entries of ``C`` (``r q`` unknowns); ``cd`` the diagonal left over."""
    M = np.asarray(model.M, float)
    n = M.shape[0]
    Kc = np.asarray(model.Kc)
    if Kc.shape[0] == 0 or not np.array_equal(M, np.eye(n)) or np.asarray(model.D).shape[0] < 1:
        return None
    D0 = np.asarray(model.D[0], float)
    k0 = np.diag(D0).copy()
    if np.abs(D0 - np.diag(k0)).max() > tol * max(np.abs(k0).max(), 1e-300):
        return None
    C = np.asarray(model.C, float)
    U = np.asarray(model.U, float)
    V = np.asarray(model.V, float)
    r, q = U.shape[1], V.shape[1]
    off = ~np.eye(n, dtype=bool)
    # C_ij = sum_ab U_ia Cc_ab V_jb on i != j
    A = np.einsum("ia,jb->ijab", U, V)[off].reshape(-1, r * q)
    if A.size:
        Cc = np.linalg.lstsq(A, C[off], rcond=None)[0].reshape(r, q)
    else:
        Cc = np.zeros((r, q))
    cd = np.diag(C - U @ Cc @ V.T).copy()
    rec = np.diag(cd) + U @ Cc @ V.T
    if np.abs(rec - C).max() > tol * max(np.abs(C).max(), 1e-300):
        return None
    return k0, cd, np.ascontiguousarray(Cc)


def forcing_factors(F_stack, tol: float = 1e-13):
    """``(Gf, Qf)`` with ``F_stack^T = Gf Qf`` (truncated SVD: singular values below ``tol``
    of the largest dropped, which is FFT round-off), or ``(F_stack^T, I)`` when that is not
    cheaper."""
    F = np.asarray(F_stack, dtype=float)
    m, n = F.shape
    if F.size == 0 or not np.any(F):
        return np.zeros((n, 0)), np.zeros((0, m))
    u, s, vt = np.linalg.svd(F.T, full_matrices=False)
    k = int(np.sum(s > tol * s[0]))
    if k * (m + n) < m * n:
        return np.ascontiguousarray(u[:, :k] * s[:k]), np.ascontiguousarray(vt[:k])
    return np.ascontiguousarray(F.T), np.eye(m)


_PREPARED = {}

#: Use :func:`sweep_advance_dlr` where the system has its structure (``M = I``, diagonal
#: ``D_0``, damping diagonal plus low rank in the stiffness factors); False forces the
#: general :func:`sweep_advance` (benchmarks and tests compare the two).
DIAGONAL_LOW_RANK = True


def _prepared(model):
    """``(Gf, Qf, M, M is I, static state, dlr)`` of a model, computed once per model;
    ``dlr`` is ``(k0, cd, Cc)`` of :func:`diagonal_low_rank` with ``U^T``, ``V^T`` and the
    :func:`fourier_table`, or None."""
    key = id(model)
    got = _PREPARED.get(key)
    if got is None or got[0] is not model:
        M = np.ascontiguousarray(model.M, dtype=float)
        Gf, Qf = forcing_factors(model.F_stack)
        dlr = diagonal_low_rank(model)
        top = max([0, *np.asarray(model.k_orders).tolist(),
                   *np.asarray(model.f_orders).tolist()])
        if dlr is not None and top <= 4 * (len(model.k_orders) + len(model.f_orders)) + 8:
            dlr = (*dlr, np.ascontiguousarray(np.asarray(model.U, float).T),
                   np.ascontiguousarray(np.asarray(model.V, float).T),
                   fourier_table(model.k_orders, model.Kc, model.f_orders, Qf))
        else:               # the recurrence over every order up to the top one would not pay
            dlr = None
        got = (model, Gf, Qf, M,
               bool(np.array_equal(M, np.eye(M.shape[0]))), model.static_state(), dlr)
        _PREPARED.clear()
        _PREPARED[key] = got
    return got[1:]


def sweep_integrate(model, omega0: float, alpha: float, t0: float, t1: float, x0, v0,
                    h: float, t_out, outputs, rho_inf: float = 0.9, max_norm=None):
    """Python entry of :func:`sweep_advance` for a :class:`~solvers.ode.CompiledSystem`
    without springs: returns ``(x1, v1, Y, steps)`` with ``Y[p] = outputs @ x(t_out[p])``.

    Raises :class:`~solvers.ode.IntegrationFailed` (time, step, why) if the state diverges."""
    from solvers.ode.api import _displacement_scale
    from solvers.ode.backend_newmark import coefficients
    from solvers.ode.trajectory import IntegrationFailed
    if model.n_springs or model.generic is not None:
        raise ValueError("sweep_integrate: linear systems only (no springs, no generic force)")
    Gf, Qf, M, m_identity, static, dlr = _prepared(model)
    x = np.array(x0, dtype=float)
    v = np.array(v0, dtype=float)
    t_out = np.ascontiguousarray(t_out, dtype=float)
    B = np.ascontiguousarray(np.atleast_2d(outputs), dtype=float)
    if max_norm is None:
        scale = _displacement_scale(model, x, v, omega0 + alpha * t0, static)
        max_norm = 1e6 * scale if scale > 0 else 1e300
    Y = np.zeros((t_out.size, B.shape[0]))
    info = np.zeros(2)
    params = np.array(coefficients(rho_inf), dtype=float)
    if dlr is not None and DIAGONAL_LOW_RANK:
        k0, cd, Cc, UT, VT, tab = dlr
        status = sweep_advance_dlr(float(t0), float(t1), float(h), float(omega0), float(alpha),
                                   x, v, k0, cd, UT, VT, Cc, tab, Gf, params, t_out, B, Y,
                                   min(float(max_norm), 1e300), info)
    else:
        status = sweep_advance(float(t0), float(t1), float(h), float(omega0), float(alpha), x,
                               v, M, m_identity, model.C,
                               model.k_orders, model.D, model.U, model.Kc, model.V,
                               model.f_orders, Gf, Qf, params, t_out, B, Y,
                               min(float(max_norm), 1e300), info)
    if status != DONE:
        raise IntegrationFailed(
            f"run-up kernel failed in the step from t = {info[1]:.9g} s (step h = {h:.3g} s): "
            f"the state became non-finite or max |x| exceeded max_norm = {max_norm:.3g}: the "
            "response grows without bound (unstable system: negative stiffness, parametric "
            "instability). Try: check the system is stable, a smaller step.",
            t=float(info[1]), step=float(h))
    return x, v, Y, int(info[0])


def sweep_periodic_orbit(model, omega: float, h: float, rho_inf: float = 0.9):
    """Periodic state ``(x0, v0)`` at ``t = 0`` of the generalized-alpha map of
    :func:`sweep_integrate` over one period ``2 pi / omega`` at the steady speed ``omega``
    (``alpha = 0``): the map is affine, ``y(T) = Phi y0 + p``, so ``y0 = (I - Phi)^-1 p`` from
    ``2 n + 1`` runs of one period (the discrete orbit of the same step, on the same grid).

    Raises :class:`~solvers.errors.SolverError` if ``I - Phi`` is singular (a multiplier 1)."""
    from solvers.errors import SolverError
    n = model.n
    T = 2.0 * np.pi / omega
    none = np.zeros(0)
    B = np.zeros((0, n))

    def period(y):
        x1, v1, _, _ = sweep_integrate(model, omega, 0.0, 0.0, T, y[:n], y[n:], h, none, B,
                                       rho_inf, max_norm=1e300)
        return np.concatenate([x1, v1])

    p = period(np.zeros(2 * n))
    Phi = np.empty((2 * n, 2 * n))
    for i in range(2 * n):
        e = np.zeros(2 * n)
        e[i] = 1.0
        Phi[:, i] = period(e) - p
    A = np.eye(2 * n) - Phi
    if not np.all(np.isfinite(A)) or np.linalg.cond(A) > 1e12:
        mu = np.linalg.eigvals(Phi)
        raise SolverError(f"no periodic orbit at omega = {omega:.6g} rad/s: I - Phi is "
                          f"singular (multiplier {mu[np.argmin(np.abs(mu - 1))]:.6g})")
    y0 = np.linalg.solve(A, p)
    return y0[:n], y0[n:]
