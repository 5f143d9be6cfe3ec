"""The committed study's final spins under three definitions of the tumbling angle.

The physics spec (section 7) defines the tumbling angle as the time-mean
angle between L and w over the torque-free motion. A paper's "tumbling"
may be another angle; from each committed final state (I, w) this prints
the medians, per configuration, of

  mean angle(L, w)          the spec's (recomputed: it must equal the stored one)
  final angle(L, w)         the same angle at the final instant, not averaged
  mean nutation angle       the time-mean angle between L and the principal axis
                            the body rotates about (I3 in SAM, I1 in LAM)

  python bench/tumbling_definitions.py [--samples 512]
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
FOLDERS = (ROOT / "studies/kernel4/table1_cm_dm", ROOT / "studies/kernel4/table1_mm")


def angles(inertia, w, samples: int) -> tuple[float, float, float]:
    """(mean angle(L, w), final angle(L, w), mean nutation angle) [deg] of one state."""
    from meteorot_ros.physics.spin import polhode
    l_body = inertia * w
    l_norm = float(np.linalg.norm(l_body))
    energy = 0.5 * float(w @ l_body)
    final = float(np.degrees(np.arccos(np.clip(l_body @ w / (l_norm * np.linalg.norm(w)),
                                               -1.0, 1.0))))
    comp, dn_axis = polhode(inertia, l_norm, energy, samples)
    lw = comp * inertia
    cos_lw = np.sum(lw * comp, axis=1) / (np.linalg.norm(lw, axis=1) * np.linalg.norm(comp, axis=1))
    mean_lw = float(np.degrees(np.arccos(np.clip(cos_lw, -1.0, 1.0))).mean())
    cos_axis = np.abs(lw[:, dn_axis]) / l_norm
    nutation = float(np.degrees(np.arccos(np.clip(cos_axis, -1.0, 1.0))).mean())
    return mean_lw, final, nutation


def main(argv=None) -> None:
    from meteorot_ros.population.report import load_campaign
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", type=int, default=512)
    args = parser.parse_args(argv)
    print("| gas model | interaction | D | n | median mean angle(L, w) (stored) | median final "
          "angle(L, w) | median mean nutation angle |")
    print("|---|---|---|---|---|---|---|")
    every = []
    for folder in FOLDERS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            config, _, frame = load_campaign(folder)
        for conf in config.configurations():
            rows = frame[(frame["configuration"] == conf.index) & (frame["outcome"] == "ejected")
                         & frame["rotation_mode"].isin(["LAM", "SAM"])]
            values = np.array([angles(np.array([r.inertia_1, r.inertia_2, r.inertia_3]),
                                      np.array([r.angular_velocity_x, r.angular_velocity_y,
                                                r.angular_velocity_z]), args.samples)
                               for r in rows.itertuples()])
            every.append(values)
            print(f"| {conf.gas.name} | {conf.interaction} | {conf.size:g} | {len(rows)} | "
                  f"{np.median(values[:, 0]):.2f} ({rows['tumbling_angle'].median():.2f}) | "
                  f"{np.median(values[:, 1]):.2f} | {np.median(values[:, 2]):.2f} |", flush=True)
    values = np.concatenate(every)
    print(f"| all | | | {len(values)} | {np.median(values[:, 0]):.2f} | "
          f"{np.median(values[:, 1]):.2f} | {np.median(values[:, 2]):.2f} |")


if __name__ == "__main__":
    main()
