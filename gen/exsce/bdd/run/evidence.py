"""A scenario's signals on disk: ``<work>/<key>/signals.npz``, compressed, beside its JobResult.

The JobResult (``jobs/<key>.json``) keeps the verdicts, the measured values and the name of this file
(``record["signals_file"]``), never the arrays. The file is a NumPy ``.npz`` (a zip of ``.npy`` members,
``numpy.load`` reads it) holding:

- ``names``: the signal names (text), ``full``: per name, whether it is kept at full rate;
- ``t``: the decimated time base (float64, s; at most :data:`MAX_SAMPLES` samples, the last one included);
- ``t_full`` and ``idx`` (when a signal is kept at full rate): every sample's time (float64, coded as below),
  and the indices of the decimated samples in it;
- ``s0000``, ``s0001``, …: the values of each name (float32: 7 significant digits), at full rate for the signals
  a clause of the scenario names, on the decimated base for the others.

The values of ``t_full`` and ``s…`` are coded losslessly so that deflate finds the redundancy of smooth signals
(NumPy-only; the idea of Parquet's BYTE_STREAM_SPLIT and HDF5's shuffle filter): their IEEE bit patterns as
unsigned integers, differenced (each minus the previous, wrapping; the first as is), then byte-shuffled (all
lowest bytes, then the next, …), stored as uint8. :func:`decode` undoes it bit for bit; :func:`read_signals`
returns the values.

The verdicts never come from this file: the clauses are judged on the target's full recording in the job's
process; this is their evidence (plots, offline checks). Written deterministically (fixed zip dates, members in
a fixed order, deflate): the same signals give the same bytes.
"""

from __future__ import annotations

import io
import math
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: The file name, in the job's work folder.
SIGNALS_FILE = "signals.npz"
#: The decimated signals keep at most this many samples.
MAX_SAMPLES = 500
_DATE = (1980, 1, 1, 0, 0, 0)


def decimation(n: int, max_samples: int = MAX_SAMPLES) -> np.ndarray:
    """Indices of at most ``max_samples`` (+1) evenly strided samples of ``n``, the first and last included."""
    if n <= 0:
        return np.zeros(0, dtype=np.int64)
    step = max(1, math.ceil(n / max_samples))
    return np.unique(np.append(np.arange(0, n, step), n - 1)).astype(np.int64)


def encode(values: np.ndarray) -> np.ndarray:
    """float32/float64 values -> their delta-coded, byte-shuffled bit patterns (uint8; :func:`decode` inverts)."""
    a = np.ascontiguousarray(values)
    u = a.view(np.uint32 if a.dtype == np.float32 else np.uint64)
    d = np.diff(u, prepend=u.dtype.type(0)) if len(u) else u
    return np.ascontiguousarray(d.view(np.uint8).reshape(-1, a.dtype.itemsize).T).reshape(-1)


def decode(coded: np.ndarray, dtype: type = np.float32) -> np.ndarray:
    """The values :func:`encode` coded (``dtype`` float32 or float64)."""
    size = np.dtype(dtype).itemsize
    b = np.ascontiguousarray(np.asarray(coded, dtype=np.uint8).reshape(size, -1).T)
    d = b.view(np.uint32 if size == 4 else np.uint64).reshape(-1)
    return np.cumsum(d, dtype=d.dtype).view(dtype)


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.ascontiguousarray(a), allow_pickle=False)
    return buf.getvalue()


def signals_bytes(
    t: np.ndarray,
    idx: np.ndarray,
    decimated: Mapping[str, np.ndarray],
    full: Mapping[str, np.ndarray] | None = None,
) -> bytes:
    """The ``.npz`` bytes: ``decimated`` signals are on ``t[idx]``, ``full`` ones on ``t`` (a name in both: full)."""
    full = dict(full or {})
    t = np.asarray(t, dtype=np.float64)
    idx = np.asarray(idx, dtype=np.int64)
    names = list(dict.fromkeys([*decimated, *full]))
    members: dict[str, np.ndarray] = {
        "names": np.array(names, dtype=str) if names else np.zeros(0, dtype="<U1"),
        "full": np.array([n in full for n in names], dtype=bool),
        "t": t[idx],
    }
    if full:
        members["t_full"] = encode(t)
        members["idx"] = idx
    for k, n in enumerate(names):
        v = full[n] if n in full else decimated[n]
        want = len(t) if n in full else len(idx)
        a = np.asarray(v, dtype=np.float32).reshape(-1)
        if len(a) != want:
            raise ValueError(f"signal {n!r}: {len(a)} samples, expected {want}")
        members[f"s{k:04d}"] = encode(a)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for name, a in members.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, _npy(a), compresslevel=9)
    return buf.getvalue()


def write_signals(
    path: Path,
    t: np.ndarray,
    idx: np.ndarray,
    decimated: Mapping[str, np.ndarray],
    full: Mapping[str, np.ndarray] | None = None,
) -> Path:
    """Write :func:`signals_bytes` to ``path`` atomically (temporary file and rename)."""
    from exsce.output import replace_file

    path.parent.mkdir(parents=True, exist_ok=True)
    replace_file(path, signals_bytes(t, idx, decimated, full))
    return path


class Signals:
    """A ``signals.npz`` read back: the decimated view of every signal, the full-rate ones of the clauses."""

    def __init__(self, data: Mapping[str, np.ndarray]) -> None:
        self.names: list[str] = [str(n) for n in data["names"]]
        flags = np.asarray(data["full"], dtype=bool)
        self.t = np.asarray(data["t"], dtype=np.float64)
        self.t_full = decode(data["t_full"], np.float64) if "t_full" in data else None
        idx = np.asarray(data["idx"]) if "idx" in data else None
        self._dec: dict[str, np.ndarray] = {}
        self._full: dict[str, np.ndarray] = {}
        for k, n in enumerate(self.names):
            a = decode(data[f"s{k:04d}"])
            if flags[k] and idx is not None:
                self._full[n] = a
                self._dec[n] = a[idx]
            else:
                self._dec[n] = a

    def decimated(self) -> dict[str, np.ndarray]:
        """``t`` and every signal on the decimated base (the old ``record["signals"]``, as arrays)."""
        return {"t": self.t, **self._dec}

    def full(self) -> dict[str, np.ndarray]:
        """``t`` (every sample) and the signals kept at full rate (those the clauses name)."""
        if self.t_full is None:
            return {}
        return {"t": self.t_full, **self._full}


def read_signals(path: Path) -> Signals:
    """Read a ``signals.npz`` (OSError/ValueError/KeyError when it is missing or not one)."""
    with np.load(path, allow_pickle=False) as data:
        return Signals({k: data[k] for k in data.files})


def signals_path(result: Mapping[str, Any], report_dir: Path | None = None) -> Path | None:
    """Where a JobResult's signals are: ``work/<key>/<file>`` in ``report_dir`` when it exists (a merged or moved
    report), else in the job's own work folder; None when the result names no file."""
    record = result.get("record") or {}
    name = record.get("signals_file") if isinstance(record, Mapping) else None
    if not isinstance(name, str) or not name or "/" in name or "\\" in name or name in (".", ".."):
        return None
    key = str(result.get("key") or "")
    if report_dir is not None and key and "/" not in key and key not in (".", ".."):
        local = report_dir / "work" / key / name
        if local.is_file():
            return local
    work = (result.get("job") or {}).get("work_dir")
    return Path(work) / name if isinstance(work, str) and work else None


def load_signals(result: Mapping[str, Any], report_dir: Path | None = None, *, full: bool = False) -> dict[str, Any]:
    """A JobResult's signals, name -> values: from its ``signals.npz`` (arrays), else those an older result
    carried inline (``record["signals"]``, lists); ``{}`` when it has none or its file is unreadable.

    ``full``: the full-rate signals (the clauses') instead of the decimated view of every signal."""
    path = signals_path(result, report_dir)
    if path is not None:
        try:
            s = read_signals(path)
        except (OSError, ValueError, KeyError, zipfile.BadZipFile):
            return {}
        return s.full() if full else s.decimated()
    inline = (result.get("record") or {}).get("signals")
    return dict(inline) if isinstance(inline, Mapping) and not full else {}


def plot_lists(signals: Mapping[str, Any]) -> dict[str, list[Any]]:
    """Signals as lists of Python floats (NaN as None), the form :mod:`exsce.bdd.run.plot` reads."""
    out: dict[str, list[Any]] = {}
    for k, v in signals.items():
        if isinstance(v, np.ndarray):
            out[k] = [None if not math.isfinite(x) else x for x in v.astype(np.float64).tolist()]
        elif isinstance(v, list):
            out[k] = v
    return out


def full_rate_names(clauses: Iterable[Mapping[str, Any]]) -> list[str]:
    """The signals any clause names (kept at full rate), in order of appearance."""
    out: list[str] = []
    for c in clauses:
        for s in c.get("signals") or []:
            if isinstance(s, str) and s not in out:
                out.append(s)
    return out
