"""The plant: a Co-Simulation FMU stepped through trials with fmpy.

``FmuPlant`` opens the FMU once (its description read and checked,
``description``; its calls chosen for its FMI version, ``fmi``), rewinds it
between trials (restoring the FMU state saved after initialisation when the
FMU can, else reset and initialise again) and runs each trial in the
compiled loop (``compiled``) when it can, else in the Python loop
(``python_loop``), a feedback acting inside the trial at every
communication point.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path

import numpy as np
from fmpy import extract

from ..errors import ConfigError, PlantError
from ..feedback import Feedback, LinearPD, linear_pd_of
from . import compiled as compiled_loop, python_loop
from .channels import is_array, sized_variables
from .description import bind_variables, fmu_file, read_fmu_description, variable_unit
from .extraction import ExtractionFolder
from .fmi import FmiInstance, open_instance
from .options import PlantOptions
from .trial import Trial, TrialLayout, change_within_limits, clipped_away


class FmuPlant:
    """One FMU instance reused for every trial.

    Parameters
    ----------
    fmu : Path
        Co-Simulation FMU, FMI 2.0 or 3.0 (default ``options.fmu``).
    options : PlantOptions
        The signals, horizon and parameters: name the inputs and the
        tracked outputs (``pyilc.arm_plant_options()`` gives the arm's).
    measured : list of str, optional
        Outputs a feedback reads, recorded after the tracked ones.

    Raises
    ------
    PlantError
        A file that is missing or not a Co-Simulation FMU pyilc can run, or
        a name, value or size the FMU does not have (the message names it).

    Examples
    --------
    >>> import numpy as np, pyilc
    >>> options = pyilc.PlantOptions(inputs=["tau"], tracked=["tip_angle"], stop_time=1.0)  # the arm, 1 s at 1 ms
    >>> with pyilc.FmuPlant("build/fmi2/FlexibleArm.fmu", options) as plant:
    ...     trial = plant.run_trial(np.full((options.n_steps + 1, 1), 0.1))  # 0.1 N.m held for 1 s
    ...     unit = plant.unit("tip_angle")
    >>> round(float(trial.output("tip_angle")[-1]), 4), unit
    (0.2157, 'rad')
    """

    def __init__(self, fmu: Path | str | None = None, options: PlantOptions | None = None,
                 measured: list[str] | tuple[str, ...] = ()):
        self.options = options or PlantOptions()
        self.fmu = fmu_file(self.options.fmu if fmu is None else fmu)
        problem = self.options.grid_and_choices_problem()
        if problem:
            raise ConfigError(problem)
        self.recorded: tuple[str, ...] = tuple(self.options.recorded(measured))
        """Every output recorded, in the order of a trial's columns (``PlantOptions.recorded``)."""
        limits = self.options.input_limits()  # a ConfigError for a list of limits of another length
        rate_steps = self.options.input_rate_steps()
        self.input_rate_steps: tuple[float, ...] | None = None if rate_steps is None else tuple(rate_steps.tolist())
        """The largest change of each driven input's applied value from one sample to the next
        (``PlantOptions.input_rate_steps``), or None for no rate limit."""
        self.input_limits: tuple[tuple[float, ...], tuple[float, ...]] | None = \
            None if limits is None else (tuple(limits[0].tolist()), tuple(limits[1].tolist()))
        """(lower, upper) of each driven input's applied value, or None for no limits."""
        self.exogenous: dict[str, np.ndarray] = self.options.exogenous_series()
        """``PlantOptions.exogenous_file``'s inputs on the time grid."""
        md = read_fmu_description(self.fmu)  # refuses a file that is not an FMU, or a hostile one, before extracting
        self._extraction = ExtractionFolder()
        self._unzipdir = self._extraction.path
        try:
            extract(str(self.fmu), unzipdir=self._unzipdir)
            self._open(md)
        except BaseException:  # Ctrl-C included: nothing extracted is left behind
            self._extraction.remove()
            raise

    # ---- set-up -------------------------------------------------------

    def _open(self, md) -> None:
        if md.coSimulation is None:
            raise PlantError(f"{self.fmu} has no Co-Simulation interface")
        self._check_binary(md)
        self.model_description = md
        self.fmi_version = 2 if md.fmiVersion == "2.0" else 3
        opts = self.options
        self._variables = sized_variables(md.modelVariables, opts.parameters)  # arrays the structural parameters size
        self._bindings = bind_variables(self.fmu, self._variables, opts, self.recorded, list(self.exogenous),
                                        self.input_limits, self.fmi_version)
        self._fmi: FmiInstance = open_instance(md, self._unzipdir)
        self.messages: list[str] = self._fmi.messages
        """Every message the FMU logged, oldest first."""
        self._state = None
        can_state = bool(md.coSimulation.canGetAndSetFMUstate)
        if opts.rewind == "state" and not can_state:
            raise PlantError(f"{self.fmu} cannot get and set its FMU state (rewind = 'state')")
        self.rewind_method = "state" if (opts.rewind in ("auto", "state") and can_state) else "reset"
        self._fmi.initialize(self._set_start_values)
        if self.rewind_method == "state":
            try:
                self._state = self._fmi.get_state()
            except PlantError:
                if opts.rewind == "state":
                    raise
                self.rewind_method = "reset"  # the FMU claims the capability but refused: fall back
        names = list(self.exogenous)
        exo = np.ascontiguousarray(np.column_stack([self.exogenous[name] for name in names]), dtype=float) \
            if names else None  # (N+1, k), the same every trial
        self._layout = TrialLayout(self._fmi, self._bindings.inputs, self._bindings.outputs,
                                   self._variables[opts.disturbance].valueReference if opts.disturbance else None,
                                   [self._variables[name].valueReference for name in names], exo)

    def _check_binary(self, md) -> None:
        """A PlantError when the FMU carries no binary for this platform."""
        from fmpy import platform, platform_tuple, sharedLibraryExtension
        binaries = Path(self._unzipdir) / "binaries"
        folder = platform if md.fmiVersion == "2.0" else platform_tuple
        library = binaries / folder / (md.coSimulation.modelIdentifier + sharedLibraryExtension)
        if not library.is_file():
            present = sorted(p.name for p in binaries.iterdir() if p.is_dir()) if binaries.is_dir() else []
            raise PlantError(f"{self.fmu} has no binary for this platform (binaries/{folder}/{library.name}); "
                             f"it has binaries for: {', '.join(present) or 'none'}")

    def unit(self, name: str) -> str:
        """The unit the FMU declares for variable ``name`` ("" if none; an
        array element's is its array's)."""
        return variable_unit(name, self._variables)

    def _set_start_values(self) -> None:
        """The structural parameters (FMI 3, in Configuration Mode), then the parameters and the fixed inputs,
        before initialisation."""
        fmi = self._fmi
        structural = {name: value for name, value in self.options.parameters.items()
                      if self._variables[name].causality == "structuralParameter"}
        if structural:
            fmi.configure([(self._variables[name], [int(x) for x in np.ravel(value)])
                           for name, value in structural.items()])
        for vr, values in self._bindings.held.items():  # an array's elements, row-major
            fmi.set_reals([vr], values)
        for name, series in self.exogenous.items():
            fmi.set_reals([self._variables[name].valueReference], [float(series[0])])
        for name, value in self.options.parameters.items():
            v = self._variables[name]
            if name in structural:
                continue
            values = [float(x) for x in np.ravel(value)]
            if v.type in ("Integer", "Int32"):
                if any(x != int(x) for x in values):
                    raise PlantError(f"parameter {name} = {value} must be an integer")
                fmi.set_integers([v.valueReference], [int(x) for x in values])
            else:
                fmi.set_reals([v.valueReference], values)

    def real_values(self, names: tuple[str, ...] | list[str]) -> dict[str, float]:
        """Current values of the FMU's real variables among ``names`` (for
        instance calculated parameters after initialisation); a name the FMU
        does not have, or not as a real, is left out."""
        present = [n for n in names if n in self._variables and self._variables[n].type in ("Real", "Float64")
                   and not is_array(self._variables[n])]
        if not present:
            return {}
        values = self._fmi.get_reals([self._variables[n].valueReference for n in present])
        return {n: float(v) for n, v in zip(present, values)}

    # ---- trials -------------------------------------------------------

    def rewind(self) -> None:
        """Put the FMU back at t = 0 at rest, parameters and fixed inputs as configured."""
        if self.rewind_method == "state":
            self._fmi.set_state(self._state)
        else:
            self._fmi.reset()
            self._fmi.initialize(self._set_start_values)

    def run_trial(self, u_ff: np.ndarray, feedback: Feedback | None = None,
                  disturbance: np.ndarray | None = None) -> Trial:
        """Run one trial from rest.

        Parameters
        ----------
        u_ff : ndarray, shape (N+1, m) or (N+1,) for one input
            Feed-forward input in the inputs' units; ``u_ff[k]`` is held
            over [t_k, t_k+1).
        feedback : Feedback, optional
            Added to the input at every step from the outputs just measured.
        disturbance : ndarray, shape (N+1,), optional
            Disturbance on ``PlantOptions.disturbance``.

        Returns
        -------
        Trial
            ``u`` of shape (N+1, m).
        """
        opts = self.options
        n, m = opts.n_steps, len(opts.inputs)
        u_ff = np.asarray(u_ff, dtype=float)
        if u_ff.ndim == 1 and m == 1:
            u_ff = u_ff[:, None]
        if u_ff.shape != (n + 1, m):
            raise PlantError(f"u_ff has shape {u_ff.shape}, expected ({n + 1}, {m}): N+1 samples of "
                             f"{', '.join(opts.inputs)}")
        if disturbance is not None:
            disturbance = np.asarray(disturbance, dtype=float)
            if disturbance.shape != (n + 1,) or self._layout.vr_dist is None:
                raise PlantError(f"the disturbance needs shape ({n + 1},) and an FMU input for it "
                                 "(PlantOptions.disturbance)")
        form = linear_pd_of(feedback)
        module = self._compiled_loop(feedback, form)
        start = time.perf_counter()
        self.rewind()
        rewind_s = time.perf_counter() - start
        common = (self._layout, self._fmi, opts, self.recorded)
        limits = (self.input_limits, self.input_rate_steps)
        if module is not None:
            u, outputs = compiled_loop.run_trial(module, *common, u_ff, form, disturbance, *limits)
        else:
            u, outputs = python_loop.run_trial(*common, u_ff, feedback, disturbance, *limits)
        return Trial(opts.time_grid(), u, outputs, tuple(self.recorded), time.perf_counter() - start, rewind_s)

    def changed_input_responses(self, u: np.ndarray, changes: np.ndarray, outputs: list[str] | tuple[str, ...],
                                samples: tuple[int, int] | None = None) -> tuple[Trial, np.ndarray, int]:
        """The trial on ``u`` and the response of ``outputs`` to a change of
        each input at each sample along it: what the plant does when
        ``u[j, i]`` is changed by ``changes[i]`` and the rest of ``u`` is
        kept, less what it does on ``u``, divided by the change applied.

        Where the FMU can save its state (``rewind_method == "state"``),
        each changed trial starts from the state saved at t_j on the trial
        on ``u``, N - j steps (N(N+1)/2 per input in all); else each is a
        whole trial from the start (N^2 steps per input). No feedback, noise
        or disturbance; fixed inputs, the exogenous series and the input
        limits as in ``run_trial``. With ``plant.input_rate_max`` the trial on
        ``u`` is rate-limited as ``run_trial``'s, and each changed trial
        applies that trial's inputs with the one change, the rate limit off:
        the FMU's own response to the change (which a constrained update's
        rate rows then bound).

        Parameters
        ----------
        u : ndarray, shape (N+1, m)
            The input the trials are about, in the inputs' units.
        changes : ndarray, shape (m,)
            The change of each input, in its unit; at a sample where the
            input's limit leaves it no room that way, it is made the other
            way (the response is per unit of the change applied).
        outputs : list of str
            Recorded outputs whose responses are returned.
        samples : (int, int), optional
            The samples j_from <= j < j_to whose changes are simulated
            (default all, 0 to N), so that processes can share the work.

        Returns
        -------
        trial : Trial
            The trial on ``u``.
        responses : ndarray, shape (j_to - j_from, m, N+1, p)
            ``responses[j - j_from, i, k, o]``: output o at t_k after the
            change of input i at sample j, per unit of the change; 0 for
            k <= j.
        steps : int
            The FMU steps all of it took.
        """
        opts = self.options
        n, m = opts.n_steps, len(opts.inputs)
        u = np.asarray(u, dtype=float).reshape(n + 1, m)
        changes = np.asarray(changes, dtype=float).reshape(m)
        if self._layout.grouped:
            raise PlantError("the responses along a trial are computed for scalar inputs and outputs; the FMU's "
                             "driven or recorded variables are arrays")
        if not (np.all(np.isfinite(changes)) and np.all(changes != 0)):
            raise PlantError(f"the input changes {changes.tolist()} must be finite and non-zero")
        columns = [self.recorded.index(name) for name in outputs]
        first, last = samples if samples is not None else (0, n)
        if not 0 <= first <= last <= n:
            raise PlantError(f"samples {samples} must lie within 0..{n}")
        if self.rewind_method == "state":
            module = self._compiled_loop(None, None) if m <= compiled_loop.MAX_FEEDBACK_CHANNELS else None
            common = (self._layout, self._fmi, opts, self.recorded, u, changes)
            limits = (self.input_limits, self.input_rate_steps)
            start = time.perf_counter()
            self.rewind()
            if module is not None:
                applied, recorded, responses, steps = compiled_loop.changed_responses(module, *common, first, last,
                                                                                      *limits)
                responses = responses[..., columns]
            else:
                applied, recorded, responses, steps = python_loop.responses_from_states(*common, columns, first, last,
                                                                                        *limits)
            return Trial(opts.time_grid(), applied, recorded, tuple(self.recorded), time.perf_counter() - start), \
                responses, steps
        base = self.run_trial(u)
        responses = np.zeros((last - first, m, n + 1, len(columns)))
        for j in range(first, last):
            for i in range(m):
                changed = base.u.copy()  # the inputs the trial applied (u clipped, rate-limited)
                changed[j, i] = base.u[j, i] + self.change_within_limits(base.u[j, i], i, changes[i])
                with self.rate_limit_off():
                    trial = self.run_trial(changed)
                applied = trial.u[j, i] - base.u[j, i]
                if applied == 0:
                    raise clipped_away(opts.inputs[i], j, changes[i])
                responses[j - first, i] = (trial.outputs[:, columns] - base.outputs[:, columns]) / applied
        return base, responses, n * (1 + (last - first) * m)

    @contextlib.contextmanager
    def rate_limit_off(self):
        """Trials inside that do not limit the input's rate (``input_rate_steps``): probes of the FMU's own
        response about inputs a rate-limited trial applied."""
        steps, self.input_rate_steps = self.input_rate_steps, None
        try:
            yield
        finally:
            self.input_rate_steps = steps

    def change_within_limits(self, value: float, i: int, change: float) -> float:
        """``change`` of input i from its applied ``value``, or the same the other way where its limit leaves no
        room that way (a learned input at its upper limit is changed downward)."""
        return change_within_limits(value, i, change, self.input_limits)

    def _compiled_loop(self, feedback, form: LinearPD | None):
        """The compiled loop's module for this trial, or None for the Python loop."""
        loop = self.options.loop
        if loop == "python":
            return None
        if self._layout.grouped:
            if loop == "compiled":
                raise PlantError("the compiled trial loop cannot run this trial: it steps scalar variables, and the "
                                 "FMU's driven or recorded variables are arrays (set plant.loop to auto or python)")
            return None
        runnable = feedback is None or (form is not None and len(form.indices) <= compiled_loop.MAX_FEEDBACK_CHANNELS)
        module = compiled_loop.load() if runnable else None
        if module is None and loop == "compiled":
            reason = (compiled_loop.build_error() if runnable else
                      f"the feedback {type(feedback).__name__} is not a linear PD law (no linear_pd())")
            raise PlantError(f"the compiled trial loop cannot run this trial: {reason}")
        return module

    def close(self) -> None:
        """Free the instance and the extracted files."""
        fmi = getattr(self, "_fmi", None)
        if fmi is not None:
            fmi.close(self._state)
            self._fmi = None
        if getattr(self, "_extraction", None) is not None:
            self._extraction.remove()

    def __enter__(self) -> "FmuPlant":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
