"""Write rosbag2-layout MCAP bags from serialized (CDR) messages.

A bag is a directory ``D`` holding ``D/<name(D)>_0.mcap`` and ``D/metadata.yaml``, as ``ros2 bag
record -s mcap`` (Jazzy) writes it: header profile ``ros2``; one ``ros2msg`` schema per type (with
nested definitions, :func:`msgdefs.schema_text`); channels with message encoding ``cdr`` and metadata
``offered_qos_profiles`` + ``topic_type_hash``; zstd chunks; a Metadata record ``rosbag2`` holding
``serialized_metadata`` (the bag metadata, version 9). Message data is stored exactly as received.

``metadata.yaml`` is written only by :meth:`BagWriter.close`, so a bag without it is visibly
incomplete (see :func:`reader.recover`). :meth:`BagWriter.flush` ends the open chunk and flushes the
file; a recorder calls it about once a second to bound what a kill can lose.

Storage errors (a full disk, ``ENOSPC``; a file-size limit, ``EFBIG``; an unwritable directory,
``EACCES``) become one :class:`BagWriteError` naming the path, the reason and what is kept. After
the first write error the writer writes nothing more (appending after a torn record would bury the
damage in the middle of the file): every chunk flushed before stays readable, ``bag.py recover``
rewrites them into a complete bag, and :meth:`BagWriter.close` (or :meth:`BagWriter.abandon`) then
only releases the file, without a traceback.
"""
from __future__ import annotations

import errno
import os
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from . import msgdefs, qos as qosmod

__all__ = ["BagWriter", "BagWriteError", "bag_metadata", "mcap_path_for"]

METADATA_VERSION = 9


class BagWriteError(RuntimeError):
    """The bag cannot be created or written."""


def mcap_path_for(bag_dir) -> Path:
    """``D/<name(D)>_0.mcap`` (rosbag2's first split file)."""
    bag_dir = Path(bag_dir)
    return bag_dir / f"{bag_dir.resolve().name}_0.mcap"


def bag_metadata(topics: list[dict], counts: dict, start_ns: int, end_ns: int, files: list[str],
                 compression: str = "") -> dict:
    """The ``rosbag2_bagfile_information`` mapping (version 9). ``topics``: dicts with keys
    ``name, type, offered_qos_profiles (list of dicts), type_description_hash``."""
    count = int(sum(counts.values()))
    if count == 0:
        start_ns, duration = 0, 0
    else:
        duration = max(0, end_ns - start_ns)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start_ns},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {
                "name": t["name"], "type": t["type"], "serialization_format": "cdr",
                "offered_qos_profiles": [qosmod.normalize_profile(p) for p in t["offered_qos_profiles"]],
                "type_description_hash": t.get("type_description_hash", ""),
            }, "message_count": int(counts.get(t["name"], 0))}
            for t in topics],
        "compression_format": compression,
        "compression_mode": "",
        "relative_file_paths": list(files),
        "files": [{"path": f, "starting_time": {"nanoseconds_since_epoch": start_ns},
                   "duration": {"nanoseconds": duration}, "message_count": count} for f in files],
        "custom_data": None,
        "ros_distro": os.environ.get("ROS_DISTRO") or "jazzy",
    }


class BagWriter:
    """A bag being written. Use as a context manager or call :meth:`close`.

    Parameters
    ----------
    bag_dir : path
        Directory to create; it must not exist yet (as with ``ros2 bag record -o``).
    chunk_size : int
        Uncompressed chunk size, bytes, at which a chunk is ended and compressed.
    """

    def __init__(self, bag_dir, chunk_size: int = 1 << 20, mcap_name: str | None = None):
        self.bag_dir = Path(bag_dir)
        if self.bag_dir.exists():
            raise BagWriteError(f"{self.bag_dir}: output already exists (choose a new bag directory)")
        try:
            self.bag_dir.mkdir(parents=True)
        except OSError as exc:
            raise BagWriteError(f"{self.bag_dir}: cannot create bag directory ({exc.strerror})") from None
        self.path = self.bag_dir / mcap_name if mcap_name else mcap_path_for(self.bag_dir)
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, dict] = {}
        self._channels: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.start_ns: int | None = None
        self.end_ns: int | None = None
        self.closed = False
        self.error: BagWriteError | None = None  # the first storage error; nothing is written after it
        self.flushed = 0  # messages known to be in the file (their chunks written and flushed)
        self._written = 0
        try:
            self._file = open(self.path, "wb")
        except OSError as exc:
            raise BagWriteError(f"{self.path}: cannot create the bag file ({exc.strerror})") from None
        self._mcap = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._io(self._mcap.start, profile="ros2", library="ftx8 bag writer (mcap-python)")

    def _io(self, fn, *args, **kw):
        """Call ``fn`` (an mcap or file operation); a storage error becomes :attr:`error`, raised."""
        if self.error is not None:
            raise self.error
        try:
            return fn(*args, **kw)
        except OSError as exc:
            why = exc.strerror or str(exc)
            name = errno.errorcode.get(exc.errno, "")
            self.error = BagWriteError(
                f"{self.path}: cannot write ({why}{', ' + name if name else ''}); recording stopped: the "
                f"{self.flushed} messages flushed before stay readable (scripts/bag.py recover "
                f"{self.bag_dir})")
            self.error.errno, self.error.reason = exc.errno, f"{why}{', ' + name if name else ''}"
            raise self.error from None

    def add_topic(self, name: str, msg_type: str, offered_qos_profiles=(), schema: str | None = None,
                  type_hash: str | None = None) -> int:
        """Register topic ``name`` of ``msg_type``; returns the channel id. ``schema`` and
        ``type_hash`` default to the installed definitions (:mod:`msgdefs`)."""
        if name in self._channels:
            return self._channels[name]
        full = msgdefs.normalize_type(msg_type)
        if full not in self._schemas:
            text = schema if schema is not None else msgdefs.schema_text(full)
            self._schemas[full] = self._io(self._mcap.register_schema, full, "ros2msg", text.encode())
        if type_hash is None:
            try:
                type_hash = msgdefs.type_hash(full)
            except msgdefs.MsgDefError:
                type_hash = ""
        profiles = [qosmod.normalize_profile(p) for p in offered_qos_profiles]
        meta = {"offered_qos_profiles": qosmod.dump_profiles(profiles), "topic_type_hash": type_hash}
        cid = self._io(self._mcap.register_channel, name, "cdr", self._schemas[full], meta)
        self._channels[name] = cid
        self._topics[name] = {"name": name, "type": full, "offered_qos_profiles": profiles,
                              "type_description_hash": type_hash}
        self.counts[name] = 0
        return cid

    def add_channel(self, name: str, schema_name: str, schema_encoding: str, schema_data: bytes,
                    message_encoding: str) -> int:
        """Register a channel that is not a ROS topic (e.g. a Foxglove ``protobuf`` SceneUpdate or a
        ``json`` channel): in the MCAP file for Foxglove and PlotJuggler, not in ``metadata.yaml``
        (rosbag2 lists ROS topics only; ``bag.py``, ``play.py`` and ``ros2 bag`` skip it)."""
        if name in self._channels:
            return self._channels[name]
        key = f"{schema_encoding}:{schema_name}"
        if key not in self._schemas:
            self._schemas[key] = self._mcap.register_schema(schema_name, schema_encoding, schema_data)
        cid = self._mcap.register_channel(name, message_encoding, self._schemas[key], {})
        self._channels[name] = cid
        self.counts[name] = 0
        return cid

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None,
              sequence: int = 0) -> None:
        """Append one serialized message (CDR with its encapsulation header) to ``topic``."""
        cid = self._channels[topic]
        self._io(self._mcap.add_message, cid, log_time=log_time_ns, data=data,
                 publish_time=log_time_ns if publish_time_ns is None else publish_time_ns, sequence=sequence)
        self._written += 1
        self.counts[topic] += 1
        if self.start_ns is None or log_time_ns < self.start_ns:
            self.start_ns = log_time_ns
        if self.end_ns is None or log_time_ns > self.end_ns:
            self.end_ns = log_time_ns

    def flush(self) -> None:
        """End the open chunk and push everything to the OS (a kill after this loses nothing)."""
        if not self.closed:
            self._io(self._mcap.flush)
            self.flushed = self._written

    def metadata(self) -> dict:
        counts = {k: v for k, v in self.counts.items() if k in self._topics}  # ROS topics only
        return bag_metadata(list(self._topics.values()), counts, self.start_ns or 0,
                            self.end_ns or 0, [self.path.name], compression="")

    def close(self) -> None:
        """Write the summary, the ``rosbag2`` metadata record and ``metadata.yaml``."""
        if self.closed:
            return
        if self.error is not None:  # already reported: release the file, keep what it holds
            self.abandon()
            return
        info = self.metadata()
        try:
            self._io(self._mcap.add_metadata, "rosbag2", {"serialized_metadata": yaml.safe_dump(
                info, sort_keys=False, default_flow_style=False)})
            self._io(self._mcap.finish)
            self._io(self._file.flush)
            self.flushed = self._written
            self._io(os.fsync, self._file.fileno())
            self._io(self._file.close)
        except BagWriteError:
            self.abandon()
            raise
        self.closed = True
        tmp = self.bag_dir / "metadata.yaml.tmp"
        try:
            tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False,
                                          default_flow_style=False))
            os.replace(tmp, self.bag_dir / "metadata.yaml")
        except OSError as exc:
            try:
                tmp.unlink()
            except OSError:
                pass
            self.error = BagWriteError(
                f"{self.bag_dir / 'metadata.yaml'}: cannot write ({exc.strerror}); {self.path} is complete "
                f"with its {self._written} messages (every bag reader opens the directory without it)")
            self.error.errno = exc.errno
            raise self.error from None

    def abandon(self) -> None:
        """Release the file without writing more (after a storage error, or to give up); what was
        flushed stays in it for ``bag.py recover``. Never raises."""
        if self.closed:
            return
        self.closed = True
        try:
            self._file.close()  # flushes the buffer one last time; it may fail again
        except OSError:
            try:  # the buffered bytes are lost (a torn last record at most); free the descriptor
                os.close(self._file.fileno())
            except (OSError, ValueError, AttributeError):
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
