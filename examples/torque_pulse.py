"""Free response of the flexible arm to a torque pulse, simulated with fmpy.

Writes ``torque_pulse.csv`` (time, tau, tip_angle, hub_angle, tip_deflection)
and ``torque_pulse.png`` (hub and tip angle) into the output folder.

Usage: python examples/torque_pulse.py [--fmu build/fmi2/FlexibleArm.fmu] [--out out/demo]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

OUTPUTS = ["tip_angle", "hub_angle", "hub_speed", "tip_deflection"]


def torque_pulse_input(amplitude: float, start: float, width: float) -> np.ndarray:
    """fmpy input signal: ``amplitude`` N.m on [start, start + width), else 0;
    no disturbance torque."""
    points = [(0.0, 0.0, 0.0), (start, 0.0, 0.0), (start, amplitude, 0.0), (start + width, amplitude, 0.0),
              (start + width, 0.0, 0.0)]
    return np.array(points, dtype=[("time", np.float64), ("tau", np.float64), ("tau_dist", np.float64)])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=Path("build/fmi2/FlexibleArm.fmu"))
    parser.add_argument("--out", type=Path, default=Path("out/demo"))
    parser.add_argument("--amplitude", type=float, default=1.0, help="pulse torque, N.m (default 1)")
    parser.add_argument("--width", type=float, default=0.2, help="pulse width, s (default 0.2)")
    parser.add_argument("--stop-time", type=float, default=6.0, help="s (default 6)")
    args = parser.parse_args()
    if not args.fmu.exists():
        parser.error(f"{args.fmu} does not exist: build it with `make fmu`")

    signal = torque_pulse_input(args.amplitude, 0.1, args.width)
    result = simulate_fmu(str(args.fmu), stop_time=args.stop_time, output_interval=1e-3,
                          input=signal, output=OUTPUTS)
    time = result["time"]
    tau = np.where((time >= 0.1) & (time < 0.1 + args.width), args.amplitude, 0.0)

    args.out.mkdir(parents=True, exist_ok=True)
    csv = args.out / "torque_pulse.csv"
    np.savetxt(csv, np.column_stack([time, tau] + [result[n] for n in OUTPUTS]), delimiter=",",
               header=",".join(["time", "tau"] + OUTPUTS), comments="", fmt="%.17g")

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    ax1.plot(time, result["hub_angle"], label="hub angle")
    ax1.plot(time, result["tip_angle"], label="tip angle", linestyle="--")
    ax1.set_ylabel("angle / rad")
    ax1.legend()
    ax1.set_title(f"FlexibleArm: {args.amplitude:g} N.m torque pulse for {args.width:g} s")
    ax2.plot(time, 1e3 * result["tip_deflection"], color="C2")
    ax2.set_ylabel("tip deflection / mm")
    ax2.set_xlabel("time / s")
    fig.tight_layout()
    png = args.out / "torque_pulse.png"
    fig.savefig(png, dpi=120)
    print(f"wrote {csv} and {png}")


if __name__ == "__main__":
    main()
