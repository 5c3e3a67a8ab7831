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
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.linalg import solve_triangular, toeplitz
from scipy.signal import lfilter
from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs, svds

from .errors import ConfigError
from .laws import LearningLaw, PDFeedback, PDGains, PDLaw, TrialData
from .signals import error_measures


@dataclass
class LiftedPlant:
    """Pulse responses g[k] (k = 0..N) of the plant's outputs to a unit input
    held over [t_0, t_1); ``y[k] = sum_{j<k} g[k-j] u[j]``.

    Parameters
    ----------
    step_size : float
        h, s.
    responses : dict[str, ndarray]
        Output name to pulse response (rad per N.m).
    """

    step_size: float
    responses: dict[str, np.ndarray]

    def __post_init__(self) -> None:
        for name, g in self.responses.items():
            if g[0] != 0.0:
                raise ValueError(f"pulse response of {name} starts at {g[0]!r}, not 0: the plant must start "
                                 "at rest, with outputs at t_0 that do not depend on the input")

    @property
    def n(self) -> int:
        """Number of samples N + 1."""
        return len(next(iter(self.responses.values())))

    def matrix(self, output: str) -> np.ndarray:
        """The (N+1) x (N+1) lifted matrix of ``output``."""
        g = self.responses[output]
        return toeplitz(g, np.zeros_like(g))

    def markov_parameter(self, output: str) -> float:
        """First Markov parameter of the output's velocity, ``C A B`` of the
        continuous system, estimated as 2 g[1] / h^2 (rad/s^2 per N.m). The
        estimate is CB + O(h): for the arm's tip at 1 ms it is off by half of
        CB with 6 modes and has the wrong sign with 8 (the FMU's exact value is
        ``MARKOV_VARIABLES``)."""
        return 2.0 * self.responses[output][1] / self.step_size ** 2

    def save(self, path: Path) -> None:
        np.savez(path, step_size=self.step_size, **{f"g_{k}": v for k, v in self.responses.items()})

    @classmethod
    def load(cls, path: Path) -> "LiftedPlant":
        z = np.load(path)
        return cls(float(z["step_size"]), {k[2:]: z[k] for k in z.files if k.startswith("g_")})


def identify(plant, cache_dir: Path | None = None) -> LiftedPlant:
    """Pulse responses of every output of ``plant`` (an ``FmuPlant``), from
    one trial with a unit torque over the first step and no feedback. With
    ``cache_dir``, reuses an identification of the same FMU file, parameters,
    step size and horizon."""
    options = plant.options
    key = None
    if cache_dir is not None:
        description = json.dumps([hashlib.sha256(Path(plant.fmu).read_bytes()).hexdigest(),
                                  sorted(options.parameters.items()), options.step_size, options.n_steps,
                                  list(options.output_names)])
        key = Path(cache_dir) / f"lifted_{hashlib.sha256(description.encode()).hexdigest()[:16]}.npz"
        if key.exists():
            return LiftedPlant.load(key)
    u = np.zeros(options.n_steps + 1)
    u[0] = 1.0
    trial = plant.run_trial(u)
    lifted = LiftedPlant(options.step_size, {name: trial.output(name).copy() for name in options.output_names})
    if key is not None:
        key.parent.mkdir(parents=True, exist_ok=True)
        lifted.save(key)
    return lifted


@dataclass
class Prediction:
    """Predicted error of each trial (tip output), rad."""

    rms: np.ndarray
    max_abs: np.ndarray
    rms_after_half_s: np.ndarray


class LiftedRun:
    """Runs a law on the lifted model instead of the FMU.

    Parameters
    ----------
    lifted : LiftedPlant
    reference : ndarray
        y_d on the grid, rad.
    output : str
        The learned output (tip angle).
    feedback_output : str
        The output a law's feedback reads (its ``output_index`` refers to
        ``output_names``).
    output_names : tuple[str, ...]
        Order of the plant outputs as the law's feedback sees them.
    """

    def __init__(self, lifted: LiftedPlant, reference: np.ndarray, output: str = "tip_angle",
                 output_names: tuple[str, ...] = ("tip_angle", "hub_angle")):
        self.lifted = lifted
        self.reference = np.asarray(reference, dtype=float)
        self.output = output
        self.output_names = output_names
        self.G_learned = lifted.matrix(output)

    def closed_loop(self, fb: PDFeedback | None) -> np.ndarray | None:
        """First column m of M = I + C G_o, the feedback ``u_fb = C (r - G_o u)``
        solved for u, or None without feedback. C = kp I + kd (I - shift) with
        no derivative at the first sample; G_o's first row is zero (the output
        at t_0 does not depend on the input), so M is lower-triangular
        Toeplitz and M u = b is the causal filter ``m * u = b``."""
        if fb is None:
            return None
        g = self.lifted.responses[self.output_names[fb.output_index]]
        m = _apply_pd(fb, g)
        m[0] += 1.0
        if not np.isfinite(m).all():
            raise ValueError(f"closed loop with feedback gains kp = {fb.kp}, kd = {fb.kd} is not finite")
        return m

    def trial(self, u_ff: np.ndarray, fb: PDFeedback | None) -> np.ndarray:
        """Total input of a trial with feed-forward u_ff and feedback fb."""
        m = self.closed_loop(fb)
        u = u_ff.copy() if m is None else _solve_closed_loop(m, u_ff + _apply_pd(fb, fb.reference))
        u[-1] = u[-2]  # as the plant records it: the last sample repeats the last step's input
        return u

    def run(self, law: LearningLaw, trials: int) -> Prediction:
        """Predicted errors of ``trials`` trials of ``law`` from zero input."""
        G_t = self.G_learned
        history: list[TrialData] = []
        time = np.arange(self.lifted.n) * self.lifted.step_size
        sizes = []
        for _ in range(trials):
            u_ff = law.feedforward(history, self.lifted.n)
            u = self.trial(u_ff, law.feedback(history, self.reference))
            y = G_t @ u
            e = self.reference - y
            sizes.append(error_measures(e, time))
            history.append(TrialData(u, y, e))
        return Prediction(np.array([m.rms for m in sizes]), np.array([m.max_abs for m in sizes]),
                          np.array([m.rms_after_half_s for m in sizes]))

    def trial_map(self, law: PDLaw) -> LinearOperator:
        """The linear part T of ``u_{i+1} = T u_i + b`` for a fixed-factor PD law
        (angle ``none``) on the inputs u[0..N-1], as an operator with its transpose."""
        n = self.lifted.n
        G_t = self.G_learned
        ff_u, ff_e = np.empty((n, n)), np.empty((n, n))
        for start in range(0, n, OPERATOR_BLOCK):
            # the feed-forward operator on (u, e): the law's own code applied to unit
            # columns, a block at a time to bound the temporaries of its filters
            width = min(OPERATOR_BLOCK, n - start)
            unit, zero = np.zeros((n, width)), np.zeros((n, width))
            unit[start + np.arange(width), np.arange(width)] = 1.0
            ff_u[:, start:start + width] = law.feedforward([TrialData(unit, zero, zero)], n)
            ff_e[:, start:start + width] = law.feedforward([TrialData(zero, zero, unit)], n)
        # u_i -> feed-forward of trial i+1 is A = ff_u - ff_e G_t, applied factor by factor
        m = self.closed_loop(law.feedback([], self.reference))
        # applied hundreds of times by the eigen- and singular-value solvers: as a
        # matrix, a triangular solve is three times faster than the filter
        M = None if m is None else toeplitz(m, np.zeros_like(m))

        # The last sample of u never acts on an output and the plant records it as
        # a copy of the one before, so the map acts on u[0..N-1]:
        # T = R T_full E, E extending by that copy, R dropping the last sample.
        def matvec(v):
            v = np.ravel(v)
            x = np.r_[v, v[-1]]
            ff = ff_u @ x - ff_e @ (G_t @ x)
            u = ff if M is None else solve_triangular(M, ff, lower=True, check_finite=False)
            return u[:-1]

        def rmatvec(w):
            x = np.r_[np.ravel(w), 0.0]
            x = x if M is None else solve_triangular(M, x, lower=True, trans="T", check_finite=False)
            y = ff_u.T @ x - G_t.T @ (ff_e.T @ x)
            y[-2] += y[-1]
            return y[:-1]

        return LinearOperator((n - 1, n - 1), matvec=matvec, rmatvec=rmatvec, dtype=float)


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


def frequency_check(T: LinearOperator, step_size: float, points: int = 40) -> dict:
    """|T(f)| on a log grid from 4 periods per horizon to a quarter of the
    sample rate, and the frequencies where it is not below 1."""
    horizon = T.shape[0] * step_size
    frequencies = np.geomspace(4.0 / horizon, 0.25 / step_size, points)
    gains = frequency_gains(T, step_size, frequencies)
    return {"frequencies_hz": [float(f) for f in frequencies], "gain": [float(g) for g in gains],
            "fails_at_hz": [float(f) for f, g in zip(frequencies, gains) if g >= 1.0]}


def _solve_closed_loop(m: np.ndarray, b: np.ndarray) -> np.ndarray:
    """M^-1 b for the lower-triangular Toeplitz M with first column m: forward
    substitution as a causal filter, O(N^2) operations and no matrix."""
    return lfilter([1.0], m, b)


def _apply_pd(fb: PDFeedback, x: np.ndarray) -> np.ndarray:
    """C x for the PD feedback C = kp I + kd (I - shift), zero derivative at k = 0."""
    out = (fb.kp + fb.kd) * x
    out[1:] -= fb.kd * x[:-1]
    out[0] -= fb.kd * x[0]
    return out


MARKOV_VARIABLES = {"tip_angle": "tip_accel_per_torque", "hub_angle": "hub_accel_per_torque"}
"""The arm FMU's calculated parameters holding the exact first Markov
parameter of each output's velocity (from its modal data)."""

OPERATOR_BLOCK = 500
"""Columns of the feed-forward operator built at once by ``trial_map``."""

EXPLICIT_LIMIT = 2500
"""Largest horizon (samples) for which the trial map is built as a matrix."""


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
        values = eigs(T, k=1, which="LM", return_eigenvectors=False, maxiter=5000, tol=1e-8)
        return float(np.abs(values).max())
    except ArpackNoConvergence as exc:
        if len(exc.eigenvalues):
            return float(np.abs(exc.eigenvalues).max())
        v = np.random.default_rng(0).standard_normal(T.shape[0])
        for _ in range(500):
            w = T @ v
            v = w / np.linalg.norm(w)
        return float(np.linalg.norm(T @ v))


def two_norm(T: LinearOperator) -> float:
    """Largest singular value of T."""
    return float(svds(T, k=1, return_singular_vectors=False, tol=1e-8)[0])


def norm_optimal_error_norm(law) -> float:
    """2-norm of the error map e_{i+1} = E e_i of norm-optimal ILC without a Q
    filter on samples 1..N: E = I - G (G^T G + w I)^-1 G^T = w (G G^T + w I)^-1,
    so |E| = w / (s_min^2 + w) < 1 (s_min the smallest singular value of G)."""
    G = law.G
    if G.shape[0] <= EXPLICIT_LIMIT:
        s_min_squared = max(float(np.linalg.eigvalsh(G.T @ G)[0]), 0.0)
    else:  # smallest eigenvalue of G^T G from the largest of its shifted complement
        gram = LinearOperator(G.shape, matvec=lambda v: G.T @ (G @ np.ravel(v)), dtype=float)
        top = float(eigs(gram, k=1, which="LM", return_eigenvectors=False)[0].real)
        shifted = LinearOperator(G.shape, matvec=lambda v: top * np.ravel(v) - gram @ np.ravel(v), dtype=float)
        s_min_squared = max(top - float(eigs(shifted, k=1, which="LM", return_eigenvectors=False)[0].real), 0.0)
    return law.weight / (s_min_squared + law.weight)


def with_factor(law: PDLaw, factor: float) -> PDLaw:
    """The law with its angle factor frozen at ``factor`` (both terms)."""
    g = law.gains
    gains = PDGains(factor * g.psi1, factor * g.phi1, factor * g.psi2, factor * g.phi2)
    return PDLaw(law.name, gains, law.step_size, law.lead_samples, "none", law.feedback_index, law.q_filter)


def paper_rho(law: PDLaw, markov: float, factor: float) -> dict[str, float]:
    """The paper's eq. (19) with CB the velocity-level first Markov parameter:
    rho1 = |1 + phi1 f CB|^-1, rho2 = |1 - phi2 f CB|.

    Not literal: for the position output y the paper names, CB = 0 and
    rho1 = rho2 = 1 for any gains; the substitution of the velocity's CB is
    ours. Neither covers the lead or the Q filter (eq. 19 has neither)."""
    g = law.gains
    denominator = abs(1.0 + g.phi1 * factor * markov)
    return {"rho1": float(1.0 / denominator) if denominator > 0 else float("inf"),
            "rho2": float(abs(1.0 - g.phi2 * factor * markov)), "factor": factor}


def as_dict(prediction: Prediction) -> dict[str, list[float]]:
    return {k: [float(x) for x in v] for k, v in dataclasses.asdict(prediction).items()}


def analyze(config, trials: int | None = None, factors: tuple[float, ...] = (0.5, 1.0, 2.0),
            cache_dir: Path | None = None) -> dict:
    """The analysis of ``config``'s law on its plant, as a JSON-ready dict.

    For PD-family laws: the paper's rho1, rho2 (eq. 19) with the identified
    Markov parameter; the spectral radius and 2-norm of the trial-to-trial
    map T of the input (for ``ocl-pd-beta`` at each frozen factor in
    ``factors``, the range of 1 + cos b being [0, 2]); predicted errors per
    trial; and the floor norm-optimal ILC reaches on the same plant. For
    norm-optimal ILC itself, the 2-norm of its error map (below 1: the error
    falls monotonically).
    """
    from .laws import NormOptimalLaw
    from .plant import FmuPlant
    from .reference import reference_signal
    from .runner import TIP, build_law, plant_options

    if not factors or not all(0.0 <= f <= 2.0 for f in factors):
        raise ConfigError(f"angle factors {list(factors)} must be one or more values of 1 + cos b, in [0, 2]")
    trials = trials or config.trials
    options = plant_options(config)
    with FmuPlant(Path(config.plant.fmu), options) as plant:
        lifted = identify(plant, cache_dir)
        law = build_law(config, plant)
        exact = plant.real_values([MARKOV_VARIABLES[n] for n in options.output_names if n in MARKOV_VARIABLES])
    reference = reference_signal(config.reference, options.time_grid())
    lifted_run = LiftedRun(lifted, reference, TIP, options.output_names)
    prediction = lifted_run.run(law, trials)
    estimated = {name: lifted.markov_parameter(name) for name in options.output_names}
    markov_exact = {name: exact[MARKOV_VARIABLES[name]] for name in options.output_names
                    if MARKOV_VARIABLES.get(name) in exact}
    markov = {**estimated, **markov_exact}  # the exact value where the FMU has it
    result = {
        "law": config.law.name,
        "step_size": options.step_size,
        "samples": lifted.n,
        "markov_parameter_velocity": markov,
        "markov_parameter_estimated": estimated,
        "markov_parameter_exact": markov_exact,
        "predicted": as_dict(prediction),
        "predicted_rms": [float(x) for x in prediction.rms],
        "predicted_max_abs_error": [float(x) for x in prediction.max_abs],
        "prediction_exact": not (isinstance(law, PDLaw) and law.angle != "none"),
    }
    if isinstance(law, PDLaw):
        frozen = factors if law.angle != "none" else (1.0,)
        maps = []
        for f in frozen:
            T = lifted_run.trial_map(with_factor(law, f))
            rho, norm = spectral_radius(T), two_norm(T)
            maps.append({"factor": f, "spectral_radius": rho, "two_norm": norm,
                         "converges": rho < 1, "monotone_in_input": norm < 1,
                         **paper_rho(law, markov[TIP], f),
                         "frequency_check": frequency_check(T, options.step_size)})
            del T  # (N+1)^2 doubles a few times over: free before the next factor's map is built
        result["trial_map"] = maps
        result["worst_spectral_radius"] = max(m["spectral_radius"] for m in maps)
        result["worst_two_norm"] = max(m["two_norm"] for m in maps)
    if isinstance(law, NormOptimalLaw) and law.q_filter is None:
        norm = norm_optimal_error_norm(law)
        result["error_map_two_norm"] = norm
        result["monotone_in_error"] = norm <= 1.0 + 1e-12  # |e| never grows (strictly < 1 in exact arithmetic)
        floor_law = law  # the floor's own law: its Gram matrix is factored already
    else:
        floor_law = NormOptimalLaw(lifted.responses[TIP], options.step_size, config.law.norm_optimal_weight)
    floor = lifted_run.run(floor_law, 100)
    result["norm_optimal_floor"] = {"trials": 100, "weight": config.law.norm_optimal_weight,
                                    "rms": float(floor.rms[-1]), "max_abs_error": float(floor.max_abs[-1]),
                                    "rms_after_0.5s": float(floor.rms_after_half_s[-1])}
    return result
