"""The tune-up stage the paper calls for: sweep the AMFC design and print error against peak torque.

For each (F = M, F' = M') on a grid, runs the paper's 15 published cells (Table II: step at 2.5 and
5 kg; Table III: ramp at 0, 2.5, 5 kg) plus the unpublished step at 0 kg, and prints the worst ratio
of our max error to the paper's, and the peak |u| over all joints and runs.

    python tools/tune_amfc.py [--f 500,1000,2000,5000] [--f-prime 0,5,10,20,40] [--form decoupled|full]

The README's "How the AMFC defaults were chosen" quotes this script's output.
"""

from __future__ import annotations

import argparse
import itertools
from concurrent.futures import ProcessPoolExecutor

from amfc_pin.control.amfc import AmfcDesign
from amfc_pin.paper import paper_max_error
from amfc_pin.plant.simulator import SimulationDiverged
from amfc_pin.study.spec import RunSpec, joint_metrics, run

CELLS = [("step", 0.0), ("step", 2.5), ("step", 5.0), ("ramp", 0.0), ("ramp", 2.5), ("ramp", 5.0)]


def evaluate(point: tuple[float, float, str]) -> tuple[float, float, float, float]:
    """(F, F', worst error/paper ratio, peak |u| [N·m]) for AMFC form ``point[2]``; inf if a run diverged."""
    f, fp, form = point
    design = AmfcDesign(form=form, f=f, f_prime=fp, m=f, m_prime=fp)
    worst, peak = 0.0, 0.0
    for command, payload in CELLS:
        try:
            metrics = joint_metrics(run(RunSpec("amfc", command, payload, design=design)))
        except SimulationDiverged:
            return f, fp, float("inf"), float("inf")
        for joint, m in enumerate(metrics, start=1):
            paper = paper_max_error(command, payload, joint)
            if paper is not None:
                worst = max(worst, m.max_error_deg / paper)
            peak = max(peak, m.max_abs_torque_nm)
    return f, fp, worst, peak


def main() -> None:
    """Print the sweep as a table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--f", default="500,1000,2000,5000,10000")
    parser.add_argument("--f-prime", default="0,5,10,20,40")
    parser.add_argument("--form", default="decoupled", choices=("decoupled", "full"))
    args = parser.parse_args()
    grid = [
        (f, fp, args.form)
        for f, fp in itertools.product(map(float, args.f.split(",")), map(float, args.f_prime.split(",")))
    ]
    with ProcessPoolExecutor(2) as pool:
        results = list(pool.map(evaluate, grid))
    header = ("F = M", "F' = M'", "worst ours/paper", "peak |u| [N·m]")
    print(f"{header[0]:>8} {header[1]:>8} {header[2]:>17} {header[3]:>15}")
    for f, fp, worst, peak in results:
        print(f"{f:>8g} {fp:>8g} {worst:>17.3f} {peak:>15.1f}")


if __name__ == "__main__":
    main()
