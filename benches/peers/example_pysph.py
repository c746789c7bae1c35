"""Times one of PySPH's example applications (setup, that is compiling, apart
from the solve) and prints its particle-steps/s:

    python example_pysph.py pysph.examples.dam_break_2d DamBreak2D --tf 0.3 --openmp --disable-output
"""
import importlib
import sys
import time

module, name, argv = sys.argv[1], sys.argv[2], sys.argv[3:]
app = getattr(importlib.import_module(module), name)()
t0 = time.time()
app.setup(argv=argv)
t1 = time.time()
app.solve()
t2 = time.time()
total = sum(pa.get_number_of_particles() for pa in app.particles)
steps = app.solver.count
print("BENCH example=%s particles=%d steps=%d t_end=%.4f setup_s=%.1f solve_s=%.2f "
      "particle_steps_per_s=%.4g" % (module, total, steps, app.solver.t, t1 - t0, t2 - t1,
                                     total * steps / (t2 - t1)))
