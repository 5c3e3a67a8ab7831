"""Command line: ``pyilc run``, ``compare``, ``analyze``, ``sensitivity``, ``tune``, ``sweep``, ``export`` and
``learner``."""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from . import __version__
from .errors import ConfigError, PyilcError

if TYPE_CHECKING:
    from .experiment.config import RunConfig
    from .run.runner import RunResult

# Each command imports what it runs, when it runs: `pyilc --help` then loads no law, no scipy and no FMU code.


class _LawNames(Sequence):
    """The registered laws' names (``tunable``: those with a tune grid), read
    from the registry only when argparse looks at them: a subcommand's help
    or a ``--law`` value, not ``pyilc --help``."""

    def __init__(self, tunable: bool = False):
        self.tunable = tunable

    def _names(self) -> tuple[str, ...]:
        from .laws.registry import law_names, tunable_law_names
        return tunable_law_names() if self.tunable else law_names()

    def __getitem__(self, index):
        return self._names()[index]

    def __len__(self) -> int:
        return len(self._names())


_PLAIN_NUMBER = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?")


def _plain_number(text: str) -> float:
    """The plain decimal number ``text`` (digits 0-9, a point, an exponent:
    ``2e7``, ``-0.4``), finite; a ValueError for anything else Python's
    float would also take (``1_0``, other scripts' digits, ``inf``,
    surrounding spaces)."""
    if not _PLAIN_NUMBER.fullmatch(text):
        raise ValueError(text)
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(text)
    return value


def _name_value(option: str, example: str):
    """argparse type for NAME=VALUE with a plain decimal number as the value."""
    def parse(text: str) -> tuple[str, float]:
        name, sep, value = text.partition("=")
        if not sep or not name:
            raise argparse.ArgumentTypeError(f"{option} {text!r} must look like NAME=VALUE, e.g. {example}")
        try:
            return name, _plain_number(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{option} {text!r}: {value!r} is not a plain decimal number (digits "
                                             "0-9, a point and an exponent, e.g. 2e7)") from None
    return parse


_parse_param = _name_value("--param", "m_tip=0.3")
_parse_fixed = _name_value("--fix", "p_supply=2e7")


def _number_list(kind: type):
    """argparse type for a comma-separated list of numbers ('' is an empty list)."""
    def parse(text: str) -> list:
        try:
            numbers = [_plain_number(v.strip()) for v in text.split(",") if v.strip()]
            if kind is int and not all(v == int(v) for v in numbers):
                raise ValueError(text)
            return [kind(v) for v in numbers]
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of "
                                             f"{'integers' if kind is int else 'numbers'}") from None
    return parse


def _name_list(text: str) -> list[str]:
    """argparse type for a comma-separated list of variable names ('' is an empty list)."""
    return [name.strip() for name in text.split(",") if name.strip()]


def _names(option: str, text: str, known: tuple[str, ...]) -> list[str]:
    """The comma-separated names of ``text``, each checked against ``known``."""
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in known]
    if unknown:
        raise PyilcError(f"{option}: unknown name(s) {', '.join(unknown)}; known: {', '.join(known)}")
    return names


def _no_plots(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--no-plots", action="store_true",
                        help="write no figures (the PNG files), for scripted use: they are most of a short run's time")


def _written(out: Path, names: list[str], figures: list[str], plots: bool) -> str:
    """The line "wrote A, B and C" for the files a command wrote into ``out`` (its figures only with ``plots``)."""
    paths = [str(out / name) for name in [*names, *(figures if plots else [])]]
    return "wrote " + (", ".join(paths[:-1]) + " and " + paths[-1] if len(paths) > 1 else paths[0])


def _common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--config", type=Path, help="TOML run configuration (default: the paper's experiment)")
    parser.add_argument("--trials", type=int, help="number of trials (default from the config: 30)")
    parser.add_argument("--fmu", type=Path, help="Co-Simulation FMU (default build/fmi2/FlexibleArm.fmu)")
    parser.add_argument("--param", type=_parse_param, action="append", default=[], metavar="NAME=VALUE",
                        help="FMU parameter, in the unit the FMU declares; repeat for several (e.g. --param m_tip=0.3)")
    parser.add_argument("--fix", type=_parse_fixed, action="append", default=[], metavar="NAME=VALUE",
                        help="FMU input the law does not drive, held at VALUE (its unit) in every trial "
                             "(plant.fixed_inputs); repeat for several (e.g. --fix p_supply=2e7)")
    parser.add_argument("--inputs", type=_name_list, metavar="A,B", help="FMU inputs the law drives (plant.inputs)")
    parser.add_argument("--outputs", type=_name_list, metavar="X,Y",
                        help="FMU outputs that track the reference (plant.outputs); sets plant.record to the "
                             "--record list, [] without it")
    parser.add_argument("--record", type=_name_list, metavar="Z", default=None,
                        help="more outputs recorded every trial (plant.record; '' for none)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _factors(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--factors", type=_number_list(float), default="0.5,1,2",
                        help="frozen angle factors 1 + cos b checked for ocl-pd-beta (default: %(default)s)")


def _config_data(args: argparse.Namespace) -> dict:
    """The configuration file's tables with the command line's settings on top."""
    settings = {}
    if args.trials is not None:
        settings["trials"] = args.trials
    if args.fmu is not None:
        settings["plant.fmu"] = str(args.fmu)
    if args.inputs is not None:
        settings["plant.inputs"] = args.inputs
    if args.outputs is not None:
        settings["plant.outputs"] = args.outputs
        settings["plant.record"] = args.record if args.record is not None else []
    elif args.record is not None:
        settings["plant.record"] = args.record
    from .experiment.config import law_data, read_toml, with_settings
    data = with_settings(read_toml(args.config) if args.config else {}, settings)
    if getattr(args, "law", None):  # the configuration run with that law: the keys only other laws have left out
        data = law_data(data, args.law)
    for key, values, option in (("parameters", args.param, "--param"), ("fixed_inputs", args.fix, "--fix")):
        names = [name for name, _ in values]
        twice = sorted({name for name in names if names.count(name) > 1})
        if twice:
            raise ConfigError(f"{option} sets {', '.join(twice)} more than once; give each name once")
        if values:  # set directly: a variable's name may itself contain dots
            data.setdefault("plant", {}).setdefault(key, {}).update(dict(values))
    return data


def _config(args: argparse.Namespace) -> RunConfig:
    from .experiment.config import from_dict
    return from_dict(_config_data(args))


def _tracked_unit(config) -> str:
    """" rad" (a space, then the unit the FMU declares for the tracked outputs), or "" where they declare none or
    differ: for the numbers a command prints."""
    from .plant.description import declared_units
    from .signals import common_unit
    try:
        unit = common_unit(declared_units(config.plant.fmu, config.plant.tracked), config.plant.tracked)
    except PyilcError:
        return ""
    return f" {unit}" if unit else ""


def _report(result: RunResult, outputs: list[str]) -> None:
    from .signals import common_unit
    m0, mN = result.metrics[0], result.metrics[-1]
    u = common_unit(result.units, outputs)
    u = f" {u}" if u else ""
    print(f"{result.out_dir}: {len(result.metrics)} trials; RMS error {m0.rms_error:.4g} -> {mN.rms_error:.4g}{u} "
          f"({m0.rms_error / mN.rms_error:.3g}x; {result.zero_input.rms_error / mN.rms_error:.3g}x against "
          f"{result.zero_input.rms_error:.4g}{u} with no input), max |e| {m0.max_abs_error:.4g} -> "
          f"{mN.max_abs_error:.4g}{u}" + (f", RMS after {result.history.settled_after_s:g} s "
                                         f"{m0.rms_error_settled:.4g} -> "
                                         f"{mN.rms_error_settled:.4g}{u}"
                                         if math.isfinite(mN.rms_error_settled) else ""))


def cmd_run(args: argparse.Namespace) -> int:
    from .run.runner import IlcRun
    config = _config(args)
    result = IlcRun(config, args.out, args.scheduler).run(progress=not args.quiet, plots=not args.no_plots)
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    _report(result, config.plant.tracked)
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from .laws.registry import law_names
    from .run.compare import compare_laws
    from .run.plots import save as save_figure
    data = _config_data(args)
    base = _config(args)  # the configuration as given must be valid
    laws = _names("--laws", args.laws, law_names()) if args.laws is not None else list(law_names())
    comparison = compare_laws(data, laws, args.out, progress=not args.quiet, plots=not args.no_plots,
                              on_result=lambda name, result: _report(result, base.plant.tracked))
    comparison.to_csv(args.out)
    if not args.no_plots:
        save_figure(comparison.plot(), args.out / "compare.png")
    print("\n" + comparison.table())
    for name, message in comparison.failures.items():
        print(f"{name}: {message}", file=sys.stderr)
    print(_written(args.out, ["compare.csv", "compare_summary.csv"], ["compare.png"], not args.no_plots))
    return 0


def cmd_analyze(args: argparse.Namespace) -> int:
    import json

    from .analysis.analyze import analyze
    from .run.plots import save as save_figure
    config = _config(args)
    result = analyze(config, factors=tuple(args.factors), cache_dir=args.out / "cache", progress=not args.quiet)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "analysis.json").write_text(json.dumps(result.to_dict(), indent=2))
    if not args.no_plots:
        save_figure(result.plot(), args.out / "analysis.png")
    for note in result.notes:
        print(f"note: {note}")
    for m in result.trial_maps:
        print(f"factor {m.factor:g}: spectral radius {m.spectral_radius:.4g} "
              f"({'converges' if m.converges else 'DIVERGES'}), 2-norm {m.two_norm:.4g} "
              f"({'monotone' if m.monotone_in_input else 'not monotone'})"
              + (f"; paper rho1 {m.rho1:.4g}, rho2 {m.rho2:.4g}" if m.rho1 is not None else ""))
        fails = m.frequency_check.fails_at_hz
        print(f"  |T(f)| >= 1 at {len(fails)} of {len(m.frequency_check.gain)} frequencies"
              + (f", from {min(fails):.3g} to {max(fails):.3g} Hz" if fails else ""))
    from .signals import common_unit
    rms = result.predicted.rms_error
    unit = common_unit(result.units, result.outputs)
    unit = f" {unit}" if unit else ""
    print(f"predicted RMS error: trial 1 {rms[0]:.4g}{unit}, trial {len(rms)} {rms[-1]:.4g}{unit}; "
          f"norm-optimal floor {result.norm_optimal_floor.rms_error:.4g}{unit}")
    print(_written(args.out, ["analysis.json"], ["analysis.png"], not args.no_plots))
    return 0


def cmd_sensitivity(args: argparse.Namespace) -> int:
    from .experiment.config import REFERENCES
    from .analysis.sensitivity import arm_dimension, one_at_a_time, run_sensitivity
    config = _config(args)
    references = _names("--references", args.references, REFERENCES)
    notes: list[str] = []
    variants = one_at_a_time(config, args.step_sizes, args.n_modes, references, notes,
                             arm_dimension(config, "hub_coulomb", args.hub_coulomb),
                             arm_dimension(config, "tau_max", args.tau_max), args.vary)
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    result = run_sensitivity(variants, args.out, config.trials, tuple(args.factors), progress=not args.quiet,
                             plots=not args.no_plots)
    print((args.out / "sensitivity.md").read_text(), end="")
    print(_written(args.out, ["sensitivity.csv", "sensitivity.json", "sensitivity.md"], ["sensitivity.png"],
                   not args.no_plots) + f" ({len(result.rows)} variants)")
    return 0


def _parse_variation(text: str) -> tuple[str, list[float]]:
    name, sep, values = text.partition("=")
    try:
        parsed = [_plain_number(v) for v in values.split(",") if v]
    except ValueError:
        parsed = []
    if not sep or not name or not parsed:
        raise argparse.ArgumentTypeError(f"{text!r} must look like NAME=V1,V2,..., e.g. m_tip=0.1,0.3")
    return name, parsed


def cmd_tune(args: argparse.Namespace) -> int:
    import itertools

    from .run.tune import grid_with, tune, write_results
    config = _config(args)
    names = [name for name, _ in args.vary]
    variations = [dict(zip(names, values)) for values in itertools.product(*[v for _, v in args.vary])]
    grid = grid_with(config, dict(args.grid)) if args.grid else None
    candidates = tune(config, variations, grid, progress=not args.quiet)
    path = write_results(candidates, config, args.out)
    best = candidates[0]
    verdict = "no rise after trial 3 on every variation" if best.monotone else "NO candidate avoids a rise"
    print(f"best: {best.law_values()}; worst final RMS {best.worst_final_rms:.4g}{_tracked_unit(config)}, "
          f"smallest reduction {best.reduction:.3g}x ({verdict}) over {len(variations) or 1} plant variation(s)")
    print(f"wrote {args.out / 'tune.csv'} and {path} (use: pyilc run --config {path})")
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from .run.sweep import load_sweep, run_sweep
    from .experiment.config import for_law
    spec = load_sweep(args.config)
    result = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler, progress=not args.quiet)
    unit = _tracked_unit(for_law(spec.base, spec.laws[0])) if spec.laws else ""
    for law, best in result.laws.items():
        print(f"{law}: best gains {best.best_gains}, worst final RMS {best.worst_final_rms:.4g}{unit} "
              f"at {best.worst_case_plant or 'the nominal plant'}")
    if result.failed:
        print(f"{len(result.failed)} point(s) failed or were lost; see {args.out / 'results.csv'}", file=sys.stderr)
    print(f"wrote {args.out / 'results.csv'}, {args.out / 'summary.json'} and {args.out / 'sweep.png'}")
    if result.points and not result.ok:
        print(f"pyilc: error: every one of the {result.points} points failed (the first: {result.failed[0]['error']})",
              file=sys.stderr)
        return 1
    return 0


def _print_loop_files(result) -> None:
    """The FMUs and system files ``pyilc export`` or ``pyilc learner`` wrote (an ``Export`` or a ``LearnerBuild``)."""
    for version, path in sorted(result.fmus.items()):
        print(f"wrote {path} (FMI {version}.0)")
    print(f"wrote {result.ssp}" + (f" and {result.osp}" if result.osp else ""))


def _tracked_unit(config) -> str:
    """" <unit>" of the configuration's tracked outputs, as their FMU declares it ("" where they share none, or
    the FMU cannot be read here)."""
    from .plant.description import variable_facts
    from .signals import common_unit
    tracked = list(config.plant.tracked)
    try:
        facts = variable_facts(config.plant.fmu, tracked)
    except (PyilcError, OSError, KeyError):
        return ""
    unit = common_unit({name: f.unit for name, f in facts.items()}, tracked)
    return f" {unit}" if unit else ""


def cmd_learner(args: argparse.Namespace) -> int:
    if args.report is not None:
        return _report_store(args.report, args.out, args.expect_trials, not args.no_plots)
    from .export.learner import build_learner
    config = _config(args)
    result = build_learner(config, args.out if args.out is not None else Path("learner"))
    _print_loop_files(result)
    for note in result.notes:
        print(f"note: {note}")
    print(f"each simulation of {result.ssp} is one trial: run `OMSimulator --stopTime={config.plant.stop_time:g} "
          f"{result.ssp}` (or another co-simulation master that orders the loop by its dependencies) once per trial")
    return 0


def _report_store(store_dir: Path, out: Path | None, expect_trials: int | None, plots: bool) -> int:
    """``pyilc learner --report STORE``: the store's learning as pyilc reports a run's; with ``expect_trials``
    an error (exit 2) when the store does not hold that many trials."""
    from .export.learner_store import StoreError, read_store
    store = read_store(store_dir)
    h = store.history
    if expect_trials is not None and len(h) != expect_trials:
        raise StoreError(f"{store.path} holds {len(h)} trials, not {expect_trials}: the last simulation did not count "
                         "(the simulator's log gives the learner's reason)")
    out = out or store.path
    if not len(h):
        print(f"{store.path}: no trial finished yet")
        return 0
    unit = _tracked_unit(store.config)
    print(f"{store.path}: {len(h)} trials of {store.config.law.name}; RMS error {h.rms_error[0]:.4g} -> "
          f"{h.rms_error[-1]:.4g}{unit} ({h.rms_error[0] / h.rms_error[-1]:.3g}x), max |e| "
          f"{h.max_abs_error[0]:.4g} -> {h.max_abs_error[-1]:.4g}{unit}")
    if not plots:
        return 0
    from .run.plots import save as save_figure
    out.mkdir(parents=True, exist_ok=True)
    save_figure(h.plot(f"{store.config.law.name} (learner)"), out / "convergence.png")
    print(f"wrote {out / 'convergence.png'}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from .export.learner_store import export_store, is_store
    from .export.run_export import export_run
    result = (export_store if is_store(args.run_dir) else export_run)(args.run_dir, args.out)
    _print_loop_files(result)
    timing = ("direct feedthrough (the command at t_k uses the measurement at t_k): replay it with a master that "
              "orders the loop by its dependencies (Gauss-Seidel, e.g. OMSimulator)" if result.delay == 0 else
              f"a delay of {result.delay} sample(s), no feedthrough: Jacobi masters (fmpy's simulate_ssp, "
              "libcosim) replay it too")
    print(f"the controller has {timing}")
    for note in result.notes:
        print(f"note: {note}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pyilc", description="Iterative learning control over any FMI 2 or 3 co-simulation FMU (the "
                                                          "flexible arm by default).")
    parser.add_argument("--version", action="version", version=f"pyilc {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="run one learning law through repeated trials",
                         description="Run a learning law on the FMU; writes history.csv, u_final.csv, "
                                     "summary.json, convergence.png, tracking.png and trials/ to --out. "
                                     "Resumes when --out holds a run with the same configuration.")
    _common(run)
    _no_plots(run)
    run.add_argument("--law", choices=_LawNames(), metavar="LAW",
                     help="learning law: %(choices)s (default from the config: ocl-pd-beta)")
    run.add_argument("--out", type=Path, default=Path("out/run"), help="output folder (default: %(default)s)")
    run.add_argument("--scheduler", metavar="ADDRESS",
                     help="a Dask scheduler whose workers run the columns of the trajectory linearisations beside "
                          "this process (law.options.linearisation = \"trajectory\"; default: local processes)")
    run.set_defaults(func=cmd_run)

    compare = sub.add_parser("compare", help="run several laws on the same plant",
                             description="Run each law into OUT/<law>/ and write OUT/compare.csv and "
                                         "OUT/compare.png (max |e| and RMS per trial for all laws).")
    _common(compare)
    _no_plots(compare)
    compare.add_argument("--laws", help="comma-separated law names (default: all registered laws)")
    compare.add_argument("--out", type=Path, default=Path("out/compare"), help="output folder (default: %(default)s)")
    compare.set_defaults(func=cmd_compare)

    analyze = sub.add_parser("analyze", help="convergence analysis of a law on the lifted model of the FMU",
                             description="Identify the lifted (trial-domain) model from the FMU's pulse "
                                         "responses and write OUT/analysis.json and OUT/analysis.png: the "
                                         "paper's rho1/rho2, spectral radius and 2-norm of the trial map, "
                                         "predicted errors per trial and the norm-optimal floor.")
    _common(analyze)
    _no_plots(analyze)
    analyze.add_argument("--law", choices=_LawNames(), metavar="LAW",
                         help="learning law: %(choices)s (default from the config)")
    _factors(analyze)
    analyze.add_argument("--out", type=Path, default=Path("out/analysis"), help="output folder (default: %(default)s)")
    analyze.set_defaults(func=cmd_analyze)

    sensitivity = sub.add_parser(
        "sensitivity", help="how the analysis moves with step size, number of modes, reference, friction, "
                            "torque limit and any FMU parameter",
        description="Run pyilc analyze on the configuration and on one-at-a-time variants of it (each step "
                    "size, number of modes, reference kind, Coulomb friction, torque limit and --vary parameter value "
                    "listed; the lead is kept in seconds; the parameters' variants, which may make the plant "
                    "nonlinear, are also run on the FMU) and "
                    "write OUT/sensitivity.csv, .json, .md (a table) and .png (predicted RMS per trial). "
                    "Each variant's analysis is kept in OUT/variants/ and reused by a re-run.")
    _common(sensitivity)
    _no_plots(sensitivity)
    sensitivity.add_argument("--law", choices=_LawNames(), metavar="LAW",
                             help="learning law: %(choices)s (default from the config)")
    sensitivity.add_argument("--step-sizes", type=_number_list(float), default="0.0001,0.0002,0.0005,0.001,0.002,0.005",
                             help="step sizes h / s ('' for none; default: %(default)s)")
    sensitivity.add_argument("--n-modes", type=_number_list(int), default=None,
                             help="numbers of elastic modes, the arm's parameter n_modes ('' for none; default on "
                                  "the arm: 1,2,3,4,5, on another FMU none)")
    sensitivity.add_argument("--references", default="sine,smooth-sine",
                             help="reference kinds ('' for none; default: %(default)s)")
    sensitivity.add_argument("--hub-coulomb", type=_number_list(float), default=None,
                             help="the arm's Coulomb friction hub_coulomb / N.m ('' for none; default on the arm: "
                                  "0.05, on another FMU none); such variants are also run on the FMU")
    sensitivity.add_argument("--tau-max", type=_number_list(float), default=None,
                             help="the arm's motor torque limit tau_max / N.m ('' for none; default on the arm: 0.4, "
                                  "on another FMU none); such variants are also run on the FMU")
    sensitivity.add_argument("--vary", type=_parse_variation, action="append", default=[], metavar="NAME=V1,V2",
                             help="any FMU parameter's values, one variant each, run on the FMU as well; repeat for "
                                  "several")
    _factors(sensitivity)
    sensitivity.add_argument("--out", type=Path, default=Path("out/sensitivity"),
                             help="output folder (default: %(default)s)")
    sensitivity.set_defaults(func=cmd_sensitivity)

    tune = sub.add_parser("tune", help="search the gains that are robust over plant variations",
                          description="Grid search over the PD gains of both parts, the lead and the Q cut-off: "
                                      "minimises the worst RMS error of the tracked outputs (their unit) after N trials "
                                      "over the plant variations, "
                                      "among the points with no rise after trial 3 on any. Writes OUT/tune.csv "
                                      "and OUT/tuned.toml (a config for pyilc run).")
    _common(tune)
    tune.add_argument("--law", choices=_LawNames(tunable=True), metavar="LAW",
                      help="law to tune, one with a tune grid (default from the config)")
    tune.add_argument("--vary", type=_parse_variation, action="append", default=[], metavar="NAME=V1,V2",
                      help="FMU parameter values to be robust over; repeat for several (all combinations)")
    tune.add_argument("--grid", type=_parse_variation, action="append", default=[], metavar="KEY=V1,V2",
                      help="values of a law key to search instead of the law's default grid (psi1, phi1, psi2, "
                           "phi2, lead_time in s or lead_samples, q_cutoff_hz); repeat for several")
    tune.add_argument("--out", type=Path, default=Path("out/tune"), help="output folder (default: %(default)s)")
    tune.set_defaults(func=cmd_tune)

    sweep = sub.add_parser("sweep", help="many ILC runs (grid / random sample) on Dask",
                           description="Run every point of a sweep file (a run config with a [sweep] table: "
                                       "laws, grid, random, samples, seed) as its own ILC run on Dask; "
                                       "writes OUT/results.csv as points finish, OUT/summary.json and "
                                       "OUT/sweep.png. A re-run skips finished points.")
    sweep.add_argument("--config", type=Path, required=True, help="sweep file (TOML)")
    sweep.add_argument("--workers", type=int, help="local worker processes (default: all cores)")
    sweep.add_argument("--scheduler", help="address of a Dask scheduler (default: a local cluster)")
    sweep.add_argument("--out", type=Path, default=Path("out/sweep"), help="output folder (default: %(default)s)")
    sweep.add_argument("--quiet", action="store_true", help="no progress line")
    sweep.set_defaults(func=cmd_sweep)

    export = sub.add_parser("export", help="the learned controller as FMUs and system files",
                            description="Build native co-simulation FMUs (FMI 2 and 3) of the controller a "
                                        "finished run learned (its last feed-forward and reference as tables, "
                                        "the law's feedback with its last angle factor) into OUT/fmi2/ and "
                                        "OUT/fmi3/, and OUT/system.ssp and OUT/osp/ connecting the run's plant "
                                        "to it. From a learner's store: the controller of the trial the store "
                                        "would run next.")
    export.add_argument("run_dir", type=Path, help="the run folder (pyilc run --out) or a learner's store")
    export.add_argument("--out", type=Path, help="output folder (default: RUN_DIR/export)")
    export.set_defaults(func=cmd_export)

    learner = sub.add_parser("learner", help="the learning law as an FMU that learns one trial per simulation",
                             description="Build the learner FMU (FMI 2 and 3, native C) of a PD-family law or "
                                         "norm-optimal ILC into "
                                         "OUT/fmi2/ and OUT/fmi3/, and OUT/system.ssp (and OUT/osp/ for an FMI 2 "
                                         "plant) connecting the configured plant to it. Each simulation of the "
                                         "system is one trial: the learner keeps its feed-forward and history in "
                                         "the folder its store parameter names (default ilc_store, in the "
                                         "simulating process's working directory).")
    _common(learner)
    learner.add_argument("--law", choices=_LawNames(), metavar="LAW",
                         help="learning law: the PD family or norm-optimal (default from the config)")
    learner.add_argument("--out", type=Path, default=None,
                         help="output folder (default: learner; with --report, the store)")
    learner.add_argument("--report", type=Path, metavar="STORE",
                         help="instead of building: report the learning a store holds (the trials, the RMS error "
                              "first and last) and draw its convergence.png")
    learner.add_argument("--expect-trials", type=int, metavar="N",
                         help="with --report: exit 2 when the store does not hold N trials (a simulator such as "
                              "OMSimulator exits 0 when the learner refuses its store; check after each simulation)")
    learner.add_argument("--no-plots", action="store_true", help="with --report: no convergence.png")
    learner.set_defaults(func=cmd_learner)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if getattr(args, "out", None) is not None:
            from .run.rundir import check_output_folder
            check_output_folder(args.out)
        return args.func(args)
    except PyilcError as exc:
        print(f"pyilc: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        out = getattr(args, "out", None)
        kept = (f"; every finished trial is kept in {out} (run the same command again to resume)"
                if out is not None and Path(out).is_dir() else "; nothing was written")
        print(f"pyilc: interrupted{kept}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
