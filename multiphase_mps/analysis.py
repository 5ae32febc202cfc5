"""Analysis a user can call on a run: surge front, reference curves, hydrostatic pressure error.

All functions are vectorised NumPy over the particle arrays (no loops over particles).
"""
from __future__ import annotations

import csv
import importlib.resources
from dataclasses import dataclass, field

import numpy as np

from .operators import MATERIAL


# ---------------------------------------------------------------------------- surge front

def surge_front(x: np.ndarray, kind: np.ndarray, neighbor_count: np.ndarray, l0: float,
                n_interior: int, floor: float = 0.0, material_mask: np.ndarray | None = None) -> float:
    """Dam-break surge front (method.md section 5) [m].

    The largest x among material particles within 2 l0 of the floor that have at least half the
    interior neighbour count ``n_interior`` (so that spray and single droplets do not count).
    """
    sel = (kind == MATERIAL) & (x[:, -1] - floor < 2.0 * l0) & (neighbor_count >= 0.5 * n_interior)
    if material_mask is not None:
        sel &= material_mask
    return float(x[sel, 0].max()) if sel.any() else float("nan")


def reference_front(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(T, Z) of a cited reference curve: ``"ko_mps"``, ``"ko_experiment"`` or ``"martin_moyce"``."""
    files = {"ko_mps": ("koshizuka_oka_1996_front.csv", "mps"),
             "ko_experiment": ("koshizuka_oka_1996_front.csv", "experiment"),
             "martin_moyce": ("martin_moyce_1952_n2_2_front.csv", None)}
    fname, source = files[name]
    text = (importlib.resources.files("multiphase_mps") / "data" / fname).read_text()
    rows = [r for r in csv.DictReader(line for line in text.splitlines() if not line.startswith("#"))]
    if source is not None:
        rows = [r for r in rows if r["source"] == source]
    T = np.array([float(r["T"]) for r in rows])
    Z = np.array([float(r["Z"]) for r in rows])
    order = np.argsort(T)
    return T[order], Z[order]


def front_rms(T_sim: np.ndarray, Z_sim: np.ndarray, T_ref: np.ndarray, Z_ref: np.ndarray,
              T_max: float = 2.8) -> float:
    """RMS of Z_sim - Z_ref at the reference times T_ref <= T_max (simulation interpolated)."""
    ok = np.isfinite(Z_sim)
    T_sim, Z_sim = T_sim[ok], Z_sim[ok]
    sel = (T_ref <= T_max) & (T_ref <= T_sim.max())
    if not sel.any():
        return float("nan")
    z = np.interp(T_ref[sel], T_sim, Z_sim)
    return float(np.sqrt(np.mean((z - Z_ref[sel]) ** 2)))


# ---------------------------------------------------------------------------- hydrostatics

@dataclass
class PressureAverager:
    """Accumulates each particle's pressure and height over time, keyed by particle id.

    Used as a probe: ``fn(sim)`` adds a sample once ``time >= start`` and returns the largest
    material speed [m/s] so the probe's series records the settling.
    """

    start: float
    samples: int = 0
    p_sum: np.ndarray | None = None
    z_sum: np.ndarray | None = None
    counts: np.ndarray | None = None  # samples of each particle
    h_sum: float = 0.0
    l0: float = 0.0
    max_speed_after_start: float = 0.0
    _ids: np.ndarray | None = field(default=None, repr=False)
    _mat: np.ndarray | None = field(default=None, repr=False)

    def __call__(self, sim) -> float:
        a = sim.state.arrays
        rows = a["kind"] == MATERIAL
        v = a["v"][rows]
        speed = float(np.sqrt(np.max(np.einsum("ij,ij->i", v, v)))) if v.size else 0.0
        if sim.state.time + 1e-12 >= self.start:
            ids = a["id"][rows]
            order = np.argsort(ids)
            if self.p_sum is None:
                self._ids = ids[order]
                self._mat = a["mat"][rows][order].copy()
                self.p_sum = np.zeros(order.size)
                self.z_sum = np.zeros(order.size)
                self.counts = np.zeros(order.size)
                self.l0 = sim.l0
            # by id: a particle thrown out of the tank (Scene.escape_above) drops out of the sums
            ids = ids[order]
            pos = np.minimum(np.searchsorted(self._ids, ids), self._ids.size - 1)
            here = self._ids[pos] == ids
            z = a["x"][rows, -1][order]
            self.p_sum[pos[here]] += a["p"][rows][order][here]
            self.z_sum[pos[here]] += z[here]
            self.counts[pos[here]] += 1
            self.h_sum += float(z.max()) + 0.5 * sim.l0
            self.samples += 1
            self.max_speed_after_start = max(self.max_speed_after_start, speed)
        return speed

    def _means(self):
        """Time-mean pressure and height of each particle, and which were there every sample."""
        kept = self.counts == self.samples
        c = np.maximum(self.counts, 1)
        return self.p_sum / c, self.z_sum / c, kept

    def error(self, rho: float, g: float, floor: float = 0.0, skip_layers: int = 2) -> dict:
        """RMS of (p - rho g (h - z)) / (rho g h) below the top ``skip_layers`` layers."""
        if not self.samples:
            return {"samples": 0, "rms_relative": float("nan")}
        p, z, kept = self._means()
        h = self.h_sum / self.samples - floor
        depth = h - (z - floor)
        sel = kept & (depth > skip_layers * self.l0)
        ref = rho * g * depth[sel]
        err = (p[sel] - ref) / (rho * g * h)
        return {"samples": self.samples, "water_level": h + floor, "particles": int(sel.sum()),
                "rms_relative": float(np.sqrt(np.mean(err ** 2))),
                "max_relative": float(np.max(np.abs(err))),
                "bottom_pressure_reference": rho * g * h}

    def layered_error(self, layers: list[tuple[int, float]], g: float, floor: float = 0.0,
                      skip_layers: int = 2) -> dict:
        """Stacked fluids: RMS of (p - p_ref) / p_bottom with the piecewise hydrostatic p_ref.

        ``layers`` lists (material index, density [kg/m^3]) from the bottom up. Each layer's top is
        its highest time-averaged particle plus l0/2 (the last one's is the free surface h), and

        .. math::  p_{ref}(z) = \\sum_k \\rho_k g\\, \\mathrm{len}\\bigl([z, h] \\cap
                   [z_{k-1}, z_k]\\bigr)

        Particles within ``skip_layers`` l0 of the free surface are left out, as in
        :meth:`error`; per-layer RMS values are reported too.
        """
        if not self.samples:
            return {"samples": 0, "rms_relative": float("nan")}
        p, z, kept = self._means()
        tops, lo = [], floor
        for mat, _rho in layers:
            sel = kept & (self._mat == mat)
            top = float(z[sel].max()) + 0.5 * self.l0 if sel.any() else lo
            tops.append(max(top, lo))
            lo = tops[-1]
        h = tops[-1]
        bottoms = [floor] + tops[:-1]
        ref = np.zeros_like(p)
        for (_mat, rho), z_lo, z_hi in zip(layers, bottoms, tops):
            ref += rho * g * np.clip(z_hi - np.maximum(z, z_lo), 0.0, None)
        p_bottom = sum(rho * g * (z_hi - z_lo) for (_m, rho), z_lo, z_hi in zip(layers, bottoms, tops))
        sel = kept & ((h - z) > skip_layers * self.l0)
        err = (p - ref) / p_bottom
        per_layer = {}
        for k, (mat, rho) in enumerate(layers):
            s = sel & (self._mat == mat)
            # the layer's own scale: the pressure at its base (a light layer's error relative to
            # the bottom pressure would always look small)
            own = float(np.sum([r * g * (z_hi - z_lo) for (_m, r), z_lo, z_hi in
                                zip(layers[k:], bottoms[k:], tops[k:])]))
            per_layer[str(k)] = {
                "top": tops[k], "particles": int(s.sum()), "base_pressure_reference": own,
                "rms_relative": float(np.sqrt(np.mean(err[s] ** 2))) if s.any() else None,
                "rms_relative_to_own_base": float(np.sqrt(np.mean(((p - ref)[s] / own) ** 2)))
                if s.any() and own > 0 else None}
        return {"samples": self.samples, "surface_level": h, "interfaces": tops[:-1],
                "particles": int(sel.sum()), "rms_relative": float(np.sqrt(np.mean(err[sel] ** 2))),
                "max_relative": float(np.max(np.abs(err[sel]))), "bottom_pressure_reference": p_bottom,
                "layers": per_layer}
