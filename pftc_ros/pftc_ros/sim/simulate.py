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

Two ways to advance [x, delta] over a period, chosen by `method`:

    'rk4'    the RK4 above (any plant, any F, rate-limited actuators);
    'exact'  the linear plant with a constant F (or none) and actuators without a rate limit:
             over a period the command is held and, apart from its saturation (applied before,
             to the held command), plant and actuators are linear,
                 [x; delta]' = [[A_F, B_F L], [0, -Fr/tau]] [x; delta] + [[0], [Fr/tau]] c
             (Fr the not-stuck mask), so one period is advanced exactly by the zero-order-hold
             discretisation [[Phi, Gam], [0, I]] = expm([[M, N], [0, 0]] T); the actuators
             being decoupled lags, its columns are linear in l and the stuck mask, so it is
             computed once per F and applied by one compiled pass over the batch per period
             (ExactLinearStep);
    'auto'   'exact' where it applies, else 'rk4'.

On the 6-DOF the RK4 period also runs compiled (`engine`): 'numpy' (the default) steps the
numpy model as above, 'compiled' one pftc_ros.sim.sixdof_kernels call per period over the batch
(the same arithmetic, sensor errors included), 'auto' the compiled one where it applies.

Both share the fault schedule, the sensors and the control law; what a run sees at each sample
goes to an observer (`Recorder` keeps the time histories as Results; a campaign scores on the
fly, pftc_ros.campaign.execute.execute).

Examples
--------
A toy plant whose alpha follows the right canard through a lag of 1 s, flown with an
integral gain on the alpha error for a 0.1 rad step at 1 s:

>>> from admire_sim_ros.aircraft.linear_model import LinearAircraft, LinearModel
>>> from admire_sim_ros.scenario import Scenario, Step
>>> B = np.zeros((5, 6))
>>> B[0, 0] = 1.0
>>> plant = LinearAircraft(LinearModel(A=-np.eye(5), B=B, C=np.eye(2, 5)))
>>> K = np.zeros((6, 7))
>>> K[0, 0] = 1.0
>>> run = Run('toy', Scenario('step', 15.0, 100.0, (Step(0, 1.0, 0.1),)), K)
>>> [rk4] = simulate(plant, [run])
>>> rk4.t.shape, rk4.x.shape, rk4.u_cmd.shape
((1501,), (1501, 5), (1501, 6))
>>> round(float(rk4.y[-1, 0]), 3)
0.1
>>> [exact] = simulate(plant, [run], method='exact')
>>> bool(np.max(np.abs(exact.x - rk4.x)) < 1e-6)
True
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from admire_sim_ros.actuators import FaultSchedule, FaultState, actuator_stages, lag_matrices
from admire_sim_ros.aircraft.linear_model import LinearAircraft, plant_rk4, rk4_step_problem
from admire_sim_ros.aircraft.sixdof import SixDofAircraft
from admire_sim_ros.aircraft.turbulence import flights_gusts
from admire_sim_ros.scenario import FRealisation, Scenario
from admire_sim_ros.sensors import Sensors
from pftc_ros.control_law import ControlLaw, LoopStructure


@dataclass
class Run:
    """One closed-loop run: a scenario, a gain and (for an uncertain scenario) an F.

    Parameters
    ----------
    name : str
        The run's name, in its Result and in messages.
    scenario : admire_sim_ros.scenario.Scenario
        What is flown: duration, control rate, references, faults, actuators, sensors,
        anti-windup, uncertainty and turbulence.
    K : numpy.ndarray
        The gain, u = K x_a (perturbations from trim): (6, 7) for the paper's loop (rows RC,
        LC, ROE, RIE, LIE, LOE; columns the integrated alpha and beta errors, then alpha, beta,
        p, q, r), (6, 8) for a 6-DOF PFTC (design.md, gains files).
    realisation : admire_sim_ros.scenario.FRealisation, optional
        The uncertainty's F the run is flown with; None flies the nominal plant.
    labels : dict
        Free-form tags (controller, scenario, ...), carried with the run.
    structure : pftc_ros.control_law.LoopStructure, optional
        The loop's structure (a 6-DOF PFTC's, pftc_ros.synthesis.sixdof_loop); None is the
        paper's loop, tracking the first two measured signals.
    """

    name: str
    scenario: Scenario
    K: np.ndarray
    realisation: FRealisation | None = None
    labels: dict = field(default_factory=dict)     # free-form: controller, scenario, ...
    structure: LoopStructure | None = None         # None: the paper's loop (track x[:2])


@dataclass
class Result:
    """Recorded signals of one run, at every control sample t_k = k T, k = 0 .. n (n_steps).

    The command at t_k is the one held over [t_k, t_k+1) (the last one is repeated). A run that
    left the model's domain has NaN in its arrays (saturated False) from the sample at its
    `diverged` time on. Surfaces are in INPUT_NAMES order (RC, LC, ROE, RIE, LIE, LOE).

    Attributes
    ----------
    run : Run
        The run recorded.
    t : numpy.ndarray, shape (n+1,)
        The sample times (s).
    x : numpy.ndarray, shape (n+1, n_states)
        The true plant state: the linear plant's [alpha, beta, p, q, r] perturbations from
        trim, or the 6-DOF's absolute quaternion state (SixDofAircraft; SI, rad).
    y : numpy.ndarray, shape (n+1, n_measured)
        What the controller measures, without sensor errors: [alpha, beta, p, q, r]
        (perturbations from trim, rad and rad/s; equal to x for the linear plant) and, for the
        6-DOF PFTC, the bank after them (rad).
    y_ref : numpy.ndarray, shape (n+1, 2)
        The references [alpha_ref, beta_ref] (rad, perturbations from trim).
    u_cmd : numpy.ndarray, shape (n+1, 6)
        The control law's commands (rad, before saturation).
    delta : numpy.ndarray, shape (n+1, 6)
        The surface positions (rad, perturbations from trim).
    u_eff : numpy.ndarray, shape (n+1, 6)
        The effective deflections l * delta (rad).
    effectiveness : numpy.ndarray, shape (n+1, 6)
        Each surface's effectiveness l in [0, 1] (0: an outage).
    saturated : numpy.ndarray of bool, shape (n+1, 6)
        Where the command is beyond the actuators' limit.
    diverged : tuple or None
        (time s, reason) when the run left the model's domain, else None.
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
        """The run's name."""
        return self.run.name


#: The ways to advance a period (module docstring), the `method` of simulate and run_batch.
METHODS = ('rk4', 'exact', 'auto')
#: Who runs the 6-DOF's RK4 period (module docstring), the `engine` of simulate and run_batch.
ENGINES = ('numpy', 'compiled', 'auto')


def _group_key(run: Run):
    s = run.scenario
    return (s.n_steps, s.control_rate, s.integration_substeps, s.actuators,
            None if run.structure is None else run.structure.key())


def exact_applies(plant, runs) -> str | None:
    """Why the exact discrete-time path cannot fly these runs, or None if it can.

    It flies the linear aircraft with actuators without a rate limit and a constant F (or
    none): the conditions under which a period is linear (module docstring).

    Parameters
    ----------
    plant : object
        The plant (LinearAircraft or SixDofAircraft).
    runs : iterable of Run

    Returns
    -------
    str or None
        The first reason found (the plant, or the run with a rate limit or a time-varying F).
    """
    if not isinstance(plant, LinearAircraft):
        return f'the plant is {type(plant).__name__}, not the linear aircraft'
    for r in runs:
        if r.scenario.actuators.rate_limit is not None:
            return f'run {r.name}: rate-limited actuators are not linear'
        if r.realisation is not None and r.realisation.time_varying:
            return f'run {r.name}: a time-varying F'
    return None


def resolve_method(plant, runs, method: str) -> str:
    """The method a batch is flown with: 'auto' resolved to 'exact' where it applies.

    Parameters
    ----------
    plant : object
        The plant (LinearAircraft or SixDofAircraft).
    runs : sequence of Run
    method : str
        One of METHODS.

    Returns
    -------
    str
        'rk4' or 'exact'.

    Raises
    ------
    ValueError
        For a method not in METHODS, or 'exact' where it does not apply (exact_applies's
        reason in the message).
    """
    if method not in METHODS:
        raise ValueError(f'method must be one of {", ".join(METHODS)}, got {method!r}')
    why = exact_applies(plant, runs) if method != 'rk4' else None
    if method == 'exact' and why is not None:
        raise ValueError(f'the exact discrete-time path does not apply: {why}')
    return 'rk4' if method == 'rk4' or why is not None else 'exact'


def simulate(plant, runs, *, check_every: int = 1, method: str = 'rk4',
             engine: str = 'numpy') -> list:
    """Simulate every run, batched where their timing and actuators agree.

    Runs with the same duration, control rate, integration substeps, actuators and loop
    structure fly as one vectorised batch (run_batch, observed by a Recorder); each run keeps
    its own gain, faults, sensors and F.

    Parameters
    ----------
    plant : LinearAircraft or SixDofAircraft
        The aircraft every run flies (admire_sim_ros.aircraft.linear_model,
        admire_sim_ros.aircraft.sixdof).
    runs : iterable of Run
    check_every : int
        The domain is checked every `check_every` control periods (and at the last one); a run
        that left it stops there.
    method : str
        One of METHODS (module docstring): 'rk4', 'exact' or 'auto'.
    engine : str
        One of ENGINES: who runs the 6-DOF's RK4 period.

    Returns
    -------
    list of Result
        One per run, in the order of `runs`.

    Raises
    ------
    ValueError
        For a method or engine not accepted, or not applicable ('exact' beyond the linear
        plant with constant F and no rate limit, 'compiled' beyond the 6-DOF); an RK4 substep
        beyond RK4's stability for the linear plant's fastest mode; runs batched together with
        different anti-windup settings; turbulence on the linear plant.
    """
    runs = list(runs)
    groups = {}
    for i, run in enumerate(runs):
        groups.setdefault(_group_key(run), []).append(i)
    results = [None] * len(runs)
    for idx in groups.values():
        batch = [runs[i] for i in idx]
        recorder = Recorder()
        run_batch(plant, batch, recorder, check_every=check_every, method=method,
                  engine=engine)
        for i, res in zip(idx, recorder.results):
            results[i] = res
    return results


@dataclass(frozen=True)
class References:
    """The reference time histories of a batch's runs, each distinct scenario's once.

    Runs of one campaign sample share their scenario, so their references are kept once.

    Attributes
    ----------
    distinct : numpy.ndarray, shape (G, k, 2)
        The references [alpha_ref, beta_ref] (rad) of the G distinct scenarios at the k
        sample times.
    index : numpy.ndarray, shape (N,)
        Each run's row of `distinct`.
    """

    distinct: np.ndarray
    index: np.ndarray

    def of(self, j: int) -> np.ndarray:
        """Run j's references, (k, 2) rad (a view of `distinct`)."""
        return self.distinct[self.index[j]]


class Recorder:
    """Observer keeping every signal at every sample: the Results of simulate().

    It implements run_batch's observer protocol: start, then sample at every sample and
    stopped for a run that leaves the model's domain; `results` then holds the records.
    """

    def start(self, runs, t, refs: References, n_states):
        """A batch begins: arrays for every signal, NaN until sampled.

        Parameters
        ----------
        runs : sequence of Run
            The batch's N runs.
        t : numpy.ndarray, shape (k,)
            The sample times (s).
        refs : References
            The runs' references.
        n_states : int
            The plant's state size.
        """
        N, k, m = len(runs), len(t), 6
        self.runs, self.t, self.refs = runs, t, refs
        # y: what the controller measures, [alpha, beta, p, q, r] and for the 6-DOF PFTC the
        # bank after them: its width is known at the first sample
        self.rec = {name: np.full((N, k, width), np.nan) for name, width in
                    (('x', n_states), ('u_cmd', m), ('delta', m), ('u_eff', m),
                     ('effectiveness', m))}
        self.saturated = np.zeros((N, k, m), dtype=bool)
        self.diverged = [None] * N

    def sample(self, k, s):
        """Record sample k; the runs out of the domain get NaN (saturated False).

        Parameters
        ----------
        k : int
            The sample's index, 0 .. n_steps.
        s : Sample
            What the batch gives at it (copied here: its arrays are views).
        """
        rec = self.rec
        if 'y' not in rec:
            rec['y'] = np.full(rec['x'].shape[:2] + s.y.shape[1:], np.nan)
        rec['x'][:, k] = s.x
        rec['y'][:, k] = s.y
        rec['u_cmd'][:, k] = s.u
        rec['delta'][:, k] = s.delta
        rec['u_eff'][:, k] = s.effectiveness * s.delta
        rec['effectiveness'][:, k] = s.effectiveness
        self.saturated[:, k] = s.saturated
        if not np.all(s.alive):
            for name in rec:
                rec[name][~s.alive, k] = np.nan
            self.saturated[~s.alive, k] = False

    def stopped(self, j, t, reason):
        """Run j left the model's domain at time t (s), for `reason` (Result.diverged)."""
        self.diverged[j] = (t, reason)

    @property
    def results(self):
        """The batch's Results, one per run in the order of start's `runs`."""
        rec = self.rec
        return [Result(run=self.runs[j], t=self.t, x=rec['x'][j], y=rec['y'][j],
                       y_ref=self.refs.of(j), u_cmd=rec['u_cmd'][j], delta=rec['delta'][j],
                       u_eff=rec['u_eff'][j], effectiveness=rec['effectiveness'][j],
                       saturated=self.saturated[j], diverged=self.diverged[j])
                for j in range(len(self.runs))]


@dataclass
class Sample:
    """What the observer sees at sample k, arrays over the batch of N runs.

    The arrays are views of the simulator's state, valid during the observer's call only.

    Attributes
    ----------
    t : float
        The sample time t_k (s).
    x : numpy.ndarray, shape (N, n_states)
        The plant state (as Result.x).
    y : numpy.ndarray, shape (N, n_measured)
        Its measured signals without sensor errors (as Result.y).
    y_ref : numpy.ndarray, shape (N, 2)
        The references (rad).
    xi : numpy.ndarray, shape (N, h)
        The control law's integrator state the command u was computed from (rad s).
    u : numpy.ndarray, shape (N, 6)
        The command (rad, before saturation).
    saturated : numpy.ndarray of bool, shape (N, 6)
        Where the command is beyond the actuators' limit.
    delta : numpy.ndarray, shape (N, 6)
        The surface positions (rad).
    effectiveness : numpy.ndarray, shape (N, 6)
        The surfaces' effectiveness l.
    alive : numpy.ndarray of bool, shape (N,)
        Whether each run is still in the model's domain.
    """

    t: float
    x: np.ndarray
    y: np.ndarray
    y_ref: np.ndarray
    xi: np.ndarray
    u: np.ndarray
    saturated: np.ndarray
    delta: np.ndarray
    effectiveness: np.ndarray
    alive: np.ndarray


class ExactLinearStep:
    """One control period of the linear aircraft and its actuators, exactly (zero-order hold
    on the saturated command c), batched over N runs.

    The actuators are decoupled first-order lags, so the ZOH discretisation of a mode (see the
    module docstring) has the structure

        x+     = Phi_xx x + P (l * free * delta) + Q (l * free * c) + R (l * stuck * delta)
        delta+ = a * delta + b * c      (a, b: the lag's for a free surface; 1, 0 for a stuck one)

    with Phi_xx = expm(A_F T) and the columns P, Q (all surfaces free) and R (all stuck) read
    off the expm of the full mode at l = 1, once per distinct F, the fault state entering as
    per-run weights: one compiled pass over the batch per period (pftc_ros.sim.kernels).

    Until `refresh`, every run has every surface free and fully effective.

    Parameters
    ----------
    plant : LinearAircraft
        The linear aircraft (its matrices(F) give A_F, B_F).
    act : admire_sim_ros.actuators.ActuatorParams
        The actuators: time constant (s) and deflection limit (rad), without a rate limit.
    period : float
        The control period T (s).
    Fs : sequence of numpy.ndarray
        The distinct constant F of the runs, each (p, q).
    F_index : array_like of int, shape (N,)
        Each run's F as an index into `Fs` (-1: none, the nominal plant).
    n : int
        N, the runs in the batch.

    Attributes
    ----------
    Phi, P, Q, R : numpy.ndarray, shape (G, n_states, n_states) and (G, n_states, 6)
        The blocks above, one per distinct F.
    group : numpy.ndarray of int64, shape (N,)
        Each run's row of the blocks.
    w_free, w_stuck : numpy.ndarray, shape (N, 6)
        The per-run weights l * free and l * stuck.
    a, b : numpy.ndarray, shape (N, 6)
        The lag's coefficients per run and surface.
    any_stuck : bool
        Whether any run has a stuck surface (the R term is skipped without one).

    Raises
    ------
    ValueError
        For actuators with a rate limit (not linear).
    """

    def __init__(self, plant: LinearAircraft, act, period: float, Fs, F_index, n: int):
        from pftc_ros.sim import kernels  # numba: only where the exact path runs
        self._kernel = kernels.exact_step
        self.plant, self.act, self.T = plant, act, period
        self.n, self.m = plant.n_states, 6
        F_index = np.asarray(F_index)
        self.lag = None
        distinct = sorted(set(F_index.tolist()))
        blocks = [self._blocks(None if f < 0 else Fs[f]) for f in distinct]
        # (G, ...) stacks of Phi_xx, P, Q, R, one per distinct F; each run's F as an index
        self.Phi, self.P, self.Q, self.R = (np.ascontiguousarray(np.stack(M)) for M in
                                            zip(*blocks))
        self.group = np.searchsorted(distinct, F_index).astype(np.int64)
        self.w_free = np.ones((n, self.m))
        self.w_stuck = np.zeros((n, self.m))
        self.a = np.tile(self.lag[0], (n, 1))
        self.b = np.tile(self.lag[1], (n, 1))

    def _mode(self, A, B, stuck):
        """[[Phi, Gam], [0, I]] = expm([[M, N], [0, 0]] T) of one mode at l = 1."""
        A_act, B_act = lag_matrices(self.act, stuck)
        n, m = self.n, self.m
        big = np.zeros((n + 2 * m, n + 2 * m))
        big[:n, :n], big[:n, n:n + m] = A, B
        big[n:n + m, n:n + m], big[n:n + m, n + m:] = A_act, B_act
        return scipy.linalg.expm(big * self.T)

    def _blocks(self, F):
        """(Phi_xx, P, Q, R) of F (None: the nominal plant)."""
        n, m = self.n, self.m
        A, B = self.plant.matrices(F)
        free = self._mode(A, B, np.zeros(m, dtype=bool))
        stuck = self._mode(A, B, np.ones(m, dtype=bool))
        self.lag = (np.diag(free[n:n + m, n:n + m]).copy(), np.diag(free[n:n + m, n + m:]).copy(),
                    np.diag(stuck[n:n + m, n:n + m]).copy(), np.diag(stuck[n:n + m, n + m:]).copy())
        return free[:n, :n], free[:n, n:n + m], free[:n, n + m:], stuck[:n, n:n + m]

    def refresh(self, effectiveness, stuck, runs):
        """Re-derive the weights of `runs`, whose faults switched.

        Parameters
        ----------
        effectiveness : numpy.ndarray, shape (N, 6)
            Every run's effectiveness l.
        stuck : numpy.ndarray of bool, shape (N, 6)
            Every run's stuck surfaces.
        runs : array_like of int
            The runs to update.
        """
        runs = np.asarray(runs)
        l, s = effectiveness[runs], stuck[runs]
        self.w_free[runs] = np.where(s, 0.0, l)
        self.w_stuck[runs] = np.where(s, l, 0.0)
        a_free, b_free, a_stuck, b_stuck = self.lag
        self.a[runs] = np.where(s, a_stuck, a_free)
        self.b[runs] = np.where(s, b_stuck, b_free)
        self.any_stuck = bool(np.any(self.w_stuck))

    any_stuck = False

    def advance(self, x, delta, command):
        """[x, delta] one period on, following `command` (saturated here to the limit).

        Parameters
        ----------
        x : numpy.ndarray, shape (N, n_states)
            The plant state at the period's start.
        delta : numpy.ndarray, shape (N, 6)
            The surface positions at the period's start (rad).
        command : numpy.ndarray, shape (N, 6)
            What the actuators follow over the period (rad), held.

        Returns
        -------
        x, delta : numpy.ndarray
            The state and positions at the period's end, new arrays.
        """
        x_new, delta_new = np.empty_like(x), np.empty_like(delta)
        self._kernel(x, delta, command, float(self.act.limit),
                     self.group, self.Phi, self.P, self.Q, self.R, self.w_free, self.w_stuck,
                     self.any_stuck, self.a, self.b, x_new, delta_new)
        return x_new, delta_new


def _constant_Fs(runs):
    """The distinct constant F of the runs and each run's index into them (-1: none)."""
    Fs, index, seen = [], [], {}
    for r in runs:
        if r.realisation is None:
            index.append(-1)
            continue
        F = np.asarray(r.realisation.constant, dtype=float)
        key = (F.shape, F.tobytes())
        if key not in seen:
            seen[key] = len(Fs)
            Fs.append(F)
        index.append(seen[key])
    return Fs, index


def flight_gusts_of(plant, runs, T: float, n_steps: int, cache: dict | None = None):
    """The air each run flies through, or None when every run flies still air.

    The series come from admire_sim_ros.aircraft.turbulence.flights_gusts: runs of one
    scenario's turbulence meet the same air. Turbulence is a 6-DOF input: a scenario with
    turbulence on another plant is refused.

    Parameters
    ----------
    plant : SixDofAircraft
        The plant (its trim's altitude and airspeed and its wing span set the filters).
    runs : sequence of Run
    T : float
        The control period (s); the gusts are held over each period.
    n_steps : int
        The periods to fly.
    cache : dict, optional
        Kept by the caller across batches of one plant and timing (a campaign's chunk flies
        each sample once per controller): the series of each spec is drawn once.

    Returns
    -------
    numpy.ndarray or None
        (n_steps, N, 6) gust vectors [u_g, v_g, w_g, p_g, q_g, r_g] per period and run (m/s,
        rad/s, body axes; zeros for a run in still air), or None.

    Raises
    ------
    ValueError
        For turbulence or gusts on a plant other than the 6-DOF.
    """
    specs = [r.scenario.turbulence for r in runs]
    if all(sp.quiet for sp in specs):
        return None
    if not isinstance(plant, SixDofAircraft):
        raise ValueError('turbulence and gusts are flown on the 6-DOF; the linear plant flies '
                         'still air (remove the scenario\'s turbulence section or fly --plant '
                         'sixdof)')
    series = {} if cache is None else cache
    key = (T, n_steps, float(plant.trim.x[0]), float(plant.trim.x[11]), float(plant.model.b))
    new = list(dict.fromkeys(sp for sp in specs if not sp.quiet and (key, sp) not in series))
    for sp, gusts in zip(new, flights_gusts(new, plant, T, n_steps)):
        series[key, sp] = gusts
    out = np.zeros((n_steps, len(runs), 6))
    for j, sp in enumerate(specs):
        if not sp.quiet:
            out[:, j] = series[key, sp]
    return out


def _checked_method(plant, runs, method: str, engine: str) -> str:
    """The integration method of a batch (resolve_method), after checking that its runs can be
    batched together and that an RK4 step flies the plant stably."""
    s0 = runs[0].scenario
    if any(_group_key(r) != _group_key(runs[0]) for r in runs):
        raise ValueError('runs batched together must share duration, rate, substeps and '
                         'actuators')
    method = resolve_method(plant, runs, method)
    if engine not in ENGINES:
        raise ValueError(f'engine must be one of {", ".join(ENGINES)}, got {engine!r}')
    if method == 'rk4':
        problem = rk4_step_problem(s0.period / s0.integration_substeps, plant)
        if problem:
            raise ValueError(f'{s0.name}: {problem}; raise control_rate or integration_substeps')
    return method


def _references(runs, t):
    """(References, the per-sample (k, G, 2) array, whether run j is distinct scenario j).

    Each distinct scenario's references are computed and kept once (a campaign flies one
    scenario with every controller: a (k, N, 2) copy was 160 MB a chunk), gathered per sample
    into a contiguous (N, 2)."""
    distinct, index = {}, []                  # id(scenario) -> (its number, the scenario)
    for r in runs:
        index.append(distinct.setdefault(id(r.scenario), (len(distinct), r.scenario))[0])
    refs = References(np.stack([s.reference(t) for _, s in distinct.values()]),
                      np.array(index))                                         # (G, k, 2)
    y_ref_k = np.ascontiguousarray(np.moveaxis(refs.distinct, 1, 0))           # (k, G, 2)
    return refs, y_ref_k, len(distinct) == len(runs)


def _realisations(runs, n_steps: int, T: float):
    """Each run's F over the periods, (N, n_steps, p, q), or None when no run has one."""
    if not any(r.realisation is not None for r in runs):
        return None
    shape = next(r.scenario.uncertainty.shape_F for r in runs if r.realisation is not None)
    F = np.zeros((len(runs), n_steps) + shape)
    for j, r in enumerate(runs):
        if r.realisation is not None:
            F[j] = r.realisation.sequence(shape, n_steps, T)
    return F


def _control_law(runs, T: float, limit: float) -> ControlLaw:
    """One ControlLaw for the batch: the runs' gains (shared or stacked) and loop structures."""
    s0 = runs[0].scenario
    if any(r.scenario.anti_windup != s0.anti_windup or
           r.scenario.tracking_time != s0.tracking_time for r in runs):
        raise ValueError('runs batched together must share the anti-windup settings')
    Ks = [r.K for r in runs]
    shared = all(K is Ks[0] or np.array_equal(K, Ks[0]) for K in Ks)
    return ControlLaw(Ks[0] if shared else np.stack(Ks), T, limit, len(runs),
                      anti_windup=s0.anti_windup, tracking_time=s0.tracking_time,
                      structure=None if runs[0].structure is None else
                      LoopStructure.stacked([r.structure for r in runs]))


def _sensed(y_true, sensors):
    """What each run's sensors give of its true measured signals: their five channels (a 6-DOF
    PFTC's bank after them is measured ideal)."""
    y = y_true.copy()
    for j, s in enumerate(sensors):
        y[j:j + 1, :5] = s.measure(y_true[j:j + 1, :5])
    return y


def run_batch(plant, runs, observer, *, check_every: int = 1, method: str = 'rk4',
              engine: str = 'numpy', gust_cache: dict | None = None):
    """The closed loop of a batch of runs sharing timing and actuators; every sample goes to
    observer.sample(k, Sample), a run that leaves the domain to observer.stopped(j, t, why),
    after observer.start(runs, t, References, n_states). Returns the method used. engine
    (ENGINES) picks numpy or the compiled kernels for the 6-DOF's RK4 (module docstring);
    gust_cache: flight_gusts_of's."""
    N = len(runs)
    s0 = runs[0].scenario
    T, n_steps, n_sub, act = s0.period, s0.n_steps, s0.integration_substeps, s0.actuators
    method = _checked_method(plant, runs, method, engine)
    gust = flight_gusts_of(plant, runs, T, n_steps, gust_cache)
    if engine != 'numpy' and method == 'rk4':
        from pftc_ros.sim import sixdof_kernels
        why = sixdof_kernels.applies(plant, runs)
        if why is None:
            return sixdof_kernels.run_batch(plant, runs, observer, check_every=check_every,
                                            gust=gust)
        if engine == 'compiled':
            raise ValueError(f'the compiled 6-DOF path does not apply: {why}')
    h_sub = T / n_sub
    t = np.arange(n_steps + 1) * T
    refs, y_ref_k, one_each = _references(runs, t)
    F = _realisations(runs, n_steps, T) if method == 'rk4' else None
    schedule = FaultSchedule([r.scenario.faults for r in runs], T)

    law = _control_law(runs, T, act.limit)
    ideal = all(r.scenario.sensors.ideal for r in runs)
    sensors = None if ideal else [Sensors(r.scenario.sensors, 1) for r in runs]
    faults = FaultState(N, 6)

    x = plant.initial_state(N)
    delta = np.zeros((N, 6))
    alive = np.ones(N, dtype=bool)
    exact = None
    if method == 'exact':
        exact = ExactLinearStep(plant, act, T, *_constant_Fs(runs), N)
    observer.start(runs, t, refs, plant.n_states)
    F_k = None if F is None else np.ascontiguousarray(np.moveaxis(F, 1, 0))

    for k in range(n_steps + 1):
        switched = schedule.apply(k, faults, delta)
        if exact is not None and switched:
            exact.refresh(faults.effectiveness, faults.stuck, switched)
        y_true = plant.measure(x)
        y = y_true if ideal else _sensed(y_true, sensors)
        xi = law.xi
        y_ref = y_ref_k[k] if one_each else y_ref_k[k][refs.index]
        u, sat = law.step(y_ref, y)
        observer.sample(k, Sample(t[k], x, y_true, y_ref, xi, u, sat, delta,
                                  faults.effectiveness, alive))
        if k == n_steps:
            break
        x_k, delta_k = x, delta
        if exact is not None:
            x, delta = exact.advance(x, delta, faults.surface_command(u))
        else:
            # the actuators over the period, then the aircraft with their stage positions: the
            # same two steps the actuators and plant nodes take
            stages, delta = actuator_stages(delta, faults.surface_command(u), act, faults.stuck,
                                            h_sub, n_sub)
            x = plant_rk4(plant, x, faults.effectiveness[:, None, None, :] * stages,
                          None if F_k is None else F_k[k], h_sub,
                          None if gust is None else gust[k])
        if (k + 1) % check_every == 0 or k + 1 == n_steps:
            bad = plant.outside_domain(x) & alive
            if np.any(bad):
                for j in np.flatnonzero(bad):
                    observer.stopped(j, float(t[k + 1]), plant.domain_reason(x[j]))
                alive = alive & ~bad
                # Stopped runs keep their last in-domain state (nothing overflows); their
                # records stay NaN from here on.
                x[bad] = x_k[bad]
                delta[bad] = delta_k[bad]
    return method
