"""The learner as a model of the builder: an ILC law (the PD family, or
norm-optimal ILC by its Riccati recursions) that learns one trial per
simulation inside any co-simulation engine
(``models/learner/learner.c``; its header says what it computes and how it
keeps its store).

What the law is (the reference, the first trial's feed-forward, the lead,
the Q filter's sections, the angle realisation, the limits, the
configuration it came from) is compiled in; its gains are parameters and
the String parameter ``store`` names the folder that carries the learning
from one simulation to the next. pyilc's ``pyilc learner`` fills in
``Learner`` from a run configuration; nothing here knows pyilc.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .codegen import c_number, c_rows, c_string
from .learned_controller import Signal, connection_variables, flat_name, documentation_page, gain_names, gain_unit
from .model_spec import FILTER, LIMITS, PD_FEEDBACK, RICCATI, SIGNALS, STORE, DefaultExperiment, ModelSpec
from .variables import Causality, Variability, Variable, VarType

MODEL_DIR = Path(__file__).parent / "models" / "learner"
MODEL_IDENTIFIER = "IlcLearner"
DEFAULT_STORE = "ilc_store"
STATE_FILE = "learner.txt"
STATE_FIRST_LINE = "pyilc learner store"
"""The first line of ``learner.txt``, the store's marker."""
STORE_LOCK = ".pyilc.lock"
"""The store's lock file: the name of a pyilc run folder's, whose lock pyilc takes to read a store."""
STORE_FILES = ("u_ff.csv", "last_trial.csv", "history.csv", "config.toml", STATE_FILE)
"""The store's files, in the order a commit moves them into place: the
state, which counts the trials, last (``learner.c`` and pyilc's
``read_store`` both follow it)."""
GAINS = ("psi1", "phi1", "psi2", "phi2")
"""The law's gains: feedback P and D (psi1, phi1, on the fed-back outputs)
and learning P and D (psi2, phi2, on the tracked outputs)."""


@dataclass
class RiccatiUpdate:
    """Norm-optimal ILC as the learner runs it: the input change v[0..N-1]
    of the finite-horizon LQ tracking problem on a realisation x[k+1] = A
    x[k] + B u[k], y[k] = C x[k] of the plant's identified pulse responses,
    by two recursions over the trial (backward for the costate from the
    error, forward from rest for the states), with the target-independent
    Riccati gains K_k and solves J_k compiled in.

    Parameters
    ----------
    a, b, c : ndarray, shapes (n, n), (n, m), (p, n)
    gains, solves : ndarray, shape (N, m, n)
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    gains: np.ndarray
    solves: np.ndarray


@dataclass
class Learner:
    """What a learning configuration hands to the builder.

    Parameters
    ----------
    drives : list[Signal]
        The m plant inputs the law drives; the learner's outputs are named
        after them.
    measures : list[Signal]
        The plant outputs the learner reads (its inputs, named after them):
        the tracked ones, then any other fed-back one.
    tracked, fed_back : list[int]
        Positions in ``measures`` of the p tracked outputs and of the p
        fed-back ones (fed-back output j uses tracked output j's reference;
        empty for a law without feedback).
    reference : ndarray, shape (N+1, p)
    initial_feedforward : ndarray, shape (N+1, m)
        The first trial's feed-forward.
    gains : dict[str, ndarray]
        ``GAINS`` to m-by-p matrices; ``used`` of them become parameters,
        the others are 0.
    used : tuple[str, ...]
    lead : int
        Samples the learning term leads by (>= 0).
    angle : bool
        The angle factors 1 + cos b of ocl-pd-beta (``latest``
        realisation), or factor 1.
    delay : int
        Samples from a measurement to the feedback command that uses it.
    step_size : float
        h, s.
    q_sections, q_initial : ndarray, shape (s, 6) and (s, 2)
        The Q filter's second-order sections (scipy's ``sos``) and their
        steady state for a unit input (``sosfilt_zi``); s = 0 for none.
    q_padlen : int
        Samples of odd extension at each end.
    lower, upper : ndarray, shape (m,)
        Limits of the applied input (-inf, inf for none), also projected on
        the learned feed-forward.
    limited : bool
        Whether the run has limits (``history.csv`` then has its
        ``saturated_fraction`` column).
    at_limit : float
        How near a limit an applied input counts as at it, for
        ``saturated_fraction``: this share of the limit's magnitude, at least
        this much of the input's unit.
    configuration : str
        The configuration the learner was made from (TOML), written into the
        store as ``config.toml``.
    configuration_sha256 : str
        Its identity: a store of another is refused.
    history_header : str
        The header of ``history.csv`` (without the newline).
    settled_after_s : float
        Where the "after" columns of the history start, s.
    divergence_bound : float
        A trial whose |e| passes it (or is not finite) is recorded and
        stops the learning, as in ``pyilc run``.
    description : str
    riccati : RiccatiUpdate, optional
        Norm-optimal ILC instead of the PD family: its update replaces
        u_i + f lead(psi2 e + phi2 de/dt) (no gains, lead, angle or
        feedback then).
    exogenous : list[Signal]
        Plant inputs the law does not drive that follow a time series (the
        configuration's ``plant.exogenous_file``): the learner replays them
        as outputs named after them, value k at t_k.
    exogenous_table : ndarray, shape (N+1, len(exogenous)), optional
    """

    drives: list[Signal]
    measures: list[Signal]
    tracked: list[int]
    fed_back: list[int]
    reference: np.ndarray
    initial_feedforward: np.ndarray
    gains: dict[str, np.ndarray]
    used: tuple[str, ...]
    lead: int
    angle: bool
    delay: int
    step_size: float
    q_sections: np.ndarray
    q_initial: np.ndarray
    q_padlen: int
    lower: np.ndarray
    upper: np.ndarray
    limited: bool
    at_limit: float
    configuration: str
    configuration_sha256: str
    history_header: str
    settled_after_s: float = 0.5
    divergence_bound: float = 100.0
    description: str = "A PD-family ILC law that learns one trial per simulation"
    riccati: RiccatiUpdate | None = None
    exogenous: list[Signal] = field(default_factory=list)
    exogenous_table: np.ndarray | None = None

    def __post_init__(self) -> None:
        m, p = len(self.drives), len(self.tracked)
        table = np.zeros((len(self.reference), 0)) if self.exogenous_table is None else self.exogenous_table
        self.exogenous_table = np.asarray(table, dtype=float).reshape(len(self.reference), len(self.exogenous))
        if not np.isfinite(self.exogenous_table).all():
            raise ValueError("the exogenous table is not finite")
        if self.riccati is not None:
            r = self.riccati
            order, samples = r.a.shape[0], len(self.reference) - 1
            shapes = {"a": (order, order), "b": (order, m), "c": (p, order), "gains": (samples, m, order),
                      "solves": (samples, m, order)}
            for key, shape in shapes.items():
                value = np.asarray(getattr(r, key), dtype=float)
                if value.shape != shape or not np.isfinite(value).all():
                    raise ValueError(f"the Riccati update's {key} has shape {value.shape}; expected {shape}, finite")
                setattr(r, key, value)
            if self.used or self.fed_back or self.angle:
                raise ValueError("a norm-optimal learner has no PD gains, feedback or angle factors")
        self.reference = np.asarray(self.reference, dtype=float).reshape(-1, p)
        self.initial_feedforward = np.asarray(self.initial_feedforward, dtype=float).reshape(-1, m)
        n = len(self.reference)
        if self.initial_feedforward.shape != (n, m) or n < 3:
            raise ValueError(f"tables of shape {self.reference.shape} and {self.initial_feedforward.shape} for {p} "
                             f"tracked outputs and {m} inputs (at least 3 samples)")
        if self.fed_back and len(self.fed_back) != p:
            raise ValueError(f"{len(self.fed_back)} fed-back outputs for {p} tracked ones: one each")
        for key in GAINS:
            value = np.asarray(self.gains.get(key, np.zeros((m, p))), dtype=float)
            if value.shape != (m, p) or not np.isfinite(value).all():
                raise ValueError(f"{key} of shape {value.shape} (expected ({m}, {p}), finite)")
            self.gains[key] = value
        if any(key not in GAINS for key in self.used):
            raise ValueError(f"used gains {self.used} are not among {GAINS}")
        if {"psi1", "phi1"} & set(self.used) and not self.fed_back:
            raise ValueError("feedback gains without fed-back outputs")
        if self.lead < 0 or self.delay < 0 or self.q_padlen < 0:
            raise ValueError(f"lead {self.lead}, delay {self.delay} and padlen {self.q_padlen} must be >= 0")
        if len(self.q_sections) and n <= self.q_padlen:
            raise ValueError(f"the Q filter needs more than {self.q_padlen} samples, not {n}")
        if not (np.isfinite(self.reference).all() and np.isfinite(self.initial_feedforward).all()):
            raise ValueError("the tables are not finite")

    @property
    def samples(self) -> int:
        return len(self.reference)

    @property
    def table_numbers(self) -> int:
        """How many numbers the learner's generated C tables hold (``codegen.table_size_problem``)."""
        n, m = self.samples, len(self.drives)
        numbers = n * (len(self.tracked) + m + max(len(self.exogenous), 1))
        if self.riccati is not None:
            numbers += 2 * (n - 1) * m * self.riccati.a.shape[0]
        return numbers

    def gain_parameters(self) -> list[tuple[str, int, int, str]]:
        """(parameter name, i, j, gain) of every entry of the used gains."""
        out = []
        for key in self.used:
            measures = [self.measures[j] for j in (self.fed_back if key in ("psi1", "phi1") else self.tracked)]
            for i, row in enumerate(gain_names(key, self.drives, measures)):
                for j, name in enumerate(row):
                    out.append((name, i, j, key))
        return out


def _tables_header(c: Learner, variables: dict[str, Variable]) -> str:
    m, p, n_in = len(c.drives), len(c.tracked), len(c.measures)
    sections = len(c.q_sections)
    parameters = {(key, i, j): name for name, i, j, key in c.gain_parameters()}

    def index_table(key):
        rows = ["{" + ", ".join(f"R_{variables[parameters[key, i, j]].c_name}" if (key, i, j) in parameters else "-1"
                                for j in range(p)) + "}" for i in range(m)]
        return "{" + ", ".join(rows) + "}"

    def names(signals):
        return "{" + ", ".join(c_string(s) for s in signals) + "}"

    gain_list = c.gain_parameters() or [("", 0, 0, "")]
    config_lines = c.configuration.splitlines(keepends=True) or [""]
    return "\n".join([
        "/* Generated by fmu_build from a learning configuration: do not edit. */",
        "#ifndef LEARNER_TABLES_H", "#define LEARNER_TABLES_H", "", "#include <math.h>", "",
        '#include "variables.h"', "",
        f"#define N_SAMPLES {c.samples}L", f"#define N_OUT {m}", f"#define N_IN {n_in}", f"#define N_REF {p}",
        f"#define N_FB {len(c.fed_back)}", f"#define FB_SLOTS {max(len(c.fed_back), 1)}",
        f"#define DELAY {c.delay}", f"#define LEAD {c.lead}L", f"#define ANGLE {int(c.angle)}",
        f"#define STEP_SIZE {float(c.step_size)!r}", f"#define SETTLED_AFTER_S {float(c.settled_after_s)!r}",
        f"#define DIVERGENCE_BOUND {c_number(c.divergence_bound)}",
        f"#define N_SECTIONS {sections}", f"#define SECTION_SLOTS {max(sections, 1)}", f"#define PADLEN {c.q_padlen}L",
        f"#define LIMITED {int(c.limited)}", f"#define AT_LIMIT {float(c.at_limit)!r}",
        f"#define N_GAINS {len(c.gain_parameters())}",
        f"#define N_CONFIG_LINES {len(config_lines)}", "",
        f"static const int IN_INDEX[N_IN] = {{{', '.join(f'R_{flat_name(s.name)}' for s in c.measures)}}};",
        f"static const int OUT_INDEX[N_OUT] = {{{', '.join(f'R_{flat_name(s.name)}' for s in c.drives)}}};",
        f"static const int TRACKED[N_REF] = {{{', '.join(map(str, c.tracked))}}};",
        f"static const int FED_BACK[FB_SLOTS] = {{{', '.join(map(str, c.fed_back or [0]))}}};",
        *[f"static const int {key.upper()}_INDEX[N_OUT][N_REF] = {index_table(key)};" for key in GAINS],
        f"static const char *const GAIN_NAMES[] = {names([g[0] for g in gain_list])};",
        "static const int GAIN_INDEX[] = {" + ", ".join(f"R_{variables[g[0]].c_name}" if g[0] else "0"
                                                          for g in gain_list) + "};",
        f"static const char *const INPUT_NAMES[N_OUT] = {names([s.name for s in c.drives])};",
        f"#define STATE_NAME {c_string(STATE_FILE)}",
        f"#define STATE_FIRST_LINE {c_string(STATE_FIRST_LINE + chr(10))}", f"#define LOCK_NAME {c_string(STORE_LOCK)}",
        f"#define N_STORE_FILES {len(STORE_FILES)}",
        f"static const char *const STORE_FILES[N_STORE_FILES] = {names(STORE_FILES)};",
        f"#define N_EXO {len(c.exogenous)}", f"#define EXO_SLOTS {max(len(c.exogenous), 1)}",
        "static const int EXO_INDEX[EXO_SLOTS] = {" + (", ".join(f"R_{flat_name(x.name)}" for x in c.exogenous)
                                                     or "0") + "};",
        "static const double EXOGENOUS[N_SAMPLES][EXO_SLOTS] = {",
        c_rows(c.exogenous_table if c.exogenous else np.zeros((c.samples, 1))), "};",
        f"static const char CONFIG_SHA256[] = {c_string(c.configuration_sha256)};",
        f"static const char U_FF_HEADER[] = {c_string('time,' + ','.join(s.name for s in c.drives) + chr(10))};",
        "static const char LAST_TRIAL_HEADER[] = "
        + c_string("time," + ",".join([s.name for s in c.drives] + [c.measures[j].name for j in c.tracked]) + "\n")
        + ";",
        f"static const char HISTORY_HEADER[] = {c_string(c.history_header + chr(10))};",
        "static const char *const CONFIG_LINES[N_CONFIG_LINES] = {",
        ",\n".join("    " + c_string(line) for line in config_lines), "};", "",
        f"static const double U_MIN[N_OUT] = {{{', '.join(c_number(x) for x in c.lower)}}};",
        f"static const double U_MAX[N_OUT] = {{{', '.join(c_number(x) for x in c.upper)}}};",
        "static const double SOS[SECTION_SLOTS][6] = {",
        c_rows(c.q_sections if sections else np.zeros((1, 6))), "};",
        "static const double ZI[SECTION_SLOTS][2] = {", c_rows(c.q_initial if sections else np.zeros((1, 2))), "};",
        "static const double REFERENCE[N_SAMPLES][N_REF] = {", c_rows(c.reference), "};",
        "static const double INITIAL_FF[N_SAMPLES][N_OUT] = {", c_rows(c.initial_feedforward), "};", "",
        *_riccati_tables(c.riccati, m, p), "#endif", ""])


def _riccati_tables(r: RiccatiUpdate | None, m: int, p: int) -> list[str]:
    """The norm-optimal update's tables (NORM_OPTIMAL 0 and placeholders for a PD-family learner)."""
    if r is None:
        return ["#define NORM_OPTIMAL 0", "#define ORDER 1",
                "static const double RA[1][1] = {{0.0}}, RB[1][N_OUT] = {{0.0}}, RC[N_REF][1] = {{0.0}};",
                "static const double RGAINS[1][N_OUT][1] = {{{0.0}}}, RSOLVES[1][N_OUT][1] = {{{0.0}}};", ""]

    def blocks(table):  # (N, m, n) as nested initialisers
        return ",\n".join("    {" + ", ".join("{" + ", ".join(c_number(x) for x in row) + "}" for row in block) + "}"
                           for block in table)

    return ["#define NORM_OPTIMAL 1", f"#define ORDER {r.a.shape[0]}",
            "static const double RA[ORDER][ORDER] = {", c_rows(r.a), "};",
            "static const double RB[ORDER][N_OUT] = {", c_rows(r.b), "};",
            "static const double RC[N_REF][ORDER] = {", c_rows(r.c), "};",
            "static const double RGAINS[N_SAMPLES - 1][N_OUT][ORDER] = {", blocks(r.gains), "};",
            "static const double RSOLVES[N_SAMPLES - 1][N_OUT][ORDER] = {", blocks(r.solves), "};", ""]


def _documentation(c: Learner, variables: tuple[Variable, ...]) -> str:
    timing = ("the command at t_k uses the measurement at t_k (direct feedthrough, declared in the ModelStructure): "
              "a Gauss-Seidel master that sets the measured outputs before it reads the commands runs the law"
              if c.delay == 0 and c.fed_back else
              f"the command for step k uses measurements up to t_(k-{c.delay}); no direct feedthrough")
    body = f"""<p>Each simulation from 0 to {(c.samples - 1) * c.step_size!r} s at the communication step
h = {c.step_size!r} s is one trial of iterative learning control. The learner reads the folder named by
the String parameter <code>store</code> (relative to the simulating process's working directory) when it
is initialised, applies the feed-forward stored there plus its PD feedback ({timing}), and when the
simulation ends at its stop time it applies the learning law and writes the store again:
<code>u_ff.csv</code> (the next trial's feed-forward), <code>history.csv</code> (one row per trial),
<code>last_trial.csv</code>, <code>config.toml</code> and <code>learner.txt</code>. A simulation that
ends early does not count; one killed at any moment leaves the store as it was; a second simulation on
a store in use is refused, as is a store from another configuration or other gains. The learner needs
the outputs at the stop time: a master must set its inputs after the last step (as OMSimulator does), or
simulate one step past the stop time; a simulation that gives it neither does not count.</p>
"""
    return documentation_page(MODEL_IDENTIFIER, c.description, body, variables)


def learner_spec(learner: Learner, work_dir: Path) -> ModelSpec:
    """The builder's model of ``learner``; its generated table header and
    documentation are written into ``work_dir`` (kept until the build)."""
    c = learner
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    variables = connection_variables(c.measures, c.drives, ["store"] + [flat_name(x.name) for x in c.exogenous],
                                     "learner")
    variables += [Variable(flat_name(x.name), Causality.OUTPUT, Variability.DISCRETE, VarType.REAL,
                           f"{x.name} as the configuration's time series holds it (plant.exogenous_file)", x.unit)
                  for x in c.exogenous]
    for name, i, j, key in c.gain_parameters():
        measured = c.measures[(c.fed_back if key in ("psi1", "phi1") else c.tracked)[j]]
        per_second = key.startswith("phi")
        what = {"psi1": "feedback P", "phi1": "feedback D", "psi2": "learning P", "phi2": "learning D"}[key]
        variables.append(Variable(name, Causality.PARAMETER, Variability.FIXED, VarType.REAL,
                                  f"{what} gain, {c.drives[i].name} from {measured.name}",
                                  gain_unit(c.drives[i].unit, measured.unit, per_second), float(c.gains[key][i, j])))
    variables.append(Variable("store", Causality.PARAMETER, Variability.FIXED, VarType.STRING,
                              "the folder the learning is kept in from one simulation to the next, relative to the "
                              "working directory", start=DEFAULT_STORE))
    by_name = {v.name: v for v in variables}
    header = work_dir / "learner_tables.h"
    header.write_text(_tables_header(c, by_name))
    documentation = work_dir / "index.html"
    documentation.write_text(_documentation(c, tuple(variables)))
    feedthrough = ({flat_name(d.name): tuple(flat_name(c.measures[j].name) for j in c.fed_back) for d in c.drives}
                   if c.delay == 0 and c.fed_back else {})
    sources = (MODEL_DIR / "learner.c", PD_FEEDBACK, LIMITS, FILTER, RICCATI, SIGNALS, STORE, header)
    return ModelSpec(MODEL_IDENTIFIER, c.description, tuple(variables), sources, documentation,
                     DefaultExperiment(0.0, (c.samples - 1) * c.step_size, c.step_size), "1.0",
                     feedthrough=feedthrough)
