"""The co-simulation run: initialise the units, march the macro steps to the output grid, report."""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Callable, Iterable

import numpy as np

from ..system import System, numeric_outputs
from ..units import MasterError, StepStatus, UnitFailure
from .base import REJECT, Strategy
from .bus import SignalBus, StepFailure
from .registry import STRATEGIES
from .settings import AlgorithmSettings

@dataclass
class CosimResult:
    """Results on the output grid.

    ``values[i, j]`` is variable ``names[j]`` ("unit.variable") at ``time[i]``.
    """

    time: np.ndarray
    values: np.ndarray
    names: list[str]
    stats: dict
    end_reason: str
    completed: bool
    step_sizes: np.ndarray = field(default_factory=lambda: np.zeros(0))
    unit_failed: bool = False      # ended by a unit's fmi2Error/fmi2Fatal (not a discard, not a stop it asked for)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.values[:, self.names.index(name)]
        except ValueError:
            raise KeyError(f"'{name}' was not recorded (recorded: {', '.join(self.names)})") from None

    def column(self, name: str) -> np.ndarray:
        return self[name]


MAX_RESULT_ROWS = 5_000_000        # rows of the in-memory result table
MAX_RESULT_VALUES = 150_000_000    # its values, times and signals (1.2 GB of float64)


def output_grid(start_time: float, stop_time: float, output_interval: float) -> np.ndarray:
    """start + k*interval for k = 0.. while <= stop (within 1e-9 intervals), plus stop."""
    span = stop_time - start_time
    n = int(math.floor(span / output_interval + 1e-9))
    times = start_time + output_interval * np.arange(n + 1, dtype=float)
    if stop_time - times[-1] > 1e-9 * output_interval:
        times = np.append(times, stop_time)
    else:
        times[-1] = stop_time
    return times


def check_time_args(start_time, stop_time, output_interval):
    """ValueError naming the problem with a run's times (also what the result table would hold)."""
    for name, v in (("start_time", start_time), ("stop_time", stop_time),
                    ("output_interval", output_interval)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{name} must be a finite number (got {v!r})")
    if stop_time <= start_time:
        raise ValueError(f"stop_time (={stop_time}) must be greater than start_time (={start_time})")
    if output_interval <= 0:
        raise ValueError(f"output_interval must be > 0 (got {output_interval})")
    rows = (stop_time - start_time) / output_interval
    if rows > MAX_RESULT_ROWS:       # the result table is held in memory: refuse before it is allocated
        raise ValueError(f"stop_time {stop_time:g} s with results every {output_interval:g} s is {rows:.3g} "
                         f"result rows, more than {MAX_RESULT_ROWS:,}: give a longer output_interval")


def _system_outputs_recorded(system: System, recorded):
    """`recorded` with each of the system's own outputs ("System.connector", System.outputs) replaced
    by the component output it is computed from; those outputs, in the order asked; and the component
    outputs recorded only for them (left out of the result)."""
    if recorded is None or not system.outputs:
        return recorded, [], set()
    items = list(recorded)
    derived = [system.outputs[i] for i in items if isinstance(i, str) and i in system.outputs]
    asked = {i if isinstance(i, str) else f"{i[0]}.{i[1]}" for i in items}
    others = [i for i in items if not (isinstance(i, str) and i in system.outputs)]
    helpers = {o.source for o in derived} - asked
    return others + sorted(helpers), list(dict.fromkeys(derived)), helpers


def _normalise_recorded(system: System, recorded) -> list[tuple[str, str]]:
    if recorded is None:
        return numeric_outputs({n: system.units[n] for n in system.step_order})
    out = []
    for item in recorded:
        if isinstance(item, str):
            if "." not in item:
                raise MasterError(f"recorded variable {item!r}: expected 'unit.variable' or (unit, variable)")
            un, var = item.split(".", 1)
        else:
            un, var = item
        if un not in system.units:
            raise MasterError(f"recorded variable '{un}.{var}': no unit named '{un}' in the system "
                              f"(units: {', '.join(system.units)})")
        system.units[un].variable(var)  # raises UnknownVariableError naming unit and variable
        out.append((un, var))
    return out


def run_cosimulation(system: System, algorithm: AlgorithmSettings | str | None = None,
                     start_time: float = 0.0, stop_time: float = 1.0,
                     output_interval: float = 0.01,
                     recorded: Iterable[tuple[str, str] | str] | None = None,
                     progress: Callable[[float, float], object] | None = None, *,
                     init_hook: Callable[[System], None] | None = None,
                     tolerance: float | None = None) -> CosimResult:
    """Initialise the units of ``system`` and run them from start to stop time.

    ``recorded``: (unit, variable) pairs or "unit.variable" strings (default:
    every numeric output), and the system's own outputs by their names ("System.connector",
    ``System.outputs``), whose columns come after the others, in the order asked.
    ``progress(t, stop_time)`` is called at every output time; returning ``False`` stops the run
    cleanly.  ``init_hook(system)`` runs in initialization mode, before initial values are propagated along
    the connections (set initial inputs / start values there).
    ``tolerance`` is passed to fmi2SetupExperiment.

    The units are terminated at the end (also on errors) but not freed; call
    ``system.close()`` for that.  Units must be fresh (instantiated, never
    initialised).
    """
    if algorithm is None:
        algorithm = AlgorithmSettings()
    elif isinstance(algorithm, str):
        algorithm = AlgorithmSettings(name=algorithm)
    s = algorithm.resolved()
    check_time_args(start_time, stop_time, output_interval)
    system.validate()
    recorded, derived, helpers = _system_outputs_recorded(system, recorded)
    rec = _normalise_recorded(system, recorded)
    values = (int((stop_time - start_time) / output_interval) + 2) * (len(rec) + 1)
    if values > MAX_RESULT_VALUES:
        raise ValueError(f"{len(rec)} recorded signals every {output_interval:g} s for {stop_time - start_time:g} s "
                         f"are {values:.3g} result values, more than {MAX_RESULT_VALUES:,}: record fewer "
                         f"signals or give a longer output_interval")
    strategy = STRATEGIES[s.name]
    if not strategy.variable_step and s.step > output_interval * (1.0 + 1e-9):
        raise ValueError(f"a fixed step of {s.step:g} s is longer than the output interval {output_interval:g} s: "
                         f"a fixed step lands on every output time (give an output interval of at least the step)")
    if strategy.variable_step and not math.isfinite(s.h_max):
        # without a stated limit the output interval bounds a variable step (it is not held to the
        # output grid, so nothing else would keep it within the coupling's stability)
        h_max = float(output_interval)
        s = replace(s, h_max=h_max, step=min(s.step, h_max), h_min=min(s.h_min, h_max))
    _check_capabilities(system, strategy)
    bonds = system.power_bonds if strategy.needs_power_bonds else []

    wall0 = time.perf_counter()
    bus = SignalBus(system, rec, bonds)
    t0 = float(start_time)
    t_stop = float(stop_time)
    grid = output_grid(t0, t_stop, float(output_interval))
    n_out = len(grid)
    names = [f"{u}.{v}" for u, v in rec]
    values = np.full((n_out + 1, len(rec)), np.nan)
    times = np.full(n_out + 1, np.nan)
    step0 = {n: (system.units[n].step_time, system.units[n].step_calls) for n in bus.order}

    strat = strategy(bus, s, t0, system)

    run = _Marching(t=t0)
    end_reason = "stop time reached"
    completed = True
    unit_failed = False
    try:
        _initialise(system, bus, s, t0, t_stop, tolerance, init_hook)
        _march(run, strat, bus, grid, values, times, s, float(output_interval), progress, t_stop,
               _held_columns(system, rec))
    except StepFailure as f:
        end_reason = f.reason()
        completed = False
        unit_failed = f.status in (StepStatus.ERROR, StepStatus.FATAL)
        run.n_rows += _final_row(bus, values, times, run.n_rows, run.t, from_saved=True)
    except UnitFailure as f:
        if run.n_rows == 0:
            raise
        end_reason = f"{f} (at t={run.t:.6g} s)"
        completed = False
        unit_failed = True
        run.n_rows += _final_row(bus, values, times, run.n_rows, run.t, from_saved=True)
    except _Stop as stop:
        end_reason = str(stop)
        completed = False
        unit_failed = stop.unit_failed
        run.n_rows += _final_row(bus, values, times, run.n_rows, run.t, from_saved=False)
    finally:
        try:
            strat.finish()
        finally:
            for n in bus.order:
                try:
                    system.units[n].terminate()
                except Exception:
                    pass
    wall = time.perf_counter() - wall0

    steps = np.array(run.hist)
    stats = _statistics(system, bus, s, strat, steps, step0, run.t, run.n_rows, wall)
    n_rows = run.n_rows
    table, names = values[:n_rows].copy(), list(names)
    if derived:         # the system's own outputs, from the component outputs they lead from
        extra = [o.factor * table[:, names.index(o.source)] + o.offset for o in derived]
        keep = [j for j, n in enumerate(names) if n not in helpers]
        table = np.column_stack([table[:, keep]] + extra)
        names = [names[j] for j in keep] + [o.name for o in derived]
    return CosimResult(time=times[:n_rows].copy(), values=table, names=names,
                       stats=stats, end_reason=end_reason, completed=completed, step_sizes=steps,
                       unit_failed=unit_failed)


class _Stop(Exception):
    """The run ends before the stop time without a unit's error status; `unit_failed`: a unit's
    output turned NaN (its model failed, though its FMI call said OK)."""

    def __init__(self, message: str, unit_failed: bool = False):
        super().__init__(message)
        self.unit_failed = unit_failed


@dataclass
class _Marching:
    """Where a run is: the last accepted time, the output rows written, the accepted steps."""
    t: float
    n_rows: int = 0
    hist: list = field(default_factory=list)


def _march(run: _Marching, strat: Strategy, bus: SignalBus, grid: np.ndarray, values: np.ndarray,
           times: np.ndarray, s: AlgorithmSettings, output_interval: float,
           progress: Callable[[float, float], object] | None, t_stop: float,
           held_columns: np.ndarray | None = None) -> None:
    """The first output row, then macro steps until the last output time (rows as they land).

    A fixed step lands on every output time. A variable step goes its own way (to the stop
    time) and the rows between two accepted communication points are interpolated linearly
    (`held_columns`: discrete signals, which keep their value until the next point)."""
    B, rec_idx = bus.B, bus.rec_idx
    t0 = run.t
    for u in bus.units_with_extras:
        u.get_extras()
    np.take(B, rec_idx, out=values[0])
    times[0] = t0
    run.n_rows = 1
    if progress is not None and progress(t0, t_stop) is False:
        raise _Stop(f"stopped by the progress callback at t={t0:.6g} s")
    eps = 1e-9 * min(output_interval, s.step)
    max_steps = s.max_steps
    attempts = 0
    k = 1
    n_out = len(grid)
    variable = strat.variable_step
    t = t0
    exchanged = bus.exchanged_outputs      # the outputs other units read: a NaN there spreads to all
    outputs, zeros = np.empty(len(exchanged)), np.zeros(len(exchanged))
    row_prev = values[0].copy()
    row_new = np.empty_like(row_prev)
    while k < n_out:
        t_out = t_stop if variable else grid[k]
        h_nom, t_nom = strat.proposal(t)
        r = t_out - t
        if t_nom >= t_out - eps:
            # land exactly on the output (variable step: stop) time; keep the nominal step if it does
            h = h_nom if abs(t_nom - t_out) <= eps else r
            t_new = t_out
            lands = True
        elif variable and h_nom > 0.5 * r:
            h = 0.5 * r            # split the rest evenly rather than leave a sliver
            t_new = t + h
            lands = False
        else:
            h = h_nom
            t_new = t_nom
            lands = False
        attempts += 1
        if max_steps is not None and attempts > max_steps:
            raise _Stop(f"step limit (max_steps={max_steps}) reached at t={t:.6g} s")
        if strat.step(t, h, h < h_nom) == REJECT:
            continue
        strat.reached(t_new, eps)
        run.hist.append(h)
        np.take(B, exchanged, out=outputs)
        if math.isnan(outputs @ zeros):       # (0 x inf is NaN too: one test, no array made)
            run.t = t_new           # the row at t_new shows it
            raise _Stop(_not_finite(bus, outputs, t_new), unit_failed=True)
        t_prev, t = t, t_new
        if not (lands or variable):
            run.t = t
            continue
        for u in bus.units_with_extras:
            u.get_extras()
        run.t = t        # after the extras: a unit failing to give them leaves the last point at t_prev
        np.take(B, rec_idx, out=row_new)
        while k < n_out and grid[k] <= t + eps:
            row = values[run.n_rows]
            if abs(grid[k] - t) <= eps:
                row[:] = row_new
            else:
                w = (grid[k] - t_prev) / (t - t_prev)
                np.subtract(row_new, row_prev, out=row)
                row *= w
                row += row_prev
                if held_columns is not None:
                    row[held_columns] = row_prev[held_columns]
            times[run.n_rows] = grid[k]
            run.n_rows += 1
            k += 1
            if progress is not None and progress(grid[k - 1], t_stop) is False:
                run.t = grid[k - 1]     # the result ends at the row the callback stopped at
                raise _Stop(f"stopped by the progress callback at t={grid[k - 1]:.6g} s")
        row_prev, row_new = row_new, row_prev


def _not_finite(bus: SignalBus, outputs: np.ndarray, t: float) -> str:
    """Why a run stops where a unit's output turned NaN or infinite: the first such output, named."""
    j = int(bus.exchanged_outputs[np.flatnonzero(~np.isfinite(outputs))[0]])
    unit, var = next((un, v) for (kind, un, v), i in bus.index.items() if kind == "y" and i == j)
    return (f"unit '{unit}' failed: its output '{var}' is {bus.B[j]} at t={t:.6g} s (the FMU's model "
            f"diverged or the step is too long for it; the run stopped there)")


def _held_columns(system: System, rec: list[tuple[str, str]]) -> np.ndarray | None:
    """Indices of the recorded signals that are not Real (held, never interpolated), or None."""
    held = [j for j, (un, var) in enumerate(rec) if system.units[un].variable(var).type != "Real"]
    return np.array(held, dtype=np.intp) if held else None


def _final_row(bus: SignalBus, values, times, n_rows: int, t: float, from_saved: bool) -> int:
    """Add a row at the last accepted time t if the last row is earlier; return rows added."""
    if n_rows == 0 or n_rows >= len(times) or not (t > times[n_rows - 1]):
        return 0
    src = bus.Bs if from_saved else bus.B
    row = np.take(src, bus.rec_idx)
    row[bus.rec_is_extra] = np.nan
    values[n_rows] = row
    times[n_rows] = t
    return 1


def units_without_state(system: System) -> list[str]:
    """The units, in step order, that cannot get and set their state (no rollback through them)."""
    return [n for n in system.step_order if not system.units[n].can_get_set_state]


def _check_capabilities(system: System, strategy: type[Strategy]) -> None:
    """What the algorithm needs of the system and its units (declared by its Strategy)."""
    from .registry import STRATEGIES

    def others_without(need: str) -> str:      # the way out, from the registry's own flags
        return ", ".join(n for n, cls in STRATEGIES.items() if not getattr(cls, need))
    if strategy.needs_power_bonds and not system.power_bonds:
        raise MasterError(f"the '{strategy.name}' algorithm needs at least one PowerBond in the system (a "
                          f"<cc:PowerBond> in the .ssd's org.caravan-cosim.master annotation, docs/toolchains.md); "
                          f"these need none: {others_without('needs_power_bonds')}")
    stateless = units_without_state(system) if strategy.needs_state else []
    if stateless:
        raise MasterError(f"the '{strategy.name}' algorithm needs rollback, but unit '{stateless[0]}' cannot "
                          f"get/set its state (canGetAndSetFMUstate; a pythonfmu FMU is built with "
                          f"--handle-state); these need no rollback: {others_without('needs_state')}")
    if strategy.variable_step:
        for n in system.step_order:
            if getattr(system.units[n], "can_handle_variable_step", True) is False:
                raise MasterError(f"the '{strategy.name}' algorithm varies the step, but unit '{n}' has "
                                  f"canHandleVariableCommunicationStepSize=false")


def _initialise(system: System, bus: SignalBus, s: AlgorithmSettings, t0: float, t_stop: float,
                tolerance: float | None, init_hook: Callable[[System], None] | None) -> None:
    """Set up the experiment, propagate initial values in initialization mode, leave it."""
    for n in bus.order:
        system.units[n].setup_experiment(t0, t_stop, tolerance)
    for n in bus.order:
        system.units[n].enter_initialization_mode()
    if init_hook is not None:
        init_hook(system)
    passes = s.init_passes or max(1, len(bus.order))
    for _ in range(passes):
        bus.exchange()
    failures: dict[str, MasterError] = {}
    for n in bus.order:
        # every unit leaves (or says why it cannot): an error one unit takes for its own (a car whose trim
        # fails on the caravan's missing forces) may be caused by a later unit's, which only it can say
        try:
            system.units[n].exit_initialization_mode()
        except MasterError as exc:
            failures[n] = exc
    if failures:
        from ..system_description import describing
        causes = [n for n in describing(system.units).cause_order if n in failures]
        raise failures[(causes or list(failures))[0]]      # the cause first, as first_error says it
    bus.exchange()


def _statistics(system: System, bus: SignalBus, s: AlgorithmSettings, strat: Strategy, steps: np.ndarray,
                step0: dict, t: float, n_rows: int, wall: float) -> dict:
    """The run's statistics: steps taken and rejected, step sizes, errors, time in the units."""
    n_acc = len(steps)
    dostep_time = {n: system.units[n].step_time - step0[n][0] for n in bus.order}
    dostep_calls = {n: system.units[n].step_calls - step0[n][1] for n in bus.order}
    stats = {
        "algorithm": s.name,
        "settings": asdict(s),
        "macro_steps": n_acc,
        "rejected_steps": strat.rejected,
        "forced_accepts": strat.forced,
        "discard_retries": strat.discard_retries,
        "h_min": float(steps.min()) if n_acc else math.nan,
        "h_max": float(steps.max()) if n_acc else math.nan,
        "h_last": float(steps[-1]) if n_acc else math.nan,
        "error_max": float(strat.err_max),
        "error_last": float(strat.err),
        "t_end": float(t),
        "output_rows": int(n_rows),
        "wall_time_total": wall,
        "wall_time_per_step": wall / n_acc if n_acc else math.nan,
        "dostep_time": dostep_time,
        "dostep_calls": dostep_calls,
        "dostep_time_total": float(sum(dostep_time.values())),
    }
    return stats
