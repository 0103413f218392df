"""Parameter identification (the paper's Section 5.2, eqs. 41-45, Table 2) against a virtual robot.

The reference (:mod:`deltarod.models.reference`) plays the real robot: :func:`measure` records its actuator torques
along a trajectory (with the parameter set's friction and slide damping, optional Gaussian torque noise and
encoder quantisation), with or without the telescopic rod. :func:`identify` fits the model's inertial and
friction parameters to such measurements by linear least squares, in the paper's two steps (the Delta without
its rod, eqs. 41-43; then the rod, eqs. 44-45), and :func:`verify` predicts the torques of another trajectory
with the identified values (the paper's Figure 13).

**The parameters.** The model of :mod:`deltarod.models.paper_model` (with any of its switches) is linear in

==========  =========================================================================================
``I_u``     upper-arm inertia about the motor axis of eq. (36), ``I_m + m_a a²/3 + m_b a²`` (kg·m²)
``m_a``     upper-arm mass (kg): with ``I_u`` given, it acts through gravity only (``-a g/2 cos θ``)
``m_b``     mass of one parallelogram bar (kg), with its elbow inertia ``m_b a²`` counted in ``I_u``
``m_p``     platform mass (kg): only when the ``platform-mass`` switch is on (the paper has none)
``f_v``     viscous actuator friction (N·m·s/rad);  ``f_c`` Coulomb actuator friction (N·m)
``m_l1``    upper rod mass, ``m_l2`` lower rod mass (kg), ``c_d`` slide damping (N·s/m)
==========  =========================================================================================

so that ``tau = Y(q, dq, ddq) pi``. The identification is in the paper's basis: **I_u is identified** (as in
Table 2), and ``I_m = I_u - m_a a²/3 - m_b a²`` is derived from it for the parameter file. Column k of Y is the
model's torque with parameter k at 1 and the others at 0, taken from the model's own torque terms (each term is
linear in its bodies' masses), so the regressor is the model, whatever switches are on.

**Identifiability.** Parameters whose columns are linear combinations of others (e.g. ``m_a``, ``m_b`` and
``m_p`` with ``platform-mass`` on but ``exact-bars`` off: point masses at the elbow and at the platform cannot
be told apart) are found by QR with column pivoting of the column-normalised regressor; the independent ones
then identify *base parameters* (e.g. ``m_b + 0.333 m_p``), and the dependent ones keep the base set's values.
Standard deviations are ``sigma sqrt(diag((Y^T Y)^-1))`` with ``sigma² = |r|²/(n - rank)`` from the residual;
step 2's covariance adds the propagated uncertainty of step 1's estimates, and the covariance of all the estimates
(``Identification.cov``) keeps the two steps' cross block (step 2's estimates depend on step 1's).

The package's modules, one idea each: :mod:`~deltarod.analysis.identification.parameters` (the parameters and the
models), :mod:`~deltarod.analysis.identification.regressors`, :mod:`~deltarod.analysis.identification.fitting`,
:mod:`~deltarod.analysis.identification.measurements`, :mod:`~deltarod.analysis.identification.steps` (the
steps, the parameter set, the verification), :mod:`~deltarod.analysis.identification.chunked` (the same from
measurements read in chunks, too long to hold) and :mod:`~deltarod.analysis.identification.covariance` (the
estimates' covariance over the robot's parameter keys, as ``identification.json`` holds it). Their public names
are importable from the package too. The report
and its figures are written by :mod:`deltarod.reporting.identification`.
"""

from __future__ import annotations

from .fitting import BaseParameter, Fit, conditioning, least_squares
from .measurements import (
    MEASUREMENT_COLUMNS,
    Measurement,
    is_measurement_file,
    measure,
    platform_motion,
    quantize,
    read_measurement,
    virtual_robot,
    write_measurement,
)
from .parameters import (
    DELTA,
    DESCRIPTIONS,
    MODELS,
    PARAMETERS,
    ROD,
    UNITS,
    model_fix,
    model_label,
    parameter_names,
    parameter_values,
)
from .regressors import Regressor, eq45_K, regressor, rod_regressor_xi, xi_map
from .steps import Identification, Step, Verification, base_table, estimate_table, identify, to_params, verify

__all__ = [
    "BaseParameter",
    "DELTA",
    "DESCRIPTIONS",
    "Fit",
    "Identification",
    "MEASUREMENT_COLUMNS",
    "MODELS",
    "Measurement",
    "PARAMETERS",
    "ROD",
    "Regressor",
    "Step",
    "UNITS",
    "Verification",
    "base_table",
    "conditioning",
    "eq45_K",
    "estimate_table",
    "identify",
    "is_measurement_file",
    "least_squares",
    "measure",
    "model_fix",
    "model_label",
    "parameter_names",
    "parameter_values",
    "platform_motion",
    "quantize",
    "read_measurement",
    "regressor",
    "rod_regressor_xi",
    "to_params",
    "verify",
    "virtual_robot",
    "write_measurement",
    "xi_map",
]
