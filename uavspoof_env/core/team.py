r"""Team monitor: each UAV's GPS reading checked against the ranges to its neighbours.

A UAV ``i`` measures the range ``rho_ij`` to each communication-graph neighbour ``j`` (UWB two-way
ranging, which a GPS spoofer does not touch) and receives the neighbour's broadcast GPS reading
``y_j``. The link residual

.. math::

    e_{ij} = \|y_i - y_j\| - \rho_{ij}, \qquad
    y_i = r_i + n_i + b_i,\ n_i \sim N(0, \Sigma_{G,i}), \qquad \rho_{ij} = \|r_i - r_j\| + v_{ij},\
    v_{ij} \sim N(0, \sigma_r^2)

is, to first order in the noise, :math:`e_{ij} = u_{ij}^\top(n_i - n_j + b_i - b_j) - v_{ij}` with
:math:`u_{ij} = (y_i - y_j)/\|y_i - y_j\|`: zero-mean without attack, shifted by the component of
the bias difference :math:`b_i - b_j` along the link. Two blind spots follow from that form alone: a
bias the UAV shares with a neighbour cancels on their link, and a bias at right angles to a link
does not show on it. The linearisation needs the separation well above the GPS noise: the
neglected curvature term is about :math:`\sigma_\perp^2 / (2\|r_i - r_j\|)` (0.1 m at 10 m apart
with :math:`\Sigma_G = I`), so the caller masks links not many times longer than the GPS noise's
standard deviation.

The monitor (docs/decisions.md#team-monitor-statistic, docs/decisions.md#team-monitor-threshold):

- per UAV, the joint statistic :math:`T_i = e^\top C^{-1} e` over its live links, chi-square with
  as many degrees of freedom as live links (``team_statistic``);
- a CUSUM on :math:`T_i` that restarts at each alarm (``cusum_step``), whose threshold comes from a
  false-alarm budget through its in-control average run length (``arl``,
  ``threshold_for_budget``);
- per link, the same CUSUM on :math:`z_{ij}^2 = e_{ij}^2 / \operatorname{var}(e_{ij})`, one degree
  of freedom (``link_variance``), whose alarms mark links inconsistent; from those, which UAVs are
  spoofed (``isolate``, docs/decisions.md#isolation-by-ranging);
- GPS trust returned after a consistency window (``reacquire``, ``reacquisition_window``,
  docs/decisions.md#gps-re-acquisition).

The step-time functions are ``register_jitable`` (plain loops, scalars and arrays), so the compiled
world step can call them; the threshold and window functions run once, at configuration, on scipy.

==================  ===================  ===========  =====
symbol              code                 shape        unit
==================  ===================  ===========  =====
y_i, y_j            ``yi``, ``yj``       (2,)         m
\rho_{ij}           ``rho``              scalar       m
e                   ``e``                (L,)         m
u_{ij}              ``U``                (L, 2)       -
\Sigma_{G,i}        ``Sigma_Gi``         (2, 2)       m^2
\Sigma_{G,j}        ``Sigma_Gj``         (L, 2, 2)    m^2
\sigma_r            ``sigma_r``          scalar       m
T_i                 ``T``                scalar       -
S                   ``S``                scalar       -
h                   ``h``                scalar       -
==================  ===================  ===========  =====
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numba.extending import register_jitable

CLEAR, SPOOFED, AMBIGUOUS = 0, 1, 2  # the verdicts of ``isolate``

# --- the residuals and their law -----------------------------------------------------------------


@register_jitable
def link_residual(yi, yj, rho):
    r"""``e_ij = |y_i - y_j| - rho_ij`` (m): GPS separation minus measured range, with the exact
    (nonlinear) distance."""
    dx = yi[0] - yj[0]
    dy = yi[1] - yj[1]
    return math.sqrt(dx * dx + dy * dy) - rho


@register_jitable
def unit_vector(yi, yj):
    r"""``u_ij = (y_i - y_j) / |y_i - y_j|``, shape ``(2,)``; zeros where the readings coincide (such a
    link carries no first-order information and must be masked)."""
    u = np.zeros(2)
    dx = yi[0] - yj[0]
    dy = yi[1] - yj[1]
    d = math.sqrt(dx * dx + dy * dy)
    if d > 0.0:
        u[0] = dx / d
        u[1] = dy / d
    return u


@register_jitable
def _quad(u, S, v):
    """``u' S v`` for 2-vectors and a 2x2 matrix."""
    return u[0] * (S[0, 0] * v[0] + S[0, 1] * v[1]) + u[1] * (S[1, 0] * v[0] + S[1, 1] * v[1])


@register_jitable
def link_variance(u, Sigma_Gi, Sigma_Gj, sigma_r):
    r"""Variance of one link's residual, :math:`u^\top(\Sigma_{G,i} + \Sigma_{G,j})u + \sigma_r^2`
    (m²): the diagonal of ``link_covariance``, for the per-link test :math:`z^2 = e^2 / \mathrm{var}`."""
    return _quad(u, Sigma_Gi, u) + _quad(u, Sigma_Gj, u) + sigma_r * sigma_r


@register_jitable
def link_covariance(U, Sigma_Gi, Sigma_Gj, sigma_r):
    r"""Covariance ``C (L, L)`` of UAV ``i``'s link residuals to neighbours ``j_1 .. j_L``,

    .. math::

        C_{ab} = u_a^\top \Sigma_{G,i}\, u_b + [a = b]\,(u_a^\top \Sigma_{G,j_a} u_a + \sigma_r^2),

    with ``u_a`` the rows of ``U (L, 2)`` and ``Sigma_Gj (L, 2, 2)`` the neighbours' GPS covariances.
    The first term couples the links: they all carry UAV ``i``'s own GPS noise."""
    L = U.shape[0]
    C = np.empty((L, L))
    for a in range(L):
        for b in range(a + 1):
            c = _quad(U[a], Sigma_Gi, U[b])
            if a == b:
                c += _quad(U[a], Sigma_Gj[a], U[a]) + sigma_r * sigma_r
            C[a, b] = c
            C[b, a] = c
    return C


@register_jitable
def team_statistic(e, U, Sigma_Gi, Sigma_Gj, sigma_r, live):
    r"""``(T_i, df)``: the joint statistic over UAV ``i``'s live links and its degrees of freedom,

    .. math::

        T_i = e_\ell^\top C_{\ell\ell}^{-1} e_\ell \sim \chi^2_{|\ell|} \text{ without attack},

    with :math:`\ell` the links where ``live (L,)`` is true, :math:`e_\ell` their residuals and
    :math:`C_{\ell\ell}` the live block of ``link_covariance``. A dropped or out-of-range link is left
    out, not zeroed, so the law stays chi-square with ``df = |l|``; no live link gives ``(0.0, 0)``.
    Solved by a Cholesky factor, :math:`T = \|R^{-1} e\|^2` with :math:`C = R R^\top`."""
    C = link_covariance(U, Sigma_Gi, Sigma_Gj, sigma_r)
    L = e.shape[0]
    idx = np.empty(L, np.int64)
    n = 0
    for a in range(L):
        if live[a]:
            idx[n] = a
            n += 1
    R = np.zeros((n, n))
    z = np.empty(n)
    T = 0.0
    for a in range(n):
        for b in range(a + 1):
            s = C[idx[a], idx[b]]
            for c in range(b):
                s -= R[a, c] * R[b, c]
            if a == b:
                R[a, a] = math.sqrt(s)
            else:
                R[a, b] = s / R[b, b]
        s = e[idx[a]]  # forward substitution, row a of R z = e
        for c in range(a):
            s -= R[a, c] * z[c]
        z[a] = s / R[a, a]
        T += z[a] * z[a]
    return T, n


# --- the sequential test -------------------------------------------------------------------------


@register_jitable
def cusum_step(S, T, df, allowance, h):
    r"""``(S_k, alarm_k)``: Page's CUSUM on a chi-square statistic, restarted at each alarm,

    .. math::

        S_k = \max(0,\ S_{k-1} + T_k - df - a), \qquad
        \text{alarm}_k = S_k > h, \quad \text{then } S_k \leftarrow 0.

    ``a = allowance`` (> 0) is the reference value above the in-control mean ``df``: the increment has
    mean ``-a`` without attack and ``lambda - a`` under a shift of noncentrality ``lambda``, so any
    persistent shift with ``lambda > a`` drives ``S`` up without bound, however slowly it began. The
    paper's discounted sum ``S = delta S + T`` (``core/detector.py``) settles instead, in the mean, at
    ``(df + lambda) / (1 - delta)``, below its threshold ``chi2_df(alpha) / (1 - delta)`` for every
    ``lambda < chi2_df(alpha) - df`` however long the shift lasts. The restart makes the alarms a
    renewal process: the in-control alarm rate is exactly ``1 / ARL0(h)`` per step (``arl``); left
    above ``h`` the CUSUM would chatter across it. ``df`` is the step's live-link count
    (``team_statistic``)."""
    S = S + T - df - allowance
    if S < 0.0:
        S = 0.0
    if S > h:
        return 0.0, True
    return S, False


def _cdf(x: np.ndarray, df: int, noncentrality: float) -> np.ndarray:
    from scipy import special

    x = np.maximum(x, 0.0)
    if noncentrality > 0.0:
        return special.chndtr(x, df, noncentrality)
    return special.chdtr(df, x)


def _chain(h: float, df: int, allowance: float, noncentrality: float, states: int) -> np.ndarray:
    """Brook and Evans' transient matrix ``R (m, m)`` of the CUSUM below ``h``: state 0 is
    ``[0, w/2)``, state ``i`` the interval of width ``w = 2h / (2m - 1)`` about ``i w``."""
    m = states
    w = 2.0 * h / (2 * m - 1)
    k = df + allowance
    d = np.arange(-(m - 1), m)  # j - i
    F_hi = _cdf(k + (d + 0.5) * w, df, noncentrality)
    F_lo = _cdf(k + (d - 0.5) * w, df, noncentrality)
    i, j = np.indices((m, m))
    R = (F_hi - F_lo)[j - i + m - 1]
    R[:, 0] = F_hi[m - 1 - np.arange(m)]  # S + X - k < w/2: to the state at 0, the atom included
    return R


def _check(name: str, value, low: float, *, closed: bool = False, integer: bool = False):
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    ok = ok and math.isfinite(value) and (value >= low if closed else value > low)
    if ok and integer:
        ok = float(value).is_integer()
    if not ok:
        kind = "an integer" if integer else "a finite number"
        raise ValueError(f"{name} must be {kind} {'>=' if closed else '>'} {low:g}, got {value!r}")


@functools.lru_cache(maxsize=256)
def arl(h: float, df: int, allowance: float, noncentrality: float = 0.0, states: int = 800) -> float:
    r"""Average run length, in steps, of ``cusum_step`` from ``S = 0`` with i.i.d. increments
    :math:`T \sim \chi^2_{df}(\lambda)` (``noncentrality`` :math:`\lambda`; 0: ARL0, the mean time
    between false alarms).

    Brook and Evans' Markov chain: :math:`[0, h]` cut into ``m = states`` intervals, transient
    matrix ``R`` from the chi-square CDF, run lengths :math:`(I - R)^{-1}\mathbf 1` (its entry for
    :math:`S = 0`). The chi-square densities of one and two degrees of freedom are singular or jump
    at 0, so the error does not fall smoothly with ``m``; at the default it is within 0.2 % of a
    chain four times finer for ``df`` 1 to 4. ``h = 0``: a run ends at the first
    :math:`T > df + a`, so :math:`1 / P(T > df + a)`."""
    _check("h", h, 0.0, closed=True)
    _check("df", df, 1.0, closed=True, integer=True)
    _check("allowance", allowance, 0.0)
    _check("noncentrality", noncentrality, 0.0, closed=True)
    _check("states", states, 2.0, closed=True, integer=True)
    df, states = int(df), int(states)
    if h == 0.0:
        return float(1.0 / (1.0 - _cdf(np.array(df + allowance), df, noncentrality)))
    R = _chain(h, df, allowance, noncentrality, states)
    return float(np.linalg.solve(np.eye(states) - R, np.ones(states))[0])


def threshold_for_budget(onsets_per_uav_hour: float, dt: float, df: int, allowance: float) -> float:
    r"""The CUSUM threshold ``h`` whose false alarms come at the budget,

    .. math::

        \frac{3600}{dt\ \mathrm{ARL}_0(h)} = \text{onsets\_per\_uav\_hour},

    solved on :math:`\log \mathrm{ARL}_0`, which is increasing and nearly linear in ``h``. ``dt``
    (s) is the step; ``df`` the live-link count the threshold is for: with the same ``h`` and
    ``allowance`` fewer links give a longer ARL0, so the threshold for a UAV's largest degree keeps
    within the budget whatever links drop. A budget that even ``h = 0`` cannot keep
    (:math:`dt\,\text{budget}/3600 > P(\chi^2_{df} > df + a)`) is refused. One onset per UAV-hour
    at ``dt = 0.1`` s with ``allowance = 1``: ``h`` = 19.81, 27.78 and 43.03 for 1, 2 and 4 links."""
    from scipy import optimize

    _check("onsets_per_uav_hour", onsets_per_uav_hour, 0.0)
    _check("dt", dt, 0.0)
    _check("df", df, 1.0, closed=True, integer=True)
    _check("allowance", allowance, 0.0)
    target = 3600.0 / (dt * onsets_per_uav_hour)
    floor = arl(0.0, int(df), float(allowance))
    if target <= floor:
        raise ValueError(
            f"onsets_per_uav_hour: {onsets_per_uav_hour!r} at dt = {dt!r} s asks for a run length of {target:.3g} steps, "
            f"below the {floor:.3g} of h = 0 with df = {df}, allowance = {allowance}"
        )
    hi = 1.0
    while arl(hi, int(df), float(allowance)) < target:
        hi *= 2.0
        if hi > 1e6:
            raise ValueError(f"onsets_per_uav_hour: {onsets_per_uav_hour!r} needs h > 1e6")
    f = lambda h: math.log(arl(h, int(df), float(allowance))) - math.log(target)  # noqa: E731
    return float(optimize.brentq(f, hi / 2.0 if hi > 1.0 else 0.0, hi, xtol=1e-9, rtol=1e-10))


# --- isolation -----------------------------------------------------------------------------------


@register_jitable
def isolate(live, inconsistent, max_spoofed):
    r"""Which UAVs are spoofed, from which links are inconsistent: ``codes (N,)``, each ``CLEAR``
    (0), ``SPOOFED`` (1) or ``AMBIGUOUS`` (2).

    ``live (N, N)`` and ``inconsistent (N, N)`` are symmetric booleans (the upper triangle is read):
    a link that is not live (no edge, dropped, out of range) says nothing. An *explanation* is a set
    :math:`F` of at most ``t = max_spoofed`` UAVs that touches every inconsistent live link (a
    vertex cover of the inconsistency graph) and is minimal (each member has an inconsistent link
    to a UAV outside :math:`F`). Consistent links constrain nothing: two UAVs sharing one bias,
    or a bias at right angles to the link, look consistent. Then

    .. math::

        \text{SPOOFED} = \bigcap_F F, \qquad \text{AMBIGUOUS} = \bigcup_F F \setminus \bigcap_F F,

    and the rest are ``CLEAR``: not implicated, though a UAV whose whole neighbourhood shares its bias
    is spoofed and invisible. When no explanation exists (more inconsistency than ``t`` spoofers
    give), every UAV on an inconsistent link is ``AMBIGUOUS``. The bound decides identifiability:
    ranging cannot tell a UAV spoofed from all its neighbours sharing one bias, so with ``t`` a
    strict minority, ``(N - 1) // 2``, one spoofed UAV of three is isolated, and the same links from
    two of three sharing a bias isolate the third, wrongly; with ``t = 2`` of three, both readings
    are explanations and all three are ``AMBIGUOUS``. A UAV with more than ``t`` inconsistent links
    is in every explanation, so missed links do not clear it while more than ``t`` remain. Enumerates the subsets of at most ``t`` of the UAVs on an
    inconsistent link (at most 62): cost :math:`\sum_{k \le t}\binom{p}{k}` times the link count."""
    n = live.shape[0]
    codes = np.zeros(n, np.int64)
    ea = np.empty(n * (n - 1) // 2 + 1, np.int64)
    eb = np.empty(n * (n - 1) // 2 + 1, np.int64)
    compact = np.full(n, -1, np.int64)
    members = np.empty(n, np.int64)
    p = 0
    m = 0
    for i in range(n):
        for j in range(i + 1, n):
            if live[i, j] and inconsistent[i, j]:
                for v in (i, j):
                    if compact[v] < 0:
                        compact[v] = p
                        members[p] = v
                        p += 1
                ea[m] = compact[i]
                eb[m] = compact[j]
                m += 1
    if m == 0:
        return codes
    if p > 62:
        raise ValueError("isolate: more than 62 UAVs on inconsistent links")
    full = (np.int64(1) << np.int64(p)) - np.int64(1)
    inter = full
    union = np.int64(0)
    found = 0
    for k in range(1, min(max_spoofed, p) + 1):
        F = (np.int64(1) << np.int64(k)) - np.int64(1)  # Gosper's hack: the k-subsets in order
        while F <= full:
            cover = True
            for e in range(m):
                if not ((F >> ea[e]) & 1 or (F >> eb[e]) & 1):
                    cover = False
                    break
            minimal = cover
            if cover:
                for v in range(p):
                    if (F >> v) & 1:
                        needed = False
                        for e in range(m):
                            if (ea[e] == v and not (F >> eb[e]) & 1) or (eb[e] == v and not (F >> ea[e]) & 1):
                                needed = True
                                break
                        if not needed:
                            minimal = False
                            break
            if minimal:
                found += 1
                inter &= F
                union |= F
            c = F & -F
            r = F + c
            F = (((r ^ F) >> np.int64(2)) // c) | r
    for v in range(p):
        if found == 0 or ((union >> v) & 1 and not (inter >> v) & 1):
            codes[members[v]] = AMBIGUOUS
        elif (inter >> v) & 1:
            codes[members[v]] = SPOOFED
    return codes


# --- GPS re-acquisition --------------------------------------------------------------------------


@register_jitable
def reacquire(run, alarm, in_known_zone, window):
    r"""``(run_k, trusted_k)``: GPS trust returned after ``W = window`` consistent steps,

    .. math::

        \text{run}_k = \begin{cases} 0 & \text{alarm}_k \lor \text{in zone}_k \\
        \min(\text{run}_{k-1} + 1, W) & \text{otherwise} \end{cases}, \qquad
        \text{trusted}_k = \text{run}_k \ge W.

    ``alarm`` is whether the step's reading is inconsistent: the UAV's team CUSUM alarm at the step
    (``cusum_step``; preferably of the statistic over the links to the neighbours that ``isolate``
    does not flag, so that a spoofed neighbour does not hold an honest UAV back), or, for the paper's
    monitor, Est. 1's innovation test (the world step, ``reacquire_window``); ``in_known_zone``
    whether the UAV is inside any known zone. Start a flight at ``run = W``. Because the CUSUM restarts at each alarm, a persisting bias keeps alarming; the
    window must outlast the gap between its alarms (``reacquisition_window``)."""
    if alarm or in_known_zone:
        return 0, False
    run = min(run + 1, window)
    return run, run >= window


def reacquisition_window(h: float, df: int, allowance: float, noncentrality: float, miss: float = 0.01, states: int = 800) -> int:
    r"""The smallest window ``W`` (steps) in which a bias of noncentrality ``noncentrality``
    (:math:`\lambda`, of the team statistic: ``team_statistic`` of the bias's mean shift
    :math:`U b`) raises no alarm with probability at most ``miss``:
    :math:`P(\mathrm{RL} > W \mid \lambda) \le` ``miss``, the run-length survival
    :math:`e_0^\top R^W \mathbf 1` of Brook and Evans' chain (``arl``) from ``S = 0``, the state
    after an alarm. Below it, GPS would come back to a UAV the bias still spoofs more often than
    ``miss`` per window."""
    _check("h", h, 0.0)
    _check("df", df, 1.0, closed=True, integer=True)
    _check("allowance", allowance, 0.0)
    _check("noncentrality", noncentrality, 0.0)
    if not (isinstance(miss, (int, float)) and 0.0 < miss < 1.0):
        raise ValueError(f"miss must be a probability in (0, 1), got {miss!r}")
    R = _chain(h, int(df), allowance, noncentrality, int(states))
    v = np.ones(int(states))
    for W in range(1, 10**6 + 1):
        v = R @ v
        if v[0] <= miss:
            return W
    raise ValueError(f"noncentrality: {noncentrality!r} is too weak to alarm within 1e6 steps with h = {h!r}")
