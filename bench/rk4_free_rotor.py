"""Drift of step-doubling RK4 on the torque-free asymmetric rotor (I = 1 : 1.6 : 2.1).

For each tolerance, with and without local extrapolation, and for three
starting spins (long-axis mode, short-axis mode, near the separatrix): the
relative change of E, |L| and Id = |L|^2 / 2E after about `--rotations`
rotations, per rotation, and the steps and right-hand sides per rotation.
The figures of docs/studies/shortfall.md, "The free rotor":

  python bench/rk4_free_rotor.py --rotations 20000 --json docs/studies/shortfall/free_rotor.json \
      --plot docs/studies/shortfall/free_rotor_drift.png
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

INERTIA = (1.0, 1.6, 2.1)
SPINS = {"LAM": (1.0, 0.2, 0.3), "SAM": (0.2, 0.3, 1.0), "near separatrix": (0.6, 0.5, 0.6)}


def main(argv=None) -> None:
    from meteorot_ros.physics.step_doubling import free_rotor_drift
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rotations", type=float, default=2e4)
    parser.add_argument("--tolerances", default="1e-3,1e-4,1e-5,1e-6,1e-7")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--plot", type=Path, help="draw |dE/E| per rotation against the tolerance")
    args = parser.parse_args(argv)
    inertia = np.array(INERTIA)
    rows = []
    print(f"I = {INERTIA}, {args.rotations:g} rotations\n")
    print("| tolerance | local extrapolation | start | Id / I2 | ΔE/E | Δ|L|/|L| | ΔId/Id "
          "| ΔE/E per rotation | steps per rotation | rhs per rotation |")
    print("|" + "---|" * 10)
    for tolerance in (float(t) for t in args.tolerances.split(",")):
        for extrapolate in (False, True):
            for start, w0 in SPINS.items():
                w = np.array(w0)
                l2 = float(np.sum((inertia * w) ** 2))
                dynamic = l2 / float(np.sum(inertia * w * w))
                d = free_rotor_drift(inertia, w, args.rotations, tolerance, extrapolate)
                row = {"tolerance": tolerance, "local_extrapolation": extrapolate,
                       "start": start, "w0": list(w0), "id_over_i2": dynamic / INERTIA[1], **d}
                rows.append(row)
                turns = d["rotations"]
                print(f"| {tolerance:g} | {'yes' if extrapolate else 'no'} | {start} | "
                      f"{dynamic / INERTIA[1]:.3f} | {d['energy_drift']:+.2e} | "
                      f"{d['angular_momentum_drift']:+.2e} | {d['dynamic_inertia_drift']:+.2e} | "
                      f"{d['energy_drift'] / turns:+.1e} | {d['steps'] / turns:.1f} | "
                      f"{d['rhs_evaluations'] / turns:.0f} |", flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"inertia": INERTIA, "rotations": args.rotations,
                                         "rows": rows}, indent=1) + "\n")
    if args.plot:
        plot(rows, args.plot)


def plot(rows, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for extrapolate, style in ((False, "--"), (True, "-")):
        for start, colour in zip(SPINS, ("C0", "C1", "C2")):
            sub = [r for r in rows if r["local_extrapolation"] == extrapolate
                   and r["start"] == start]
            ax.loglog([r["tolerance"] for r in sub],
                      [abs(r["energy_drift"]) / r["rotations"] for r in sub], style,
                      color=colour, marker="o", ms=3,
                      label=f"{start}, {'with' if extrapolate else 'without'} extrapolation "
                            f"(E {'grows' if extrapolate else 'falls'})")
    ax.set_xlabel("step-doubling tolerance")
    ax.set_ylabel("|ΔE/E| per rotation")
    ax.set_title("RK4 with step doubling, free rotor I = 1 : 1.6 : 2.1")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
