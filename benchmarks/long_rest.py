"""Long-run health: 60 s of simulated rest for a hydrostatic tank and a settled pile.

    python benchmarks/long_rest.py [--rest 60] [--out benchmarks/results/long_rest] [--jobs 2]

Runs, through ``mps run`` (and ``mps run --resume`` for the pile, which first settles), then
judges the written frames after the settling time:

- creep: the 99th-percentile speed against 0.01 sqrt(g l0), and the largest speed;
- the pile's surface-profile drift (:func:`multiphase_mps.pile.profile_drift`, the largest change
  of any bin) against 0.5 l0; beside it, not judged, the RMS change over the bins and how many
  bins moved by more than 0.5 l0 (one grain rolling down a flank moves a bin by about l0, a
  creeping flank moves many bins a little);
- pressure noise (water): the standard deviation over the interior (below the top 3 layers) of
  (p - rho g (h - z)) / (rho g h), h the measured water height, per frame; its largest value
  against 2 %;
- leaked particles (the frame auditor's ``leak`` check) and particles lost (mass error: the
  material particle count of the last frame against the first);
- volume drift: the interior volume per particle (the auditor's Delaunay shares,
  :func:`multiphase_mps.audit.interior_volume`) of the particles interior at the first settled
  frame, tracked by id to the last (:func:`volume`), against 1 %; for a pile also that set's
  part in the pile (``volume_pile_*``); the mean n/n0 drift is recorded beside it
  (``n_ratio_drift``, not judged: n also changes when the packing reorders).

Cases: the column as is, the column without the pair stabilisation (``ds_distance=0``, which
the liquids' consistent gradient needs to come to rest; docs/validation.md) and the cargo-dump pile
(mu 0.1, l0 = 1 cm: at mu 0.2 the coarse fill arches in the container, issue 3), through the
default opening (``pile``: the coarse mouth chokes and leaves a heap of about 130 grains) and
through a 0.1 m one (``pile_wide``, a pile of most of the fill), and that wide pile with each
grain's own half weight in its friction load (``pile_wide_contact``, ``overburden=contact``, not
Eq. 8 as written: it separates the surface grains' want of friction, issue 3, from the rest of
the pile's behaviour). Prints a table
and writes ``OUT/long_rest.json``; ``--cases`` reruns some cases and keeps the others' figures.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from multiphase_mps.audit import audit_run, dual_volume, interior, number_density
from multiphase_mps.output import json_safe, read_frame, read_pvd
from multiphase_mps.pile import profile_drift, repose

G = 9.81


def mps(args: list[str]) -> int:
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    r = subprocess.run([sys.executable, "-m", "multiphase_mps.cli", *args, "--quiet"], env=env,
                       capture_output=True, text=True)
    if r.returncode:
        print(r.stderr[-2000:], file=sys.stderr)
    return r.returncode


def frames_2d(run_dir: Path, t_from: float):
    s = json.loads((run_dir / "summary.json").read_text())
    out = []
    for t, path in read_pvd(run_dir):
        if t < t_from - 1e-9:
            continue
        f = read_frame(path)
        m = f["is_boundary"] == 0
        out.append((t, f["points"][m][:, [0, 2]], f["velocity"][m][:, [0, 2]], f["pressure"][m],
                    f["id"][m], f["points"][~m][:, [0, 2]]))
    return s, out


def volume(s, first, last, pile_ids=None) -> dict:
    """The interior's volume drift over the rest, on one set of particles: those in the interior
    of the first frame (farther than 3 l0 from any surface particle, by both surface criteria of
    method.md section 2, n and the neighbour count, as the engine's bulk watch), tracked by id to
    the last frame. By n alone a disordered packing is mostly "surface" (the weight is steep at
    close range): the coarse pile had an interior of 16 to 30 grains whose membership changed
    from frame to frame, and its "drift" was that change. Each frame's volume per particle is
    the particles' Delaunay shares (as :func:`multiphase_mps.audit.interior_volume`), over l0^dim,
    less 1; ``n_ratio_*``: their mean n / n0 - 1 (recorded, not judged: n also changes when the
    packing reorders). With ``pile_ids``, also the part of that set in the pile."""
    n0, l0, re = s["lattice"]["n0"], s["lattice"]["l0"], s["lattice"]["re"]
    count0 = s["lattice"].get("neighbor_count0")
    _, x0, _, _, id0, w0 = first
    n, count = number_density(x0, w0, re, with_count=True)
    ids = id0[interior(x0, n, n0, 3.0 * l0, count=count, count0=count0)]
    out = {"volume_particles": int(len(ids))}
    if not len(ids):
        return out | {"volume_start": float("nan"), "volume_end": float("nan")}
    sets = {"": ids} if pile_ids is None else {"": ids, "_pile": ids[np.isin(ids, pile_ids)]}
    for when, (_, x, _, _, idf, walls) in (("start", first), ("end", last)):
        share = dual_volume(np.concatenate([x, walls]))[: len(x)] / l0 ** x.shape[1]  # once a frame
        nf = number_density(x, walls, re)
        for suffix, chosen in sets.items():
            sel = np.isin(idf, chosen)
            v, r = ((np.mean(share[sel]) - 1.0, np.mean(nf[sel]) / n0 - 1.0) if sel.any()
                    else (np.nan, np.nan))
            out[f"volume{suffix}_{when}"], out[f"n_ratio{suffix}_{when}"] = float(v), float(r)
    for suffix in sets:
        out[f"volume{suffix}_drift"] = out[f"volume{suffix}_end"] - out[f"volume{suffix}_start"]
        out[f"n_ratio{suffix}_drift"] = out[f"n_ratio{suffix}_end"] - out[f"n_ratio{suffix}_start"]
    if pile_ids is not None:
        out["volume_pile_particles"] = int(len(sets["_pile"]))
    return out


def judge(run_dir: Path, settle: float, kind: str) -> dict:
    s, fr = frames_2d(run_dir, settle)
    l0 = s["lattice"]["l0"]
    limit = 0.01 * math.sqrt(G * l0)
    first, last = fr[0], fr[-1]
    res = {"status": s["status"], "t_from": first[0], "t_to": last[0], "frames": len(fr),
           "creep_limit_m_s": limit, "l0": l0, "wall_time_s": s["wall_time"], "steps": s["steps"]}
    if kind == "water":
        rho = s["materials"][0]["parameters"]["density"]["value"]
        p99 = [float(np.percentile(np.linalg.norm(v, axis=1), 99)) for _, _, v, _, _, _ in fr]
        vmax = [float(np.linalg.norm(v, axis=1).max()) for _, _, v, _, _, _ in fr]
        noise = []
        for _, x, _, p, _, _ in fr:
            h = float(x[:, 1].max()) + 0.5 * l0
            inner = x[:, 1] < h - 3.0 * l0
            noise.append(float(np.std((p[inner] - rho * G * (h - x[inner, 1])) / (rho * G * h))))
        res.update(pressure_noise_max=max(noise), pressure_noise_mean=float(np.mean(noise)),
                   pressure_noise_limit=0.02)
        ids = first[4]
    else:  # the pile: the grains under the container at the start of the rest, tracked by id
        drop = s["parameters"]["drop_height"]["value"]
        half = s["parameters"]["tank_width"]["value"] / 2
        x0 = first[1]
        ids = first[4][x0[:, 1] < drop - 4 * l0]
        if len(ids) == 0:
            return {**res, "error": "no pile under the container at the start of the rest"}

        def pile(frame):
            sel = np.isin(frame[4], ids)
            return frame[1][sel], frame[2][sel]
        p99 = [float(np.percentile(np.linalg.norm(pile(f)[1], axis=1), 99)) for f in fr]
        vmax = [float(np.linalg.norm(pile(f)[1], axis=1).max()) for f in fr]
        m0 = repose(pile(first)[0], l0, 0.0, (-half, half))
        m1 = repose(pile(last)[0], l0, 0.0, (-half, half))
        h0 = np.array([np.nan if h is None else h for h in m0["profile_h"]])
        h1 = np.array([np.nan if h is None else h for h in m1["profile_h"]])
        both = np.isfinite(h0) & np.isfinite(h1)
        dh = np.abs(h1[both] - h0[both])
        res.update(profile_drift_rms_m=float(np.sqrt(np.mean(dh ** 2))) if dh.size else None,
                   profile_bins_moved=int(np.sum(dh > 0.5 * l0)), profile_bins=int(dh.size))
        res.update(profile_drift_m=profile_drift(np.where(np.isfinite(h1), h0, np.nan),
                                                 np.where(np.isfinite(h0), h1, np.nan)),
                   profile_drift_limit_m=0.5 * l0, angle_start_deg=m0["angle_mean_deg"],
                   angle_end_deg=m1["angle_mean_deg"], pile_grains=int(len(ids)))
    a = audit_run(run_dir)
    res.update(p99_speed_max=max(p99), p99_speed_start=p99[0], p99_speed_end=p99[-1],
               at_rest_at_start=bool(p99[0] < limit), speed_max=max(vmax),
               share_of_frames_at_rest=float(np.mean([p < limit for p in p99])),
               leaked=[f for f in a.failures if f["check"] == "leak"], audit_passed=a.passed,
               particles_start=int(len(first[4])), particles_end=int(len(last[4])),
               mass_error=float(len(last[4]) / len(first[4]) - 1.0),
               volume_drift_limit=0.01,
               **volume(s, first, last, None if kind == "water" else ids))
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rest", type=float, default=60.0, help="simulated seconds of rest")
    ap.add_argument("--out", default="benchmarks/results/long_rest")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cases", default="pile,pile_wide,pile_wide_contact,column,column_ds0")
    # the pile must be at rest when its rest begins: with the session-25 code the coarse dump's
    # pile is still settling at 4 s (99th-percentile speed 11.3 mm/s against the 3.1 mm/s bound,
    # 4.3 at 6 s) and first under the bound at 8 s; judged from 4 s its 60 s "rest" measured the
    # end of its settling (5.2 mm of profile change, most of it before 9 s)
    ap.add_argument("--settle-pile", type=float, default=10.0,
                    help="simulated seconds the cargo dump settles before its rest")
    ap.add_argument("--judge-only", action="store_true",
                    help="judge the case folders already under --out, run nothing")
    args = ap.parse_args(argv)
    wanted = set(args.cases.split(","))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    # the column starts from a lattice with no pressure: the start's pressure waves still move it
    # at 1 s (99th-percentile speed 3.24 mm/s in the frame at 1 s, against the 3.13 mm/s bound;
    # under 3 um/s at the end of the rest), so its rest is judged from 2 s
    settle_water, settle_pile = 2.0, args.settle_pile
    water = ["--set", "l0=0.01", "--set", f"settle_time={settle_water}",
             "--set", f"end_time={settle_water + args.rest}", "--set", "frame_dt=1", "--overwrite"]

    def column(name, extra):
        d = out / name
        rc = mps(["run", "hydrostatic", "--out", str(d), *water, *extra])
        return name, d, rc, settle_water, "water"

    def pile(name, extra):
        d = out / name
        rc = mps(["run", "cargo_dump", "--out", str(d), "--set", "material=grains_mu01",
                  "--set", "l0=0.01", "--set", f"end_time={settle_pile}", "--set", "frame_dt=1",
                  "--overwrite", *extra])
        if rc == 0:  # the rest, continued from the settled run's checkpoint
            rc = mps(["run", "--resume", str(d), "--set", f"end_time={settle_pile + args.rest}"])
        return name, d, rc, settle_pile, "pile"

    t0 = time.perf_counter()
    # the default opening (0.06 m, 6 l0 at this l0) chokes: the stream builds a heap of about 130
    # grains under the mouth, whose 99th-percentile speed is that of its one or two fastest
    # grains; through a 0.1 m opening most of the fill leaves and the pile is several times larger
    jobs = {"pile": (pile, "pile", []),
            "pile_wide": (pile, "pile_wide", ["--set", "opening_width=0.1"]),
            # the same pile with each grain's own half weight in its load (overburden=contact,
            # not Eq. 8 as written): a surface grain then has friction on its pairs (issue 3)
            "pile_wide_contact": (pile, "pile_wide_contact",
                                  ["--set", "opening_width=0.1", "--set", "overburden=contact"]),
            "column": (column, "column", []),
            "column_ds0": (column, "column_ds0", ["--set", "ds_distance=0"])}
    if args.judge_only:
        settles = {"pile": (settle_pile, "pile"), "pile_wide": (settle_pile, "pile"),
                   "pile_wide_contact": (settle_pile, "pile"),
                   "column": (settle_water, "water"),
                   "column_ds0": (settle_water, "water")}
        runs = []
        for name in jobs:
            d = out / name
            if name in wanted and (d / "summary.json").exists():
                status = json.loads((d / "summary.json").read_text())["status"]
                runs.append((name, d, 0 if status == "completed" else 1, *settles[name]))
    else:
        with ThreadPoolExecutor(args.jobs) as pool:
            futs = [pool.submit(*jobs[name]) for name in jobs if name in wanted]
            runs = [f.result() for f in futs]
    old = out / "long_rest.json"
    cases = json.loads(old.read_text())["cases"] if old.exists() else {}
    for name, d, rc, settle, kind in runs:
        cases[name] = {"exit_code": rc, **(judge(d, settle, kind) if (d / "summary.json").exists() else {})}
    print(f"{'case':<12} {'exit':>4} {'p99 m/s':>9} {'limit':>9} {'max m/s':>9} {'p-noise':>8} "
          f"{'drift mm':>8} {'leaked':>6} {'mass err':>9} {'volume':>8}")
    for name, c in cases.items():
        def num(key):  # a figure the case does not have (or stored as null): NaN
            v = c.get(key)
            return float("nan") if v is None else v
        print(f"{name:<12} {c['exit_code']:>4} {num('p99_speed_max'):9.2e} "
              f"{num('creep_limit_m_s'):9.2e} {num('speed_max'):9.2e} "
              f"{num('pressure_noise_max'):8.4f} "
              f"{1e3 * num('profile_drift_m'):8.2f} {len(c.get('leaked', [])):>6} "
              f"{num('mass_error'):9.2e} {num('volume_drift'):+8.4f}")
    report = {"machine": platform.platform(), "date": time.strftime("%Y-%m-%d %H:%M:%S"),
              "rest_s": args.rest, "wall_s": time.perf_counter() - t0, "cases": cases}
    (out / "long_rest.json").write_text(json.dumps(json_safe(report), indent=1, allow_nan=False))
    print(f"wrote {out / 'long_rest.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
