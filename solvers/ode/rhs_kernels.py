"""Numba kernels for the first-order right-hand side ``y' = f(t, y)``, ``y = [x, v]``.

All kernels take plain float64 arrays (int64 for orders and modes) prepared by
:mod:`solvers.ode.model`:

* a *stack* ``A`` of shape ``(1 + 2H, ...)`` holds a periodic quantity as
  ``A(tau) = A[0] + sum_k A[1+2k] cos(h_k tau) + A[2+2k] sin(h_k tau)``, with the orders
  ``h_k = orders[k]``; :func:`phase_weights` gives the weights ``w`` so that
  ``A(tau) = sum_m w[m] A[m]``.
* the stiffness is split into a dense stack ``D`` and a low-rank periodic part
  ``U (sum_m w[1+m] Kc[m]) V^T`` (``U`` n x r, cores ``Kc`` (2H, r, q), ``V`` n x q): when
  the variation of ``K`` lives on a few coupling springs, ``K(tau) x`` then costs
  ``n^2 + n (r + q)`` instead of ``(1 + 2H) n^2``. Without a low-rank part ``D`` holds the
  whole stack and ``Kc`` is empty (see :func:`solvers.ode.model.compile_system`).
* the springs are given by their rows ``B`` (n_c, n), the samples ``S`` (3, n_tau, n_c) of
  stiffness, imposed separation and contact damping, evaluated by periodic linear
  interpolation exactly as :class:`solvers.nonlinear.DeadZoneSprings` does, their clearances
  ``backlash`` (a negative value means no back side: ``fastmath`` assumes finite numbers, so
  ``inf`` is not used inside kernels) and a ``mode`` per spring: +1 front contact, 0 open, -1 back
  contact. With ``frozen`` the mode is taken as given (event-driven integration: the force
  law is one linear branch between events); otherwise it follows the sign of the deflection.

Each kernel has a NumPy reference in ``tests/test_ode_kernels.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from solvers.dead_zone import branch_deflection, contact_branch

TWO_PI = 2.0 * np.pi


@njit(cache=True, fastmath=True)
def phase_weights(tau, orders, w):
    """Fill ``w`` (1 + 2H) with ``[1, cos(h_0 tau), sin(h_0 tau), cos(h_1 tau), ...]``."""
    w[0] = 1.0
    for k in range(orders.shape[0]):
        ht = orders[k] * tau
        w[1 + 2 * k] = np.cos(ht)
        w[2 + 2 * k] = np.sin(ht)


@njit(cache=True, fastmath=True)
def stack_matrix(w, A, out):
    """``out = sum_m w[m] A[m]`` for a matrix stack ``A`` (m, n, n)."""
    n0, n1 = out.shape
    for i in range(n0):
        for j in range(n1):
            out[i, j] = 0.0
    for m in range(A.shape[0]):
        wm = w[m]
        for i in range(n0):
            for j in range(n1):
                out[i, j] += wm * A[m, i, j]


@njit(cache=True, fastmath=True)
def stack_matvec(w, A, x, out):
    """``out = (sum_m w[m] A[m]) @ x`` without forming the matrix."""
    n0 = out.shape[0]
    n1 = x.shape[0]
    for i in range(n0):
        out[i] = 0.0
    for m in range(A.shape[0]):
        wm = w[m]
        for i in range(n0):
            s = 0.0
            for j in range(n1):
                s += A[m, i, j] * x[j]
            out[i] += wm * s


@njit(cache=True, fastmath=True)
def lowrank_matvec(w, U, Kc, V, x, out):
    """``out += U (sum_m w[1+m] Kc[m]) V^T x`` (nothing when ``Kc`` is empty)."""
    n_m = Kc.shape[0]
    if n_m == 0:
        return
    r = U.shape[1]
    q = V.shape[1]
    n = x.shape[0]
    z = np.zeros(q)
    for j in range(n):
        xj = x[j]
        for k in range(q):
            z[k] += V[j, k] * xj
    c = np.zeros(r)
    for m in range(n_m):
        wm = w[1 + m]
        for i in range(r):
            s = 0.0
            for k in range(q):
                s += Kc[m, i, k] * z[k]
            c[i] += wm * s
    for i in range(out.shape[0]):
        s = 0.0
        for k in range(r):
            s += U[i, k] * c[k]
        out[i] += s


@njit(cache=True, fastmath=True)
def lowrank_core(w, Kc, core):
    """``core = sum_m w[1+m] Kc[m]`` (r, q): the core of the low-rank part at one phase."""
    for i in range(core.shape[0]):
        for k in range(core.shape[1]):
            core[i, k] = 0.0
    for m in range(Kc.shape[0]):
        wm = w[1 + m]
        for i in range(core.shape[0]):
            for k in range(core.shape[1]):
                core[i, k] += wm * Kc[m, i, k]


@njit(cache=True, fastmath=True)
def core_matvec(U, core, V, x, out):
    """``out += U core V^T x`` for a core already summed (:func:`lowrank_core`)."""
    r = U.shape[1]
    q = V.shape[1]
    if r == 0 or q == 0:
        return
    n = x.shape[0]
    z = np.zeros(q)
    for j in range(n):
        xj = x[j]
        for k in range(q):
            z[k] += V[j, k] * xj
    c = np.zeros(r)
    for i in range(r):
        s = 0.0
        for k in range(q):
            s += core[i, k] * z[k]
        c[i] = s
    for i in range(out.shape[0]):
        s = 0.0
        for k in range(r):
            s += U[i, k] * c[k]
        out[i] += s


@njit(cache=True, fastmath=True)
def lowrank_matrix(w, U, Kc, V, out):
    """``out += U (sum_m w[1+m] Kc[m]) V^T`` (nothing when ``Kc`` is empty)."""
    n_m = Kc.shape[0]
    if n_m == 0:
        return
    r = U.shape[1]
    q = V.shape[1]
    core = np.zeros((r, q))
    for m in range(n_m):
        wm = w[1 + m]
        for i in range(r):
            for k in range(q):
                core[i, k] += wm * Kc[m, i, k]
    UC = np.zeros((U.shape[0], q))
    for i in range(U.shape[0]):
        for k in range(r):
            u = U[i, k]
            for l in range(q):
                UC[i, l] += u * core[k, l]
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            s = 0.0
            for l in range(q):
                s += UC[i, l] * V[j, l]
            out[i, j] += s


@njit(cache=True, fastmath=True)
def stiff_matvec(w, D, U, Kc, V, x, out):
    """``out = K(tau) x`` with the weights ``w`` of the phase (dense + low-rank parts)."""
    stack_matvec(w, D, x, out)
    lowrank_matvec(w, U, Kc, V, x, out)


@njit(cache=True, fastmath=True)
def stiff_matrix(w, D, U, Kc, V, out):
    """``out = K(tau)`` (dense + low-rank parts)."""
    stack_matrix(w, D, out)
    lowrank_matrix(w, U, Kc, V, out)


@njit(cache=True, fastmath=True)
def stack_vector(w, F, out):
    """``out = sum_m w[m] F[m]`` for a vector stack ``F`` (m, n)."""
    for i in range(out.shape[0]):
        out[i] = 0.0
    for m in range(F.shape[0]):
        wm = w[m]
        for i in range(out.shape[0]):
            out[i] += wm * F[m, i]


@njit(cache=True, fastmath=True)
def spring_samples(tau, S, kk, ee, cc):
    """Stiffness, imposed separation and contact damping of each spring at phase ``tau``
    (periodic linear interpolation of the samples ``S`` (3, n_tau, n_c))."""
    n_tau = S.shape[1]
    n_c = S.shape[2]
    if n_tau == 1:
        for j in range(n_c):
            kk[j] = S[0, 0, j]
            ee[j] = S[1, 0, j]
            cc[j] = S[2, 0, j]
        return
    r = tau % TWO_PI
    if r < 0.0:
        r += TWO_PI
    s = r / TWO_PI * n_tau
    fl = np.floor(s)
    i0 = int(fl) % n_tau
    i1 = (i0 + 1) % n_tau
    wt = s - fl
    for j in range(n_c):
        kk[j] = (1.0 - wt) * S[0, i0, j] + wt * S[0, i1, j]
        ee[j] = (1.0 - wt) * S[1, i0, j] + wt * S[1, i1, j]
        cc[j] = (1.0 - wt) * S[2, i0, j] + wt * S[2, i1, j]


@njit(cache=True, fastmath=True)
def spring_modes(delta, backlash, out):
    """Contact state from the deflections: +1 if delta > 0, -1 if delta < -b, else 0."""
    for j in range(delta.shape[0]):
        out[j] = contact_branch(delta[j], backlash[j])


@njit(cache=True, fastmath=True)
def any_bad(x, max_abs):
    """True if an entry of ``x`` is NaN or inf (tested on the bit pattern, which ``fastmath``
    cannot fold away) or exceeds ``max_abs`` in magnitude."""
    bits = x.view(np.int64)
    for i in range(x.shape[0]):
        if ((bits[i] >> 52) & 0x7FF) == 0x7FF:
            return True
        if abs(x[i]) > max_abs:
            return True
    return False


@njit(cache=True, fastmath=True)
def spring_forces(tau, x, v, B, S, backlash, mode, frozen, f, kact, cact):
    """Spring forces ``f`` (n_c) and the active stiffness / damping of each spring.

    ``f_j = k_j h(delta_j) + c_j (B_j v)`` on the branch given by the mode (0 when open): the
    law of :mod:`solvers.dead_zone`.
    """
    n_c = B.shape[0]
    n = B.shape[1]
    kk = np.empty(n_c)
    ee = np.empty(n_c)
    cc = np.empty(n_c)
    spring_samples(tau, S, kk, ee, cc)
    for j in range(n_c):
        d = -ee[j]
        bv = 0.0
        for i in range(n):
            d += B[j, i] * x[i]
            bv += B[j, i] * v[i]
        m = mode[j] if frozen else contact_branch(d, backlash[j])
        if m != 0:
            f[j] = kk[j] * branch_deflection(d, backlash[j], m) + cc[j] * bv
            kact[j] = kk[j]
            cact[j] = cc[j]
        else:
            f[j] = 0.0
            kact[j] = 0.0
            cact[j] = 0.0


@njit(cache=True, fastmath=True)
def exit_functions(tau, x, B, S, backlash, mode, g):
    """Switching functions (2 n_c) that are positive while each spring stays on its branch.

    Mode +1: ``[delta, 1]``; mode 0: ``[-delta, delta + b]`` (``1`` without back side);
    mode -1: ``[1, -(delta + b)]``. A spring leaves its branch where one turns negative.
    """
    n_c = B.shape[0]
    n = B.shape[1]
    kk = np.empty(n_c)
    ee = np.empty(n_c)
    cc = np.empty(n_c)
    spring_samples(tau, S, kk, ee, cc)
    for j in range(n_c):
        d = -ee[j]
        for i in range(n):
            d += B[j, i] * x[i]
        m = mode[j]
        if m == 1:
            g[2 * j] = d
            g[2 * j + 1] = 1.0
        elif m == 0:
            g[2 * j] = -d
            if backlash[j] >= 0.0:
                g[2 * j + 1] = d + backlash[j]
            else:
                g[2 * j + 1] = 1.0
        else:
            g[2 * j] = 1.0
            g[2 * j + 1] = -(d + backlash[j])


@njit(cache=True, fastmath=True)
def root_functions(tau, y, B, S, backlash, mode, n_exit, max_norm, g):
    """CVODE root functions for ``y = [x, v]``: the first ``n_exit`` exit functions (0 or
    2 n_c), then ``max_norm - max |x|`` (the blow-up guard)."""
    n = y.shape[0] // 2
    if n_exit > 0:
        exit_functions(tau, y[:n], B, S, backlash, mode, g[:n_exit])
    m = 0.0
    for i in range(n):
        m = max(m, abs(y[i]))
    g[n_exit] = max_norm - m


@njit(cache=True, fastmath=True)
def accel(tau, x, v, k_orders, MiD, MiU, Kc, V, f_orders, MiF, MiC, B, MiBt, S, backlash, mode,
          frozen, a):
    """Acceleration ``a = M^-1 (F - C v - K x - B^T f)`` from the pre-multiplied stacks
    (``MiD``, ``MiU``: dense part and left factor of the low-rank part times ``M^-1``)."""
    n = x.shape[0]
    n_c = B.shape[0]
    wk = np.empty(1 + 2 * k_orders.shape[0])
    wf = np.empty(1 + 2 * f_orders.shape[0])
    phase_weights(tau, k_orders, wk)
    phase_weights(tau, f_orders, wf)
    kx = np.empty(n)
    stiff_matvec(wk, MiD, MiU, Kc, V, x, kx)
    stack_vector(wf, MiF, a)
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += MiC[i, j] * v[j]
        a[i] -= s + kx[i]
    if n_c > 0:
        f = np.empty(n_c)
        kact = np.empty(n_c)
        cact = np.empty(n_c)
        spring_forces(tau, x, v, B, S, backlash, mode, frozen, f, kact, cact)
        for i in range(n):
            s = 0.0
            for j in range(n_c):
                s += MiBt[i, j] * f[j]
            a[i] -= s


@njit(cache=True, fastmath=True)
def rhs_first_order(tau, y, k_orders, MiD, MiU, Kc, V, f_orders, MiF, MiC, B, MiBt, S, backlash,
                    mode, frozen, ydot):
    """``ydot = [v, a(x, v, tau)]`` for ``y = [x, v]`` (written in place)."""
    n = y.shape[0] // 2
    x = y[:n]
    v = y[n:]
    a = np.empty(n)
    accel(tau, x, v, k_orders, MiD, MiU, Kc, V, f_orders, MiF, MiC, B, MiBt, S, backlash, mode,
          frozen, a)
    for i in range(n):
        ydot[i] = v[i]
        ydot[n + i] = a[i]


@njit(cache=True, fastmath=True)
def _cached_accel_without_mean(tau, x, v, k_orders, MiU, Kc, V, f_orders, MiF, B, MiBt, S,
                               backlash, mode, frozen, cache_tau, core, a):
    """``a = M^-1 (F(tau) - U core(tau) V^T x - B^T f_springs)``: the acceleration of the
    cached right-hand sides without the mean stiffness and the damping, the summed low-rank
    core kept for the last phase in ``core`` / ``cache_tau[0]``."""
    n = x.shape[0]
    n_c = B.shape[0]
    if tau != cache_tau[0]:
        wk = np.empty(1 + 2 * k_orders.shape[0])
        phase_weights(tau, k_orders, wk)
        lowrank_core(wk, Kc, core)
        cache_tau[0] = tau
    wf = np.empty(1 + 2 * f_orders.shape[0])
    phase_weights(tau, f_orders, wf)
    stack_vector(wf, MiF, a)
    if Kc.shape[0] > 0:
        kx = np.zeros(n)
        core_matvec(MiU, core, V, x, kx)
        for i in range(n):
            a[i] -= kx[i]
    if n_c > 0:
        f = np.empty(n_c)
        kact = np.empty(n_c)
        cact = np.empty(n_c)
        spring_forces(tau, x, v, B, S, backlash, mode, frozen, f, kact, cact)
        for i in range(n):
            s = 0.0
            for j in range(n_c):
                s += MiBt[i, j] * f[j]
            a[i] -= s


@njit(cache=True, fastmath=True)
def rhs_first_order_cached(tau, y, k_orders, MiD, MiU, Kc, V, f_orders, MiF, MiC, B, MiBt, S,
                           backlash, mode, frozen, cache_tau, core, ydot):
    """:func:`rhs_first_order` for a stiffness ``MiD[0] + MiU core(tau) V^T`` (a dense mean and
    a low-rank periodic part, ``MiD`` of one layer), keeping the summed core of the last phase
    in ``core`` / ``cache_tau[0]``: the Newton iterations and the difference-quotient
    Jacobian-vector products of one step all evaluate at one time, and then cost
    ``2 n^2 + n (r + q) + r q`` instead of also ``2 H r q`` for the core."""
    n = y.shape[0] // 2
    x = y[:n]
    v = y[n:]
    a = np.empty(n)
    _cached_accel_without_mean(tau, x, v, k_orders, MiU, Kc, V, f_orders, MiF, B, MiBt, S,
                               backlash, mode, frozen, cache_tau, core, a)
    K0 = MiD[0]
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += K0[i, j] * x[j] + MiC[i, j] * v[j]
        ydot[i] = v[i]
        ydot[n + i] = a[i] - s


@njit(cache=True, fastmath=True)
def jac_first_order(tau, y, k_orders, MiD, MiU, Kc, V, MiC, B, MiBt, S, backlash, mode, frozen,
                    J):
    """Dense Jacobian ``d ydot / d y`` (2n, 2n) of :func:`rhs_first_order` (in place)."""
    n = y.shape[0] // 2
    n_c = B.shape[0]
    wk = np.empty(1 + 2 * k_orders.shape[0])
    phase_weights(tau, k_orders, wk)
    K = np.empty((n, n))
    stiff_matrix(wk, MiD, MiU, Kc, V, K)
    for i in range(2 * n):
        for j in range(2 * n):
            J[i, j] = 0.0
    for i in range(n):
        J[i, n + i] = 1.0
        for j in range(n):
            J[n + i, j] = -K[i, j]
            J[n + i, n + j] = -MiC[i, j]
    if n_c > 0:
        f = np.empty(n_c)
        kact = np.empty(n_c)
        cact = np.empty(n_c)
        spring_forces(tau, y[:n], y[n:], B, S, backlash, mode, frozen, f, kact, cact)
        for c in range(n_c):
            if kact[c] != 0.0 or cact[c] != 0.0:
                for i in range(n):
                    bi = MiBt[i, c]
                    if bi != 0.0:
                        for j in range(n):
                            J[n + i, j] -= bi * kact[c] * B[c, j]
                            J[n + i, n + j] -= bi * cact[c] * B[c, j]
