"""The plant linearised along a trial (``law.options.linearisation = "trajectory"``):
the lifted Jacobian G_i = dy/du of the trial map about the input trial i
applied, a dense lower-triangular matrix (blocks for several inputs and
outputs). Column j is the response of the tracked outputs to a small change
of the input at sample j, simulated along the trial (``FmuPlant.
changed_input_responses``: from the FMU state saved at t_j where the FMU
can save its states). Where a pulse response at one operating point is one
time-invariant model, this is the linear time-varying model of the plant
along the path it is on: a nonlinear plant (friction, a dead zone, an
orifice) is a different linear system along every trajectory.

The change's size is chosen from measured error (``choose_changes``): the
longest column is simulated with the change and with half of it, and the
difference between the two, which a forward difference's error is about
twice of, decides between forward differences at that change and central
ones (twice the cost)."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import IdentificationError, PlantError
from ..laws.gradient import MatrixModel
from ..plant.trial import Trial

RELATIVE_CHANGE = 1e-3
"""The first change tried, relative to the input's scale (its largest value along the trial, at least 1 of its
unit): large enough that the outputs' round-off stays far below the response, small enough to be local."""

PARALLEL_MIN_SECONDS = 2.0
"""A linearisation that this process would simulate in less (estimated from the trial on the input it is taken
about) stays in this process: a worker process takes about a second to start (Python, numpy, fmpy, the FMU)."""

FORWARD_LIMIT = 1e-6
"""Forward differences are kept when their estimated error (twice the difference between the longest column at
the change and at half of it) is below this share of the column's largest value; else central differences."""


def linearisation_bytes(samples: int, inputs: int, outputs: int) -> int:
    """The memory a linearisation along a trial of ``samples`` steps holds at
    its peak, bytes: the responses of each sign of central differences and
    their mean (N (N+1) m p doubles each), the lifted G and norm-optimal
    ILC's G^T G (about N^2 m p and (m N)^2 doubles); 40 N^2 bytes for one
    input and one output. The FMU states saved along the trial come on top
    (the FMU's own size, N of them)."""
    n, m, p = samples, inputs, outputs
    return 8 * (3 * n * (n + 1) * m * p + n * n * m * p + (m * n) ** 2)


@dataclass
class TrajectoryModel:
    """The lifted Jacobian of the tracked outputs along one trial.

    Attributes
    ----------
    step_size : float
        s.
    about : ndarray, shape (N+1, m)
        The input applied in the trial linearised about.
    outputs : tuple[str, ...]
        The tracked outputs, in the order of the responses' last axis.
    responses : ndarray, shape (N, m, N+1, p)
        ``responses[j, i, k, o]`` = d y_o[k] / d u_i[j], in the outputs'
        unit per the input's; 0 for k <= j.
    trial_outputs : ndarray, shape (N+1, p)
        The tracked outputs of the trial on ``about``.
    changes : ndarray, shape (m,)
        The change of each input the columns were simulated with, its unit.
    scheme : str
        ``"forward"`` or ``"central"`` differences.
    measured : dict
        How the change was chosen (``choose_changes``).
    experiments : int
        Simulations of the plant this model took (a column from a saved
        state counts as one).
    fmu_steps : int
    """

    step_size: float
    about: np.ndarray
    outputs: tuple[str, ...]
    responses: np.ndarray
    trial_outputs: np.ndarray
    changes: np.ndarray
    scheme: str
    measured: dict = field(default_factory=dict)
    experiments: int = 0
    fmu_steps: int = 0

    @property
    def samples(self) -> int:
        """N, the steps of the trial."""
        return self.responses.shape[0]

    def lifted(self) -> np.ndarray:
        """G, shape (p N, m N): row o N + (k - 1) is output o at t_k (k = 1..N),
        column i N + j input i at sample j (j = 0..N-1), the layout of
        ``NormOptimalLaw``'s dense G."""
        n, m, _, p = self.responses.shape
        g = self.responses[:, :, 1:, :]  # (j, i, k-1, o)
        return np.ascontiguousarray(g.transpose(3, 2, 1, 0).reshape(p * n, m * n))

    def details(self) -> dict:
        return {"linearisation": "trajectory", "changes": [float(c) for c in self.changes], "scheme": self.scheme,
                "experiments": self.experiments, "fmu_steps": self.fmu_steps, **self.measured}


class LinearisedTrials:
    """Runs trials on the plant linearised along one trial instead of the
    FMU, y = y_0 + G (u - u_0) on the tracked outputs: the same
    ``run_trial`` as ``FmuPlant``, so a law's own loop runs unchanged on it
    (``pyilc analyze`` on a trajectory model). Feed-forward only: a law
    with a feedback is refused.

    Parameters
    ----------
    model : TrajectoryModel
        G, u_0 (``about``) and y_0 (``trial_outputs``).
    options : PlantOptions
        The plant's inputs, step and horizon.
    """

    input_limits = None
    """The linearisation predicts without clipping: no limits (a law within limits keeps its own)."""
    input_rate_steps = None
    """Nor rate limits."""

    def __init__(self, model: TrajectoryModel, options):
        self.model, self.options = model, options
        self.recorded = tuple(model.outputs)
        self.lifted = MatrixModel(model.lifted(), model.responses.shape[1], len(self.recorded))
        """G along the trial, with its products (``laws.gradient.MatrixModel``)."""

    def run_trial(self, u_ff: np.ndarray, feedback=None, disturbance: np.ndarray | None = None):
        if feedback is not None or disturbance is not None:
            raise ValueError("the linearised plant takes the feed-forward only (no feedback, no disturbance)")
        start = time.perf_counter()
        u = np.asarray(u_ff, dtype=float)
        u = (u[:, None] if u.ndim == 1 else u).copy()
        u[-1] = u[-2]  # as the plant records it: the last sample repeats the last step's input
        y = self.model.trial_outputs.copy()
        y[1:] += self.lifted.forward((u - self.model.about)[:-1])
        return Trial(np.arange(self.model.samples + 1) * self.model.step_size, u, y, self.recorded, time.perf_counter() - start)


def choose_changes(plant, about: np.ndarray, outputs: list[str] | tuple[str, ...],
                   base: np.ndarray) -> tuple[np.ndarray, str, dict]:
    """The change of each input and the difference scheme, from measured
    error: per input, the column of sample 0 (the longest; where it moves
    nothing, the column where the input is largest) simulated with the
    change c = ``RELATIVE_CHANGE`` times the input's scale and with c / 2.
    For a smooth plant the forward difference's error is close to twice
    their difference; where that is below ``FORWARD_LIMIT`` of the column,
    forward differences at c, else central ones at c. An input that moves
    nothing at either sample is refused (a dead zone along the trial).
    ``base`` holds the outputs of the trial on ``about`` ((N+1, p)); under a
    rate limit ``about`` is the input that trial applied, and the changed
    trials run with the rate limit off (``FmuPlant.rate_limit_off``).

    Returns
    -------
    changes : ndarray, shape (m,)
    scheme : str
    measured : dict
        ``forward_error``: per input the estimated relative error of forward
        differences at c; ``measured_at_s``: where, s; ``scales``: the
        inputs' scales; ``experiments``: the simulations this took, the
        trial on ``about`` included.
    """
    m = about.shape[1]
    scales = np.maximum(np.abs(about[:-1]).max(axis=0), 1.0)
    changes = np.array([plant.change_within_limits(about[0, i], i, RELATIVE_CHANGE * scales[i]) for i in range(m)])
    errors, measured_at, experiments = [], [], 1
    h = plant.options.step_size
    for i in range(m):
        largest = int(np.argmax(np.abs(about[:-1, i])))
        for j in dict.fromkeys([0, largest]):  # the longest column; where it moves nothing, where the input is largest
            change = plant.change_within_limits(about[j, i], i, RELATIVE_CHANGE * scales[i])
            columns = []
            for c in (change, change / 2):
                changed = about.copy()
                changed[j, i] += c
                with plant.rate_limit_off():  # a probe of the FMU about the inputs the trial applied
                    columns.append((plant.run_trial(changed).columns(outputs) - base) / c)
            experiments += 2
            size = float(np.abs(columns[1]).max())
            if size > 0:
                break
        else:
            raise IdentificationError(
                f"input {plant.options.inputs[i]} moves none of the tracked outputs ({', '.join(outputs)}) when "
                f"changed at t = 0 or at t = {largest * h:g} s, where it is largest along this trial: a dead zone "
                "all along it? Start past it with a warm start (law.initial_input_file, e.g. a PD-family run's "
                "u_final.csv)")
        measured_at.append(j * h)
        errors.append(2 * float(np.abs(columns[0] - columns[1]).max()) / size)
    scheme = "forward" if max(errors) <= FORWARD_LIMIT else "central"
    return changes, scheme, {"forward_error": errors, "measured_at_s": measured_at, "scales": scales.tolist(),
                             "forward_limit": FORWARD_LIMIT, "experiments": experiments}


def balanced_ranges(n: int, parts: int) -> list[tuple[int, int]]:
    """``parts`` ranges of the samples 0..n whose changed trials cost alike:
    the change at sample j takes n - j steps, so the k-th boundary sits at
    n (1 - sqrt(1 - k / parts))."""
    bounds = [0, *(int(round(n * (1 - np.sqrt(1 - k / parts)))) for k in range(1, parts)), n]
    return [(a, b) for a, b in zip(bounds, bounds[1:]) if b > a]


def _columns_in_a_worker(options, measured, about, change_sets, outputs, samples, files=None):
    """``FmuPlant.changed_input_responses`` over ``samples`` for each change, in a process of its own: a local one,
    or a Dask worker, which opens the plant on its copies of the shipped ``files`` (``Cluster.ship``)."""
    import dataclasses

    from ..cluster import local_paths
    from ..plant.fmu import FmuPlant
    if files:
        options = dataclasses.replace(options, **local_paths(files))
    with FmuPlant(options=options, measured=measured) as plant:
        found = [plant.changed_input_responses(about, changes, outputs, samples) for changes in change_sets]
    return [responses for _, responses, _ in found], sum(steps for _, _, steps in found)


def worker_count() -> int:
    """The processors this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def changed_responses(plant, about: np.ndarray, change_sets: list[np.ndarray], outputs: list[str] | tuple[str, ...],
                      workers: int = 1, cluster=None):
    """``FmuPlant.changed_input_responses`` for each change in
    ``change_sets`` (each of shape (m,), the inputs' units), over
    ``workers`` local processes, or this process and every slot of a Dask
    ``cluster`` (``pyilc.cluster.Cluster``; the plant's files shipped to its
    workers): each opens the plant once and simulates, for every change, a
    range of samples of equal cost (``balanced_ranges``), this process the
    first. In this process alone where the FMU cannot save its states (every
    changed trial is a whole one). The responses are the same numbers
    however they are shared out.

    Returns
    -------
    trial : Trial
        The trial on ``about``.
    responses : list of ndarray, shape (N, m, N+1, p)
        One per change, in the order of ``change_sets``.
    steps : int
        The FMU steps simulated, in every process.
    """
    if _in_this_process_only(plant, workers, cluster):
        found = [plant.changed_input_responses(about, changes, outputs) for changes in change_sets]
        return found[0][0], [responses for _, responses, _ in found], sum(steps for _, _, steps in found)
    arguments = (plant.options, plant.recorded, about, change_sets, list(outputs))
    if cluster is not None:
        ranges = balanced_ranges(plant.options.n_steps, cluster.slots() + 1)
        files = cluster.ship(plant.options.files())
        return _shared_out(plant, arguments, ranges, lambda samples: cluster.submit(_columns_in_a_worker, *arguments,
                                                                                   samples, files))
    # imported here, not with the module: a run that never linearises in parallel does not pay for its start-up
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    ranges = balanced_ranges(plant.options.n_steps, workers)
    with ProcessPoolExecutor(len(ranges) - 1, mp_context=get_context("spawn")) as pool:
        return _shared_out(plant, arguments, ranges,
                           lambda samples: pool.submit(_columns_in_a_worker, *arguments, samples))


def _in_this_process_only(plant, workers: int, cluster) -> bool:
    return plant.rewind_method != "state" or (cluster is None and workers <= 1)


def columns_ran_in(plant, workers: int, cluster=None) -> str:
    """Where ``changed_responses`` simulates the changed trials, in words (for the law's details)."""
    if plant.rewind_method != "state":
        return "this process (the FMU cannot save its states: each column is a whole trial from the start)"
    if _in_this_process_only(plant, workers, cluster):
        return "this process"
    if cluster is not None:
        return (f"this process and the {cluster.slots()} worker threads of the Dask scheduler "
                f"{cluster.address or 'of a local cluster'}")
    return f"{workers} local processes"


def _shared_out(plant, arguments, ranges, submit):
    """``changed_responses`` over ``ranges``: the first in this process, each other one submitted (``submit(samples)``
    gives a future of ``_columns_in_a_worker``'s result)."""
    _, _, about, change_sets, outputs = arguments
    pending = [submit(samples) for samples in ranges[1:]]
    found = [plant.changed_input_responses(about, changes, outputs, ranges[0]) for changes in change_sets]
    parts = [[responses] for _, responses, _ in found]
    steps = sum(more for _, _, more in found)
    for future in pending:
        responses, more = future.result()
        for part, piece in zip(parts, responses):
            part.append(piece)
        steps += more
    return found[0][0], [np.concatenate(part) for part in parts], steps


def parallel_workers(trial_s: float, samples: int, changed_steps: int) -> int:
    """The processes a linearisation of ``changed_steps`` FMU steps is worth,
    from ``trial_s`` (s), the wall time of one trial of ``samples`` steps in
    this process: the processors this process may use, or 1 below
    ``PARALLEL_MIN_SECONDS``."""
    return worker_count() if trial_s / samples * changed_steps >= PARALLEL_MIN_SECONDS else 1


def linearise_along(plant, about: np.ndarray, outputs: list[str] | tuple[str, ...],
                    workers: int | None = None, cluster=None) -> TrajectoryModel:
    """The plant (an ``FmuPlant``) linearised along its trial on ``about``
    ((N+1, m), the inputs' units): ``TrajectoryModel`` of ``outputs``, its
    changed trials shared out over ``workers`` processes
    (``changed_responses``; by default ``parallel_workers`` of the trial's
    wall time), or over a Dask ``cluster`` (``pyilc.cluster.Cluster``) and
    this process.

    Raises
    ------
    IdentificationError
        An input's change moves none of the outputs, or the FMU failed along
        a changed trial.
    """
    about = np.asarray(about, dtype=float)
    n, m = plant.options.n_steps, len(plant.options.inputs)
    start = time.perf_counter()
    trial = plant.run_trial(about)
    trial_s = time.perf_counter() - start
    # under a rate limit the changes are probes about the inputs the trial applied (changed_input_responses)
    probed = trial.u if plant.input_rate_steps is not None else about
    changes, scheme, measured = choose_changes(plant, probed, outputs, trial.columns(outputs))
    change_sets = [changes, -changes] if scheme == "central" else [changes]
    if workers is None:
        workers = parallel_workers(trial_s, n, len(change_sets) * m * n * (n + 1) // 2)
    try:
        trial, found, steps = changed_responses(plant, about, change_sets, outputs, workers, cluster)
        measured["columns_ran_in"] = columns_ran_in(plant, workers, cluster)
    except PlantError as exc:
        raise IdentificationError(f"linearising along the trial: {exc}") from None
    # each divided by its own change: the mean of the two is (y(u + c) - y(u - c)) / 2c
    responses = found[0] if len(found) == 1 else (found[0] + found[1]) / 2
    for i, name in enumerate(plant.options.inputs):
        still = [j for j in range(n) if not np.any(responses[j, i])]
        if len(still) == n:
            raise IdentificationError(
                f"input {name} moves none of the tracked outputs ({', '.join(outputs)}) at any sample of this trial "
                f"(t = 0 to {(n - 1) * plant.options.step_size:g} s): a dead zone all along it? Start past it with a "
                "warm start (law.initial_input_file, e.g. a PD-family run's u_final.csv)")
        if still:
            measured.setdefault("inputs_that_move_nothing", {})[name] = \
                [round(still[0] * plant.options.step_size, 12), round(still[-1] * plant.options.step_size, 12)]
    chosen = measured.pop("experiments")  # the trial on about and the columns that chose the change
    experiments = chosen + (1 + n * m) * (2 if scheme == "central" else 1)
    return TrajectoryModel(plant.options.step_size, about, tuple(outputs), responses,
                           trial.columns(outputs), changes, scheme, measured, experiments, steps + chosen * n)
