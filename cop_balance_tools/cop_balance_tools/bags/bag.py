"""rosbag2 bags (metadata.yaml + MCAP with zstd chunks) without rosbag2_py: write and read.

Writing uses rosbags' rosbag2 writer (metadata version 9, the Jazzy default) with message
definitions from its ROS 2 Jazzy typestore; reading uses rosbags' reader. Both take raw CDR.
Three things rosbag2 writes and rosbags' writer does not are added in :class:`_McapStorage`
(the one place that uses rosbags' internals; tests/unit/test_bags.py fails when they change): the
channels' ``topic_type_hash`` (needed to read the ``.mcap`` without its metadata.yaml, e.g.
``ros2 bag reindex``), the storage file's name ``<bag>_0.mcap`` (reindex takes no other), the
ROS distro instead of ``rosbags`` in ``ros_distro``, and closing a chunk on demand
(:meth:`BagWriter.flush`).
"""

from io import BytesIO
import os
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.storage_mcap import Channel, McapWriter, write_channel, write_string
from rosbags.typesys import Stores, get_typestore

#: ``ros_distro`` of the bags written here (rosbag2 writes the distro it runs on).
ROS_DISTRO = os.environ.get('ROS_DISTRO', 'jazzy')

_TYPESTORE = None


def typestore():
    """The ROS 2 Jazzy typestore (message definitions and CDR codecs), built once."""
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def known_type(msgtype: str) -> bool:
    return msgtype in typestore().types


def qos_from_rclpy(profile) -> Qos:
    """rosbags Qos from an rclpy QoSProfile (for offered_qos_profiles in metadata.yaml)."""
    def t(duration) -> QosTime:
        ns = int(duration.nanoseconds)
        return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)
    return Qos(
        history=QosHistory(int(profile.history)), depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=t(profile.deadline), lifespan=t(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=t(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions))


class _McapStorage(McapWriter):
    """rosbags' MCAP storage plus what rosbag2_storage_mcap writes (module docstring)."""

    def __init__(self, path: Path, compression) -> None:
        super().__init__(path, compression)
        # rosbag2 names its storage files <bag>_<N>.mcap, and `ros2 bag reindex` takes only
        # files so named (regex .+_(\d+)\.([a-zA-Z0-9])+); rosbags names it <bag>.mcap. The
        # open file is renamed (its handle stays valid), so metadata.yaml names the new one.
        named = path / f'{path.name}_0.mcap'
        os.rename(self.path, named)
        self.path = named

    def add_connection(self, connection, offered_qos_profiles: str) -> None:
        """The channel with the metadata rosbag2 gives it: offered_qos_profiles and
        topic_type_hash (the RIHS01 hash of the type)."""
        metadata = BytesIO()
        for key, value in (('offered_qos_profiles', offered_qos_profiles),
                           ('topic_type_hash', connection.digest)):
            write_string(metadata, key)
            write_string(metadata, value)
        self.channels.append(Channel(connection.id, connection.msgtype, connection.topic,
                                     connection.ext.serialization_format,
                                     metadata.getvalue()))
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    def close(self, version: int, metadata: str) -> None:
        super().close(version, _with_distro(metadata))

    def flush(self) -> None:
        """Close the open chunk and push it to the disk."""
        self.close_chunk()
        self.bio.flush()


def _with_distro(metadata: str) -> str:
    return metadata.replace('ros_distro: rosbags', f'ros_distro: {ROS_DISTRO}')


class _Writer(Writer):
    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _McapStorage}

    def close(self) -> None:
        super().close()
        self.metapath.write_text(_with_distro(self.metapath.read_text()))


class BagWriter:
    """A rosbag2 MCAP bag being written (not thread-safe: use from one thread)."""

    def __init__(self, path) -> None:
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f'bag {self.path} exists already; not overwriting')
        if not self.path.parent.exists():
            raise FileNotFoundError(f'parent directory {self.path.parent} does not exist')
        self._writer = _Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._connections: Dict[str, object] = {}
        self.counts: Dict[str, int] = {}

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = ()) -> None:
        if topic in self._connections:
            return
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=typestore(), offered_qos_profiles=list(qos))
        self.counts[topic] = 0

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        if len(data) % 4:
            # As Fast DDS sends a payload to another process: padded with zeros to a multiple
            # of 4 bytes (what rosbag2 records). Delivered within the process (the recorder's
            # own /diagnostics and /rosout) it comes unpadded.
            data = bytes(data) + bytes(4 - len(data) % 4)
        self._writer.write(self._connections[topic], int(log_time_ns), data)
        self.counts[topic] += 1
        self.pending += 1

    pending = 0  # messages written since the last flush

    def flush(self) -> None:
        """Close the open chunk and push it to the disk, so a crash (SIGKILL, power loss)
        loses at most what came after this call. ``cop-balance bag recover`` makes a bag
        whose writer died readable again. (rosbags' MCAP storage would otherwise keep 1 MiB,
        about 0.5 s of the 1 kHz graph, in memory.)"""
        if self._writer.storage is None or not self.pending:
            return
        self._writer.storage.flush()
        self.pending = 0

    def close(self) -> None:
        self._writer.close()


class BagError(Exception):
    """A bag that cannot be read, with a one-line reason."""


def check_bag_path(path) -> Path:
    """The bag directory, or BagError saying what is wrong with it."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag')
    if path.is_file():
        if path.name == 'metadata.yaml' or path.suffix in ('.mcap', '.db3'):
            raise BagError(f'{path}: give the bag directory ({path.parent}), not a file in it')
        raise BagError(f'{path}: not a rosbag2 directory')
    if not (path / 'metadata.yaml').is_file():
        raise BagError(f'{path}: no metadata.yaml (not a rosbag2 bag, or not closed properly)')
    return path


def open_reader(path) -> Reader:
    """An opened rosbags Reader, every failure turned into BagError."""
    path = check_bag_path(path)
    try:
        reader = Reader(path)
        reader.open()
    except Exception as exc:  # rosbags raises ReaderError, and others on corrupt files
        raise BagError(f'{path}: cannot open bag: {exc}') from None
    return reader


def read_messages(path, topics: Optional[Sequence[str]] = None
                  ) -> Iterator[Tuple[str, str, int, bytes]]:
    """(topic, msgtype, log_time_ns, raw CDR) of every message, in log-time order."""
    reader = open_reader(path)
    try:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        try:
            for conn, t, data in reader.messages(connections=conns):
                yield conn.topic, conn.msgtype, t, data
        except BagError:
            raise
        except Exception as exc:
            raise BagError(f'{path}: bag is damaged: {exc}') from None
    finally:
        reader.close()


def bag_info(path) -> Dict:
    """Topics (type, count, rate), duration and storage of a bag."""
    reader = open_reader(path)
    try:
        duration = reader.duration * 1e-9 if reader.message_count else 0.0
        topics = []
        for c in sorted(reader.connections, key=lambda c: c.topic):
            rate = (c.msgcount - 1) / duration if duration > 0 and c.msgcount > 1 else 0.0
            topics.append({'topic': c.topic, 'type': c.msgtype, 'count': c.msgcount,
                           'rate_hz': rate})
        import yaml
        meta = yaml.safe_load((Path(path) / 'metadata.yaml').read_text())
        meta = meta.get('rosbag2_bagfile_information', {})
        return {
            'path': str(path), 'storage': meta.get('storage_identifier'),
            'version': meta.get('version'), 'messages': reader.message_count,
            'start_s': reader.start_time * 1e-9 if reader.message_count else 0.0,
            'duration_s': duration, 'topics': topics,
        }
    finally:
        reader.close()


def offered_qos(path) -> Dict[str, List[Qos]]:
    """The recorded offered QoS profiles per topic (empty list where none were recorded)."""
    reader = open_reader(path)
    try:
        return {c.topic: list(getattr(c.ext, 'offered_qos_profiles', []) or [])
                for c in reader.connections}
    finally:
        reader.close()


def read_decoded(path, topics: Optional[Sequence[str]] = None
                 ) -> Dict[str, List[Tuple[int, object]]]:
    """{topic: [(log_time_ns, decoded message), ...]} using rosbags' CDR decoder."""
    ts = typestore()
    out: Dict[str, List[Tuple[int, object]]] = {}
    for topic, msgtype, t, data in read_messages(path, topics):
        if msgtype not in ts.types:
            raise BagError(f'{path}: unknown message type {msgtype} on {topic}')
        try:
            out.setdefault(topic, []).append((t, ts.deserialize_cdr(data, msgtype)))
        except Exception as exc:
            raise BagError(f'{path}: cannot decode a {msgtype} message on {topic}: {exc}') \
                from None
    return out


def recover_bag(path) -> Dict:
    """Rebuild a bag whose writer died (SIGKILL, power loss, full disk): read every complete
    record of its MCAP file (schemas, channels, messages of each complete chunk; a chunk cut
    off mid-write is lost), write a new MCAP with summary and a fresh metadata.yaml, and keep
    the original next to it as ``<name>.mcap.unrecovered``. Returns counts; raises BagError."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    from rosbags.rosbag2.metadata import parse_qos
    import shutil

    path = Path(path)
    if not path.is_dir():
        raise BagError(f'{path}: no such bag directory')
    files = sorted(path.glob('*.mcap'))
    if len(files) != 1:
        raise BagError(f'{path}: expected one .mcap file, found {len(files)}')
    src = files[0]
    schemas, channels, messages = {}, {}, []
    truncated = None
    try:
        with open(src, 'rb') as f:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append((record.channel_id, record.log_time, record.data))
    except (McapError, EOFError, ValueError, OSError, Exception) as exc:  # the cut-off end
        truncated = f'{type(exc).__name__}: {exc}'
    if not channels:
        raise BagError(f'{src}: no readable channel records: nothing to recover')
    tmp_root = path.parent / f'.{path.name}.recover'
    if tmp_root.exists():
        shutil.rmtree(tmp_root)
    tmp_root.mkdir()
    tmp = tmp_root / path.name
    writer = _Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    ts = typestore()
    conns, skipped = {}, {}
    for cid, ch in channels.items():
        msgtype = schemas[ch.schema_id].name if ch.schema_id in schemas else ''
        if msgtype not in ts.types:
            skipped[ch.topic] = msgtype
            continue
        qos = ch.metadata.get('offered_qos_profiles', '')
        try:
            offered = parse_qos(qos) if qos else []
        except Exception:
            offered = []
        conns[cid] = writer.add_connection(ch.topic, msgtype, typestore=ts,
                                           serialization_format=ch.message_encoding,
                                           offered_qos_profiles=offered)
    counts: Dict[str, int] = {}
    for cid, t, data in messages:
        if cid in conns:
            writer.write(conns[cid], t, data)
            topic = channels[cid].topic
            counts[topic] = counts.get(topic, 0) + 1
    writer.close()
    old_meta = path / 'metadata.yaml'
    if old_meta.exists():
        old_meta.rename(path / 'metadata.yaml.unrecovered')
    src.rename(src.with_name(src.name + '.unrecovered'))
    for f in tmp.iterdir():
        f.rename(path / f.name)
    shutil.rmtree(tmp_root)
    return {'messages': sum(counts.values()), 'counts': counts, 'skipped': skipped,
            'truncated': truncated, 'end_ns': max((t for _, t, _ in messages), default=0)}
