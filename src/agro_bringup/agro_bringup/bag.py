"""rosbag2 bags: writing (MCAP, metadata.yaml version 9) and reading (MCAP and sqlite3).

A bag is a directory ``<dir>/`` holding ``metadata.yaml`` and ``<dir>_0.mcap`` (rosbag2's
layout, so ``ros2 bag info``/``play`` and Foxglove open it). Messages are stored as
serialized CDR bytes, exactly as received, one MCAP channel per topic with a ``ros2msg``
schema named ``pkg/msg/Type`` and the channel metadata ``offered_qos_profiles``.

Writing::

    with BagWriter('run1') as bag:
        bag.add_topic('/imu/data', 'sensor_msgs/msg/Imu', [SENSOR_QOS])
        bag.write('/imu/data', serialize_message(imu), log_time_ns)
        bag.flush()           # durable: a crash (even SIGKILL) loses nothing written so far

Reading (our bags, ``ros2 bag record`` bags in MCAP or sqlite3, single ``.mcap`` files,
and MCAP files cut short by a crash)::

    reader = BagReader('run1')
    reader.topics()                          # {'/imu/data': 'sensor_msgs/msg/Imu', ...}
    for topic, type_name, cdr, t_ns in reader.messages(['/imu/data']): ...
    for topic, msg, t_ns in reader.decoded(): ...   # rclpy message objects

Every failure to read a bag raises :class:`BagError` with a one-line message.
"""
from __future__ import annotations

import dataclasses
import datetime
import enum
import heapq
import io
import os
import sqlite3
import struct
import tempfile
import zlib
from collections.abc import Iterable, Iterator, Sequence
from typing import Any, BinaryIO, Optional

from mcap.writer import CompressionType, Writer as McapWriter
import yaml

from . import msgdefs

BAG_VERSION = 9
"""rosbag2 metadata version written (Jazzy)."""

ROS_DISTRO = 'jazzy'

MCAP_MAGIC = b'\x89MCAP0\r\n'

DURATION_INFINITE = {'sec': 9223372036, 'nsec': 854775807}
"""rmw's "infinite" duration, as rosbag2 records unset deadline/lifespan/lease."""

_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                4: 'best_available'}
_DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
               4: 'best_available'}
_LIVELINESS = {0: 'system_default', 1: 'automatic', 2: 'manual_by_node', 3: 'manual_by_topic',
               4: 'unknown', 5: 'best_available'}

QosDict = dict[str, Any]
"""One offered QoS profile in metadata.yaml v9 form (policy names, every key present)."""


class BagError(Exception):
    """A bag cannot be written or read. ``str(error)`` is a one-line explanation."""


@dataclasses.dataclass
class TopicInfo:
    """What a bag says about one topic."""

    name: str
    type_name: str                      # 'pkg/msg/Type'
    serialization_format: str = 'cdr'
    offered_qos_profiles: list[QosDict] = dataclasses.field(default_factory=list)
    message_count: int = 0


# --------------------------------------------------------------------------------------
# QoS profiles <-> metadata dictionaries

def _duration_dict(value: Any) -> dict[str, int]:
    """A {sec, nsec} dict from an rclpy Duration, a dict or None; 0 means infinite."""
    if value is None:
        return dict(DURATION_INFINITE)
    if isinstance(value, dict):
        sec, nsec = int(value.get('sec', 0)), int(value.get('nsec', 0))
    else:
        total_ns = int(value.nanoseconds)
        sec, nsec = divmod(total_ns, 1_000_000_000)
    if sec == 0 and nsec == 0:
        return dict(DURATION_INFINITE)
    return {'sec': sec, 'nsec': nsec}


def _policy_name(value: Any, names: dict[int, str]) -> str:
    if isinstance(value, str):
        return value.lower()
    if isinstance(value, enum.Enum):
        return value.name.lower()
    return names.get(int(value), 'unknown')


def qos_to_dict(profile: Any) -> QosDict:
    """A QoS profile (rclpy ``QoSProfile`` or a possibly partial dict, integer or named
    policies) as the complete metadata.yaml v9 dictionary."""
    get = profile.get if isinstance(profile, dict) else (lambda k, d=None: getattr(
        profile, k, d))
    return {
        'history': _policy_name(get('history', 'keep_last'), _HISTORY),
        'depth': int(get('depth', 0) or 0),
        'reliability': _policy_name(get('reliability', 'reliable'), _RELIABILITY),
        'durability': _policy_name(get('durability', 'volatile'), _DURABILITY),
        'deadline': _duration_dict(get('deadline')),
        'lifespan': _duration_dict(get('lifespan')),
        'liveliness': _policy_name(get('liveliness', 'automatic'), _LIVELINESS),
        'liveliness_lease_duration': _duration_dict(get('liveliness_lease_duration')),
        'avoid_ros_namespace_conventions': bool(get('avoid_ros_namespace_conventions', False)),
    }


def qos_from_dict(qos: QosDict) -> Any:
    """An rclpy ``QoSProfile`` from a metadata dictionary (for replaying a bag)."""
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)
    full = qos_to_dict(qos)

    def duration(d: dict[str, int]) -> Duration:
        if d == DURATION_INFINITE:
            return Duration()
        return Duration(seconds=d['sec'], nanoseconds=d['nsec'])

    def policy(enum: Any, name: str) -> Any:
        if name in ('unknown', '') or name.upper() not in enum.__members__:
            return enum.SYSTEM_DEFAULT
        return enum[name.upper()]

    # the graph reports history 'unknown' and depth 0 for remote publishers
    keep_all = full['history'] == 'keep_all'
    return QoSProfile(
        history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
        depth=full['depth'] if full['depth'] > 0 else 10,
        reliability=policy(ReliabilityPolicy, full['reliability']),
        durability=policy(DurabilityPolicy, full['durability']),
        deadline=duration(full['deadline']),
        lifespan=duration(full['lifespan']),
        liveliness=policy(LivelinessPolicy, full['liveliness']),
        liveliness_lease_duration=duration(full['liveliness_lease_duration']),
        avoid_ros_namespace_conventions=full['avoid_ros_namespace_conventions'],
    )


def parse_qos_profiles(value: Any) -> list[QosDict]:
    """Offered QoS profiles from metadata.yaml or MCAP channel metadata, any version
    (v9: a list of dicts with names; v4-8: a YAML string with integer policies)."""
    if not value:
        return []
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError:
            return []
    if isinstance(value, dict):
        value = [value]
    if not isinstance(value, list):
        return []
    return [qos_to_dict(item) for item in value if isinstance(item, dict)]


# --------------------------------------------------------------------------------------
# Writing

def _atomic_write_text(path: str, text: str) -> None:
    """Write a file so that readers see either the old or the new content, never a mix."""
    directory = os.path.dirname(path) or '.'
    fd, tmp = tempfile.mkstemp(prefix='.metadata.', suffix='.tmp', dir=directory)
    try:
        with os.fdopen(fd, 'w', encoding='utf-8') as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class BagWriter:
    """Writes one rosbag2 bag directory: ``metadata.yaml`` (v9) and ``<dirname>_0.mcap``.

    MCAP layout: profile ``ros2``, schemas ``ros2msg``, messages ``cdr``, uncompressed
    chunks. Every :meth:`flush` closes the chunk in progress, writes it, fsyncs the file
    and rewrites ``metadata.yaml`` atomically, so a process killed at any moment leaves a
    bag holding every message written before its last flush (:class:`BagReader` reads such
    a file up to the damage). :meth:`close` adds the summary section, making the file
    complete and indexed.

    :param path_dir: the bag directory to create; it must not exist, or be empty.
    :param chunk_size_bytes: a chunk is also written when it grows past this size.
    :raises BagError: when the directory cannot be created.
    """

    def __init__(self, path_dir: str | os.PathLike[str], *,
                 chunk_size_bytes: int = 1024 * 1024) -> None:
        self._dir = os.path.abspath(os.fspath(path_dir))
        name = os.path.basename(self._dir.rstrip(os.sep))
        if os.path.exists(self._dir) and (not os.path.isdir(self._dir)
                                          or os.listdir(self._dir)):
            raise BagError(f'cannot write a bag to {self._dir}: it exists and is not empty')
        try:
            os.makedirs(self._dir, exist_ok=True)
            self._file_name = f'{name}_0.mcap'
            self._file: BinaryIO = open(os.path.join(self._dir, self._file_name), 'wb')
        except OSError as e:
            raise BagError(f'cannot write a bag to {self._dir}: {e.strerror}') from None
        self._writer = McapWriter(self._file, chunk_size=chunk_size_bytes,
                                  compression=CompressionType.NONE)
        self._writer.start(profile='ros2', library='agro_bringup.bag')
        self._topics: dict[str, TopicInfo] = {}
        self._channel_ids: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._sequence: dict[str, int] = {}
        self._start_ns: Optional[int] = None
        self._end_ns: Optional[int] = None
        self._count = 0
        self._closed = False
        self._write_metadata()

    # -- properties
    @property
    def path(self) -> str:
        """The bag directory (absolute)."""
        return self._dir

    @property
    def mcap_path(self) -> str:
        """The MCAP file inside the bag directory."""
        return os.path.join(self._dir, self._file_name)

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self._count

    @property
    def closed(self) -> bool:
        return self._closed

    def has_topic(self, name: str) -> bool:
        return name in self._topics

    # -- writing
    def add_topic(self, name: str, type_name: str, qos_profiles: Iterable[Any] = ()) -> None:
        """Declare a topic (one MCAP channel) before writing its messages.

        :param name: topic name, e.g. ``'/imu/data'``.
        :param type_name: ``'pkg/msg/Type'`` (``'pkg/Type'`` is accepted); its ``.msg``
            definition must be installed (it becomes the channel's schema).
        :param qos_profiles: the publishers' offered QoS: rclpy ``QoSProfile`` objects or
            dicts; stored in metadata.yaml and as the channel's ``offered_qos_profiles``.
        :raises BagError: unknown type, or the topic already declared with another type.
        """
        self._check_open()
        try:
            type_name = msgdefs.normalize_type_name(type_name)
        except msgdefs.MessageDefinitionError as e:
            raise BagError(str(e)) from None
        if name in self._topics:
            if self._topics[name].type_name != type_name:
                raise BagError(f'topic {name} is already in the bag as '
                               f'{self._topics[name].type_name}, not {type_name}')
            return
        profiles = [qos_to_dict(p) for p in qos_profiles]
        if type_name not in self._schema_ids:
            try:
                text = msgdefs.schema_text(type_name)
            except msgdefs.MessageDefinitionError as e:
                raise BagError(str(e)) from None
            self._schema_ids[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg', data=text.encode('utf-8'))
        qos_yaml = yaml.safe_dump(profiles, default_flow_style=False, sort_keys=False)
        self._channel_ids[name] = self._writer.register_channel(
            topic=name, message_encoding='cdr', schema_id=self._schema_ids[type_name],
            metadata={'offered_qos_profiles': qos_yaml, 'topic_type_hash': ''})
        self._topics[name] = TopicInfo(name, type_name, 'cdr', profiles, 0)
        self._sequence[name] = 0

    def write(self, topic: str, cdr_bytes: bytes, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> None:
        """Append one serialized message.

        :param topic: a topic declared with :meth:`add_topic`.
        :param cdr_bytes: the CDR-serialized message, stored as is.
        :param log_time_ns: receive time [ns] (the recorder's clock).
        :param publish_time_ns: send time [ns]; defaults to ``log_time_ns``.
        :raises BagError: undeclared topic or closed bag.
        """
        self._check_open()
        channel = self._channel_ids.get(topic)
        if channel is None:
            raise BagError(f'topic {topic} was not added to the bag')
        log_time_ns = int(log_time_ns)
        self._writer.add_message(
            channel_id=channel, log_time=log_time_ns, data=bytes(cdr_bytes),
            publish_time=log_time_ns if publish_time_ns is None else int(publish_time_ns),
            sequence=self._sequence[topic])
        self._sequence[topic] += 1
        self._topics[topic].message_count += 1
        self._count += 1
        self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns,
                                                                        log_time_ns)
        self._end_ns = log_time_ns if self._end_ns is None else max(self._end_ns, log_time_ns)

    def flush(self) -> None:
        """Make every message written so far durable on disk (chunk written, file fsynced)
        and rewrite ``metadata.yaml`` atomically with the current counts and times."""
        self._check_open()
        self._writer.flush()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._write_metadata()

    def close(self) -> None:
        """Finish the file (summary, statistics, indexes) and write the final
        ``metadata.yaml``. Safe to call twice."""
        if self._closed:
            return
        self._writer.add_metadata('rosbag2', {
            'serialized_metadata': yaml.safe_dump(self.metadata()['rosbag2_bagfile_information'],
                                                  sort_keys=False)})
        self._writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self._closed = True
        self._write_metadata()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- metadata
    def metadata(self) -> dict[str, Any]:
        """The current metadata.yaml content (version 9) as a dictionary."""
        start = self._start_ns or 0
        duration = (self._end_ns - start) if self._end_ns is not None else 0
        topics = [{
            'topic_metadata': {
                'name': t.name, 'type': t.type_name,
                'serialization_format': t.serialization_format,
                'offered_qos_profiles': t.offered_qos_profiles,
                'type_description_hash': '',
            },
            'message_count': t.message_count,
        } for t in self._topics.values()]
        return {'rosbag2_bagfile_information': {
            'version': BAG_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': self._count,
            'topics_with_message_count': topics,
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self._file_name],
            'files': [{
                'path': self._file_name,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration},
                'message_count': self._count,
            }],
            'custom_data': None,
            'ros_distro': ROS_DISTRO,
        }}

    def _write_metadata(self) -> None:
        _atomic_write_text(os.path.join(self._dir, 'metadata.yaml'),
                           yaml.safe_dump(self.metadata(), sort_keys=False))

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f'bag {self._dir} is closed')


# --------------------------------------------------------------------------------------
# Reading MCAP sequentially (tolerates files cut short)

_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_DATA_END = 0x0F


class _Damage(Exception):
    """Internal: the MCAP data ends or is corrupt here; stop reading."""


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    if compression == '':
        return data
    if compression == 'zstd':
        try:
            from compression import zstd  # type: ignore[import-not-found]  # Python 3.14
        except ImportError:
            try:
                from backports import zstd  # type: ignore[no-redef]
            except ImportError:
                zstd = None  # type: ignore[assignment]
        if zstd is not None:
            return zstd.decompress(data)
        try:
            import zstandard  # type: ignore[import-not-found]
        except ImportError:
            raise BagError('the bag uses zstd compression and no zstd module is installed'
                           ) from None
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == 'lz4':
        try:
            import lz4.frame  # type: ignore[import-untyped]
        except ImportError:
            raise BagError('the bag uses lz4 compression and lz4 is not installed') from None
        return lz4.frame.decompress(data)
    raise BagError(f"unsupported MCAP chunk compression '{compression}'")


class _Buf:
    """A little-endian cursor over bytes; raises _Damage when data runs out."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 0

    def take(self, n: int) -> bytes:
        if n < 0 or self.pos + n > len(self.data):
            raise _Damage()
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return struct.unpack('<H', self.take(2))[0]

    def u32(self) -> int:
        return struct.unpack('<I', self.take(4))[0]

    def u64(self) -> int:
        return struct.unpack('<Q', self.take(8))[0]

    def string(self) -> str:
        return self.take(self.u32()).decode('utf-8', errors='replace')

    def str_map(self) -> dict[str, str]:
        end = self.u32() + self.pos
        out: dict[str, str] = {}
        while self.pos < end:
            key = self.string()
            out[key] = self.string()
        return out


@dataclasses.dataclass
class _McapChannel:
    topic: str
    encoding: str
    schema_id: int
    metadata: dict[str, str]


class _McapScan:
    """One sequential pass over an MCAP data section."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.schemas: dict[int, str] = {}          # id -> schema name
        self.channels: dict[int, _McapChannel] = {}
        self.counts: dict[int, int] = {}
        self.truncated = False
        self.complete = False                      # a DataEnd record was reached
        self.ordered = True                        # message log times never decrease
        self._last_log_time = -1

    def _open(self) -> BinaryIO:
        try:
            f: BinaryIO = open(self.path, 'rb')
        except OSError as e:
            raise BagError(f'cannot open {self.path}: {e.strerror}') from None
        if self.path.endswith('.zstd'):  # rosbag2 file compression
            with f:
                data = _decompress(f.read(), 'zstd', 0)
            f = io.BytesIO(data)
        return f

    def records(self, f: BinaryIO) -> Iterator[tuple[int, bytes]]:
        """(opcode, content) of the top-level records, chunks expanded; stops at damage."""
        end = f.seek(0, os.SEEK_END)
        f.seek(0)
        magic = f.read(len(MCAP_MAGIC))
        if magic != MCAP_MAGIC:
            raise BagError(f'{self.path} is not an MCAP file')
        while True:
            head = f.read(9)
            if len(head) == 0:
                self.truncated = True           # no DataEnd/Footer: cut short
                return
            if len(head) < 9:
                self.truncated = True
                return
            opcode, length = struct.unpack('<BQ', head)
            if length > end - f.tell():         # a length past the end: damage, not data
                self.truncated = True
                return
            content = f.read(length)
            if len(content) < length:
                self.truncated = True
                return
            if opcode == _OP_DATA_END or opcode == _OP_FOOTER:
                self.complete = True
                return
            if opcode == _OP_CHUNK:
                try:
                    inner = self._chunk_records(content)
                except _Damage:
                    self.truncated = True
                    return
                yield from inner
            else:
                yield opcode, content

    @staticmethod
    def _chunk_records(content: bytes) -> list[tuple[int, bytes]]:
        buf = _Buf(content)
        buf.u64()
        buf.u64()
        size = buf.u64()
        crc = buf.u32()
        compression = buf.string()
        data = buf.take(buf.u64())
        try:
            raw = _decompress(data, compression, size)
        except BagError:
            raise
        except Exception:
            raise _Damage() from None
        if len(raw) != size or (crc != 0 and zlib.crc32(raw) != crc):
            raise _Damage()
        out = []
        inner = _Buf(raw)
        while inner.pos < len(raw):
            opcode = inner.take(1)[0]
            out.append((opcode, inner.take(inner.u64())))
        return out

    def scan(self, want_messages: bool,
             topics: Optional[set[str]] = None) -> Iterator[tuple[str, bytes, int]]:
        """Yield (topic, cdr_bytes, log_time_ns) in file order, registering schemas and
        channels on the way. With want_messages False only the bookkeeping is done."""
        with self._open() as f:
            for opcode, content in self.records(f):
                try:
                    buf = _Buf(content)
                    if opcode == _OP_SCHEMA:
                        sid = buf.u16()
                        self.schemas[sid] = buf.string()
                    elif opcode == _OP_CHANNEL:
                        cid = buf.u16()
                        sid = buf.u16()
                        topic = buf.string()
                        encoding = buf.string()
                        self.channels[cid] = _McapChannel(topic, encoding, sid, buf.str_map())
                    elif opcode == _OP_MESSAGE:
                        cid = buf.u16()
                        buf.u32()
                        log_time = buf.u64()
                        buf.u64()
                        self.counts[cid] = self.counts.get(cid, 0) + 1
                        if log_time < self._last_log_time:
                            self.ordered = False
                        self._last_log_time = log_time
                        if not want_messages:
                            continue
                        channel = self.channels.get(cid)
                        if channel is None or channel.encoding != 'cdr':
                            continue
                        if topics is not None and channel.topic not in topics:
                            continue
                        yield channel.topic, content[buf.pos:], log_time
                except _Damage:
                    self.truncated = True
                    return


# --------------------------------------------------------------------------------------
# Reading

def _sqlite_connect(path: str) -> sqlite3.Connection:
    errors = []
    for uri in (f'file:{path}?mode=ro', f'file:{path}?immutable=1'):
        try:
            con = sqlite3.connect(uri, uri=True)
            con.execute('SELECT name FROM sqlite_master').fetchall()
            return con
        except sqlite3.Error as e:
            errors.append(str(e))
    raise BagError(f'{path} is not a readable sqlite3 bag ({errors[-1]})')


class BagReader:
    """Reads a rosbag2 bag: a bag directory (with or without ``metadata.yaml``), a single
    ``.mcap`` file (also one cut short by a crash: read up to the damage), or a sqlite3
    ``.db3`` file or directory.

    :param path: the bag directory or file.
    :raises BagError: missing path, not a bag, unsupported storage or compression.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = os.path.abspath(os.fspath(path))
        self.storage_identifier = ''
        self.files: list[str] = []
        self._yaml_topics: dict[str, TopicInfo] = {}
        self.truncated = False
        """True when an MCAP file ended without its summary (a crashed recorder) or was
        damaged; messages up to that point are still read."""
        if not os.path.exists(self.path):
            raise BagError(f'no such bag: {self.path}')
        if os.path.isdir(self.path):
            self._open_directory()
        else:
            self._open_file(self.path)
        self._unordered: set[str] = set()   # MCAP files whose log times go backwards
        self._topics = self._load_topics()

    # -- opening
    def _open_directory(self) -> None:
        meta_path = os.path.join(self.path, 'metadata.yaml')
        if os.path.isfile(meta_path):
            self._read_metadata_yaml(meta_path)
        if not self.files:
            found = sorted(
                (name for name in os.listdir(self.path)
                 if name.endswith(('.mcap', '.db3', '.mcap.zstd', '.db3.zstd'))),
                key=_split_index)
            if not found:
                raise BagError(f'{self.path} is not a bag (no metadata.yaml, .mcap or .db3)')
            self.files = [os.path.join(self.path, name) for name in found]
        kinds = {_storage_of(f) for f in self.files}
        if len(kinds) != 1 or '' in kinds:
            raise BagError(f'{self.path}: unsupported or mixed storage files')
        kind = kinds.pop()
        if self.storage_identifier and self.storage_identifier != kind:
            raise BagError(f"{self.path}: metadata.yaml says storage "
                           f"'{self.storage_identifier}' but the files are {kind}")
        self.storage_identifier = kind

    def _open_file(self, path: str) -> None:
        kind = _storage_of(path)
        if not kind:
            with open(path, 'rb') as f:
                head = f.read(16)
            if head.startswith(MCAP_MAGIC):
                kind = 'mcap'
            elif head.startswith(b'SQLite format 3'):
                kind = 'sqlite3'
            else:
                raise BagError(f'{path} is not a bag (neither MCAP nor sqlite3)')
        self.storage_identifier = kind
        self.files = [path]
        meta_path = os.path.join(os.path.dirname(path), 'metadata.yaml')
        if os.path.isfile(meta_path):
            try:
                self._read_metadata_yaml(meta_path, files_too=False)
            except BagError:
                pass

    def _read_metadata_yaml(self, meta_path: str, files_too: bool = True) -> None:
        try:
            with open(meta_path, encoding='utf-8') as f:
                doc = yaml.safe_load(f)
            info = doc['rosbag2_bagfile_information']
            storage = str(info.get('storage_identifier', ''))
            rel = [str(p) for p in info.get('relative_file_paths') or []]
            topics = info.get('topics_with_message_count') or []
        except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
            raise BagError(f'{meta_path} is not a rosbag2 metadata file') from None
        if storage not in ('mcap', 'sqlite3', ''):
            raise BagError(f"unsupported bag storage '{storage}' (mcap and sqlite3 are)")
        if files_too:
            self.storage_identifier = storage
            base = os.path.dirname(meta_path)
            paths = [os.path.join(base, os.path.basename(p)) for p in rel]
            missing = [p for p in paths if not os.path.isfile(p)]
            if missing:
                raise BagError(f'bag file missing: {missing[0]}')
            self.files = paths
        for entry in topics:
            try:
                meta = entry['topic_metadata']
                self._yaml_topics[meta['name']] = TopicInfo(
                    meta['name'], str(meta['type']), str(meta.get('serialization_format', 'cdr')),
                    parse_qos_profiles(meta.get('offered_qos_profiles')),
                    int(entry.get('message_count', 0)))
            except (KeyError, TypeError, ValueError):
                continue

    def _load_topics(self) -> dict[str, TopicInfo]:
        topics: dict[str, TopicInfo] = {}
        for path in self.files:
            if self.storage_identifier == 'mcap':
                scan = _McapScan(path)
                for _ in scan.scan(want_messages=False):
                    pass
                self.truncated = self.truncated or scan.truncated
                if not scan.ordered:
                    self._unordered.add(path)
                for cid, ch in scan.channels.items():
                    if ch.encoding != 'cdr':
                        continue
                    info = topics.get(ch.topic)
                    if info is None:
                        info = TopicInfo(ch.topic, scan.schemas.get(ch.schema_id, ''), 'cdr',
                                         parse_qos_profiles(ch.metadata.get(
                                             'offered_qos_profiles')), 0)
                        topics[ch.topic] = info
                    info.message_count += scan.counts.get(cid, 0)
            else:
                con = self._sqlite(path)
                try:
                    for row in self._sqlite_topics(con, path):
                        info = topics.get(row.name)
                        if info is None:
                            topics[row.name] = row
                        else:
                            info.message_count += row.message_count
                finally:
                    con.close()
        for name, info in topics.items():
            yaml_info = self._yaml_topics.get(name)
            if yaml_info is not None and not info.offered_qos_profiles:
                info.offered_qos_profiles = yaml_info.offered_qos_profiles
            if not info.type_name and yaml_info is not None:
                info.type_name = yaml_info.type_name
        return topics

    @staticmethod
    def _sqlite(path: str) -> sqlite3.Connection:
        if path.endswith('.zstd'):
            raise BagError(f'{path}: compressed sqlite3 bags are not supported')
        return _sqlite_connect(path)

    @staticmethod
    def _sqlite_topics(con: sqlite3.Connection, path: str) -> list[TopicInfo]:
        try:
            cur = con.execute('SELECT * FROM topics')
            cols = [d[0] for d in cur.description]
            rows = [dict(zip(cols, r)) for r in cur.fetchall()]
            counts = dict(con.execute(
                'SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id').fetchall())
        except sqlite3.Error as e:
            raise BagError(f'{path} is not a rosbag2 sqlite3 bag ({e})') from None
        out = []
        for r in rows:
            if r.get('serialization_format', 'cdr') != 'cdr':
                continue
            out.append(TopicInfo(str(r['name']), str(r['type']), 'cdr',
                                 parse_qos_profiles(r.get('offered_qos_profiles')),
                                 int(counts.get(r['id'], 0))))
        return out

    # -- queries
    def topics(self) -> dict[str, str]:
        """{topic name: 'pkg/msg/Type'} of every CDR topic in the bag."""
        return {name: info.type_name for name, info in self._topics.items()}

    def topic_info(self) -> dict[str, TopicInfo]:
        """Per topic: type, offered QoS profiles (v9 dicts) and message count."""
        return {name: dataclasses.replace(info) for name, info in self._topics.items()}

    @property
    def message_count(self) -> int:
        """Messages in the bag that can be read."""
        return sum(info.message_count for info in self._topics.values())

    def messages(self, topics: Optional[Sequence[str]] = None
                 ) -> Iterator[tuple[str, str, bytes, int]]:
        """Yield ``(topic, type_name, cdr_bytes, log_time_ns)`` in log-time order (stable:
        equal times keep file order, earlier files first).

        Streams: each file is read in order and the files are merged, so memory stays about
        one MCAP chunk per file whatever the bag's length. Only an MCAP file whose log times
        go backwards (seen when the bag was opened) is sorted in memory.

        :param topics: only these topics (None: all).
        """
        wanted = None if topics is None else set(topics)
        streams = []
        for index, path in enumerate(self.files):
            if self.storage_identifier == 'mcap':
                scan = _McapScan(path).scan(True, wanted)
                rows: Iterable[tuple[int, str, bytes]] = (
                    (t_ns, topic, data) for topic, data, t_ns in scan)
                if path in self._unordered:
                    rows = sorted(rows, key=lambda r: r[0])    # stable: file order on ties
            else:
                rows = self._sqlite_rows(path, wanted)
            streams.append(((t_ns, index, seq, topic, data)
                            for seq, (t_ns, topic, data) in enumerate(rows)))
        for t_ns, _, _, topic, data in heapq.merge(*streams):
            yield topic, self._topics[topic].type_name, data, t_ns

    def _sqlite_rows(self, path: str, wanted: Optional[set[str]]
                     ) -> Iterator[tuple[int, str, bytes]]:
        """``(log_time_ns, topic, cdr_bytes)`` of one sqlite3 file in time order, streamed
        from the database cursor."""
        con = self._sqlite(path)
        try:
            try:
                names = dict(con.execute('SELECT id, name FROM topics').fetchall())
                cursor = con.execute(
                    'SELECT topic_id, data, timestamp FROM messages ORDER BY timestamp, id')
            except sqlite3.Error as e:
                raise BagError(f'{path} is not a rosbag2 sqlite3 bag ({e})') from None
            while True:
                try:
                    batch = cursor.fetchmany(1024)
                except sqlite3.Error as e:
                    raise BagError(f'{path}: reading messages failed ({e})') from None
                if not batch:
                    return
                for topic_id, data, t in batch:
                    topic = names.get(topic_id)
                    if topic is None or topic not in self._topics:
                        continue
                    if wanted is not None and topic not in wanted:
                        continue
                    yield int(t), topic, bytes(data)
        finally:
            con.close()

    def decoded(self, topics: Optional[Sequence[str]] = None) -> Iterator[tuple[str, Any, int]]:
        """Yield ``(topic, rclpy message, log_time_ns)`` in log-time order.

        :raises BagError: a type whose Python message class is not installed, or a message
            that does not deserialize.
        """
        from rclpy.serialization import deserialize_message
        classes: dict[str, Any] = {}
        for topic, type_name, data, t_ns in self.messages(topics):
            cls = classes.get(type_name)
            if cls is None:
                try:
                    cls = classes[type_name] = msgdefs.message_class(type_name)
                except msgdefs.MessageDefinitionError as e:
                    raise BagError(f'cannot decode {topic}: {e}') from None
            try:
                msg = deserialize_message(data, cls)
            except Exception as e:  # the C extension raises various types
                raise BagError(f'cannot decode a message on {topic} ({type_name}): '
                               f'{str(e).splitlines()[0] if str(e) else type(e).__name__}'
                               ) from None
            yield topic, msg, t_ns

    def __repr__(self) -> str:
        return (f'BagReader({self.path!r}, storage={self.storage_identifier}, '
                f'topics={len(self._topics)}, messages={self.message_count})')


def _storage_of(path: str) -> str:
    name = path[:-5] if path.endswith('.zstd') else path
    if name.endswith('.mcap'):
        return 'mcap'
    if name.endswith('.db3'):
        return 'sqlite3'
    return ''


def _split_index(name: str) -> tuple[str, int]:
    """Sort key for '<bag>_<n>.<ext>' files: by n."""
    stem = name.split('.', 1)[0]
    head, _, tail = stem.rpartition('_')
    return (head, int(tail)) if tail.isdigit() else (stem, 0)


def default_bag_name(prefix: str = 'agro', now: Optional[datetime.datetime] = None) -> str:
    """A bag directory name ``<prefix>_<UTC timestamp>``, e.g. ``agro_20240501_120000``."""
    now = now or datetime.datetime.now(datetime.timezone.utc)
    return f'{prefix}_{now.strftime("%Y%m%d_%H%M%S")}'
