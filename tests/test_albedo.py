"""The Principled dielectric layer against Cycles, measured live with bpy (tests/bpy_scripts).

Cycles renders 4096 samples of 64 pixels per value; the pixel means' standard error is below
5e-4, so values are compared within 3e-3 (the rule's own error is ~1e-3).
"""
import json
import os
import subprocess
import sys

import numpy as np

from native.albedo import dielectric_albedo_table, lookup

HERE = os.path.dirname(os.path.abspath(__file__))
MUS = (0.15, 0.3, 0.5, 0.8)


def test_layer_albedo_matches_cycles():
    rough = 0.3
    out = subprocess.run([sys.executable, os.path.join(HERE, "bpy_scripts", "principled_albedo.py"), str(rough),
                          *map(str, MUS)], capture_output=True, text=True, timeout=600)
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("ALBEDO ")]
    assert line, out.stdout[-2000:] + out.stderr[-2000:]
    cyc = {float(k): v for k, v in json.loads(line[0][len("ALBEDO "):]).items()}
    ours = lookup(dielectric_albedo_table(rough * rough, 1.5), np.array(MUS))
    loss = np.array([cyc[m][1] for m in MUS])
    np.testing.assert_allclose(ours, loss, atol=3e-3)
    # Cycles' layering loss exceeds the lobe's own albedo at grazing angles (energy is lost):
    # modelling the diffuse weight as 1 − (lobe albedo) would be visibly wrong there.
    spec = np.array([cyc[m][0] for m in MUS])
    assert loss[0] - spec[0] > 0.02
