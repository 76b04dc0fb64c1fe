"""Stage I for every interchange of a network at once (vectorised, cached per ``alpha``).

:class:`PricingParams` holds the parameters shared by all interchanges;
:func:`waiting_time_seconds` gives ``W_i`` (what Layer 1 and Layer 2 use),
:func:`expected_payment_per_hitch` the expected price per ride and
:func:`alpha_from_flow` the per-slot probability from a vehicle flow (ERRATA 4).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from uavhitch import _libm
from uavhitch.errors import InvalidInputError
from uavhitch.pricing._checks import _check_b, _check_float, _check_horizon, _check_rho
from uavhitch.pricing.box import _infinite_schedule
from uavhitch.pricing.waiting import _payment_from_prices, _wait_from_prices
from uavhitch.types import WaitModel

_WAIT_MODELS = ("expected_wait", "paper_steady")


@dataclass(frozen=True)
class PricingParams:
    """Stage I parameters shared by every interchange of a network.

    Attributes
    ----------
    b
        Private costs are uniform on ``[0, b]``, ``b > 0``.
    rho
        Discount factor in (0, 1).
    horizon
        ``Tw`` slots for finite-horizon quantities, ``>= 0``.
    slot_seconds
        Length of one slot in seconds, ``> 0``.
    wait_model
        ``"expected_wait"``: ``E[N]`` under the box-constrained infinite-horizon
        schedule (ERRATA 3; default). ``"paper_steady"``: the paper's steady ``W̄`` of
        eq (23), ``b (1 - rho) / (alpha rho)``, for reproduction only.
    """

    b: float = 2.0
    rho: float = 0.9
    horizon: int = 100
    slot_seconds: float = 30.0
    wait_model: WaitModel = "expected_wait"

    def __post_init__(self) -> None:
        object.__setattr__(self, "b", _check_b(self.b))
        object.__setattr__(self, "rho", _check_rho(self.rho))
        object.__setattr__(self, "horizon", _check_horizon(self.horizon))
        s = _check_float("slot_seconds", self.slot_seconds)
        if s <= 0.0:
            raise InvalidInputError(f"slot_seconds must be > 0, got {s!r}")
        if s > 3600.0:
            # waits of many slots would swamp the flight and ride times of a plan in
            # floating point; an hour per slot is far beyond any real pricing period
            raise InvalidInputError(f"slot_seconds must be <= 3600 (one hour), got {s!r}")
        object.__setattr__(self, "slot_seconds", s)
        if self.wait_model not in _WAIT_MODELS:
            raise InvalidInputError(
                f"wait_model must be one of {', '.join(_WAIT_MODELS)}, got {self.wait_model!r}"
            )

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> PricingParams:
        """Build from a mapping (e.g. a TOML table); unknown keys are an error."""
        known = {"b", "rho", "horizon", "slot_seconds", "wait_model"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InvalidInputError(f"unknown pricing parameter(s): {', '.join(unknown)}")
        return cls(**dict(data))


def _alpha_array(alpha: ArrayLike) -> np.ndarray:
    try:
        arr = np.asarray(alpha, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"alpha must be numeric: {exc}") from None
    bad = ~(np.isfinite(arr) & (arr > 0.0) & (arr <= 1.0))
    if np.any(bad):
        first = arr[bad].ravel()[0]
        raise InvalidInputError(
            f"alpha must be in (0, 1]; {int(bad.sum())} value(s) are not, e.g. {first!r}"
        )
    return arr


@functools.lru_cache(maxsize=65536)
def _infinite_stats(alpha: float, b: float, rho: float) -> tuple[float, float]:
    prices = np.asarray(_infinite_schedule(alpha, b, rho).prices)
    return (
        _wait_from_prices(prices, alpha, b, infinite=True),
        _payment_from_prices(prices, alpha, b, infinite=True),
    )


def _per_alpha(alpha: ArrayLike, params: PricingParams, which: int) -> np.ndarray:
    arr = _alpha_array(alpha)
    b, rho = params.b, params.rho
    # Box binds in every slot (ERRATA 1): N is geometric, payment b.
    geometric = (1.0 - arr) * rho / (1.0 - rho) ** 2 >= b
    out = np.where(geometric, (1.0 - arr) / arr, 0.0) if which == 0 else np.full(arr.shape, b)
    rest = ~geometric
    if np.any(rest):
        uniq, inv = np.unique(arr[rest], return_inverse=True)
        vals = np.array([_infinite_stats(float(a), b, rho)[which] for a in uniq])
        out = np.array(out, dtype=np.float64)
        out[rest] = vals[inv]
    return np.asarray(out, dtype=np.float64)


def waiting_time_seconds(alpha: ArrayLike, params: PricingParams) -> np.ndarray:
    """Waiting time ``W_i`` in seconds at interchanges with traffic ``alpha`` (vectorised).

    ``wait_model="expected_wait"``: ``E[N] * slot_seconds`` with ``E[N]`` the expected
    number of failed slots before the accepting one under the box-constrained
    infinite-horizon schedule (:func:`expected_wait_slots` with ``horizon=None``; the
    accepting slot is not counted). ``"paper_steady"``: eq (23),
    ``b (1 - rho) / (alpha rho) * slot_seconds`` (meaningless for ``alpha < 1``, ERRATA
    2; reproduction only). Results are cached per distinct ``alpha``.

    Parameters
    ----------
    alpha
        Array (any shape) of per-slot probabilities in (0, 1].
    params
        The pricing parameters.

    Returns
    -------
    numpy.ndarray
        float64, the shape of ``alpha``.
    """
    if params.wait_model == "paper_steady":
        arr = _alpha_array(alpha)
        return params.b * (1.0 - params.rho) / (arr * params.rho) * params.slot_seconds
    return _per_alpha(alpha, params, 0) * params.slot_seconds


def expected_payment_per_hitch(alpha: ArrayLike, params: PricingParams) -> np.ndarray:
    """Expected price paid per hitch at interchanges with traffic ``alpha`` (vectorised).

    Under the box-constrained infinite-horizon schedule (whatever ``wait_model``: it
    is the only schedule that can be charged for ``alpha < 1``); see
    :func:`expected_payment`. Cached per distinct ``alpha``.

    Parameters
    ----------
    alpha
        Array of per-slot probabilities in (0, 1].
    params
        The pricing parameters.

    Returns
    -------
    numpy.ndarray
        float64, the shape of ``alpha``; values in ``[0, b]``.
    """
    return _per_alpha(alpha, params, 1)


def alpha_from_flow(
    vehicles_per_hour: ArrayLike, *, share: float = 1.0, slot_seconds: float
) -> np.ndarray:
    """Per-slot probability that a suitable vehicle passes, from a vehicle flow (ERRATA 4).

    Suitable vehicles arrive as a Poisson process of rate
    ``lambda = share * vehicles_per_hour / 3600`` per second, so at least one passes in
    a slot of ``slot_seconds`` with probability ``1 - exp(-lambda * slot_seconds)``.

    Parameters
    ----------
    vehicles_per_hour
        Flows past the interchanges (any shape), finite and >= 0.
    share
        Fraction of vehicles willing (and able) to carry a UAV, in (0, 1].
    slot_seconds
        Slot length in seconds, > 0.

    Returns
    -------
    numpy.ndarray
        float64 in ``[0, 1)``; 0 where the flow is 0 (such an interchange has no
        waiting time and must not be used for rides).

    Examples
    --------
    >>> float(alpha_from_flow(120.0, slot_seconds=30.0).round(6))
    0.632121
    """
    try:
        flow = np.asarray(vehicles_per_hour, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"vehicles_per_hour must be numeric: {exc}") from None
    if np.any(~np.isfinite(flow) | (flow < 0.0)):
        raise InvalidInputError("vehicles_per_hour must be finite and >= 0")
    sh = _check_float("share", share)
    if not 0.0 < sh <= 1.0:
        raise InvalidInputError(f"share must be in (0, 1], got {sh!r}")
    dt = _check_float("slot_seconds", slot_seconds)
    if dt <= 0.0:
        raise InvalidInputError(f"slot_seconds must be > 0, got {dt!r}")
    return -_libm.expm1(-sh * flow * dt / 3600.0)  # the same bits on every CPU
