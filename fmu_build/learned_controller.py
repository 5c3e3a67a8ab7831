"""A learned ILC controller as a model of the builder: the feed-forward input
and the reference as tables compiled into the FMU, and a PD feedback on the
measured outputs (``models/learned_controller/controller.c``).

The tables are compiled in, not shipped as resources: the FMU then needs no
file access at run time (importers hand over resource locations in
different forms, FMI 2 a URI and FMI 3 a path, some none at all), the
instantiation token covers the tables, and a few thousand samples are a few
hundred kB of C. pyilc's ``export`` fills in ``LearnedController`` from a
run; nothing here knows pyilc.
"""

from __future__ import annotations

import html
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .codegen import c_rows
from .model_spec import NOTHING_AT_END, PD_FEEDBACK, DefaultExperiment, ModelSpec
from .variables import Causality, Unit, Variability, Variable, VarType

MODEL_DIR = Path(__file__).parent / "models" / "learned_controller"
MODEL_IDENTIFIER = "LearnedController"


def flat_name(name: str) -> str:
    """``name`` in the builder's flat naming grammar: every character other
    than a letter, digit or underscore becomes an underscore (``arm.tau`` is
    ``arm_tau``), and a leading digit gets an underscore before it."""
    flat = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return f"_{flat}" if flat[:1].isdigit() else flat


@dataclass
class Signal:
    """A plant variable the controller connects to: its name in the plant and
    its unit (None when the plant declares none)."""

    name: str
    unit: Unit | None = None


@dataclass
class LearnedController:
    """What a learning run hands to the builder.

    Parameters
    ----------
    drives : list[Signal]
        The plant inputs (m); the controller's outputs are named after them.
    measures : list[Signal]
        The plant outputs fed back (p, or none for a feed-forward-only law);
        the controller's inputs are named after them.
    tracked : list[Signal]
        The tracked outputs whose references the tables hold (p of them;
        measured output j uses tracked output j's reference).
    feedforward : ndarray, shape (N+1, m)
        The feed-forward input on t_k = k h, in the plant inputs' units.
    reference : ndarray, shape (N+1, p)
    psi, phi : ndarray, shape (m, p)
        The feedback's P and D gains (input unit per output unit, and per
        output unit per second).
    factor : float
        The angle factor 1 + cos b that multiplies both gains.
    delay : int
        Samples from a measurement to the command that uses it; 0 is direct
        feedthrough.
    step_size : float
        h, s.
    description : str
        One line for the importers (the run it came from).
    exogenous : list[Signal]
        Plant inputs the law does not drive that follow a time series in the
        run (its ``plant.exogenous_file``): the controller replays them as
        outputs named after them, value k at t_k, as the run set them.
    exogenous_table : ndarray, shape (N+1, len(exogenous)), optional
        Their values on t_k = k h.
    """

    drives: list[Signal]
    measures: list[Signal]
    tracked: list[Signal]
    feedforward: np.ndarray
    reference: np.ndarray
    psi: np.ndarray
    phi: np.ndarray
    factor: float
    delay: int
    step_size: float
    description: str = "A learned ILC controller"
    exogenous: list[Signal] = field(default_factory=list)
    exogenous_table: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.feedforward = np.atleast_2d(np.asarray(self.feedforward, dtype=float).T).T
        self.reference = np.atleast_2d(np.asarray(self.reference, dtype=float).T).T
        m, p_fb = len(self.drives), len(self.measures)
        if self.feedforward.shape[1] != m or self.reference.shape != (len(self.feedforward), len(self.tracked)):
            raise ValueError(f"tables of shape {self.feedforward.shape} and {self.reference.shape} for {m} driven "
                             f"inputs and {len(self.tracked)} tracked outputs")
        if p_fb and p_fb != len(self.tracked):
            raise ValueError(f"{p_fb} measured outputs for {len(self.tracked)} tracked ones: one each")
        self.psi, self.phi = np.asarray(self.psi, dtype=float), np.asarray(self.phi, dtype=float)
        if p_fb and (self.psi.shape != (m, p_fb) or self.phi.shape != (m, p_fb)):
            raise ValueError(f"gains of shape {self.psi.shape}, {self.phi.shape}; expected ({m}, {p_fb})")
        n_exo = len(self.exogenous)
        if self.exogenous_table is None:
            self.exogenous_table = np.zeros((len(self.feedforward), 0))
        self.exogenous_table = np.asarray(self.exogenous_table, dtype=float)
        if self.exogenous_table.ndim == 1:
            self.exogenous_table = self.exogenous_table[:, None]
        if self.exogenous_table.shape != (len(self.feedforward), n_exo):
            raise ValueError(f"an exogenous table of shape {self.exogenous_table.shape} for {n_exo} exogenous inputs "
                             f"over {len(self.feedforward)} samples")
        if not (np.isfinite(self.feedforward).all() and np.isfinite(self.reference).all()
                and np.isfinite(self.exogenous_table).all()):
            raise ValueError("the tables are not finite")
        if self.delay < 0:
            raise ValueError(f"delay = {self.delay} must be >= 0 samples")
        if not self.step_size > 0:
            raise ValueError(f"step size {self.step_size} s must be > 0")

    @property
    def samples(self) -> int:
        return len(self.feedforward)

    def gain_names(self, kind: str) -> list[list[str]]:
        """Parameter names of ``psi``/``phi`` entries: the bare name for one
        channel, ``psi_<input>_<output>`` otherwise."""
        return gain_names(kind, self.drives, self.measures)


def gain_names(kind: str, drives: list[Signal], measures: list[Signal]) -> list[list[str]]:
    """Parameter names of the entries of an m-by-p gain ``kind`` (``psi``,
    ``psi1``, ...) from ``measures`` to ``drives``: the bare name for one
    channel, ``<kind>_<input>_<output>`` otherwise."""
    if len(drives) == 1 and len(measures) == 1:
        return [[kind]]
    return [[f"{kind}_{flat_name(d.name)}_{flat_name(o.name)}" for o in measures] for d in drives]


def gain_unit(drive: Unit | None, measured: Unit | None, per_second: bool) -> Unit | None:
    if drive is None or measured is None:
        return None
    exponents = dict(drive.exponents)
    for base, power in measured.exponents.items():
        exponents[base] = exponents.get(base, 0) - power
    if per_second:
        exponents["s"] = exponents.get("s", 0) + 1
    exponents = {k: v for k, v in exponents.items() if v}
    return Unit(f"{drive.name}.s/{measured.name}" if per_second else f"{drive.name}/{measured.name}", exponents)


def _tables_header(controller: LearnedController, variables: dict[str, Variable]) -> str:
    c = controller
    m, p_in, p = len(c.drives), len(c.measures), len(c.tracked)
    slots = max(p_in, 1)

    def index_row(names):
        return "{" + ", ".join(f"R_{variables[n].c_name}" for n in names) + "}" if names else "{0}"

    def gain_rows(kind):  # no gain parameters without feedback: placeholders the C never reads
        return ", ".join(index_row(row) for row in c.gain_names(kind)) if p_in else ", ".join(["{0}"] * m)

    psi_rows, phi_rows = gain_rows("psi"), gain_rows("phi")
    return "\n".join([
        "/* Generated by fmu_build from a learning run: do not edit. */",
        "#ifndef LEARNED_TABLES_H", "#define LEARNED_TABLES_H", "", '#include "variables.h"', "",
        f"#define N_SAMPLES {c.samples}L", f"#define N_OUT {m}", f"#define N_IN {p_in}", f"#define N_REF {p}",
        f"#define N_EXO {len(c.exogenous)}", f"#define EXO_SLOTS {max(len(c.exogenous), 1)}",
        f"#define IN_SLOTS {slots}", f"#define DELAY {c.delay}", f"#define STEP_SIZE {float(c.step_size)!r}", "",
        f"static const int OUT_INDEX[N_OUT] = {index_row([flat_name(d.name) for d in c.drives])};",
        f"static const int IN_INDEX[IN_SLOTS] = {index_row([flat_name(o.name) for o in c.measures])};",
        f"static const int REF_INDEX[N_REF] = {index_row([flat_name(t.name) + '_reference' for t in c.tracked])};",
        f"static const int PSI_INDEX[N_OUT][IN_SLOTS] = {{{psi_rows}}};",
        f"static const int PHI_INDEX[N_OUT][IN_SLOTS] = {{{phi_rows}}};",
        f"static const int EXO_INDEX[EXO_SLOTS] = {index_row([flat_name(x.name) for x in c.exogenous])};", "",
        "static const double FEEDFORWARD[N_SAMPLES][N_OUT] = {", c_rows(c.feedforward), "};", "",
        "static const double REFERENCE[N_SAMPLES][N_REF] = {", c_rows(c.reference), "};", "",
        "static const double EXOGENOUS[N_SAMPLES][EXO_SLOTS] = {",
        c_rows(c.exogenous_table if c.exogenous else np.zeros((c.samples, 1))), "};", "",
        "#endif", ""])


def _documentation(controller: LearnedController, spec_variables: tuple[Variable, ...]) -> str:
    c = controller
    timing = ("the output at t_k depends on the input at t_k (direct feedthrough, declared in the "
              "ModelStructure): a master must set the measured outputs before it reads the commands, as a "
              "Gauss-Seidel master ordered by the dependencies does" if c.delay == 0 else
              f"the command for step k uses the measurement at t_(k-{c.delay}); no direct feedthrough, so a "
              "Jacobi master (step all, then copy the connections) replays it")
    exogenous = (f" The outputs {html.escape(', '.join(x.name for x in c.exogenous))} replay the run's "
                 "exogenous inputs: their value at t_k is the series' sample k, as the run set it before step k."
                 if c.exogenous else "")
    body = f"""<p>The feed-forward input ff and the reference r are tables over t_k = k h, h = {c.step_size!r} s,
k = 0..{c.samples - 1}, compiled into the FMU. The commands are</p>
<pre>
u[k] = ff[k] + factor (psi e[j] + phi (e[j] - e[j-1]) / h),   j = k - {c.delay},
e[j] = r[j] - measured output at t_j
</pre>
<p>with no feedback while j &lt; 0 and no derivative term at j = 0; {timing}. The communication step must be h.
Past the horizon the tables hold their last values (ff[N], r[N]).{exogenous}</p>
"""
    return documentation_page(MODEL_IDENTIFIER, c.description, body, spec_variables)


def documentation_page(identifier: str, description: str, body: str, variables: tuple[Variable, ...]) -> str:
    """An FMU's ``documentation/index.html``: its name, its one line, ``body``
    (HTML) and the table of its variables."""
    return f"""<!DOCTYPE html>
<html lang="en">
<head><meta charset="utf-8"><title>{identifier}</title></head>
<body>
<h1>{identifier}</h1>
<p>{html.escape(description)}.</p>
{body}{variables_table(variables)}
</body>
</html>
"""


def variables_table(variables: tuple[Variable, ...]) -> str:
    """An HTML table of the variables for an FMU's documentation page."""
    rows = "\n".join(f"<tr><td>{html.escape(v.name)}</td><td>{v.causality.value}</td>"
                     f"<td>{html.escape(v.unit.name) if v.unit else ''}</td>"
                     f"<td>{'' if v.start is None else html.escape(repr(v.start))}</td>"
                     f"<td>{html.escape(v.description)}</td></tr>" for v in variables)
    return ("<table>\n<tr><th>name</th><th>causality</th><th>unit</th><th>start</th><th>description</th></tr>\n"
            f"{rows}\n</table>")


def connection_variables(measures: list[Signal], drives: list[Signal], others: list[str], what: str) -> list[Variable]:
    """The inputs (named after the plant outputs ``measures``) and outputs
    (after the plant inputs ``drives``) of an FMU in a loop with the plant;
    a ValueError when their flat names, or those and ``others``, clash."""
    names = [flat_name(s.name) for s in [*drives, *measures]] + others
    if len(set(names)) != len(names):
        raise ValueError(f"the {what}'s variable names {names} are not distinct")
    variables = [Variable(flat_name(s.name), Causality.INPUT, Variability.CONTINUOUS, VarType.REAL,
                          f"measured {s.name}", s.unit, 0.0) for s in measures]
    return variables + [Variable(flat_name(d.name), Causality.OUTPUT, Variability.DISCRETE, VarType.REAL,
                                 f"command for {d.name}", d.unit) for d in drives]


def learned_controller_spec(controller: LearnedController, work_dir: Path) -> ModelSpec:
    """The builder's model of ``controller``; its generated table header and
    documentation are written into ``work_dir`` (kept until the build)."""
    c = controller
    work_dir = Path(work_dir)
    work_dir.mkdir(parents=True, exist_ok=True)
    variables = connection_variables(c.measures, c.drives, [flat_name(x.name) for x in c.exogenous]
                                     + [flat_name(t.name) + "_reference" for t in c.tracked], "controller")
    variables += [Variable(flat_name(t.name) + "_reference", Causality.OUTPUT, Variability.DISCRETE, VarType.REAL,
                           f"reference of {t.name}", t.unit) for t in c.tracked]
    variables += [Variable(flat_name(x.name), Causality.OUTPUT, Variability.DISCRETE, VarType.REAL,
                           f"{x.name} as the run's time series held it (plant.exogenous_file)", x.unit)
                  for x in c.exogenous]
    for kind, gains, per_second in (("psi", c.psi, False), ("phi", c.phi, True)):
        if not c.measures:
            break
        for i, row in enumerate(c.gain_names(kind)):
            for j, name in enumerate(row):
                variables.append(Variable(name, Causality.PARAMETER, Variability.FIXED, VarType.REAL,
                                          f"feedback {'D' if per_second else 'P'} gain, {c.drives[i].name} from "
                                          f"{c.measures[j].name}",
                                          gain_unit(c.drives[i].unit, c.measures[j].unit, per_second),
                                          float(gains[i, j])))
    variables.append(Variable("factor", Causality.PARAMETER, Variability.FIXED, VarType.REAL,
                              "angle factor 1 + cos b multiplying the gains", Unit("1", {}), float(c.factor)))
    by_name = {v.name: v for v in variables}
    header = work_dir / "learned_tables.h"
    header.write_text(_tables_header(c, by_name))
    documentation = work_dir / "index.html"
    documentation.write_text(_documentation(c, tuple(variables)))
    feedthrough = ({flat_name(d.name): tuple(flat_name(s.name) for s in c.measures) for d in c.drives}
                   if c.delay == 0 and c.measures else {})
    return ModelSpec(MODEL_IDENTIFIER, c.description, tuple(variables), (MODEL_DIR / "controller.c", PD_FEEDBACK, NOTHING_AT_END, header),
                     documentation, DefaultExperiment(0.0, (c.samples - 1) * c.step_size, c.step_size), "1.0",
                     feedthrough=feedthrough)
