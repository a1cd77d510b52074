"""Solve benchmark case 5 and look at one muscle: the biarticular extensor E12.

Run from anywhere after `pip install "mskqp[plot]"`:

    python examples/one_muscle.py [OUT.png]

It prints where E12 is most active and how much of its force is passive, and saves
a figure of its activation and forces (default: e12.png).
"""

import sys

import numpy as np

import mskqp
from mskqp.report.plots import forces_figure

MUSCLE = "E12"

case = mskqp.load_case("case5")
result = mskqp.solve(case)  # every frame solved and certified
if not result.ok:
    sys.exit(f"{len(result.failures)} frames failed certification: {result.failures[0]}")

i = result.mtu_names.index(MUSCLE)
a, F_mt, F_pe = result.a[:, i], result.F_mt[:, i], result.F_pe[:, i]
k = int(np.argmax(a))
print(f"{MUSCLE}: peak activation {a[k]:.4f} at t = {result.t[k]:.2f} s, "
      f"MTU force there {F_mt[k]:.2f} N")
print(f"{MUSCLE}: largest passive force {F_pe.max():.3f} N "
      f"({100 * F_pe.max() / F_mt.max():.1f} % of its largest MTU force)")

out = sys.argv[1] if len(sys.argv) > 1 else "e12.png"
forces_figure(result, mtus=[MUSCLE]).savefig(out, dpi=120)
print(f"figure: {out}")
