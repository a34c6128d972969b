"""Read rosbag2 MCAP bags (ours and those ROS tools write), summarise them and recover killed ones.

A bag is a directory with ``metadata.yaml`` and the ``.mcap`` files it names, a directory with one
``.mcap`` file, or an ``.mcap`` file. Every error is a :class:`BagError` whose message says what is
wrong and what to do (a truncated file names ``bag.py recover``). Decoding uses the definitions stored
in the bag (``mcap_ros2``), so a type that is not installed can still be decoded.

Messages are read through the file's indexes (:mod:`.chunks`: only the chunks holding a topic asked
for, only that topic's records), in the ``mcap`` reader's order; a file without message indexes is
read with the ``mcap`` reader itself. :meth:`BagReader.raw` gives one topic as arrays in one call.
"""
from __future__ import annotations

import datetime as _dt
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader

from ..config import parse_yaml
from . import chunks as chunkmod, qos as qosmod
from .writer import BagWriteError, BagWriter, mcap_path_for

__all__ = ["BagError", "TopicInfo", "TopicData", "BagReader", "open_bag", "recover", "recover_report", "info_text", "DecodeError"]

MCAP_MAGIC = b"\x89MCAP0\r\n"


class BagError(RuntimeError):
    """The path is not a readable bag; the message says why and what to do."""


class DecodeError(BagError):
    """A message cannot be decoded (unknown encoding, no definition)."""


@dataclass
class TopicInfo:
    name: str
    type: str
    count: int
    message_encoding: str
    schema_encoding: str
    schema_data: bytes = field(repr=False)
    offered_qos_profiles: list = field(default_factory=list)
    type_hash: str = ""
    channel_ids: list = field(default_factory=list)

    def decode_problem(self) -> str | None:
        """Why this topic's messages cannot be decoded, or None."""
        if self.message_encoding != "cdr":
            return f"message encoding {self.message_encoding!r} is not cdr"
        if self.schema_encoding != "ros2msg":
            return f"schema encoding {self.schema_encoding!r} is not ros2msg"
        if not self.schema_data:
            from . import msgdefs
            try:
                msgdefs.schema_text(self.type)
            except msgdefs.MsgDefError as exc:
                return f"the bag holds no definition of {self.type} and {exc}"
        return None


@dataclass
class TopicData:
    """One topic's messages as arrays: ``log_ns``, ``publish_ns`` (int64, N) and either ``rows``
    (N, L) uint8, when every message has L bytes, or only ``data`` (the list of the messages' bytes)."""
    log_ns: np.ndarray
    publish_ns: np.ndarray
    rows: np.ndarray | None
    _data: list | None = field(default=None, repr=False)

    @property
    def data(self) -> list:
        if self._data is None:
            self._data = [r.tobytes() for r in self.rows]
        return self._data

    @classmethod
    def join(cls, parts) -> "TopicData":
        """One TopicData of ``(log, publish, rows, data)`` parts (one per file), in order."""
        parts = [p for p in parts if len(p[0])] or parts[:1]
        if len(parts) == 1:
            return cls(*parts[0])
        log = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0, np.int64)
        pub = np.concatenate([p[1] for p in parts]) if parts else np.zeros(0, np.int64)
        if parts and all(p[2] is not None for p in parts) and len({p[2].shape[1] for p in parts}) == 1:
            return cls(log, pub, np.concatenate([p[2] for p in parts]))
        data = [d for p in parts for d in (p[3] if p[2] is None else [r.tobytes() for r in p[2]])]
        return cls(log, pub, None, data)


def _check_mcap(path: Path) -> None:
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError as exc:
        raise BagError(f"{path}: cannot read ({exc.strerror})") from None
    if head != MCAP_MAGIC:
        raise BagError(f"{path}: not an MCAP file (bad magic bytes)")


def _resolve(path) -> tuple[Path, list[Path], dict | None]:
    p = Path(path)
    if not p.exists():
        raise BagError(f"{p}: no such file or directory")
    if p.is_file():
        if p.name == "metadata.yaml":
            return _resolve(p.parent)
        _check_mcap(p)
        return p, [p], None
    meta_path = p / "metadata.yaml"
    if meta_path.is_file():
        try:
            doc = parse_yaml(meta_path.read_text())  # duplicate keys are errors
            info = doc["rosbag2_bagfile_information"]
            files = [p / f for f in info.get("relative_file_paths", [])]
        except (yaml.YAMLError, KeyError, TypeError) as exc:
            raise BagError(f"{meta_path}: not a rosbag2 metadata file ({exc})") from None
        if info.get("storage_identifier", "mcap") != "mcap":
            raise BagError(f"{p}: storage {info.get('storage_identifier')!r} is not supported (only mcap)")
        for f in files:
            if not f.is_file():
                raise BagError(f"{p}: metadata.yaml names {f.name}, which is missing")
            _check_mcap(f)
        if not files:
            raise BagError(f"{meta_path}: names no bag files")
        return p, files, info
    mcaps = sorted(p.glob("*.mcap"))
    if not mcaps:
        raise BagError(f"{p}: not a bag (no metadata.yaml and no .mcap file)")
    for f in mcaps:
        _check_mcap(f)
    return p, mcaps, None


class BagReader:
    """An open bag: ``topics`` (name -> :class:`TopicInfo`), ``start_ns``, ``end_ns``, ``messages()``."""

    def __init__(self, path):
        self.path, self.files, self.metadata = _resolve(path)
        self.topics: dict[str, TopicInfo] = {}
        self.start_ns, self.end_ns, self.message_count = None, None, 0
        self.profile = ""
        self.library = ""
        self._summaries: dict = {}
        for f in self.files:
            self._load_summary(f)
        if self.start_ns is None:
            self.start_ns = self.end_ns = 0
        self._decoders: dict = {}

    def _load_summary(self, f: Path) -> None:
        try:
            with open(f, "rb") as fh:
                reader = make_reader(fh)
                header = reader.get_header()
                summary = reader.get_summary()
        except (McapError, EOFError, ValueError, OSError, AssertionError) as exc:
            summary, header = None, None
            why = str(exc) or type(exc).__name__
        else:
            why = "it has no summary section"
        if summary is None or summary.statistics is None:
            raise BagError(f"{f}: the file is truncated or incomplete ({why}); a recorder was probably "
                           f"killed. Run: scripts/bag.py recover {self.path}")
        self.profile, self.library = header.profile, header.library
        self._summaries[f] = summary
        st = summary.statistics
        for cid, ch in summary.channels.items():
            sc = summary.schemas.get(ch.schema_id)
            try:
                profiles = qosmod.load_profiles(ch.metadata.get("offered_qos_profiles", ""))
            except qosmod.QosError:
                profiles = []
            n = st.channel_message_counts.get(cid, 0)
            t = self.topics.get(ch.topic)
            if t is None:
                t = self.topics[ch.topic] = TopicInfo(
                    ch.topic, sc.name if sc else "", 0, ch.message_encoding,
                    sc.encoding if sc else "", sc.data if sc else b"", profiles,
                    ch.metadata.get("topic_type_hash", ""))
            t.count += n
            t.channel_ids.append((f, cid))
        if st.message_count:
            self.message_count += st.message_count
            self.start_ns = st.message_start_time if self.start_ns is None else min(self.start_ns, st.message_start_time)
            self.end_ns = st.message_end_time if self.end_ns is None else max(self.end_ns, st.message_end_time)

    def check_topics(self, topics) -> list[str]:
        """``topics`` if all are in the bag, else a :class:`BagError` listing the bag's topics."""
        unknown = [t for t in topics if t not in self.topics]
        if unknown:
            raise BagError(f"{self.path}: topic(s) {unknown} not in the bag; topics: {sorted(self.topics)}")
        return list(topics)

    def messages(self, topics=None):
        """Yield ``(topic, log_time_ns, publish_time_ns, data)`` in log-time order."""
        if topics is not None:
            topics = self.check_topics(topics)
        for f in self.files:
            summary = self._summaries[f]
            with open(f, "rb") as fh:
                if not chunkmod.indexed(summary):
                    yield from self._mcap_messages(fh, topics)
                    continue
                topic_of = {cid: ch.topic for cid, ch in summary.channels.items()
                            if topics is None or ch.topic in topics}
                try:
                    for cid, t, pt, data in chunkmod.iter_messages(fh, summary, topic_of, f):
                        yield topic_of[cid], t, pt, data
                except chunkmod.ChunkError as exc:
                    raise BagError(f"{exc}; scripts/bag.py recover {self.path} keeps the intact chunks") from None

    def batches(self, topics=None, size: int = 2000):
        """:meth:`messages` in batches ``(topic indices, log_ns, publish_ns, blob, ends)``: message i
        is ``blob[ends[i-1]:ends[i]]`` (``ends[-1]`` = 0) on topic ``topics[index]`` (all of the bag's,
        sorted, when ``topics`` is None); numpy arrays and one bytes object per batch, cheap to send
        to another process."""
        names = self.check_topics(topics) if topics is not None else sorted(self.topics)
        index = {t: i for i, t in enumerate(names)}

        def pack(idx, log, pub, parts):
            ends = np.cumsum([len(p) for p in parts], dtype=np.int64)
            return (np.asarray(idx, dtype=np.int32), np.asarray(log, dtype=np.int64),
                    np.asarray(pub, dtype=np.int64), b"".join(parts), ends)
        for f in self.files:
            summary = self._summaries[f]
            with open(f, "rb") as fh:
                if not chunkmod.indexed(summary):
                    got = [], [], [], []
                    for topic, t, pt, data in self._mcap_messages(fh, names):
                        for lst, v in zip(got, (index[topic], t, pt, data)):
                            lst.append(v)
                        if len(got[0]) >= size:
                            yield pack(*got)
                            got = [], [], [], []
                    if got[0]:
                        yield pack(*got)
                    continue
                of_cid = {cid: index[ch.topic] for cid, ch in summary.channels.items() if ch.topic in index}
                lut = np.full(max(of_cid, default=0) + 1, -1, dtype=np.int32)
                for cid, i in of_cid.items():
                    lut[cid] = i
                try:
                    for records, cid, start, end, log, pub in chunkmod.iter_batches(fh, summary, of_cid, f):
                        mv = memoryview(records)
                        for a in range(0, len(cid), size):
                            b = a + size
                            parts = [mv[x:y] for x, y in zip(start[a:b].tolist(), end[a:b].tolist())]
                            yield lut[cid[a:b]], log[a:b], pub[a:b], b"".join(parts), np.cumsum(end[a:b] - start[a:b])
                except chunkmod.ChunkError as exc:
                    raise BagError(f"{exc}; scripts/bag.py recover {self.path} keeps the intact chunks") from None

    def raw(self, topic: str):
        """``(log_ns, publish_ns, data)`` of one topic in :meth:`messages` order: two int64 arrays and
        the list of the messages' CDR bytes."""
        d = self.topic_data([topic])[topic]
        return d.log_ns, d.publish_ns, d.data

    def topic_data(self, topics) -> dict:
        """Topic -> :class:`TopicData` (its messages as arrays, in :meth:`messages` order) of each of
        ``topics``, reading each chunk that holds any of them once."""
        topics = self.check_topics(topics)
        parts = {t: [] for t in topics}
        for f in self.files:
            summary = self._summaries[f]
            with open(f, "rb") as fh:
                if not chunkmod.indexed(summary):
                    for t in topics:
                        got = list(self._mcap_messages(fh, [t]))
                        parts[t].append((np.array([m[1] for m in got], dtype=np.int64),
                                         np.array([m[2] for m in got], dtype=np.int64), None,
                                         [m[3] for m in got]))
                    continue
                by_cid = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in parts}
                try:
                    got = chunkmod.collect(fh, summary, by_cid, f)
                except chunkmod.ChunkError as exc:
                    raise BagError(f"{exc}; scripts/bag.py recover {self.path} keeps the intact chunks") from None
                for cid, topic in by_cid.items():
                    parts[topic].append(got[cid])
        return {t: TopicData.join(ps) for t, ps in parts.items()}

    @staticmethod
    def _mcap_messages(fh, topics):
        """:meth:`messages` of one file through the ``mcap`` reader (a file without message indexes)."""
        for _sc, ch, msg in make_reader(fh).iter_messages(topics=topics, log_time_order=True):
            yield ch.topic, msg.log_time, msg.publish_time, msg.data

    def decoder(self, topic: str):
        """A function CDR bytes -> message object (fields as attributes) for ``topic``."""
        if topic in self._decoders:
            return self._decoders[topic]
        info = self.topics[self.check_topics([topic])[0]]
        problem = info.decode_problem()
        if problem:
            raise DecodeError(f"cannot decode {topic} ({info.type}): {problem}")
        from mcap_ros2._dynamic import generate_dynamic
        text = info.schema_data.decode() if info.schema_data else None
        if text is None:
            from . import msgdefs
            text = msgdefs.schema_text(info.type)
        try:
            dec = generate_dynamic(info.type, text)[info.type]
        except Exception as exc:  # mcap_ros2 raises plain exceptions on bad definitions
            raise DecodeError(f"cannot decode {topic} ({info.type}): bad definition in bag ({exc})") from None
        self._decoders[topic] = dec
        return dec

    def decoded(self, topics=None):
        """Yield ``(topic, log_time_ns, message)``; undecodable topics raise :class:`DecodeError`."""
        for topic, t, _pt, data in self.messages(topics):
            yield topic, t, self.decoder(topic)(data)


def open_bag(path) -> BagReader:
    """Open a bag directory or MCAP file for reading; :class:`BagError` if it is not a complete bag."""
    return BagReader(path)


#: times before this (2001-09-09) are sim time (record.py --use-sim-time), not a date
_SIM_TIME_BELOW_NS = 1_000_000_000 * 1_000_000_000


def _fmt_time(ns: int) -> str:
    if 0 <= ns < _SIM_TIME_BELOW_NS:
        return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d} s (sim time)"
    d = _dt.datetime.fromtimestamp(ns / 1e9, tz=_dt.timezone.utc)
    return f"{d.strftime('%b %d %Y %H:%M:%S')}.{d.microsecond // 1000:03d} UTC ({ns // 1_000_000_000}.{ns % 1_000_000_000:09d})"


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{n} B"
        n /= 1024
    return str(n)


def info_text(bag: BagReader) -> str:
    """A summary like ``ros2 bag info``: files, size, duration, start/end, per-topic type/count/rate."""
    dur_s = (bag.end_ns - bag.start_ns) / 1e9 if bag.message_count else 0.0
    size = sum(f.stat().st_size for f in bag.files)
    distro = (bag.metadata or {}).get("ros_distro", "")
    lines = [f"Files:             {', '.join(f.name for f in bag.files)}",
             f"Bag size:          {_size(size)}",
             "Storage id:        mcap",
             f"Profile:           {bag.profile} (written by {bag.library})"]
    if distro:
        lines.append(f"ROS Distro:        {distro}")
    lines += [f"Duration:          {dur_s:.9f}s",
              f"Start:             {_fmt_time(bag.start_ns) if bag.message_count else '-'}",
              f"End:               {_fmt_time(bag.end_ns) if bag.message_count else '-'}",
              f"Messages:          {bag.message_count}"]
    rows = []
    for name in sorted(bag.topics):
        t = bag.topics[name]
        rate = f"{(t.count - 1) / dur_s:.2f} Hz" if dur_s > 0 and t.count > 1 else "-"
        row = (f"Topic: {name} | Type: {t.type} | Count: {t.count} | Rate: {rate} | "
               f"Serialization Format: {t.message_encoding}")
        problem = t.decode_problem()
        if problem:
            row += f" | cannot decode: {problem}"
        rows.append(row)
    if not rows:
        rows = ["(none)"]
    lines.append("Topic information: " + rows[0])
    lines += ["                   " + r for r in rows[1:]]
    return "\n".join(lines)


def recover(path, out=None) -> tuple[Path, int, str | None]:
    """Rewrite a bag whose recorder was killed, or whose file is damaged anywhere, into a complete bag.

    :func:`recover_report` with the old return value: ``(bag_dir, messages kept, what was lost or
    None when nothing was)``.
    """
    target, rep = recover_report(path, out)
    return target, rep.messages_kept, rep.summary() if rep.damaged_anywhere or rep.messages_orphaned else None


def recover_report(path, out=None):
    """Rewrite a damaged bag into a complete one; returns ``(bag_dir, salvage.ScanReport)``.

    Scans the file record by record (:func:`salvage.scan`): keeps every intact chunk wherever the
    damage is (a torn tail from a killed recorder or a full disk, overwritten or lost bytes in the
    middle), skips what is damaged and counts it (``report.summary()``), and writes a new bag with
    summary, ``rosbag2`` metadata record and ``metadata.yaml``: in place (``out`` None; written
    beside the bag first, the original replaced only once the new one is complete) or into the new
    directory ``out`` (on another disk when this one is full). A write error leaves the original
    untouched and raises :class:`writer.BagWriteError` saying so.
    """
    from . import salvage
    p = Path(path)
    if not p.exists():
        raise BagError(f"{p}: no such file or directory")
    if p.is_dir():
        mcaps = sorted(p.glob("*.mcap"))
        if not mcaps:
            raise BagError(f"{p}: not a bag (no .mcap file)")
        if len(mcaps) > 1:
            raise BagError(f"{p}: holds {len(mcaps)} .mcap files; recover one file at a time")
        src, bag_dir = mcaps[0], p
    else:
        src, bag_dir = p, p.parent
    try:
        rep = salvage.scan(src)
    except OSError as exc:
        raise BagError(f"{src}: cannot read ({exc.strerror})") from None
    if rep.header is None and not rep.chunks and not rep.top_messages:
        raise BagError(f"{src}: not an MCAP file, or nothing in it is readable")
    target = Path(out) if out is not None else bag_dir
    if out is not None and target.exists():
        raise BagError(f"{target}: output already exists")
    tmp = target.parent / f".{target.name}.recovering"
    if tmp.exists():
        shutil.rmtree(tmp)
    name = src.name if out is None else mcap_path_for(target).name
    try:
        w = BagWriter(tmp, mcap_name=name)
        try:
            topic_of = {}
            for cid, ch in sorted(rep.channels.items()):
                sc = rep.schemas.get(ch.schema_id)
                if sc is None:
                    continue  # no definition: its messages count as orphaned below
                try:
                    prof = qosmod.load_profiles(ch.metadata.get("offered_qos_profiles", ""))
                except qosmod.QosError:
                    prof = []
                w.add_topic(ch.topic, sc.name, prof, schema=sc.data.decode(errors="replace"),
                            type_hash=ch.metadata.get("topic_type_hash", ""))
                topic_of[cid] = ch.topic
            rep.channels = {cid: ch for cid, ch in rep.channels.items() if cid in topic_of}
            for m in salvage.iter_messages(rep):
                w.write(topic_of[m.channel_id], m.data, m.log_time, m.publish_time, m.sequence)
            w.close()
        finally:
            w.abandon()  # a no-op after a clean close; after a write error: close the file, no traceback
    except BagWriteError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        hint = "" if out is not None else "; write it elsewhere with -o OUT (e.g. on another disk)"
        why = f"cannot write {target} ({exc.reason})" if getattr(exc, "reason", None) else str(exc)
        raise BagWriteError(f"recovering {src}: {why}; the original is unchanged{hint}") from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out is None:
        os.replace(tmp / name, bag_dir / name)
        os.replace(tmp / "metadata.yaml", bag_dir / "metadata.yaml")
        shutil.rmtree(tmp)
    else:
        os.replace(tmp, target)
    return target, rep
