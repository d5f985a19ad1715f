"""The integrators by method name: one for every method of native.methods, and the per-sample
ones (all but FTV) also as progressive.Method records, which a cluster render splits."""
from __future__ import annotations

from .. import methods
from . import acp, comparisons_acp, comparisons_ftv, ftv, pt, warmup

PER_SAMPLE = {m.name: m for m in (pt.PT, acp.ACP, comparisons_acp.A1, comparisons_acp.A2, comparisons_acp.A3,
                                  comparisons_acp.B, comparisons_ftv.CEL, comparisons_ftv.IMAGE)}


FTV_WARM = ("path", "records", "ftv")          # the warm-up parts FTV's render runs (integrators/warmup.PARTS)


def _render_ftv(scene, settings, reporter):
    """FTV after the kernels' warm-up (compiled once per process; its time is reported)."""
    return ftv.render_ftv(scene, settings, reporter, warmup.ensure(reporter, FTV_WARM))


INTEGRATORS = {**{name: m.render for name, m in PER_SAMPLE.items()}, "FTV": _render_ftv}

assert set(INTEGRATORS) == set(methods.names()), "every described method has one integrator"


def per_sample(name):
    """The per-sample method called `name` (a progressive.Method), None for FTV or an unknown name."""
    return PER_SAMPLE.get(name)
