"""The package's overhead: B1 (examples/b1.toml, 25 x 25, 1 s) run by the
`lamina` command and by `lamina.run`, alternately, `--repeat` times each;
prints the medians of the wall times and their ratio (PYTHON.md: at most
5 % longer). Both write the same files; `lamina.run` without files is timed
too.

    python python/examples/overhead.py [--repeat 3] [--bin target/release/lamina]
"""

import argparse
import pathlib
import statistics
import subprocess
import tempfile
import time

import lamina

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--bin", default=str(ROOT / "target" / "release" / "lamina"))
    p.add_argument("--scenario", default=str(ROOT / "examples" / "b1.toml"))
    args = p.parse_args()
    times = {"lamina run (CLI)": [], "lamina.run(out=dir)": [], "lamina.run() in memory": []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat):
            start = time.perf_counter()
            subprocess.run([args.bin, "run", args.scenario, "--out", f"{tmp}/cli{k}"], check=True, capture_output=True)
            times["lamina run (CLI)"].append(time.perf_counter() - start)
            start = time.perf_counter()
            res = lamina.run(args.scenario, out=f"{tmp}/py{k}")
            times["lamina.run(out=dir)"].append(time.perf_counter() - start)
            assert res.status == "ok", res.status
            start = time.perf_counter()
            lamina.run(args.scenario)
            times["lamina.run() in memory"].append(time.perf_counter() - start)
    cli = statistics.median(times["lamina run (CLI)"])
    print(f"B1 ({args.scenario}), {args.repeat} runs each, alternating; medians:")
    print("| run | median [s] | all [s] | against the CLI |")
    print("|---|---|---|---|")
    for name, ts in times.items():
        m = statistics.median(ts)
        print(f"| {name} | {m:.2f} | {', '.join(f'{t:.2f}' for t in ts)} | {m / cli:.3f} x |")


if __name__ == "__main__":
    main()
