"""What ``vtpc-bench sweep`` runs: the Cartesian product of scenarios, ``--set`` values, seeds
and planners, each point a ``Run`` (its resume key) and the ``Job`` that runs it.

A scenario is a TOML file, a built-in name or ``family:NAME`` (a suite family,
world/families.py). What a seed means: for a file or built-in, the scenario's ``seed`` field
(the movers' random motion, the traffic rule's back-off draws, the sonar's range noise and
missed echoes; nothing else in a scenario is random); for a family, the generator's seed
(the whole layout) and, as its files do, the scenario's ``seed`` too. Without ``--seeds`` a
file runs once with its own seed; a family needs them.

``apply_settings`` sets ``--set`` values: ``robot.FIELD`` (any ``[robot]`` key, on every
robot) and the scenario's ``dt`` and ``max_time``. (The Python API ``vtpc.run`` takes the
same overrides; the two are to become one.)
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import msgspec
from msgspec.structs import replace

from vtpc.tools.bench.suite_jobs import Job
from vtpc.world import families, generate
from vtpc.world.scenario import ScenarioError, load, loads, path_first, validate
from vtpc.world.scenario_types import ROBOT_FIELDS, RobotDefaults, Scenario

FAMILY = "family:"
SCENARIO_SETTINGS = ("dt", "max_time")  # [s] both; seeds have their own flag
SETTINGS_HELP = f"robot.<{'|'.join(ROBOT_FIELDS)}>, {', '.join(SCENARIO_SETTINGS)}"

Settings = tuple[tuple[str, str], ...]  # (key, value as given), in --set order


def apply_settings(sc: Scenario, settings: Mapping[str, object]) -> Scenario:
    """``sc`` with ``settings`` (``{"robot.max_wheel_speed": 0.3}``; values may be the
    command line's strings) set on every robot or on the scenario, checked as a file's
    would be; ScenarioError, one line, for an unknown key or a bad value."""
    robot: dict[str, object] = {}
    top: dict[str, object] = {}
    for key, value in settings.items():
        head, _, field = key.partition(".")
        if head == "robot" and field in ROBOT_FIELDS:
            robot[field] = value
        elif key in SCENARIO_SETTINGS:
            top[key] = value
        else:
            raise ScenarioError(f"--set {key}: unknown setting; settings: {SETTINGS_HELP}")
    said = ",".join(f"{k}={v}" for k, v in settings.items())
    try:
        typed = msgspec.convert(
            {**msgspec.to_builtins(RobotDefaults()), **robot}, RobotDefaults, strict=False
        )
        sizes = msgspec.convert(top, dict[str, float], strict=False)
    except msgspec.ValidationError as e:
        raise ScenarioError(f"--set {said}: {path_first(str(e))}") from None
    fields = {k: getattr(typed, k) for k in robot}
    out = replace(sc, robots=[replace(r, **fields) for r in sc.robots], **sizes, source="")
    problems = validate(out)
    if problems:
        raise ScenarioError(f"--set {said}: {problems[0]}")
    return out


def parse_set(items: Sequence[str]) -> list[tuple[str, list[str]]]:
    """``["robot.max_wheel_speed=0.3,0.5", "dt=0.05"]`` -> one (key, values) axis per item;
    ValueError, one line, for a malformed item or a key given twice."""
    axes: list[tuple[str, list[str]]] = []
    for item in items:
        key, eq, values = item.partition("=")
        vals = [v.strip() for v in values.split(",") if v.strip()]
        if not eq or not key.strip() or not vals:
            raise ValueError(f"--set {item!r}: expected KEY=V1,V2 (e.g. robot.max_wheel_speed=0.3)")
        if any(k == key.strip() for k, _ in axes):
            raise ValueError(f"--set {key.strip()}: given twice; list its values once, V1,V2")
        axes.append((key.strip(), vals))
    return axes


@dataclass(frozen=True)
class Run:
    """One point of the sweep: what its rows are keyed by, and what a restart skips."""

    scenario: str  # the argument as given: a file, a built-in name, family:NAME
    seed: int
    settings: Settings
    planner: str  # "" = each robot's own
    values: tuple[tuple[str, Any], ...] = ()  # the settings as the scenario holds them (0.3)

    def key(self, digest: str) -> str:
        """The resume key: the four coordinates and a digest of the scenario text that ran
        (a changed file runs again)."""
        return json.dumps([self.scenario, self.seed, list(self.settings), self.planner, digest])


def _base(arg: str) -> tuple[Scenario | None, str | None]:
    """A file or built-in's scenario, or the family's name; ScenarioError / ValueError."""
    if arg.startswith(FAMILY):
        fam = arg[len(FAMILY) :]
        if fam not in families.FAMILIES:
            raise ValueError(f"{arg}: unknown family; families: {', '.join(families.FAMILIES)}")
        return None, fam
    return load(arg), None


def grid(
    scenarios: Sequence[str],
    seeds: Sequence[int] | None,
    axes: Sequence[tuple[str, list[str]]],
    planners: Sequence[str],
) -> list[tuple[Run, Job]]:
    """Every (scenario, settings, seed, planner) in that order, each with its job (the
    scenario text with the seed and the settings applied). ``planners`` empty: each robot's
    own. ScenarioError / ValueError, one line, on the first point that cannot run."""
    combos: list[Settings] = [
        tuple(zip([k for k, _ in axes], vals, strict=True))
        for vals in itertools.product(*[v for _, v in axes])
    ]
    out: list[tuple[Run, Job]] = []
    for arg in scenarios:
        base, fam = _base(arg)
        if fam is not None and seeds is None:
            raise ValueError(f"{arg}: a family is one scenario per seed; give --seeds")
        each: list[int | None] = list(seeds) if seeds is not None else [None]  # None: its own
        for combo, seed in itertools.product(combos, each):
            sc = _scenario(base, fam, seed)
            sc = apply_settings(sc, dict(combo)) if combo else sc
            text = generate.dumps(generate.to_file(sc))
            note = " ".join([f"seed {sc.seed}", *(f"{k}={v}" for k, v in combo)])
            values = tuple((k, _held(sc, k)) for k, _ in combo)
            for pl in planners or [""]:
                job = Job(arg, sc.seed, sc.name, pl, text, len(sc.robots) * sc.max_time, note)
                out.append((Run(arg, sc.seed, combo, pl, values), job))
    return out


def _scenario(base: Scenario | None, fam: str | None, seed: int | None) -> Scenario:
    if fam is not None:
        assert seed is not None
        return loads(families.text(fam, seed), f"{FAMILY}{fam} seed {seed}")
    assert base is not None
    return base if seed is None else replace(base, seed=seed)


def _held(sc: Scenario, key: str) -> Any:
    """The value of setting ``key`` in ``sc`` (every robot holds the same)."""
    head, _, field = key.partition(".")
    return getattr(sc.robots[0], field) if head == "robot" else getattr(sc, key)
