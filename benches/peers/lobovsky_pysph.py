"""The README's dam break (Lobovsky et al. 2014, H = 0.3 m) as a PySPH 1.0b2
application, for the speed comparison in benches/RESULTS.md.

Tank [0, 1.61] x [0, 0.6] m (walls left, right and below, open above), water
column [0, 0.6] x [0, 0.3] m at rest, fluid on the (i + 1/2) dx lattice,
four layers of dynamic wall particles outside each wall. PySPH's own WCSPH
scheme as its dam_break_2d example sets it up (Tait, c0 = 10 sqrt(2 g H),
Monaghan viscosity, Wendland quintic, h = 1.3 dx, PEC integrator, adaptive
dt). Prints `BENCH fluid=.. walls=.. steps=.. t_end=.. setup_s=.. solve_s=..
particle_steps_per_s=..` at the end (solve_s excludes compiling the kernels).

    python lobovsky_pysph.py --dx 0.01 --tf 1.0 --openmp --disable-output
"""
import time

import numpy as np
from pysph.base.kernels import WendlandQuintic
from pysph.base.utils import get_particle_array
from pysph.solver.application import Application
from pysph.sph.integrator import PECIntegrator
from pysph.sph.scheme import WCSPHScheme

TANK = (1.61, 0.6)
COLUMN = (0.6, 0.3)
RHO0, G, GAMMA, HDX, LAYERS = 1000.0, 9.81, 7.0, 1.3, 4


class Lobovsky(Application):
    def add_user_options(self, group):
        group.add_argument("--dx", type=float, default=0.01, help="particle spacing (m)")

    def consume_user_options(self):
        self.dx = self.options.dx
        self.h = HDX * self.dx
        self.c0 = 10.0 * np.sqrt(2.0 * G * COLUMN[1])

    def create_scheme(self):
        return WCSPHScheme(["fluid"], ["walls"], dim=2, rho0=RHO0, c0=1.0, h0=1.0, hdx=HDX,
                           gy=-G, alpha=0.1, beta=0.0, gamma=GAMMA, hg_correction=True,
                           update_h=True)

    def configure_scheme(self):
        self.scheme.configure(h0=self.h, hdx=HDX, c0=self.c0)
        self.scheme.configure_solver(kernel=WendlandQuintic(dim=2), integrator_cls=PECIntegrator,
                                     tf=1.0, dt=0.125 * self.h / self.c0, adaptive_timestep=True,
                                     n_damp=50, pfreq=10**9)

    def create_particles(self):
        dx = self.dx
        cells = lambda lo, hi: (np.arange(lo, hi) + 0.5) * dx
        xf, yf = (a.ravel() for a in np.meshgrid(cells(0, round(COLUMN[0] / dx)),
                                                  cells(0, round(COLUMN[1] / dx))))
        nx, ny = round(TANK[0] / dx), round(TANK[1] / dx)
        floor = [a.ravel() for a in np.meshgrid(cells(-LAYERS, nx + LAYERS), cells(-LAYERS, 0))]
        left = [a.ravel() for a in np.meshgrid(cells(-LAYERS, 0), cells(0, ny))]
        right = [a.ravel() for a in np.meshgrid(cells(nx, nx + LAYERS), cells(0, ny))]
        xw = np.concatenate([floor[0], left[0], right[0]])
        yw = np.concatenate([floor[1], left[1], right[1]])
        # Hydrostatic start through the Tait law: the column and the walls under it.
        b = self.c0**2 * RHO0 / GAMMA
        p = lambda y: np.clip(RHO0 * G * (COLUMN[1] - y), 0.0, None)
        rho = lambda p: RHO0 * (1.0 + p / b) ** (1.0 / GAMMA)
        pw = np.where(xw < COLUMN[0], p(yw), 0.0)
        m = RHO0 * dx * dx
        fluid = get_particle_array(name="fluid", x=xf, y=yf, h=self.h, m=m, rho=rho(p(yf)), p=p(yf))
        walls = get_particle_array(name="walls", x=xw, y=yw, h=self.h, m=m, rho=rho(pw), p=pw)
        self.scheme.setup_properties([fluid, walls])
        fluid.rho[:], fluid.p[:] = rho(p(yf)), p(yf)
        walls.rho[:], walls.p[:] = rho(pw), pw
        self.counts = (len(xf), len(xw))
        return [fluid, walls]


if __name__ == "__main__":
    app = Lobovsky()
    t0 = time.time()
    app.setup()
    t1 = time.time()
    app.solve()
    t2 = time.time()
    s = app.solver
    total = sum(app.counts)
    print("BENCH fluid=%d walls=%d steps=%d t_end=%.4f setup_s=%.1f solve_s=%.2f "
          "particle_steps_per_s=%.4g" % (app.counts + (s.count, s.t, t1 - t0, t2 - t1,
                                                        total * s.count / (t2 - t1))))
