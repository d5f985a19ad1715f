"""The step/stop protocol of FTV's phases (pbrt-v4's SPPMIntegrator::Render: named phases, each
checking the progress reporter between bounded units of work).

A phase is a generator. It does its work in bounded units and, after each, yields either a Step
(its progress so far) or None (a stop check without new progress: the last Step is reported
again). The value it receives back from the yield is True when the render must stop; it then ends
the unit as the phase decides (keep it, or drop a unit that cannot be used part-way) and returns.
A phase that calls a library generator of the same protocol (ppm.HitPoints.pass_steps,
state.accumulate_steps) writes `value = yield from inner`: the inner's stop checks are the phase's.

`run_phase` is the one place that turns the yields into reporter calls: the reporter (Esc in
Blender, the viewport's restart, a cluster's cancel) is seen only there, and after a stop request
it is not called again, so nothing but the phase's wrap-up runs after the call that asked.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Generator, Optional


@dataclass(frozen=True)
class Step:
    """A phase's progress: frac of the phase done (0-1), step of steps (shown as "step/steps"),
    label (default: the phase's), result: a preview image (native.result.Result) or None."""
    frac: float = 0.0
    step: int = 0
    steps: int = 0
    label: Optional[str] = None
    result: Any = None


Steps = Generator[Optional[Step], bool, Any]


def run_phase(report: Callable[..., bool], stopped: Callable[[], bool], label: str, start: float, share: float,
              steps: Steps) -> Any:
    """Drive the phase `steps` to its end: each yield is reported as progress start + share · frac
    with the step's label (or `label`), and its answer (True: stop) is sent back. report(frac,
    label, step, steps, result=None) -> bool is the reporter; stopped() -> bool says whether a stop
    was already requested (then the reporter is not called again). Returns the phase's own return
    value."""
    last = Step()
    try:
        msg = next(steps)
        while True:
            if msg is not None:
                last = msg
            stop = True if stopped() else bool(report(start + share * last.frac, last.label or label, last.step,
                                                      last.steps, result=last.result))
            msg = steps.send(stop)
    except StopIteration as e:
        return e.value
