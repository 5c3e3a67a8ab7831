"""How long the command line takes to start and to finish a short run, each
against a bare Python process importing what it cannot do without: whole
processes, timed from outside, in pairs (a command, then its baseline) so
that the machine's drift falls on both alike; the median of the pairs.

    python -m benchmarks.startup [--repeat 7]

prints the ratios; ``benchmarks.run`` reports them as its section 8.

Python runs as on a user's machine: with its bytecode cache written
(``PYTHONDONTWRITEBYTECODE`` removed from the processes' environment, as an
installed package has its modules compiled), and one unmeasured run of each
command first, which writes it; with the cache off, pyilc's own modules are
compiled from source in every process (0.12 s here) while numpy's and
fmpy's, compiled at their install, are not.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BARE = "import numpy, fmpy"
BARE_WITH_PYPLOT = "import numpy, fmpy, matplotlib.pyplot"

TARGETS = {
    "help": 2.0,           # pyilc --help within 2x of a bare `import numpy, fmpy` (goal 1.3x)
    "run": 1.5,            # the default pyilc run within 1.5x of a bare `import numpy, fmpy, matplotlib.pyplot`
    "run_no_plots": 1.5,   # pyilc run --no-plots within 1.5x of a bare `import numpy, fmpy` plus its trials
}


ENVIRONMENT = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def wall(argv: list[str]) -> float:
    """Wall time (s) of one process; a failing command is an error."""
    start = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True, env=ENVIRONMENT)
    return time.perf_counter() - start


def paired(command, baseline: list[str], repeat: int) -> tuple[list[float], list[float]]:
    """``repeat`` pairs of (command, baseline) wall times, after one
    unmeasured run of each; ``command`` is a function of the pair's index
    giving its argv (a fresh output folder per run, index -1 the warm-up's)."""
    wall(command(-1))
    wall(baseline)
    ours, bare = [], []
    for i in range(repeat):
        ours.append(wall(command(i)))
        bare.append(wall(baseline))
    return ours, bare


# Drawing, timed inside a fresh process after its imports (the first figure
# pays matplotlib's first use, as in a run): the default run's two figures of
# a finished run folder without them (the arm's: its tip angle, rad), and two
# figures with one axes and a three-point line, the least any two figures
# cost in matplotlib.
DRAW_RUN_FIGURES = """
import sys, time
from pathlib import Path
from pyilc.run.history import RunHistory
from pyilc.run.plots import save_run_figures
from pyilc.run.rundir import RunFolder
import matplotlib.figure, matplotlib.backends.backend_agg
run = Path(sys.argv[1])
history = RunHistory.from_csv(run / "history.csv", unit="rad")
start = time.perf_counter()
save_run_figures(RunFolder(run), history, "ocl-pd-beta", {"tip_angle": "rad"})
print(time.perf_counter() - start)
"""
DRAW_MINIMAL_FIGURES = """
import sys, time
from pathlib import Path
from matplotlib.figure import Figure
import matplotlib.backends.backend_agg
start = time.perf_counter()
for name in ("a", "b"):
    figure = Figure(figsize=(7.5, 4.5))
    figure.subplots().plot([1, 2, 3])
    figure.savefig(Path(sys.argv[1]) / f"minimal_{name}.png", dpi=110)
print(time.perf_counter() - start)
"""


def drawing_wall(script: str, folder: Path, repeat: int) -> float:
    """The median over ``repeat`` fresh processes of the seconds ``script``
    prints (its drawing into ``folder``, after its imports)."""
    times = []
    for _ in range(repeat):
        done = subprocess.run([sys.executable, "-c", script, str(folder)], check=True, capture_output=True,
                              text=True, env=ENVIRONMENT)
        times.append(float(done.stdout))
    return statistics.median(times)


def trials_wall(run_dir: Path) -> float:
    """The trials' own wall time (s) of a finished run: its summary's ``wall_s_total``."""
    return float(json.loads((run_dir / "summary.json").read_text())["wall_s_total"])


def startup_costs(fmu: Path, work: Path, repeat: int) -> dict:
    """Median wall times (s) of ``pyilc --help``, the default ``pyilc run``
    with and without its figures, and their baselines; the ratios the
    targets read."""
    python = sys.executable
    pyilc = [python, "-m", "pyilc"]
    work.mkdir(parents=True, exist_ok=True)
    help_s, bare_s = paired(lambda i: [*pyilc, "--help"], [python, "-c", BARE], repeat)

    def run(flags: list[str], tag: str):
        return lambda i: [*pyilc, "run", "--fmu", str(fmu), "--quiet", *flags, "--out", str(work / f"{tag}{'_warm' if i < 0 else i}")]

    run_s, bare_plt_s = paired(run([], "plots"), [python, "-c", BARE_WITH_PYPLOT], repeat)
    no_plots_s, bare2_s = paired(run(["--no-plots"], "noplots"), [python, "-c", BARE], repeat)
    trials_s = [trials_wall(work / f"noplots{i}") for i in range(repeat)]
    median = statistics.median
    out = {"repeat": repeat, "help_s": median(help_s), "bare_s": median(bare_s), "run_s": median(run_s),
           "bare_with_pyplot_s": median(bare_plt_s), "run_no_plots_s": median(no_plots_s),
           "bare_again_s": median(bare2_s), "trials_s": median(trials_s)}
    out["help_ratio"] = median([a / b for a, b in zip(help_s, bare_s)])
    out["run_ratio"] = median([a / b for a, b in zip(run_s, bare_plt_s)])
    out["run_no_plots_ratio"] = median([a / (b + t) for a, b, t in zip(no_plots_s, bare2_s, trials_s)])
    out["figures_s"] = drawing_wall(DRAW_RUN_FIGURES, work / "noplots0", repeat)
    out["minimal_figures_s"] = drawing_wall(DRAW_MINIMAL_FIGURES, work, repeat)
    return out


def startup_targets(s: dict) -> list[dict]:
    rows = []
    for key, target, text, baseline in (
            ("help_ratio", TARGETS["help"], "`pyilc --help` within 2x of a bare `import numpy, fmpy` (goal 1.3x)",
             f"{s['help_s']:.2f} s against {s['bare_s']:.2f} s"),
            ("run_ratio", TARGETS["run"],
             "the default `pyilc run` within 2x of a bare `import numpy, fmpy, matplotlib.pyplot` (goal 1.5x)",
             f"{s['run_s']:.2f} s against {s['bare_with_pyplot_s']:.2f} s"),
            ("run_no_plots_ratio", TARGETS["run_no_plots"],
             "`pyilc run --no-plots` within 1.5x of a bare `import numpy, fmpy` plus its trials",
             f"{s['run_no_plots_s']:.2f} s against {s['bare_again_s']:.2f} s + {s['trials_s']:.3f} s")):
        rows.append({"target": text, "measured": f"{s[key]:.2f}x ({baseline})", "met": s[key] <= target,
                     "why": f"{s[key]:.2f}x, over by {(s[key] / target - 1) * 100:.0f}%"})
    return rows


def markdown(s: dict) -> list[str]:
    return ["", f"## 8. Start-up of the command line (whole processes, median of {s['repeat']} pairs)", "",
            "| command | wall / s | baseline | baseline wall / s | ratio |", "| --- | --- | --- | --- | --- |",
            f"| `pyilc --help` | {s['help_s']:.3f} | `{BARE}` | {s['bare_s']:.3f} | {s['help_ratio']:.2f} |",
            f"| `pyilc run` (default, 30 trials, 2 figures) | {s['run_s']:.3f} | `{BARE_WITH_PYPLOT}` | "
            f"{s['bare_with_pyplot_s']:.3f} | {s['run_ratio']:.2f} |",
            f"| `pyilc run --no-plots` | {s['run_no_plots_s']:.3f} | `{BARE}` + the trials ({s['trials_s']:.3f} s) | "
            f"{s['bare_again_s'] + s['trials_s']:.3f} | {s['run_no_plots_ratio']:.2f} |",
            "", *drawing_budget(s)]


def drawing_budget(s: dict) -> list[str]:
    """What the default run's target leaves for its figures, against what
    they and matplotlib's least figures cost (``startup_costs``'s keys)."""
    budget = TARGETS["run"] * s["bare_with_pyplot_s"] - s["bare_with_pyplot_s"]
    beyond_imports = s["run_no_plots_s"] - s["bare_again_s"]
    return [f"The default run's target ({TARGETS['run']:g}x) leaves {budget:.3f} s beyond the baseline's imports "
            f"for pyilc's own imports, the trials and the two figures. Without figures, pyilc's imports and "
            f"the trials take {beyond_imports:.3f} s; drawing and saving the run's two figures "
            f"{s['figures_s']:.3f} s; two figures with one axes and a three-point line each, "
            f"the least two figures cost in matplotlib here, {s['minimal_figures_s']:.3f} s "
            f"(each in a fresh process after its imports, median of {s['repeat']})."]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="pairs per command (default: %(default)s)")
    parser.add_argument("--fmu", type=Path, default=Path("build/fmi2/FlexibleArm.fmu"))
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="startup_") as tmp:
        s = startup_costs(args.fmu, Path(tmp), args.repeat)
    print("\n".join(markdown(s)))
    for row in startup_targets(s):
        print(f"{row['target']}: {row['measured']}: {'met' if row['met'] else 'NOT met: ' + row['why']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
