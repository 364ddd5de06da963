"""PhaseClock: every stretch is charged to one phase, and the phases add up to the elapsed time."""

import time

import pytest

from rmpl.timing import PhaseClock, format_timing


def _busy(seconds: float) -> None:
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        pass


def test_laps_add_up_to_the_elapsed_wall_time():
    t0 = time.perf_counter()
    clock = PhaseClock()
    time.sleep(0.05)
    clock.lap("wait")
    _busy(0.05)
    clock.lap("work")
    time.sleep(0.02)
    clock.lap("wait")
    elapsed = time.perf_counter() - t0
    total = sum(clock.wall.values())
    assert total == pytest.approx(elapsed, abs=2e-3)
    assert clock.wall["wait"] >= 0.07 and clock.wall["work"] >= 0.05
    # sleeping costs no CPU; a busy loop costs about its wall time
    assert clock.cpu["wait"] < 0.02
    assert clock.cpu["work"] >= 0.05


def test_restart_drops_the_stretch_and_totals_resume():
    clock = PhaseClock()
    time.sleep(0.03)
    clock.restart()  # not charged
    clock.lap("a")
    assert clock.wall["a"] < 0.01
    again = PhaseClock(clock.totals())
    time.sleep(0.02)
    again.lap("a")
    assert again.wall["a"] == pytest.approx(clock.wall["a"] + 0.02, abs=0.01)


def test_summary_shares_and_per_step_figures():
    clock = PhaseClock(
        {"env": {"wall_s": 3.0, "cpu_s": 2.0}, "update": {"wall_s": 1.0, "cpu_s": 1.0}}
    )
    s = clock.summary(steps=1000)
    assert list(s) == ["env", "update", "total"]  # largest first, then the total
    assert s["env"]["ms_per_step"] == pytest.approx(3.0) and s["env"]["share"] == pytest.approx(
        0.75
    )
    assert s["total"]["wall_s"] == pytest.approx(4.0) and s["total"]["cpu_s"] == pytest.approx(3.0)
    assert sum(v["share"] for k, v in s.items() if k != "total") == pytest.approx(1.0)
    text = format_timing(s)
    assert "env" in text and "75%" in text and "4.00" in text
