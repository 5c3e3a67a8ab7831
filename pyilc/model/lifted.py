"""The lifted (trial-domain) model of a plant, identified on the plant itself:
its pulse responses, one experiment per input about the operating point
(the fixed inputs, no driven input), and a stand-in for the plant that runs
trials on them.

A trial of the model is ``y[k] = y_free[k] + sum_{j<k} g[k-j] u[j]``, with
y_free the outputs with no driven input and g[k] the (p, m) matrix of the
outputs' responses at t_k to a unit input held over [t_0, t_1), less
y_free. On a nonlinear plant that is its linearisation about the operating
point: ``identify`` measures how far it is from one by a second pulse of
another amplitude (``LiftedPlant.superposition``), and ``check_responds``
refuses a model in which an input moves no tracked output, or breaks
superposition beyond ``SUPERPOSITION_LIMIT``.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import IdentificationError
from ..feedback import LinearPD, linear_pd_of
from ..laws import LinearExperiments
from ..plant.trial import Trial
from ..signals import block_causal_inverse, block_convolution, causal_convolution, causal_inverse


@dataclass
class LiftedPlant:
    """Pulse responses of the recorded outputs.

    Parameters
    ----------
    step_size : float
        h, s.
    responses : dict[str, ndarray]
        Output name to its responses, shape (N+1, m): column i is the
        output at t_k to a unit input i held over [t_0, t_1), less its free
        response (output unit per input unit); a 1-D array is one input.
    free : dict[str, ndarray], optional
        Output name to its response with no driven input, (N+1,): the
        operating point's own motion (None: at rest throughout).
    superposition : list[float], optional
        Per input, the largest difference between the response to a pulse
        of amplitude ``SUPERPOSITION_AMPLITUDE``, divided by that amplitude,
        and the unit pulse's response, relative to the unit response's
        largest value (0 for a linear plant, up to round-off).
    amplitudes : list[float], optional
        Per input, the unit pulse's amplitude (1, or less where the input's
        limits leave less room: ``pulse_scale``; negative where the pulse
        went below the input identified about); None: 1.
    pulse_samples : list[int], optional
        Per input, the sample k the pulses were applied at (``identify``:
        0, or where the input identified about is largest when the plant
        does not respond linearly at the trial's start); None: 0.
    experiments : int
        Plant trials the identification ran (0 for one read from a cache).

    Examples
    --------
    ``identify`` builds one from an FMU; by hand, a pulse response:

    >>> import numpy as np, pyilc
    >>> lifted = pyilc.LiftedPlant(0.1, {"y": np.array([0.0, 1.0, 0.5, 0.25])})
    >>> lifted.n, lifted.inputs, lifted.block(["y"])[:, 0, 0]
    (4, 1, array([0.  , 1.  , 0.5 , 0.25]))
    >>> round(lifted.markov_parameter("y"), 6)  # the estimate 2 g[1] / h^2
    200.0
    """

    step_size: float
    responses: dict[str, np.ndarray]
    free: dict[str, np.ndarray] | None = None
    superposition: list[float] | None = None
    amplitudes: list[float] | None = None
    pulse_samples: list[int] | None = None
    experiments: int = 0

    def __post_init__(self) -> None:
        self.responses = {name: (g[:, None] if np.ndim(g) == 1 else np.asarray(g))
                          for name, g in self.responses.items()}
        for name, g in self.responses.items():
            if np.any(g[0] != 0.0):
                raise ValueError(f"pulse response of {name} starts at {g[0].tolist()!r}, not 0: the plant must "
                                 "start at rest, with outputs at t_0 that do not depend on the input")

    @property
    def n(self) -> int:
        """Number of samples N + 1."""
        return len(next(iter(self.responses.values())))

    @property
    def inputs(self) -> int:
        """Number of inputs m."""
        return next(iter(self.responses.values())).shape[1]

    def pulse(self, output: str, input_index: int = 0) -> np.ndarray:
        """Response of ``output`` to a pulse on input ``input_index``, shape (N+1,)."""
        return self.responses[output][:, input_index]

    def block(self, outputs: list[str] | tuple[str, ...]) -> np.ndarray:
        """The responses of ``outputs`` as g[k, o, i], shape (N+1, p, m)."""
        return np.stack([self.responses[name] for name in outputs], axis=1)

    def markov_parameter(self, output: str, input_index: int = 0) -> float:
        """First Markov parameter of the output's velocity, ``C A B`` of the
        continuous system, estimated as 2 g[1] / h^2 (output unit per s^2
        per input unit). The estimate is CB + O(h): for the arm's tip at 1 ms
        it is off by half of CB with 6 modes and has the wrong sign with 8
        (the arm FMU's exact value: ``experiment.arm.MARKOV_VARIABLES``)."""
        return float(2.0 * self.pulse(output, input_index)[1] / self.step_size ** 2)

    def free_block(self, outputs: list[str] | tuple[str, ...]) -> np.ndarray | None:
        """The free responses of ``outputs``, shape (N+1, p), or None at rest."""
        return None if self.free is None else np.stack([self.free[name] for name in outputs], axis=1)

    def save(self, path: Path) -> None:
        extra = {f"f_{k}": v for k, v in (self.free or {}).items()}
        if self.superposition is not None:
            extra["superposition"] = np.asarray(self.superposition)
        if self.amplitudes is not None:
            extra["amplitudes"] = np.asarray(self.amplitudes)
        if self.pulse_samples is not None:
            extra["pulse_samples"] = np.asarray(self.pulse_samples)
        np.savez(path, step_size=self.step_size, **{f"g_{k}": v for k, v in self.responses.items()}, **extra)

    @classmethod
    def load(cls, path: Path) -> "LiftedPlant":
        z = np.load(path)
        free = {k[2:]: z[k] for k in z.files if k.startswith("f_")} or None
        return cls(float(z["step_size"]), {k[2:]: z[k] for k in z.files if k.startswith("g_")}, free,
                   z["superposition"].tolist() if "superposition" in z.files else None,
                   z["amplitudes"].tolist() if "amplitudes" in z.files else None,
                   z["pulse_samples"].tolist() if "pulse_samples" in z.files else None)


SUPERPOSITION_AMPLITUDE = 2.0
"""The second pulse ``identify`` runs on each input, in the input's unit."""

SUPERPOSITION_LIMIT = 0.2
"""The largest superposition error (``LiftedPlant.superposition``) a
model-based law accepts: beyond it the linearisation is not the plant."""

NOT_LINEAR_ADVICE = "; try a model-free law"
"""How a refusal for broken superposition ends (``check_responds``); a caller
whose law does not need pulse responses takes it off."""


def check_responds(lifted: LiftedPlant, inputs: list[str] | tuple[str, ...], outputs: list[str] | tuple[str, ...],
                   units: dict[str, str] | None = None) -> None:
    """An IdentificationError, naming the input and the output, when an
    input's pulse moves none of the tracked ``outputs``, or the responses
    break superposition beyond ``SUPERPOSITION_LIMIT``."""
    units = units or {}
    block = lifted.block(outputs)
    for i, name in enumerate(inputs):
        unit = f" {units[name]}" if units.get(name) else ""
        a = (lifted.amplitudes or [1.0] * len(inputs))[i]
        if not np.any(block[:, :, i]):
            raise IdentificationError(
                f"a pulse of {a:g}{unit} on input {name} moves none of the tracked outputs ({', '.join(outputs)}) about "
                "this operating point: a dead zone or saturation there? Try a warm start (law.initial_input_file) "
                "or a model-free law (p, d, pd, cl-pd, ocl-pd, ocl-pd-beta)")
        error = (lifted.superposition or [0.0] * len(inputs))[i]
        if error > SUPERPOSITION_LIMIT:
            worst = outputs[int(np.argmax(np.abs(block[:, :, i]).max(axis=0)))]
            raise IdentificationError(
                f"the responses of {worst} to pulses of {a:g}{unit} and {a * SUPERPOSITION_AMPLITUDE:g}{unit} on input {name} "
                f"differ by {error:.0%} of the response (limit {SUPERPOSITION_LIMIT:.0%}): the plant is not linear "
                f"about this operating point (a dead zone or saturation?){NOT_LINEAR_ADVICE}")


def pulse_scale(plant, base: np.ndarray, i: int, sample: int = 0, sign: float = 1.0) -> float:
    """The signed size of the unit pulse on input ``i`` at ``sample``: in
    the direction ``sign``, 1 or less where the input's limits
    (``FmuPlant.input_limits``) or its rate limit
    (``FmuPlant.input_rate_steps``: the pulse's rise from the sample before
    and its fall to the sample after) leave less room that way about
    ``base``, so that neither pulse is clipped (both pulses' responses are
    divided by their amplitudes); the other way where the input leaves no
    room in that direction (a learned input at its upper limit is pulsed
    downward)."""
    if plant.input_limits is None and plant.input_rate_steps is None:
        return sign
    for direction in (sign, -sign):
        room = _room(plant, base, i, sample, direction)
        if room > 0:
            return direction * min(1.0, room / SUPERPOSITION_AMPLITUDE)
    where = f"input {plant.options.inputs[i]} = {float(base[sample, i])!r} at sample {sample}"
    if plant.input_limits is not None:
        lower, upper = plant.input_limits[0][i], plant.input_limits[1][i]
        if not lower < base[sample, i] < upper:
            raise IdentificationError(f"{where} lies outside its limits [{lower!r}, {upper!r}]: no pulse can be "
                                      "applied about it")
    raise IdentificationError(f"{where} moves at its rate limit ({plant.input_rate_steps[i]!r} a sample, "
                              "plant.input_rate_max) into and out of that sample: no pulse fits about it")


def _room(plant, base: np.ndarray, i: int, sample: int, direction: float) -> float:
    """How far input ``i`` may move from ``base`` at ``sample`` in ``direction`` (+1 or -1) within its limits and
    its rate limit, the samples before and after kept."""
    room = np.inf
    if plant.input_limits is not None:
        lower, upper = plant.input_limits[0][i], plant.input_limits[1][i]
        room = upper - base[sample, i] if direction > 0 else base[sample, i] - lower
    if plant.input_rate_steps is not None:
        step = plant.input_rate_steps[i]
        if sample > 0:  # the rise from the sample before
            room = min(room, step - direction * (base[sample, i] - base[sample - 1, i]))
        if sample + 1 < base.shape[0] - 1:  # the fall to the sample after (the last sample is never applied)
            room = min(room, step - direction * (base[sample, i] - base[sample + 1, i]))
    return room


SETTLED = 1e-3
"""How small, relative to its largest value, a response to a pulse applied
after the trial's start must have become over the last tenth of what is
left of the trial, to stand for the whole horizon (the samples after the
trial's end taken as 0)."""


def identify(plant, cache_dir: Path | None = None, tracked: list[str] | tuple[str, ...] | None = None,
             about: np.ndarray | None = None) -> LiftedPlant:
    """Pulse responses of every recorded output of ``plant`` (an
    ``FmuPlant``) about its operating point, with no feedback: one trial
    with no driven input (the free response), then per input one with a
    unit pulse over the first step (its response less the free one) and one
    with a pulse of ``SUPERPOSITION_AMPLITUDE`` (the superposition error).
    With ``about`` (an input, (N+1, m)), the pulses
    are added to it and the model is y = y_free + G u with y_free = y(about)
    - G about (the tangent at that input). The unit pulse is smaller where
    the input's limits leave less room (``pulse_scale``). With ``cache_dir``,
    reuses an identification of the same FMU file, parameters, fixed and
    exogenous inputs, input limits, input identified about, signals, step
    size and horizon.
    With ``tracked`` (outputs), the model is checked for them
    (``check_responds``) before it is cached or returned. Where it fails
    about an input, the pulses are applied again at the sample where that
    input is largest, away from zero (past a dead zone at rest, where the
    plant is driven hardest), and that response, shifted to start at t_0,
    stands for every sample: the linearisation at that point of the input,
    taken as time-invariant; it must have died out before the trial ends
    (``SETTLED``).

    Parameters
    ----------
    plant : FmuPlant
    cache_dir : Path, optional
        Where identifications are kept and reused.
    tracked : list of str, optional
        Outputs the model must respond in (checked).
    about : ndarray, shape (N+1, m), optional
        The input to linearise about (default: none, the plant at rest).

    Returns
    -------
    LiftedPlant
        The pulse responses of every recorded output (output unit per
        input unit), the free response and the superposition check.

    Raises
    ------
    IdentificationError
        The plant does not respond to the pulses, or not linearly enough
        for a model (the message says by how much and what to do).

    Examples
    --------
    >>> import pyilc
    >>> config = pyilc.from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}})
    >>> with pyilc.open_plant(config) as plant:
    ...     lifted = pyilc.identify(plant, tracked=["tip_angle"])
    >>> lifted.n, lifted.inputs, lifted.experiments  # N + 1 samples; 3 trials: free, unit and double pulse
    (1001, 1, 3)
    >>> lifted.superposition  # the linear arm superposes exactly
    [0.0]
    >>> lifted.block(["tip_angle"]).shape  # (N+1, p, m), rad per N.m
    (1001, 1, 1)
    """
    options = plant.options
    key = None if cache_dir is None else Path(cache_dir) / f"lifted_{_cache_key(plant, about)}.npz"
    rest = None
    if key is not None and key.exists():
        lifted = LiftedPlant.load(key)
    else:
        rest = plant.run_trial(_input_about(plant, about))
        lifted = _measure(plant, about, rest)
    if tracked is not None:
        units = {name: plant.unit(name) for name in options.inputs}
        try:
            check_responds(lifted, options.inputs, tracked, units)
        except IdentificationError as at_start:
            where = _largest_samples(about)
            if where is None or rest is None:
                raise
            first = lifted.experiments
            try:
                lifted = _measure(plant, about, rest, *where)
                check_responds(lifted, options.inputs, tracked, units)
                lifted.experiments += first - 1  # the response to the input itself, run once
            except IdentificationError as later:
                at = ", ".join(f"{options.inputs[i]} at t = {k * options.step_size:g} s"
                               for i, k in enumerate(where[0]))
                raise IdentificationError(f"{later} (pulsed where the input is largest: {at}; at t = 0: "
                                          f"{at_start})") from None
    if key is not None and not key.exists():
        key.parent.mkdir(parents=True, exist_ok=True)
        lifted.save(key)
    return lifted


def _largest_samples(about: np.ndarray | None) -> tuple[list[int], list[float]] | None:
    """Per input, the sample (of 0..N-1) where ``about`` is largest in
    magnitude and its sign there; None when ``about`` is None or zero."""
    if about is None or not np.any(about[:-1]):
        return None
    magnitude = np.abs(np.asarray(about, dtype=float)[:-1])
    samples = [int(k) for k in np.argmax(magnitude, axis=0)]
    return samples, [-1.0 if about[k, i] < 0 else 1.0 for i, k in enumerate(samples)]


def _cache_key(plant, about: np.ndarray | None) -> str:
    """What an identification depends on, hashed: the FMU file, its parameters, fixed and exogenous inputs,
    input and rate limits, the input identified about, the signals, step size and horizon."""
    options = plant.options
    description = [hashlib.sha256(Path(plant.fmu).read_bytes()).hexdigest(),
                   sorted(options.parameters.items()), options.step_size, options.n_steps,
                   list(options.inputs), list(plant.recorded)]
    if options.fixed_inputs:
        description.append(sorted(options.fixed_inputs.items()))
    if plant.input_limits is not None:
        description.append([list(limit) for limit in plant.input_limits])
    if plant.input_rate_steps is not None:
        description.append(["rate", list(plant.input_rate_steps)])
    for name, series in sorted(plant.exogenous.items()):
        description.append([name, hashlib.sha256(np.ascontiguousarray(series, dtype=float).tobytes()).hexdigest()])
    if about is not None:
        description.append(hashlib.sha256(np.ascontiguousarray(about, dtype=float).tobytes()).hexdigest())
    return hashlib.sha256(json.dumps(description + ["free and superposition"]).encode()).hexdigest()[:16]


def _input_about(plant, about: np.ndarray | None) -> np.ndarray:
    """The input identified about, (N+1, m): ``about``, or zeros."""
    n, m = plant.options.n_steps + 1, len(plant.options.inputs)
    return np.zeros((n, m)) if about is None else np.asarray(about, dtype=float)


def _measure(plant, about: np.ndarray | None, rest: Trial, samples: list[int] | None = None,
             signs: list[float] | None = None) -> LiftedPlant:
    """The experiments of ``identify`` after ``rest``, the plant's trial on
    the input identified about: two pulses per input, at ``samples``
    (default 0) in the directions ``signs`` (default up)."""
    options = plant.options
    m, n = len(options.inputs), options.n_steps + 1
    samples, signs = samples or [0] * m, signs or [1.0] * m
    base = _input_about(plant, about)
    if plant.input_rate_steps is not None and not np.array_equal(rest.u[:-1], base[:-1]):
        k, i = np.argwhere(rest.u[:-1] != base[:-1])[0]
        raise IdentificationError(f"the input identified about is not what the plant applies under "
                                  f"plant.input_rate_max and its limits: {options.inputs[i]} at t = "
                                  f"{k * options.step_size:g} s is {float(base[k, i])!r}, applied "
                                  f"{float(rest.u[k, i])!r}; identify about an input within them")
    free = {name: rest.output(name) for name in plant.recorded}
    responses = {name: np.empty((n, m)) for name in plant.recorded}
    superposition, amplitudes = [], []
    for i in range(m):
        pulses = []
        at = samples[i]
        scale = pulse_scale(plant, base, i, at, signs[i])
        amplitudes.append(scale)
        for amplitude in (scale, scale * SUPERPOSITION_AMPLITUDE):
            u = base.copy()
            u[at, i] += amplitude
            trial = plant.run_trial(u)
            response = np.stack([trial.output(name) - free[name] for name in plant.recorded], axis=1)
            if at:
                response = _from_start(response, at, options, i)
            pulses.append(response if amplitude == 1.0 else response / amplitude)
        unit, other = pulses
        for j, name in enumerate(plant.recorded):
            responses[name][:, i] = unit[:, j]
        size = np.abs(unit).max()
        superposition.append(float(np.abs(other - unit).max() / size) if size > 0 else 0.0)
    if about is not None:  # the tangent's offset: y(about) - G about
        tangent = block_convolution(np.stack([responses[name] for name in plant.recorded], axis=1), base)
        free = {name: free[name] - tangent[:, j] for j, name in enumerate(plant.recorded)}
    at_rest = all(not np.any(f) for f in free.values())
    return LiftedPlant(options.step_size, responses, None if at_rest else free, superposition, amplitudes,
                       samples if any(samples) else None, 1 + 2 * m)


def _from_start(response: np.ndarray, at: int, options, i: int) -> np.ndarray:
    """The response (N+1, outputs) to a pulse at sample ``at``, moved to start
    at t_0, the samples past the trial's end 0: an IdentificationError
    unless it has died out by then (``SETTLED``)."""
    kept = response[at:]
    tail = kept[-max(1, len(kept) // 10):]
    size = np.abs(kept).max()
    if size > 0 and np.abs(tail).max() > SETTLED * size:
        raise IdentificationError(
            f"the response to a pulse on input {options.inputs[i]} at t = {at * options.step_size:g} s has not "
            f"died out by the end of the trial (its last tenth reaches {np.abs(tail).max() / size:.2g} of its "
            f"largest value, more than {SETTLED:g}): it cannot stand for the samples after; the plant needs a "
            "pulse at t = 0, about an input it responds to linearly there")
    moved = np.zeros_like(response)
    moved[:len(kept)] = kept
    return moved


class PlantExperiments(LinearExperiments):
    """G v and G^T w from experiments on the plant itself (an ``FmuPlant``
    or ``LiftedTrials``), from rest, without feedback, disturbance or noise,
    minus the plant's response to no input (one experiment, run once).

    ``forward`` is one experiment. ``adjoint`` is one time-reversed
    experiment, G^T = R G R with R the reversal in time, which holds
    because G is Toeplitz with one input and one output: no model is needed.

    Parameters
    ----------
    plant : FmuPlant or LiftedTrials
    outputs : list[str]
        The tracked outputs, among the plant's recorded ones.

    Examples
    --------
    G times a unit pulse is the pulse response ``identify`` measures:

    >>> import numpy as np, pyilc
    >>> config = pyilc.from_dict({"trials": 3, "plant": {"stop_time": 1.0}, "law": {"lead_samples": 50}})
    >>> with pyilc.open_plant(config) as plant:
    ...     experiments = pyilc.PlantExperiments(plant, ["tip_angle"])
    ...     pulse = np.zeros((plant.options.n_steps, 1))
    ...     pulse[0] = 1.0  # 1 N.m over the first step
    ...     response = experiments.forward(pulse)  # rad
    ...     lifted = pyilc.identify(plant, tracked=["tip_angle"])
    >>> bool(np.allclose(response[:, 0], lifted.block(["tip_angle"])[1:, 0, 0], rtol=0, atol=1e-12))
    True
    >>> experiments.runs  # the response to no input, once, and the pulse
    2
    """

    def __init__(self, plant, outputs: list[str] | tuple[str, ...]):
        self.plant = plant
        self.columns = [plant.recorded.index(name) for name in outputs]
        self.runs = 0
        self._free: np.ndarray | None = None

    def _outputs(self, u: np.ndarray) -> np.ndarray:
        self.runs += 1
        return self.plant.run_trial(u).outputs[1:, self.columns]

    def state(self) -> dict[str, np.ndarray]:
        """The response to no input, once it is measured."""
        return {} if self._free is None else {"free_response": self._free}

    def restore_state(self, state: dict[str, np.ndarray]) -> None:
        if "free_response" in state:
            self._free = np.asarray(state["free_response"], dtype=float)

    def forward(self, v: np.ndarray) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        if self._free is None:
            self._free = self._outputs(np.zeros((len(v) + 1, v.shape[1])))
        return self._outputs(np.vstack([v, v[-1:]])) - self._free

    def adjoint(self, w: np.ndarray) -> np.ndarray:
        w = np.asarray(w, dtype=float)
        if w.shape[1] != 1 or len(self.plant.options.inputs) != 1:
            raise ValueError(f"the time-reversed experiment gives G^T for one input and one output, not "
                             f"{len(self.plant.options.inputs)} and {w.shape[1]}: use the identified model")
        return self.forward(w[::-1])[::-1]


class LiftedTrials:
    """Runs trials on the lifted model instead of the FMU: the same
    ``run_trial`` as ``FmuPlant``, so a law's own loop runs unchanged on it.

    Parameters
    ----------
    lifted : LiftedPlant
    options : PlantOptions
        The plant's inputs, step and horizon.
    recorded : list[str]
        The outputs recorded, in the order of a trial's columns (their
        responses must all be in ``lifted``).
    """

    input_limits = None
    """The lifted model predicts without clipping: no limits."""
    input_rate_steps = None
    """Nor rate limits."""

    def __init__(self, lifted: LiftedPlant, options, recorded: list[str] | tuple[str, ...]):
        self.lifted = lifted
        self.options = options
        self.recorded = tuple(recorded)
        missing = [name for name in self.recorded if name not in lifted.responses]
        if missing:
            raise ValueError(f"the lifted model has no response of {', '.join(missing)}")
        self._g = lifted.block(self.recorded)  # (N+1, outputs, m)
        self._free = lifted.free_block(self.recorded)  # (N+1, outputs) or None

    def outputs_of(self, u: np.ndarray) -> np.ndarray:
        """All recorded outputs for the input u (N+1, m): y[k] = y_free[k] +
        sum_{j<k} g[k-j] u[j] (g[0] = 0), by FFT convolution."""
        y = block_convolution(self._g, u)
        return y if self._free is None else y + self._free

    def run_trial(self, u_ff: np.ndarray, feedback=None, disturbance: np.ndarray | None = None) -> Trial:
        """A trial on the lifted model (no disturbance input: the model has none)."""
        if disturbance is not None:
            raise ValueError("the lifted model takes no disturbance")
        start = time.perf_counter()
        u_ff = np.asarray(u_ff, dtype=float)
        u_ff = u_ff[:, None] if u_ff.ndim == 1 else u_ff
        n = self.lifted.n
        if feedback is None:
            u = u_ff.copy()
        else:
            u = self._closed_loop(u_ff, feedback)
        u[-1] = u[-2]  # as the plant records it: the last sample repeats the last step's input
        return Trial(np.arange(n) * self.lifted.step_size, u, self.outputs_of(u), self.recorded,
                     time.perf_counter() - start)

    def _closed_loop(self, u_ff: np.ndarray, feedback) -> np.ndarray:
        """The input with the feedback acting at every step. A PD feedback is
        solved for the input: one channel by a causal filter
        (``closed_loop_filter``), several by the block lower-triangular
        Toeplitz M = I + C G_o and its inverse (``block_causal_inverse``),
        O(N log N) either way; any other feedback is stepped in time: the
        outputs at t_k depend on u[0..k-1]."""
        pd = linear_pd_of(feedback)
        if pd is not None and pd.noise is None:  # the free motion is part of what the feedback sees: e = r - y_free - G u
            reference = pd.reference if self._free is None else pd.reference - self._free[:, pd.indices]
            if pd.kp.shape == (1, 1) and len(pd.indices) == 1:
                g = self._g[:, pd.indices[0], 0]
                inverse = causal_inverse(closed_loop_filter(pd, g), len(g))
                return causal_convolution(inverse, u_ff + pd.apply(reference[:, 0])[:, None])
            g = self._g[:, pd.indices, :]  # (N+1, p, m): the fed-back outputs
            blocks = np.stack([pd.apply(g[:, :, i]) for i in range(g.shape[2])], axis=2)  # C G_o, (N+1, m, m)
            blocks[0] += np.eye(blocks.shape[1])
            inverse = block_causal_inverse(blocks, len(g))
            return block_convolution(inverse, u_ff + pd.apply(reference))
        g = self._g
        n, p, m = g.shape
        u = np.zeros((n, m))
        feedback.reset()
        reversed_g = g[::-1]  # reversed_g[n-1-d] = g[d]
        for k in range(n):
            # y[k] = sum_{j<k} g[k-j] u[j]: g[k] .. g[1] are reversed_g[n-1-k .. n-2]
            y = np.einsum("jpm,jm->p", reversed_g[n - 1 - k:n - 1], u[:k]) if k else np.zeros(p)
            u[k] = u_ff[k] + feedback(k, y if self._free is None else y + self._free[k])
        return u


def closed_loop_filter(pd: LinearPD, g: np.ndarray) -> np.ndarray:
    """First column m of M = I + C G_o for a one-channel PD feedback C on the
    output with pulse response g: the feedback ``u_fb = C (r - G_o u)`` solved
    for u. G_o's first row is zero (the output at t_0 does not depend on the
    input), so M is lower-triangular Toeplitz and M u = b is the causal
    filter ``m * u = b``: u = causal_convolution(causal_inverse(m, N+1), b),
    O(N log N) operations and no matrix."""
    m = pd.apply(g)
    m[0] += 1.0
    if not np.isfinite(m).all():
        raise ValueError(f"closed loop with feedback gains kp = {pd.kp.tolist()}, kd = {pd.kd.tolist()} is not finite")
    return m
