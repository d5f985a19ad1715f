"""The kernel warm-up (native/integrators/warmup.py) compiles everything a render of each method
runs: after warmup.ensure(the method's parts), rendering that method compiles or loads no further
numba kernel, so no render compiles outside its "Compiling" phase."""
from __future__ import annotations

import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# A fresh process per method (what another process or method compiled does not count): its parts
# warm, then a render; numba dispatchers' overloads (compiled or loaded from the cache) are
# counted before and after the render.
SCRIPT = r'''
import json, sys
from numba.core.registry import CPUDispatcher
from native import render, Settings
from native.integrators import registry, warmup
from tests.test_bad_input_core import FAST, small_scene

def overloads():
    """{kernel's module.name: its signatures so far} of every numba dispatcher under native."""
    out = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith("native.") and mod is not None:
            for v in vars(mod).values():
                if isinstance(v, CPUDispatcher):
                    out[f"{v.py_func.__module__}.{v.py_func.__qualname__}"] = [str(t) for t in v.overloads]
    return out

method = sys.argv[1]
m = registry.per_sample(method)
warmup.ensure(None, m.warm if m is not None else registry.FTV_WARM)
before = overloads()
render(small_scene(res=4), Settings(method=method, **FAST))
after = overloads()
print(json.dumps({k: sorted(set(sig) - set(before.get(k, ()))) for k, sig in after.items()
                  if set(sig) - set(before.get(k, ()))}))
'''


def test_each_methods_render_compiles_nothing_after_its_warm_up():
    from native.methods import names
    left = {}
    for method in names():
        proc = subprocess.run([sys.executable, "-c", SCRIPT, method], cwd=ROOT, capture_output=True, text=True,
                              timeout=1800)
        assert proc.returncode == 0, (method, proc.stderr[-3000:])
        left[method] = json.loads(proc.stdout.strip().splitlines()[-1])
    assert not any(left.values()), {k: v for k, v in left.items() if v}
