"""A material defined outside the package, registered through the entry-point group, runs
without touching the engine: it has a pair term (EXPLICIT) and an after-correction term (CORRECT)."""
import json
import textwrap

from ..conftest import run_mps

TOY = '''
"""A toy third-party material: a fluid with a pair drag towards its neighbours' mean velocity
and a CORRECT-stage velocity cap. Only the public engine API is used."""
import numpy as np
from numba import njit, prange

from multiphase_mps import MaterialModel, Parameter, Stage, Term, Form


@njit(cache=False, parallel=True)
def pair_relax(dest, v, start, nbr, w, rate, acc):
    for q in prange(dest.shape[0]):
        i = dest[q]
        s = 0.0
        for k in range(start[i], start[i + 1]):
            s += w[k]
        if s == 0.0:
            continue
        for k in range(start[i], start[i + 1]):
            j = nbr[k]
            for ax in range(v.shape[1]):
                acc[i, ax] += rate * w[k] / s * (v[j, ax] - v[i, ax])


@njit(cache=False, parallel=True)
def cap_speed(dest, v, vmax):
    for q in prange(dest.shape[0]):
        i = dest[q]
        s = 0.0
        for ax in range(v.shape[1]):
            s += v[i, ax] ** 2
        if s > vmax * vmax:
            f = vmax / np.sqrt(s)
            for ax in range(v.shape[1]):
                v[i, ax] *= f


class ToyFluid(MaterialModel):
    model = "toy_fluid"
    kind = "fluid"
    description = "toy plugin: neighbour velocity relaxation and a speed cap"
    parameters = (
        Parameter("density", 1000.0, "kg/m3", "density", lo=0.0, lo_open=True, hi=1e5),
        Parameter("relax_rate", 5.0, "1/s", "relaxation rate", lo=0.0, hi=1e4),
        Parameter("speed_cap", 10.0, "m/s", "largest speed", lo=0.0, lo_open=True, hi=1e3),
    )

    def terms(self, scene):
        def relax(ctx):
            nl = ctx.nbr
            pair_relax(ctx.indices(self.name), ctx.v, nl.start, nl.j, nl.w,
                       self.values["relax_rate"], ctx.acc)

        def cap(ctx):
            cap_speed(ctx.indices(self.name), ctx.v, self.values["speed_cap"])

        return [Term("toy.relax", Stage.EXPLICIT, self.name, relax, sources=(self.name,),
                     form=Form.PAIR, reads=("v",), writes=("acc",)),
                Term("toy.cap", Stage.CORRECT, self.name, cap, form=Form.SCENE,
                     reads=("v",), writes=("v",))]
'''


def test_third_party_material_runs_through_the_entry_point(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    (site / "toy_material.py").write_text(TOY)
    dist = site / "toy_material-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: toy-material\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[multiphase_mps.materials]\ntoy_fluid = toy_material:ToyFluid\n")
    mat = tmp_path / "toy.toml"
    mat.write_text(textwrap.dedent('''
        model = "toy_fluid"
        description = "a toy"
        [parameters]
        density = { value = 1000.0, unit = "kg/m3" }
        relax_rate = { value = 5.0, unit = "1/s" }
    '''))
    out = tmp_path / "run"
    r = run_mps(["run", "hydrostatic", "--out", str(out), "--set", f"material={mat}",
                 "--set", "l0=0.02", "--max-steps", "4", "--quiet"],
                env={"PYTHONPATH": str(site)})
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    calls = {t["key"]: (t["stage"], t["calls"]) for t in s["plan"]["terms"]}
    assert calls == {"toy.relax": ("EXPLICIT", 4), "toy.cap": ("CORRECT", 4)}
    assert s["materials"][0]["model"] == "toy_fluid"
    listing = run_mps(["list"], env={"PYTHONPATH": str(site)})
    assert "toy_fluid" in listing.stdout
