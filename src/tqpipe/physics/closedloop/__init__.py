"""Closed-loop drag-free and pointing control: correlated pointing jitter (docs/assumptions.md).

Per satellite a linear, small-angle rigid-body model sampled at ``fs`` (zero-order hold):

* satellite roll θ_S, pitch η_S, yaw φ_S (paper sign: the attitude of S relative to S*, so
  that ``eq:jitter2DWS`` reads φ^DWS = φ_S − Δψ) with inertia ``inertia_sc``;
* one MOSA degree μ: ``single`` mode μ = Δψ1 (left MOSA rotates, right MOSA locked, the
  motor's reaction acts on the satellite yaw); ``symmetric`` mode μ = q = Δψ1 = −Δψ2 (one
  differential degree, inertia 2·J_m, internal to the satellite, decoupled from the yaw).

The mode constraint is mechanical. With the physical coordinates (Φ, α1, α2) = (satellite
yaw, left and right MOSA angle relative to the satellite) the mass matrix is
``M = [[J_z, J_m, J_m], [J_m, J_m, 0], [J_m, 0, J_m]]`` (J_z the whole satellite, MOSAs
included); the free deviations ζ = (φ_S, μ) enter as Q = Q_ref(t) + E ζ and obey
``EᵀME ζ'' = Eᵀ(F − M Q_ref'')``. The reference Q_ref carries the breathing-driven set-points
(single: the rotating MOSA follows the full breathing angle and the satellite yaw follows
the locked MOSA's beam; symmetric: each MOSA half of it) and the optional modulation.

Measurement: the four DWS angles from ``eq:jitter2DWS`` with the actual opening angles
(set-points) plus sensing noise (white; optionally a 1/f part and a non-ideal response of the
primary readout: gain error, pitch–yaw cross-talk, cubic term, :mod:`.readout`, all off by
default); attitude determination ``eq:singleTransform`` /
``eq:symTransform``; one PID-with-lead controller per channel, Tustin-discretised, with
``computation_delay`` samples of delay. The closed loop is built with python-control
(:func:`closed_loop`, :mod:`.control`) for margins, spectral radius, analytic spectra and the scipy
reference; the long run uses a numba kernel of the same matrices (:func:`simulate_satellite`,
:mod:`.kernel`),
which also handles the slowly time-varying DWS kinematics.

Modulation (``modulation=True``): a sinusoid of ``modulation.amplitude`` at
``modulation.frequency`` is added to each of the six MOSA yaw set-points (distinct phases,
quadrature within a satellite). It is executed as a commanded (feed-forward) motion of each
MOSA: the MOSA motor/fine actuator realises it exactly, its reaction torque on the satellite
yaw is a disturbance for the yaw loop, and the feedback loops compare the DWS readouts with
the commanded set-point, so they do not fight it. The modulation therefore appears in
``mosa_yaw`` and in the true and measured DWS yaws of all six MOSAs, whatever the mode.

Modules: :mod:`.mechanics` (mass matrices, DWS kinematics), :mod:`.control` (controllers,
plant, loop margins, predicted ASDs), :mod:`.kernel` (numba simulator), :mod:`.setpoints`
(references, modulation), :mod:`.readout` (the DWS readout beyond white noise),
:mod:`.simulate` (the jitter products). Every function takes the
validated ``closed_loop`` config section; its defaults live in the configuration schema only.
"""

from ._checks import AXES, LOOPS, MODES, check_section
from .control import (LOCAL_OUTPUTS, build_controllers, build_plant, closed_loop, controller_gain, controller_tf, frequency_response, input_asds, loop_margins, loop_transfer, predicted_asd, spectral_radius)
from .kernel import simulate_satellite
from .mechanics import attitude_matrix, dws_matrix, effective_inertias, mass_matrices
from .setpoints import band_correlation, modulation_signal, setpoints
from .simulate import noise_only_jitter, noise_only_seed, simulate_jitter

__all__ = [
    "AXES", "LOCAL_OUTPUTS", "LOOPS", "MODES", "attitude_matrix", "band_correlation", "build_controllers",
    "build_plant", "check_section", "closed_loop", "controller_gain", "controller_tf", "dws_matrix",
    "effective_inertias", "frequency_response", "input_asds", "loop_margins", "loop_transfer", "mass_matrices",
    "modulation_signal", "noise_only_jitter", "noise_only_seed", "predicted_asd", "setpoints", "simulate_jitter",
    "simulate_satellite", "spectral_radius",
]
