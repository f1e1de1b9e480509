"""Writes ship_lapack.csv: the ship model's Jacobian at TIME = 0 (from stockflow) and its
eigenvalues computed by LAPACK's dgeev through numpy, for tests/integration/analysis.rs.

Run from the repository root (needs numpy):
    cargo run --release -- linearize models/ship_autopilot.lst --format json | python3 tests/golden/lapack_eigenvalues.py
"""
import json
import sys

import numpy

linear = json.load(sys.stdin)
jacobian = numpy.array(linear["jacobian"], dtype=float)
eigenvalues = numpy.linalg.eigvals(jacobian)  # LAPACK dgeev
with open("tests/golden/ship_lapack.csv", "w") as out:
    out.write("# The ship model's Jacobian at TIME = 0 and its eigenvalues from LAPACK dgeev (numpy %s).\n" % numpy.__version__)
    out.write("# regenerate: see tests/golden/lapack_eigenvalues.py\n")
    for row in jacobian:
        out.write("J," + ",".join(repr(float(x)) for x in row) + "\n")
    for z in sorted(eigenvalues, key=lambda z: (-abs(z), -z.imag)):
        out.write("E,%r,%r\n" % (float(z.real), float(z.imag)))
