"""rosbag2 files (MCAP or sqlite3) read and written with the ``rosbags`` library; no rclpy here.

* :class:`BagWriter` writes a rosbag2 directory (metadata version 9, as Jazzy
  writes it): ``metadata.yaml`` and one ``<name>.mcap`` (or ``.db3``).  Every
  topic carries its message type, the full message definition (the MCAP
  schema, ``ros2msg``), the RIHS01 type hash and the QoS profiles its
  publishers offered (``offered_qos_profiles``), so ``ros2 bag info`` and
  ``ros2 bag play`` accept it and ``play`` replays latched topics latched.
  Messages are written as the serialized CDR bytes they arrived in (nothing is
  re-encoded).
* :func:`open_reader` opens any rosbag2 (MCAP or sqlite3) or ROS 1 bag
  (rosbags' ``AnyReader``); :func:`messages` yields ``(topic, msgtype,
  stamp_ns, raw_bytes)`` in time order; :func:`is_latched` says whether a
  recorded topic was offered TRANSIENT_LOCAL.

Types the library's Jazzy type store does not know are taken from the
``share/<package>/msg/<Type>.msg`` files of the ROS installation.
"""
import os
import sys
from pathlib import Path

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

STORAGES = ('mcap', 'sqlite3')
BAG_VERSION = 9          # rosbag2 metadata version of ROS 2 Jazzy


class BagError(ValueError):
    """A bag that cannot be read or written as asked (the message says why)."""


_STORE = None


def typestore():
    """The Jazzy type store (created once)."""
    global _STORE
    if _STORE is None:
        from rosbags.typesys import Stores, get_typestore
        _STORE = get_typestore(Stores.ROS2_JAZZY)
    return _STORE


def _share_dirs():
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p] + [sys.prefix]
    return [Path(p) / 'share' for p in prefixes]


def _register_from_share(msgtype):
    """Register ``pkg/msg/Name`` from a ``share/pkg/msg/Name.msg`` file; False if there is none."""
    from rosbags.typesys import get_types_from_msg
    pkg, _, name = msgtype.split('/')
    for share in _share_dirs():
        path = share / pkg / 'msg' / f'{name}.msg'
        if path.is_file():
            typestore().register(get_types_from_msg(path.read_text(), msgtype))
            return True
    return False


def definition(msgtype):
    """(message definition text, RIHS01 hash) of a type such as ``std_msgs/msg/String``."""
    store = typestore()
    if msgtype not in store.fielddefs and not _register_from_share(msgtype):
        raise BagError(f"no message definition for type '{msgtype}' (not in the Jazzy type store "
                       'and no share/<package>/msg file found)')
    try:
        text, _ = store.generate_msgdef(msgtype, ros_version=2)
        return text, store.hash_rihs01(msgtype)
    except Exception as exc:        # a dependency the store does not know
        raise BagError(f"cannot build the message definition of '{msgtype}': {exc}") from None


def message_class(msgtype):
    """The Python message class of ``pkg/msg/Name`` (ImportError/AttributeError if not installed)."""
    import importlib
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def _time(ns):
    sec, nsec = divmod(int(ns), 1_000_000_000)
    return QosTime(int(sec), int(nsec))


def qos(history, depth, reliability, durability, liveliness=1, deadline_ns=0, lifespan_ns=0,
        lease_ns=0, avoid_ros_namespace_conventions=False):
    """A rosbags ``Qos`` from rmw enum values (as rclpy's QoSProfile holds them) and durations in ns."""
    return Qos(QosHistory(int(history)), int(depth), QosReliability(int(reliability)),
               QosDurability(int(durability)), _time(deadline_ns), _time(lifespan_ns),
               QosLiveliness(int(liveliness)), _time(lease_ns), bool(avoid_ros_namespace_conventions))


class BagWriter:
    """A new rosbag2 directory; topics are added once, messages are serialized bytes.

    ``path`` must not exist (as with ``ros2 bag record``).  Call :meth:`close`
    (or use it as a context manager): only then are the MCAP summary and
    ``metadata.yaml`` written.
    """

    def __init__(self, path, storage='mcap', custom_data=None):
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
        if storage not in STORAGES:
            raise BagError(f"storage must be one of {', '.join(STORAGES)}, got '{storage}'")
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self.path = Path(path)
        try:
            self._w = Writer(self.path, version=BAG_VERSION, storage_plugin=plugin)
            for k, v in (custom_data or {}).items():
                self._w.set_custom_data(str(k), str(v))
            self._w.open()
        except WriterError as exc:
            raise BagError(str(exc)) from None
        self._conns = {}
        self.counts = {}
        self.closed = False

    def add_topic(self, topic, msgtype, offered_qos=()):
        """Register a topic (once) with its type and offered QoS profiles (rosbags ``Qos``)."""
        if topic in self._conns:
            return
        text, rihs = definition(msgtype)
        self._conns[topic] = self._w.add_connection(topic, msgtype, msgdef=text, rihs01=rihs,
                                                    offered_qos_profiles=list(offered_qos))
        self.counts[topic] = 0

    def has_topic(self, topic):
        return topic in self._conns

    def write(self, topic, stamp_ns, data):
        """Append one serialized message received at ``stamp_ns`` (ns since the epoch)."""
        self._w.write(self._conns[topic], int(stamp_ns), bytes(data))
        self.counts[topic] += 1

    def close(self):
        if not self.closed:
            self.closed = True
            self._w.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def open_reader(path):
    """An opened rosbags ``AnyReader`` for a rosbag2 directory (MCAP or sqlite3) or a ROS 1 bag.

    Raises :class:`BagError` with the reason if it is not a readable bag.
    """
    from rosbags.highlevel import AnyReader, AnyReaderError
    p = Path(path)
    if not p.exists():
        raise BagError(f'{path}: no such bag')
    try:
        reader = AnyReader([p], default_typestore=typestore())
        reader.open()
    except (AnyReaderError, OSError, ValueError, KeyError) as exc:
        raise BagError(f'{path}: not a readable rosbag ({exc})') from None
    return reader


def messages(reader, topics=None):
    """(topic, msgtype, stamp_ns, raw bytes) in time order, for ``topics`` (None: all)."""
    conns = [c for c in reader.connections if topics is None or c.topic in topics]
    for conn, stamp, raw in reader.messages(connections=conns):
        yield conn.topic, conn.msgtype, stamp, raw


def offered_qos(reader, topic):
    """The QoS profiles recorded for ``topic`` (all its connections)."""
    out = []
    for c in reader.connections:
        if c.topic == topic:
            out.extend(getattr(c.ext, 'offered_qos_profiles', []) or [])
    return out


def is_latched(profiles):
    """A topic whose every recorded publisher offered TRANSIENT_LOCAL (``ros2 bag play`` replays it so)."""
    return bool(profiles) and all(p.durability == QosDurability.TRANSIENT_LOCAL for p in profiles)


def is_best_effort(profiles):
    """A topic any of whose recorded publishers offered BEST_EFFORT."""
    return any(p.reliability == QosReliability.BEST_EFFORT for p in profiles)
