"""One change to rospy's publishing, for the franka_control process.

rospy (1.15) hands each message of a publisher with a queue to each subscriber's connection
through ``QueuedConnection.write_data``, which appends it to the connection's queue, wakes the
connection's writer thread and then calls ``time.sleep(0)`` "to yield the rest of the thread
quantum".  In franka_control the 1 kHz loop always wants the interpreter, so every such yield
hands it to the loop and the publishing thread waits a switch interval to get it back: one
/clock message to six subscribers was ~23 thread switches and ~0.5 ms of CPU (measured with
``tools/node_threads.py``).  The writer thread is woken by the notify whether or not the
publisher yields, so :func:`publish_without_yield` replaces ``write_data`` by the same code
without the sleep.  It patches only the rospy it was written against: if ``write_data`` is not
the code expected, it leaves rospy alone and says so.
"""

from __future__ import annotations

import ast
import hashlib
import inspect
import logging
import textwrap

log = logging.getLogger("rosout")


def _write_data(self, data):
    """rospy's ``QueuedConnection.write_data`` (1.15) without its ``time.sleep(0)``."""
    with self._lock:
        # an error of the writer thread is raised here, as rospy does
        if self._error:
            error = self._error
            self._error = None
            raise error
        if self._queue_size > 0 and len(self._queue) == self._queue_size:
            del self._queue[0]
        self._queue.append(data)
        self._cond_data_available.notify()
    return True


_write_data._franka_pi_patch = True


def _tree(src: str) -> ast.FunctionDef:
    return ast.parse(textwrap.dedent(src)).body[0]


def _rospy_tree() -> str:
    """rospy 1.15's ``QueuedConnection.write_data`` (ros_comm 1.15.x, Debian 12 and Noetic) as a
    syntax tree: :func:`_write_data` with ``time.sleep(0)`` before its ``return True`` (under the
    name write_data, without the docstring)."""
    fn = _tree(inspect.getsource(_write_data))
    fn.name = "write_data"
    body = fn.body[1:] if isinstance(fn.body[0], ast.Expr) and isinstance(fn.body[0].value, ast.Constant) else fn.body
    fn.body = body[:-1] + [ast.parse("time.sleep(0)").body[0]] + body[-1:]
    return ast.dump(fn)


def _source_as_expected(fn) -> bool:
    """True when ``fn`` is rospy 1.15's write_data (:func:`_rospy_tree`): the same syntax tree, so
    the same statements at the same nesting (comments and layout aside)."""
    try:
        return ast.dump(_tree(inspect.getsource(fn))) == _rospy_tree()
    except (OSError, TypeError, SyntaxError, IndexError):
        return False


def source_digest(fn) -> str:
    """SHA-256 of a function's source (for the log line when the patch is not applied)."""
    try:
        return hashlib.sha256(inspect.getsource(fn).encode()).hexdigest()[:12]
    except (OSError, TypeError):
        return "?"


def publish_without_yield(queued_connection=None) -> bool:
    """Patch ``QueuedConnection.write_data`` (see the module's text); True when patched (now or
    before), False when rospy's code is not the one expected (then nothing is changed)."""
    if queued_connection is None:
        from rospy.impl.tcpros_pubsub import QueuedConnection as queued_connection
    current = queued_connection.write_data
    if getattr(current, "_franka_pi_patch", False):
        return True
    if not _source_as_expected(current):
        log.warning("franka_control: rospy's QueuedConnection.write_data is not the code of rospy 1.15 (source "
                    "%s): publishing left as it is (each publish yields the interpreter)", source_digest(current))
        return False
    queued_connection.write_data = _write_data
    return True
