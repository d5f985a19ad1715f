"""The step/stop protocol of FTV's phases (pbrt-v4's SPPMIntegrator::Render: named phases, each
checking the progress reporter between bounded units of work).

A phase is a generator. It does its work in bounded units and, after each, yields either a Step
(its progress so far) or None (a stop check without new progress: the last Step is reported
again, without its preview). The value it receives back from the yield is True when the render must stop; it then ends
the unit as the phase decides (keep it, or drop a unit that cannot be used part-way) and returns.
A phase that calls a library generator of the same protocol (ppm.HitPoints.pass_steps,
state.accumulate_steps) writes `value = yield from inner`: the inner's stop checks are the phase's.

`Runner` is the one place that turns the yields into reporter calls: the reporter (Esc in
Blender, the viewport's restart, a cluster's cancel) is seen only there, and after a stop request
it is not called again, so nothing but the phase's wrap-up runs after the call that asked. Code
inside a unit that cannot yield (the path driver's per-bounce hooks) calls `Runner.poll`, and
drops its unit when told to stop.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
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


class Runner:
    """Drives phases: the one place that turns their yields (and polls) into reporter calls.

    report(frac, label, step, steps, result=None) -> bool is the reporter; stopped() -> bool says
    whether a stop was already requested (then the reporter is not called again)."""

    def __init__(self, report: Callable[..., bool], stopped: Callable[[], bool]):
        self.report, self.stopped = report, stopped
        self._label, self._start, self._share, self._last = "", 0.0, 0.0, Step()

    def _ask(self) -> bool:
        if self.stopped():
            return True
        s = self._last
        return bool(self.report(self._start + self._share * s.frac, s.label or self._label, s.step, s.steps,
                                result=s.result))

    def poll(self) -> bool:
        """A stop check from inside a unit of work that cannot yield (a hook of the path driver):
        the running phase's last progress is reported again. True: the render must stop (the
        caller drops the unit)."""
        self._last = replace(self._last, result=None)
        return self._ask()

    def run(self, label: str, start: float, share: float, steps: Steps) -> Any:
        """Drive the phase `steps` to its end: each yield is reported as progress start + share ·
        frac with the step's label (or `label`), and its answer (True: stop) is sent back.
        Returns the phase's own return value."""
        self._label, self._start, self._share, self._last = label, start, share, Step()
        try:
            msg = next(steps)
            while True:
                self._last = msg if msg is not None else replace(self._last, result=None)
                msg = steps.send(self._ask())
        except StopIteration as e:
            return e.value


def to_end(steps: Steps) -> Any:
    """Run a phase (or a part of one) to its end without stop requests; returns its value."""
    try:
        next(steps)
        while True:
            steps.send(False)
    except StopIteration as e:
        return e.value
