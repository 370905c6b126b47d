"""A small NodeHandle abstraction so controllers can be tested without a roscore.

Controllers receive two handles in ``init``: ``root_nh`` (the node's namespace) and
``controller_nh`` (``/<controller name>``).  Both offer parameters, subscribers, publishers,
action servers (actionlib's ``ActionServer``: goal and cancel callbacks get goal handles) and
dynamic_reconfigure servers.  :class:`RosNodeHandle` maps them to rospy; :class:`FakeNodeHandle`
keeps parameters in a dict, delivers published messages to in-process subscribers, and lets a
test send goals (:meth:`FakeNodeHandle.send_goal`, :class:`FakeGoalHandle`) and reconfigure
requests (:meth:`FakeNodeHandle.reconfigure`).  Everything a handle made is released by its
``shutdown`` (the manager calls it when the controller is unloaded); ``own(obj)`` adds any
object with an ``unregister()`` method to that list.
"""

from __future__ import annotations

import threading

from ..ros_timer import survive_time_jumps

_MISSING = object()

# actionlib_msgs/GoalStatus values.
PENDING, ACTIVE, PREEMPTED, SUCCEEDED, ABORTED, REJECTED, RECALLED = 0, 1, 2, 3, 4, 5, 8
TERMINAL_STATUSES = (PREEMPTED, SUCCEEDED, ABORTED, REJECTED, RECALLED)


class ParameterError(KeyError):
    """A required parameter is missing or has the wrong type (the message names it)."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable
        return str(self.args[0]) if self.args else ""


def _join(ns: str, name: str) -> str:
    if name.startswith("/"):
        return name
    ns = ns.rstrip("/")
    return f"{ns}/{name}" if ns else f"/{name}"


class NodeHandleBase:
    def __init__(self, namespace: str = "/"):
        self.namespace = namespace if namespace.startswith("/") else "/" + namespace

    def resolve(self, name: str) -> str:
        return _join(self.namespace, name)

    def child(self, sub: str) -> NodeHandleBase:  # pragma: no cover - implemented below
        raise NotImplementedError

    def scoped(self) -> NodeHandleBase:  # pragma: no cover - implemented below
        """A handle on the same namespace whose subscribers and publishers are its own, so
        ``shutdown`` of it unregisters exactly those (the manager gives one to each controller)."""
        raise NotImplementedError

    def get_param(self, name: str, default=_MISSING):
        raise NotImplementedError  # pragma: no cover

    def has_param(self, name: str) -> bool:
        return self.get_param(name, _MISSING) is not _MISSING

    def require_param(self, name: str):
        value = self.get_param(name, _MISSING)
        if value is _MISSING:
            raise ParameterError(f"parameter {self.resolve(name)} is not set")
        return value

    def subscribe(self, topic: str, msg_type, callback, queue_size: int = 10, tcp_nodelay: bool = False):
        raise NotImplementedError  # pragma: no cover

    def advertise(self, topic: str, msg_type, queue_size: int = 10, latch: bool = False):
        raise NotImplementedError  # pragma: no cover

    def action_server(self, name: str, action_spec, goal_cb, cancel_cb):
        """An actionlib ActionServer on ``name`` (started); callbacks get goal handles."""
        raise NotImplementedError  # pragma: no cover

    def reconfigure_server(self, name: str, config_type, callback):
        """A dynamic_reconfigure server on ``name`` for a generated ``<name>Config`` module;
        ``callback(config, level)`` returns the configuration to keep (as dynamic_reconfigure)."""
        raise NotImplementedError  # pragma: no cover

    def own(self, obj) -> None:
        """Release ``obj`` (anything with ``unregister()``) in :meth:`shutdown`."""
        self._owned.append(obj)


class _Unregister:
    """Adapts a release function to the ``unregister()`` the handles call in shutdown."""

    def __init__(self, fn):
        self._fn = fn

    def unregister(self) -> None:
        fn, self._fn = self._fn, None
        if fn is not None:
            fn()


class RosNodeHandle(NodeHandleBase):
    """rospy-backed handle.  Subscribers/publishers are unregistered by ``shutdown``."""

    def __init__(self, namespace: str = "/"):
        super().__init__(namespace)
        self._owned: list = []

    def child(self, sub: str) -> RosNodeHandle:
        return RosNodeHandle(self.resolve(sub))

    def scoped(self) -> RosNodeHandle:
        return RosNodeHandle(self.namespace)

    def get_param(self, name: str, default=_MISSING):
        import rospy

        key = self.resolve(name)
        if default is _MISSING:
            if not rospy.has_param(key):
                return _MISSING
            return rospy.get_param(key)
        return rospy.get_param(key, default)

    def subscribe(self, topic, msg_type, callback, queue_size=10, tcp_nodelay=False):
        import rospy

        sub = rospy.Subscriber(self.resolve(topic), msg_type, callback, queue_size=queue_size,
                               tcp_nodelay=tcp_nodelay)
        self._owned.append(sub)
        return sub

    def advertise(self, topic, msg_type, queue_size=10, latch=False):
        import rospy

        pub = rospy.Publisher(self.resolve(topic), msg_type, queue_size=queue_size, latch=latch)
        self._owned.append(pub)
        return pub

    def action_server(self, name, action_spec, goal_cb, cancel_cb):
        import actionlib

        server = actionlib.ActionServer(self.resolve(name), action_spec, goal_cb, cancel_cb, auto_start=False)
        server.start()
        survive_time_jumps(server, name=f"{self.resolve(name)}/status")
        self._owned.append(_Unregister(server.stop))
        return server

    def reconfigure_server(self, name, config_type, callback):
        from dynamic_reconfigure.server import Server

        server = Server(config_type, callback, namespace=self.resolve(name))

        def release():
            server.descr_topic.unregister()
            server.update_topic.unregister()
            server.set_service.shutdown()

        self._owned.append(_Unregister(release))
        return server

    def shutdown(self) -> None:
        for item in self._owned:
            try:
                item.unregister()
            except Exception:  # noqa: BLE001 - best effort at teardown
                pass
        self._owned = []


class _FakeBus:
    def __init__(self):
        self.subscribers: dict = {}
        self.published: dict = {}
        self.action_servers: dict = {}
        self.reconfigure_servers: dict = {}


class _FakePublisher:
    def __init__(self, bus: _FakeBus, topic: str):
        self._bus, self.topic = bus, topic

    def publish(self, msg) -> None:
        self._bus.published.setdefault(self.topic, []).append(msg)
        for cb in list(self._bus.subscribers.get(self.topic, [])):
            cb(msg)

    def get_num_connections(self) -> int:
        return len(self._bus.subscribers.get(self.topic, []))

    def unregister(self) -> None:
        pass


class _FakeSubscriber:
    def __init__(self, bus: _FakeBus, topic: str, cb):
        self._bus, self.topic, self._cb = bus, topic, cb

    def unregister(self) -> None:
        subs = self._bus.subscribers.get(self.topic, [])
        if self._cb in subs:
            subs.remove(self._cb)


class FakeGoalHandle:
    """An actionlib ServerGoalHandle stand-in: records the status, result and feedback; a test
    waits for the end with :meth:`wait`.  ``id`` is unique per handle."""

    _ids = iter(range(1, 1 << 62))

    def __init__(self, goal):
        self.goal = goal
        self.id = f"fake-goal-{next(self._ids)}"
        self.status = PENDING
        self.result = None
        self.text = ""
        self.feedback: list = []
        self.history: list = [PENDING]
        self._done = threading.Event()
        self._lock = threading.Lock()

    def get_goal(self):
        return self.goal

    def get_goal_id(self):
        from types import SimpleNamespace

        return SimpleNamespace(id=self.id)

    def get_goal_status(self):
        from types import SimpleNamespace

        return SimpleNamespace(status=self.status, text=self.text)

    def _set(self, status, result=None, text="", allowed=()):
        with self._lock:
            if self.status not in allowed:
                raise RuntimeError(f"goal {self.id}: status {self.status} cannot become {status}")
            self.status, self.text = status, text
            if result is not None:
                self.result = result
            self.history.append(status)
            if status in TERMINAL_STATUSES:
                self._done.set()

    def set_accepted(self, text=""):
        self._set(ACTIVE, None, text, (PENDING,))

    def set_rejected(self, result=None, text=""):
        self._set(REJECTED, result, text, (PENDING,))

    def set_succeeded(self, result=None, text=""):
        self._set(SUCCEEDED, result, text, (ACTIVE,))

    def set_aborted(self, result=None, text=""):
        self._set(ABORTED, result, text, (PENDING, ACTIVE))

    def set_canceled(self, result=None, text=""):
        with self._lock:
            status = self.status
        self._set(RECALLED if status == PENDING else PREEMPTED, result, text, (PENDING, ACTIVE))

    def publish_feedback(self, feedback):
        self.feedback.append(feedback)

    def wait(self, timeout: float = 10.0) -> bool:
        """Until the goal reaches a terminal status (wall clock); False on timeout."""
        return self._done.wait(timeout)


class FakeActionServer:
    def __init__(self, goal_cb, cancel_cb):
        self.goal_cb, self.cancel_cb = goal_cb, cancel_cb
        self.stopped = False

    def unregister(self) -> None:
        self.stopped = True


class FakeReconfigureServer:
    """dynamic_reconfigure's Server without ROS: the defaults are applied at creation (level
    ~0); :meth:`update_configuration` clamps to the type's range and calls the callback."""

    def __init__(self, config_type, callback):
        self.type = config_type
        self.callback = callback
        self.config = self._change(dict(config_type.defaults), ~0)

    def _change(self, config, level):
        out = self.callback(dict(config), level)
        if out is None:
            raise RuntimeError("reconfigure callback returned None")
        self.config = dict(out)
        return self.config

    def update_configuration(self, changes: dict) -> dict:
        new = dict(self.config)
        new.update(changes)
        for k, v in new.items():
            lo, hi = self.type.min.get(k, ""), self.type.max.get(k, "")
            if hi != "" and v > hi:
                new[k] = hi
            elif lo != "" and v < lo:
                new[k] = lo
        return self._change(new, 0)

    def unregister(self) -> None:
        pass


class FakeNodeHandle(NodeHandleBase):
    """In-process handle for tests: ``params`` is a flat dict of absolute names to values
    (nested dicts are also looked up, as the parameter server does)."""

    def __init__(self, namespace: str = "/", params: dict | None = None, bus: _FakeBus | None = None):
        super().__init__(namespace)
        self.params = params if params is not None else {}
        self.bus = bus if bus is not None else _FakeBus()
        self._owned: list = []

    def child(self, sub: str) -> FakeNodeHandle:
        return FakeNodeHandle(self.resolve(sub), self.params, self.bus)

    def scoped(self) -> FakeNodeHandle:
        return FakeNodeHandle(self.namespace, self.params, self.bus)

    def get_param(self, name: str, default=_MISSING):
        key = self.resolve(name)
        if key in self.params:
            return self.params[key]
        # nested lookup: "/a/b/c" in {"/a": {"b": {"c": 1}}}
        parts = [p for p in key.split("/") if p]
        for i in range(len(parts), 0, -1):
            head = "/" + "/".join(parts[:i])
            if head in self.params:
                node = self.params[head]
                for p in parts[i:]:
                    if not isinstance(node, dict) or p not in node:
                        return default
                    node = node[p]
                return node
        return default

    def set_param(self, name: str, value) -> None:
        self.params[self.resolve(name)] = value

    def subscribe(self, topic, msg_type, callback, queue_size=10, tcp_nodelay=False):
        t = self.resolve(topic)
        self.bus.subscribers.setdefault(t, []).append(callback)
        sub = _FakeSubscriber(self.bus, t, callback)
        self._owned.append(sub)
        return sub

    def advertise(self, topic, msg_type, queue_size=10, latch=False):
        return _FakePublisher(self.bus, self.resolve(topic))

    def action_server(self, name, action_spec, goal_cb, cancel_cb):
        server = FakeActionServer(goal_cb, cancel_cb)
        self.bus.action_servers[self.resolve(name)] = server
        self._owned.append(server)
        return server

    def reconfigure_server(self, name, config_type, callback):
        server = FakeReconfigureServer(config_type, callback)
        self.bus.reconfigure_servers[self.resolve(name)] = server
        self._owned.append(server)
        return server

    def send_goal(self, name: str, goal) -> FakeGoalHandle:
        """Send ``goal`` to the action server ``name`` as a client would (test helper)."""
        server = self.bus.action_servers[self.resolve(name)]
        gh = FakeGoalHandle(goal)
        server.goal_cb(gh)
        return gh

    def cancel_goal(self, name: str, gh: FakeGoalHandle) -> None:
        self.bus.action_servers[self.resolve(name)].cancel_cb(gh)

    def reconfigure(self, name: str, **changes) -> dict:
        """A dynamic_reconfigure client's update_configuration (test helper)."""
        return self.bus.reconfigure_servers[self.resolve(name)].update_configuration(changes)

    def publish(self, topic: str, msg) -> None:
        """Deliver ``msg`` to subscribers of ``topic`` (test helper)."""
        _FakePublisher(self.bus, self.resolve(topic)).publish(msg)

    def published(self, topic: str) -> list:
        return self.bus.published.get(self.resolve(topic), [])

    def shutdown(self) -> None:
        for item in self._owned:
            item.unregister()
        self._owned = []
