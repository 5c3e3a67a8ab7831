"""ILC on an FMU that is not ours: a mass-spring-damper written in Python and
exported with pythonfmu (the example plant mass-spring-damper: input F,
output x, parameters mass, k, c), learned twice through pyilc's Python API:

1. configured: a run configuration names the FMU's signals and a CSV
   reference; ``IlcRun`` runs it into a resumable run folder;
2. piece by piece: ``FmuPlant``, a reference array, ``make_pd_law`` and
   ``run_trials``, no run folder.

Usage: python examples/any_fmu.py [--out out/any_fmu]   (writes the FMU, the
reference CSV, the run folder and any_fmu.png there)
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import pyilc
from fmu_build.examples import build_example

def build_fmu(out: Path) -> Path:
    """The example plant exported as an FMI 2 Co-Simulation FMU (``python -m fmu_build example mass-spring-damper``)."""
    return build_example("mass-spring-damper", out)[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/any_fmu"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    fmu = build_fmu(args.out)

    # the reference: 0.05 (1 - cos(2 pi t / 5 s)) m, as a CSV at 0.1 s stamps (interpolated onto the 10 ms grid)
    t = np.linspace(0.0, 5.0, 51)
    csv = args.out / "x_reference.csv"
    np.savetxt(csv, np.column_stack([t, 0.05 * (1 - np.cos(2 * np.pi * t / 5))]), delimiter=",",
               header="time,x", comments="")

    # 1. configured, into a run folder (run it again and it resumes; u_final.csv replays with fmpy)
    config = pyilc.from_dict({
        "trials": 15,
        "plant": {"fmu": str(fmu), "inputs": ["F"], "outputs": ["x"], "record": ["v"],
                  "step_size": 0.01, "stop_time": 5.0, "parameters": {"k": 4.0}},
        "reference": {"kind": "csv", "file": str(csv)},
        "law": {"name": "ocl-pd-beta", "psi1": 1.0, "phi1": 0.5, "psi2": 2.0, "phi2": 1.0,
                "lead_samples": 20, "q_cutoff_hz": 2.0},
    })
    result = pyilc.IlcRun(config, args.out / "run").run(progress=False)
    s = result.summary()
    print(f"configured: RMS {s.rms_first:.3g} -> {s.rms_final:.3g} m in {s.trials} trials "
          f"({s.reduction_vs_first:.3g}x; {s.reduction_vs_zero_input:.3g}x against no input), run folder "
          f"{args.out / 'run'}")
    history = result.history  # the run's records: numpy columns, plot(), to_csv()
    history.plot("ocl-pd-beta").savefig(args.out / "convergence.png", dpi=110)

    # 2. piece by piece, in memory
    options = pyilc.PlantOptions(step_size=0.01, stop_time=5.0, inputs=["F"], tracked=["x"])  # the [plant] table's type
    with pyilc.FmuPlant(fmu, options) as plant:
        y_d = 0.05 * (1 - np.cos(2 * np.pi * options.time_grid() / 5))[:, None]  # (N+1, 1): one tracked output
        law = pyilc.make_pd_law("pd", pyilc.PDGains(psi2=2.0, phi2=1.0), options.step_size, lead_samples=20,
                                q_filter=pyilc.ZeroPhaseLowPass(2.0, options.step_size))
        outcomes: list[pyilc.TrialOutcome] = []
        pyilc.run_trials(plant, law, y_d, ["x"], 15, on_trial=outcomes.append)
    print(f"piece by piece (pd): RMS {outcomes[0].size.rms_error:.3g} -> {outcomes[-1].size.rms_error:.3g} m")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    ax1.semilogy(history.trial + 1, history.rms_error, marker="o", label="ocl-pd-beta (configured)")
    ax1.semilogy(range(1, 16), [o.size.rms_error for o in outcomes], marker="s", label="pd (piece by piece)")
    ax1.set_xlabel("trial")
    ax1.set_ylabel("RMS error of x / m")
    ax1.legend()
    ax1.grid(True, which="both", alpha=0.3)
    last = outcomes[-1]
    ax2.plot(last.trial.time, y_d[:, 0], "k--", label="reference")
    ax2.plot(last.trial.time, outcomes[0].y[:, 0], label="trial 1")
    ax2.plot(last.trial.time, last.y[:, 0], label="trial 15")
    ax2.set_xlabel("time / s")
    ax2.set_ylabel("x / m")
    ax2.legend()
    ax2.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out / "any_fmu.png", dpi=110)
    print(f"wrote {args.out / 'any_fmu.png'}")


if __name__ == "__main__":
    main()
