r"""The terms of the tilt-to-length coupling model, shared by the instrument and the estimator.

The instrument (:mod:`tqpipe.physics.quadratic`) injects the second-order coupling
:math:`Q_{\eta\eta}\eta^2 + Q_{\varphi\varphi}\varphi^2 + Q_{\eta\varphi}\eta\varphi`, and the
estimator (:mod:`tqpipe.estimation.regressors`) fits the same three products of the measured
angles. Both take the terms from here, so the storage order is defined once.
"""

from __future__ import annotations

import numpy as np

#: the three second-order terms, in storage order: eta^2, phi^2, eta*phi
QUADRATIC_TERMS = ("eta_eta", "phi_phi", "eta_phi")


def quadratic_signals(eta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """The three second-order signals (..., 3, n) of angles (..., n): eta², phi², eta·phi."""
    return np.stack([eta * eta, phi * phi, eta * phi], axis=-2)
