"""A parameter study on the seed's benchmark B1: the hinged plate falling
under gravity, for four Young's moduli, run in parallel worker processes.
It plots the corner's height against time (docs/b1_study.png).

    pip install ./python matplotlib
    python python/examples/b1_study.py [--elements 12] [--out docs/b1_study.png]
"""

import argparse
import os
import pathlib
from concurrent.futures import ProcessPoolExecutor

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import lamina  # noqa: E402

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--elements", type=int, default=12, help="elements per side (B1 uses 25)")
    p.add_argument("--out", default=str(ROOT / "docs" / "b1_study.png"), help="the picture")
    args = p.parse_args()

    sc = lamina.Scenario.load(str(ROOT / "examples" / "b1.toml"))
    sc["plate.elements"] = [args.elements, args.elements]
    moduli = [0.5e5, 1e5, 2e5, 4e5]
    workers = min(len(moduli), os.cpu_count() or 1)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        results = lamina.sweep(sc, {"material.youngs_modulus": moduli}, executor=pool)

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for e, res in zip(moduli, results):
        corner = res.sensors["corner"]
        ax.plot(corner[:, 0], corner[:, 3], label=f"E = {e:.1e} Pa")
        print(f"E = {e:.1e} Pa: corner at t = 1 s: z = {corner[-1, 3]:+.4f} m ({res.status}, {res.summary['wall_time_s']:.1f} s)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("corner height z [m]")
    ax.set_title(f"B1, hinged plate under gravity ({args.elements} x {args.elements} elements, local-cauchy, Verlet)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
