import numpy as np
import pytest

from wmr_dualloop.core.command_schedule import PLAN, STOP, CommandSchedule, ScheduleConfig
from wmr_dualloop.core.link import Link, LinkConfig

PLAN_ROWS = np.array([[0.5, 0.1], [0.6, 0.2], [0.7, 0.3]])
OFFSETS = np.array([0.0, 0.2, 0.4])


def targets(schedule, times):
    return [(t, schedule.update(t)) for t in times]


def test_follows_the_plan_in_time_then_stops_after_the_timeout():
    schedule = CommandSchedule(ScheduleConfig(command_timeout=0.5))
    schedule.offer(1.0, PLAN_ROWS, OFFSETS)
    seen = {t: target for t, target in targets(schedule, np.arange(1.0, 2.5, 0.01).round(2))
            if target is not None}
    assert sorted(seen) == [1.0, 1.2, 1.4, 1.91]
    np.testing.assert_allclose(seen[1.2].value, [0.6, 0.2])
    assert seen[1.4].source == PLAN and seen[1.91].source == STOP
    np.testing.assert_allclose(seen[1.91].value, 0.0)
    assert seen[1.91].ramp == pytest.approx(max(0.7 / 0.5, 0.3 / 1.0))


def test_without_follow_plan_only_the_first_row_is_used():
    schedule = CommandSchedule(ScheduleConfig(follow_plan=False, command_timeout=0.5))
    schedule.offer(0.0, PLAN_ROWS, OFFSETS)
    seen = [(t, x) for t, x in targets(schedule, np.arange(0.0, 1.0, 0.01).round(2)) if x]
    assert [t for t, _ in seen] == [0.0, 0.51]
    np.testing.assert_allclose(seen[0][1].value, PLAN_ROWS[0])


def test_older_plans_are_ignored_and_a_new_one_resumes_after_a_stop():
    schedule = CommandSchedule(ScheduleConfig(command_timeout=0.5))
    assert schedule.offer(2.0, PLAN_ROWS, OFFSETS)
    assert not schedule.offer(1.8, PLAN_ROWS * 2, OFFSETS)
    assert not schedule.offer(2.0, PLAN_ROWS * 2, OFFSETS)
    assert schedule.rejected == 2
    schedule.update(2.0)
    assert schedule.update(3.5).source == STOP
    assert schedule.update(3.6) is None
    schedule.offer(3.6, PLAN_ROWS[:1])
    resumed = schedule.update(3.6)
    assert resumed.source == PLAN
    np.testing.assert_allclose(resumed.value, PLAN_ROWS[0])


def test_link_loss_and_delay_are_seeded_and_match_their_rates():
    fates = [Link(LinkConfig(delay=0.1, jitter=0.05, loss=0.3, seed=7)) for _ in range(2)]
    arrivals = [[link.transmit(k * 0.2) for k in range(4000)] for link in fates]
    assert arrivals[0] == arrivals[1]
    lost = sum(a is None for a in arrivals[0]) / 4000
    assert lost == pytest.approx(0.3, abs=0.03)
    delays = np.array([a - k * 0.2 for k, a in enumerate(arrivals[0]) if a is not None])
    assert delays.min() >= 0.1 and delays.max() <= 0.15
    assert not LinkConfig().impaired and LinkConfig(loss=0.1).impaired
