"""Salvage the intact chunks of an MCAP file damaged anywhere (killed writer, full disk, bad bytes).

MCAP is a sequence of records ``opcode (1 byte) | length (uint64 LE) | body``. A killed recorder or a
full disk tears the *last* record; a bad sector or an overwritten range damages one in the middle,
and a reader that trusts the lengths then stops there (or, worse, reads garbage as messages: a
compressed chunk with flipped bytes may still decompress). :func:`scan` walks the records and trusts
nothing it has not checked:

- a Chunk is kept only when its structure adds up to its record length, it decompresses to exactly
  its ``uncompressed_size``, its CRC matches (when the writer stored one; ours and rosbag2's do), and
  its inner records (Schema, Channel, Message) parse to its end exactly;
- a damaged chunk whose record frame is sound is skipped by its length; the MessageIndex records
  written after it, if intact, say how many messages it held (counted as lost);
- where the framing itself is broken (a bad opcode or a length past the end of the file), the scan
  looks for the next position where a Chunk passing every check above, or the DataEnd record that
  opens the summary, begins, and goes on from there; the bytes in between are counted as skipped;
- Schema and Channel records are collected from the intact chunks *and* from the summary section
  (which repeats all of them), so messages whose definition sat in a damaged chunk are still
  written when the summary is intact; otherwise they are counted as lost with the reason.

Two passes keep memory to one chunk: :func:`scan` records where the good chunks are,
:func:`iter_messages` decompresses them again one at a time. Standard library and mcap (its decompression and CRC check).
"""
from __future__ import annotations

import mmap
import struct
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.records import Channel, Chunk, Header, Message, MessageIndex, Schema, Statistics
from mcap.stream_reader import get_chunk_data_stream

__all__ = ["ScanReport", "scan", "iter_messages"]

MAGIC = b"\x89MCAP0\r\n"
_HDR = struct.Struct("<BQ")  # opcode, length
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK, _OP_MESSAGE_INDEX = 1, 2, 3, 4, 5, 6, 7
_OP_STATISTICS, _OP_DATA_END = 0x0B, 0x0F
_MAX_OP = 0x0F
_DATA_END = _HDR.pack(_OP_DATA_END, 4)


class _Bad(Exception):
    """This record is damaged (the message says how)."""


@dataclass
class ScanReport:
    """What :func:`scan` found. ``chunks``: (offset, length) of every intact chunk record;
    ``damaged``: (offset, length, why) of every damaged or skipped range."""

    path: Path
    size: int
    header: Header | None = None
    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    chunks: list = field(default_factory=list)
    top_messages: list = field(default_factory=list)  # (offset, length) of messages outside chunks
    damaged: list = field(default_factory=list)
    chunks_lost: int = 0
    messages_lost_indexed: int = 0   # in damaged chunks, counted from their intact message indexes
    messages_total: int | None = None  # from an intact Statistics record (a closed file)
    messages_kept: int = 0           # set by iter_messages
    messages_orphaned: int = 0       # in intact chunks, channel definition lost (set by iter_messages)
    bytes_skipped: int = 0
    skip_places: int = 0
    torn_tail: int = 0               # bytes of an incomplete last record

    @property
    def damaged_anywhere(self) -> bool:
        return bool(self.damaged) or self.torn_tail > 0

    def summary(self) -> str:
        """One line: what was kept and what was lost."""
        kept = f"{self.messages_kept} messages in {len(self.chunks)} intact chunks kept"
        if not self.damaged_anywhere and not self.messages_orphaned:
            return kept + "; no damage found"
        lost = []
        if self.messages_total is not None:
            lost.append(f"{max(0, self.messages_total - self.messages_kept)} of {self.messages_total} "
                        f"messages lost")
        elif self.messages_lost_indexed:
            lost.append(f"at least {self.messages_lost_indexed} messages lost (counted from the message "
                        f"indexes; a torn last chunk has none)")
        if self.chunks_lost:
            lost.append(f"{self.chunks_lost} damaged chunk(s) dropped")
        if self.messages_orphaned:
            lost.append(f"{self.messages_orphaned} messages dropped whose channel definition was in a "
                        f"damaged part")
        if self.bytes_skipped:
            lost.append(f"{self.bytes_skipped} unreadable bytes skipped in {self.skip_places} place(s)")
        if self.damaged:
            lost.append(f"first damage at offset {self.damaged[0][0]}: {self.damaged[0][2]}")
        if self.torn_tail:
            lost.append(f"a torn last record of {self.torn_tail} bytes dropped")
        return kept + "; " + "; ".join(lost)


def _stream(body) -> ReadDataStream:
    return ReadDataStream(BytesIO(body))


def _read_exact(reader, body, *args):
    """Parse ``body`` with an mcap record reader; it must consume the body exactly."""
    s = _stream(body)
    try:
        rec = reader(s, *args)
    except Exception as exc:  # noqa: BLE001 - mcap raises EndOfFile, struct.error, UnicodeDecodeError
        raise _Bad(f"{type(exc).__name__}: {exc}") from None
    if s.count != len(body):
        raise _Bad(f"record holds {len(body)} bytes but its fields take {s.count}")
    return rec


_MSG = struct.Struct("<HIQQ")  # channel_id, sequence, log_time, publish_time


def _chunk_records(body: bytes, messages: bool = True) -> list:
    """The checked inner records of a chunk record body (raises :class:`_Bad`); ``messages`` False:
    check the messages' frames but return only the definitions (the scan pass)."""
    if len(body) < 40:
        raise _Bad("chunk record too short")
    start, end, usize, crc, clen = struct.unpack_from("<QQQII", body, 0)
    if clen > 16 or 32 + clen + 8 > len(body):
        raise _Bad("chunk header does not add up")
    comp = bytes(body[32:32 + clen])
    (dlen,) = struct.unpack_from("<Q", body, 32 + clen)
    data = body[40 + clen:]
    if dlen != len(data):
        raise _Bad("chunk data length does not match its record length")
    try:
        chunk = Chunk(compression=comp.decode(), data=bytes(data), message_start_time=start,
                      message_end_time=end, uncompressed_crc=crc, uncompressed_size=usize)
        # mcap's own decompression (zstd, lz4, none) and CRC check (when the writer stored one)
        stream, n = get_chunk_data_stream(chunk, validate_crc=True)
        raw = stream.read(n) if n else b""
    except Exception as exc:  # noqa: BLE001 - zstd/lz4 errors, CRCValidationError, unknown compression
        raise _Bad(f"chunk does not decompress or check ({type(exc).__name__}: {exc})") from None
    if len(raw) != usize:
        raise _Bad(f"chunk decompresses to {len(raw)} bytes, not its {usize}")
    out, pos = [], 0
    while pos < len(raw):
        if pos + 9 > len(raw):
            raise _Bad("torn record inside chunk")
        op, length = _HDR.unpack_from(raw, pos)
        rbody = raw[pos + 9:pos + 9 + length]
        if len(rbody) != length:
            raise _Bad("record inside chunk runs past its end")
        if op == _OP_SCHEMA:
            out.append(_read_exact(Schema.read, rbody))
        elif op == _OP_CHANNEL:
            out.append(_read_exact(Channel.read, rbody))
        elif op == _OP_MESSAGE:
            if length < 22:
                raise _Bad("message record too short")
            if messages:
                cid, seq, log_time, pub_time = _MSG.unpack_from(rbody, 0)
                out.append(Message(channel_id=cid, sequence=seq, log_time=log_time, publish_time=pub_time,
                                   data=rbody[22:]))
        elif not 1 <= op <= _MAX_OP:
            raise _Bad(f"bad opcode {op} inside chunk")
        pos += 9 + length
    return out


def _valid_chunk_at(buf, pos: int, size: int) -> bool:
    if pos + 9 > size or buf[pos] != _OP_CHUNK:
        return False
    _op, length = _HDR.unpack_from(buf, pos)
    if pos + 9 + length > size or length < 40:
        return False
    clen = struct.unpack_from("<I", buf, pos + 9 + 28)[0]
    if clen > 16 or 40 + clen > length or struct.unpack_from("<Q", buf, pos + 9 + 32 + clen)[0] != length - 40 - clen:
        return False
    try:
        _chunk_records(buf[pos + 9:pos + 9 + length], messages=False)
    except _Bad:
        return False
    return True


def _resync(buf, pos: int, size: int) -> int | None:
    """The next offset after ``pos`` where an intact Chunk or the DataEnd record starts, else None."""
    p = pos + 1
    while p < size:
        c = buf.find(b"\x06", p)
        d = buf.find(_DATA_END, p)
        cands = [x for x in (c, d) if x >= 0]
        if not cands:
            return None
        q = min(cands)
        if q == d and q + 13 <= size:
            return q
        if q == c and _valid_chunk_at(buf, q, size):
            return q
        p = q + 1
    return None


def _note_damage(rep: ScanReport, start: int, end: int, why: str) -> None:
    rep.damaged.append((start, end - start, why))
    rep.bytes_skipped += end - start
    rep.skip_places += 1


def scan(path) -> ScanReport:
    """Walk ``path`` (an MCAP file) and report its intact chunks and definitions (module doc)."""
    path = Path(path)
    with open(path, "rb") as fh:
        size = fh.seek(0, 2)
        rep = ScanReport(path=path, size=size)
        if size < 8:
            rep.torn_tail = size
            return rep
        buf = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            _scan(buf, rep)
        finally:
            buf.close()
    return rep


def _keep_definitions(rep: ScanReport, records) -> None:
    for r in records:
        if isinstance(r, Schema):
            rep.schemas.setdefault(r.id, r)
        elif isinstance(r, Channel):
            rep.channels.setdefault(r.id, r)


def _scan(buf, rep: ScanReport) -> None:
    size = rep.size
    pos = 8 if buf[:8] == MAGIC else 0
    if pos == 0:
        nxt = _resync(buf, -1, size)
        if nxt is None:
            _note_damage(rep, 0, size, "no MCAP magic and no intact chunk")
            return
        _note_damage(rep, 0, nxt, "bad magic bytes")
        pos = nxt
    last_chunk_bad = False
    while pos < size:
        if pos + 9 > size:
            if buf[pos:size] not in (MAGIC[:size - pos],):
                rep.torn_tail = size - pos
            return
        op, length = _HDR.unpack_from(buf, pos)
        end = pos + 9 + length
        if not 1 <= op <= _MAX_OP or end > size:
            nxt = _resync(buf, pos, size)
            if nxt is None:
                if 1 <= op <= _MAX_OP and end > size:
                    rep.torn_tail = size - pos  # the last record was being written
                    if op == _OP_CHUNK:
                        rep.chunks_lost += 1
                else:
                    _note_damage(rep, pos, size, f"bad record frame (opcode {op}, length {length})")
                return
            _note_damage(rep, pos, nxt, f"bad record frame (opcode {op}, length {length})")
            pos, last_chunk_bad = nxt, False
            continue
        body = buf[pos + 9:end]
        try:
            if op == _OP_CHUNK:
                try:
                    records = _chunk_records(body, messages=False)
                except _Bad as exc:
                    # only this chunk is damaged, unless its length is: an intact chunk that starts
                    # inside the extent it claims says so (then go on from that one)
                    nxt = _resync(buf, pos, size)
                    rep.chunks_lost += 1
                    if nxt is not None and nxt < end:
                        _note_damage(rep, pos, nxt, f"chunk with a bad length: {exc}")
                        pos, last_chunk_bad = nxt, False
                    else:
                        rep.damaged.append((pos, end - pos, f"chunk: {exc}"))
                        pos, last_chunk_bad = end, True
                    continue
                _keep_definitions(rep, records)
                rep.chunks.append((pos, end - pos))
                last_chunk_bad = False
            elif op == _OP_MESSAGE_INDEX:
                idx = _read_exact(MessageIndex.read, body)
                if last_chunk_bad:
                    rep.messages_lost_indexed += len(idx.records)
            elif op in (_OP_SCHEMA, _OP_CHANNEL):
                _keep_definitions(rep, [_read_exact(Schema.read if op == _OP_SCHEMA else Channel.read, body)])
            elif op == _OP_MESSAGE:
                _read_exact(Message.read, body, length)
                rep.top_messages.append((pos, end - pos))
            elif op == _OP_HEADER and rep.header is None:
                rep.header = _read_exact(Header.read, body)
            elif op == _OP_STATISTICS:
                rep.messages_total = _read_exact(Statistics.read, body).message_count
            elif op == _OP_FOOTER:
                return  # the closing magic follows
            if op != _OP_CHUNK and op != _OP_MESSAGE_INDEX:
                last_chunk_bad = False
        except _Bad as exc:
            nxt = _resync(buf, pos, size)
            _note_damage(rep, pos, size if nxt is None else nxt, f"opcode {op}: {exc}")
            if nxt is None:
                return
            pos, last_chunk_bad = nxt, False
            continue
        pos = end


def iter_messages(rep: ScanReport):
    """Yield the :class:`mcap.records.Message` of the intact chunks (each chunk in log-time order)
    and of the unchunked messages, whose channel definition is known; counts kept and orphaned
    messages into ``rep``."""
    with open(rep.path, "rb") as fh:
        buf = mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            for off, length in rep.chunks:
                msgs = [r for r in _chunk_records(buf[off + 9:off + length]) if isinstance(r, Message)]
                msgs.sort(key=lambda m: m.log_time)
                for m in msgs:
                    if m.channel_id in rep.channels:
                        rep.messages_kept += 1
                        yield m
                    else:
                        rep.messages_orphaned += 1
            for off, length in rep.top_messages:
                m = Message.read(_stream(buf[off + 9:off + length]), length - 9)
                if m.channel_id in rep.channels:
                    rep.messages_kept += 1
                    yield m
                else:
                    rep.messages_orphaned += 1
        finally:
            buf.close()
