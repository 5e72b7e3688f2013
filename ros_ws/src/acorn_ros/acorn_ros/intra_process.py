"""Intra-process delivery for nodes composed in one process, as rclcpp's ``use_intra_process_comms``.

When the stack's nodes share a process (``python -m acorn_ros.composed``), a message one of them
publishes for another still went through the middleware: serialised, written to Fast DDS, taken
again on the executor's next wait and deserialised. :class:`IntraProcess` hands the message object
itself to the subscriptions of the same process instead, in publish order, while every
publication still goes to the middleware for the other processes (the monitor's bag, the
launcher, ``ros2 topic echo``). So that a local subscription does not get it twice, the process's
Fast DDS participant ignores its own endpoints (the ``fastdds.ignore_local_endpoints`` property,
in a copy of the profile :func:`enable` writes): its subscriptions still appear in the ROS graph
and still receive from every other process.

What a local subscription gets is what the middleware would have given it: the messages of a
publisher whose QoS is compatible (rclpy's own check; a participant takes one type per topic), its
history depth kept (the oldest dropped first), the last ``depth`` messages of a transient-local
publisher when it joins late, bytes for a ``raw=True`` subscription and a message for a typed one,
and for a callback that takes the message info the publisher's sequence number and publication time.
It gets the publisher's object, not a copy: a node must not change a message once it has
published it (none of the stack's nodes does; each builds a new one per publication).

Deliveries run in the executor's thread: :class:`~acorn_ros.executor.LeanExecutor` waits with a
zero timeout while deliveries are due and serves up to :data:`DELIVERIES_PER_PASS` of them a
pass; a publication from another thread wakes its wait.
"""

from __future__ import annotations

import atexit
import contextlib
import itertools
import os
import shutil
import tempfile
import threading
import time
import xml.etree.ElementTree as ElementTree
from collections import deque
from hashlib import sha256
from pathlib import Path
from typing import Any

from acorn.errors import ConfigError

__all__ = ["IGNORE_LOCAL_ENDPOINTS", "IntraProcess", "RoutedPublisher", "active", "enable", "local_profile", "release_profile"]

#: The Fast DDS participant property that keeps a participant's readers from matching its own writers.
IGNORE_LOCAL_ENDPOINTS = "fastdds.ignore_local_endpoints"
#: Local deliveries served per executor pass before it looks at the middleware again (a chain of
#: local publications, the lockstep loop's sim -> policy -> noise -> sim, never ends by itself).
DELIVERIES_PER_PASS = 8

_PROFILES_NS = "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"
_active: IntraProcess | None = None
#: The private temp folder holding this process's profile copy until Fast DDS has read it.
_profile_dir: Path | None = None


def active() -> IntraProcess | None:
    """The process's intra-process delivery, or None when :func:`enable` was not called."""
    return _active


def enable(environ: Any = os.environ) -> IntraProcess:
    """Switch intra-process delivery on for the nodes this process builds from now on.

    Call before ``rclpy.init``: it points Fast DDS's profile variables at a copy of the profile in
    use (:data:`~acorn.launcher.config.PROFILE_VARIABLES`) with :data:`IGNORE_LOCAL_ENDPOINTS` set, which Fast DDS reads when it creates
    the participant. Raises :class:`ConfigError` under another middleware (the property is Fast
    DDS's; without it every local message would arrive twice).
    """
    global _active
    from acorn.launcher.config import PROFILE_VARIABLES

    rmw = environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    if rmw != "rmw_fastrtps_cpp":
        raise ConfigError(
            f"intra-process delivery needs rmw_fastrtps_cpp (RMW_IMPLEMENTATION is {rmw!r}): its participant "
            f"property {IGNORE_LOCAL_ENDPOINTS} keeps the middleware from delivering a second copy"
        )
    import rclpy

    if rclpy.ok():
        raise RuntimeError("intra_process.enable() after rclpy.init(): the participant already exists")
    source = next((environ[name] for name in PROFILE_VARIABLES if environ.get(name)), None)
    global _profile_dir
    if _profile_dir is None:
        try:
            _profile_dir = Path(tempfile.mkdtemp(prefix="acorn-fastdds-local-"))
        except OSError as error:
            raise ConfigError(f"cannot write the composed process's Fast DDS profile in {tempfile.gettempdir()}: "
                              f"{error} (free space there or point TMPDIR at a writable folder)") from error
        atexit.register(release_profile)  # a process that stops before its first node leaves nothing either
    profile = local_profile(Path(source) if source else None, _profile_dir)
    for name in PROFILE_VARIABLES:
        environ[name] = str(profile)
    if _active is None:
        _active = IntraProcess()
    return _active


def release_profile() -> None:
    """Remove this process's profile copy (:func:`enable`) once Fast DDS has read it, which it does
    when the first node creates the participant: nothing is left in the temp folder. No-op when
    :func:`enable` was not called or the copy is gone already."""
    global _profile_dir
    if _profile_dir is not None:
        shutil.rmtree(_profile_dir, ignore_errors=True)
        _profile_dir = None


def local_profile(source: Path | None, directory: Path | None = None) -> Path:
    """A copy of the Fast DDS profile ``source`` (none: an empty one) whose default participant
    profile has :data:`IGNORE_LOCAL_ENDPOINTS` set; written once per content, named by its hash."""
    ElementTree.register_namespace("", _PROFILES_NS)
    if source is None:
        root = ElementTree.Element(f"{{{_PROFILES_NS}}}profiles")
    else:
        try:
            root = ElementTree.parse(source).getroot()
        except (OSError, ElementTree.ParseError) as error:
            raise ConfigError(f"cannot read the Fast DDS profile {source}: {error}") from error
    participant = _default_participant(root, source)
    rtps = _child(participant, "rtps")
    properties = _child(_child(rtps, "propertiesPolicy"), "properties")
    for existing in properties.findall(f"{{{_PROFILES_NS}}}property"):
        name = existing.find(f"{{{_PROFILES_NS}}}name")
        if name is not None and name.text == IGNORE_LOCAL_ENDPOINTS:
            properties.remove(existing)
    entry = ElementTree.SubElement(properties, f"{{{_PROFILES_NS}}}property")
    ElementTree.SubElement(entry, f"{{{_PROFILES_NS}}}name").text = IGNORE_LOCAL_ENDPOINTS
    ElementTree.SubElement(entry, f"{{{_PROFILES_NS}}}value").text = "true"
    text = ElementTree.tostring(root, encoding="unicode", xml_declaration=True)
    path = (directory or Path(tempfile.gettempdir())) / f"acorn-fastdds-local-{sha256(text.encode()).hexdigest()[:16]}.xml"
    if not path.exists():
        partial = path.with_name(f"{path.name}.{os.getpid()}.partial")
        try:
            partial.write_text(text, encoding="utf-8")
            os.replace(partial, path)
        except OSError as error:
            with contextlib.suppress(OSError):
                partial.unlink()
            raise ConfigError(
                f"cannot write the composed process's Fast DDS profile {path}: {error} "
                f"(free space there or point TMPDIR at a writable folder)"
            ) from error
    return path


def _default_participant(root: ElementTree.Element, source: Path | None) -> ElementTree.Element:
    profiles = root if root.tag == f"{{{_PROFILES_NS}}}profiles" else root.find(f".//{{{_PROFILES_NS}}}profiles")
    if profiles is None:
        raise ConfigError(f"the Fast DDS profile {source} has no <profiles> element")
    participants = profiles.findall(f"{{{_PROFILES_NS}}}participant")
    for participant in participants:
        if participant.get("is_default_profile") == "true":
            return participant
    participant = ElementTree.SubElement(profiles, f"{{{_PROFILES_NS}}}participant")
    participant.set("profile_name", "acorn_intra_process")
    participant.set("is_default_profile", "true")
    return participant


def _child(parent: ElementTree.Element, name: str) -> ElementTree.Element:
    found = parent.find(f"{{{_PROFILES_NS}}}{name}")
    return found if found is not None else ElementTree.SubElement(parent, f"{{{_PROFILES_NS}}}{name}")


class _Local:
    """One local subscription: its rclpy Subscription and the messages waiting for it."""

    __slots__ = ("subscription", "topic", "waiting", "with_info")

    def __init__(self, subscription: Any, topic: str) -> None:
        self.subscription = subscription
        self.topic = topic
        depth = subscription.qos_profile.depth if _keeps_last(subscription.qos_profile) else None
        self.waiting: deque[Any] = deque(maxlen=depth or None)
        self.with_info = subscription._callback_type is subscription.CallbackType.WithMessageInfo


def _keeps_last(qos: Any) -> bool:
    from rclpy.qos import HistoryPolicy

    return bool(qos.history != HistoryPolicy.KEEP_ALL)


class RoutedPublisher:
    """An rclpy publisher of a composed process: :meth:`publish` writes to the middleware, then
    queues the same message for the process's own subscriptions (:meth:`IntraProcess.publish`).
    Everything else (``topic_name``, ``get_subscription_count``, ``qos_profile`` ...) is the
    wrapped rclpy publisher's, which :attr:`publisher` returns (to destroy it)."""

    def __init__(self, publisher: Any, route: Any) -> None:
        self.publisher = publisher
        self._route = route

    def publish(self, message: Any) -> None:
        self.publisher.publish(message)
        self._route(message)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.publisher, name)


class IntraProcess:
    """The publishers and subscriptions of this process's nodes by topic, and the deliveries due."""

    def __init__(self) -> None:
        self._subscriptions: dict[str, list[_Local]] = {}
        self._publishers: dict[int, tuple[Any, str, deque[Any] | None]] = {}  # id -> (publisher, topic, history)
        self._order: deque[_Local] = deque()  # one entry per delivery due, in publish order
        self._lock = threading.Lock()
        self._thread: int | None = None
        self._wake: Any = None
        self._compatibility: dict[tuple[int, int], bool] = {}  # (publisher id, subscription id) -> QoS compatible

    # -- registration (StackNode) --------------------------------------------------------------

    def add_publisher(self, publisher: Any) -> RoutedPublisher:
        """Route ``publisher``'s messages to this process's subscriptions as well as the middleware:
        the returned :class:`RoutedPublisher` is what the node publishes through (rclpy's publisher
        object is left as it is)."""
        from rclpy.qos import DurabilityPolicy

        qos = publisher.qos_profile
        history: deque[Any] | None = deque(maxlen=qos.depth or None) if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL else None
        topic = publisher.topic_name
        self._publishers[id(publisher)] = (publisher, topic, history)
        sequence = itertools.count(1)  # the writer's publication sequence numbers, as the middleware counts

        def route(message: Any) -> None:
            self.publish(publisher, topic, message, history, next(sequence))

        return RoutedPublisher(publisher, route)

    def add_subscription(self, subscription: Any) -> None:
        """Deliver this process's publications on the topic to ``subscription`` (and, when it is
        transient local, what a transient-local publisher of the topic still holds)."""
        from rclpy.qos import DurabilityPolicy

        local = _Local(subscription, subscription.topic_name)
        with self._lock:
            self._subscriptions.setdefault(local.topic, []).append(local)
            if subscription.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                for publisher, topic, history in self._publishers.values():
                    if topic == local.topic and history and self._matches(publisher, subscription):
                        for message, number, stamp_ns in history:
                            self._queue(local, self._convert(publisher, subscription, message, {}), number, stamp_ns)
        self._notify()

    def remove(self, entity: Any) -> None:
        """Forget a destroyed publisher or subscription."""
        with self._lock:
            self._publishers.pop(id(entity), None)
            self._compatibility = {key: value for key, value in self._compatibility.items() if id(entity) not in key}
            for topic, locals_ in list(self._subscriptions.items()):
                kept = [local for local in locals_ if local.subscription is not entity]
                if kept:
                    self._subscriptions[topic] = kept
                else:
                    del self._subscriptions[topic]
            self._order = deque(local for local in self._order if local.subscription is not entity)

    # -- delivery ------------------------------------------------------------------------------

    def publish(self, publisher: Any, topic: str, message: Any, history: deque[Any] | None, sequence: int) -> None:
        """Queue ``message`` (the publisher's ``sequence``-th) for every compatible local subscription of ``topic``."""
        stamp_ns = time.time_ns()
        if history is not None:
            history.append((message, sequence, stamp_ns))
        locals_ = self._subscriptions.get(topic)
        if not locals_:
            return
        converted: dict[bool, Any] = {}
        with self._lock:
            for local in locals_:
                if self._matches(publisher, local.subscription):
                    self._queue(local, self._convert(publisher, local.subscription, message, converted), sequence, stamp_ns)
        self._notify()

    @property
    def pending(self) -> bool:
        return bool(self._order)

    def attach(self, wake: Any) -> None:
        """The executor that delivers: ``wake()`` makes its wait return (for another thread's publication)."""
        self._thread = threading.get_ident()
        self._wake = wake

    def deliver(self, call: Any, limit: int = DELIVERIES_PER_PASS) -> int:
        """Run up to ``limit`` due deliveries with ``call(callback, *args)``; how many ran."""
        ran = 0
        while ran < limit:
            with self._lock:
                if not self._order:
                    break
                local = self._order.popleft()
                if not local.waiting:
                    continue  # dropped by its history depth
                message, sequence, stamp_ns = local.waiting.popleft()
            ran += 1
            if local.with_info:
                call(local.subscription.callback, message, _message_info(sequence, stamp_ns))
            else:
                call(local.subscription.callback, message)
        return ran

    def _queue(self, local: _Local, message: Any, sequence: int, stamp_ns: int) -> None:
        local.waiting.append((message, sequence, stamp_ns))
        self._order.append(local)

    def _notify(self) -> None:
        if self._wake is not None and threading.get_ident() != self._thread:
            self._wake()

    def _matches(self, publisher: Any, subscription: Any) -> bool:
        """Whether the middleware would match the two (rclpy's QoS check, once per pair)."""
        key = (id(publisher), id(subscription))
        compatible = self._compatibility.get(key)
        if compatible is None:
            from rclpy.qos import QoSCompatibility, qos_check_compatible

            compatibility, _reason = qos_check_compatible(publisher.qos_profile, subscription.qos_profile)
            compatible = self._compatibility[key] = compatibility != QoSCompatibility.ERROR
        return compatible

    @staticmethod
    def _convert(publisher: Any, subscription: Any, message: Any, converted: dict[bool, Any]) -> Any:
        """The message as the subscription takes it: bytes when ``raw``, else a message object."""
        raw = bool(subscription.raw)
        if raw not in converted:
            if raw == isinstance(message, bytes):
                converted[raw] = message
            elif raw:
                from rclpy.serialization import serialize_message

                converted[raw] = serialize_message(message)
            else:
                from rclpy.serialization import deserialize_message

                converted[raw] = deserialize_message(message, subscription.msg_type)
        return converted[raw]


def _message_info(sequence: int, stamp_ns: int) -> dict[str, int | None]:
    """What rclpy's ``take_message`` gives a ``MessageInfo`` callback (the publication time for both
    times; rclpy gives no reception sequence number either)."""
    return {
        "source_timestamp": stamp_ns,
        "received_timestamp": stamp_ns,
        "publication_sequence_number": sequence,
        "reception_sequence_number": None,
    }
