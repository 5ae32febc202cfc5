"""Run time against error: four or more resolutions of four scenes, the curve a user reads to
choose a resolution.

    python benchmarks/accuracy_cost.py [--cases hydrostatic,dam_break,droplet,cargo_dump]
                                       [--out benchmarks/results/accuracy_cost] [--jobs 1]
    python benchmarks/accuracy_cost.py --vary courant=0.1,0.2,0.3,0.5,0.7,1.0 [--level 2] ...
    python benchmarks/accuracy_cost.py --vary ppe_rtol=1e-10,1e-8,1e-6,1e-4 [--level 2] ...
    python benchmarks/accuracy_cost.py --cases dam_break --vary courant=0.1,0.2,0.3,0.4 --realizations 8

Each run is ``multiphase_mps.run.simulate`` (the ``mps run`` path) at the default Courant number
and PPE tolerance; its wall time excludes compilation (a warm-up step on a copy is run first).
Errors:

- ``hydrostatic``: RMS of (p - rho g (h - z)) / (rho g h), time-averaged after settling, against
  the analytic pressure;
- ``dam_break``: RMS of the surge front Z(T) over T <= 2.8 against the Koshizuka & Oka MPS curve
  and against Martin & Moyce (``shared/reference``; the two differ by the gate, README
  "Validation"), and against the finest run's front (self-convergence);
- ``droplet``: the relative error of the time-averaged inside pressure against sigma / R;
- ``cargo_dump`` (grains, mu 0.1, the high drop, 4 s): the mean angle of repose against the
  finest run's.

``--vary NAME=V1,V2,...`` runs each case at one resolution (``--level``, an index into its
levels) for each value of a solver setting instead, the first value the reference, and reports
each error against the reference value's and the largest value whose error stays within 10 %
of it (for the dam break also the front's RMS difference from the reference run's); it writes
``OUT/vary_NAME.json`` and ``OUT/vary_NAME.png``. This is how the default Courant number and PPE
tolerance are chosen from the errors rather than by habit. ``--realizations K`` runs each value
K times on lattices jittered by ``--jitter`` l0 (seeds 1..K) and judges the mean error, with its
standard error, since one dam-break run's front error moves by up to 20 % with round-off alone
(``OUT/vary_NAME_levelL_xK.json``, ``.png``).

The observed order p of self-convergence is the slope of log(error against the finest run)
over log(l0) for the coarser levels (errors against experiments plateau at the model's own limit
and cannot show an order). With ``--realizations K`` (no ``--vary``) each level runs K times on
jittered lattices and is judged by its mean error, and the dam break's self-convergence compares
mean fronts (:func:`mean_of_levels`; ``OUT/accuracy_cost_xK.json``, ``.png``): one run's order
moves from 1.5 to 3.1 between runs that differ by round-off. Prints a table, writes
``OUT/accuracy_cost.json`` and ``OUT/accuracy_cost.png`` (error against wall time, log-log).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

#: case -> (levels of l0, fixed settings, what the error is)
CASES = {
    "hydrostatic": ([0.025, 0.0167, 0.0111, 0.0074], {"end_time": "1.5", "settle_time": "1"},
                    "RMS (p - rho g (h - z)) / rho g h"),
    "dam_break": ([0.15 / 15, 0.15 / 20, 0.15 / 30, 0.15 / 46], {"end_time": "0.27", "frame_dt": "0.1"},
                  "RMS Z(T), T <= 2.8"),
    "droplet": ([0.0015, 0.001, 0.00075, 0.0005], {"end_time": "0.6", "settle_time": "0.3", "frame_dt": "0.3"},
                "|p_inside - sigma/R| / (sigma/R)"),
    # mu 0.1 from the high drop: with mu 0.2, and with mu 0.1 from the low drop, the fill arches
    # over (or chokes) the opening at these resolutions and leaves no pile to measure (the
    # paper report's quick runs at l0 = 1 cm, README "Reproducing the paper")
    "cargo_dump": ([0.015, 0.012, 0.01, 0.0075], {"material": "grains_mu01", "drop_height": "0.34",
                                                  "end_time": "4", "frame_dt": "1"},
                   "|angle - angle(finest)| [deg]"),
}


def one_run(case: str, l0: float, fixed: dict, extra: dict | None = None) -> dict:
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    from multiphase_mps.run import simulate

    sets = {**fixed, "l0": f"{l0:.8g}", **(extra or {})}
    res = simulate(case, sets, None, progress=False, log=lambda *a, **k: None)
    s = res.summary
    row = {"case": case, "l0": l0, "status": res.status, "wall_time_s": res.wall_time,
           "compile_time_s": res.compile_time, "steps": s["steps"], "particles": s["particles"]["total"],
           "particle_steps_per_s": s["performance"]["particle_steps_per_s"],
           "courant": s["solver"]["courant"], "ppe_rtol": s["solver"]["ppe_rtol"],
           "ppe_iterations_mean": s["performance"]["ppe_iterations_mean"], "settings": extra or {}}
    m = res.metrics
    if res.status != "completed":  # e.g. stopped by the blow-up detection: no error to report
        row["error"] = None
        row["diagnostic"] = res.diagnostic
        return row
    if case == "hydrostatic":
        row["error"] = m["pressure"]["rms_relative"]
    elif case == "dam_break":
        row["error"] = m["rms_Z_vs_koshizuka_oka_mps"]
        row["error_vs_martin_moyce"] = m["rms_Z_vs_martin_moyce"]
        row["front_T"], row["front_Z"] = m["front"]["T"], m["front"]["Z"]
    elif case == "droplet":
        row["error"] = abs(m["pressure_relative_error"])
        row["inside_pressure"], row["laplace_pressure"] = m["inside_pressure"], m["laplace_pressure"]
    elif case == "cargo_dump":
        row["angle_deg"] = m["pile"]["angle_mean_deg"]
    return row


def mean_of_levels(rows: list[dict]) -> list[dict]:
    """One row per (case, l0) from its realizations (``--realizations`` without ``--vary``): the
    mean error with its standard error and range, the mean wall time and steps, and for the dam
    break the mean front Z(T) (each realization interpolated on the first one's T), so that the
    self-convergence compares mean fronts, whose round-off scatter is the realizations' over
    sqrt(K). A level with a run stopped on detection keeps ``status`` of that run."""
    out = []
    for key in dict.fromkeys((r["case"], r["l0"]) for r in rows):
        rs = [r for r in rows if (r["case"], r["l0"]) == key]
        done = [r for r in rs if r["status"] == "completed"]
        agg = {k: rs[0][k] for k in ("case", "l0", "particles", "courant", "ppe_rtol")}
        agg.update(status="completed" if len(done) == len(rs) else
                   next(r["status"] for r in rs if r["status"] != "completed"),
                   realizations=len(rs), completed=len(done), settings=rs[0]["settings"],
                   wall_time_s=float(np.mean([r["wall_time_s"] for r in rs])),
                   steps=int(round(np.mean([r["steps"] for r in rs]))),
                   particle_steps_per_s=float(np.mean([r["particle_steps_per_s"] for r in rs])),
                   ppe_iterations_mean=float(np.mean([r["ppe_iterations_mean"] for r in rs])))
        errs = np.array([r["error"] for r in done if r.get("error") is not None])
        agg["error"] = float(errs.mean()) if errs.size else None
        agg["error_se"] = float(errs.std(ddof=1) / np.sqrt(errs.size)) if errs.size > 1 else None
        agg["error_range"] = [float(errs.min()), float(errs.max())] if errs.size else None
        mm = [r["error_vs_martin_moyce"] for r in done if r.get("error_vs_martin_moyce") is not None]
        if mm:
            agg["error_vs_martin_moyce"] = float(np.mean(mm))
        if done and all(r.get("front_T") is not None for r in done):
            T = np.asarray(done[0]["front_T"])
            agg["front_T"] = T.tolist()
            agg["front_Z"] = np.mean([np.interp(T, np.asarray(r["front_T"]), np.asarray(r["front_Z"]))
                                      for r in done], axis=0).tolist()
        angles = [r["angle_deg"] for r in done if r.get("angle_deg") is not None]
        if done and len(angles) == len(done):
            agg["angle_deg"] = float(np.mean(angles))
        out.append(agg)
    return out


def self_convergence(rows: list[dict], key) -> None:
    """Error of each coarser run against the finest (``key(row, finest)``) and the fitted order."""
    done = [r for r in rows if r["status"] == "completed"]
    for r in rows:
        r["error_vs_finest"] = None
    if not done:
        return
    finest = min(done, key=lambda r: r["l0"])
    for r in done:
        r["error_vs_finest"] = None if r is finest else key(r, finest)
    pts = [(r["l0"], r["error_vs_finest"]) for r in rows
           if r["error_vs_finest"] is not None and r["error_vs_finest"] > 0]
    order = float(np.polyfit(np.log([p[0] for p in pts]), np.log([p[1] for p in pts]), 1)[0]) \
        if len(pts) >= 3 else None  # a slope through two points is no order
    for r in rows:
        r["observed_order"] = order


def front_difference(r, finest) -> float:
    T = np.asarray(finest["front_T"])
    Zf = np.asarray(finest["front_Z"])
    Z = np.interp(T, np.asarray(r["front_T"]), np.asarray(r["front_Z"]))
    keep = T <= 2.8
    return float(np.sqrt(np.mean((Z[keep] - Zf[keep]) ** 2)))


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for case, rows in results.items():
        pts = [(r["wall_time_s"], r["error"] if r.get("error") is not None else r.get("error_vs_finest"))
               for r in rows]
        pts = [(t, e) for t, e in pts if e is not None and e > 0]
        if pts:
            ax.loglog(*zip(*pts), "o-", label=f"{case}: {CASES[case][2]}")
    ax.set_xlabel("wall time [s] (2 cores, compilation excluded)")
    ax.set_ylabel("error")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def realization_statistics(rows: list[dict], name: str, values: list[str]) -> list[dict]:
    """Per value of the varied setting: the mean error over its realizations, their standard
    deviation and the standard error of the mean, and the mean's ratio to the reference value's
    (the first) with that ratio's standard error (first-order propagation of both means' errors).

    A realization that did not complete (stopped by detection) has no error; a value with any
    such realization is marked ``all_completed = False`` and never qualifies."""
    stats = []
    for v in values:
        rs = [r for r in rows if r["settings"][name] == v]
        errs = np.array([r["error"] for r in rs if r["status"] == "completed" and r.get("error") is not None])
        k = errs.size
        mean = float(errs.mean()) if k else None
        sd = float(errs.std(ddof=1)) if k > 1 else None
        se = sd / np.sqrt(k) if sd is not None else None
        stats.append({"value": v, "realizations": len(rs), "completed": int(k),
                      "all_completed": bool(k == len(rs) and k > 0), "mean_error": mean,
                      "sd_error": sd, "se_error": se,
                      "wall_time_s_mean": float(np.mean([r["wall_time_s"] for r in rs])),
                      "steps_mean": float(np.mean([r["steps"] for r in rs]))})
    ref = stats[0]
    for st in stats:
        if st["mean_error"] is None or not ref["mean_error"]:
            st["ratio"] = st["ratio_se"] = None
            continue
        q = st["mean_error"] / ref["mean_error"]
        parts = [(s["se_error"] / s["mean_error"]) ** 2 for s in (st, ref)
                 if s["se_error"] is not None and s["mean_error"]]
        st["ratio"] = q
        st["ratio_se"] = q * float(np.sqrt(sum(parts))) if st is not ref and parts else None
    return stats


def largest_within(stats: list[dict], bound: float = 1.10):
    """The largest value such that it and every value between it and the reference completed
    every realization with a mean error at most ``bound`` times the reference's."""
    largest = None
    for st in stats:
        if not st["all_completed"] or st["ratio"] is None or st["ratio"] > bound:
            break
        largest = st["value"]
    return largest


def plot_vary(summary: dict, name: str, realizations: int, path: Path) -> None:
    """Each case's mean error over the reference value's against the setting, with its standard
    error; a value at which a run stopped on detection is marked (a red cross and the count)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def numeric(v):
        try:
            float(v)
        except ValueError:
            return False
        return True

    values = [st["value"] for summ in summary.values() for st in summ["by_value"]]
    # a numeric setting on a log axis; a named one (e.g. keep / rebuild) in its given order
    categorical = not all(numeric(v) for v in values)
    order = list(dict.fromkeys(values))

    def xpos(v):
        return float(order.index(v)) if categorical else float(v)

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for case, summ in summary.items():
        pts = [(xpos(st["value"]), st["ratio"], st["ratio_se"] or 0.0) for st in summ["by_value"]
               if st["ratio"] is not None]
        if pts:
            xs, ys, es = zip(*pts)
            ax.errorbar(xs, ys, yerr=es, fmt="o-", capsize=3, label=case)
        for st in summ["by_value"]:
            if not st["all_completed"]:
                y = st["ratio"] if st["ratio"] is not None else 1.0
                ax.plot(xpos(st["value"]), y, "x", color="red", ms=10, mew=2)
                ax.annotate(f"{st['realizations'] - st['completed']}/{st['realizations']} stopped",
                            (xpos(st["value"]), y), textcoords="offset points", xytext=(-30, 10),
                            fontsize=7, color="red")
    ax.axhline(1.1, color="k", lw=0.8, ls="--", label="10 % above the reference")
    if categorical:
        ax.set_xticks(range(len(order)), order)
    else:
        ax.set_xscale("log")
    ax.set_xlabel(name)
    ax.set_ylabel("error / error at the reference value" + (" (means)" if realizations > 1 else ""))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def vary(cases: list[str], name: str, values: list[str], level: int, jobs: int, out: Path,
         realizations: int = 1, jitter: float = 0.01) -> int:
    """The ``--vary`` study (module docstring). With ``realizations`` K > 1 each value runs K
    times on the initial lattice jittered by ``jitter`` l0 with seeds 1..K, and a value is judged
    by its mean error over the K (:func:`realization_statistics`): the dam break's front error
    moves by up to 20 % between runs that differ only by round-off, more than the 10 % the
    criterion must resolve."""
    def extra(v, k):
        return {name: v} if realizations == 1 else {name: v, "jitter": f"{jitter:g}", "seed": str(k + 1)}

    jobs_list = [(c, CASES[c][0][min(level, len(CASES[c][0]) - 1)], CASES[c][1], extra(v, k))
                 for c in cases for v in values for k in range(realizations)]
    if jobs > 1:
        os.environ["NUMBA_NUM_THREADS"] = "1"
    with ProcessPoolExecutor(jobs) as pool:
        rows = list(pool.map(one_run, *zip(*jobs_list)))
    results = {c: [r for r in rows if r["case"] == c] for c in cases}
    print(f"{'case':<12} {name:>10} {'seed':>4} {'steps':>6} {'wall s':>8} {'error':>9} {'/ ref':>7} "
          f"{'vs ref run':>10}  status")
    summary = {}
    for case, rs in results.items():
        ref = rs[0]
        for r in rs:
            ok = r["status"] == "completed" and r.get("error") is not None
            r["error_over_reference"] = r["error"] / ref["error"] if ok and ref.get("error") else None
            # the same seed's run at the reference value (the first value's realizations)
            mate = next((q for q in rs if q["settings"][name] == values[0]
                         and q["settings"].get("seed") == r["settings"].get("seed")), ref)
            r["difference_from_reference_run"] = front_difference(r, mate) \
                if case == "dam_break" and ok and mate.get("front_T") is not None else None
            e, q, d = r.get("error"), r["error_over_reference"], r["difference_from_reference_run"]
            print(f"{case:<12} {r['settings'][name]:>10} {r['settings'].get('seed', '-'):>4} "
                  f"{r['steps']:6d} {r['wall_time_s']:8.1f} "
                  f"{'' if e is None else f'{e:9.4f}':>9} {'' if q is None else f'{q:7.3f}':>7} "
                  f"{'' if d is None else f'{d:10.4f}':>10}  {r['status']}")
        stats = realization_statistics(rs, name, values)
        largest = largest_within(stats)
        summary[case] = {"reference": values[0], "largest_within_10_percent": largest,
                         "realizations": realizations, "jitter_l0": jitter if realizations > 1 else 0.0,
                         "by_value": stats}
        if realizations > 1:
            for st in stats:
                m, se, q, qse = st["mean_error"], st["se_error"], st["ratio"], st["ratio_se"]
                print(f"{case:<12} {st['value']:>10} mean of {st['completed']}/{st['realizations']}: "
                      f"{'-' if m is None else f'{m:.4f}'} +- {'-' if se is None else f'{se:.4f}'}"
                      f"  / ref {'-' if q is None else f'{q:.3f}'} +- {'-' if qse is None else f'{qse:.3f}'}"
                      f"  ({st['wall_time_s_mean']:.1f} s, {st['steps_mean']:.0f} steps)")
        print(f"{case}: largest {name} with the {'mean ' if realizations > 1 else ''}error within "
              f"10 % of {name} = {values[0]}'s: {largest}")
    for rs in results.values():
        for r in rs:
            r.pop("front_T", None), r.pop("front_Z", None)
    from multiphase_mps.output import json_safe

    report = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count()},
              "date": time.strftime("%Y-%m-%d %H:%M:%S"), "jobs": jobs, "vary": name,
              "values": values, "level": level, "realizations": realizations,
              "summary": summary, "results": results}
    suffix = "" if realizations == 1 else f"_level{level}_x{realizations}"
    (out / f"vary_{name}{suffix}.json").write_text(json.dumps(json_safe(report), indent=1, allow_nan=False))
    plot_vary(summary, name, realizations, out / f"vary_{name}{suffix}.png")
    print(f"wrote {out / f'vary_{name}{suffix}.json'} and {out / f'vary_{name}{suffix}.png'}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--out", default="benchmarks/results/accuracy_cost")
    ap.add_argument("--jobs", type=int, default=1, help="runs at a time (1: timings undisturbed)")
    ap.add_argument("--vary", metavar="NAME=V1,V2,...",
                    help="one resolution, several values of a solver setting (the first the reference)")
    ap.add_argument("--level", type=int, default=2, help="with --vary: index of the resolution")
    ap.add_argument("--realizations", type=int, default=1,
                    help="runs per level (or, with --vary, per value) on jittered lattices (seeds "
                         "1..K), judged by their mean")
    ap.add_argument("--jitter", type=float, default=0.01,
                    help="with --realizations > 1: the lattice jitter [l0]")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cases = [c for c in args.cases.split(",") if c]
    if args.vary:
        name, values = args.vary.split("=", 1)
        return vary(cases, name, values.split(","), args.level, args.jobs, out,
                    args.realizations, args.jitter)
    t0 = time.perf_counter()
    k_runs = args.realizations
    seeds = [None] if k_runs == 1 else [{"jitter": f"{args.jitter:g}", "seed": str(k + 1)}
                                        for k in range(k_runs)]
    jobs = [(c, l0, CASES[c][1], extra) for c in cases for l0 in CASES[c][0] for extra in seeds]
    if args.jobs > 1:
        os.environ["NUMBA_NUM_THREADS"] = "1"
    with ProcessPoolExecutor(args.jobs) as pool:
        rows = list(pool.map(one_run, *zip(*jobs)))
    runs = None
    if k_runs > 1:  # each level judged by the mean of its realizations
        runs = [{k: v for k, v in r.items() if k not in ("front_T", "front_Z")} for r in rows]
        rows = mean_of_levels(rows)
    results = {c: [r for r in rows if r["case"] == c] for c in cases}
    if "dam_break" in results:
        self_convergence(results["dam_break"], front_difference)
    if "cargo_dump" in results:
        self_convergence(results["cargo_dump"], lambda r, f: abs(r["angle_deg"] - f["angle_deg"])
                         if r.get("angle_deg") is not None and f.get("angle_deg") is not None else None)
        for r in results["cargo_dump"]:
            r["error"] = r["error_vs_finest"]
    for case in ("hydrostatic", "droplet"):  # order against the analytic value
        rows_c = results.get(case, [])
        pts = [(r["l0"], r["error"]) for r in rows_c if r.get("error")]
        order = float(np.polyfit(np.log([p[0] for p in pts]), np.log([p[1] for p in pts]), 1)[0]) \
            if len(pts) >= 3 else None  # a slope through two points is no order
        for r in rows_c:
            r["observed_order"] = order
    print(f"{'case':<12} {'l0 [m]':>9} {'particles':>9} {'steps':>6} {'wall s':>8} {'p-steps/s':>10} "
          f"{'C':>4} {'rtol':>6} {'error':>9} {'vs finest':>9} {'order':>6}  status")
    for case, rs in results.items():
        for r in rs:
            e, ef, p = r.get("error"), r.get("error_vs_finest"), r.get("observed_order")
            se = r.get("error_se")
            print(f"{case:<12} {r['l0']:9.5f} {r['particles']:9d} {r['steps']:6d} {r['wall_time_s']:8.1f} "
                  f"{r['particle_steps_per_s']:10.3g} {r['courant']:4.2f} {r['ppe_rtol']:6.0e} "
                  f"{'' if e is None else f'{e:9.4f}':>9} {'' if ef is None else f'{ef:9.4f}':>9} "
                  f"{'' if p is None else f'{p:6.2f}':>6}  {r['status']}"
                  + (f"  (vs Martin-Moyce {r['error_vs_martin_moyce']:.4f})" if "error_vs_martin_moyce" in r else "")
                  + (f"  angle {r['angle_deg']:.2f} deg" if r.get("angle_deg") is not None else "")
                  + (f"  (mean of {r['completed']}/{r['realizations']}, se {se:.4f})" if se is not None else ""))
    for rs in results.values():
        for r in rs:
            r.pop("front_T", None), r.pop("front_Z", None)
    report = {"machine": {"platform": platform.platform(), "cpus": os.cpu_count(),
                          "python": sys.version.split()[0]},
              "date": time.strftime("%Y-%m-%d %H:%M:%S"), "jobs": args.jobs,
              "wall_s": time.perf_counter() - t0, "errors": {c: CASES[c][2] for c in cases},
              "realizations": k_runs, "jitter_l0": args.jitter if k_runs > 1 else 0.0,
              "results": results}
    if runs is not None:
        report["runs"] = runs
    from multiphase_mps.output import json_safe

    stem = "accuracy_cost" if k_runs == 1 else f"accuracy_cost_x{k_runs}"
    (out / f"{stem}.json").write_text(json.dumps(json_safe(report), indent=1, allow_nan=False))
    plot(results, out / f"{stem}.png")
    print(f"wrote {out / f'{stem}.json'} and {out / f'{stem}.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
