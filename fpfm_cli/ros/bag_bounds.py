"""Bounded bag input: an MCAP file's records checked before a bag reader decompresses them.

A chunk's compressed data is small while the bytes it decompresses to are not (a 34 KB
file whose zstd chunk holds 1e8 zeros took 24 s and 7.3 GB to read). Each record of the
data section (MCAP specification: opcode, uint64 length, body) must fit in the file, and
each chunk must declare at most :data:`MAX_CHUNK_BYTES`, at most :data:`MAX_RATIO` times
its compressed size, and decompress to exactly that size, which is checked by decompressing
at most one byte more (``max_length``), never the whole of a lying chunk.
"""

from __future__ import annotations

import importlib
import struct
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from fpfm_cli.runtime.errors import FpfmError

MAGIC = b"\x89MCAP0\r\n"
FOOTER, CHUNK = 0x02, 0x06
MAX_CHUNK_BYTES = 256 * 2**20  # a chunk decompressed (writers make ~1-4 MiB chunks)
MAX_RATIO = 1000  # decompressed / compressed bytes past 1 MiB (ROS messages compress ~3-20x)
_CHUNK_HEAD = struct.Struct("<QQQI")  # start and end time, uncompressed size, its CRC


def _decompressed_length(data: bytes, compression: str, most: int) -> int:
    """How many bytes ``data`` decompresses to, counting at most ``most``."""
    if compression == "":
        return min(len(data), most)
    if compression == "zstd":
        zstd = importlib.import_module(
            "compression.zstd" if sys.version_info >= (3, 14) else "backports.zstd"
        )  # as rosbags imports it
        return len(zstd.ZstdDecompressor().decompress(data, max_length=most))
    if compression == "lz4":
        from lz4.frame import LZ4FrameDecompressor

        return len(LZ4FrameDecompressor().decompress(data, max_length=most))
    raise ValueError(f"a chunk compression of zstd, lz4 or none, found {compression!r}")


def _records(bio: BinaryIO, size: int) -> Iterator[tuple[int, int, int]]:
    """(offset, opcode, length) of each record up to the footer; the body is skipped, except a
    chunk's, which is left for the caller to read."""
    offset = len(MAGIC)
    while offset + 9 <= size:
        bio.seek(offset)
        opcode, length = struct.unpack("<BQ", bio.read(9))
        if length > size - offset - 9:
            raise ValueError(
                f"record at byte {offset} declares {length:,} bytes, more than the "
                f"{size - offset - 9:,} left in the file"
            )
        yield offset, opcode, length
        if opcode == FOOTER:
            return
        offset += 9 + length
    raise ValueError("no footer record: a cut file")


def _check_chunk(bio: BinaryIO, offset: int, length: int) -> None:
    """The chunk record at ``offset`` (its body next in ``bio``) decompresses within bounds."""
    if length > MAX_CHUNK_BYTES:
        raise ValueError(f"chunk at byte {offset}: {length:,} bytes, at most {MAX_CHUNK_BYTES:,}")
    body = bio.read(length)
    if len(body) < _CHUNK_HEAD.size + 4:
        raise ValueError(f"chunk at byte {offset}: {len(body)} bytes, too short for its header")
    declared = _CHUNK_HEAD.unpack_from(body)[2]
    at = _CHUNK_HEAD.size
    (name_length,) = struct.unpack_from("<I", body, at)
    compression = body[at + 4 : at + 4 + name_length].decode(errors="replace")
    at += 4 + name_length
    if at + 8 > len(body):
        raise ValueError(f"chunk at byte {offset}: cut in its header")
    (compressed,) = struct.unpack_from("<Q", body, at)
    data = body[at + 8 : at + 8 + compressed]
    if compressed > len(data):
        raise ValueError(f"chunk at byte {offset}: {compressed:,} compressed bytes past its end")
    if declared > MAX_CHUNK_BYTES or (declared > 2**20 and declared > MAX_RATIO * len(data)):
        raise ValueError(
            f"chunk at byte {offset} declares {declared:,} bytes from {len(data):,} compressed; "
            f"at most {MAX_CHUNK_BYTES:,} and {MAX_RATIO} times its compressed size"
        )
    got = _decompressed_length(data, compression, declared + 1)
    if got != declared:
        more = "more" if got > declared else f"{got:,}"
        raise ValueError(
            f"chunk at byte {offset} declares {declared:,} bytes, decompresses to {more}"
        )


def check_mcap(path: Path) -> None:
    """One line (:class:`FpfmError` naming ``path``) unless every record of the MCAP file fits
    in it and every chunk decompresses within the bounds; nothing is decompressed past them."""
    try:
        with path.open("rb") as bio:
            size = path.stat().st_size
            if bio.read(len(MAGIC)) != MAGIC:
                return  # not MCAP: the bag reader says what it is
            for offset, opcode, length in _records(bio, size):
                if opcode == CHUNK:
                    _check_chunk(bio, offset, length)
    except (ValueError, struct.error) as exc:
        raise FpfmError(f"{path}: {exc}; no bag is read past these bounds") from None
    except OSError as exc:
        raise FpfmError(f"{path}: {exc.strerror or exc}") from None
    except Exception as exc:  # a decompressor's own error for damaged data
        raise FpfmError(f"{path}: a damaged chunk ({type(exc).__name__}: {exc})") from None


def check_bag(bag: Path) -> None:
    """:func:`check_mcap` for ``bag`` or each ``.mcap`` file of a rosbag2 folder."""
    paths = sorted(bag.glob("*.mcap")) if bag.is_dir() else [bag]
    for path in paths:
        check_mcap(path)
