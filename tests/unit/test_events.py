"""Contact and PC events: one message per episode, edges only."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from firmware_sim.core.flight.events import QUIET_STEPS, InteractionEvents


@dataclass
class _Record:  # the fields InteractionEvents reads from a StepRecord
    t: float
    contact_force: np.ndarray
    pc_z_active: bool = False
    pc_w_active: bool = False
    E_obs_z: float = 0.0
    E_obs_w: float = 0.0


def _run(pattern: list[tuple[float, bool]]) -> list[str]:
    events = InteractionEvents()
    texts = []
    for k, (force, pc) in enumerate(pattern):
        record = _Record(k * 1e-3, np.array([force, 0.0, 0.0]), pc_z_active=pc)
        texts += [text for _, text in events.update(record)]  # type: ignore[arg-type]
    return texts


def test_a_bouncing_contact_is_one_episode() -> None:
    bounce = [(-5.0, False)] * 20 + [(0.0, False)] * 50 + [(-3.0, False)] * 20
    texts = _run([(0.0, False)] * 10 + bounce + [(0.0, False)] * (QUIET_STEPS + 1))
    assert [t.split(" at ")[0] for t in texts] == ["Contact made", "Contact lost"]
    assert "5.0 N" in texts[0]


def test_contact_after_a_quiet_period_is_a_new_episode() -> None:
    touch = [(-5.0, False)] * 5 + [(0.0, False)] * QUIET_STEPS
    assert [t.split(" at ")[0] for t in _run(touch * 2)] == ["Contact made", "Contact lost"] * 2


def test_pc_activation_is_reported_once_per_episode() -> None:
    chatter = [(0.0, k % 2 == 0) for k in range(100)]
    texts = _run(chatter + [(0.0, False)] * QUIET_STEPS + chatter)
    assert len(texts) == 2 and all(t.startswith("PC active: z port") for t in texts)
