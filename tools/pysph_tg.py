#!/usr/bin/env python3
"""Run PySPH 1.0b2's Taylor–Green example in this process and report its throughput.

Usage (inside the PySPH venv; tools/pysph_compare.sh calls it):
    python pysph_tg.py [--tag NAME] -- EXAMPLE_ARGS...
e.g.
    python pysph_tg.py --tag isph -- --scheme isph --shift-freq 1 --timestep 5e-3 --nx 50 --tf 0.5 -d OUT

EXAMPLE_ARGS go to pysph.examples.taylor_green unchanged. No post-processing is done.
Before the example is imported, pysph.base.reduce_array.parallel_reduce_array is rebound to
dummy_reduce_array: in 1.0b2 the pure-Python py_initialize of wc/shift.py (used by the ISPH
case) calls the MPI version, which imports mpi4py and fails in a serial run. In serial the
dummy version is exact (the array is already the global one).

At the end it reads PySPH's own log (OUT/taylor_green.log): the "Run took: S secs" line (the
time-stepping loop only) and the last "Writing output at time T, iteration N" line (the step
count; the solver always writes a final output), cross-checks them against the solver's
counter and the .info file, counts the real particles (periodic ghosts excluded), and prints
    PYSPH_RESULT NAME PARTICLES STEPS RUN_TOOK_S
"""
import json
import os
import re
import sys


def fail(msg):
    sys.exit("pysph_tg: " + msg)


def main(argv):
    tag = "taylor_green"
    if argv[:1] == ["--tag"]:
        if len(argv) < 2:
            fail("--tag needs a name")
        tag, argv = argv[1], argv[2:]
    if argv[:1] != ["--"]:
        fail("usage: pysph_tg.py [--tag NAME] -- EXAMPLE_ARGS...")
    example_args = argv[1:]

    import pysph.base.reduce_array as reduce_array

    reduce_array.parallel_reduce_array = reduce_array.dummy_reduce_array
    import pysph.sph.wc.shift as shift  # imported the name before we could rebind it

    shift.parallel_reduce_array = reduce_array.dummy_reduce_array
    from pysph.examples.taylor_green import TaylorGreen

    app = TaylorGreen(fname="taylor_green")
    app.run(example_args)

    log = os.path.join(app.output_dir, app.fname + ".log")
    try:
        with open(log) as f:
            text = f.read()
    except OSError as e:
        fail(f"cannot read PySPH's log {log}: {e}")
    took = re.findall(r"Run took: ([0-9.eE+-]+) secs", text)
    iters = re.findall(r"Writing output at time [^,]+, iteration (\d+)", text)
    if not took:
        fail(f"no 'Run took' line in {log}")
    if not iters:
        fail(f"no 'Writing output ... iteration N' line in {log} (was --disable-output given?)")
    run_took, steps = float(took[-1]), int(iters[-1])

    if steps != app.solver.count:
        fail(f"log says {steps} steps, the solver counted {app.solver.count}")
    with open(app.info_filename) as f:
        cpu_time = json.load(f).get("cpu_time")
    if cpu_time is None or abs(cpu_time - run_took) > 1e-3 * max(run_took, 1.0):
        fail(f"'Run took' {run_took} s disagrees with cpu_time {cpu_time} in {app.info_filename}")
    particles = sum(pa.get_number_of_particles(real=True) for pa in app.particles)

    print(f"pysph_tg: {tag}: {particles} particles, {steps} steps to t = {app.solver.t:.6g}, "
          f"kernel {type(app.solver.kernel).__name__}, stepping loop {run_took:.3f} s, "
          f"{particles * steps / run_took:.4g} particle-steps/s")
    print(f"PYSPH_RESULT {tag} {particles} {steps} {run_took:.6f}")


if __name__ == "__main__":
    main(sys.argv[1:])
