"""Is a LIGGGHTS 3.8 restart file complete? A structural check, without LIGGGHTS.

LIGGGHTS writes ``restart.N`` in place, so a run killed during the write
leaves a truncated file. LIGGGHTS 3.8 does not notice: ``read_restart`` of a
file cut in its header spins at 100 % CPU (``fread`` at the end of the file
leaves the flag it loops on unchanged); one cut among the atoms reads
garbage ("Did not assign all atoms correctly", or a spin in the unpack loop
when a record length reads 0).

The file of Debian's LIGGGHTS 3.8.0 (one file, no ``%`` in its name) is, in
native byte order (little-endian here):

* header: ``int flag`` + value pairs up to flag -1 (VERSION string, sizes,
  NTIMESTEP, NPROCS, ATOM_STYLE, NATOMS, NTYPES, box bounds, ...);
* groups: ``int ngroup``, then ``int n`` + name per group slot;
* type arrays: flag + ``ntypes`` doubles up to -1;
* force fields: flag + style + the style's own data up to -1 (a pair style's
  data has no length: opaque);
* fixes: ``int n`` + (id, style, ``int size`` + state) for global state, then
  ``int n`` + (id, style, ``int size``) for per-atom state;
* atoms: NPROCS chunks of ``int n`` + n doubles, each atom a record that
  starts with its length (a double) followed by x, y, z and tag, type, mask,
  image (integers stored in the bits of doubles).

`restart_problem` reads the sections it can parse from the start; after an
opaque force-field section it finds the atom chunks from the end of the file
instead (each chunk's count must equal the doubles that follow it). It then
requires exactly NPROCS chunks that end at the end of the file, NATOMS
records with integral lengths, finite positions inside the box, unique
positive tags and types in 1..NTYPES. A truncated file fails this: its last chunk lacks doubles its
count announces, or atoms are missing.
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

import numpy as np

# header flags of write_restart.cpp (LIGGGHTS 3.8.0), by the type of their value
_STR = {0, 4}                                   # VERSION, UNITS
_BIGINT = {5, 23, 25, 28, 31, 34}               # NTIMESTEP, NATOMS, NBONDS, NANGLES, NDIHEDRALS, NIMPROPERS
_INT = set(range(1, 4)) | {6, 7} | set(range(8, 22)) | {24, 26, 27, 29, 30, 32, 33, 35, 36}
_DOUBLE = set(range(37, 52))                    # BOXLO_0 ... YZ
_ATOM_STYLE = 22
_NPROCS, _NATOMS, _NTYPES = 7, 23, 24
_BOX = range(37, 43)
_MAX_GROUP = 32


class _Cut(Exception):
    """The file ends inside a section."""


class _Reader:
    def __init__(self, data: bytes) -> None:
        self.data, self.pos = data, 0

    def take(self, n: int, what: str) -> bytes:
        if n < 0 or self.pos + n > len(self.data):
            raise _Cut(f"ends inside {what} (byte {self.pos} of {len(self.data)})")
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def int(self, what: str) -> int:
        return struct.unpack("<i", self.take(4, what))[0]

    def bigint(self, what: str) -> int:
        return struct.unpack("<q", self.take(8, what))[0]

    def double(self, what: str) -> float:
        return struct.unpack("<d", self.take(8, what))[0]

    def string(self, what: str, limit: int = 4096) -> str:
        n = self.int(what)
        if not 0 < n <= limit:
            raise ValueError(f"a string of {n} bytes in {what} (byte {self.pos - 4})")
        raw = self.take(n, what)
        if raw[-1:] != b"\0":
            raise ValueError(f"a string without its terminating NUL in {what} (byte {self.pos - n})")
        return raw[:-1].decode(errors="replace")


def _header(r: _Reader) -> dict[int, object]:
    values: dict[int, object] = {}
    first = True
    while True:
        flag = r.int("the header")
        if flag == -1:
            break
        if first and flag != 0:
            raise ValueError(f"not a LIGGGHTS restart file (first flag {flag}, expected 0 = version)")
        first = False
        if flag in _STR:
            values[flag] = r.string("the header")
        elif flag in _BIGINT:
            values[flag] = r.bigint("the header")
        elif flag in _INT:
            values[flag] = r.int("the header")
        elif flag in _DOUBLE:
            values[flag] = r.double("the header")
        elif flag == _ATOM_STYLE:
            style = r.string("the header")
            values[flag] = style
            if style == "hybrid":
                for _ in range(r.int("the header")):
                    r.string("the header")
        else:
            raise ValueError(f"unknown header flag {flag} (byte {r.pos - 4})")
    for flag, name in ((_NPROCS, "NPROCS"), (_NATOMS, "NATOMS"), (_NTYPES, "NTYPES"),
                       *((b, "box bounds") for b in _BOX)):
        if flag not in values:
            raise ValueError(f"the header has no {name}")
    return values


def _sections(r: _Reader, ntypes: int) -> int | None:
    """Groups, type arrays, force fields, fixes; the offset of the atom chunks, None after an opaque section."""
    ngroup = r.int("the groups")
    if not 0 <= ngroup <= _MAX_GROUP:
        raise ValueError(f"{ngroup} groups (at most {_MAX_GROUP})")
    count = 0
    for _ in range(_MAX_GROUP):
        if count == ngroup:
            break
        n = r.int("the groups")
        if n:
            r.pos -= 4
            r.string("the groups")
            count += 1
    while (flag := r.int("the type arrays")) != -1:
        if flag != 0:
            raise ValueError(f"unknown flag {flag} in the type arrays (byte {r.pos - 4})")
        r.take(8 * ntypes, "the type arrays")
    flag = r.int("the force fields")
    if flag != -1:
        if not 0 <= flag <= 4:
            raise ValueError(f"unknown flag {flag} in the force fields (byte {r.pos - 4})")
        return None  # a style's own data: no length to skip it by
    for _ in range(_count(r, "the fixes")):
        r.string("the fixes")
        r.string("the fixes")
        r.take(_count(r, "the fixes", limit=1 << 30), "the fixes")
    for _ in range(_count(r, "the fixes")):
        r.string("the fixes")
        r.string("the fixes")
        r.int("the fixes")
    return r.pos


def _count(r: _Reader, what: str, limit: int = 100000) -> int:
    n = r.int(what)
    if not 0 <= n <= limit:
        raise ValueError(f"a count of {n} in {what} (byte {r.pos - 4})")
    return n


def _records(data: bytes, start: int, n: int) -> np.ndarray | None:
    """The record offsets (in doubles from start) of a chunk of n doubles, None if they do not tile it."""
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    buf = np.frombuffer(data, dtype="<f8", count=n, offset=start)
    first = buf[0]
    if first.is_integer() and 8 <= first <= 10000 and n % int(first) == 0:
        length = int(first)
        if np.all(buf[::length] == first):  # the common case: one record length
            return np.arange(0, n, length, dtype=np.int64)
    offsets, m = [], 0
    while m < n:
        length = buf[m]
        if not (length.is_integer() and 8 <= length <= 10000):
            return None
        offsets.append(m)
        m += int(length)
    return np.array(offsets, dtype=np.int64) if m == n else None


def _chunks_forward(data: bytes, start: int, nprocs: int) -> list[tuple[int, int]] | str:
    chunks, pos = [], start
    for k in range(nprocs):
        if pos + 4 > len(data):
            return f"truncated: ends before the atoms of writer rank {k} of {nprocs}"
        n = struct.unpack_from("<i", data, pos)[0]
        if n < 0 or pos + 4 + 8 * n > len(data):
            return (f"truncated: the atoms of writer rank {k} announce {n} values, the file holds "
                    f"{max(0, (len(data) - pos - 4) // 8)}")
        chunks.append((pos + 4, n))
        pos += 4 + 8 * n
    if pos != len(data):
        return f"{len(data) - pos} bytes after the last atom chunk"
    return chunks


def _chunks_backward(data: bytes, low: int, nprocs: int, natoms: int) -> list[tuple[int, int]] | str:
    """The nprocs chunks that end at the end of the file, found from its end (after an opaque section)."""
    explored = 0

    def ends_at(end: int) -> list[int]:
        # counts n with int32 at end - 4 - 8n == n, nearest first
        top = (end - 4 - low) // 8
        if top < 0:
            return []
        base = end - 4 - 8 * top
        ints = np.ndarray(shape=(top + 1,), dtype="<i4", buffer=data, offset=base, strides=(8,))[::-1]
        return [int(n) for n in np.nonzero(ints == np.arange(top + 1))[0]]

    def search(end: int, left: int, atoms: int) -> list[tuple[int, int]] | None:
        nonlocal explored
        if left == 0:
            return [] if atoms == 0 else None
        for n in ends_at(end):
            explored += 1
            if explored > 10000:
                return None
            start = end - 8 * n
            recs = _records(data, start, n)
            if recs is None or len(recs) > atoms:
                continue
            rest = search(start - 4, left - 1, atoms - len(recs))
            if rest is not None:
                return rest + [(start, n)]
        return None

    found = search(len(data), nprocs, natoms)
    if found is None:
        return f"truncated or corrupt: no {nprocs} atom chunk(s) holding {natoms} atoms end at the end of the file"
    return found


def restart_problem(path: str | os.PathLike[str]) -> str | None:
    """What is wrong with a LIGGGHTS 3.8 restart file, None if it is complete (module docstring).

    Parameters
    ----------
    path
        A single-file restart file (written by ``restart N file.*`` or ``write_restart``).

    Returns
    -------
    str or None
        One line naming the problem (``truncated: ...``), or None.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        return f"cannot be read: {e.strerror}"
    if not data:
        return "is empty"
    r = _Reader(data)
    try:
        header = _header(r)
        ntypes, natoms, nprocs = int(header[_NTYPES]), int(header[_NATOMS]), int(header[_NPROCS])  # type: ignore[call-overload]
        if not (0 < ntypes <= 100000 and 0 <= natoms < 2**40 and 0 < nprocs <= 1 << 20):
            return f"has an implausible header (NTYPES {ntypes}, NATOMS {natoms}, NPROCS {nprocs})"
        atoms_at = _sections(r, ntypes)
    except _Cut as e:
        return f"truncated: {e}"
    except ValueError as e:
        return f"is not a complete LIGGGHTS 3.8 restart file: {e}"
    chunks = (_chunks_forward(data, atoms_at, nprocs) if atoms_at is not None
              else _chunks_backward(data, r.pos, nprocs, natoms))
    if isinstance(chunks, str):
        return chunks
    records = []
    for start, n in chunks:
        recs = _records(data, start, n)
        if recs is None:
            return f"truncated or corrupt: the atom records at byte {start} do not tile their chunk"
        records.append(start + 8 * recs)
    offsets = np.concatenate(records) if records else np.zeros(0, dtype=np.int64)
    if len(offsets) != natoms:
        return f"truncated or corrupt: {len(offsets)} atoms, the header says {natoms}"
    if natoms == 0:
        return None
    raw = np.frombuffer(data, dtype=np.uint8)
    fields = raw[offsets[:, None] + np.arange(8, 48)]  # x, y, z, tag, type of each record
    xyz = fields[:, :24].copy().view("<f8").reshape(-1, 3)
    tag_type = fields[:, 24:40].copy().view("<i8").reshape(-1, 2)
    lo = np.array([header[b] for b in _BOX[::2]], dtype=float)
    hi = np.array([header[b] for b in _BOX[1::2]], dtype=float)
    tol = 1e-9 * np.maximum(hi - lo, 1e-300)
    if not np.all(np.isfinite(xyz)) or np.any(xyz < lo - tol) or np.any(xyz > hi + tol):
        return "corrupt: atom positions outside the box"
    tags, types = tag_type[:, 0], tag_type[:, 1]
    if np.any(tags != 0) and (np.any(tags <= 0) or len(np.unique(tags)) != natoms):  # 0: atom_modify id no
        return "corrupt: atom tags not unique positive integers"
    if np.any(types < 1) or np.any(types > ntypes):
        return f"corrupt: atom types outside 1..{ntypes}"
    return None
