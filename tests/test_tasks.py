"""The world's answers to ``srv/scenario`` and ``srv/task/K`` queries (world/tasks.py), pure:
what is replied, and which rejections are counted."""

from __future__ import annotations

from vtpc.protocol import auth, keys
from vtpc.protocol import messages as msg
from vtpc.world.bindings import Bindings
from vtpc.world.scenario import load
from vtpc.world.tasks import Answer, TaskService

KEY = bytes(range(32))
SC = load("fig13_crossing")  # robots 0 and 1
INDEX = {r.id: i for i, r in enumerate(SC.robots)}


def _service(fleet: auth.FleetKey | None = None) -> TaskService:
    return TaskService(SC, "default", INDEX, fleet, None, "0,1")


def _bindings(fleet: auth.FleetKey | None = None) -> Bindings:
    return Bindings("default", list(INDEX), fleet, new_key=lambda: KEY)


def _ask(svc: TaskService, b: Bindings, key: str, data: bytes, now: float = 0.0) -> Answer:
    return svc.answer(key, data, len(data), b, now)


def test_the_scenario_query_gets_the_toml_text() -> None:
    a = _ask(_service(), _bindings(), keys.scenario("default"), b"")
    assert a.ok and a.payload == SC.source.encode() and a.rejects == ()


def test_a_task_query_is_granted_a_fresh_binding() -> None:
    a = _ask(_service(), _bindings(), keys.task("default", 1), msg.encode(msg.TaskQuery(bytes(16))))
    assert a.ok and a.rejects == () and a.note == "robot 1: binding handed out"
    task: msg.Task = msg.decode(a.payload, msg.Task)
    assert task.robot == 1 and task.binding_key == KEY and task.scenario == "fig13_crossing"


def test_an_unknown_robot_is_refused_for_good() -> None:
    key = keys.task("default", 7)
    a = _ask(_service(), _bindings(), key, msg.encode(msg.TaskQuery(bytes(16))))
    ref: msg.TaskRefusal = msg.decode(a.payload, msg.TaskRefusal)
    assert not a.ok and ref.code == "no_robot"
    assert ref.reason == "no robot 7 in scenario fig13_crossing; it has ids 0,1"
    assert a.rejects == (("unknown_robot", key),)


def test_an_unreadable_query_is_counted_and_refused() -> None:
    key = keys.task("default", 0)
    a = _ask(_service(), _bindings(), key, b"\xc1")
    ref: msg.TaskRefusal = msg.decode(a.payload, msg.TaskRefusal)
    assert not a.ok and (ref.code, ref.reason) == ("bad_query", "a task query carries a TaskQuery")
    assert [kind for kind, _ in a.rejects] == ["bad_task_query"]


def test_a_second_requester_of_a_reserved_robot_is_told_to_retry() -> None:
    svc, b = _service(), _bindings()
    key = keys.task("default", 0)
    assert _ask(svc, b, key, msg.encode(msg.TaskQuery(bytes(16)))).ok
    a = _ask(svc, b, key, msg.encode(msg.TaskQuery(bytes([1] * 16))), now=1.0)
    ref: msg.TaskRefusal = msg.decode(a.payload, msg.TaskRefusal)
    assert not a.ok and ref.code == "reserved" and ref.auth == b""
    assert a.rejects == (("task_refused", f"robot 0: {ref.reason}"),)


def test_with_a_fleet_key_an_unauthenticated_query_gets_an_untagged_refusal() -> None:
    fleet = auth.FleetKey(bytes(range(32, 64)))
    key = keys.task("default", 0)
    a = _ask(_service(fleet), _bindings(fleet), key, msg.encode(msg.TaskQuery(bytes(16))))
    ref: msg.TaskRefusal = msg.decode(a.payload, msg.TaskRefusal)
    assert not a.ok and ref.code == "unauthenticated" and ref.auth == b""
    assert [kind for kind, _ in a.rejects] == ["bad_task_auth"]
