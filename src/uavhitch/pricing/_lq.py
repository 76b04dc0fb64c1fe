"""Scalar linear-quadratic solvers behind :mod:`uavhitch.pricing` (private).

The Stage I problem (paper eqs 4–5) is a scalar discounted linear-quadratic control
problem with the state ``W`` (expected response time), the input ``p`` (price),
``W(t+1) = W(t) + 1 - k p(t)`` with ``k = alpha / b`` and the stage cost
``W(t)**2 + k p(t)**2``. Every solver here works with the quadratic value function
``V_t(W) = Q_t W**2 + M_t W + S_t`` (paper eq 14) computed backwards:

* a *free* slot uses the first-order condition, i.e. the paper's eqs (6), (8), (9)
  and the constant ``S_t`` that the paper omits (ERRATA);
* a *fixed* slot (price held at a bound of the box ``[0, b]``) is a plain substitution.

:func:`solve_box` runs a primal-dual active-set method (a semismooth Newton method on
the optimality condition ``p = clip(G(p), 0, b)`` of ERRATA 1) in which every Newton
step is one backward Riccati sweep and one forward pass, so each iteration costs
``O(n)`` time and memory for ``n`` slots.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from uavhitch.errors import InfeasibleError

_log = logging.getLogger("uavhitch.pricing")

FREE = 0
AT_UPPER = 1
AT_LOWER = 2


@dataclass(frozen=True, eq=False)
class LqSolution:
    """A schedule of ``n`` decision slots followed by a quadratic terminal value."""

    prices: np.ndarray  # (n,) p(0..n-1)
    response_times: np.ndarray  # (n+1,) W(0..n)
    Q: np.ndarray  # (n+1,) value-function coefficients Q_0..Q_n
    M: np.ndarray  # (n+1,)
    S: np.ndarray  # (n+1,)
    gradient_target: np.ndarray  # (n,) G(s): the unclipped optimal price of ERRATA 1
    status: np.ndarray  # (n,) FREE / AT_UPPER / AT_LOWER
    iterations: int

    @property
    def cost(self) -> float:
        """Optimal discounted cost from ``W(0) = 0``: ``V_0(0) = S_0``."""
        return float(self.S[0])


def _sweep(
    k: float,
    b: float,
    rho: float,
    status: list[int],
    terminal: tuple[float, float, float],
) -> tuple[list[float], list[float], list[float], list[float], list[float], list[float]]:
    """Backward Riccati sweep for a given active set, then the forward pass.

    Returns ``(prices, W, Q, M, S, G)`` as lists.
    """
    n = len(status)
    Q = [0.0] * (n + 1)
    M = [0.0] * (n + 1)
    S = [0.0] * (n + 1)
    Q[n], M[n], S[n] = terminal
    gain_a = [0.0] * n  # p = gain_a + gain_b * (W + 1) on free slots
    gain_b = [0.0] * n
    for t in range(n - 1, -1, -1):
        q1, m1, s1 = Q[t + 1], M[t + 1], S[t + 1]
        st = status[t]
        if st == FREE:
            d = 1.0 + rho * k * q1
            Q[t] = 1.0 + rho * q1 / d
            M[t] = rho * (m1 + 2.0 * q1) / d
            S[t] = rho * s1 + rho * (q1 + m1) / d - k * rho * rho * m1 * m1 / (4.0 * d)
            gain_a[t] = rho * m1 / (2.0 * d)
            gain_b[t] = rho * q1 / d
        else:
            u = b if st == AT_UPPER else 0.0
            e = 1.0 - k * u
            Q[t] = 1.0 + rho * q1
            M[t] = rho * (2.0 * q1 * e + m1)
            S[t] = k * u * u + rho * (q1 * e * e + m1 * e + s1)
    prices = [0.0] * n
    W = [0.0] * (n + 1)
    for t in range(n):
        st = status[t]
        if st == FREE:
            p = gain_a[t] + gain_b[t] * (W[t] + 1.0)
        elif st == AT_UPPER:
            p = b
        else:
            p = 0.0
        prices[t] = p
        W[t + 1] = W[t] + 1.0 - k * p
    G = [0.0] * n
    if n:
        qn, mn, _ = terminal
        G[n - 1] = rho * (qn * W[n] + 0.5 * mn)
        for s in range(n - 2, -1, -1):
            G[s] = rho * (W[s + 1] + G[s + 1])
    return prices, W, Q, M, S, G


def solve_box(
    k: float,
    b: float,
    rho: float,
    n: int,
    *,
    terminal: tuple[float, float, float] = (1.0, 0.0, 0.0),
    box: bool = True,
    initial_status: list[int] | None = None,
    max_iter: int | None = None,
) -> LqSolution:
    """Exact optimum of the Stage I problem over ``n`` slots, optionally with the box.

    Minimises ``sum_{t<n} rho^t (W(t)^2 + k p(t)^2) + rho^n V_n(W(n))`` subject to eq (5),
    ``W(0) = 0`` and, if ``box``, ``0 <= p(t) <= b``; ``V_n`` is the quadratic
    ``terminal = (Q_n, M_n, S_n)``. With ``terminal = (1, 0, 0)`` this is the paper's
    problem (4) over slots ``0..n`` with ``p(n) = 0``.

    Parameters
    ----------
    k
        ``alpha / b``.
    b
        Upper end of the price box.
    rho
        Discount factor in (0, 1).
    n
        Number of decision slots.
    terminal
        ``(Q_n, M_n, S_n)`` of the terminal value ``V_n(W) = Q_n W^2 + M_n W + S_n``.
    box
        Enforce ``p in [0, b]``; without it the result is the closed form (eqs 6, 8, 9).
    initial_status
        Warm start of the active set (``FREE``/``AT_UPPER``/``AT_LOWER`` per slot).
    max_iter
        Iteration limit of the active-set method (default ``n + 20``).

    Returns
    -------
    LqSolution
        The optimal schedule. Optimality holds in the KKT sense
        ``p(s) = clip(G(s), 0, b)`` with ``G(s) = sum_{t>s} rho^(t-s) W(t)`` (ERRATA 1),
        which is sufficient because the problem is strictly convex.

    Raises
    ------
    InfeasibleError
        If the active-set method cycles or passes ``max_iter`` (never observed; raised
        rather than returning a schedule that is not proven optimal).
    """
    status = [FREE] * n if initial_status is None else list(initial_status)
    limit = n + 20 if max_iter is None else max_iter
    tol = 1e-12 * max(1.0, b)
    seen: set[tuple[int, ...]] = set()
    iterations = 0
    while True:
        iterations += 1
        prices, W, Q, M, S, G = _sweep(k, b, rho, status, terminal)
        if not box:
            break
        new = [FREE] * n
        for s in range(n):
            g = G[s]
            if g > b + tol or (status[s] == AT_UPPER and g >= b - tol):
                new[s] = AT_UPPER
            elif g < -tol or (status[s] == AT_LOWER and g <= tol):
                new[s] = AT_LOWER
        if new == status:
            break
        key = tuple(status)
        if key in seen or iterations >= limit:
            raise InfeasibleError(
                "box-constrained pricing: the active-set method did not converge "
                f"(n={n}, k={k!r}, b={b!r}, rho={rho!r})"
            )
        seen.add(key)
        status = new
    _log.debug("solve_box: n=%d, %d active-set iteration(s)", n, iterations)
    return LqSolution(
        prices=_frozen(prices),
        response_times=_frozen(W),
        Q=_frozen(Q),
        M=_frozen(M),
        S=_frozen(S),
        gradient_target=_frozen(G),
        status=_frozen(status, dtype=np.int8),
        iterations=iterations,
    )


def saturated_tail_value(alpha: float, b: float, rho: float) -> tuple[float, float, float]:
    """Value ``(Q, M, S)`` of holding ``p = b`` forever from the current slot.

    Then ``W`` grows by ``c = 1 - alpha`` per slot, and
    ``V(W) = sum_j rho^j ((W + c j)^2 + k b^2)`` with ``k b^2 = alpha b``.
    """
    c = 1.0 - alpha
    q = 1.0 / (1.0 - rho)
    m = 2.0 * c * rho / (1.0 - rho) ** 2
    s = c * c * rho * (1.0 + rho) / (1.0 - rho) ** 3 + alpha * b / (1.0 - rho)
    return q, m, s


def saturation_threshold(alpha: float, b: float, rho: float) -> float:
    """State ``w*`` from which ``p = b`` forever is optimal (infinite horizon).

    Under a saturated future ``G = W rho/(1-rho) + (1-alpha) rho/(1-rho)^2``, so the
    box binds from state ``W`` on iff ``W >= w* = b(1-rho)/rho - (1-alpha)/(1-rho)``.
    ``w* <= 0`` is ERRATA 1's condition ``(1-alpha) rho/(1-rho)^2 >= b``.
    """
    return b * (1.0 - rho) / rho - (1.0 - alpha) / (1.0 - rho)


def _frozen(values: list[float] | list[int], dtype: type = np.float64) -> np.ndarray:
    arr: np.ndarray = np.asarray(values, dtype=dtype)
    arr.setflags(write=False)
    return arr


def steady_qm(alpha: float, b: float, rho: float) -> tuple[float, float]:
    """Steady states ``Q`` (eq 16) and ``M`` (eq 17)."""
    r = b * (1.0 - rho) / (rho * alpha)
    q = 0.5 * ((1.0 - r) + math.sqrt((1.0 - r) ** 2 + 4.0 * b / (rho * alpha)))
    m = 2.0 * rho * q / (1.0 - rho + rho * q * alpha / b)
    return q, m
