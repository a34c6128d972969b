"""Storage errors and damaged bags: a full disk or a file-size limit gives one clear error
naming the path and exit 2, keeps every message already flushed recoverable, and ``bag.py recover``
keeps every intact chunk of a bag damaged anywhere, saying how much it kept and lost.

Disk full without root-only tricks: in-process, the writer's file object is replaced by one that
fails with ENOSPC (or EFBIG) once a byte budget is spent (the writer module's ``open``); for the scripts, a
subprocess with RLIMIT_FSIZE and SIGXFSZ ignored, so ``write`` fails with EFBIG.
"""
from __future__ import annotations

import errno
import io
import os
import resource
import shutil
import signal
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from ftx8_interfaces_py.bag import BagError, BagWriteError, BagWriter, open_bag, recover
from ftx8_interfaces_py.bag import writer as writer_mod

ROOT = Path(__file__).resolve().parents[2]
BAG_PY = ROOT / "scripts" / "bag.py"
TOPIC = "/t"


def _cdr(i: int) -> bytes:
    """A std_msgs/Float64 CDR message carrying i (so a kept message says which one it is)."""
    return b"\x00\x01\x00\x00" + struct.pack("<d", float(i))


def _value(data: bytes) -> int:
    return int(struct.unpack_from("<d", data, 4)[0])


def _write_bag(bag: Path, n: int = 3000, chunk_size: int = 2048, flush_every: int | None = None) -> BagWriter:
    w = BagWriter(bag, chunk_size=chunk_size)
    w.add_topic(TOPIC, "std_msgs/msg/Float64", [])
    for i in range(n):
        w.write(TOPIC, _cdr(i) + os.urandom(24), 1_000_000 * i)
        if flush_every and (i + 1) % flush_every == 0:
            w.flush()
    return w


def recover_report(bag, out=None):
    from ftx8_interfaces_py.bag import recover_report as rr  # here: a missing name fails only its tests
    return rr(bag, out)


def _values(bag) -> list[int]:
    return sorted(_value(d) for _t, _lt, _pt, d in open_bag(bag).messages())


def _chunks(mcap: Path) -> list[tuple[int, int, int]]:
    """(offset, length, messages) of every chunk of a complete file, from its summary's chunk
    indexes, each chunk decoded with mcap's own reader (independent of bag.salvage)."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk
    data = mcap.read_bytes()
    with open(mcap, "rb") as fh:
        cis = make_reader(fh).get_summary().chunk_indexes
    out = []
    for ci in cis:
        body = data[ci.chunk_start_offset + 9:ci.chunk_start_offset + ci.chunk_length]
        chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
        out.append((ci.chunk_start_offset, ci.chunk_length,
                    sum(isinstance(r, Message) for r in breakup_chunk(chunk))))
    return out


class _Full(io.FileIO):
    """A file that takes ``budget`` bytes, then fails like a full disk (what fits is written)."""

    def __init__(self, path, budget: int, err: int):
        super().__init__(path, "wb")
        self.budget, self.err = budget, err

    def write(self, b):
        b = memoryview(b)
        if self.budget <= 0:
            raise OSError(self.err, os.strerror(self.err))
        n = super().write(b[:self.budget])
        self.budget -= n
        return n


def _full_disk(monkeypatch, budget: int, err: int = errno.ENOSPC) -> None:
    # the writer module's open(path, "wb"): the bag file becomes a disk with ``budget`` bytes free
    monkeypatch.setattr(writer_mod, "open", lambda path, mode="r", *a, **k: io.BufferedWriter(
        _Full(path, budget, err)), raising=False)


# --- the writer on a full disk --------------------------------------------------------------------

@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EFBIG], ids=["ENOSPC", "EFBIG"])
def test_writer_on_a_full_disk_raises_one_error_and_keeps_what_was_flushed(tmp_path, monkeypatch, err):
    _full_disk(monkeypatch, budget=20_000, err=err)
    bag = tmp_path / "full"
    w = BagWriter(bag, chunk_size=2048)
    w.add_topic(TOPIC, "std_msgs/msg/Float64", [])
    written = 0
    with pytest.raises(BagWriteError) as e:
        for i in range(100_000):
            w.write(TOPIC, _cdr(i) + os.urandom(24), 1_000_000 * i)
            written += 1
            if written % 100 == 0:
                w.flush()
    msg = str(e.value)
    assert msg.startswith(f"{w.path}: cannot write ({os.strerror(err)}, {errno.errorcode[err]})"), msg
    assert f"scripts/bag.py recover {bag}" in msg and "\n" not in msg
    flushed = w.flushed
    assert 0 < flushed <= written
    # nothing more is written, and neither another write nor close raises a traceback-worthy error
    with pytest.raises(BagWriteError):
        w.write(TOPIC, _cdr(-1), 0)
    w.close()
    assert w.closed and not (bag / "metadata.yaml").exists()
    monkeypatch.undo()  # the disk has room again for the recovered copy
    out, rep = recover_report(bag, tmp_path / "fixed")
    kept = _values(out)
    # every flushed message is back, in order, and only messages that were written
    assert kept[:flushed] == list(range(flushed)) and kept == list(range(len(kept)))
    assert rep.messages_kept == len(kept) and rep.torn_tail > 0


def test_writer_close_on_a_full_disk_raises_once_and_the_bag_recovers(tmp_path, monkeypatch):
    _full_disk(monkeypatch, budget=1 << 30)
    w = _write_bag(tmp_path / "b", n=500, chunk_size=1 << 20)
    w.flush()  # 500 messages in the file
    size = w.path.stat().st_size
    w._file.raw.budget = 0  # the disk fills up now
    for i in range(500, 600):
        w.write(TOPIC, _cdr(i), 1_000_000 * i)  # into the open chunk (memory)
    with pytest.raises(BagWriteError, match=r"No space left on device.* the 500 messages flushed before"):
        w.close()  # the last chunk and the summary do not fit
    w.close()  # again: nothing, no traceback
    assert w.closed and w.path.stat().st_size == size and not (tmp_path / "b" / "metadata.yaml").exists()
    monkeypatch.undo()
    out, n, why = recover(tmp_path / "b", tmp_path / "fixed")
    assert _values(out) == list(range(500)) and n == 500


def test_unwritable_bag_directory_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    with pytest.raises(BagWriteError, match=r"cannot create bag directory \(Not a directory\)"):
        BagWriter(blocker / "bag")


# --- recover on damaged bags ----------------------------------------------------------------------

def _damage(bag: Path, at: float, length: int, pattern: bytes | None = None, drop_summary: bool = False):
    """Overwrite ``length`` bytes at fraction ``at`` of the file; returns the damaged byte range."""
    f = next(bag.glob("*.mcap"))
    b = bytearray(f.read_bytes())
    o = int(len(b) * at)
    b[o:o + length] = (pattern * length)[:length] if pattern else os.urandom(length)
    if drop_summary:  # a killed recorder: no summary, no metadata.yaml
        with open(f, "rb") as fh:
            data_end = make_reader(fh).get_summary().chunk_indexes[-1]
        del b[data_end.chunk_start_offset + data_end.chunk_length:]
        (bag / "metadata.yaml").unlink()
    f.write_bytes(bytes(b))
    return o, o + length


@pytest.mark.parametrize("case", ["flipped bytes in a chunk", "zeroed record frames", "killed and damaged"])
def test_recover_keeps_every_intact_chunk_of_a_bag_damaged_mid_file(tmp_path, case):
    bag = tmp_path / "bag"
    _write_bag(bag, n=3000).close()
    chunks = _chunks(next(bag.glob("*.mcap")))
    assert len(chunks) > 20 and sum(n for *_, n in chunks) == 3000
    if case == "flipped bytes in a chunk":
        lo, hi = _damage(bag, 0.5, 16)  # inside one chunk: it still decompresses, its CRC does not match
    elif case == "zeroed record frames":
        lo, hi = _damage(bag, 0.3, 3000, pattern=b"\0")  # spans record headers: the framing is lost
    else:
        lo, hi = _damage(bag, 0.4, 500, pattern=b"\xff", drop_summary=True)
    hit = [(off, ln, n) for off, ln, n in chunks if off < hi and off + ln > lo]
    assert hit
    expect_kept = 3000 - sum(n for *_, n in hit)
    out, rep = recover_report(bag, tmp_path / "fixed")
    kept = _values(out)
    assert len(kept) == expect_kept == rep.messages_kept, rep.summary()
    assert len(set(kept)) == len(kept) and set(kept) <= set(range(3000))
    assert len(rep.chunks) == len(chunks) - len(hit)
    # a chunk whose frame is intact is counted as dropped; where the framing is lost, the bytes are
    assert rep.chunks_lost == len(hit) or (case == "zeroed record frames" and rep.bytes_skipped >= hi - lo)
    text = rep.summary()
    assert f"{expect_kept} messages in {len(chunks) - len(hit)} intact chunks kept" in text
    assert f"{len(hit)} damaged chunk(s) dropped" in text or "unreadable bytes skipped" in text
    if case != "killed and damaged":  # the summary's statistics give the exact loss
        assert f"{3000 - expect_kept} of 3000 messages lost" in text


def test_recover_uses_the_summarys_definitions_when_the_first_chunk_is_damaged(tmp_path):
    bag = tmp_path / "bag"
    _write_bag(bag, n=3000).close()
    chunks = _chunks(next(bag.glob("*.mcap")))
    f = next(bag.glob("*.mcap"))
    b = bytearray(f.read_bytes())
    off, ln, n0 = chunks[0]  # holds the only in-data Schema and Channel records
    b[off + ln // 2:off + ln // 2 + 8] = b"\xa5" * 8
    f.write_bytes(bytes(b))
    out, rep = recover_report(bag, tmp_path / "fixed")
    assert _values(out) == list(range(n0, 3000)), rep.summary()
    assert open_bag(out).topics[TOPIC].type == "std_msgs/msg/Float64"


def test_recover_of_a_real_rosbag2_file_with_a_damaged_summary(tmp_path):
    """A file written by ros2 bag (Jazzy; one chunk), its summary section overwritten: the indexed
    reader refuses it, recover keeps every message of its intact chunk."""
    src = ROOT / "test" / "fixtures" / "rosbag2" / "talker.mcap"
    total = open_bag(src).message_count
    with open(src, "rb") as fh:
        (ci,) = make_reader(fh).get_summary().chunk_indexes
    b = bytearray(src.read_bytes())
    end = ci.chunk_start_offset + ci.chunk_length
    b[end + 40:len(b) - 30] = os.urandom(len(b) - 30 - end - 40)
    (tmp_path / "in").mkdir()
    f = tmp_path / "in" / "talker.mcap"
    f.write_bytes(bytes(b))
    with pytest.raises(BagError):
        open_bag(f)
    out, rep = recover_report(f, tmp_path / "fixed")
    assert open_bag(out).message_count == total == rep.messages_kept and len(rep.chunks) == 1, rep.summary()
    assert sorted(open_bag(out).topics) == sorted(open_bag(src).topics)


# --- the scripts --------------------------------------------------------------------------------

def _limited(limit: int):
    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # inherited across exec: write fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return pre


def test_bag_py_recover_in_place_on_a_full_disk_exits_2_and_leaves_the_original(tmp_path):
    bag = tmp_path / "bag"
    _write_bag(bag, n=6000).close()
    _damage(bag, 0.5, 2000, pattern=b"\0", drop_summary=True)
    f = next(bag.glob("*.mcap"))
    before = f.read_bytes()
    r = subprocess.run([sys.executable, str(BAG_PY), "recover", str(bag)], capture_output=True, text=True,
                       timeout=120, preexec_fn=_limited(len(before) // 3))
    assert r.returncode == 2, r.stderr[-2000:]
    line = r.stderr.strip()
    assert "\n" not in line and "Traceback" not in line, line
    assert line.startswith("bag.py recover: error: recovering ") and "File too large" in line
    assert "the original is unchanged; write it elsewhere with -o OUT" in line
    assert f.read_bytes() == before and not list(tmp_path.glob(".*recovering"))
    # written beside it, with room: every intact chunk
    r = subprocess.run([sys.executable, str(BAG_PY), "recover", str(bag), "-o", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    n = open_bag(tmp_path / "out").message_count
    assert 0 < n < 6000 and f"recovered {n} messages into {tmp_path / 'out'}: {n} messages in" in r.stdout
    assert "damaged chunk(s) dropped" in r.stdout or "unreadable bytes skipped" in r.stdout


def test_simulate_json_on_a_full_disk_is_one_line_exit_2(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "--t-end", "0.2", "--quiet",
                        "--log", str(tmp_path / "log.npz")], capture_output=True, text=True, timeout=120,
                       preexec_fn=_limited(4096), cwd=ROOT)
    assert r.returncode == 2, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    assert f"simulate.py: error: {tmp_path / 'log.tmp.npz'}: cannot write (File too large)" in r.stderr
    assert not list(tmp_path.iterdir())


def test_a_jit_cache_that_cannot_be_written_is_a_warning_not_a_crash(monkeypatch, capsys):
    """On a full disk numba's cache write raised out of the first call of every kernel (simulate.py
    under a file-size limit with a cold cache died with that traceback); the kernel now runs."""
    from ftx8_control import jit
    if not jit.JIT_ENABLED:
        pytest.skip("NUMBA_DISABLE_JIT=1: nothing is compiled or cached")

    def plus_one(x):
        return x + 1.0

    disp = jit.njit(plus_one)
    monkeypatch.setattr(disp._cache, "load_overload", lambda *a, **k: None)  # compile, then save

    def full(*a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(disp._cache._cache_file, "save", full)
    monkeypatch.setattr(jit, "_CACHE_WARNED", [], raising=False)
    assert disp(1.0) == 2.0
    assert "numba cache not written (No space left on device)" in capsys.readouterr().err
