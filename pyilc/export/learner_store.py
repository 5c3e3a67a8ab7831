"""A learner's store read back in pyilc: the folder the learner FMU keeps its
learning in (``u_ff.csv``, ``last_trial.csv``, ``history.csv``,
``config.toml``, ``learner.txt``; ``fmu_build/models/learner/learner.c``
writes them). ``read_store`` reads it as pyilc reads a run folder: the
history as a ``RunHistory`` (``.plot()``, ``.to_csv()``), the configuration,
the next trial's feed-forward and the last trial; ``pyilc export STORE``
exports the controller it learned and ``pyilc learner --report STORE``
draws its convergence.

Reading takes the store's lock, as the learner does, so a store is not read
while a simulation writes it; a commit the last simulation made and did not
move into place is finished first, as the learner's next setup would. The
state file and the commit are the kernel library's C (``ilc_store.h``), the
learner's own, which pyilc compiles as a native module to read a store."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

import ilc_kernels
from fmu_build.learned_controller import LearnedController, gain_names
from fmu_build.learner import STATE_FILE, STATE_FIRST_LINE, STORE_FILES

from ..errors import RunFolderError
from ..experiment.config import RunConfig, from_dict, has_input_limits, read_toml
from ..experiment.setup import feedback_of, reference_trajectory
from ..native import NativeModule
from ..run.history import RunHistory, history_fields
from ..run.rundir import RunFolder
from .learner import configuration_sha256
from .loop_files import ExportError, plant_facts, signal_of
from .run_export import Export, write_export



class StoreError(RunFolderError):
    """A folder is not a learner's store, or not a whole one.

    Examples
    --------
    >>> import pyilc, tempfile
    >>> pyilc.read_store(tempfile.mkdtemp())
    Traceback (most recent call last):
    ...
    pyilc.export.learner_store.StoreError: ... is not a learner's store: it has no learner.txt ...
    """


DAMAGED = ("the store is damaged (its files disagree, or one is torn or unreadable) and is left as it is: restore "
           "it, or give the learner another store")
"""The end of every refusal of a store whose files disagree, as the learner says it."""


@dataclass
class LearnerStore:
    """What a learner's store holds.

    Attributes
    ----------
    path : Path
    config : RunConfig
        The configuration the learner was made from.
    history : RunHistory
        One record per trial the learner finished.
    configuration_sha256 : str
    cos_beta : float
        cos b of the angle factor the next trial applies (0 for the laws without).
    gains : dict[str, float]
        The learner's gain parameters as the simulations set them.
    feedforward : ndarray, shape (N+1, m)
        The next trial's feed-forward, in the inputs' units.
    last_u, last_y : ndarray, shape (N+1, m) and (N+1, p)
        The last trial's applied input and tracked outputs.
    stopped : bool
        The last trial diverged (passed ``divergence_bound``): the learner
        runs no more trials in this store.

    Examples
    --------
    ``read_store`` returns one for a store a learner FMU's simulations made
    (the learner's page runs them); its fields:

    >>> import dataclasses, pyilc
    >>> [f.name for f in dataclasses.fields(pyilc.LearnerStore)][:4]
    ['path', 'config', 'history', 'configuration_sha256']
    """

    path: Path
    config: RunConfig
    history: RunHistory
    configuration_sha256: str
    cos_beta: float
    gains: dict[str, float]
    feedforward: np.ndarray
    last_u: np.ndarray
    last_y: np.ndarray
    stopped: bool = False

    @property
    def trials(self) -> int:
        return len(self.history)

    @property
    def factor(self) -> float:
        """The angle factor 1 + cos b the next trial applies (1 for a law without angle factors)."""
        return 1.0 + self.cos_beta


def is_store(path: Path | str) -> bool:
    """Whether ``path`` is a learner's store (it has ``learner.txt``)."""
    return (Path(path) / STATE_FILE).is_file()


STORE_DECLARATIONS = """
int pyilc_store_state(const char *text, const char *first_line, char *sha, long *trials, double *cos_beta,
                      int *stopped, long *gains_at);
long pyilc_store_next_gain(const char *text, long at, char *name, size_t name_len, double *value);
int pyilc_store_roll_forward(const char *store, const char *const *names, int count, char *msg, size_t msg_len);
const char *pyilc_store_check_history(const char *text, const char *header, long trials, long *rows);
"""

STORE_SOURCE = r"""
#include "ilc_store.h"

/* store_parse_state's fields (sha: STORE_SHA_LEN bytes); whether the state is whole */
int pyilc_store_state(const char *text, const char *first_line, char *sha, long *trials, double *cos_beta,
                      int *stopped, long *gains_at)
{
    StoreState state;
    store_parse_state(text, first_line, &state);
    memcpy(sha, state.sha, STORE_SHA_LEN);
    *trials = state.trials;
    *cos_beta = state.cos_beta;
    *stopped = state.stopped;
    *gains_at = state.gains_at;
    return store_state_whole(&state);
}

long pyilc_store_next_gain(const char *text, long at, char *name, size_t name_len, double *value)
{
    return store_next_gain(text, at, name, name_len, value);
}

int pyilc_store_roll_forward(const char *store, const char *const *names, int count, char *msg, size_t msg_len)
{
    return store_roll_forward(store, names, count, msg, msg_len);
}

const char *pyilc_store_check_history(const char *text, const char *header, long trials, long *rows)
{
    return store_check_history(text, header, trials, rows);
}
"""

STORE = NativeModule("_pyilc_store", STORE_DECLARATIONS, STORE_SOURCE, (ilc_kernels.STORE,))
"""The learner's store format and commit (``ilc_store.h``), which the learner FMU compiles too."""


@dataclass(frozen=True)
class StoreState:
    """What ``learner.txt`` says: the learner's configuration hash, the trials
    the store holds, cos b the next trial applies, whether the learning
    stopped, and the gains it was learned with (name and value)."""

    configuration_sha256: str
    trials: int
    cos_beta: float
    stopped: bool
    gains: dict[str, float]


def _store_module():
    """The store's C (a StoreError saying why where it cannot be built: reading a store needs the C compiler the
    learner was built with)."""
    module = STORE.load()
    if module is None:
        raise StoreError(f"reading a learner's store needs its C reader (ilc_store.h), which cannot be built here: "
                         f"{STORE.error}")
    return module


def _finish_commit(path: Path) -> None:
    """A commit the last simulation made and did not move into place finished, a pending one removed, as the
    learner's next setup does (``store_roll_forward``)."""
    module = _store_module()
    ffi = module.ffi
    names = [ffi.new("char[]", name.encode()) for name in STORE_FILES]
    message = ffi.new("char[]", 1024)
    if module.lib.pyilc_store_roll_forward(str(path).encode(), ffi.new("char *[]", names), len(names), message,
                                           1024):
        raise StoreError(ffi.string(message).decode(errors="replace"))


def _state(file: Path) -> StoreState:
    """``learner.txt`` as the learner reads it (``store_parse_state``): a StoreError unless it has every line."""
    try:
        text = file.read_bytes()
    except OSError as exc:
        raise StoreError(f"{file} cannot be read ({exc.strerror or exc}); {DAMAGED}") from None
    module = _store_module()
    ffi, lib = module.ffi, module.lib
    buffer, sha = ffi.new("char[]", text), ffi.new("char[]", 128)
    trials, cos_beta, stopped, gains_at = ffi.new("long *"), ffi.new("double *"), ffi.new("int *"), ffi.new("long *")
    whole = lib.pyilc_store_state(buffer, (STATE_FIRST_LINE + "\n").encode(), sha, trials, cos_beta, stopped, gains_at)
    if not whole:
        raise StoreError(f"{file} is not a learner's state (its first line {STATE_FIRST_LINE!r}, a "
                         f"configuration_sha256 line, a trials line and a finite cos_beta line); {DAMAGED}")
    gains, at = {}, gains_at[0]
    name, value = ffi.new("char[]", 256), ffi.new("double *")
    end = text.find(b"\0") if b"\0" in text else len(text)  # where the C text ends, as the learner reads it
    while 0 <= at < end:
        after = lib.pyilc_store_next_gain(buffer, at, name, 256, value)
        if after < 0:
            raise StoreError(f"{file}'s line at byte {at} is not a gain line (gain <name> <value>); {DAMAGED}")
        gains[ffi.string(name).decode()] = value[0]
        at = after
    return StoreState(ffi.string(sha).decode(), trials[0], cos_beta[0], bool(stopped[0]), gains)


def _history(path: Path, config: RunConfig, trials: int) -> RunHistory:
    """The store's ``history.csv``, checked as the learner checks it (``store_check_history``: its header, one
    whole row per trial numbered 0, 1, ..., as many as ``learner.txt`` counts, ``trials``), then read as a run's."""
    file = path / "history.csv"
    try:
        text = file.read_bytes()
    except OSError as exc:
        raise StoreError(f"{file} cannot be read ({exc.strerror or exc}); {DAMAGED}") from None
    header = ",".join(history_fields(list(config.plant.tracked), has_input_limits(config),
                                     settled_after_s=config.settled_after_s)) + "\n"
    module = _store_module()
    ffi = module.ffi
    rows = ffi.new("long *")
    problem = module.lib.pyilc_store_check_history(ffi.new("char[]", text), header.encode(), trials, rows)
    if problem != ffi.NULL:
        raise StoreError(f"{file} is not the learner's history of {trials} trials ({ffi.string(problem).decode()}: "
                         f"trial {rows[0]}); {DAMAGED}")
    if rows[0] != trials:
        raise StoreError(f"{path}: {STATE_FILE} counts {trials} trials, {file} holds {rows[0]} rows; {DAMAGED}")
    try:
        return RunHistory.from_csv(file)
    except ValueError as exc:  # a row of the learner's form whose numbers are not numbers
        raise StoreError(f"{exc}; {DAMAGED}") from None


def _table(path: Path, columns: int, rows: int) -> np.ndarray:
    try:
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise StoreError(f"{path} cannot be read as the store's table ({exc})") from None
    if table.shape != (rows, 1 + columns):
        raise StoreError(f"{path} holds a table of shape {table.shape}; the store's configuration makes it "
                         f"({rows}, {1 + columns})")
    return table[:, 1:]


def read_store(path: Path | str) -> LearnerStore:
    """The learner's store at ``path`` (a StoreError for a folder that is
    not one, or not whole; a RunFolderError while a simulation holds it).

    Parameters
    ----------
    path : str or Path
        The folder a learner FMU's ``store`` parameter named.

    Returns
    -------
    LearnerStore
        Its configuration, history, next feed-forward and last trial.

    Raises
    ------
    StoreError
        Not a store, or one whose files disagree (the message says which).

    Examples
    --------
    >>> import pyilc, tempfile
    >>> pyilc.read_store(tempfile.mkdtemp())  # an empty folder is no store
    Traceback (most recent call last):
    ...
    pyilc.export.learner_store.StoreError: ... is not a learner's store: it has no learner.txt (a store is made by the first simulation of a pyilc learner FMU)
    """
    path = Path(path)
    if not is_store(path):
        raise StoreError(f"{path} is not a learner's store: it has no {STATE_FILE} (a store is made by the first "
                         "simulation of a pyilc learner FMU)")
    with RunFolder(path).lock("a simulation is learning in the store: read it when that simulation has ended"):
        _finish_commit(path)
        state = _state(path / STATE_FILE)
        config = from_dict(read_toml(path / "config.toml", "the store's config.toml"))
        history = _history(path, config, state.trials)
        n, m, p = config.plant.n_steps + 1, len(config.plant.inputs), len(config.plant.tracked)
        feedforward = _table(path / "u_ff.csv", m, n)
        last = _table(path / "last_trial.csv", m + p, n)
    return LearnerStore(path, config, history, state.configuration_sha256, state.cos_beta, state.gains,
                        feedforward, last[:, :m], last[:, m:], state.stopped)


def export_store(store_dir: Path | str, out_dir: Path | str | None = None) -> Export:
    """Export the controller a learner FMU learned in its store ``store_dir``
    (``pyilc learner``): the feed-forward of the trial the store would run
    next, the law's feedback with that trial's angle factor and the gains the
    simulations set. Into ``out_dir`` (default ``store_dir/export``), as
    ``export_run`` writes; nothing is written when the store cannot be read.

    Parameters
    ----------
    store_dir : str or Path
        A learner's store.
    out_dir : str or Path, optional
        Where to write (default ``store_dir/export``).

    Returns
    -------
    Export
        As ``export_run`` returns it.

    Raises
    ------
    StoreError, ExportError
        Not a whole store, or its plant FMU is not where its configuration says.

    Examples
    --------
    >>> import pyilc, tempfile
    >>> pyilc.export_store(tempfile.mkdtemp())  # what a store is and how it is made: see the learner's page
    Traceback (most recent call last):
    ...
    pyilc.export.learner_store.StoreError: ... is not a learner's store: it has no learner.txt ...
    """
    store = read_store(store_dir)
    config = store.config
    if not Path(config.plant.fmu).exists():
        raise ExportError(f"the store's plant {config.plant.fmu} is not there (paths are relative to the folder the "
                          "learner was made in)")
    if not store.trials:
        raise ExportError(f"{store.path} holds no finished trial to export")
    if store.stopped:
        raise ExportError(f"the learning in {store.path} diverged at trial {store.trials - 1}; its controller is not "
                          "exported")
    if configuration_sha256(config) != store.configuration_sha256:
        raise ExportError(f"{store.path} was learned on other files than {config.plant.fmu} and the configuration's "
                          "other files hold now; the exported system would connect another plant")
    plant = config.plant
    facts = plant_facts(config, {})
    drives = [signal_of(facts[n]) for n in plant.inputs]
    pd = feedback_of(config, store.factor)
    measures = [signal_of(facts[n]) for n in config.law.feedback_outputs] if pd is not None else []
    gains = {}
    for kind in ("psi1", "phi1"):
        names = gain_names(kind, drives, measures)
        gains[kind] = np.array([[store.gains[name] for name in row] for row in names]) if measures else \
            np.zeros((len(drives), 0))
    final = store.history[-1]
    controller = LearnedController(
        drives=drives, measures=measures, tracked=[signal_of(facts[n]) for n in plant.tracked],
        feedforward=store.feedforward, reference=reference_trajectory(config), psi=gains["psi1"], phi=gains["phi1"],
        factor=store.factor if pd is not None else 1.0, delay=pd.delay if pd is not None else 0,
        step_size=plant.step_size,
        description=f"The {config.law.name} controller a learner learned in {store.path.name} ({store.trials} "
                    f"trials, the last at RMS error {final.rms_error:.4g})")
    notes = [f"the controller applies the feed-forward of trial {store.trials}, the trial the store would run next"]
    return write_export(controller, config, facts, Path(out_dir) if out_dir is not None else store.path / "export",
                         notes)
