r"""The estimators tqpipe runs, as one table: what each fits with and what it needs.

The config checks (``estimation.estimators``, ``estimation.subtract_with``,
``sweep.estimators``), the channel study, the DAG (which estimates read the noise-only jitter
product), the job memory model and the figures all read :data:`REGISTRY`; none of them names
an estimator. Adding one is one :class:`Estimator` entry here and its fit in its own module
(a time-domain fit has the signature of :func:`tqpipe.estimation.linear.least_squares_matrix`:
it turns the shared SVD of the scaled design into :math:`\hat\theta = M^\top y` with
:math:`M^\top = B\,X`, so the sandwich covariance, the rotation combinations and the
subtraction serve it unchanged).

``fd`` is the frequency-domain GLS of all rotations at once (:func:`tqpipe.estimation.fd_estimate`);
the channel study fits it once per channel, not per band, so it has no time-domain fit here.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from .linear import MatrixFit, corrected_matrix, instrumental_matrix, least_squares_matrix

log = logging.getLogger(__name__)


def _never(estimation: Mapping[str, Any]) -> bool:
    return False


def _always(estimation: Mapping[str, Any]) -> bool:
    return True


def _fd_eiv(estimation: Mapping[str, Any]) -> bool:
    return bool(estimation["fd"]["eiv_correction"])


@dataclass(frozen=True)
class Estimator:
    """One estimator of the 48 (or 84) TTL parameters."""

    name: str
    #: time-domain fit of :func:`tqpipe.estimation.linear_estimate`; None: the frequency-domain fd
    fit: Callable[..., MatrixFit] | None
    #: what the time-domain fit takes beyond y and the regressors: ``noise_gram`` (E[AᵀE] from
    #: the noise-only loop simulation) or ``instruments`` (regressors of the redundant DWS readout)
    inputs: tuple[str, ...] = ()
    #: whether it reads the noise-only jitter product, given the ``estimation`` section
    needs_noise_only: Callable[[Mapping[str, Any]], bool] = _never
    #: whether M's basis is the regressors themselves (the Fisher matrix of its own fit is then
    #: the bound of its band; iv's basis is the instruments, fd has no M)
    regressor_basis: bool = True
    #: whether it supports ``estimation.model: quadratic`` (a noise-only Gram lacks the signal
    #: the quadratic regressors' errors 2ηe + e² depend on)
    quadratic: bool = False
    #: peak memory it adds to an estimate job, MB per sample of the run (measured)
    memory_mb_per_sample: float = 0.0


REGISTRY: dict[str, Estimator] = {e.name: e for e in (
    Estimator("ls", least_squares_matrix, quadratic=True),
    Estimator("corrected", corrected_matrix, inputs=("noise_gram",), needs_noise_only=_always),
    Estimator("iv", instrumental_matrix, inputs=("instruments",), regressor_basis=False, quadratic=True),
    # fd's full-length transforms and the Cramér–Rao bound series: measured peak 2.4 GB at 6 h and
    # 8.4 GB at 1 day with ls, corrected, iv and fd against 3.6 GB at 1 day without fd
    Estimator("fd", None, needs_noise_only=_fd_eiv, regressor_basis=False, memory_mb_per_sample=1.1e-2),
)}

#: every estimator, in the table's order (the order of figures and products)
ESTIMATORS = tuple(REGISTRY)
#: the time-domain estimators of :func:`tqpipe.estimation.linear_estimate`
METHODS = tuple(name for name, e in REGISTRY.items() if e.fit is not None)
#: the estimators that support ``estimation.model: quadratic``
QUADRATIC_ESTIMATORS = tuple(name for name, e in REGISTRY.items() if e.quadratic)


def estimator(name: str, key: str = "estimator") -> Estimator:
    """The table entry of ``name``; an unknown name is an error naming ``key`` and the known ones."""
    if name not in REGISTRY:
        raise ValueError(f"{key}: {name!r} is not an estimator; known: {', '.join(ESTIMATORS)}")
    return REGISTRY[name]


def time_domain(name: str) -> Estimator:
    """The entry of a time-domain estimator (one with a fit of its own)."""
    entry = REGISTRY.get(name)
    if entry is None or entry.fit is None:
        raise ValueError(f"method must be one of {METHODS}, got {name!r}")
    return entry


def needs_noise_only(estimation: Mapping[str, Any]) -> bool:
    """Whether the estimates of this ``estimation`` section read the noise-only jitter product."""
    return any(estimator(m).needs_noise_only(estimation) for m in estimation["estimators"])


def memory_mb_per_sample(estimators: list[str] | tuple[str, ...]) -> float:
    """What the configured estimators add to an estimate job's memory, MB per sample."""
    return sum(estimator(m).memory_mb_per_sample for m in estimators)
