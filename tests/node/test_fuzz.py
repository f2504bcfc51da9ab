"""Bad input (issue 9): every node kind of the registry, every topic it subscribes to, fuzzed.

One node of each kind in :data:`omni_bringup.registry.NODES` runs in the harness (one robot's
stack under ``/cyan/r1``, cyan's world model and AI Core, the pybullet sim for ``/cyan/r1``, the
model bridge for ``/magenta/r1``, the recorder). Each node's subscriptions are read from the live
graph (``get_subscriber_names_and_types_by_node``), so a new subscription is fuzzed without a
change here. Hypothesis then publishes hostile mutations (:mod:`tests.node.hostile`) of the
newest genuine message of each topic, round robin over the topics, while the nodes run and the
simulator ticks. The test fails on:

* a crash: any exception out of a node's callback or timer (the executor raises it);
* a NaN or infinity in anything a node publishes (every publisher of every node is watched as
  it publishes);
* a node locked out by what it got: after the storm the genuine chain (sim encoders and images
  -> odometry, vision -> localization -> control -> sim; local world -> world model -> AI Core)
  must flow again;
* a node that subscribes to something and reports no rejection on ``/diagnostics``, or whose
  ``/diagnostics`` counts differ from what it refused;
* a run-time parameter change of the wrong type or out of range that a node accepts.
"""

from __future__ import annotations

import collections
import importlib
import math
import time
from pathlib import Path
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from hostile import apply, non_finite, recipes
from hypothesis import HealthCheck, Phase, given, settings
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from omni_bringup.registry import NODES
from omni_runtime.node import OmniNode, stamp_to_sec
from omni_runtime.params import Param
from omni_runtime.process import load_class
from omni_runtime.testing import RosHarness, domain_for_test

#: hostile messages in all (issue 9: at least 10,000 in CI)
MESSAGES = 10_000
NS = "/cyan/r1"
#: spin the nodes after every few hostile messages (each topic's subscription queue holds
#: them: one topic gets one message per round of the topics)
SPIN_EVERY = 4
#: streams the genuine chain publishes all the time (sim -> robot -> team), checked after
LIVE = ("/clock", f"{NS}/joint_states", f"{NS}/odom", f"{NS}/pose", f"{NS}/motor_voltages",
        f"{NS}/observations", f"{NS}/local_world", "/cyan/team_world_model",
        f"{NS}/kicker_status", "/magenta/r1/joint_states")
HOSTILE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _video(tmp_path: Path) -> Path:
    import numpy as np

    from omni_camera.source import write_video

    path = tmp_path / "camera.mkv"
    write_video(path, [np.full((48, 64, 3), 40 * k, np.uint8) for k in range(5)], fps=5.0)
    return path


def _key(tmp_path: Path) -> Path:
    from team_link.keys import generate_key, write_key

    path = tmp_path / "cyan.key"
    write_key(path, generate_key())
    return path


def _lineup(tmp_path: Path) -> list[tuple[str, str, str, dict[str, Any]]]:
    """(kind, name, namespace, parameters) of one node of every registry kind."""
    fast_start = {"start_timeout": 0.0, "start_settle": 0.0, "lockstep_timeout": 0.02}
    lineup: list[tuple[str, str, str, dict[str, Any]]] = [
        ("odometry", "odometry", NS, {"publish_tf": False}),
        ("control", "control", NS, {}),
        ("vision", "vision", NS, {}),
        ("localization", "localization", NS, {"publish_tf": False}),
        ("kicker", "kicker", NS, {}),
        ("role_engine", "role_engine", NS, {}),
        ("world_model", "world_model", "/cyan", {"robots": ["r1"]}),
        ("ai_core", "ai_core", "/cyan", {"robots": ["r1"]}),
        ("sim", "sim", "", {"robots": [NS], "poses": [-1.0, 0.0, 0.0], "markers_rate": 1.0,
                            "camera_rate": 5.0,
                            **fast_start}),
        ("model_bridge", "model_bridge", "", {"robots": ["/magenta/r1"],
                                              "poses": [1.0, 0.0, 3.14], **fast_start}),
        ("recorder", "recorder", "", {"path": str(tmp_path / "fuzz.mcap")}),
        # a real robot's parts: a camera playing a video file, a board driver whose port is
        # missing (it keeps trying to reconnect), a robot's team link with its radio half
        ("camera", "camera", "/magenta/r3", {"source": str(_video(tmp_path)), "loop": True,
                                             "rate": 5.0}),
        ("motor_board", "motor_board", "/magenta/r2", {"port": str(tmp_path / "no-board")}),
        ("team_link", "team_link", NS, {"key_file": str(_key(tmp_path)),
                                        "radio_domain": domain_for_test(),
                                        "radio_discovery": "LOCALHOST"}),
    ]
    missing = set(NODES) - {kind for kind, *_ in lineup}
    assert not missing, f"registry kinds not fuzzed: {sorted(missing)}; add them to _lineup"
    return lineup


class Watch:
    """Every message the fuzzed nodes publish, checked for NaN/inf as it goes out; the newest
    of each topic kept as the base of the next mutations."""

    def __init__(self) -> None:
        self.bad: list[str] = []
        self.newest: dict[str, Any] = {}
        self.diagnostics: dict[str, Any] = {}
        self.published = collections.Counter[str]()
        self.reference = 0.0  # newest stamp seen, s
        self._wrapped: set[int] = set()

    def wrap(self, node: Any) -> None:
        for pub in node.publishers:
            if id(pub) in self._wrapped:
                continue
            self._wrapped.add(id(pub))
            pub.publish = self._checked(node.get_fully_qualified_name(), pub, pub.publish)

    def _checked(self, who: str, pub: Any, publish: Any) -> Any:
        topic = pub.topic_name

        def checked(msg: Any) -> None:
            if not isinstance(msg, bytes):
                where = non_finite(msg)
                if where is not None and len(self.bad) < 20:
                    self.bad.append(f"{who} published {where} = non-finite on {topic}")
                self.newest[topic] = msg
                header = getattr(msg, "header", None)
                if header is not None and hasattr(header, "stamp"):
                    t = stamp_to_sec(header.stamp)
                    if 0.0 < t < 1e5:
                        self.reference = max(self.reference, t)
                if isinstance(msg, DiagnosticArray):
                    for status in msg.status:
                        self.diagnostics[status.name] = status
            self.published[topic] += 1
            publish(msg)

        return checked


def _wrong_values(spec: Param) -> list[Any]:
    """Values of the wrong type, out of range or not finite for one parameter."""
    d = spec.default
    if isinstance(d, bool):
        wrong: list[Any] = [1.5, "yes"]
    elif isinstance(d, int):
        wrong = ["x", 1.5]
    elif isinstance(d, float):
        wrong = ["x", True, math.nan, math.inf]
    elif isinstance(d, str):
        wrong = [5, [1.0]]
    else:
        wrong = ["x", 3.0]
        if d and isinstance(d[0], float):
            wrong.append([math.nan] * len(d))
    if spec.min is not None and not isinstance(d, bool):
        wrong.append(type(d)(spec.min - 1) if not isinstance(d, list) else [spec.min - 1.0])
    if spec.max is not None and not isinstance(d, bool):
        wrong.append(type(d)(spec.max * 2 + 1) if not isinstance(d, list)
                     else [spec.max * 2.0 + 1.0])
    if spec.choices:
        wrong.append("no such choice")
    return wrong


def _check_parameters(ros: RosHarness, node: OmniNode) -> int:
    """Every wrong value of every declared parameter, set through the node's set_parameters
    service, must be refused and leave the value as it was. Returns the number tried."""
    from rcl_interfaces.srv import SetParameters

    fqn = node.get_fully_qualified_name()
    client = ros.io.create_client(SetParameters, f"{fqn}/set_parameters")
    assert client.wait_for_service(timeout_sec=10.0), f"{fqn}/set_parameters not served"
    tried = 0
    before = dict(node.params)
    requests = [(spec, v) for spec in node.PARAMS for v in _wrong_values(spec)]
    for start in range(0, len(requests), 64):
        chunk = requests[start:start + 64]
        request = SetParameters.Request(
            parameters=[Parameter(spec.name, value=v).to_parameter_msg() for spec, v in chunk])
        future = client.call_async(request)
        ros.spin_until(future.done, timeout=10.0, what=f"{fqn}/set_parameters")
        results = future.result().results
        for (spec, value), result in zip(chunk, results, strict=True):
            assert not result.successful, f"{fqn} accepted {spec.name} = {value!r}"
            tried += 1
    assert node.params == before, f"{fqn}: refused changes altered its parameters"
    return tried


def _message_type(name: str) -> Any:
    package, _, cls = name.replace("/msg/", "/").partition("/")
    return getattr(importlib.import_module(f"{package}.msg"), cls)


@pytest.mark.timeout(900)  # measured: 435 s on 2 cores shared with five other sessions (load 35-50)
def test_hostile_messages_on_every_subscribed_topic(ros: RosHarness, tmp_path: Path) -> None:
    watch = Watch()
    nodes: list[OmniNode] = []
    for kind, name, ns, params in _lineup(tmp_path):
        node = ros.add_node(load_class(NODES[kind]), name, namespace=ns,
                            parameter_overrides=params)
        nodes.append(node)
        watch.wrap(node)
    ros.spin_for(2.5)  # discovery; the recorder has found the topics; the sim ticks

    # the targets, from the live graph: every topic any fuzzed node subscribes to
    targets: dict[str, str] = {}
    subscribed: dict[str, int] = {}
    for node in nodes:
        found = ros.io.get_subscriber_names_and_types_by_node(node.get_name(),
                                                              node.get_namespace())
        subscribed[node.get_fully_qualified_name()] = len(found)
        for topic, types in found:
            targets.setdefault(topic, types[0])
    for topic in ("/cyan/r1/joint_states", "/cyan/r1/pose", "/cyan/r1/image",
                  "/cyan/team_world_model", "/referee/state", "/magenta/r1/motor_voltages"):
        assert topic in targets, f"{topic} missing from the discovered subscriptions"
    topics = sorted(targets)
    assert len(topics) > SPIN_EVERY
    pubs = {t: ros.io.create_publisher(_message_type(targets[t]), t, HOSTILE_QOS)
            for t in topics}
    sent = collections.Counter[str]()
    recent: collections.deque[str] = collections.deque(maxlen=12)

    @settings(max_examples=MESSAGES, deadline=None, database=None, derandomize=True,
              phases=[Phase.generate], suppress_health_check=list(HealthCheck))
    @given(recipes)
    def fuzz(recipe: list[Any]) -> None:
        topic = topics[sum(sent.values()) % len(topics)]
        base = watch.newest.get(topic) or _message_type(targets[topic])()
        msg, done = apply(base, recipe, watch.reference)
        pubs[topic].publish(msg)
        sent[topic] += 1
        recent.append(f"{topic}: {', '.join(done)}")
        n = sum(sent.values())
        try:
            if n % SPIN_EVERY == 0:  # each topic gets one message in len(topics) > SPIN_EVERY
                ros.spin_once(0.0)
            if n % 1000 == 0:
                for node in nodes:
                    watch.wrap(node)
                print(f"  {n} hostile messages, {time.perf_counter() - began:.0f} s", flush=True)
        except Exception as err:
            raise AssertionError("a node crashed; the last hostile messages:\n  "
                                 + "\n  ".join(recent)) from err

    began = time.perf_counter()
    fuzz()
    fuzz_seconds = time.perf_counter() - began
    ros.spin_for(2.5)  # the last messages are taken; /diagnostics goes out once a second

    # no node is locked out by what it got (a far-future stamp, say): the genuine chain
    # from the simulator's encoders and images to the AI Core still runs
    before = dict(watch.published)
    ai_core: Any = next(n for n in nodes if n.get_name() == "ai_core")
    decisions = ai_core.decisions

    def silent() -> list[str]:
        return [t for t in LIVE if watch.published[t] <= before.get(t, 0)]

    ros.spin_until(lambda: not silent(), timeout=30.0, status=lambda: f"silent: {silent()}",
                   what="every stream of the genuine chain flowing again")
    ros.spin_until(lambda: ai_core.decisions > decisions, timeout=30.0,
                   what="the AI Core deciding again")

    total = sum(sent.values())
    assert total >= MESSAGES, f"only {total} hostile messages were published"
    assert min(sent.values()) >= MESSAGES // len(topics) - 1, sent
    assert not watch.bad, "non-finite values published:\n  " + "\n  ".join(watch.bad)

    for node in nodes:
        fqn = node.get_fully_qualified_name()
        status = watch.diagnostics.get(fqn)
        assert status is not None, f"no /diagnostics from {fqn}"
        counted = {kv.key.removeprefix("rejected: "): int(kv.value) for kv in status.values
                   if kv.key.startswith("rejected: ")}
        # /diagnostics lags by up to a second: each reason it reports is the node's count
        # then, and the node counted no reason /diagnostics has not reported
        assert set(counted) <= set(node.rejections), (fqn, counted, node.rejections)
        for reason, n in counted.items():
            assert 0 < n <= node.rejections[reason], (fqn, reason, n)
        # the recorder records raw bytes as they come: it refuses nothing; the camera
        # subscribes to nothing, so it got no hostile message
        if node.get_name() != "recorder" and subscribed[fqn]:
            assert counted, f"{fqn} refused none of the hostile messages it got"
    tried = sum(_check_parameters(ros, node) for node in nodes)
    assert tried > 300
    print(f"\nfuzz: {total} hostile messages on {len(topics)} topics in {fuzz_seconds:.1f} s; "
          "rejections "
          f"{ {n.get_name(): sum(n.rejections.values()) for n in nodes} }; "
          f"{tried} wrong parameter values refused")
