"""Plans: the fewest command switches that move an object to a goal (docs/model.md §11).

A plan starts with the object at a start grid pose and the hand's first command: every
sampled command whose quasi-static walk from the start ends in a state (a caged rest
pose) may be that first command. Each later step switches the command along a safe
transition of the manipulation graph. The goal is a grid pose (the rest pose must be
it) or a rotation by a whole number of θ steps (unwrapped along the plan). The search is
breadth first, so the plan has the fewest switches; among equally short plans the first
found in command order is returned, so plans are deterministic.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from handopt.families.serial.kernels.motion import walk_ends
from handopt.families.serial.manipulation import state_index
from handopt.families.serial.maps import DesignMaps

__all__ = ["NoPlan", "PlanStep", "plan_motion", "first_states"]


class NoPlan(Exception):
    """No plan reaches the goal; the message (one line) says why."""


@dataclass(frozen=True)
class PlanStep:
    """One step of a plan.

    Attributes
    ----------
    command : int
        Row of the sampled command the hand switches to.
    state : int
        The state the object comes to rest in (index into the manipulation graph).
    pose : int
        Its rest pose (flat grid index).
    turn : int
        θ steps the object has turned since the start, unwrapped along the plan.
    """

    command: int
    state: int
    pose: int
    turn: int


def first_states(maps: DesignMaps, start: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The first steps a plan can take from flat grid pose ``start``: ``(commands,
    states, turns)`` of every sampled command whose walk from ``start`` ends in a state."""
    if not maps.field.feasible.ravel()[start]:
        raise ValueError(f"start pose {start} is infeasible")
    g = maps.graph()
    nx, ny, nt = maps.grid.shape
    E = np.ascontiguousarray(maps.field.E[:maps.n_sampled].reshape(maps.n_sampled, -1))
    end, wind = walk_ends(E, nx, ny, nt, np.array([start], np.int64), maps.eps_move)
    rows = np.arange(maps.n_sampled)
    st = state_index(g, rows, end[0])
    ok = st >= 0
    return rows[ok], st[ok], wind[0][ok]


def plan_motion(maps: DesignMaps, start: int, goal_pose: int | None = None,
                rotate_steps: int | None = None) -> list[PlanStep]:
    """The shortest plan from flat grid pose ``start`` to ``goal_pose`` (flat index) or by
    ``rotate_steps`` θ steps (exactly one of them).

    Raises
    ------
    NoPlan
        Not caged at the start under any sampled command, or the goal is not reachable.
    """
    if (goal_pose is None) == (rotate_steps is None):
        raise ValueError("give exactly one of goal_pose and rotate_steps")
    g = maps.graph()
    cmds, states, turns = first_states(maps, start)
    if not len(states):
        raise NoPlan("the object is not caged at the start pose under any sampled command (no command's "
                     "quasi-static motion from there ends at a caged rest pose)")
    nt = maps.grid.shape[2]
    bound = abs(rotate_steps or 0) + 2 * nt  # a shortest rotation never strays further

    def done(s, turn):
        return g.pose[s] == goal_pose if goal_pose is not None else turn == rotate_steps

    prev = {}
    queue = deque()
    for c, s, w in zip(cmds, states, turns):
        key = (int(s), int(w) if rotate_steps is not None else 0)
        if key not in prev:
            prev[key] = None
            queue.append(key)
    while queue:
        key = queue.popleft()
        s, turn = key
        if done(s, turn):
            return _steps(g, prev, key, states, turns)
        dst, wind = g.successors(s)
        for v, w in zip(dst.tolist(), wind.tolist()):
            nk = (v, turn + w if rotate_steps is not None else 0)
            if nk in prev or abs(nk[1]) > bound:
                continue
            prev[nk] = key
            queue.append(nk)
    what = "the goal pose" if goal_pose is not None else f"a turn of {rotate_steps} θ steps"
    raise NoPlan(f"{what} is not reachable: no sequence of safe command switches from the start's "
                 f"{len(states)} caged rest state(s) ends there")


def _steps(g, prev, key, states, turns) -> list[PlanStep]:
    chain = []
    while key is not None:
        chain.append(key[0])
        key = prev[key]
    chain.reverse()
    first = {int(s): int(w) for s, w in zip(states, turns)}
    out: list[PlanStep] = []
    for s in chain:
        if not out:
            turn = first[s]
        else:
            dst, wind = g.successors(out[-1].state)
            turn = out[-1].turn + int(wind[np.flatnonzero(dst == s)[0]])
        out.append(PlanStep(int(g.command[s]), int(s), int(g.pose[s]), int(turn)))
    return out
