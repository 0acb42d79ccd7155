"""The milling task carries its IK configuration (KUKA Status)."""
from __future__ import annotations

from dataclasses import replace

import pytest

from stiffmill.core.errors import InputError


def test_the_configuration_is_part_of_the_task(square):
    task = square.task
    assert task.configuration == square.configuration == 2
    assert replace(task, configuration=6).configuration == 6
    for bad in (8, -1, 2.5, True, "2"):
        with pytest.raises(InputError, match="task.configuration"):
            replace(task, configuration=bad)


def test_plan_task_uses_the_tasks_configuration_unless_told(square):
    from stiffmill.core.planning import PlanOptions, plan_task

    plan = plan_task(square.task, options=PlanOptions(k_step=4.0, dalpha_step_deg=4.0))
    assert plan.configuration == square.task.configuration
