"""Per-step input gate of a lockstep node (pure): holds inputs by step until a step is complete."""

from __future__ import annotations

from typing import Any


class StepGate:
    """Collects the inputs ``(topic, lag)`` of a node and tells when step ``k`` can run.

    ``put(topic, k, value)`` stores the message of ``topic`` stamped ``t_k``; step ``k`` is
    ready when every input with ``k - lag >= 0`` has its message for step ``k - lag``.
    :meth:`ready` runs for every message a node receives, so it walks a prepared list of
    ``(topic, lag, store)`` and stops at the first input still missing.
    """

    def __init__(self, inputs: tuple[tuple[str, int], ...]) -> None:
        self._store: dict[str, dict[int, Any]] = {topic: {} for topic, _ in inputs}
        self._inputs = [(topic, lag, self._store[topic]) for topic, lag in dict(inputs).items()]

    def put(self, topic: str, k: int, value: Any) -> None:
        """Store the input of ``topic`` for step ``k`` (a repeated stamp overwrites)."""
        self._store[topic][k] = value

    def missing(self, k: int) -> list[str]:
        """Topics whose input for step ``k`` has not arrived."""
        return [topic for topic, lag, store in self._inputs if k - lag >= 0 and (k - lag) not in store]

    def ready(self, k: int) -> bool:
        """True when step ``k`` has all its inputs."""
        for _topic, lag, store in self._inputs:  # noqa: SIM110 - a plain loop: all() would add a generator per call
            if k - lag >= 0 and (k - lag) not in store:
                return False
        return True

    def newest(self, topic: str, k: int) -> Any | None:
        """The value of ``topic`` held for the latest step ``<= k``, or None."""
        store = self._store[topic]
        steps = [s for s in store if s <= k]
        return store[max(steps)] if steps else None

    def take(self, k: int) -> dict[str, Any]:
        """The inputs of step ``k`` (``None`` where ``k - lag < 0``); older entries are dropped."""
        out: dict[str, Any] = {}
        for topic, lag, store in self._inputs:
            out[topic] = store.pop(k - lag, None)
            if store:
                for old in [s for s in store if s < k - lag]:
                    del store[old]
        return out
