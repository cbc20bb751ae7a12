import math

import pytest
import torch

from arp_lightning.evaluation.cycle_consistency import (
    Trajectory,
    cycle_consistency,
    cycle_consistency_table,
    cycle_consistent_steps,
    hidden_state_projection,
)


def line(n: int, offset: float = 0.0) -> torch.Tensor:
    return torch.arange(n, dtype=torch.float32)[:, None] + offset


def test_aligned_trajectories_are_fully_consistent():
    assert cycle_consistency(line(10), line(10, offset=0.2)) == 1.0


def test_collapsed_trajectory_returns_to_its_first_step():
    # every step of tau1 maps to tau2's only point, which maps back to step 0 of tau1
    h2 = torch.zeros(4, 1)
    assert cycle_consistent_steps(line(4), h2).tolist() == [True, True, False, False]
    assert cycle_consistency(line(4), h2) == 0.5


def test_only_the_last_steps_count():
    # tau1's first 20 steps are far from everything, its last 10 align with tau2
    h1 = torch.cat([line(20, offset=1000.0), line(10)])
    assert cycle_consistency(h1, line(10), last_steps=10) == 1.0
    assert cycle_consistency(h1, line(10), last_steps=30) < 1.0


def test_table_pairs_by_level_and_outcome():
    trajectories = [
        Trajectory(line(10), level=0, success=True),
        Trajectory(line(10, 0.1), level=1, success=True),
        Trajectory(torch.zeros(10, 1), level=0, success=False),
        Trajectory(line(10, 0.3), level=2, success=False),
    ]
    table = cycle_consistency_table(trajectories)
    assert table["succ_succ_across_levels"] == 100.0
    # a collapsed trajectory sends every step back to step 0: 2 of 10 steps, both ways
    assert table["fail_fail_across_levels"] == pytest.approx(20.0)
    assert table["succ_fail_within_level"] == pytest.approx(20.0)


def test_missing_pair_type_is_nan():
    table = cycle_consistency_table([Trajectory(line(5), 0, True)])
    assert all(math.isnan(v) for v in table.values())


def test_the_projection_puts_each_trajectorys_last_steps_on_the_first_two_components():
    direction = torch.tensor([[3.0, 0.0, 4.0]]) / 5.0  # the states vary along this line only
    succeeded = Trajectory(torch.arange(12.0)[:, None] * direction, level=0, success=True)
    failed = Trajectory(-torch.arange(4.0)[:, None] * direction, level=0, success=False)
    projected = hidden_state_projection([succeeded, failed], last_steps=10)
    assert [(p["level"], p["success"], len(p["points"])) for p in projected] == [
        (0, True, 10), (0, False, 4)]
    first = [x for x, _ in projected[0]["points"]]
    # steps 2..11 and 0..-3 around their mean (4.5), the sign fixed by the largest loading
    mean = (sum(range(2, 12)) - sum(range(4))) / 14
    assert first == pytest.approx([i - mean for i in range(2, 12)], abs=1e-4)
    assert all(abs(y) < 1e-4 for p in projected for _, y in p["points"])
    assert hidden_state_projection([succeeded, failed], last_steps=10) == projected
    flat = hidden_state_projection([Trajectory(torch.arange(3.0)[:, None], 1, True)])
    assert flat == [{"level": 1, "success": True, "points": [[-1.0, 0.0], [0.0, 0.0],
                                                              [1.0, 0.0]]}]
    assert hidden_state_projection([]) == []
