"""Master algorithms: one macro-step loop (`run.py`), four ways to take a step.

Each algorithm is a Strategy in a module of its own (`fixed.py`,
`gauss_seidel.py`, `adaptive.py`, `ecco.py`) that declares its name and
aliases, its defaults, and whether it needs FMU state, power bonds or a
variable step; `registry.py` lists them. Adding an algorithm is one module
and one line there. `settings.py` holds AlgorithmSettings, `bus.py` the
signal bus.

Algorithms (``AlgorithmSettings.name``):

``fixed`` (alias ``jacobi``)
    Fixed step, Jacobi: every unit steps from t to t+h with the inputs held at
    their values at t (zero-order hold); then the outputs are propagated.
``gauss-seidel`` (alias ``gs``)
    Fixed step; units stepped in ``System.step_order``, each one getting the
    freshest outputs of the units stepped before it.
``adaptive``
    Variable step with rollback (in the manner of OMSimulator's ``oms_mav``):
    save every unit's state, step all units (Jacobi), estimate the error from
    the coupling signals, reject (restore states, retry smaller) or accept and
    pick the next step with a PI controller.  Error estimators
    (``error_estimator``):

    * ``"zoh"`` (default): zero-order-hold defect per connection,
      ``e_i = |u_held_i - u_new_i| / (atol + rtol*|u_new_i|)`` with ``u`` the
      value the target input receives (after factor/offset): how far the
      held input is from the source's new output.  It scales like h (order
      q = 1).
    * ``"richardson"``: step doubling, one step of H against two of H/2 from
      the same saved state, ``e_i = |u_H - u_H/2| / (atol + rtol*|u_H/2|)``;
      the two half steps are kept.  Local error of the first-order coupling
      scales like H**2 (q = 2).  Costs three unit steps per macro step.
    * ``"extrapolated"``: for units that extrapolate their inputs linearly
      from the last two communication points (this project's vehicles,
      parameter ``input_extrapolation``): ``e_i = |u_pred_i - u_new_i| /
      (atol + rtol*|u_new_i|)`` with ``u_pred = u_held + (u_held - u_prev)
      h / (t - t_prev)``, the value the receiver assumed at the step's end.
      It scales like h**2 (q = 2); the first step (no history) uses "zoh".

    ``error_norm``: ``"max"`` (default, max_i e_i, as OMSimulator) or ``"rms"``
    (sqrt(mean e_i**2)).  A step is accepted when the norm is <= 1.  At
    ``h_min`` a step is accepted anyway and counted in ``forced_accepts``.
    A unit that discards a step (fmi2Discard without asking to terminate) is
    treated as a rejection (restore, retry with h/4).
``ecco``
    Energy-conservation-based co-simulation (libcosim ECCO, Sadjina et al.
    2017): Jacobi steps, no rollback; for every power bond the power residual
    ``dP = |P_a - P_b|`` with ``P_a = F_a . v_a`` (each side's input held over
    the step times its new output); ``eps = sqrt(mean_b (dP_b*h / (atol +
    rtol*max(|P_a|,|P_b|)*h))**2)`` (RMS over bonds); PI control of the next
    step (k_I = 0.15, k_P = 0.2, safety 0.99, rates [0.2, 1.5] by default).
    Use atol > 0: with a purely relative tolerance the step collapses to
    h_min wherever the bond power crosses zero.

Outputs at a communication point are propagated unit by unit in
``step_order``: a unit with direct feedthrough gets its inputs set before its
outputs are read, so with the feedthrough unit last (the tow-ball link, or
mass 2 of the oscillator) one pass gives consistent signals.

Output grid: ``start_time + k*output_interval`` (k = 0, 1, ...) up to
``stop_time``; ``stop_time`` is appended when it is not on the grid.  A
fixed-step algorithm shortens the step that would pass an output time so
that it lands on it exactly (for a fixed step that divides the output
interval this changes nothing).  A variable-step algorithm is not held to
the grid: its steps follow its error control alone (up to ``h_max``, which
is the output interval when no limit is set), it
lands on ``stop_time`` (the last two steps split evenly to avoid a sliver),
and the rows between two accepted communication points are interpolated
linearly (non-Real signals keep the earlier point's value).  Holding it to
a 10 ms grid made the default adaptive run take 1070 steps of at most 10 ms
where its error control asks for 20 ms (benchmarks/bench_run.py).

A unit that asks to terminate, discards (except in ``adaptive``) or fails
ends the run cleanly: the result holds the rows up to the last accepted time
(plus one row at that time if it is not an output time; recorded variables
that are neither outputs nor connected inputs are NaN in that row),
``completed`` is False and ``end_reason`` says who stopped when and why.
"""
from __future__ import annotations

from .adaptive import ERROR_ESTIMATORS
from .registry import ALGORITHMS, STRATEGIES
from .run import CosimResult, output_grid, run_cosimulation
from .settings import AlgorithmSettings

__all__ = ["AlgorithmSettings", "CosimResult", "run_cosimulation", "output_grid", "ALGORITHMS",
           "ERROR_ESTIMATORS", "STRATEGIES"]
