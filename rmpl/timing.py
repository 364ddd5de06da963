"""Where a training run's time goes: wall-clock and CPU seconds per phase of the loop.

:class:`PhaseClock` charges each stretch of the loop to a named phase with ``lap(phase)``: the
time since the previous ``lap`` (or since the clock started) goes to ``phase``. Every stretch
is charged to exactly one phase, so the phases add up to the elapsed time::

    wall_total = sum_p wall_p          cpu_total = sum_p cpu_p

``cpu`` is this thread's CPU time (``time.thread_time``): on a shared machine ``wall - cpu`` is
the time the run waited for a core. ``rmpl.train`` uses the phases ``demos`` (demonstrations,
DAgger rounds and behaviour cloning), ``reset``, ``label`` (the demonstrator's online labels),
``act`` (exploration policy and the logged Q value), ``env`` (``env.step``: RMPflow, physics,
rendering and the encoder), ``store`` (n-step bookkeeping and replay writes), ``update`` (TD3
updates), ``books`` (episode records and logs), ``eval`` (periodic evaluations) and
``checkpoint``. The totals are checkpointed, so a resumed run reports the whole run; they are
logged as ``perf/time_<phase>_s`` and written into the run's ``finished`` file, with
:func:`host` (the CPU it ran on), from which ``rmpl.report results`` states each row's compute.
"""

from __future__ import annotations

import os
import platform
import time
from pathlib import Path

__all__ = ["PhaseClock", "format_timing", "host"]


def host(cpuinfo: Path = Path("/proc/cpuinfo")) -> dict:
    """The machine a run ran on: ``{"cpu": model name, "logical_cpus": n}`` (the model from
    ``/proc/cpuinfo``, else :func:`platform.processor`, else the architecture)."""
    model = ""
    try:
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": model or platform.processor() or platform.machine(),
        "logical_cpus": os.cpu_count(),
    }


class PhaseClock:
    """Accumulates (wall, CPU) seconds per phase; ``lap(phase)`` charges the time since the last lap."""

    def __init__(self, totals: dict[str, dict[str, float]] | None = None) -> None:
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        for phase, t in (totals or {}).items():
            self.wall[phase] = float(t["wall_s"])
            self.cpu[phase] = float(t["cpu_s"])
        self.restart()

    def restart(self) -> None:
        """Start the next stretch now (what happened since the last lap is not charged)."""
        self._w, self._c = time.perf_counter(), time.thread_time()

    def lap(self, phase: str) -> None:
        w, c = time.perf_counter(), time.thread_time()
        self.wall[phase] = self.wall.get(phase, 0.0) + (w - self._w)
        self.cpu[phase] = self.cpu.get(phase, 0.0) + (c - self._c)
        self._w, self._c = w, c

    def totals(self) -> dict[str, dict[str, float]]:
        """``{phase: {"wall_s", "cpu_s"}}`` (what the checkpoint stores)."""
        return {p: {"wall_s": self.wall[p], "cpu_s": self.cpu[p]} for p in self.wall}

    def summary(self, steps: int) -> dict[str, dict[str, float]]:
        """Totals plus ``ms_per_step`` (wall ms per env step of the run) and ``share`` of the wall
        time, and a ``total`` row."""
        wall = sum(self.wall.values())
        out = {}
        for p in sorted(self.wall, key=self.wall.get, reverse=True):
            out[p] = {
                "wall_s": self.wall[p],
                "cpu_s": self.cpu[p],
                "ms_per_step": 1000.0 * self.wall[p] / max(steps, 1),
                "share": self.wall[p] / wall if wall > 0 else 0.0,
            }
        out["total"] = {
            "wall_s": wall,
            "cpu_s": sum(self.cpu.values()),
            "ms_per_step": 1000.0 * wall / max(steps, 1),
            "share": 1.0,
        }
        return out


def format_timing(summary: dict[str, dict[str, float]]) -> str:
    """A small table of :meth:`PhaseClock.summary`."""
    rows = [f"{'phase':<11}{'wall s':>9}{'cpu s':>9}{'ms/step':>9}{'share':>7}"]
    for p, t in summary.items():
        rows.append(
            f"{p:<11}{t['wall_s']:>9.1f}{t['cpu_s']:>9.1f}{t['ms_per_step']:>9.2f}"
            f"{t['share']:>7.0%}"
        )
    return "\n".join(rows)
