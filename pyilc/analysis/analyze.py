"""Know before you run: the lifted (trial-domain) model of the plant and what
it predicts for a learning law.

The plant is linear, so a trial is ``y = G u`` with G the lower-triangular
Toeplitz matrix of its pulse response (identified on the plant itself,
through the plant wrapper), and a PD feedback inside the trial is
``u = ff + C (r - G_o u)``. A law with a fixed factor then maps the input of
one trial to the next affinely, ``u_{i+1} = T u_i + b``: its spectral radius
decides asymptotic convergence, its 2-norm monotonic convergence of the
input, and iterating it predicts every trial's error exactly.

Predictions run the law's own code on the lifted model (only the FMU is
replaced), so for the linear plant they equal an actual run to round-off.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs, svds
from tqdm import tqdm

from ..embedded_python import import_ahead
from ..errors import ConfigError
from ..experiment.arm import MARKOV_VARIABLES
from ..experiment.setup import Experiment, build_law, initial_input, norm_optimal_q_filter, within_actuator
from ..experiment.trials import TrialOutcome, run_trials
from ..laws import LearningLaw, NormOptimalLaw, PDLaw, TrialData
from ..laws.registry import AnalysisSetting, LawAnalysis, law_entry
from ..model.lifted import (SUPERPOSITION_AMPLITUDE, LiftedPlant, LiftedTrials, closed_loop_filter,
                            identify, linear_pd_of)
from ..plant.options import PlantOptions
from ..run.history import settled_column
from ..run.plots import subplots, with_unit
from ..signals import SETTLED_AFTER_S, causal_convolution, causal_convolution_transpose, causal_inverse, common_unit

import_ahead("scipy.signal")  # the identification convolves with it

__all__ = ["Analysis", "FrequencyCheck", "LiftedPlant", "LiftedRun", "NormOptimalFloor", "Prediction", "TrialMap",
           "analyze", "identify", "spectral_radius", "two_norm"]


@dataclass
class Prediction:
    """Predicted error of each trial over all tracked outputs (their unit),
    the settled RMS from the configuration's ``settled_after_s`` on."""

    rms_error: np.ndarray
    max_abs_error: np.ndarray
    rms_error_settled: np.ndarray


def predicted_errors(model_plant, law: LearningLaw, reference: np.ndarray, outputs, trials: int,
                     settled_after_s: float = SETTLED_AFTER_S) -> Prediction:
    """The errors of ``trials`` trials of ``law`` on a model in the plant's place (``LiftedTrials``,
    ``model.trajectory.LinearisedTrials``), through the same trial loop as a real run; the settled RMS from
    ``settled_after_s`` (s) on."""
    sizes = []

    def keep(outcome: TrialOutcome) -> None:
        sizes.append(outcome.size)

    run_trials(model_plant, law, reference, outputs, trials, on_trial=keep, settled_after_s=settled_after_s)
    return Prediction(np.array([m.rms_error for m in sizes]), np.array([m.max_abs_error for m in sizes]),
                      np.array([m.rms_error_settled for m in sizes]))


class LiftedRun:
    """Runs a law on the lifted model instead of the FMU, through the same
    trial loop as a real run (``experiment.trials.run_trials``).

    Parameters
    ----------
    lifted : LiftedPlant
    reference : ndarray, shape (N+1, p) or (N+1,)
        y_d of the tracked outputs.
    outputs : str or tuple[str, ...]
        The tracked outputs.
    output_names : tuple[str, ...]
        Every recorded output, in the order a law's feedback sees them (its
        ``feedback_indices`` refer to these).
    settled_after_s : float
        Where the predictions' settled RMS starts, s.
    """

    def __init__(self, lifted: LiftedPlant, reference: np.ndarray, outputs: str | tuple[str, ...],
                 output_names: tuple[str, ...], settled_after_s: float = SETTLED_AFTER_S):
        self.lifted = lifted
        self.settled_after_s = settled_after_s
        reference = np.asarray(reference, dtype=float)
        self.reference = reference[:, None] if reference.ndim == 1 else reference
        self.outputs = (outputs,) if isinstance(outputs, str) else tuple(outputs)
        self.output_names = tuple(output_names)
        n = lifted.n
        self.options = PlantOptions(step_size=lifted.step_size, stop_time=(n - 1) * lifted.step_size,
                                    inputs=[f"u{i}" for i in range(lifted.inputs)], tracked=list(self.outputs),
                                    record=[])
        self.plant = LiftedTrials(lifted, self.options, self.output_names)

    def run(self, law: LearningLaw, trials: int) -> Prediction:
        """Predicted errors of ``trials`` trials of ``law`` from zero input."""
        return predicted_errors(self.plant, law, self.reference, self.outputs, trials, self.settled_after_s)

    def trial_map(self, law: PDLaw) -> LinearOperator:
        """The linear part T of ``u_{i+1} = T u_i + b`` for a fixed-factor PD law
        (angle ``none``) on the inputs u[0..N-1], as an operator with its
        transpose, never stored: one input and one tracked output.

        With the feedback solved for the input (M u = ff + C r, M = I + C G_o
        the closed-loop filter) and F(u, e) the law's feed-forward,
        T = M^-1 F(I, -G_t): a product is the law's own ``feedforward`` on one
        trial, G_t and M^-1 as FFT convolutions (M^-1 by its pulse
        response, ``causal_inverse``), O(N log N); the transpose uses the
        law's ``feedforward_transpose``."""
        if self.lifted.inputs != 1 or len(self.outputs) != 1:
            raise ValueError(f"the trial map is built for one input and one tracked output, not "
                             f"{self.lifted.inputs} and {len(self.outputs)}")
        n = self.lifted.n
        g = self.lifted.pulse(self.outputs[0])
        pd = linear_pd_of(law.feedback([], self.reference))
        inverse = None if pd is None else causal_inverse(
            closed_loop_filter(pd, self.lifted.pulse(self.output_names[pd.indices[0]])), n)

        # The last sample of u never acts on an output and the plant records it as
        # a copy of the one before, so the map acts on u[0..N-1]:
        # T = R T_full E, E extending by that copy, R dropping the last sample.
        def matmat(v):
            x = np.vstack([v, v[-1:]])
            ff = law.feedforward([TrialData(x, np.zeros_like(x), -causal_convolution(g, x))], n, x.shape[1])
            u = ff if inverse is None else causal_convolution(inverse, ff)
            return u[:-1]

        def rmatvec(w):
            x = np.r_[np.ravel(w), 0.0]
            x = x if inverse is None else causal_convolution_transpose(inverse, x)
            on_u, on_e = law.feedforward_transpose(x)
            y = on_u - causal_convolution_transpose(g, on_e)
            y[-2] += y[-1]
            return y[:-1]

        return LinearOperator((n - 1, n - 1), matvec=lambda v: matmat(np.reshape(v, (-1, 1)))[:, 0],
                              matmat=matmat, rmatvec=rmatvec, dtype=float)


def frequency_gains(T: LinearOperator, step_size: float, frequencies_hz: np.ndarray) -> np.ndarray:
    """|T(f)|: the trial map's gain for a sinusoidal input change of each
    frequency, measured on the lifted map itself. T is applied to cos(2 pi f t)
    and the response's amplitude at f is fitted on the middle half of the
    horizon, away from the ends: in the steady state this is
    |Q (1 - L P) / (1 + C P)| for the laws with feedback, |Q (1 - L P)| without."""
    n = T.shape[0]
    t = np.arange(n) * step_size
    middle = slice(n // 4, 3 * n // 4)
    gains = []
    for f in frequencies_hz:
        w = 2 * np.pi * f
        response = T @ np.cos(w * t)
        basis = np.column_stack([np.cos(w * t[middle]), np.sin(w * t[middle])])
        coef, *_ = np.linalg.lstsq(basis, response[middle], rcond=None)
        gains.append(float(np.hypot(*coef)))
    return np.array(gains)


@dataclass
class FrequencyCheck:
    """|T(f)| per frequency (Hz) and the frequencies where it is not below 1."""

    frequencies_hz: list[float]
    gain: list[float]
    fails_at_hz: list[float]


def frequency_check(T: LinearOperator, step_size: float, points: int = 40) -> FrequencyCheck:
    """|T(f)| on a log grid from 4 periods per horizon to a quarter of the
    sample rate, and the frequencies where it is not below 1."""
    horizon = T.shape[0] * step_size
    frequencies = np.geomspace(4.0 / horizon, 0.25 / step_size, points)
    gains = frequency_gains(T, step_size, frequencies)
    return FrequencyCheck([float(f) for f in frequencies], [float(g) for g in gains],
                          [float(f) for f, g in zip(frequencies, gains) if g >= 1.0])


@dataclass
class TrialMap:
    """The trial-to-trial map of the input at one frozen angle factor: its
    spectral radius (asymptotic convergence below 1) and 2-norm (monotone
    convergence of the input below 1), the paper's rho1 and rho2 (eq. 19,
    read for the velocity) and the frequency check."""

    factor: float
    spectral_radius: float
    two_norm: float
    converges: bool
    monotone_in_input: bool
    rho1: float | None
    rho2: float | None
    frequency_check: FrequencyCheck


@dataclass
class NormOptimalFloor:
    """The error norm-optimal ILC reaches on the same plant after ``trials``
    trials with relative weight ``weight`` (the tracked outputs' unit)."""

    trials: int
    weight: float
    rms_error: float
    max_abs_error: float
    rms_error_settled: float


@dataclass
class Analysis:
    """What ``analyze`` finds for a configuration's law on its plant.
    ``to_dict`` is ``analysis.json``.

    Attributes
    ----------
    law : str
        The law's name.
    step_size : float
        h, s.
    samples : int
        N + 1.
    inputs, outputs : list of str
        The driven inputs and the tracked outputs.
    units : dict of str to str
        Each one's unit, as the FMU declares it.
    markov_parameter_velocity : dict of str to float
        Per recorded output, the first Markov parameter of its velocity:
        the exact one where the FMU has it, else the estimate (output unit
        per s^2 per input unit).
    markov_parameter_estimated, markov_parameter_exact : dict of str to float
        The estimate 2 g[1] / h^2, and the FMU's exact value where it has one.
    predicted : Prediction
        The error of every trial on the lifted model (``rms_error``,
        ``max_abs_error``, ``rms_error_settled``: arrays, the tracked
        outputs' unit).
    prediction_exact : bool
        The prediction follows a fixed map, exact for a linear plant.
    notes : list of str
        What the figures leave out or assume.
    norm_optimal_floor : NormOptimalFloor
        The error norm-optimal ILC reaches on the same model.
    trial_maps : list of TrialMap
        One per frozen factor (empty for a law without them, or with more
        than one channel: see ``notes``).
    error_map_two_norm : float or None
        For norm-optimal ILC without a Q filter, |E| of e_(i+1) = E e_i.
    trajectory_model : dict or None
        For a law on the trajectory model, how the plant was linearised
        along its first trial (the changes, the differences' scheme, the
        simulations and FMU steps it took); None for the pulse model.
    settled_after_s : float
        Where the settled RMS errors start, s.

    Examples
    --------
    >>> import pyilc
    >>> analysis = pyilc.analyze(pyilc.from_dict({"trials": 2, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}}))
    >>> analysis.law, analysis.samples, analysis.units["tip_angle"], len(analysis.predicted.rms_error)
    ('ocl-pd-beta', 1001, 'rad', 2)
    >>> sorted(analysis.to_dict())[:3]  # analysis.json's keys
    ['inputs', 'law', 'markov_parameter_estimated']
    """

    law: str
    step_size: float
    samples: int
    inputs: list[str]
    outputs: list[str]
    units: dict[str, str]
    markov_parameter_velocity: dict[str, float]
    markov_parameter_estimated: dict[str, float]
    markov_parameter_exact: dict[str, float]
    predicted: Prediction
    prediction_exact: bool
    notes: list[str]
    norm_optimal_floor: NormOptimalFloor
    trial_maps: list[TrialMap] = dataclasses.field(default_factory=list)
    error_map_two_norm: float | None = None
    trajectory_model: dict | None = None
    settled_after_s: float = SETTLED_AFTER_S

    @property
    def worst_spectral_radius(self) -> float | None:
        return max((m.spectral_radius for m in self.trial_maps), default=None)

    @property
    def worst_two_norm(self) -> float | None:
        return max((m.two_norm for m in self.trial_maps), default=None)

    @property
    def monotone_in_error(self) -> bool | None:
        """|e| never grows (norm-optimal ILC: strictly < 1 in exact arithmetic)."""
        return None if self.error_map_two_norm is None else self.error_map_two_norm <= 1.0 + 1e-12

    def plot(self):
        """Predicted RMS and max |e| per trial with the norm-optimal floor, a matplotlib ``Figure``
        (``analysis.png``)."""
        fig, ax = subplots(figsize=(7, 4.2))
        rms, mx = self.predicted.rms_error, self.predicted.max_abs_error
        trials = range(1, len(rms) + 1)
        ax.semilogy(trials, rms, marker="o", ms=3, label="predicted RMS")
        ax.semilogy(trials, mx, marker="s", ms=3, label="predicted max |e|")
        floor = self.norm_optimal_floor
        ax.axhline(floor.rms_error, color="k", ls="--", lw=1, label=f"norm-optimal floor (RMS, {floor.trials} trials)")
        ax.set_xlabel("trial")
        ax.set_ylabel(with_unit("tracking error", common_unit(self.units, self.outputs)))
        ax.set_title(f"{self.law}: lifted-model prediction")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        return fig

    def to_dict(self) -> dict:
        """The JSON form, ``analysis.json``."""
        floor = self.norm_optimal_floor
        out = {
            "law": self.law, "step_size": self.step_size, "samples": self.samples, "inputs": self.inputs,
            "outputs": self.outputs, "units": self.units,
            "markov_parameter_velocity": self.markov_parameter_velocity,
            "markov_parameter_estimated": self.markov_parameter_estimated,
            "markov_parameter_exact": self.markov_parameter_exact,
            "predicted": as_dict(self.predicted),
            "predicted_rms": [float(x) for x in self.predicted.rms_error],
            "predicted_max_abs_error": [float(x) for x in self.predicted.max_abs_error],
            "prediction_exact": self.prediction_exact, "notes": self.notes, "settled_after_s": self.settled_after_s,
            "norm_optimal_floor": {"trials": floor.trials, "weight": floor.weight, "rms": floor.rms_error,
                                   "max_abs_error": floor.max_abs_error,
                                   settled_column("rms", self.settled_after_s): floor.rms_error_settled},
        }
        if self.trial_maps:
            out["trial_map"] = [dataclasses.asdict(m) for m in self.trial_maps]
            out["worst_spectral_radius"] = self.worst_spectral_radius
            out["worst_two_norm"] = self.worst_two_norm
        if self.error_map_two_norm is not None:
            out["error_map_two_norm"] = self.error_map_two_norm
            out["monotone_in_error"] = self.monotone_in_error
        if self.trajectory_model is not None:
            out["trajectory_model"] = self.trajectory_model
        return out

    @classmethod
    def from_dict(cls, d: dict) -> "Analysis":
        """The analysis ``to_dict`` wrote."""
        floor = d["norm_optimal_floor"]
        settled_after_s = d["settled_after_s"]
        maps = [TrialMap(**{**m, "frequency_check": FrequencyCheck(**m["frequency_check"])})
                for m in d.get("trial_map", [])]
        return cls(d["law"], d["step_size"], d["samples"], d["inputs"], d["outputs"], d["units"],
                   d["markov_parameter_velocity"], d["markov_parameter_estimated"], d["markov_parameter_exact"],
                   Prediction(**{k: np.array(v) for k, v in d["predicted"].items()}), d["prediction_exact"],
                   d["notes"], NormOptimalFloor(floor["trials"], floor["weight"], floor["rms"],
                                                floor["max_abs_error"], floor[settled_column("rms", settled_after_s)]),
                   maps, d.get("error_map_two_norm"), d.get("trajectory_model"), settled_after_s)


EXPLICIT_LIMIT = 2500
"""Largest lifted size (samples, m N) for which the trial map is built as a
matrix and norm-optimal ILC's error-map norm computed exactly."""

def spectral_radius(T: LinearOperator) -> float:
    """Largest |eigenvalue| of T.

    Trial maps are far from normal (near-triangular Toeplitz matrices with
    long Jordan-like chains), so an eigensolver returns the eigenvalues of a
    slightly perturbed matrix, which can be far off. Up to ``EXPLICIT_LIMIT``
    samples T is built explicitly: when it is lower triangular the exact
    answer is the largest |diagonal entry|; otherwise LAPACK's eigenvalues.
    Beyond that, ARPACK (power iteration if it does not converge). The
    predicted errors per trial are exact either way.
    """
    n = T.shape[0]
    if n <= EXPLICIT_LIMIT:
        matrix = T @ np.eye(n)
        scale = np.abs(matrix).max()
        if np.abs(np.triu(matrix, 1)).max() <= 1e-13 * max(scale, 1.0):
            return float(np.abs(np.diag(matrix)).max())
        return float(np.abs(np.linalg.eigvals(matrix)).max())
    try:
        values = eigs(T, k=1, which="LM", return_eigenvectors=False, maxiter=5000, tol=1e-8, v0=start_vector(n))
        return float(np.abs(values).max())
    except ArpackNoConvergence as exc:
        if len(exc.eigenvalues):
            return float(np.abs(exc.eigenvalues).max())
        v = start_vector(n)
        for _ in range(500):
            w = T @ v
            v = w / np.linalg.norm(w)
        return float(np.linalg.norm(T @ v))


def two_norm(T: LinearOperator) -> float:
    """Largest singular value of T."""
    return float(svds(T, k=1, return_singular_vectors=False, tol=1e-8, v0=start_vector(min(T.shape)))[0])


def start_vector(n: int) -> np.ndarray:
    """ARPACK's start vector, seeded, so that an analysis repeats to the last
    digit (ARPACK's own is random)."""
    return np.random.default_rng(0).standard_normal(n)


def floor_options(config) -> dict:
    """The options of the norm-optimal floor ``analyze`` reports: the run's own where its law is norm-optimal, else
    norm-optimal's defaults (``weight``, ``solver``)."""
    return config.law.options if config.law.name == "norm-optimal" else law_entry("norm-optimal").option_defaults()


def analyze_along_trajectory(config, trials: int, progress: bool = False) -> Analysis:
    """``analyze`` for a law on the trajectory model (``law.options.linearisation =
    "trajectory"``): the plant linearised along its first trial (G_0, about
    the first trial's input), and the law's own update run on y = y_0 + G_0
    (u - u_0) for ``trials`` trials, its floor norm-optimal ILC's on the same
    G_0. With ``law.options.model_update = "once"`` that is the model the run solves
    on; with ``"every-trial"`` the run linearises again along every trial, so
    the prediction of trial 2 is its first step's (which the run's
    ``law_details.predictions`` records beside the trial it gave), and the
    later ones hold G_0. No line search: the predicted errors are the
    model's, which the run's safeguard does not need there."""
    from ..laws.gradient import GradientLaw
    from ..model.trajectory import LinearisedTrials, linearise_along
    from ..run.runner import check_memory
    check_memory(config)
    options, outputs = config.plant, list(config.plant.tracked)
    m, p = len(options.inputs), len(outputs)
    bar = tqdm(total=3, unit="stage", desc="analyze", leave=False, disable=not progress or None)
    with Experiment(config) as experiment:
        plant = experiment.plant
        start = initial_input(config)
        about = np.zeros((options.n_steps + 1, m)) if start is None else start
        model = linearise_along(plant, about, outputs)
        units = {name: plant.unit(name) for name in [*outputs, *options.inputs]}
        reference = experiment.reference
    bar.update()  # linearised
    linearised = LinearisedTrials(model, dataclasses.replace(options, record=[], fixed_inputs={}, exogenous_file=""))
    lifted = linearised.lifted
    gain = lifted.gain
    law = config.law

    def on_the_model(learning: LearningLaw, q_filter=None) -> LearningLaw:
        learning.initial_input, learning.q_filter = start, q_filter
        return within_actuator(learning, config)

    def norm_optimal(q_filter=None) -> LearningLaw:
        return on_the_model(NormOptimalLaw.on_matrix(gain, m, p, options.step_size, floor["weight"]), q_filter)

    floor = floor_options(config)
    q_filter = norm_optimal_q_filter(config)  # the law's, as the run applies it; the floor has none
    if law.name == "norm-optimal":
        learning = norm_optimal(q_filter)
    else:
        learning = on_the_model(GradientLaw("gradient", lifted, options.step_size, law.options["step"],
                                            lifted.gain_squared()), q_filter)
    settled = config.settled_after_s
    prediction = predicted_errors(linearised, learning, reference, outputs, trials, settled)
    bar.update()  # predicted
    floor_errors = predicted_errors(linearised, norm_optimal(), reference, outputs, 100, settled)
    bar.close()
    facts = model.details()
    notes = [f"the predictions are on the plant linearised along the first trial (G_0: {facts['scheme']} differences "
             f"of {', '.join(f'{c:.3g}' for c in facts['changes'])} in the input's unit, {facts['experiments']} "
             f"simulations, {facts['fmu_steps']:,} FMU steps); each trial is y_0 + G_0 (u - u_0)"]
    if law.model_update == "every-trial":
        notes.append("law.options.model_update = every-trial: the run linearises again along every trial, so only "
                     "trial 2's "
                     "prediction is its first step's; pyilc run records each step's prediction beside the trial it "
                     "gave (summary.json law_details.predictions)")
    if options.input_limits() is not None:
        notes.append("the linearised trials do not clip at plant.input_min / input_max; the law keeps its inputs "
                     "inside them")
    return Analysis(law.name, options.step_size, options.n_steps + 1, list(options.inputs), outputs, units, {}, {}, {},
                    prediction, law.model_update == "once" and q_filter is None, notes,
                    NormOptimalFloor(100, floor["weight"], float(floor_errors.rms_error[-1]),
                                     float(floor_errors.max_abs_error[-1]),
                                     float(floor_errors.rms_error_settled[-1])),
                    trajectory_model=facts, settled_after_s=settled)


def as_dict(prediction: Prediction) -> dict[str, list[float]]:
    return {k: [float(x) for x in v] for k, v in dataclasses.asdict(prediction).items()}


def analyze(config, trials: int | None = None, factors: tuple[float, ...] = (0.5, 1.0, 2.0),
            cache_dir: Path | None = None, progress: bool = False) -> Analysis:
    """The analysis of ``config``'s law on its plant.

    Predicted errors per trial (the law's own code on the lifted model: exact
    for a linear plant and a fixed-factor law) and the floor norm-optimal
    ILC reaches on the same plant, for any number of inputs and outputs.
    What else is reported comes from the law's registry entry (its
    ``analyse`` hook, ``laws.registry.LawAnalysis``): for the PD family with
    one input and one tracked output the paper's rho1, rho2 (eq. 19, read
    for the velocity; see ``PDLaw.paper_rho``) and the spectral radius,
    2-norm and frequency check of the trial-to-trial map T of the input (for
    ``ocl-pd-beta`` at each frozen factor in ``factors``, the range of
    1 + cos b being [0, 2]; with more channels ``notes`` says they are left
    out); for norm-optimal ILC without a Q filter the 2-norm of its error map
    (below 1: the error falls monotonically). ``progress`` shows a progress
    bar of the stages on a terminal.

    Parameters
    ----------
    config : RunConfig
    trials : int, optional
        Trials to predict (default ``config.trials``).
    factors : tuple of float
        The frozen angle factors 1 + cos b whose trial maps are analysed,
        each in [0, 2].
    cache_dir : Path, optional
        Where the identification is kept and reused.
    progress : bool
        Draw a progress bar of the stages on a terminal.

    Returns
    -------
    Analysis
        The predicted errors per trial (the tracked outputs' unit), the
        norm-optimal floor, the trial maps and notes.

    Raises
    ------
    ConfigError
        Factors outside [0, 2], or a rate limit (the lifted model does not
        limit the rate).
    IdentificationError
        The plant refuses a pulse-response model, or (``law.linearisation
        = "trajectory"``, ``analyze_along_trajectory``) its linearisation
        along the first trial (the message says why and what to do).

    Examples
    --------
    On the linear arm the prediction is the run: compare ``learn``'s RMS
    errors for the same configuration, 0.4201, 0.2191, 0.1796 rad.

    >>> import pyilc
    >>> analysis = pyilc.analyze(pyilc.from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}}))
    >>> analysis.predicted.rms_error.round(4), analysis.prediction_exact
    (array([0.4201, 0.2191, 0.1796]), False)
    >>> [round(m.spectral_radius, 3) for m in analysis.trial_maps]  # at the factors 0.5, 1 and 2
    [0.865, ...]
    """
    if not factors or not all(0.0 <= f <= 2.0 for f in factors):
        raise ConfigError(f"angle factors {list(factors)} must be one or more values of 1 + cos b, in [0, 2]")
    if config.plant.input_rate_steps() is not None:
        raise ConfigError(f"plant.input_rate_max = {config.plant.input_rate_max!r}: analyze's predictions run the "
                          "law on the lifted model, which does not limit the input's rate as the plant does; run "
                          "the law with `pyilc run`")
    trials = trials or config.trials
    if config.law.linearisation == "trajectory":
        return analyze_along_trajectory(config, trials, progress)
    outputs = tuple(config.plant.tracked)
    bar = tqdm(total=3 + len(factors), unit="stage", desc="analyze", leave=False, disable=not progress or None)
    with Experiment(config, cache_dir) as experiment:
        plant = experiment.plant
        options = plant.options
        lifted = identify(plant, cache_dir, outputs, initial_input(config))
        units = {name: plant.unit(name) for name in [*outputs, *options.inputs]}
        lifted_run = LiftedRun(lifted, experiment.reference, outputs, plant.recorded, config.settled_after_s)
        law = build_law(config, plant, lifted=lifted, experiment_plant=lifted_run.plant)
        exact = plant.real_values([MARKOV_VARIABLES[n] for n in plant.recorded if n in MARKOV_VARIABLES])
        recorded = plant.recorded
        limited = plant.input_limits is not None
    bar.update()  # identified
    prediction = lifted_run.run(law, trials)
    bar.update()  # predicted
    one_channel = lifted.inputs == 1 and len(outputs) == 1
    notes = []
    estimated = {name: lifted.markov_parameter(name) for name in recorded} if lifted.inputs == 1 else {}
    markov_exact = {name: exact[MARKOV_VARIABLES[name]] for name in recorded
                    if MARKOV_VARIABLES.get(name) in exact}
    markov = {**estimated, **markov_exact}  # the exact value where the FMU has it
    entry = law_entry(config.law.name)
    setting = AnalysisSetting(lifted.inputs, len(outputs), tuple(factors), markov.get(outputs[0]) if one_channel
                              else None, EXPLICIT_LIMIT)
    part = entry.analyse(law, setting) if entry.analyse is not None else LawAnalysis()
    notes.extend(part.notes)
    maps: list[TrialMap] = []
    for frozen in part.frozen:
        T = lifted_run.trial_map(frozen.law)
        rho, norm = spectral_radius(T), two_norm(T)
        maps.append(TrialMap(frozen.factor, rho, norm, rho < 1, norm < 1, frozen.rho1, frozen.rho2,
                             frequency_check(T, options.step_size)))
        del T  # (N+1)^2 doubles a few times over: free before the next factor's map is built
        bar.update()
    if not markov_exact and one_channel:
        notes.append("the FMU has no exact first Markov parameter; rho1/rho2 use the estimate 2 g[1] / h^2")
    floor_setting = floor_options(config)
    floor_law = law if part.is_floor else NormOptimalLaw(
        lifted.block(outputs), options.step_size, floor_setting["weight"], solver=floor_setting["solver"])
    floor = lifted_run.run(floor_law, 100)
    bar.close()
    if lifted.superposition is not None:
        notes.append(f"the model is the plant's linearisation about its operating point: a pulse "
                     f"{SUPERPOSITION_AMPLITUDE:g} times the unit pulse, divided by {SUPERPOSITION_AMPLITUDE:g}, "
                     f"differs from the unit pulse's response by up to {100 * max(lifted.superposition):.2g} % of "
                     "it (0 % for a linear plant)")
    if lifted.free is not None:
        notes.append("with no driven input the plant moves (its fixed inputs); the predictions include that motion")
    if lifted.pulse_samples is not None:
        at = ", ".join(f"{k * options.step_size:g} s" for k in lifted.pulse_samples)
        notes.append(f"the plant did not respond linearly to pulses at t = 0, so they were applied where the input "
                     f"identified about is largest (t = {at}) and that response stands for every sample")
    if config.law.model_update == "every-trial":
        notes.append("law.options.model_update = every-trial: the run identifies the plant again before every "
                     "update; these "
                     "predictions hold the model identified before the first trial")
    if limited:
        notes.append("the predictions are the linear map's: they do not clip at plant.input_min / input_max, so a "
                     "trial that reaches a limit departs from them")
    return Analysis(config.law.name, options.step_size, lifted.n, list(options.inputs), list(outputs), units,
                    markov, estimated, markov_exact, prediction, part.prediction_exact, notes,
                    NormOptimalFloor(100, floor_setting["weight"], float(floor.rms_error[-1]),
                                     float(floor.max_abs_error[-1]), float(floor.rms_error_settled[-1])),
                    maps, part.error_map_two_norm, settled_after_s=config.settled_after_s)
