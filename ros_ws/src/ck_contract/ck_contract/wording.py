"""Small pieces of the wording every message shares."""

from __future__ import annotations


def counted(n: int, noun: str) -> str:
    """``1 worker``, ``2 workers``: ``n`` and ``noun``, plural (an ``s``) unless ``n`` is 1."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"
