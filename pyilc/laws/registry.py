"""The learning laws pyilc knows: one ``LawEntry`` per law, the only place a
law's name is tied to what it is. Every command reads it: the configuration
(the law's defaults, its own ``law.options`` table, its checks), the set-up
(its builder), ``pyilc tune`` (its grid), ``pyilc export`` (the feedback its
controller carries) and the command line (the names it offers).

A new law is one module (its ``LearningLaw`` and a builder) and one call of
``register``::

    register(LawEntry("my-law", "one line for --help", build_my_law,
                      options={"gain": 0.5}, tune_grid={"gain": [0.25, 0.5, 1.0]}))

The analysis needs nothing more: ``pyilc analyze`` runs the law's own code
on the lifted model for its predictions. A law that has more to say (its
trial-to-trial map at frozen factors, the paper's rho1/rho2, the norm of its
error map, notes) gives its entry an ``analyse`` hook returning a
``LawAnalysis``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from ..errors import ConfigError, require
from . import (ANGLE_REALISATIONS, NORM_OPTIMAL_SOLVERS, PD_LAW_GAINS, GradientLaw, LearningLaw, LinearExperiments,
               NormOptimalLaw, PDGains, PDLaw, PulseModel, make_pd_law)
from ..signals import ZeroPhaseLowPass
from .realization import lifted_gain_squared


class LawSetup(Protocol):
    """What a law's builder may ask of the experiment it is set up in
    (``experiment.setup.build_law`` provides it): the run's ``experiment.config.RunConfig``
    (``config.law`` its law's keys, ``config.law.options`` its own), the
    step size h / s, and plain arrays and operators, nothing of FMI. (The
    registry imports nothing of the configuration: the configuration reads
    the registry.)"""

    config: Any
    step_size: float

    def q_filter(self, cutoff_hz: float) -> ZeroPhaseLowPass | None:
        """The zero-phase Q filter at ``cutoff_hz`` (None for 0)."""

    def pd_gains(self) -> PDGains:
        """The configured gains as m-by-p matrices."""

    def feedback_columns(self) -> list[int]:
        """The columns of ``law.feedback_outputs`` among the recorded outputs."""

    def pulse_response(self) -> np.ndarray:
        """The identified pulse responses of the tracked outputs, (N+1, p, m)."""

    def plant_experiments(self) -> LinearExperiments:
        """G v and G^T w from experiments on the plant itself."""


@dataclass(frozen=True)
class AnalysisSetting:
    """What a law's analysis hook is told of the lifted model ``pyilc analyze`` built.

    Attributes
    ----------
    inputs, outputs : int
        The model's channels, m and p.
    factors : tuple of float
        The angle factors asked for.
    markov : float or None
        The first Markov parameter of the tracked output's velocity (one
        channel only; the FMU's exact value where it has one, else the
        estimate 2 g[1] / h^2), output unit per input unit per s.
    explicit_limit : int
        The largest lifted size (m N) up to which ``analyze`` computes its
        figures exactly, from explicit matrices.

    Examples
    --------
    >>> import pyilc
    >>> setting = pyilc.AnalysisSetting(inputs=1, outputs=1, factors=(0.5, 1.0, 2.0), markov=0.0529, explicit_limit=2500)
    >>> setting.factors[1], setting.explicit_limit
    (1.0, 2500)
    """

    inputs: int
    outputs: int
    factors: tuple[float, ...]
    markov: float | None
    explicit_limit: int

    @property
    def one_channel(self) -> bool:
        return self.inputs == 1 and self.outputs == 1


@dataclass(frozen=True)
class FrozenLaw:
    """The law at one frozen factor, a fixed affine map of the input from
    trial to trial whose linear part ``analyze`` builds and measures.

    Attributes
    ----------
    factor : float
        The angle factor 1 + cos b, in [0, 2].
    law : LearningLaw
        The law with that factor fixed.
    rho1, rho2 : float or None
        The paper's convergence figures at that factor, where the law has them.

    Examples
    --------
    >>> import pyilc
    >>> law = pyilc.make_pd_law("p", pyilc.PDGains(psi2=0.1), step_size=0.001, lead_samples=50)
    >>> frozen = pyilc.FrozenLaw(1.0, law)
    >>> frozen.factor, frozen.rho1
    (1.0, None)
    """

    factor: float
    law: LearningLaw
    rho1: float | None = None
    rho2: float | None = None


@dataclass
class LawAnalysis:
    """What a law adds to ``pyilc analyze`` (its registry entry's ``analyse`` hook returns it).

    Attributes
    ----------
    frozen : list of FrozenLaw
        Laws whose trial maps to build (one input, one tracked output).
    notes : list of str
        Lines for the analysis' notes.
    error_map_two_norm : float or None
        |E| of e_{i+1} = E e_i where the law has one.
    error_map_exact : bool
        ``error_map_two_norm`` is computed exactly (not estimated).
    is_floor : bool
        The law is the norm-optimal floor of the plant itself (no second
        one is set up).
    prediction_exact : bool
        The predicted errors follow a fixed map (False for a law whose
        factors move with the trials).

    Examples
    --------
    >>> import pyilc
    >>> part = pyilc.LawAnalysis(notes=["what the figures leave out"])
    >>> part.frozen, part.error_map_two_norm, part.prediction_exact
    ([], None, True)
    """

    frozen: list[FrozenLaw] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    error_map_two_norm: float | None = None
    error_map_exact: bool = True
    is_floor: bool = False
    prediction_exact: bool = True


GridKey = str | tuple[str, ...]
"""A key of a tune grid: one law key, or several whose values go together
(``("psi1", "phi1")`` with pairs as values)."""


@dataclass(frozen=True)
class LearnerLaw:
    """A law as the learner FMU (``pyilc learner``) compiles it in, in plain arrays.

    Attributes
    ----------
    gains : dict of str to ndarray
        The PD gains (m-by-p), by name.
    used : tuple of str
        Which of them are the law's.
    lead : int
        The lead, samples.
    angle : bool
        The angle factors (``latest``) are applied.
    delay : int
        The feedback's delay, samples.
    feedback_columns : list of int
        The fed-back columns of the recorded outputs (empty: no feedback).
    q_filter : ZeroPhaseLowPass or None
    riccati : tuple of ndarray or None
        For norm-optimal ILC, its realisation and Riccati tables (A, B, C,
        gains K_k, solves J_k), instead of the gains.

    Examples
    --------
    >>> import pyilc
    >>> config = pyilc.from_dict({"trials": 2, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}})
    >>> with pyilc.open_plant(config) as plant:
    ...     law = pyilc.build_law(config, plant)
    >>> compiled = pyilc.law_entry("ocl-pd-beta").learner(law)
    >>> compiled.used, compiled.lead, compiled.angle, compiled.riccati
    (('psi1', 'phi1', 'psi2', 'phi2'), 50, True, None)
    """

    gains: dict[str, np.ndarray]
    used: tuple[str, ...]
    lead: int
    angle: bool
    delay: int
    feedback_columns: list[int]
    q_filter: ZeroPhaseLowPass | None
    riccati: tuple[np.ndarray, ...] | None = None


@dataclass(frozen=True)
class LawOption:
    """One key of a law's own (``[law.options]``, ``LawEntry.options``).

    Parameters
    ----------
    default
        Its value where a configuration leaves it out; a given value must be
        of the same kind.
    description : str
        What it means, with its unit (the configuration reference prints it).
    choices : tuple of str
        For a string key, the values it may take (empty: any).

    Examples
    --------
    >>> import pyilc
    >>> solver = pyilc.law_entry("norm-optimal").option("solver")
    >>> solver.default, solver.choices
    ('auto', ('auto', 'dense', 'riccati'))
    >>> pyilc.from_dict({"law": {"name": "norm-optimal", "options": {"solver": "lu"}}})
    Traceback (most recent call last):
    ...
    pyilc.errors.ConfigError: law.options.solver = 'lu' must be one of auto, dense, riccati
    """

    default: Any
    description: str = ""
    choices: tuple[str, ...] = ()


@dataclass(frozen=True)
class LawEntry:
    """One learning law.

    Parameters
    ----------
    name : str
        Its ``law.name``.
    summary : str
        One line for the command line's help and the docs.
    build : callable
        ``build(setup: LawSetup) -> LearningLaw``; a ValueError is reported
        as a ConfigError.
    defaults : mapping
        Its own values of the shared per-law keys (``experiment.config.LAW_PER_LAW_KEYS``),
        used where a configuration leaves them out; the lead as
        ``lead_time`` (s, the same law at any step size) or ``lead_samples``.
    options : mapping
        Keys of its own: the ``[law.options]`` table, each key's default
        or a ``LawOption`` (its default, meaning and choices); a given value
        is checked against the kind of its default and the choices.
    aliases : mapping
        Keys of ``[law]`` that earlier pyilc versions had for its options,
        each with the option it stands for (``norm_optimal_weight`` for
        norm-optimal's ``weight``): still accepted there, so configurations
        and run folders written before still load.
    learning_gains : tuple of str
        Gains it learns with: a configuration with all of them 0 is refused.
    feedback_gains : tuple of str
        The P and D gains of the feedback its controller carries (``pyilc
        export``); empty for a feed-forward law.
    tune_grid : mapping, optional
        ``pyilc tune``'s default grid: each key's values (a tuple of keys
        takes tuples of values); None when the law is not tuned.
    check : callable, optional
        ``check(config)`` raises ConfigError for what the law cannot run
        (``config`` a ``experiment.config.RunConfig``).
    analyse : callable, optional
        ``analyse(law, setting: AnalysisSetting) -> LawAnalysis``: what
        ``pyilc analyze`` reports of the law beyond its predicted errors.
    learner : callable, optional
        ``learner(law) -> LearnerLaw``: the built law as the learner FMU
        (``pyilc learner``) compiles it in (a ConfigError for a set-up it
        cannot run); None for a law the learner cannot run.
    imports : tuple of str
        Modules its run imports once the plant is open (scipy's, for the
        identification and the update; ``module:NAME`` for a native module
        it loads, ``RICCATI_STEP``); the set-up imports them before the FMU
        opens (``embedded_python``'s rule), and a run of a law without them
        does not pay for them.
    monotone : bool
        On the linear plant its model describes, with no Q filter, noise or
        disturbance, its RMS error never grows from one trial to the next
        (norm-optimal ILC; gradient ILC with a step in (0, 2); conjugate
        gradients, whose each trial minimises |e| over a larger subspace
        than the one before). Where a run
        of it grows the error, the plant is not that model, and the run
        says so (``run.runner.error_growth_note``).

    Examples
    --------
    >>> import pyilc
    >>> entry = pyilc.law_entry("p")
    >>> entry.learning_gains, entry.defaults["psi2"], entry.defaults["lead_time"]  # the lead in s
    (('psi2',), 0.1, 1.2)

    ``register`` shows a law of one's own.
    """

    name: str
    summary: str
    build: Callable[[LawSetup], LearningLaw]
    defaults: Mapping[str, Any] = field(default_factory=dict)
    options: Mapping[str, Any] = field(default_factory=dict)
    aliases: Mapping[str, str] = field(default_factory=dict)
    learning_gains: tuple[str, ...] = ()
    feedback_gains: tuple[str, ...] = ()
    tune_grid: Mapping[GridKey, Sequence] | None = None
    check: Callable[[Any], None] | None = None
    analyse: Callable[[LearningLaw, AnalysisSetting], LawAnalysis] | None = None
    learner: Callable[[LearningLaw], LearnerLaw] | None = None
    imports: tuple[str, ...] = ()
    monotone: bool = False

    def option(self, key: str) -> LawOption:
        """The option ``key`` as a ``LawOption`` (KeyError for a key the law does not have)."""
        value = self.options[key]
        return value if isinstance(value, LawOption) else LawOption(value)

    def option_defaults(self) -> dict[str, Any]:
        """Each of its options' default, by key."""
        return {key: self.option(key).default for key in self.options}


_LAWS: dict[str, LawEntry] = {}


def register(entry: LawEntry) -> LawEntry:
    """Add ``entry``; a name taken already is a ValueError.

    Parameters
    ----------
    entry : LawEntry
        The law's name, how it is built and its defaults.

    Returns
    -------
    LawEntry
        ``entry``, now known to every command (``pyilc run --law NAME``).

    Examples
    --------
    A law of one's own: here the P-type law under another name, with its
    own defaults for the keys of ``[law]``.

    >>> import pyilc
    >>> from pyilc.laws.registry import unregister
    >>> def build(setup):
    ...     law = setup.config.law
    ...     return pyilc.make_pd_law("p", setup.pd_gains(), setup.step_size, lead_samples=law.lead_samples)
    >>> defaults = {"psi1": 0.0, "phi1": 0.0, "psi2": 0.3, "phi2": 0.0, "lead_time": 0.05, "q_cutoff_hz": 0.0}
    >>> _ = pyilc.register(pyilc.LawEntry("my-p", "P-type ILC, psi2 = 0.3", build, defaults,
    ...                                   learning_gains=("psi2",)))
    >>> config = pyilc.from_dict({"trials": 2, "plant": {"stop_time": 1.0}, "law": {"name": "my-p"}})
    >>> config.law.psi2, len(pyilc.learn(config).history), "my-p" in pyilc.law_names()
    (0.3, 2, True)
    >>> unregister("my-p")
    """
    if entry.name in _LAWS:
        raise ValueError(f"a law named {entry.name!r} is registered already")
    _LAWS[entry.name] = entry
    return entry


def unregister(name: str) -> None:
    """Remove the law ``name`` (a test's own law, say)."""
    _LAWS.pop(name, None)


def law_names() -> tuple[str, ...]:
    """Every registered law's name, in the order of registration.

    Returns
    -------
    tuple of str

    Examples
    --------
    >>> import pyilc
    >>> pyilc.law_names()[:6]
    ('p', 'd', 'pd', 'cl-pd', 'ocl-pd', 'ocl-pd-beta')
    """
    return tuple(_LAWS)


def tunable_law_names() -> tuple[str, ...]:
    """The laws ``pyilc tune`` searches (those with a tune grid)."""
    return tuple(name for name, entry in _LAWS.items() if entry.tune_grid is not None)


def law_entry(name: str) -> LawEntry:
    """The entry of ``name`` (ConfigError listing the laws otherwise).

    Parameters
    ----------
    name : str

    Returns
    -------
    LawEntry

    Raises
    ------
    ConfigError
        No law of that name.

    Examples
    --------
    >>> import pyilc
    >>> pyilc.law_entry("norm-optimal").summary
    'norm-optimal ILC on the lifted model identified from the plant'
    >>> pyilc.law_entry("pid")
    Traceback (most recent call last):
    ...
    pyilc.errors.ConfigError: law.name = 'pid' must be one of p, d, pd, cl-pd, ocl-pd, ocl-pd-beta, norm-optimal, gradient, gradient-cg
    """
    try:
        return _LAWS[name]
    except KeyError:
        raise ConfigError(f"law.name = {name!r} must be one of {', '.join(_LAWS)}") from None


# ---- the built-in laws -----------------------------------------------------------------------------------------

def _build_pd(setup: LawSetup) -> LearningLaw:
    law = setup.config.law
    return make_pd_law(law.name, setup.pd_gains(), setup.step_size, law.lead_samples, law.options.get("angle"),
                       setup.feedback_columns(), setup.q_filter(law.q_cutoff_hz), law.feedback_delay_samples)


def _build_norm_optimal(setup: LawSetup) -> LearningLaw:
    law = setup.config.law
    pulse_response = setup.pulse_response()
    try:
        return NormOptimalLaw(pulse_response, setup.step_size, law.options["weight"],
                              setup.q_filter(law.options["q_cutoff_hz"]), law.options["solver"])
    except ValueError as exc:
        raise ConfigError(f"law.options.solver = {law.options['solver']!r}: {exc}") from None


def _analyse_pd(law: PDLaw, setting: AnalysisSetting) -> LawAnalysis:
    """The trial map at each frozen factor (the configured factors for the
    angle law, 1 for the others) with the paper's rho1/rho2; one channel only."""
    if not setting.one_channel:
        return LawAnalysis(notes=[f"trial map, rho1/rho2 and frequency check left out: they are built for one "
                                  f"input and one tracked output, this plant has {setting.inputs} and "
                                  f"{setting.outputs}"], prediction_exact=law.angle == "none")
    frozen = []
    for factor in setting.factors if law.angle != "none" else (1.0,):
        rho1, rho2 = law.paper_rho(setting.markov, factor)
        frozen.append(FrozenLaw(factor, law.with_factor(factor), rho1, rho2))
    return LawAnalysis(frozen, prediction_exact=law.angle == "none")


def _analyse_norm_optimal(law: NormOptimalLaw, setting: AnalysisSetting) -> LawAnalysis:
    """The realisation it runs on, and without a Q filter its error map's
    norm; then it is the plant's norm-optimal floor itself."""
    notes = []
    if law.solver_used == "riccati":
        r = law.details()["realisation"]
        notes.append(f"norm-optimal ILC on an order-{r['order']} realisation of the identified pulse responses "
                     f"(its pulse response within {r['pulse_error']:.2g} of the largest identified value)")
    if law.q_filter is not None:
        return LawAnalysis(notes=notes)
    norm, exact = law.error_map_two_norm(setting.explicit_limit, ERROR_MAP_POWER_ITERATIONS)
    if not exact:
        notes.append(f"error_map_two_norm estimated by {ERROR_MAP_POWER_ITERATIONS} power iterations (a lower "
                     f"bound: G's smallest singular values cluster at {law.samples + 1} samples)")
    return LawAnalysis(notes=notes, error_map_two_norm=norm, error_map_exact=exact, is_floor=True)


ERROR_MAP_POWER_ITERATIONS = 30
"""Power iterations that estimate norm-optimal ILC's error-map norm beyond
``AnalysisSetting.explicit_limit``."""


def _gradient_on_plant(config) -> bool:
    """Whether a gradient law gets G^T e from time-reversed plant experiments."""
    one_channel = (len(config.plant.inputs), len(config.plant.tracked)) == (1, 1)
    adjoint = config.law.options["adjoint"]
    return adjoint == "plant" or (adjoint == "auto" and one_channel)


def _build_gradient(setup: LawSetup) -> LearningLaw:
    law = setup.config.law
    on_plant = _gradient_on_plant(setup.config)
    block = setup.pulse_response() if law.name == "gradient" or not on_plant else None  # |G|^2, or the model
    experiments = setup.plant_experiments() if on_plant else PulseModel(block)
    return GradientLaw(law.name, experiments, setup.step_size, law.options.get("step", 1.0),
                       lifted_gain_squared(block) if law.name == "gradient" else None)


def _refuse_rate_limits(config) -> None:
    """The gradient laws on a pulse model refuse plant.input_rate_max: their steps and experiments do not bound the
    input's rate (norm-optimal ILC takes it: its pulses fit inside it and its QP has rows for it; gradient ILC on the
    trajectory model projects each step onto the limits and the rate limit, a QP, and its model's changes probe the
    FMU about the inputs the rate-limited trial applied)."""
    trajectory_gradient = config.law.name == "gradient" and config.law.options.get("linearisation") == "trajectory"
    if config.plant.input_rate_steps() is not None and not trajectory_gradient:
        raise ConfigError(f"plant.input_rate_max = {config.plant.input_rate_max!r}: {config.law.name} does not take "
                          "a rate limit yet; norm-optimal ILC, gradient ILC on the trajectory model (law.options."
                          "linearisation = \"trajectory\"), the PD-family laws and the plant honour it")


def _check_model_update(config) -> None:
    """A model identified again before every update needs something to identify it on: the trajectory model, or
    norm-optimal ILC's pulses (gradient ILC on pulses steps along one model or plant experiments)."""
    options = config.law.options
    require(options["model_update"] == "once" or config.law.name == "norm-optimal"
            or options["linearisation"] == "trajectory",
            f"law.options.model_update = {options['model_update']!r} is for norm-optimal ILC, and {config.law.name} "
            "ILC with law.options.linearisation = \"trajectory\" (on the pulse model it identifies once or runs "
            "plant experiments)")


def _check_norm_optimal(config) -> None:
    options = config.law.options
    require(options["weight"] > 0, f"law.options.weight = {options['weight']} must be > 0 (times |G|_2^2)")
    nyquist = 0.5 / config.plant.step_size
    require(0 <= options["q_cutoff_hz"] < nyquist, f"law.options.q_cutoff_hz = {options['q_cutoff_hz']} must be "
            f"in [0, {nyquist:g}) Hz (0 = no Q filter)")
    _check_model_update(config)


def _check_gradient(config) -> None:
    options = config.law.options
    if "step" in options:
        require(0 < options["step"] < 2, f"law.options.step = {options['step']} must be in (0, 2) (times "
                "1 / |G|^2; from 2 on the error grows along the plant's largest singular value)")
    if "model_update" in options:
        _check_model_update(config)
    _refuse_rate_limits(config)
    p = config.plant
    if options["adjoint"] == "plant" and (len(p.inputs), len(p.tracked)) != (1, 1):
        raise ConfigError(f"law.options.adjoint = \"plant\" (a time-reversed experiment) is for one input and one "
                          f"tracked output, not {len(p.inputs)} and {len(p.tracked)}: use \"model\"")


_OPEN_CLOSED_GRID = {("psi1", "phi1"): [(0.5, 0.02), (1.0, 0.05)], "psi2": [0.0], "phi2": [0.1, 0.15, 0.2, 0.3],
                     "lead_time": [0.3, 0.45], "q_cutoff_hz": [1.5, 2.0]}
_NO_FEEDBACK = {("psi1", "phi1"): [(0.0, 0.0)]}
MODEL_IMPORTS = ("scipy.linalg", "scipy.signal", "scipy.sparse")
"""What a model-based law's run imports: the identification's FFT
convolutions (``signals.causal_convolution``), the dense solver's Cholesky factor,
the realisation's matrix root and the constrained update's sparse QP."""
RICCATI_STEP = "pyilc.laws.realization:RICCATI"
"""The Riccati solver's native module (``ilc_riccati.h``), which norm-optimal ILC's update loads."""

_NOT_PD = {"psi1": 0.0, "phi1": 0.0, "psi2": 0.0, "phi2": 0.0, "lead_time": 0.0, "q_cutoff_hz": 0.0}
"""The shared per-law keys of the laws that use none of them (the model-based laws)."""

MODEL_UPDATES = ("once", "every-trial")
"""When a model-based law identifies its model (``law.options.model_update``): before the first trial, or again
before every update; the first is the default, also of a law without the option."""
LINEARISATIONS = ("pulse", "trajectory")
"""The model a model-based law uses (``law.options.linearisation``): pulse responses at one operating point,
time-invariant; or the plant linearised along the trial (``model.trajectory``), time-varying; the first is the
default, also of a law without the option."""
GRADIENT_ADJOINTS = ("auto", "plant", "model")
"""Where the gradient laws get G^T e: ``plant``, a time-reversed experiment on the plant (one input and one
output); ``model``, the identified pulse responses; ``auto``, plant where it applies, else model."""

_MODEL_OPTIONS = {
    "model_update": LawOption(
        MODEL_UPDATES[0],
        "When the law identifies its model (``MODEL_UPDATES``): ``once``, before the first trial, about the "
        "first trial's input; or ``every-trial``, again before every update, about the input the last trial applied "
        "(Newton-like ILC on a nonlinear plant: each update solves on the linearisation where the plant now is; its "
        "experiments are counted in ``history.csv``'s ``experiments``). Gradient ILC takes it on the trajectory "
        "model only.", MODEL_UPDATES),
    "linearisation": LawOption(
        LINEARISATIONS[0],
        "The model (``LINEARISATIONS``): ``pulse``, pulse responses about one input, time-invariant; or "
        "``trajectory``, the lifted Jacobian dy/du along the trial about its input (one simulation per sample and "
        "input, from the FMU state saved there where the FMU can save states). With ``model_update = "
        "\"every-trial\"``, linearised along every trial: Newton-type ILC, each update safeguarded (a step whose "
        "trial, simulated first, would raise the error is halved, up to 12 times).", LINEARISATIONS),
}
_MODEL_ALIASES = {"model_update": "model_update", "linearisation": "linearisation"}
_ADJOINT = LawOption("auto", "Where the law gets G^T e (``GRADIENT_ADJOINTS``): ``plant`` (a time-reversed "
                     "experiment; one input and one tracked output), ``model`` (the identified pulse responses) or "
                     "``auto`` (plant where it applies).", GRADIENT_ADJOINTS)
_NORM_OPTIMAL_OPTIONS = {
    "weight": LawOption(1e-10, "The input-change weight, relative to |G|_2^2 (> 0)."),
    "q_cutoff_hz": LawOption(0.0, "Its zero-phase Butterworth Q filter (order ``law.q_order``), Hz of one pass "
                             "(0: none)."),
    "solver": LawOption(
        "auto", "``riccati`` (a Riccati recursion on a state-space realisation of the identified pulse responses: "
        "O(N n^2) time), ``dense`` (the lifted matrices: O((m N)^3)) or ``auto`` (riccati where the realisation "
        "reproduces the pulse response to 1e-6, else dense up to m N = 8000).", NORM_OPTIMAL_SOLVERS),
    **_MODEL_OPTIONS}
_GRADIENT_OPTIONS = {
    "step": LawOption(1.0, "The step times 1 / |G|_2^2, in (0, 2)."), "adjoint": _ADJOINT, **_MODEL_OPTIONS}
_ANGLE = {"angle": LawOption("latest", "Causal realisation of the angle factors (``ANGLE_REALISATIONS``): "
                             "``latest`` (both factors from the latest completed pair of trials; factor 1 until two "
                             "trials exist; a zero norm gives cos b = 0) or ``none``.", ANGLE_REALISATIONS)}

# Each PD-family law's defaults come from `pyilc tune --law NAME --vary m_tip=0.1,0.3` on the default experiment
# (README, "Each law's defaults"); ocl-pd shares ocl-pd-beta's gains, so the two differ only by the angle factors.
_PD_LAWS = [
    ("p", "P-type learning (Arimoto): u += psi2 e, feed-forward only",
     {"psi1": 0.0, "phi1": 0.0, "psi2": 0.1, "phi2": 0.0, "lead_time": 1.2, "q_cutoff_hz": 1.5},
     {**_NO_FEEDBACK, "psi2": [0.05, 0.1, 0.2], "phi2": [0.0], "lead_time": [0.6, 0.9, 1.2],
      "q_cutoff_hz": [1.0, 1.5]}),
    ("d", "D-type learning (Arimoto): u += phi2 de/dt, feed-forward only",
     {"psi1": 0.0, "phi1": 0.0, "psi2": 0.0, "phi2": 0.2, "lead_time": 0.45, "q_cutoff_hz": 1.5},
     {**_NO_FEEDBACK, "psi2": [0.0], "phi2": [0.1, 0.2, 0.3], "lead_time": [0.3, 0.45, 0.6],
      "q_cutoff_hz": [1.0, 1.5]}),
    ("pd", "PD-type learning (Arimoto), feed-forward only",
     {"psi1": 0.0, "phi1": 0.0, "psi2": 0.1, "phi2": 0.1, "lead_time": 0.6, "q_cutoff_hz": 1.5},
     {**_NO_FEEDBACK, "psi2": [0.05, 0.1, 0.2], "phi2": [0.1, 0.2], "lead_time": [0.3, 0.6, 0.9],
      "q_cutoff_hz": [1.5]}),
    ("cl-pd", "closed-loop PD-ILC: the current trial's PD feedback, learned into the feed-forward",
     {"psi1": 5.0, "phi1": 0.1, "psi2": 0.0, "phi2": 0.0, "lead_time": 0.0, "q_cutoff_hz": 0.5},
     {("psi1", "phi1"): [(0.05, 0.5), (1.0, 0.5), (5.0, 0.1), (5.0, 0.5)], "psi2": [0.0], "phi2": [0.0],
      "lead_time": [0.0], "q_cutoff_hz": [0.5, 1.0]}),
    ("ocl-pd", "open-closed-loop PD-ILC: learning from the last trial and feedback in the current one",
     {"psi1": 0.5, "phi1": 0.02, "psi2": 0.0, "phi2": 0.2, "lead_time": 0.45, "q_cutoff_hz": 1.5},
     _OPEN_CLOSED_GRID),
    ("ocl-pd-beta", "open-closed-loop PD-ILC corrected by the angle between output vectors (the paper's)",
     {"psi1": 0.5, "phi1": 0.02, "psi2": 0.0, "phi2": 0.2, "lead_time": 0.45, "q_cutoff_hz": 1.5},
     _OPEN_CLOSED_GRID),
]

def _pd_learner(law: LearningLaw) -> LearnerLaw:
    """A PD-family law as the learner runs it: its gains, lead, angle, feedback and Q filter."""
    if not isinstance(law, PDLaw):
        raise TypeError(f"{type(law).__name__} is not a PD-family law")
    g = law.gains
    uses_feedback = g.used("psi1") or g.used("phi1")
    return LearnerLaw({k: getattr(g, k) for k in ("psi1", "phi1", "psi2", "phi2")}, PD_LAW_GAINS[law.name],
                      law.lead_samples, law.angle == "latest", law.feedback_delay,
                      law.feedback_indices if uses_feedback else [], law.q_filter)


def _norm_optimal_learner(law: LearningLaw) -> LearnerLaw:
    """Norm-optimal ILC as the learner runs it: the Riccati solver's realisation and gains, computed here and
    compiled in (the learner runs the two recursions of each update)."""
    if not isinstance(law, NormOptimalLaw):
        raise TypeError(f"{type(law).__name__} is not norm-optimal ILC")
    if law.solver_used != "riccati":
        raise ConfigError("law.options.solver: the learner runs norm-optimal ILC by its Riccati recursion, and "
                          "this plant's realisation was not good enough for it (pyilc run uses the dense solver); "
                          "run this law with `pyilc run`")
    if law.input_limits is not None:
        raise ConfigError("plant.input_min / input_max: the learner does not run norm-optimal ILC's constrained "
                          "update (a QP); run it with `pyilc run`, or use a PD-family law in the learner")
    tracker = law.riccati_tracker
    return LearnerLaw({}, (), 0, False, 0, [], law.q_filter,
                      (law.system.A, law.system.B, law.system.C, tracker.gains, tracker.solves))


for _name, _summary, _defaults, _grid in _PD_LAWS:
    _gains = PD_LAW_GAINS[_name]
    _beta = _name == "ocl-pd-beta"
    register(LawEntry(_name, _summary, _build_pd, _defaults, _ANGLE if _beta else {},
                      {"angle": "angle"} if _beta else {}, learning_gains=_gains,
                      feedback_gains=tuple(g for g in _gains if g in ("psi1", "phi1")), tune_grid=_grid,
                      analyse=_analyse_pd, learner=_pd_learner))
register(LawEntry("norm-optimal", "norm-optimal ILC on the lifted model identified from the plant",
                  _build_norm_optimal, _NOT_PD, _NORM_OPTIMAL_OPTIONS,
                  {"norm_optimal_weight": "weight", "norm_optimal_q_cutoff_hz": "q_cutoff_hz",
                   "norm_optimal_solver": "solver", **_MODEL_ALIASES},
                  check=_check_norm_optimal, analyse=_analyse_norm_optimal, learner=_norm_optimal_learner,
                  imports=(*MODEL_IMPORTS, RICCATI_STEP), monotone=True))
register(LawEntry("gradient", "gradient ILC: u += gamma G^T e", _build_gradient, _NOT_PD, _GRADIENT_OPTIONS,
                  {"gradient_step": "step", "gradient_adjoint": "adjoint", **_MODEL_ALIASES},
                  check=_check_gradient, imports=MODEL_IMPORTS, monotone=True))
register(LawEntry("gradient-cg", "conjugate-gradient ILC across trials (CGLS on |e|^2)", _build_gradient, _NOT_PD,
                  {"adjoint": _ADJOINT}, {"gradient_adjoint": "adjoint"},
                  check=_check_gradient, imports=MODEL_IMPORTS, monotone=True))
del _beta
del _name, _summary, _defaults, _grid, _gains

LAW_NAMES = law_names()
"""The built-in laws' names (``law_names()`` also lists laws registered since)."""

TRAJECTORY_LAWS = ("norm-optimal", "gradient")
"""The laws that can run on the plant linearised along each trial (``law.options.linearisation = "trajectory"``)."""


def legacy_law_keys() -> dict[str, list[LawEntry]]:
    """Each ``[law]`` key of earlier pyilc versions (``LawEntry.aliases``) with the laws it is an option of."""
    owners: dict[str, list[LawEntry]] = {}
    for entry in _LAWS.values():
        for key in entry.aliases:
            owners.setdefault(key, []).append(entry)
    return owners
