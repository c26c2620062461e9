"""Closed-loop simulation, vectorised over a batch of runs: aircraft, actuators, faults, sensors
and the PFTC control law. No ROS; the ROS nodes step the same pieces.

Per control period T (zero-order hold on the command):

    y_k     = sensors(x_k)                     measured [alpha, beta, p, q, r]
    u_k     = control_law(y_ref(t_k), y_k)     commanded deflections (rad)
    c_k     = hardover position or u_k         what each actuator follows
    delta   actuators integrated over [t_k, t_k + T] by classical RK4 in `integration_substeps`
            steps, delta' = lag(delta, c_k) (0 when stuck), keeping the stage positions
    x       the aircraft over the same period by RK4 with l * delta at those stages,
            x' = plant(x, l * delta, F_k): together, one RK4 over [x, delta]

Faults switch at control-period boundaries (the first one at or after their start time); F is
held over each period. Runs that share a scenario's timing (duration, rate, substeps) are
batched; each run has its own gain, faults and F. A run whose state leaves the model's domain
stops there: its record is NaN from then on and `diverged` says when and why.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from admire_sim_ros.actuators import FaultSchedule, FaultState, actuator_stages
from admire_sim_ros.linear_model import plant_rk4
from admire_sim_ros.sensors import Sensors

from .control_law import ControlLaw, LoopStructure
from admire_sim_ros.scenario import FRealisation, Scenario


@dataclass
class Run:
    """One closed-loop run: a scenario, a gain and (for an uncertain scenario) an F."""

    name: str
    scenario: Scenario
    K: np.ndarray
    realisation: FRealisation | None = None
    labels: dict = field(default_factory=dict)     # free-form: controller, scenario, ...
    structure: LoopStructure | None = None         # None: the paper's loop (track x[:2])


@dataclass
class Result:
    """Recorded signals of one run, at every control sample t_k = k T, k = 0..n_steps.

    x (n+1, n_states) true plant state; y (n+1, n_measured) what the controller measures
    without sensor errors, [alpha, beta, p, q, r] (perturbations from trim; equal to x for the
    linear plant) and, for the 6-DOF PFTC, the bank after them;
    y_ref (n+1, 2), u_cmd (n+1, 6) commands, delta (n+1, 6) surface
    positions, u_eff (n+1, 6) effective deflections l * delta, effectiveness (n+1, 6),
    saturated (n+1, 6) command beyond the limit; all rad, rad/s. The command at t_k is the one
    held over [t_k, t_k+1) (the last one is repeated).
    """

    run: Run
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    y_ref: np.ndarray
    u_cmd: np.ndarray
    delta: np.ndarray
    u_eff: np.ndarray
    effectiveness: np.ndarray
    saturated: np.ndarray
    diverged: tuple | None = None       # (time s, reason) if the run stopped early

    @property
    def name(self) -> str:
        return self.run.name


def _group_key(run: Run):
    s = run.scenario
    return (s.n_steps, s.control_rate, s.integration_substeps, s.actuators,
            None if run.structure is None else run.structure.key())


def simulate(plant, runs, *, check_every: int = 1) -> list:
    """Simulate every run (batched where their timing and actuators agree); results in order."""
    runs = list(runs)
    groups = {}
    for i, run in enumerate(runs):
        groups.setdefault(_group_key(run), []).append(i)
    results = [None] * len(runs)
    for idx in groups.values():
        for i, res in zip(idx, _simulate_batch(plant, [runs[i] for i in idx], check_every)):
            results[i] = res
    return results


def _simulate_batch(plant, runs, check_every):
    N = len(runs)
    s0 = runs[0].scenario
    T, n_steps, n_sub, act = s0.period, s0.n_steps, s0.integration_substeps, s0.actuators
    h_sub = T / n_sub
    n, m = plant.n_states, 6
    t = np.arange(n_steps + 1) * T

    # Per-run time series known in advance: references, F, fault events.
    y_ref = np.stack([r.scenario.reference(t) for r in runs])                  # (N, k, 2)
    uncertain = [r.realisation is not None for r in runs]
    F = None
    if any(uncertain):
        shape = next(r.scenario.uncertainty.shape_F for r in runs if r.realisation is not None)
        F = np.zeros((N, n_steps) + shape)
        for j, r in enumerate(runs):
            if r.realisation is not None:
                F[j] = r.realisation.sequence(shape, n_steps, T)
    schedule = FaultSchedule([r.scenario.faults for r in runs], T)

    law = ControlLaw(np.stack([r.K for r in runs]), T, act.limit, N,
                     anti_windup=s0.anti_windup, tracking_time=s0.tracking_time,
                     structure=None if runs[0].structure is None else
                     LoopStructure.stacked([r.structure for r in runs]))
    laws_differ = any(r.scenario.anti_windup != s0.anti_windup or
                      r.scenario.tracking_time != s0.tracking_time for r in runs)
    if laws_differ:
        raise ValueError('runs batched together must share the anti-windup settings')
    sensors = [Sensors(r.scenario.sensors, 1) for r in runs]
    ideal = all(p.params.ideal for p in sensors)
    faults = FaultState(N, m)

    x = plant.initial_state(N)
    delta = np.zeros((N, m))
    n_y = plant.measure(x[:1]).shape[1]
    rec = {name: np.full((N, n_steps + 1, width), np.nan) for name, width in
           (('x', n), ('y', n_y), ('u_cmd', m), ('delta', m), ('u_eff', m), ('effectiveness', m))}
    saturated = np.zeros((N, n_steps + 1, m), dtype=bool)
    alive = np.ones(N, dtype=bool)
    diverged = [None] * N

    for k in range(n_steps + 1):
        schedule.apply(k, faults, delta)
        y_true = plant.measure(x)
        if ideal:
            y = y_true
        else:
            y = np.vstack([s.measure(y_true[j:j + 1]) for j, s in enumerate(sensors)])
        u, sat = law.step(y_ref[:, k], y)
        rec['x'][:, k] = x
        rec['y'][:, k] = y_true
        rec['u_cmd'][:, k] = u
        rec['delta'][:, k] = delta
        rec['u_eff'][:, k] = faults.effectiveness * delta
        rec['effectiveness'][:, k] = faults.effectiveness
        saturated[:, k] = sat
        if not np.all(alive):
            for name in rec:
                rec[name][~alive, k] = np.nan
            saturated[~alive, k] = False
        if k == n_steps:
            break
        # the actuators over the period, then the aircraft with their stage positions: the same
        # two steps the actuators and plant nodes take
        stages, delta = actuator_stages(delta, faults.surface_command(u), act, faults.stuck,
                                        h_sub, n_sub)
        x = plant_rk4(plant, x, faults.effectiveness[:, None, None, :] * stages,
                      None if F is None else F[:, k], h_sub)
        if (k + 1) % check_every == 0 or k + 1 == n_steps:
            bad = plant.outside_domain(x) & alive
            if np.any(bad):
                for j in np.flatnonzero(bad):
                    diverged[j] = (float(t[k + 1]), plant.domain_reason(x[j]))
                alive &= ~bad
                # Stopped runs keep their last in-domain state (nothing overflows); their
                # records stay NaN from here on.
                x[bad] = rec['x'][bad, k]
                delta[bad] = rec['delta'][bad, k]
    return [Result(run=runs[j], t=t, x=rec['x'][j], y=rec['y'][j], y_ref=y_ref[j],
                   u_cmd=rec['u_cmd'][j],
                   delta=rec['delta'][j], u_eff=rec['u_eff'][j],
                   effectiveness=rec['effectiveness'][j], saturated=saturated[j],
                   diverged=diverged[j]) for j in range(N)]
