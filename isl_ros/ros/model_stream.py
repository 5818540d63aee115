"""The learned model on the wire (``wire.LEARNED_MODEL``) and on disk, for consumers that follow it.

Contract (``msgs_doc/compensator.md``): topic ``isl/model``,
``std_msgs/UInt8MultiArray`` whose ``data`` is the bytes of a model file (the
npz the learner checkpoints, ``isl_ros/learners/model_file.py``), ``layout``
empty, QoS ``wire.LATCHED`` (a late joiner gets the last model).

* :class:`ModelPublisher` (the learner): on every checkpoint (the bytes of the
  file just written) and, while the model changes, at most every ``period``
  seconds (the model serialised by the same writer).
* :class:`ModelFollower` (compensator, babbler replicas): every message is
  loaded through exactly the validation of a file (``load_learner`` on
  :class:`~isl_ros.learners.model_file.ModelBytes`) and then ``accept``-ed; a bad
  one is counted, logged and dropped, the last good model stays in use.
* :class:`ModelFileWatcher`: the same for a file that is replaced on disk
  (atomically, by a checkpoint): polled every ``period`` seconds.
"""
import os
import tempfile
from dataclasses import dataclass, field
from typing import Any

from std_msgs.msg import UInt8MultiArray

from isl_ros import wire
from isl_ros.learners import load_learner
from isl_ros.learners.model_file import ModelBytes

_TMP_DIR = '/dev/shm' if os.path.isdir('/dev/shm') and os.access('/dev/shm', os.W_OK) else None


@dataclass
class LoadedModel:
    """A model that passed validation, with where it came from."""

    model: Any
    source: str                 # 'file:<path>' or 'topic:<resolved name>'
    revision: int               # 1, 2, ... per follower
    meta: dict = field(default_factory=dict)

    @property
    def samples(self):
        return self.meta.get('samples_applied')


def model_bytes(model, meta=None):
    """The bytes of the model file ``model.save(path, meta)`` writes (the one writer)."""
    with tempfile.TemporaryDirectory(prefix='isl_model_', dir=_TMP_DIR) as d:
        path = os.path.join(d, 'model.npz')
        model.save(path, meta=meta)
        with open(path, 'rb') as fh:
            return fh.read()


def load_model_bytes(data, name='<model bytes>'):
    """A learner from a model file's bytes; ValueError exactly as for a bad file."""
    return load_learner(ModelBytes(data, name))


def _change_key(meta):
    meta = meta or {}
    return (meta.get('samples_applied'), len(meta.get('relations') or ()), meta.get('n_joints'))


class ModelPublisher:
    """Publishes the learner's model on ``wire.LEARNED_MODEL`` (latched).

    ``snapshot()`` returns ``(model, meta)`` or None (no model yet).  With
    ``period`` > 0 a timer publishes it whenever it changed (samples applied,
    relations) and someone subscribes, at most every ``period`` seconds;
    :meth:`publish_file` publishes a checkpoint just written.
    """

    def __init__(self, node, period, snapshot, topic=wire.LEARNED_MODEL):
        self._node, self._snapshot = node, snapshot
        self.pub = node.create_publisher(UInt8MultiArray, topic, wire.LATCHED)
        self.published = 0
        self._key = None
        if period > 0:
            node.create_timer(float(period), self._tick)

    def publish_bytes(self, data, key=None):
        msg = UInt8MultiArray()
        msg.data = bytes(data)
        self.pub.publish(msg)
        self.published += 1
        self._key = key

    def publish_file(self, path):
        """Publish the model file at ``path`` (call right after a checkpoint wrote it)."""
        snap = self._snapshot()
        with open(path, 'rb') as fh:
            self.publish_bytes(fh.read(), None if snap is None else _change_key(snap[1]))

    def _tick(self):
        if self.pub.get_subscription_count() == 0:
            return
        snap = self._snapshot()
        if snap is None:
            return
        model, meta = snap
        key = _change_key(meta)
        if key != self._key:
            self.publish_bytes(model_bytes(model, meta), key)


class _Follow:
    """Shared by the followers: validate, count, hand over."""

    def __init__(self, node, on_model, accept):
        self._node, self._on_model, self._accept = node, on_model, accept
        self.revision = 0
        self.rejected = 0
        self.last_error = ''

    def _take(self, load, source):
        """Load (raises ValueError/OSError), ``accept`` it (raises ValueError), hand it over."""
        model = load()
        if self._accept is not None:
            self._accept(model)
        self.revision += 1
        loaded = LoadedModel(model, source, self.revision, dict(getattr(model, 'meta', {}) or {}))
        self._on_model(loaded)
        return loaded

    def _reject(self, source, exc):
        self.rejected += 1
        self.last_error = f'{source}: {exc}'
        self._node.get_logger().error(f'model from {source} rejected (#{self.rejected}): {exc}; '
                                      'the last good model stays in use')


class ModelFollower(_Follow):
    """Follows the live learner on ``wire.LEARNED_MODEL``: ``on_model(LoadedModel)`` per good model."""

    def __init__(self, node, on_model, accept=None, topic=wire.LEARNED_MODEL):
        super().__init__(node, on_model, accept)
        self.topic = node.resolve_topic_name(topic)
        self.sub = node.create_subscription(UInt8MultiArray, topic, self._on_msg, wire.LATCHED)

    def _on_msg(self, msg):
        source = f'topic:{self.topic}'
        try:
            self._take(lambda: load_model_bytes(msg.data, source), source)
        except (ValueError, OSError) as exc:
            self._reject(source, exc)


def _signature(path):
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_ino, st.st_size, st.st_mtime_ns


class ModelFileWatcher(_Follow):
    """A model file, reloaded when it changes on disk (polled every ``period`` s).

    :meth:`load_now` loads it at once and raises (ValueError/OSError) if it is
    missing or bad, so a node can refuse to start; later changes that fail are
    counted and logged and the last good model stays in use.
    """

    def __init__(self, node, path, on_model, accept=None, period=0.2):
        super().__init__(node, on_model, accept)
        self.path = os.path.abspath(path)
        self.source = f'file:{self.path}'
        self._sig = None
        node.create_timer(float(period), self._poll)

    def load_now(self):
        if not os.path.isfile(self.path):
            raise FileNotFoundError(f'{self.path}: no such model file')
        self._sig = _signature(self.path)
        return self._take(lambda: load_learner(self.path), self.source)

    def _poll(self):
        sig = _signature(self.path)
        if sig is None or sig == self._sig:
            return
        self._sig = sig
        try:
            self._take(lambda: load_learner(self.path), self.source)
        except (ValueError, OSError) as exc:
            self._reject(self.source, exc)
