"""How the FMU sweep scales: the same 64-point sweep on 1 and on 2 worker processes.

``python benchmarks/sweep_scaling.py [--fmu models/JeffcottRotor.fmu] [--t-end 2000]
[--step 0.1]`` (the FMU is built into a temporary folder if it is missing).

The sweep: JeffcottRotor.fmu, Omega = 16 values in 0.9..1.1 times method = verlet, midpoint,
heun, exp-strang (64 points), T = 2000 s at a communication step H = 0.1 s (20 000 fmi2DoStep
plus fmi2GetReal calls per point, h = H), heavy enough that scheduling is a small part.

Method. A LocalCluster of 1 and one of 2 worker processes are started (start-up timed apart),
every worker is warmed up with a few short points (instantiation and the FMU's first-use
caches, a one-off per worker process), then the sweep is timed, from submission to the last
result, ``--repeat`` times on each cluster in turn (a passing load on the shared machine hits
both alike); the best time of each counts. Reported:

* wall time per worker count, speed-up wall(1) / wall(2) (goal >= 1.8 on 2 cores);
* per-point cost c: the mean ``wall_s`` (time inside the worker, reset to terminate);
* overhead per task o = (N wall(N) - sum of wall_s) / P: what a task costs beyond its run
  (scheduling, transfer, the worker's bookkeeping), measured in the sweep itself;
* the scheduler's serial cost per task s: the wall time of many no-op tasks on the same
  cluster divided by their number (an upper bound: it includes the workers' per-task work).

Estimate for a cluster (Amdahl-style). With P points, N workers and a start-up S,
wall(N) ~ S + ceil(P / N) (c + o) + P s: the runs and their per-task overhead are spread over
the workers in ceil(P / N) waves; the scheduler hands out tasks one at a time, so P s is
serial. The speed-up P (c + o) / wall(N) (S aside) grows almost linearly while P s is small
against P (c + o) / N, and stops near N* = (c + o) / s, where the scheduler is as busy as all
workers together (and at N = P, one wave). The script prints the figures and this estimate
for a few N.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

OMEGAS = np.linspace(0.9, 1.1, 16)
METHODS = ("verlet", "midpoint", "heun", "exp-strang")
NOOP_TASKS = 2000


def _noop(i: int) -> int:
    return i


def _warm_up(fmu: str, step: float, client, n_workers: int) -> None:
    """Every worker instantiates the FMU and fills its first-use caches (a few short points
    per method and worker): a one-off per worker process, not a cost of a point."""
    from georotor.sweeps import sweep

    sweep(fmu, {"method": list(METHODS) * 3 * n_workers, "h": [step]}, 10 * step, step,
          client=client, progress=False)


def _noop_cost(client) -> float:
    from distributed import wait

    t0 = time.perf_counter()
    futs = client.map(_noop, range(NOOP_TASKS), pure=False)
    wait(futs)
    return (time.perf_counter() - t0) / NOOP_TASKS


def run(fmu: str, t_end: float, step: float, repeat: int) -> list[dict]:
    """Both clusters (1 and 2 workers) started and warmed up, then the sweep timed on each in
    turn, ``repeat`` times (alternating, so a passing load hits both alike): best of each."""
    from contextlib import ExitStack

    from georotor.sweeps import dask_client, sweep

    params = {"Omega": [float(x) for x in OMEGAS], "method": list(METHODS), "h": [step]}
    res = []
    with ExitStack() as stack:
        for n in (1, 2):
            t0 = time.perf_counter()
            client = stack.enter_context(dask_client(workers=n))
            client.wait_for_workers(n)
            res.append({"workers": n, "client": client, "startup": time.perf_counter() - t0,
                        "walls": [], "table": None})
            _warm_up(fmu, step, client, n)
        for _ in range(repeat):
            for r in res:
                t1 = time.perf_counter()
                table = sweep(fmu, params, t_end, step, client=r["client"], progress=False)
                r["walls"].append(time.perf_counter() - t1)
                if table.failed:
                    raise SystemExit(f"sweep_scaling: {len(table.failed)} points failed: "
                                     f"{table.failed[0]['error']}")
                # keep the table of the best run: its wall_s belong to that wall time
                if r["table"] is None or r["walls"][-1] <= min(r["walls"]):
                    r["table"] = table
        for r in res:
            r["noop"] = _noop_cost(r.pop("client"))
            r["wall"] = min(r["walls"])
    return res


def main(argv: list[str] | None = None) -> None:
    from georotor.host.console import first_sentence

    ap = argparse.ArgumentParser(description=first_sentence(__doc__))
    ap.add_argument("--fmu", default=str(ROOT / "models" / "JeffcottRotor.fmu"))
    ap.add_argument("--t-end", type=float, default=2000.0)
    ap.add_argument("--step", type=float, default=0.1)
    ap.add_argument("--repeat", type=int, default=3, help="timed sweeps per worker count")
    args = ap.parse_args(argv)
    fmu = args.fmu
    tmp = None
    if not os.path.exists(fmu):
        import build_fmu

        tmp = tempfile.TemporaryDirectory(prefix="georotor_bench_")
        built = build_fmu.build_all(Path(tmp.name))
        fmu = str(next(p for p in built if p.stem == "JeffcottRotor"))
    P = len(OMEGAS) * len(METHODS)
    print(f"{P} points (Omega x method), T = {args.t_end:g} s, H = h = {args.step:g} s "
          f"({int(round(args.t_end / args.step))} steps per point); {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.2f} before the runs", flush=True)
    res = run(fmu, args.t_end, args.step, max(1, args.repeat))
    one, two = res
    cols = ("max_abs_q1", "max_abs_q2", "max_abs_energy")
    same = all(np.array_equal(one["table"][c], two["table"][c]) for c in cols)
    print(f"\n{'workers':>7} {'start-up s':>10} {'sweep wall s':>12} {'speed-up':>8} "
          f"{'mean c s':>8} {'overhead/task ms':>16} {'no-op task ms':>13}")
    c_all = []
    for r in res:
        ws = r["table"]["wall_s"]
        c_all.append(ws.mean())
        r["over"] = (r["workers"] * r["wall"] - ws.sum()) / P
        print(f"{r['workers']:>7} {r['startup']:>10.2f} {r['wall']:>12.2f} "
              f"{one['wall'] / r['wall']:>8.2f} {ws.mean():>8.3f} {1e3 * r['over']:>16.1f} "
              f"{1e3 * r['noop']:>13.2f}")
    speedup = one["wall"] / two["wall"]
    print(f"(best of {len(one['walls'])}: 1 worker " + ", ".join(f"{w:.2f}" for w in one["walls"])
          + " s; 2 workers " + ", ".join(f"{w:.2f}" for w in two["walls"]) + " s)")
    print(f"\nspeed-up on 2 workers: {speedup:.2f} (goal >= 1.8: "
          f"{'met' if speedup >= 1.8 else 'NOT met'}); rows identical on 1 and 2 workers: "
          f"{'yes' if same else 'NO'}; load average after the runs {os.getloadavg()[0]:.2f}")
    slow = c_all[1] / c_all[0]
    if slow > 1.1:  # each worker had its own core only if a point cost the same on both
        print(f"note: a point cost {100 * (slow - 1):.0f} % more on 2 workers than on 1: the "
              "two cores were not free (other load on the machine), so this speed-up measures "
              "that load; rerun on an idle machine")
    c = float(c_all[0])  # the run on an otherwise idle core: the cost of a point
    o = max(0.0, float(one["over"]))
    s = float(min(one["noop"], two["noop"]))
    n_star = (c + o) / s
    print(f"\nper-point cost c = {c:.3f} s, overhead per task o = {1e3 * o:.1f} ms "
          f"({100 * o / c:.2f} % of c), scheduler cost per task s <= {1e3 * s:.2f} ms")
    print("cluster estimate (Amdahl-style, start-up aside): wall(N) = ceil(P / N) (c + o) + P s,"
          f"\nspeed-up saturates near N* = (c + o) / s = {n_star:.0f} workers:")
    print(f"{'N':>6} {'P = 64: wall s':>15} {'speed-up':>9} {'P = 10000: wall s':>18} "
          f"{'speed-up':>9}")
    for N in (1, 2, 8, 32, 128, 512, 2048):
        line = f"{N:>6}"
        for pts in (P, 10_000):
            wN = math.ceil(pts / N) * (c + o) + pts * s
            line += f" {wN:>15.1f} {pts * (c + o) / wN:>9.1f}" if pts == P else \
                f" {wN:>18.1f} {pts * (c + o) / wN:>9.1f}"
        print(line)
    print("(a point's cost is what a worker spends on it: on a cluster add the start-up, "
          f"~{res[1]['startup']:.1f} s here for the processes plus one instantiation per "
          "worker, and keep P >> N or the last wave of points leaves workers idle: with "
          "P = 64 the wall time cannot drop below one point, "
          f"{c:.2f} s, whatever N)")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
