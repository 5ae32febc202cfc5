"""Child of ``benchmarks/pysph_peer.py``: one run of PySPH's own 2D dam break, its front recorded.

    PYTHON benchmarks/_pysph_run.py OUT.json --dx 0.02 --tf 0.68 --openmp -d DIR [PySPH options]

Runs inside whatever environment has PySPH (it imports only PySPH and numpy). The case is
``pysph.examples.dam_break_2d`` (column 1 m wide x 2 m high in a 4 m tank, WCSPH by default) with
the smoothing length and the particle mass set from ``--dx``: in PySPH 1.0b2 the example keeps
those of its default dx = 0.03 whatever ``--dx`` says, so the option alone does not refine the
case. After every step the surge front is taken as in ``multiphase_mps.analysis.surge_front``:
the largest x among fluid particles within 2 dx of the floor's first fluid row that have at
least half the interior neighbour count (fluid and wall particles within 2.1 dx), so spray
does not count. Writes
``{"dx", "particles", "steps", "wall_time_s" (first step to last, compilation and the front's
own cost excluded),
"t", "x_front", "x_wall", "width"}``.
"""
import json
import sys
import time

import numpy as np
from pysph.examples import dam_break_2d as db

#: neighbours of a square-lattice particle within 2.1 dx, itself excluded (as our n_interior)
INTERIOR_COUNT = sum(1 for i in range(-2, 3) for j in range(-2, 3) if 0 < i * i + j * j < 2.1 ** 2)


class RefinedDamBreak(db.DamBreak2D):
    """The example with h = hdx dx and m = rho dx^2 taken from ``--dx``."""

    def create_particles(self):
        arrays = super().create_particles()
        for pa in arrays:
            pa.h[:] = self.h
            pa.m[:] = self.dx ** 2 * db.ro
        fluid = arrays[0]
        self.x_wall = float(fluid.x.min()) - 0.5 * self.dx  # the wall face, half a spacing out
        self.width = db.fluid_column_width
        self.y_floor_row = float(fluid.y.min())
        self.record = {"t": [], "x_front": []}
        self.wall_start = None
        self.steps = 0
        self.probe_s = 0.0
        return arrays

    def _front(self) -> float:
        fluid = self.particles[0]
        x, y = np.asarray(fluid.x), np.asarray(fluid.y)
        ax = np.concatenate([np.asarray(pa.x) for pa in self.particles])  # fluid and walls
        ay = np.concatenate([np.asarray(pa.y) for pa in self.particles])
        low = np.flatnonzero(y - self.y_floor_row < 2.0 * self.dx)
        if low.size == 0:
            return float("nan")
        reach2 = (2.1 * self.dx) ** 2
        counts = np.empty(low.size)
        for k in range(0, low.size, 256):  # brute force in blocks of rows near the floor
            rows = low[k:k + 256]
            d2 = (x[rows, None] - ax[None, :]) ** 2 + (y[rows, None] - ay[None, :]) ** 2
            counts[k:k + 256] = np.count_nonzero(d2 < reach2, axis=1) - 1
        keep = low[counts >= 0.5 * INTERIOR_COUNT]
        return float(x[keep].max()) if keep.size else float("nan")

    def post_step(self, solver):
        if self.wall_start is None:
            self.wall_start = time.perf_counter()
        self.steps += 1
        self.wall_end = time.perf_counter()
        if self.steps % 10 == 1:
            t0 = time.perf_counter()
            self.record["t"].append(float(solver.t))
            self.record["x_front"].append(self._front())
            self.probe_s += time.perf_counter() - t0  # the front is ours: not PySPH's time


def main() -> int:
    out = sys.argv.pop(1)  # before the Application reads the command line
    app = RefinedDamBreak()
    app.run()
    app.record["t"].append(float(app.solver.t))
    app.record["x_front"].append(app._front())
    result = {"dx": app.dx, "particles": int(sum(pa.get_number_of_particles() for pa in app.particles)),
              "steps": app.steps, "wall_time_s": app.wall_end - app.wall_start - app.probe_s,
              "x_wall": app.x_wall, "width": app.width, **app.record}
    with open(out, "w") as f:
        json.dump(result, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
