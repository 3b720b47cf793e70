"""The registered env ids, built from four axes: what is rewarded (the task), what the agent
moves (the actuator), when it decides (the decision points) and where an episode starts.

An id is ``LCEBalloonJump`` followed by the word of each axis that is not its default, then
``-v0``: ``LCEBalloonJumpApex-v0`` decides once per apex of a jump, ``LCEBalloonJumpApexHold-v0``
also starts near the period-1 orbit. A start near the orbit decides once per beat unless the
id says otherwise (``LCEBalloonJumpHold-v0``).

========== ====================== =========================================================
axis       values (word in an id) env options
========== ====================== =========================================================
task       periodic (-), period2  ``task``, ``task_kwargs``: period-1 or period-2 jumping,
           (Period2), height      the highest jumps, chaotic jumping (in a narrow band of
           (Height), chaotic      the light), a target height
           (Chaotic), target_height
           (TargetHeight)
actuator   intensity (-),         ``control``: the light's intensity, the painting radius
           painting_radius        of the coating, or both
           (Coating), both (Dual)
decision   fixed (-), cycle       ``decision``: every ``control_dt`` of time, once per beat
           (Cycle), apex (Apex)   (at a maximum of r), once per apex of a jump
start      chaos (-), hold        ``start_state``, ``start_noise``, ``warmup``: the chaotic
           (Hold), capture        attractor, or the period-1 orbit h = 2.505 disturbed by
           (Capture)              1e-3 (hold) or 1e-2 (capture)
========== ====================== =========================================================

:data:`VARIANTS` (id -> kwargs, episode steps) is what ``lce_jump_env`` registers;
:data:`AXES_OF` gives each id's axes.
"""

from __future__ import annotations

from typing import Any

from .tasks import DEFAULT_EPISODE_TIME, ORBIT_2505

__all__ = ["AXES", "REGISTERED", "VARIANTS", "AXES_OF", "variant_id", "variant_kwargs"]

_DT = 0.5  # the default control_dt: about 7 decisions per 3.4-unit beating cycle
#: episode steps at a fixed control_dt (400 time units) and with a decision per beat or jump
#: (about 118 beats in 400 time units)
FIXED_STEPS, EVENT_STEPS = int(DEFAULT_EPISODE_TIME / _DT), 120
_NEAR = {"start_state": list(ORBIT_2505), "warmup": 0.0}

#: axis -> value -> (word in the id, env options)
AXES: dict[str, dict[str, tuple[str, dict[str, Any]]]] = {
    "task": {"periodic": ("", {}),  # the env's default task
             "period2": ("Period2", {"task_kwargs": {"period": 2}}),
             "height": ("Height", {"task": "height"}),
             "chaotic": ("Chaotic", {"task": "chaotic", "intensity_band": 0.04}),
             "target_height": ("TargetHeight", {"task": "target_height"})},
    "actuator": {"intensity": ("", {}),
                 "painting_radius": ("Coating", {"control": "painting_radius"}),
                 "both": ("Dual", {"control": "both"})},
    "decision": {"fixed": ("", {}), "cycle": ("Cycle", {"decision": "cycle"}),
                 "apex": ("Apex", {"decision": "apex"})},
    "start": {"chaos": ("", {}), "hold": ("Hold", {**_NEAR, "start_noise": 1e-3}),
              "capture": ("Capture", {**_NEAR, "start_noise": 1e-2})},
}
#: the decision points an id of each start names only when they differ from these
_START_DECISION = {"chaos": "fixed", "hold": "cycle", "capture": "cycle"}

#: the registered combinations (task, actuator, decision, start)
REGISTERED: tuple[tuple[str, str, str, str], ...] = (
    ("periodic", "intensity", "fixed", "chaos"),
    ("period2", "intensity", "fixed", "chaos"),
    ("periodic", "intensity", "cycle", "chaos"),
    ("periodic", "intensity", "apex", "chaos"),
    ("period2", "intensity", "cycle", "chaos"),
    ("periodic", "painting_radius", "fixed", "chaos"),
    ("periodic", "both", "fixed", "chaos"),
    ("height", "intensity", "fixed", "chaos"),
    ("height", "intensity", "cycle", "chaos"),
    ("height", "intensity", "apex", "chaos"),
    ("chaotic", "intensity", "fixed", "chaos"),
    ("target_height", "intensity", "fixed", "chaos"),
    ("periodic", "intensity", "cycle", "hold"),
    ("periodic", "intensity", "cycle", "capture"),
    ("periodic", "intensity", "apex", "hold"),
    ("periodic", "intensity", "apex", "capture"),
)


def variant_id(task: str, actuator: str, decision: str, start: str) -> str:
    """The id of a combination of the axes (a ``KeyError`` names an unknown value)."""
    words = [AXES["task"][task][0], AXES["actuator"][actuator][0]]
    if decision != _START_DECISION[start]:
        words.append(AXES["decision"][decision][0])
    words.append(AXES["start"][start][0])
    return "LCEBalloonJump" + "".join(words) + "-v0"


def variant_kwargs(task: str, actuator: str, decision: str, start: str) -> dict[str, Any]:
    """The env options of a combination of the axes."""
    out: dict[str, Any] = {}
    for axis, value in zip(AXES, (task, actuator, decision, start)):
        out.update(AXES[axis][value][1])
    if decision == "fixed" and start != "chaos":
        raise ValueError("a start near the orbit decides at events (cycle or apex)")
    return out


#: id -> axes
AXES_OF: dict[str, dict[str, str]] = {
    variant_id(*c): dict(zip(AXES, c)) for c in REGISTERED}
#: id -> (kwargs, max_episode_steps): every entry is JSON-able
VARIANTS: dict[str, tuple[dict[str, Any], int]] = {
    variant_id(*c): (variant_kwargs(*c), FIXED_STEPS if c[2] == "fixed" else EVENT_STEPS)
    for c in REGISTERED}
