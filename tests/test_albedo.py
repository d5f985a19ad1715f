"""The Principled dielectric layer against Cycles, measured live with bpy (tests/bpy_scripts).

Cycles renders 4096 samples of 64 pixels per value; the pixel means' standard error is below
5e-4, so values are compared within 3e-3 at roughness 0.3 (the rule's own error is ~1e-3).
"""
import json
import os
import subprocess
import sys

import numpy as np

from native.albedo import dielectric_albedo_table, layer_albedo_table, lookup

HERE = os.path.dirname(os.path.abspath(__file__))
MUS = (0.15, 0.3, 0.5, 0.8)


def cycles_albedo(rough, *flags):
    """{μ: [specular albedo, diffuse loss]} measured by tests/bpy_scripts/principled_albedo.py."""
    out = subprocess.run([sys.executable, os.path.join(HERE, "bpy_scripts", "principled_albedo.py"), *flags,
                          str(rough), *map(str, MUS)], capture_output=True, text=True, timeout=600)
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("ALBEDO ")]
    assert line, out.stdout[-2000:] + out.stderr[-2000:]
    return {float(k): v for k, v in json.loads(line[0][len("ALBEDO "):]).items()}


def test_layer_albedo_multiscatter_matches_cycles():
    """With Multiscatter GGX (Blender's default) the layer's weight carries the energy
    compensation, E (1 + F_ms (1 − E)/E), and the diffuse loses A times that: at roughness 0.8 a
    fifth to two fifths less than with GGX. The ratio of the two losses is the compensation and
    must match Cycles' within 1 %; the losses themselves within 5e-3 (at this roughness Cycles'
    coarser table of A reads up to 4e-3 above ours at μ = 0.15: native/albedo.py)."""
    rough = 0.8
    cyc_ms, cyc = cycles_albedo(rough, "--multiscatter"), cycles_albedo(rough)
    ours_ms = lookup(layer_albedo_table(rough * rough, 1.5, True), np.array(MUS))
    ours = lookup(layer_albedo_table(rough * rough, 1.5, False), np.array(MUS))
    loss_ms, loss = np.array([cyc_ms[m][1] for m in MUS]), np.array([cyc[m][1] for m in MUS])
    np.testing.assert_allclose(ours_ms / ours, loss_ms / loss, rtol=0.01)
    np.testing.assert_allclose(ours_ms, loss_ms, atol=5e-3)
    assert np.all(ours - ours_ms > 0.015)


def test_layer_albedo_matches_cycles():
    rough = 0.3
    cyc = cycles_albedo(rough)
    ours = lookup(dielectric_albedo_table(rough * rough, 1.5), np.array(MUS))
    loss = np.array([cyc[m][1] for m in MUS])
    np.testing.assert_allclose(ours, loss, atol=3e-3)
    # Cycles' layering loss exceeds the lobe's own albedo at grazing angles (energy is lost):
    # modelling the diffuse weight as 1 − (lobe albedo) would be visibly wrong there.
    spec = np.array([cyc[m][0] for m in MUS])
    assert loss[0] - spec[0] > 0.02
