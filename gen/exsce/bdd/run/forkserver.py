"""A fork server for scenario jobs: one warm process per sweep forks one child per job.

Every job of the per-process runner is a fresh interpreter importing exsce, behave, numpy and rdflib,
then loading the world with its object files and computing the target project's key: about 2.5 s of
CPU before milliseconds of physics. The fork server (the "zygote", ``python -m
exsce.bdd.run.forkserver``) pays that once: it imports everything and runs one *warm-up* job per
target in a scratch folder (its result thrown away; it builds nothing — a project not yet in the build
cache is built by the first job that needs it, within its timeout and in its record, as without a fork
server —; kinova_gen3's world is only opened, since its run starts zenoh and a HIL chain, which must not
exist before a fork), so its in-process caches — the loaded object files, worlds, generated libraries,
the target projects' keys — hold what the jobs need. Then, for each job, it forks a child that is the job exactly as
``python -m exsce.bdd.run.behave_child JOB_JSON RESULT_JSON`` would be: its own session and process
group (``os.setsid``), its work folder as cwd, its output in ``child.log``, SIGTERM when its parent
dies, behave run anew. The executor enforces the timeout and kills the child's group as it does for a
spawned child, so a segfault, a hang or a leftover process stays the job's own.

The protocol is JSON lines: requests on the zygote's stdin (``{"op": "warm", "jobs": [...], "env": {...}}``,
``{"op": "run", "id", "job_json", "result_json", "log", "cwd"}``), replies on a copy of its stdout
(``{"ready": true, "threads": N}`` — N the threads warming up added —, ``{"id", "pid"}``,
``{"exit": pid, "code": returncode}``); the zygote's own output goes to its log. It exits at the end of
its stdin, or with its parent.

:class:`ForkServer` is the executor's side; :class:`ForkedChild` gives a forked job the part of
:class:`subprocess.Popen`'s interface the executors use (``pid``, ``poll``, ``wait``).
"""

from __future__ import annotations

import contextlib
import importlib
import json
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass, replace
from pathlib import Path
from typing import IO, Any

#: ``--workers``: ``fork`` (a fork server, the default where ``os.fork`` exists) or ``process``
#: (a fresh interpreter per job: the reference).
WORKER_MODES = ("fork", "process")
#: What the zygote imports as it starts, before it knows the sweep: what every job imports.
PRELOAD = (
    "behave.configuration",
    "behave.runner",
    "exsce.bdd.run.behave_child",
    "exsce.bdd.run.world",
    "exsce.bdd.run.drivers.sim",
    "exsce.bdd.run.drivers.mujoco",
    "exsce.bdd.steps",
    "exsce.env.world",
    "exsce.codegen.project",
)
#: At most this many distinct (binding, world) pairs of a sweep are held loaded by the zygote.
MAX_WORLDS = 8
#: How often a zygote that died is started again before the sweep falls back to one process per job.
MAX_RESTARTS = 3


def default_workers() -> str:
    """``fork`` on Linux (``os.fork`` after imports is safe there), else ``process``."""
    return "fork" if sys.platform.startswith("linux") and hasattr(os, "fork") else "process"


def readiness(server: ForkServer, warm_timeout_s: float) -> str:
    """One step of the policy every executor follows with its fork server: ``"ready"`` (a child can be forked
    now), ``"wait"`` (it warms up, or was started again), or why to give it up and run one process per job.
    A dead server is started again (at most :data:`MAX_RESTARTS` times); a warm-up that takes longer than
    ``warm_timeout_s`` (a warm-up job hangs) is abandoned, the next one only opens the worlds; one that left
    threads running cannot be forked safely."""
    server.pump()
    if server.state == "dead":
        if server.restarts >= MAX_RESTARTS:
            return f"it died {server.restarts + 1} times"
        server.start()
        return "wait"
    if server.state == "warming":
        if time.monotonic() - server.started > warm_timeout_s:
            server.abandon_warm_up()
        return "wait"
    if server.threads > 0:
        return f"warming up left {server.threads} threads running (forking it is not safe)"
    return "ready"


def _release_threads() -> None:
    """Stop what warming up started and can start again on demand (the bindings' batch threads)."""
    if "exsce.bindings.library" in sys.modules:
        sys.modules["exsce.bindings.library"].release_threads()


def warm_jobs(jobs: list[Any]) -> list[Any]:
    """The warm-up jobs of a sweep: the first job of each target, in the sweep's order, then the first job of
    each further (binding, world) pair (up to :data:`MAX_WORLDS` pairs in all), whose world is only loaded."""
    seen: dict[str, Any] = {}
    for job in jobs:
        seen.setdefault(job.target, job)
    pairs = {(j.binding, j.world) for j in seen.values()}
    more = []
    for job in jobs:
        if len(pairs) >= MAX_WORLDS:
            break
        if (job.binding, job.world) not in pairs:
            pairs.add((job.binding, job.world))
            more.append(job)
    return [*seen.values(), *more]


def _hold_worlds(jobs: list[Any]) -> None:
    """Load each job's (binding, world) once more — untouched by any run — for ``open_world`` to take from memory
    (:func:`exsce.bdd.run.binding.hold_resolved`)."""
    from exsce.bdd.run.binding import hold_resolved

    for job in jobs:
        try:
            hold_resolved(job.binding, job.world)
        except Exception:  # the job reports it
            traceback.print_exc()


# --- the zygote --------------------------------------------------------------------------------


def _threads() -> int:
    """The number of threads of this process (Linux: /proc/self/task; elsewhere Python's own count)."""
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        import threading

        return threading.active_count()


def _warm(jobs: list[dict[str, Any]], run: bool = True) -> None:
    """Import what a job imports and run each warm-up job in a scratch folder (results thrown away);
    ``run`` False (a zygote whose warm-up died or hung before): only open each job's world."""
    import io

    import behave.configuration
    import behave.runner  # noqa: F401
    import numpy  # noqa: F401

    from exsce.bdd.run import behave_child
    from exsce.bdd.run.cache import no_builds
    from exsce.bdd.run.jobs import Job
    from exsce.bdd.run.world import open_world

    home = os.getcwd()
    targets: set[str] = set()
    for data in jobs:
        if data["target"] in targets:
            continue  # a further world: loaded by _hold_worlds below
        targets.add(data["target"])
        scratch = tempfile.mkdtemp(prefix="exsce-warm-")
        try:
            job = replace(Job.from_json(data), work_dir=scratch, port=0)
            os.chdir(scratch)
            before = set(sys.modules)
            with contextlib.redirect_stdout(io.StringIO()):
                if job.target == "kinova_gen3" or not run:  # its run starts zenoh and the HIL chain: only its world
                    open_world(job).close()
                else:
                    with no_builds():  # a project not in the cache is built by its first job, as without us
                        behave_child.run_job(job)
            _forget_step_modules(before, Path(job.feature).parent)
        except Exception:  # a broken warm-up only costs time: the job itself reports the problem
            traceback.print_exc()
        finally:
            os.chdir(home)
            shutil.rmtree(scratch, ignore_errors=True)
    _hold_worlds([Job.from_json(d) for d in jobs])
    import gc

    gc.collect()
    gc.freeze()  # the children share these pages instead of copying them on the first collection


def _forget_step_modules(before: set[str], features: Path) -> None:
    """Drop the modules a warm-up imported from beside its features (helpers of a steps folder): each job
    imports its own, as in a fresh interpreter, never another feature folder's module of the same name."""
    root = features.resolve()
    for name in set(sys.modules) - before:
        f = getattr(sys.modules[name], "__file__", None)
        if f and Path(f).resolve().is_relative_to(root):
            del sys.modules[name]


def _child(req: dict[str, Any], keep: list[int]) -> None:
    """In the forked child: become the job's process (own session, log, cwd), run it, never return."""
    code = 70
    try:
        os.setsid()
        for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGCHLD, signal.SIGPIPE):
            signal.signal(sig, signal.SIG_DFL)
        null = os.open(os.devnull, os.O_RDONLY)
        out = os.open(req["log"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(null, 0)
        os.dup2(out, 1)
        os.dup2(out, 2)
        for fd in {null, out, *keep}:
            if fd > 2:
                with contextlib.suppress(OSError):
                    os.close(fd)
        os.chdir(req["cwd"])
        from exsce.bdd.run import behave_child

        code = behave_child.main([req["job_json"], req["result_json"]])
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:
        with contextlib.suppress(BaseException):
            traceback.print_exc()
    finally:
        with contextlib.suppress(BaseException):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(code)


def serve() -> int:
    """The zygote's loop (``python -m exsce.bdd.run.forkserver``)."""
    from exsce.bdd.run.behave_child import parent_death_signal

    parent_death_signal(signal.SIGKILL)  # the executor is gone: its jobs' children get SIGTERM from us dying
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)  # anything printed while warming goes to the zygote's log, never into the protocol
    sys.stdout = os.fdopen(1, "w", buffering=1, closefd=False)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the executor's to handle
    keep = [proto.fileno()]
    import numpy  # noqa: F401  its OpenBLAS starts worker threads, which it stops around a fork (pthread_atfork)

    with contextlib.suppress(ImportError):  # scipy's own OpenBLAS too (trimesh imports scipy when it is there)
        import scipy.linalg  # noqa: F401

    baseline = _threads()  # what warming up adds (a zenoh session's runtime, ...) would not survive a fork
    for name in PRELOAD:  # while the executor plans the sweep
        try:
            importlib.import_module(name)
        except Exception:  # an optional part missing: the jobs that need it report it
            traceback.print_exc()

    def reply(msg: dict[str, Any]) -> None:
        proto.write(json.dumps(msg) + "\n")
        proto.flush()

    buf = b""
    live: set[int] = set()
    eof = False
    while not eof:
        ready, _, _ = select.select([0], [], [], 0.02)
        if ready:
            chunk = os.read(0, 65536)
            eof = not chunk
            buf += chunk
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            req = json.loads(line)
            if req["op"] == "warm":
                if req.get("env") is not None:  # the environment of a spawned job's child (child_env)
                    os.environ.clear()
                    os.environ.update(req["env"])
                _warm(req["jobs"], bool(req.get("run", True)))
                _release_threads()
                reply({"ready": True, "threads": _threads() - baseline})
            elif req["op"] == "run":
                sys.stdout.flush()
                sys.stderr.flush()
                pid = os.fork()
                if pid == 0:
                    _child(req, keep)
                live.add(pid)
                reply({"id": req["id"], "pid": pid})
        while live:
            try:
                pid, status = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                live.clear()
                break
            if pid == 0:
                break
            if pid in live:
                live.discard(pid)
                reply({"exit": pid, "code": os.waitstatus_to_exitcode(status)})
    # the executor closed us: its jobs' groups are its to stop; a job still running dies with us (PDEATHSIG)
    return 0


# --- the executor's side -----------------------------------------------------------------------


class ForkServerError(Exception):
    """The fork server could not start, warm up or fork (the executor then runs one process per job)."""


@dataclass
class ForkedChild:
    """A job's process forked by the zygote: ``pid`` (its process group too), ``poll()``, ``wait()``."""

    server: ForkServer
    pid: int
    returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            self.server.pump()
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() >= deadline:
                raise subprocess.TimeoutExpired(f"job process {self.pid}", timeout or 0.0)
            time.sleep(0.01)
        assert self.returncode is not None
        return self.returncode


class ForkServer:
    """One zygote: start it (it imports what jobs import at once), warm it up on a sweep's jobs
    (:meth:`warm_up`), fork jobs from it, learn when they end.

    ``state``: ``started`` (importing; no warm-up asked yet), ``warming`` until the zygote has warmed up,
    then ``ready``; ``dead`` when it exited (its running jobs end with ``SIGKILL``'s return code and their
    groups are killed); :meth:`start` starts it again (warming up again: only opening the worlds when the
    last warm-up died or was abandoned, since a warm-up job that segfaults or hangs would do it again).
    Its output goes to a temporary log, moved to ``log_dest`` (when set and not empty) by :meth:`close`.
    """

    def __init__(self, warm: list[Any] | None = None, env: dict[str, str] | None = None) -> None:
        fd, name = tempfile.mkstemp(prefix="exsce-forkserver-", suffix=".log")
        os.close(fd)
        self.log = Path(name)
        self.log_dest: Path | None = None
        self.warm: list[dict[str, Any]] | None = None
        self.light = False  # a warm-up died or hung: warm up again by opening the worlds only
        self.env = env
        self.state = "dead"
        self.threads = 0
        self.restarts = -1
        self.started = 0.0
        self._proc: subprocess.Popen[bytes] | None = None
        self._buf = b""
        self._children: dict[int, ForkedChild] = {}  # pid -> running job
        self._spawned: dict[int, ForkedChild] = {}  # request id -> its job, until spawn() returns it
        self._next_id = 0
        self.start()
        if warm is not None:
            self.warm_up(warm, env)

    def start(self) -> None:
        """Start the zygote (again: warming up on the same jobs)."""
        self.restarts += 1
        with open(self.log, "ab") as logf:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "exsce.bdd.run.forkserver"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=logf,
                start_new_session=True,  # a terminal's Ctrl-C reaches the executor, which stops the jobs
            )
        assert self._proc.stdout is not None
        os.set_blocking(self._proc.stdout.fileno(), False)
        self._buf = b""
        self.state = "started"
        self.started = time.monotonic()
        if self.warm is not None:
            self._warm_request()

    def warm_up(self, jobs: list[Any], env: dict[str, str] | None = None) -> None:
        """Ask the zygote to warm up on ``jobs`` (:func:`warm_jobs` picks them) and to give its children ``env``."""
        self.warm = [j.to_json() if hasattr(j, "to_json") else j for j in jobs]
        self.env = env
        if self.state == "started":
            self._warm_request()

    def _warm_request(self) -> None:
        self.state = "warming"
        self.started = time.monotonic()
        self._send({"op": "warm", "jobs": self.warm, "env": self.env, "run": not self.light})

    def abandon_warm_up(self) -> None:
        """The warm-up takes too long (a warm-up job hangs): end this zygote; the next starts lighter."""
        self.light = True
        self._died()

    def _send(self, msg: dict[str, Any]) -> None:
        proc = self._proc
        assert proc is not None and proc.stdin is not None
        try:
            proc.stdin.write(json.dumps(msg).encode() + b"\n")
            proc.stdin.flush()
        except (BrokenPipeError, OSError) as exc:
            self._died()
            raise ForkServerError(f"the fork server is gone ({exc})") from None

    def _read(self, out: IO[bytes]) -> bool:
        """Read what the zygote wrote; False at its end."""
        while True:
            try:
                chunk = os.read(out.fileno(), 65536)
            except BlockingIOError:
                return True
            if not chunk:
                return False
            self._buf += chunk

    def pump(self) -> list[dict[str, Any]]:
        """Handle the zygote's replies (exits of jobs, readiness); returns them."""
        proc = self._proc
        if proc is None or self.state == "dead":
            return []
        assert proc.stdout is not None
        alive = self._read(proc.stdout)
        msgs = []
        while b"\n" in self._buf:
            line, self._buf = self._buf.split(b"\n", 1)
            msg = json.loads(line)
            msgs.append(msg)
            if msg.get("ready"):
                self.state = "ready"
                self.threads = int(msg.get("threads") or 0)
            elif "pid" in msg:  # registered now: its exit may follow in the same read
                child = ForkedChild(self, int(msg["pid"]))
                self._children[child.pid] = self._spawned[int(msg["id"])] = child
            elif "exit" in msg:
                ended = self._children.pop(int(msg["exit"]), None)
                if ended is not None:
                    ended.returncode = int(msg["code"])
        if not alive or proc.poll() is not None:
            self._died()
        return msgs

    def _died(self) -> None:
        """The zygote ended: its running jobs cannot be reaped any more; kill their groups, end them."""
        from exsce.bdd.run.process_group import kill_group

        if self.state == "warming":  # a warm-up job killed it (a segfault): warm up without running jobs
            self.light = True
        self.state = "dead"
        for pid, child in list(self._children.items()):
            kill_group(pid, signal.SIGKILL)
            child.returncode = -signal.SIGKILL
        self._children.clear()
        if self._proc is not None:
            with contextlib.suppress(Exception):
                self._proc.kill()
                self._proc.wait(timeout=5)
            kill_group(self._proc.pid, signal.SIGKILL)  # what a warm-up job left running
            for f in (self._proc.stdin, self._proc.stdout):
                with contextlib.suppress(Exception):
                    if f is not None:
                        f.close()

    def spawn(self, job_json: Path, result_json: Path, log: Path, cwd: str) -> ForkedChild:
        """Fork one job (the zygote must be ready); its ``ForkedChild`` once the zygote answered."""
        if self.state != "ready":
            raise ForkServerError(f"the fork server is {self.state}")
        self._next_id += 1
        ident = self._next_id
        req = {"op": "run", "id": ident, "job_json": str(job_json), "result_json": str(result_json)}
        self._send({**req, "log": str(log), "cwd": cwd})
        deadline = time.monotonic() + 30.0
        while True:
            self.pump()
            child = self._spawned.pop(ident, None)
            if child is not None:
                return child
            if self.state == "dead":
                raise ForkServerError("the fork server died while forking a job")
            if time.monotonic() > deadline:
                raise ForkServerError("the fork server did not fork within 30 s")
            time.sleep(0.002)

    def close(self) -> None:
        """End the zygote (its stdin closed; killed if it lingers) and keep its log at ``log_dest``."""
        self._end()
        with contextlib.suppress(OSError):
            if self.log_dest is not None and self.log.stat().st_size:
                self.log_dest.parent.mkdir(parents=True, exist_ok=True)
                shutil.move(self.log, self.log_dest)
            else:
                self.log.unlink()

    def _end(self) -> None:
        proc = self._proc
        if proc is None:
            return
        with contextlib.suppress(Exception):
            if proc.stdin is not None:
                proc.stdin.close()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
        from exsce.bdd.run.process_group import kill_group

        kill_group(proc.pid, signal.SIGKILL)  # what a warm-up job left running (the jobs have their own groups)
        with contextlib.suppress(Exception):
            if proc.stdout is not None:
                proc.stdout.close()
        self.state = "dead"
        self._proc = None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(serve())
