"""Work-precision of georotor's fixed-step methods against scipy's ``solve_ivp``.

The paper's rotor (Modin, Table 1: the unbalanced Jeffcott rotor at Omega = 1.02 rad/s,
x0 = 0) over T = 20 000 s, sampled every 1 s; the error is max |q1 - q1_exact| over the
samples, against the exact solution (:func:`georotor.exact_solution`); the cost is wall time,
all measured in this one run (a configuration faster than 0.5 s is run five times and the
fastest counted, for scipy and georotor alike, to damp timer and scheduler noise).

* georotor, **composed** (``simulate(..., compose=True)``, the default): the forcing is a
  linear exosystem, so one output interval of N substeps is the N-th power of the extended
  one-step matrix; a run costs O(log N) matrix products plus one matrix-vector product per
  output sample. This is the same map as stepping (up to rounding), not an approximation.
* georotor, **looped** (``compose=False``): every substep through the Python stepper, shown
  for a few settings so the cost of the plain time stepping is visible too.
* scipy ``solve_ivp``: RK45, DOP853, LSODA, Radau at several rtol, atol = 1e-14 (tiny against
  |q1| ~ 5 m, so rtol governs), ``t_eval`` every 1 s, the right-hand side written out in
  closed form (the fastest plain form) and the constant Jacobian given to LSODA and Radau.

BLAS runs single-threaded (see below) unless the environment says otherwise.

Writes DIR/work_precision.csv (``solver, setting, wall_s, max_err``) and
DIR/work_precision.png (log-log), prints the table, the speed ratio at the accuracy DOP853
reaches with rtol = 1e-9 (the issue's goal: >= 10) and whether georotor's front lies below
every scipy solver's across errors 1e-2 to 1e-8. ``--quick``: T = 2000 s and fewer settings.
"""

from __future__ import annotations

import os

# Single-threaded BLAS, set before numpy loads it: every matrix here is 4x4 to 8x8, where BLAS
# threads only add hand-off overhead, and on a shared 2-core machine they made the same
# small expm/matmul 10-100x slower from one run to the next (timing noise, not cost). It
# applies to scipy and georotor alike. An explicit setting in the environment wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

from georotor import PAPER, exact_solution, simulate  # noqa: E402
from georotor.paper import paper_problem  # noqa: E402

# (method, substeps per 1 s output interval): chosen so each method's errors span from
# ~1e-1 down to its accuracy floor on this problem.
OURS: dict[str, tuple[int, ...]] = {
    "verlet": (32, 64, 128, 256, 512),
    "exp-strang": (1, 2, 4, 8, 16, 32, 64, 128),
    "gauss4": (8, 16, 32, 64, 128, 256),
    "rk4": (16, 32, 64, 128, 256),
    "blanes-moan4": (2, 4, 8, 16, 32, 64),
    "exp-blanes-moan4": (1, 2, 4, 8),
    "kahan-li8": (2, 4, 8),
    "exp-kahan-li8": (1, 2),
    "exact": (1,),  # the exact flow: no truncation error at any h (one exponential a second)
}
LOOPED: dict[str, tuple[int, ...]] = {"exp-strang": (2, 4, 8), "exp-blanes-moan4": (1, 2)}
SCIPY: dict[str, tuple[float, ...]] = {
    "RK45": (1e-4, 1e-6, 1e-8),
    "DOP853": (1e-5, 1e-7, 1e-9, 1e-11),
    "LSODA": (1e-6, 1e-8, 1e-10),
    "Radau": (1e-3, 1e-4, 1e-5),
}
QUICK_OURS = {"verlet": (64, 256), "exp-strang": (1, 16), "blanes-moan4": (4, 32),
              "exp-kahan-li8": (1, 2), "exact": (1,)}
QUICK_LOOPED = {"exp-blanes-moan4": (1,)}
QUICK_SCIPY = {"RK45": (1e-6,), "DOP853": (1e-6, 1e-9), "LSODA": (1e-8,), "Radau": (1e-4,)}

ATOL = 1e-14
GOAL_RTOL = 1e-9  # the yardstick: DOP853 at rtol 1e-9 (about 4e-6 here)
GOAL_RATIO = 10.0
FRONT_LEVELS = np.logspace(-2, -8, 13)  # accuracies where the fronts are compared


def timed(fn: Callable[[], np.ndarray]) -> tuple[float, np.ndarray]:
    """(wall seconds, result): best of up to five for runs under 0.5 s, else one run."""
    t0 = time.perf_counter()
    out = fn()
    wall = time.perf_counter() - t0
    if wall < 0.5:
        for _ in range(4):
            t0 = time.perf_counter()
            out = fn()
            wall = min(wall, time.perf_counter() - t0)
    return wall, out


def scipy_rhs() -> tuple[Callable, Callable]:
    """The paper's rotor as f(t, x) in closed form, and its constant Jacobian."""
    m, k, Om = PAPER["m"], PAPER["k"], PAPER["Omega"]
    a = PAPER["epsilon"] * Om * Om
    A = paper_problem()[0].A
    cos, sin = math.cos, math.sin

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        return np.array([x[2] / m, x[3] / m, -k * x[0] - a * cos(Om * t),
                         -k * x[1] + a * sin(Om * t)])

    return rhs, (lambda t, x: A)


def run_all(T: float, ours: dict, looped: dict, scipy_set: dict) -> list[dict]:
    r, f, x0 = paper_problem()
    t_eval = np.arange(0.0, T + 0.5, 1.0)
    q_ex = exact_solution(r, f, x0, t_eval)[:, 0]
    rows: list[dict] = []

    def record(solver: str, setting: str, wall: float, q1: np.ndarray) -> None:
        err = float(np.abs(q1 - q_ex).max())
        rows.append({"solver": solver, "setting": setting, "wall_s": wall, "max_err": err})
        print(f"{solver:26s} {setting:14s} {wall:10.4f} {err:12.3e}", flush=True)

    print(f"{'solver':26s} {'setting':14s} {'wall_s':>10s} {'max_err':>12s}")
    for paths, compose in ((ours, True), (looped, False)):
        for method, Ns in paths.items():
            for N in Ns:
                wall, x = timed(lambda m=method, N=N, c=compose:
                                simulate(r, m, 1.0 / N, x0, f, T, 1.0, compose=c).x)
                name = method if compose else f"{method} (looped)"
                record(name, f"h=1/{N}", wall, x[:, 0])
    rhs, jac = scipy_rhs()
    for method, rtols in scipy_set.items():
        for rtol in rtols:
            kw = {"jac": jac} if method in ("LSODA", "Radau") else {}

            def go(method=method, rtol=rtol, kw=kw) -> np.ndarray:
                sol = solve_ivp(rhs, (0.0, T), x0, method=method, t_eval=t_eval,
                                rtol=rtol, atol=ATOL, **kw)
                if not sol.success:
                    raise RuntimeError(f"{method} rtol={rtol:g}: {sol.message}")
                return sol.y[0]

            wall, q1 = timed(go)
            record(method, f"rtol={rtol:.0e}", wall, q1)
    return rows


def front(rows: list[dict], level: float) -> float:
    """Least wall time among rows with max_err <= level (inf if none reaches it)."""
    walls = [r["wall_s"] for r in rows if r["max_err"] <= level]
    return min(walls) if walls else math.inf


def summarize(rows: list[dict]) -> dict:
    ours = [r for r in rows if r["solver"] not in SCIPY]
    scipy_names = [s for s in SCIPY if any(r["solver"] == s for r in rows)]
    out: dict = {"ratio": None, "front_ok": True, "front": []}
    ref = [r for r in rows if r["solver"] == "DOP853" and r["setting"] == f"rtol={GOAL_RTOL:.0e}"]
    if ref:
        ref_row = ref[0]
        mine = [r for r in ours if r["max_err"] <= ref_row["max_err"]]
        if mine:
            best = min(mine, key=lambda r: r["wall_s"])
            out.update(ratio=ref_row["wall_s"] / best["wall_s"], ref=ref_row, best=best)
    for level in FRONT_LEVELS:
        w_ours = front(ours, level)
        others = {s: front([r for r in rows if r["solver"] == s], level) for s in scipy_names}
        ok = math.isfinite(w_ours) and all(w_ours < w for w in others.values())
        out["front"].append((level, w_ours, others, ok))
        out["front_ok"] &= ok
    return out


def plot(rows: list[dict], summary: dict, path: str, T: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(12, 7))
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    cmap = plt.get_cmap("tab10")
    bases = list(dict.fromkeys(s.split()[0] for s in solvers if s not in SCIPY))
    greys = {"RK45": "0.55", "DOP853": "0.0", "LSODA": "0.3", "Radau": "0.7"}
    for s in solvers:
        pts = sorted((r["max_err"], r["wall_s"]) for r in rows if r["solver"] == s)
        e, w = zip(*pts, strict=True)
        if s in SCIPY:
            style = dict(color=greys[s], marker="os^D"[list(SCIPY).index(s)], ls="-", lw=2.0,
                         mfc="white", mew=1.5, ms=8, label=f"scipy {s}")
        elif s.endswith("(looped)"):
            style = dict(color=cmap(bases.index(s.split()[0]) % 10), marker="x", ls=":",
                         lw=1.5, ms=8, label=s)
        else:
            style = dict(color=cmap(bases.index(s) % 10), marker="o", ls="-", lw=1.0, ms=5,
                         label=f"{s} (composed)")
        ax.plot(e, w, **style)
    if summary.get("ratio"):
        ref, best = summary["ref"], summary["best"]
        ax.annotate(f"DOP853 rtol 1e-9:\n{ref['wall_s']:.2f} s, error {ref['max_err']:.1e}",
                    (ref["max_err"], ref["wall_s"]), xytext=(-40, 40),
                    textcoords="offset points", fontsize=9, ha="right",
                    arrowprops=dict(arrowstyle="->", lw=0.8))
        ax.annotate(f"{best['solver']} {best['setting']}: {best['wall_s'] * 1e3:.0f} ms, "
                    f"error {best['max_err']:.1e}\n= {summary['ratio']:.0f}x faster than "
                    "DOP853 rtol 1e-9, and more accurate",
                    (best["max_err"], best["wall_s"]), xytext=(-10, 45),
                    textcoords="offset points", fontsize=9, ha="right",
                    arrowprops=dict(arrowstyle="->", lw=0.8))
    ax.axvspan(1e-8, 1e-2, color="0.93", zorder=0, label="errors 1e-2 .. 1e-8 (goal range)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.invert_xaxis()  # more accurate to the right
    ax.set_xlabel("max |q1 - q1_exact| over the 1 s samples [m]   (more accurate ->)")
    ax.set_ylabel("wall time [s]")
    ax.set_title(f"Work-precision on the paper's Jeffcott rotor, T = {T:g} s sampled every 1 s\n"
                 "composed: one matrix power per output interval, so the cost hardly depends "
                 "on h; looped: every substep stepped", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    from georotor.host.console import first_sentence

    p = argparse.ArgumentParser(description=first_sentence(__doc__))
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--quick", action="store_true", help="T = 2000 s, few settings (smoke run)")
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    if args.quick:
        T, sets = 2000.0, (QUICK_OURS, QUICK_LOOPED, QUICK_SCIPY)
    else:
        T, sets = 20000.0, (OURS, LOOPED, SCIPY)
    rows = run_all(T, *sets)
    with open(os.path.join(args.out, "work_precision.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["solver", "setting", "wall_s", "max_err"])
        w.writeheader()
        for r in rows:
            w.writerow({**r, "wall_s": f"{r['wall_s']:.5f}", "max_err": f"{r['max_err']:.4e}"})
    summary = summarize(rows)
    plot(rows, summary, os.path.join(args.out, "work_precision.png"), T)

    print()
    if summary["ratio"] is not None:
        ref, best = summary["ref"], summary["best"]
        verdict = "meets" if summary["ratio"] >= GOAL_RATIO else "MISSES"
        print(f"DOP853 rtol=1e-9: max_err {ref['max_err']:.2e} in {ref['wall_s']:.3f} s; "
              f"fastest georotor run at least as accurate: {best['solver']} {best['setting']} "
              f"(max_err {best['max_err']:.2e}) in {best['wall_s']:.4f} s")
        print(f"speed ratio {summary['ratio']:.1f}x ({verdict} the >= {GOAL_RATIO:g}x goal)")
    else:
        print("no DOP853 rtol=1e-9 row (or no georotor run reaching its accuracy): no ratio")
    print("fronts (least wall time reaching each accuracy; inf = not reached):")
    for level, w_ours, others, ok in summary["front"]:
        rest = "  ".join(f"{s} {v:.3g}" for s, v in others.items())
        print(f"  <= {level:.1e}: georotor {w_ours:.3g} s | {rest}  {'ok' if ok else 'NOT BELOW'}")
    print("georotor front below every scipy solver across 1e-2..1e-8:",
          "yes" if summary["front_ok"] else "NO")
    print(f"wrote {args.out}/work_precision.csv and {args.out}/work_precision.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
