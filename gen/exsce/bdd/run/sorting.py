"""Sorting as a sequence of pick-and-place (the published sorting template): which workspace each object goes
into, where in it, and what *are sorted into* checks (docs/scenarios.md, "Sorting").

Objects of one kind (the world's object model: ``cube``, ``ball``) share a workspace; the kinds take the
workspaces in the order they first appear in the story's set, cycling when there are more kinds than
workspaces. Objects placed into one workspace take slots spread along the longer horizontal side of its box,
the gripper closing across that side (turned a quarter about the vertical when it would close along it).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def assign(kinds: Sequence[str], n_spaces: int) -> list[int]:
    """The workspace index of each object (see the module docstring)."""
    if n_spaces < 1:
        raise ValueError("sorting needs at least one workspace")
    order = list(dict.fromkeys(kinds))
    return [order.index(k) % n_spaces for k in kinds]


def slots(assigned: Sequence[int]) -> list[tuple[int, int]]:
    """(slot, of how many) of each object in its workspace, in the order the objects are placed."""
    counts = {w: assigned.count(w) for w in assigned}
    seen: dict[int, int] = {}
    out = []
    for w in assigned:
        out.append((seen.get(w, 0), counts[w]))
        seen[w] = seen.get(w, 0) + 1
    return out


def slot_axis(lo: Sequence[float], hi: Sequence[float]) -> int:
    """The box's longer horizontal axis (0: x, 1: y), along which the slots lie."""
    size = np.asarray(hi, dtype=float)[:2] - np.asarray(lo, dtype=float)[:2]
    return int(np.argmax(size))


def across_slots(rot: np.ndarray, axis_world: np.ndarray) -> np.ndarray:
    """The place orientation ``rot`` (world, its y axis the gripper's closing direction) turned a quarter about
    the world's z when it closes along the slots' axis, so the opening fingers do not reach the neighbours."""
    if abs(float(rot[:, 1] @ axis_world)) <= 0.5:
        return rot
    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    return quarter @ rot


def slot_offset(lo: Sequence[float], hi: Sequence[float], slot: tuple[int, int]) -> np.ndarray:
    """The offset (x, y, 0) in the box's frame from the centre of its floor to slot ``k`` of ``n``: the slots
    divide the longer horizontal side into ``n`` equal parts, each object at its part's centre."""
    k, n = slot
    size = np.asarray(hi, dtype=float)[:2] - np.asarray(lo, dtype=float)[:2]
    axis = slot_axis(lo, hi)
    off = np.zeros(3)
    off[axis] = (k - (n - 1) / 2) * size[axis] / n
    return off


def sorted_problem(kinds: Sequence[str], found: Sequence[int], n_spaces: int) -> str:
    """Why the objects (their kinds, the workspace index each ends in) are not sorted, else "": one kind in two
    workspaces, or two kinds in one while a workspace is left for one of them."""
    by_kind: dict[str, set[int]] = {}
    for k, w in zip(kinds, found, strict=True):
        by_kind.setdefault(k, set()).add(w)
    split = [k for k, ws in by_kind.items() if len(ws) > 1]
    if split:
        return f"the {split[0]}s are in {len(by_kind[split[0]])} different workspaces"
    if len(by_kind) <= n_spaces:
        used = [next(iter(ws)) for ws in by_kind.values()]
        if len(set(used)) < len(used):
            return "two kinds share a workspace while another is free"
    return ""
