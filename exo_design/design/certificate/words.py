"""The verdict in words that say what it rests on."""

from __future__ import annotations


def verdict_text(verdict: str, kind: str) -> str:
    """The verdict in words that say what it rests on: the premises' kind ("assumed" or "derived")."""
    if verdict != "certified":
        return verdict
    if kind == "derived":
        return "certified for the plant set over the region"
    return "certified under assumed premises (not checked against a plant)"
