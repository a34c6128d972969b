"""Read an MCAP file's messages through its indexes: only the chunks and channels asked for.

The ``mcap`` package's reader decodes every record of every chunk it opens into a Python object
(``breakup_chunk``) and orders them through a heap of Python objects: about 10 us per record, for
the topics asked for or not. Here the summary's chunk indexes say which chunks hold a wanted
channel, the chunk's message indexes (one per channel: log time and offset of each of its messages
in the decompressed chunk) say where its messages are, and numpy gathers their headers (length,
times) at those offsets in one step per chunk; decompression is zstandard's or lz4's C code. Python
then runs once per message delivered (slicing its bytes), never once per record skipped.

The order is the ``mcap`` reader's with ``log_time_order=True``, exactly: log time, then the chunk's
file offset, then the record's place in the chunk (a stable sort on log time of the messages in
file order), chunk by chunk in order of (start time, offset), so a message is handed out as soon as
no chunk not yet opened can hold an earlier one. A file without chunk indexes or message indexes
(unchunked, or written with indexing off) is not handled here: :func:`indexed` says so and the
caller reads it with the ``mcap`` reader.
"""
from __future__ import annotations

import struct

import numpy as np

__all__ = ["ChunkError", "indexed", "iter_batches", "iter_messages", "collect"]

_OP_MESSAGE, _OP_MESSAGE_INDEX, _OP_CHUNK = 0x05, 0x07, 0x06
_U64 = struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<BQQQQIL")  # opcode, record length, start, end, uncompressed size, crc, len(compression)
#: message record: opcode(1) length(8) channel_id(2) sequence(4) log_time(8) publish_time(8) data
_DATA_AT = 31
_GATHER8 = np.arange(8)


class ChunkError(ValueError):
    """An index that does not match its chunk (a damaged file); the message says where."""


def indexed(summary) -> bool:
    """Whether every chunk of the file has message indexes (what this module needs)."""
    return bool(summary is not None and summary.chunk_indexes) and all(
        ci.message_index_offsets for ci in summary.chunk_indexes)


def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "zstd":
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame
        return lz4.frame.decompress(data)
    if compression == "":
        return data
    raise ChunkError(f"chunk compression {compression!r} is not supported (zstd, lz4 or none)")


def _u64_at(buf: np.ndarray, at: np.ndarray) -> np.ndarray:
    """The little-endian uint64 at each byte offset ``at`` of ``buf`` (uint8)."""
    return buf[at[:, None] + _GATHER8].view("<u8").ravel()


def _chunk_messages(fh, ci, cids, path):
    """(records bytes, channel ids, offsets, log times, publish times) of the messages of channels
    ``cids`` in chunk ``ci``, in file order."""
    want = [c for c in cids if c in ci.message_index_offsets]
    if not want:
        return None
    idx_start = min(ci.message_index_offsets[c] for c in want)
    idx_end = ci.chunk_start_offset + ci.chunk_length + ci.message_index_length
    fh.seek(ci.chunk_start_offset)
    raw = fh.read(idx_end - ci.chunk_start_offset)
    if len(raw) < idx_end - ci.chunk_start_offset:
        raise ChunkError(f"{path}: chunk at byte {ci.chunk_start_offset} runs past the end of the file")
    op, _len, _t0, _t1, size, _crc, n_comp = _CHUNK_HEAD.unpack_from(raw, 0)
    if op != _OP_CHUNK:
        raise ChunkError(f"{path}: no chunk record at byte {ci.chunk_start_offset} (opcode {op:#x})")
    at = _CHUNK_HEAD.size
    compression = raw[at:at + n_comp].decode()
    at += n_comp
    (n_rec,) = _U64.unpack_from(raw, at)
    at += 8
    records = _decompress(compression, raw[at:at + n_rec], size)
    offs, chans = [], []
    for c in want:
        p = ci.message_index_offsets[c] - ci.chunk_start_offset
        if raw[p] != _OP_MESSAGE_INDEX:
            raise ChunkError(f"{path}: no message index of channel {c} at byte {p + ci.chunk_start_offset}")
        (n_bytes,) = struct.unpack_from("<I", raw, p + 11)
        pairs = np.frombuffer(raw, dtype="<u8", count=n_bytes // 8, offset=p + 15).reshape(-1, 2)
        offs.append(pairs[:, 1])
        chans.append(np.full(len(pairs), c, dtype=np.int64))
    off = np.concatenate(offs).astype(np.int64)
    cid = np.concatenate(chans)
    order = np.argsort(off, kind="stable")
    off, cid = off[order], cid[order]
    buf = np.frombuffer(records, dtype=np.uint8)
    if off.size and (off.min() < 0 or off.max() + _DATA_AT > len(buf)):
        raise ChunkError(f"{path}: a message index points outside its chunk at byte {ci.chunk_start_offset}")
    rec_len = _u64_at(buf, off + 1).astype(np.int64)
    got_cid = buf[off + 9].astype(np.int64) | (buf[off + 10].astype(np.int64) << 8)
    if not (np.all(buf[off] == _OP_MESSAGE) and np.array_equal(got_cid, cid)
            and np.all(off + 9 + rec_len <= len(buf)) and np.all(rec_len >= _DATA_AT - 9)):
        raise ChunkError(f"{path}: the message index of the chunk at byte {ci.chunk_start_offset} does "
                         f"not match its records")
    log = _u64_at(buf, off + 15).astype(np.int64)
    pub = _u64_at(buf, off + 23).astype(np.int64)
    return records, cid, off, off + 9 + rec_len, log, pub


def iter_batches(fh, summary, cids, path=""):
    """Yield ``(records, channel ids, data starts, data ends, log times, publish times)`` batches (numpy
    arrays; ``records`` the decompressed chunk the offsets index), in the order of the module doc."""
    cids = sorted(set(cids))
    chunks = sorted((ci for ci in summary.chunk_indexes if any(c in ci.message_index_offsets for c in cids)),
                    key=lambda ci: (ci.message_start_time, ci.chunk_start_offset))
    pending = []  # (records, cid, start, end, log, pub, chunk offset) not yet handed out
    for k, ci in enumerate(chunks):
        got = _chunk_messages(fh, ci, cids, path)
        if got is not None:
            records, cid, off, end, log, pub = got
            pending.append((records, cid, off + _DATA_AT, end, log, pub,
                            np.full(len(cid), ci.chunk_start_offset, dtype=np.int64)))
        if k + 1 < len(chunks):
            nxt = chunks[k + 1]
            bound_t, bound_c = nxt.message_start_time, nxt.chunk_start_offset
        else:
            bound_t = None
        yield from _release(pending, bound_t, bound_c if bound_t is not None else 0)


def _release(pending, bound_t, bound_c):
    """Hand out, in order, the pending messages that sort before chunk key (bound_t, bound_c)
    (all when ``bound_t`` is None); keep the rest in ``pending``."""
    if not pending:
        return
    keep = []
    out = []
    for records, cid, start, end, log, pub, coff in pending:
        if bound_t is None:
            ready = np.ones(len(log), dtype=bool)
        else:
            ready = (log < bound_t) | ((log == bound_t) & (coff < bound_c))
        if ready.all():
            out.append((records, cid, start, end, log, pub, coff))
        else:
            if ready.any():
                out.append(tuple(a[ready] if isinstance(a, np.ndarray) else a
                                 for a in (records, cid, start, end, log, pub, coff)))
            rest = ~ready
            keep.append(tuple(a[rest] if isinstance(a, np.ndarray) else a
                              for a in (records, cid, start, end, log, pub, coff)))
    pending[:] = keep
    if not out:
        return
    if len(out) == 1:
        records, cid, start, end, log, pub, coff = out[0]
        order = np.lexsort((start, coff, log))
        yield records, cid[order], start[order], end[order], log[order], pub[order]
        return
    # several chunks overlap in time: merge them (message order: log time, chunk offset, position)
    which = np.concatenate([np.full(len(o[1]), i) for i, o in enumerate(out)])
    cid, start, end, log, pub, coff = (np.concatenate([o[j] for o in out]) for j in range(1, 7))
    order = np.lexsort((start, coff, log))
    which, cid, start, end, log, pub = which[order], cid[order], start[order], end[order], log[order], pub[order]
    cut = np.flatnonzero(np.diff(which)) + 1
    for a, b in zip(np.r_[0, cut], np.r_[cut, len(which)]):
        yield out[which[a]][0], cid[a:b], start[a:b], end[a:b], log[a:b], pub[a:b]


def iter_messages(fh, summary, cids, path=""):
    """Yield ``(channel id, log_time_ns, publish_time_ns, data bytes)`` of channels ``cids``, in order."""
    for records, cid, start, end, log, pub in iter_batches(fh, summary, cids, path):
        mv = memoryview(records)
        for c, s, e, t, p in zip(cid.tolist(), start.tolist(), end.tolist(), log.tolist(), pub.tolist()):
            yield c, t, p, bytes(mv[s:e])


def collect(fh, summary, cids, path=""):
    """Channel id -> ``(log times, publish times, rows, data)`` of channels ``cids`` in one pass over
    the chunks, each channel's messages in :func:`iter_messages` order: ``rows`` the (N, L) uint8
    array of the messages when every one has L bytes (``data`` None), else ``data`` the list of
    their bytes (``rows`` None)."""
    parts = {c: [] for c in cids}
    for records, cid, start, end, log, pub in iter_batches(fh, summary, cids, path):
        buf = np.frombuffer(records, dtype=np.uint8)
        for c in np.unique(cid).tolist():
            m = cid == c
            s, e = start[m], end[m]
            n = e - s
            if n.size and np.all(n == n[0]):
                data = np.lib.stride_tricks.sliding_window_view(buf, int(n[0]))[s] if n[0] else \
                    np.zeros((len(s), 0), np.uint8)
            else:
                mv = memoryview(records)
                data = [bytes(mv[a:b]) for a, b in zip(s.tolist(), e.tolist())]
            parts[c].append((log[m], pub[m], data))
    out = {}
    for c, ps in parts.items():
        log = np.concatenate([p[0] for p in ps]) if ps else np.zeros(0, np.int64)
        pub = np.concatenate([p[1] for p in ps]) if ps else np.zeros(0, np.int64)
        arrays = [p[2] for p in ps if isinstance(p[2], np.ndarray)]
        if len(arrays) == len(ps) and len({a.shape[1] for a in arrays}) <= 1:
            rows = (arrays[0] if len(arrays) == 1 else np.concatenate(arrays)) if arrays else np.zeros((0, 0), np.uint8)
            out[c] = (log, pub, rows, None)
        else:
            data = [d for p in ps for d in (p[2] if isinstance(p[2], list) else [r.tobytes() for r in p[2]])]
            out[c] = (log, pub, None, data)
    return out
