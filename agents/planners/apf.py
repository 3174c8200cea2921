"""Plain artificial potential field: VTPC's forces over every echo, no target circle (ablation).

Reference: Khatib, "Real-Time Obstacle Avoidance for Manipulators and Mobile Robots", IJRR
5(1), 1986, in the form the VTPC paper uses (Osmic, Velagic & Tahirovic, §IV, eqs. 6-9):
the goal attracts with eq. (7), every obstacle point repels with 1/Rob² (eqs. 8-9), and the
next way-point lies along F = Fa + Fr. This planner is exactly `agents/vtpc.py` with the
variable target circle removed, so a VTPC-vs-APF comparison isolates what the paper's
obstacle reduction (Fig. 8) buys: the same attraction, the same repulsion law, the same
way-point rule, the same Sugeno controller (agents/fuzzy.py) tracking the way-point.

What the ablation leaves open, and what we chose:

- Which echoes count. Every echo inside the robot perception circle Rf (= the sonar range,
  4 m, measured from the robot centre, so almost every echo of the scan: one from a sensor on
  the far side of the body can land just beyond it, about 5 % of them on Fig. 13) repels,
  including those behind the robot and beside it; VTPC keeps only those that are also inside
  the circle on the robot-goal segment.
  `PlanResult.relevant` marks the echoes that were summed, so a trace (or the Table IV
  replay in tools/bench_table4.py) counts the obstacle points considered per pulse.
- Khatib's influence distance rho0 (repulsion only within rho0 of an obstacle) is not used:
  it is the perception circle, so the two planners differ in the target-circle filter alone.
- Way-point rule, F = 0 rule, goal rule and the stop at the goal tolerance are VTPC's: the
  planner is `vtpc.plan` itself with `VtpcParams(target_circle=False)`, one implementation.

Not done here: no local-minimum escape beyond VTPC's F = 0 sideways step, no memory.
"""

from __future__ import annotations

from vtpc.agents.planners import VtpcPlanner, register


@register("apf")
class ApfPlanner(VtpcPlanner):
    """VTPC without the target circle + the same Sugeno controller (and, with
    ``task.params.traffic``, the same traffic rule: its yielding params keep the ablation)."""

    name = "apf"
    target_circle = False
