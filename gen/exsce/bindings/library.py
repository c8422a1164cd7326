"""The Python face of a compiled solver library: numpy arrays in, numpy arrays out.

Each solver method takes its input arrays either for one state (the solver's own shape,
e.g. ``(n,)`` for ``q``) or for a batch of N states (``(N, n)``), and returns arrays of the
same kind (``(n, n)`` or ``(N, n, n)`` for ``crba``). Inputs of one call may mix the two:
a single state is repeated for every state of the batch. Inputs are converted to
C-contiguous float64 (a copy only when needed); a wrong shape is a ValueError naming the
argument and the expected shape. The C calls go through :class:`ctypes.CDLL`, which
releases the GIL for the duration of each call.

A batch of at least :data:`MIN_STATES_PER_THREAD` states per thread is split over ``threads``
threads (default: the cores this process may run on that the load average leaves free), which
claim chunks of contiguous states (multiples of the lane width, :data:`exsce.codegen.lanes.LANES`)
and run the C batch wrapper on each: the results do not depend on the split.
"""

from __future__ import annotations

import ctypes
import itertools
import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from exsce.bindings.wrappers import batch_name, port_shape
from exsce.codegen.lanes import LANES
from exsce.ir import Port

#: a batch is split over threads only where each thread gets at least this many states: 512 Gen3 states are
#: >= 15 us of work at the fastest (AVX-512 RNE), several times what waking a pool thread and the GIL
#: round trips of its chunks cost on an idle core (an estimate: this machine had no idle core to measure on)
MIN_STATES_PER_THREAD = 512


def cores() -> int:
    """The cores this process may run on (its CPU affinity, else ``os.cpu_count()``)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def default_threads() -> int:
    """The threads of a batch call when ``threads=None``: the :func:`cores` that other work leaves free by
    the 1-minute load average (this thread counted as one of them), at least 1. A thread on a core that is
    busy with other processes only adds waiting: on the 2-core machine of benchmarks/README.md at load 5,
    2 threads were never faster than 1 and their median up to 4x slower (Python threads and C pthreads
    alike)."""
    n = cores()
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # no load average (Windows)
        return n
    return max(1, min(n, int(n + 1 - load)))


def check_threads(threads: object) -> None:
    """A ValueError unless ``threads`` is None or a positive int."""
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
        raise ValueError(f"threads must be None (every core) or a positive integer, not {threads!r}")


_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def _workers() -> ThreadPoolExecutor:
    """The process's one pool of batch threads: as many as :func:`cores` less the caller's thread, started
    lazily as calls need them; never replaced, so concurrent calls with other thread counts share it."""
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(max(1, cores() - 1), thread_name_prefix="exsce-batch")
        return _pool


def release_threads() -> None:
    """Stop the pool of batch threads (a later split batch starts a new one): a process about to fork children
    (the scenario runner's fork server, after its warm-up) must hold no thread but its own."""
    global _pool
    with _pool_lock:
        pool, _pool = _pool, None
    if pool is not None:
        pool.shutdown(wait=True)


#: chunks per thread of a split batch: the threads claim chunks one after another, so that a thread the
#: OS does not run at once (a busy machine) leaves its share to the others instead of holding up the call.
#: Each chunk is one more GIL hand-off between the threads, which a busy machine makes slow: 10 000 Gen3
#: states on 2 threads at load 10 (benchmarks/README.md), median of 150 rounds, 4 chunks per thread: RNE
#: 0.62 ms, ABA 1.11, CRBA 1.21; 2 chunks: 0.55, 0.88, 0.76; 1 chunk: 0.50, 0.90, 0.70 (1 thread: 0.41,
#: 0.74, 0.64). Two keep half of a straggler's share claimable.
CHUNKS_PER_THREAD = 2


def split(n: int, threads: int) -> tuple[int, list[tuple[int, int]]]:
    """The threads for ``n`` states (at most ``threads``, each with at least :data:`MIN_STATES_PER_THREAD`
    states) and the (start, count) chunks they claim: :data:`CHUNKS_PER_THREAD` per thread, every chunk but
    the last a multiple of the lane width."""
    used = max(1, min(threads, n // max(1, MIN_STATES_PER_THREAD)))
    if used == 1:
        return 1, [(0, n)]
    step = -(-n // (used * CHUNKS_PER_THREAD))
    step += -step % LANES
    chunks = [(start, min(step, n - start)) for start in range(0, n, step)]
    return min(used, len(chunks)), chunks


class _Split:
    """One batch call split into chunks: every thread (the caller's and the pool's) claims the next chunk
    until none is left; the caller returns when every chunk is computed, without waiting for a pool thread
    that never got to claim one (it finds none left when it runs, and touches no array)."""

    def __init__(self, fn, ptrs: list[int], rows: list[int], chunks: list[tuple[int, int]]) -> None:
        self.fn, self.ptrs, self.rows, self.chunks = fn, ptrs, rows, chunks
        self.claim = itertools.count()  # next() is atomic under the GIL
        self.left = len(chunks)
        self.lock = threading.Lock()
        self.done = threading.Event()

    def work(self) -> None:
        while (k := next(self.claim)) < len(self.chunks):
            start, count = self.chunks[k]
            try:
                self.fn(count, *(p + start * r for p, r in zip(self.ptrs, self.rows, strict=True)))
            finally:
                with self.lock:
                    self.left -= 1
                    if self.left == 0:
                        self.done.set()


@dataclass(frozen=True)
class SolverInfo:
    """One solver of the library: its C function and its input and output ports."""

    kind: str
    function: str
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]

    @property
    def input_shapes(self) -> tuple[tuple[int, ...], ...]:
        return tuple(port_shape(p) for p in self.inputs)

    @property
    def output_shapes(self) -> tuple[tuple[int, ...], ...]:
        return tuple(port_shape(p) for p in self.outputs)


def _shape_text(shape: tuple[object, ...]) -> str:
    return "(" + ", ".join(map(str, shape)) + ("," if len(shape) == 1 else "") + ")"


class SolverLibrary:
    """A loaded library of generated solvers (returned by :func:`exsce.compile`).

    Attributes: ``prefix`` (of the C functions), ``nq`` (length of q), ``nv`` (of qd, qdd, tau; with a
    floating base ``nq = nv + 1``), ``dof`` (= ``nv``), ``joints`` (names of the joints that own
    coordinates, in q order; a floating base's ``root_joint`` owns 7 positions and 6 velocities),
    ``bodies`` (names in body order), ``end_frame``, ``gravity_vector`` (root frame), ``solvers`` (the kinds
    compiled in), ``path`` (the shared library), ``key`` (its SHA-256 cache key) and
    ``compiled`` (whether this :func:`exsce.compile` call built it, False on a cache hit).
    """

    def __init__(
        self,
        path: Path,
        key: str,
        compiled: bool,
        prefix: str,
        infos: dict[str, SolverInfo],
        joints: tuple[str, ...],
        bodies: tuple[str, ...],
        end_frame: str | None,
        gravity_vector: tuple[float, ...],
        nq: int,
        nv: int,
    ) -> None:
        self.path = path
        self.key = key
        self.compiled = compiled
        self.prefix = prefix
        self.joints = joints
        self.bodies = bodies
        self.nq = nq
        self.nv = nv
        self.dof = nv
        self.end_frame = end_frame
        self.gravity_vector = gravity_vector
        self._infos = infos
        self._cdll = ctypes.CDLL(str(path))  # CDLL (not PyDLL): the GIL is released during calls
        self._fns = {}
        self._shapes = {k: (i.input_shapes, i.output_shapes) for k, i in infos.items()}
        for kind, info in infos.items():
            fn = getattr(self._cdll, batch_name(info.function))
            fn.argtypes = [ctypes.c_size_t] + [ctypes.c_void_p] * (len(info.inputs) + len(info.outputs))
            fn.restype = None
            self._fns[kind] = fn

    @property
    def solvers(self) -> tuple[str, ...]:
        return tuple(self._infos)

    def info(self, solver: str) -> SolverInfo:
        """The ports of ``solver`` (AttributeError if it was not compiled in)."""
        try:
            return self._infos[solver]
        except KeyError:
            raise AttributeError(
                f"the solver {solver!r} is not in this library (it has {', '.join(self._infos) or 'none'}); "
                f"pass it in exsce.compile(..., solvers=...)"
            ) from None

    def __repr__(self) -> str:
        return f"<SolverLibrary {self.prefix} nq={self.nq} nv={self.nv} solvers={','.join(self._infos)} at {self.path}>"

    # -- calling -----------------------------------------------------------------------------
    def call(self, solver: str, *inputs: ArrayLike, threads: int | None = None) -> tuple[np.ndarray, ...]:
        """Run ``solver`` on its inputs (in port order); returns its outputs (in port order).

        ``threads``: a batch is split over up to this many threads (None: :func:`default_threads`, the free
        cores; 1: computed in the calling thread), each with at least :data:`MIN_STATES_PER_THREAD` states."""
        check_threads(threads)
        info = self.info(solver)
        if len(inputs) != len(info.inputs):
            names = ", ".join(p.name for p in info.inputs)
            raise TypeError(f"{solver} takes {len(info.inputs)} arrays ({names}), got {len(inputs)}")
        in_shapes, out_shapes = self._shapes[solver]
        arrays: list[np.ndarray] = []
        batch: int | None = None
        batched: list[bool] = []
        for port, shape, x in zip(info.inputs, in_shapes, inputs, strict=True):
            try:
                a = np.asarray(x, dtype=np.float64)
            except (TypeError, ValueError) as e:
                raise ValueError(f"{solver}: {port.name} must be an array of numbers: {e}") from None
            if a.shape == shape:
                batched.append(False)
            elif a.ndim == len(shape) + 1 and a.shape[1:] == shape:
                if batch is not None and a.shape[0] != batch:
                    raise ValueError(f"{solver}: {port.name} has {a.shape[0]} states, the arguments before it {batch}")
                batch = a.shape[0]
                batched.append(True)
            else:
                raise ValueError(
                    f"{solver}: {port.name} must have shape {_shape_text(shape)} (one state) or "
                    f"{_shape_text(('N', *shape))} (N states), got {_shape_text(a.shape)}"
                )
            arrays.append(a)
        if batch is None:
            return self._call_one(solver, arrays, out_shapes)
        n = batch
        args: list[np.ndarray] = []
        for shape, a, b in zip(in_shapes, arrays, batched, strict=True):
            if not b:
                a = np.broadcast_to(a, (n, *shape)) if n != 1 else a[None]
            args.append(np.ascontiguousarray(a))
        # not zeroed: the batch wrappers write every element (np.zeros of a large batch costs a page fault
        # per 4 KiB when the C code first writes it: more than the RNE of the Gen3)
        outs = [np.empty((n, *shape)) for shape in out_shapes]
        if n > 0:
            ptrs = [a.__array_interface__["data"][0] for a in (*args, *outs)]
            wanted = 1 if n < 2 * MIN_STATES_PER_THREAD else default_threads() if threads is None else threads
            used, chunks = split(n, wanted)
            if used == 1:
                self._fns[solver](n, *ptrs)
            else:
                rows = [8 * math.prod(shape) for shape in (*in_shapes, *out_shapes)]  # bytes per state
                job = _Split(self._fns[solver], ptrs, rows, chunks)
                pool = _workers()  # at most cores() - 1 of the submitted claims run at once
                for _ in range(used - 1):
                    pool.submit(job.work)
                job.work()  # this thread too
                job.done.wait()
        return tuple(outs)

    def _call_one(self, solver: str, arrays: list[np.ndarray], out_shapes: tuple[tuple[int, ...], ...]) -> tuple:
        """One state: inputs and outputs packed in one buffer, so that a single data pointer is taken from
        numpy (that lookup costs more than the C call)."""
        sizes = [math.prod(s) for s in out_shapes]
        buf = np.concatenate([*(a.reshape(-1) for a in arrays), np.zeros(sum(sizes))])
        base = buf.ctypes.data
        ptrs, offset = [], 0
        for a in arrays:
            ptrs.append(base + 8 * offset)
            offset += a.size
        outs = []
        for shape, size in zip(out_shapes, sizes, strict=True):
            ptrs.append(base + 8 * offset)
            outs.append(buf[offset : offset + size].reshape(shape))
            offset += size
        self._fns[solver](1, *ptrs)
        return tuple(o.copy() for o in outs)  # arrays of their own, not views of the shared buffer

    def _one(self, solver: str, *inputs: ArrayLike, threads: int | None = None) -> np.ndarray:
        (out,) = self.call(solver, *inputs, threads=threads)
        return out

    # -- the built-in solvers ------------------------------------------------------------------
    def rne(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, *, threads: int | None = None) -> np.ndarray:
        """Inverse dynamics with gravity: ``tau`` (n,) or (N, n)."""
        return self._one("rne", q, qd, qdd, threads=threads)

    def rne_fext(
        self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, f_ext: ArrayLike, *, threads: int | None = None
    ) -> np.ndarray:
        """Inverse dynamics with a wrench ``f_ext`` (nb, 6) [torque; force] on every body, in its frame."""
        return self._one("rne_fext", q, qd, qdd, f_ext, threads=threads)

    def gravity(self, q: ArrayLike, *, threads: int | None = None) -> np.ndarray:
        """The torques that hold the robot still at ``q``: (n,) or (N, n)."""
        return self._one("gravity", q, threads=threads)

    def aba(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, *, threads: int | None = None) -> np.ndarray:
        """Forward dynamics with gravity: ``qdd`` (n,) or (N, n)."""
        return self._one("aba", q, qd, tau, threads=threads)

    def crba(self, q: ArrayLike, *, threads: int | None = None) -> np.ndarray:
        """The joint-space mass matrix (full, symmetric): (n, n) or (N, n, n)."""
        return self._one("crba", q, threads=threads)

    def jacobian(self, q: ArrayLike, *, threads: int | None = None) -> np.ndarray:
        """The end frame's geometric Jacobian, LOCAL_WORLD_ALIGNED, rows [angular; linear]: (6, n) or (N, 6, n)."""
        return self._one("jacobian", q, threads=threads)

    def fpk(self, q: ArrayLike, *, threads: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Poses wrt the root as 4×4 homogeneous matrices: of every body ((nb, 4, 4) or (N, nb, 4, 4))
        and of the end frame ((4, 4) or (N, 4, 4))."""
        body, frame = self.call("fpk", q, threads=threads)
        return pose12_to_homogeneous(body), pose12_to_homogeneous(frame)

    def fvk(self, q: ArrayLike, qd: ArrayLike, *, threads: int | None = None) -> np.ndarray:
        """Twist [angular; linear] of every body in its own frame: (nb, 6) or (N, nb, 6)."""
        return self._one("fvk", q, qd, threads=threads)

    def fak(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, *, threads: int | None = None) -> np.ndarray:
        """Spatial acceleration (without gravity) of every body in its own frame: (nb, 6) or (N, nb, 6)."""
        return self._one("fak", q, qd, qdd, threads=threads)


def pose12_to_homogeneous(p: np.ndarray) -> np.ndarray:
    """Poses of 12 numbers (rotation column-major, then position), shape (..., 12) -> (..., 4, 4)."""
    out = np.empty((*p.shape[:-1], 4, 4))
    out[..., :3, :3] = np.swapaxes(p[..., :9].reshape(*p.shape[:-1], 3, 3), -1, -2)
    out[..., :3, 3] = p[..., 9:]
    out[..., 3, :3] = 0.0
    out[..., 3, 3] = 1.0
    return out
