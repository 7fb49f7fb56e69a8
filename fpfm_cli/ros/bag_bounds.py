"""Bounded bag input: a bag file's records checked before a bag reader decompresses them.

A chunk's compressed data is small while the bytes it decompresses to are not (a 34 KB
MCAP file whose zstd chunk holds 1e8 zeros took 24 s and 7.3 GB to read). Each record of
an MCAP file (its specification: opcode, uint64 length, body) or of a ROS 1 bag (format
2.0: uint32 header length, header fields, uint32 data length, data) must fit in the file,
and each chunk must declare at most :data:`MAX_CHUNK_BYTES`, at most :data:`MAX_RATIO`
times its compressed size, and decompress to exactly that size, which is checked by
decompressing at most one byte more (``max_length``), never the whole of a lying chunk.
"""

from __future__ import annotations

import bz2
import importlib
import struct
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from fpfm_cli.runtime.errors import FpfmError

MCAP_MAGIC = b"\x89MCAP0\r\n"
ROS1_MAGIC = b"#ROSBAG V2.0\n"
FOOTER, CHUNK = 0x02, 0x06  # MCAP opcodes
ROS1_CHUNK = b"\x05"  # a ROS 1 record's op field
MAX_CHUNK_BYTES = 256 * 2**20  # a chunk decompressed (writers make ~1-4 MiB chunks)
MAX_HEADER_BYTES = 16 * 2**20  # a ROS 1 record header (a connection's message definitions)
MAX_RATIO = 1000  # decompressed / compressed bytes past RATIO_FROM (ROS messages: ~3-20x)
RATIO_FROM = 16 * 2**20  # below it any ratio: a uniform map or costmap compresses ~5000x
_CHUNK_HEAD = struct.Struct("<QQQI")  # MCAP: start and end time, uncompressed size, its CRC


def _decompressed_length(data: bytes, compression: str, most: int) -> int:
    """How many bytes ``data`` decompresses to, counting at most ``most``."""
    if compression in ("", "none"):
        return min(len(data), most)
    if compression == "zstd":
        zstd = importlib.import_module(
            "compression.zstd" if sys.version_info >= (3, 14) else "backports.zstd"
        )  # as rosbags imports it
        return len(zstd.ZstdDecompressor().decompress(data, max_length=most))
    if compression == "lz4":
        from lz4.frame import LZ4FrameDecompressor  # type: ignore[import-untyped]

        return len(LZ4FrameDecompressor().decompress(data, max_length=most))
    if compression == "bz2":
        return len(bz2.BZ2Decompressor().decompress(data, max_length=most))
    raise ValueError(f"a chunk compression of zstd, lz4, bz2 or none, found {compression!r}")


def _check_chunk(offset: int, declared: int, data: bytes, compression: str) -> None:
    """The chunk at byte ``offset`` declaring ``declared`` bytes from ``data`` is within the
    bounds and decompresses to exactly that."""
    if declared > MAX_CHUNK_BYTES or (declared > RATIO_FROM and declared > MAX_RATIO * len(data)):
        raise ValueError(
            f"chunk at byte {offset} declares {declared:,} bytes from {len(data):,} compressed; "
            f"at most {MAX_CHUNK_BYTES:,}, and past {RATIO_FROM:,} at most {MAX_RATIO} times its"
            " compressed size"
        )
    got = _decompressed_length(data, compression, declared + 1)
    if got != declared:
        more = "more" if got > declared else f"{got:,}"
        raise ValueError(
            f"chunk at byte {offset} declares {declared:,} bytes, decompresses to {more}"
        )


def _fits(offset: int, length: int, left: int) -> None:
    if length > left:
        raise ValueError(
            f"record at byte {offset} declares {length:,} bytes, more than the {left:,} left in "
            "the file"
        )


# --- MCAP -----------------------------------------------------------------------------------


def _mcap_records(bio: BinaryIO, size: int) -> Iterator[tuple[int, int, int]]:
    """(offset, opcode, length) of each record up to the footer, ``bio`` at its body."""
    offset = len(MCAP_MAGIC)
    while offset + 9 <= size:
        bio.seek(offset)
        opcode, length = struct.unpack("<BQ", bio.read(9))
        _fits(offset, length, size - offset - 9)
        yield offset, opcode, length
        if opcode == FOOTER:
            return
        offset += 9 + length
    raise ValueError("no footer record: a cut file")


def _mcap_chunk(bio: BinaryIO, offset: int, length: int) -> None:
    """The MCAP chunk record at ``offset`` (its body next in ``bio``) is within bounds."""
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
    _check_chunk(offset, declared, data, compression)


def _check_mcap(bio: BinaryIO, size: int) -> None:
    for offset, opcode, length in _mcap_records(bio, size):
        if opcode == CHUNK:
            _mcap_chunk(bio, offset, length)


# --- ROS 1 ----------------------------------------------------------------------------------


def _fields(header: bytes) -> dict[str, bytes]:
    """A ROS 1 record header's ``name=value`` fields, each after its uint32 length."""
    fields, at = {}, 0
    while at + 4 <= len(header):
        (length,) = struct.unpack_from("<I", header, at)
        name, _, value = header[at + 4 : at + 4 + length].partition(b"=")
        fields[name.decode(errors="replace")] = value
        at += 4 + length
    return fields


def _check_ros1(bio: BinaryIO, size: int) -> None:
    """Every record of a ROS 1 bag fits in it; every chunk is within bounds."""
    offset = len(ROS1_MAGIC)
    while offset < size:
        bio.seek(offset)
        if offset + 4 > size:
            raise ValueError(f"record at byte {offset}: cut in its header length")
        (header_length,) = struct.unpack("<I", bio.read(4))
        _fits(offset, header_length + 4, size - offset - 4)
        if header_length > MAX_HEADER_BYTES:
            raise ValueError(f"record at byte {offset}: a header of {header_length:,} bytes")
        fields = _fields(bio.read(header_length))
        (data_length,) = struct.unpack("<I", bio.read(4))
        _fits(offset, data_length, size - offset - 8 - header_length)
        if fields.get("op") == ROS1_CHUNK:
            if data_length > MAX_CHUNK_BYTES:
                raise ValueError(f"chunk at byte {offset}: {data_length:,} bytes, too many")
            declared = fields.get("size", b"")
            if len(declared) != 4:
                raise ValueError(f"chunk at byte {offset}: no uint32 size field")
            compression = fields.get("compression", b"none").decode(errors="replace")
            data = bio.read(data_length)
            _check_chunk(offset, struct.unpack("<I", declared)[0], data, compression)
        offset += 8 + header_length + data_length


# --- a bag ----------------------------------------------------------------------------------


def check_file(path: Path) -> None:
    """One line (:class:`FpfmError` naming ``path``) unless every record of the MCAP file or
    ROS 1 bag fits in it and every chunk decompresses within the bounds; nothing is
    decompressed past them. Other files (SQLite) are left to the bag reader."""
    try:
        with path.open("rb") as bio:
            size = path.stat().st_size
            magic = bio.read(len(ROS1_MAGIC))
            if magic.startswith(MCAP_MAGIC):
                _check_mcap(bio, size)
            elif magic == ROS1_MAGIC:
                _check_ros1(bio, size)
    except (ValueError, struct.error) as exc:
        raise FpfmError(f"{path}: {exc}; no bag is read past these bounds") from None
    except OSError as exc:
        raise FpfmError(f"{path}: {exc.strerror or exc}") from None
    except Exception as exc:  # a decompressor's own error for damaged data
        raise FpfmError(f"{path}: a damaged chunk ({type(exc).__name__}: {exc})") from None


def _check_compression_mode(bag: Path) -> None:
    """A rosbag2 folder compressed by file or by message is refused: rosbags decompresses those
    whole, with no bound this module could check first (a 155 KB file-mode bag wrote 4.97 GB)."""
    import yaml

    metadata = bag / "metadata.yaml"
    compressed = [p for p in bag.iterdir() if p.suffix in (".zstd", ".lz4", ".bz2")]
    mode = fmt = ""
    if metadata.is_file():
        try:
            info = yaml.safe_load(metadata.read_text(encoding="utf-8"))
            about = info["rosbag2_bagfile_information"]
            mode, fmt = (
                str(about.get("compression_mode") or ""),
                str(about.get("compression_format") or ""),
            )
        except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError):
            pass  # the reader names a damaged metadata.yaml
    if mode.lower() in ("file", "message") or compressed:
        found = (
            f"compression_mode {mode} ({fmt})"
            if mode
            else f"a compressed file {compressed[0].name}"
        )
        raise FpfmError(
            f"{bag}: {found}: expected an uncompressed or chunk-compressed bag (rosbags would"
            " decompress it without a bound); convert it first, e.g. ros2 bag convert"
        )


def check_bag(bag: Path) -> None:
    """:func:`check_file` for ``bag`` or each file of a rosbag2 folder (not compressed by file
    or by message)."""
    if bag.is_dir():
        _check_compression_mode(bag)
    elif bag.suffix in (".zstd", ".lz4", ".bz2"):
        raise FpfmError(
            f"{bag}: a compressed bag file: expected an uncompressed or chunk-compressed bag"
            " (rosbags would decompress it without a bound); decompress it first"
        )
    paths = sorted(p for p in bag.iterdir() if p.is_file()) if bag.is_dir() else [bag]
    for path in paths:
        check_file(path)
