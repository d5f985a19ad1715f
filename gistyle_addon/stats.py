"""The render's stats line, in the form Cycles gives it and render farm managers read.

Blender prints an engine's stats during a background render as

    Fra:12 Mem:11.12M (Peak 11.12M) | Time:00:03.20 | <info>

where <info> is what the engine passes to RenderEngine.update_stats (its second argument). For
Cycles it reads `Remaining:00:05.11 | Mem:… | Scene, ViewLayer | Sample 12/64`; ours reads

    Remaining:00:05.11 | Scene, ViewLayer | Path tracing | Sample 12/64     (PT, ACP, A1–A3, B, CEL, IMAGE)
    Remaining:00:41.00 | Scene, ViewLayer | FTV | Photon pass 12/100       (FTV: its phase and pass)
    Remaining:00:02.00 | Scene, ViewLayer | Path tracing | Tile 3/16       (a frame over a cluster)

Deadline's Blender plugin takes a frame's progress from `Sample N/M` and `Tile N/M` anywhere in a
line, Flamenco only counts frames (docs/farms.md). `Sample N/M` is the last sample index of the
progressive pass under way, as Cycles counts; `Tile N/M` the tiles merged so far.
"""
from __future__ import annotations


def timecode(seconds: float) -> str:
    """Blender's time stamp: MM:SS.cc, or HH:MM:SS.cc from an hour on."""
    cs = int(round(max(0.0, seconds) * 100))
    h, rest = divmod(cs, 360000)
    m, rest = divmod(rest, 6000)
    s, c = divmod(rest, 100)
    return (f"{h:02d}:" if h else "") + f"{m:02d}:{s:02d}.{c:02d}"


def progress_info(p, settings, where: str, cluster: bool = False) -> str:
    """The <info> part of the stats line for native.Progress `p` of a render with `settings`;
    where: "Scene, ViewLayer"; cluster: the render's tiles are spread over a cluster."""
    parts = []
    if 0.02 <= p.fraction < 1.0 and p.elapsed > 0.0:
        parts.append("Remaining:" + timecode(p.elapsed * (1.0 - p.fraction) / p.fraction))
    parts.append(where)
    parts.append(_phase(p, settings, cluster))
    return " | ".join(parts)


def _phase(p, settings, cluster: bool) -> str:
    if not p.steps or p.phase == "Compiling":
        return p.phase
    if settings.method == "FTV":
        return f"FTV | {p.phase} {p.step}/{p.steps}"
    if cluster:
        return f"{p.phase} | Tile {p.step}/{p.steps}"
    from native.integrators.progressive import pass_schedule
    schedule = pass_schedule(settings.samples, settings.passes)
    if p.steps == len(schedule) and 1 <= p.step <= p.steps:
        return f"{p.phase} | Sample {schedule[p.step - 1][1]}/{settings.samples}"
    return f"{p.phase} {p.step}/{p.steps}"


def done_info(method: str, samples: int, seconds: float, stopped: bool, where: str) -> str:
    """The last stats line of a render."""
    what = f"{samples} spp" if method != "FTV" else "FTV"
    return f"{'Stopped' if stopped else 'Finished'} | {where} | {method} | {what} | {seconds:.1f} s"
