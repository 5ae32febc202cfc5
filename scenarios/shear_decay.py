"""Shear decay between two plates: the viscosity term against the unsteady Couette (Stokes) solution.

method.md section 5 asks for a Poiseuille or Couette profile for viscosity. The engine has no
periodic boundary, so the check is the transient one that needs none: a slab of liquid between
a floor and a lid (two no-slip plates ``channel_height`` apart), without gravity, starts with the
zero-net-flux shear profile

.. math::  u_x(z, 0) = U \\sin\\left(\\frac{2 \\pi (z - z_0)}{H_e}\\right),

and, away from the slab's two free ends, decays as the exact solution of the unsteady Stokes
equation ``du/dt = nu d2u/dz2`` with no pressure gradient,

.. math::  u_x(z, t) = u_x(z, 0)\\, e^{-\\nu k^2 t}, \\qquad k = 2 \\pi / H_e.

The no-slip planes are those of the first wall-particle layers (the wall particles carry zero
velocity in the viscosity term), l0/2 outside each plate's face, so ``z0 = -l0/2`` and
``H_e = channel_height + l0``. The profile's net flux is zero, so the slab's ends (free
surfaces, which anchor the pressure) only shear a little: U t is under l0 over the run.

Metrics: the amplitude of the profile in the middle of the slab (farther than
``channel_height`` from either end) against time, the fitted decay rate against ``nu k^2``, and
how well the final profile keeps the sine's shape (correlation).

Reference: the analytic decay; the Laplacian model of viscosity (Koshizuka & Oka 1996), whose
error on a sine of 10 to 20 spacings per wavelength is of order (k l0)^2 / 12.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from multiphase_mps import InputError, ParticleBlock, Probe, RunParams, Scene, WallBlock, param
from multiphase_mps.geometry import block, jitter, plate
from multiphase_mps.operators import MATERIAL

from mps_scenarios.common import material, require_resolution, script_main

NAME = "shear_decay"
DESCRIPTION = "a shear profile between two plates decays by viscosity, against the Stokes solution"


@dataclass(frozen=True)
class Params(RunParams):
    l0: float = param(0.005, "m", "initial particle spacing", lo=0.0, lo_open=True, hi=1.0)
    end_time: float = param(0.4, "s", "simulated time", lo=0.0, lo_open=True, hi=1e5)
    frame_dt: float = param(0.05, "s", "interval between output frames", lo=0.0, lo_open=True, hi=1e5)
    channel_height: float = param(0.1, "m", "distance H between the floor and the lid", lo=0.0,
                                  lo_open=True, hi=10.0)
    slab_length: float = param(0.5, "m", "length of the liquid slab between the plates", lo=0.0,
                               lo_open=True, hi=100.0)
    amplitude: float = param(0.01, "m/s", "amplitude U of the initial shear profile", lo=0.0,
                             lo_open=True, hi=10.0)
    material: str = param("water", "", "the liquid (a fluid from `mps list`)")
    nu: float = param(1e-3, "m2/s", "kinematic viscosity of the liquid (overrides the material's)",
                      lo=0.0, lo_open=True, hi=10.0)

    def __post_init__(self):
        super().__post_init__()
        if self.slab_length < 3 * self.channel_height:
            raise InputError("slab_length", f"got {self.slab_length:g} m: allowed [{3 * self.channel_height:g}, "
                             f"100] m (three channel heights, so that the middle is clear of the ends)")


def decay_rate(p: Params) -> float:
    """nu k^2 [1/s], k = 2 pi / (H + l0) (module docstring)."""
    return p.nu * (2.0 * math.pi / (p.channel_height + p.l0)) ** 2


def shape(z: np.ndarray, p: Params) -> np.ndarray:
    return np.sin(2.0 * math.pi * (z + 0.5 * p.l0) / (p.channel_height + p.l0))


class ProfileAmplitude:
    """Probe: least-squares amplitude of u_x against the sine profile over the slab's middle."""

    def __init__(self, p: Params):
        self.p = p

    def middle(self, x: np.ndarray) -> np.ndarray:
        return np.abs(x[:, 0]) < 0.5 * self.p.slab_length - self.p.channel_height

    def __call__(self, sim) -> float:
        a = sim.state.arrays
        rows = a["kind"] == MATERIAL
        x, v = a["x"][rows], a["v"][rows]
        m = self.middle(x)
        s = shape(x[m, -1], self.p)
        return float(np.dot(v[m, 0], s) / np.dot(s, s))


def build_scene(p: Params) -> Scene:
    require_resolution(p.l0, p.channel_height, "channel", minimum=10)
    dim, H, L, l0 = p.dim, p.channel_height, p.slab_length, p.l0
    fluid = material(p.material, {"kinematic_viscosity": p.nu})
    if fluid.kind != "fluid":
        raise InputError("material", f"got {p.material!r}, a {fluid.kind}: allowed a fluid (e.g. water)")
    depth = [(0.0, 0.1)] if dim == 3 else []
    lo = np.array([-0.5 * L] + [a for a, _ in depth] + [0.0])
    hi = np.array([0.5 * L] + [b for _, b in depth] + [H])
    x = jitter(block(lo, hi, l0), p.jitter * l0, p.seed)
    v = np.zeros_like(x)
    v[:, 0] = p.amplitude * shape(x[:, -1], p)
    # the plates reach a channel height past the slab's ends, which stay clear of their edges
    p_lo = lo[:-1] - H
    p_hi = hi[:-1] + H
    walls = []
    for name, face, direction in (("floor", 0.0, -1), ("lid", H, +1)):
        xw, kw, box = plate(dim - 1, face, direction, np.append(p_lo, 0.0), np.append(p_hi, 0.0), l0)
        walls.append(WallBlock(name, xw, kw, solids=[box]))
    reach = np.append(p_hi + 4 * l0, H + 4 * l0)
    probe = ProfileAmplitude(p)
    return Scene(
        name=NAME, dim=dim, l0=l0, materials=[fluid],
        blocks=[ParticleBlock(fluid.name, x, "slab", v=v)], walls=walls,
        domain=(np.append(p_lo - 4 * l0, -4 * l0), reach),
        velocity_scale=p.amplitude,
        velocity_scale_basis=f"the initial shear amplitude U = {p.amplitude:g} m/s",
        gravity=0.0, probes=[Probe("amplitude", probe, every=0.0)],
        info={"probe": probe},
    )


def postprocess(result) -> dict:
    sim, p = result.sim, result.params
    t, amp = (np.asarray(a, float) for a in result.probes.get("amplitude", ([], [])))
    rate = decay_rate(p)
    out = {"decay_rate_analytic": rate, "amplitude_history": {"t": t.tolist(), "amplitude": amp.tolist()}}
    ok = (t > 0) & (amp > 0)
    if ok.sum() >= 3:
        slope = float(np.polyfit(t[ok], np.log(amp[ok] / p.amplitude), 1)[0])
        out["decay_rate_measured"] = -slope
        out["decay_rate_relative_error"] = (-slope - rate) / rate
        out["amplitude_final_relative"] = float(amp[-1] / (p.amplitude * math.exp(-rate * t[-1])))
    a = sim.state.arrays
    rows = a["kind"] == MATERIAL
    x, v = a["x"][rows], a["v"][rows]
    m = sim.scene.info["probe"].middle(x)
    s = shape(x[m, -1], p)
    out["profile_correlation"] = float(np.corrcoef(v[m, 0], s)[0, 1])
    out["max_vertical_speed_ratio"] = float(np.abs(v[m, -1]).max() / p.amplitude)
    return out


if __name__ == "__main__":
    script_main(NAME)
