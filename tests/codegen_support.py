"""Helpers for the synthesis/codegen tests: compile generated C, call it, and Pinocchio oracles."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from exsce.bindings.build import compile_and_link
from exsce.codegen import generate_sources
from exsce.model.index import Body, Frame, Inertia, Joint, JointType, Pose, RobotModel

CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O1"]


def compilers() -> list:
    """gcc and clang as parameters; one that is not installed is a visible skip, never dropped."""
    import pytest

    return [
        pytest.param(c, marks=pytest.mark.skipif(not shutil.which(c), reason=f"{c} not installed"))
        for c in ("gcc", "clang")
    ]


#: small hand-written trees (chain_model specs): prismatic joints, offsets, fixed joints, branches
HAND_MODELS = {
    "revolute-z": [{"axis": (0, 0, 1)}],
    "rrp": [{"axis": (0, 0, 1)}, {"axis": (0, 1, 0), "p": (0.1, 0.2, 0.3)}, {"type": "prismatic", "axis": (1, 0, 0)}],
    "offsets-and-fixed": [
        {"axis": (0, 0, -1), "offset": (0.0, 0.05, 0.0)},
        {"type": "fixed", "R": [[0, -1, 0], [1, 0, 0], [0, 0, 1]], "p": (0.0, 0.0, 0.2)},
        {"axis": (0.6, 0.0, 0.8), "p": (0.1, 0.0, 0.0)},
        {"type": "prismatic", "axis": (0, 0.6, 0.8), "offset": (0.01, 0.02, 0.03)},
    ],
    "branched": [
        {"axis": (1, 0, 0)},
        {"axis": (0, 1, 0), "parent": 1},
        {"axis": (0, 0, 1), "parent": 1, "p": (0.3, 0.0, 0.0)},
        {"type": "fixed", "parent": 0, "p": (1.0, 0.0, 0.0)},
        {"axis": (0, 0, 1), "parent": 4},
    ],
}


def chain_model(joints: list[dict], name: str = "testbot") -> RobotModel:
    """A model from short joint specs: {"type", "axis", "R", "p", "offset", "parent" (index), "mass", ...}."""
    rng = np.random.default_rng(len(joints))
    bodies = [
        Body(
            "base", "urn:test:base", "base_root", Inertia(1.0, (0.1, 0.0, 0.0), ((0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.1)))
        )
    ]
    frames = [Frame("base_root", "urn:test:base_root", "base")]
    js = []
    for k, spec in enumerate(joints, start=1):
        parent = bodies[spec.get("parent", k - 1)].name
        link = f"link{k}"
        m = spec.get("mass", 1.0 + 0.1 * k)
        sq = rng.uniform(0.001, 0.02, size=3)
        principal = np.diag([sq[1] + sq[2], sq[0] + sq[2], sq[0] + sq[1]]) * m
        basis, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        rot = basis @ principal @ basis.T
        com = tuple(spec.get("com", rng.normal(size=3) * 0.1))
        bodies.append(Body(link, f"urn:test:{link}", f"{link}_root", Inertia(m, com, tuple(map(tuple, rot)))))
        frames.append(Frame(f"{link}_root", f"urn:test:{link}_root", link))
        placement = Pose(tuple(map(tuple, spec.get("R", np.eye(3)))), tuple(spec.get("p", (0.0, 0.0, 0.1))))
        frames.append(Frame(f"{parent}_j{k}", f"urn:test:{parent}_j{k}", parent, placement))
        js.append(
            Joint(
                f"j{k}",
                f"urn:test:j{k}",
                JointType(spec.get("type", "revolute")),
                parent,
                link,
                f"{parent}_j{k}",
                f"{link}_root",
                placement,
                tuple(spec.get("axis", (0.0, 0.0, 1.0))),
                tuple(spec.get("offset", (0.0, 0.0, 0.0))),
            )
        )
    return RobotModel(name, "base", tuple(bodies), tuple(js), tuple(frames))


# -- compiling and calling -------------------------------------------------------------------
@dataclass
class CompiledSolvers:
    """A compiled solver library; ``dof`` = nv (qd, qdd, tau), ``nq`` = length of q (nv + 1 with a floating base)."""

    lib: ctypes.CDLL
    prefix: str
    dof: int
    nbodies: int
    nq: int | None = None

    @property
    def _nq(self) -> int:
        return self.dof if self.nq is None else self.nq

    def _fn(self, solver: str):
        return getattr(self.lib, f"{self.prefix}_{solver}")

    @staticmethod
    def _ptr(a: np.ndarray):
        return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def _vec(self, x, n) -> np.ndarray:
        a = np.ascontiguousarray(np.asarray(x, dtype=float).reshape(-1))
        assert a.size == n
        return a if n else np.zeros(1)

    def fpk(self, q):
        body = np.zeros((max(1, self.nbodies), 12))
        frame = np.zeros(12)
        self._fn("fpk")(self._ptr(self._vec(q, self._nq)), self._ptr(body), self._ptr(frame))
        return body[: self.nbodies], frame

    def fvk(self, q, qd):
        out = np.zeros((max(1, self.nbodies), 6))
        self._fn("fvk")(self._ptr(self._vec(q, self._nq)), self._ptr(self._vec(qd, self.dof)), self._ptr(out))
        return out[: self.nbodies]

    def fak(self, q, qd, qdd):
        out = np.zeros((max(1, self.nbodies), 6))
        args = [self._ptr(self._vec(x, n)) for x, n in ((q, self._nq), (qd, self.dof), (qdd, self.dof))]
        self._fn("fak")(*args, self._ptr(out))
        return out[: self.nbodies]

    def rne(self, q, qd, qdd, f_ext=None):
        tau = np.zeros(max(1, self.dof))
        keep = [self._vec(x, n) for x, n in ((q, self._nq), (qd, self.dof), (qdd, self.dof))]
        args = [self._ptr(x) for x in keep]
        if f_ext is None:
            self._fn("rne")(*args, self._ptr(tau))
        else:
            fe = np.ascontiguousarray(np.asarray(f_ext, dtype=float).reshape(self.nbodies, 6))
            self._fn("rne_fext")(*args, self._ptr(fe), self._ptr(tau))
        return tau[: self.dof]

    def gravity(self, q):
        tau = np.zeros(max(1, self.dof))
        self._fn("gravity")(self._ptr(self._vec(q, self._nq)), self._ptr(tau))
        return tau[: self.dof]

    def aba(self, q, qd, tau):
        qdd = np.zeros(max(1, self.dof))
        keep = [self._vec(x, n) for x, n in ((q, self._nq), (qd, self.dof), (tau, self.dof))]
        self._fn("aba")(*(self._ptr(x) for x in keep), self._ptr(qdd))
        return qdd[: self.dof]

    def crba(self, q):
        m = np.zeros((max(1, self.dof), max(1, self.dof)))
        self._fn("crba")(self._ptr(self._vec(q, self._nq)), self._ptr(m))
        return m[: self.dof, : self.dof]

    def jacobian(self, q, fill: float = 0.0, entry: str = "jacobian"):
        """The end-frame Jacobian, 6×n, rows [angular; linear] (LOCAL_WORLD_ALIGNED), written into an
        array filled with ``fill`` first; ``entry="jacobian_support"``: the support entry point."""
        j = np.full((6, max(1, self.dof)), fill)
        self._fn(entry)(self._ptr(self._vec(q, self._nq)), self._ptr(j))
        return j[:, : self.dof]


def controller_structs(algorithm) -> dict:
    """ctypes Structure classes of a generated function's struct parameters (``setpoint``,
    ``params``), members in port order as in the generated header: group -> class."""
    from exsce.codegen.emit import groups

    out = {}
    for g in groups(algorithm):
        members = [p for p in algorithm.ports if p.group == g]
        fields = []
        for p in members:
            t = ctypes.c_double
            for d in reversed(p.shape):
                t = t * max(1, d)
            fields.append((p.member, t))
        out[g] = type(g, (ctypes.Structure,), {"_fields_": fields or [("unused", ctypes.c_char)]})
    return out


def fill_struct(cls, values: dict):
    """An instance of ``cls`` with members set from ``values`` (name -> array), the rest 0."""
    obj = cls()
    for name, v in values.items():
        flat = np.ascontiguousarray(v, dtype=float).ravel()
        ctypes.memmove(ctypes.addressof(obj) + getattr(cls, name).offset, flat.ctypes.data, flat.nbytes)
    return obj


def write_generated(gen, directory: Path) -> list[Path]:
    """Write generated sources (:class:`exsce.codegen.GeneratedSources`) under ``directory``;
    returns the C files."""
    paths = []
    for rel, text in gen.files().items():
        p = directory / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
        if rel.endswith(".c"):
            paths.append(p)
    return paths


def write_sources(model: RobotModel, directory: Path, **kw) -> tuple[list[Path], str]:
    gen = generate_sources(model, **kw)
    return write_generated(gen, directory), gen.prefix


def compile_model(
    model: RobotModel, directory: Path, compiler: str = "gcc", extra: list[str] | None = None, **kw
) -> CompiledSolvers:
    """Generate all solvers of ``model``, build them as one shared library and load it."""
    directory.mkdir(parents=True, exist_ok=True)
    sources, prefix = write_sources(model, directory, **kw)
    lib = directory / f"lib{prefix}.so"
    # oracle comparisons: -O0 compiles fastest; the optimized builds are test_codegen_c's
    flags = [*CFLAGS, "-O0", *(extra or []), "-shared", "-fPIC", "-I", str(directory / "include")]
    r, _ = compile_and_link(compiler, flags, [str(s) for s in sources], str(lib), directory, ["-lm"])
    assert r.returncode == 0, f"{' '.join(r.args)}: {r.stderr}"
    return CompiledSolvers(ctypes.CDLL(str(lib)), prefix, model.dof, len(model.bodies) - 1, model.nq)


def build_sim_loop(files: dict[str, str], directory: Path, argtypes: list) -> ctypes._CFuncPtr:  # type: ignore[name-defined]
    """Write a sim project's C files (``files``: relative path -> text, with a ``driver.c`` that defines
    ``int run_loop(...)``) under ``directory``, build everything but its ``main.c`` as one shared library
    and return its ``run_loop`` with ``argtypes``."""
    sources = []
    for rel, text in files.items():
        if rel.endswith((".c", ".h")):
            path = directory / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
            if rel.endswith(".c") and rel != "main.c":
                sources.append(rel)
    flags = [*CFLAGS, "-shared", "-fPIC", "-I", "include", "-I", "."]
    r, _ = compile_and_link("cc", flags, sources, "libloop.so", directory, ["-lm"])
    assert r.returncode == 0, r.stderr
    run = ctypes.CDLL(str(directory / "libloop.so")).run_loop
    run.restype = ctypes.c_int
    run.argtypes = argtypes
    return run


def build_sim_main(out: Path) -> None:
    """Build the generated sim project in ``out`` (main.c, robif_sim.c, src/*.c) into ``out/main``."""
    sources = ["main.c", "robif_sim.c", *sorted(str(p.relative_to(out)) for p in (out / "src").glob("*.c"))]
    r, _ = compile_and_link("cc", [*CFLAGS, "-I", "include", "-I", "."], sources, "main", out, ["-lm"])
    assert r.returncode == 0, r.stderr


# -- Pinocchio oracle ------------------------------------------------------------------------
def _se3(pose: Pose):
    import pinocchio as pin

    return pin.SE3(np.asarray(pose.rotation, dtype=float), np.asarray(pose.translation, dtype=float))


@dataclass
class PinOracle:
    """Pinocchio's answers for an exsce model, in exsce's coordinates.

    ``model`` is the *full* Pinocchio model: every mimic joint has its own coordinate there, and
    the answers for the constrained model come through ``G`` (``qd_full = G qd``): ``tau = Gᵀ
    tau_full``, ``M = Gᵀ M_full G``, ``J = J_full G`` (the contract in notes/scale-api.md), ABA
    from that ``M`` and the bias forces. Without mimic joints ``G`` is ``None`` and every answer is
    Pinocchio's own (``pin.aba`` included). A floating base is Pinocchio's ``JointModelFreeFlyer``.
    """

    model: object
    data: object
    attach: dict  # body name -> (joint id, SE3 of the body frame in the joint frame)
    bodies: list[str]
    G: np.ndarray | None = None  # full nv × exsce nv, None without mimic joints
    owned_q: list[int] = field(default_factory=list)  # full q index of each exsce q entry
    mimic_q: list[tuple[int, int, float, float]] = field(default_factory=list)  # (full q, master full q, m, o)

    def full_q(self, q) -> np.ndarray:
        """The full model's configuration for exsce's ``q``."""
        q = np.asarray(q, dtype=float)
        if self.G is None:
            return q
        full = np.zeros(self.model.nq)
        full[self.owned_q] = q
        for i, master, m, o in self.mimic_q:
            full[i] = m * full[master] + o
        return full

    def _v(self, v) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        return v if self.G is None else self.G @ v

    def _t(self, tau_full) -> np.ndarray:
        return tau_full.copy() if self.G is None else self.G.T @ tau_full

    def body_poses(self, q) -> list[np.ndarray]:
        import pinocchio as pin

        pin.forwardKinematics(self.model, self.data, self.full_q(q))
        out = []
        for b in self.bodies:
            jid, x = self.attach[b]
            out.append((self.data.oMi[jid] * x).homogeneous)
        return out

    def frame_pose(self, q, body: str, placement: Pose) -> np.ndarray:
        """World pose (4x4) of a frame fixed on ``body`` at ``placement``."""
        import pinocchio as pin

        pin.forwardKinematics(self.model, self.data, self.full_q(q))
        jid, x = self.attach[body]
        return (self.data.oMi[jid] * x * _se3(placement)).homogeneous

    def rne(self, q, qd, qdd, f_ext=None):
        import pinocchio as pin

        args = [self.full_q(q), self._v(qd), self._v(qdd)]
        if f_ext is None:
            return self._t(pin.rnea(self.model, self.data, *args))
        fext = [pin.Force.Zero() for _ in range(self.model.njoints)]
        for b, w in zip(self.bodies, np.asarray(f_ext, dtype=float).reshape(-1, 6), strict=True):
            jid, x = self.attach[b]
            fext[jid] = fext[jid] + x.act(pin.Force(w[3:], w[:3]))
        return self._t(pin.rnea(self.model, self.data, *args, fext))

    def aba(self, q, qd, tau):
        import pinocchio as pin

        if self.G is None:
            return pin.aba(self.model, self.data, *(np.asarray(v, dtype=float) for v in (q, qd, tau))).copy()
        bias = self.rne(q, qd, np.zeros(len(qd)))
        return np.linalg.solve(self.crba(q), np.asarray(tau, dtype=float) - bias)

    def aba_locked(self, q, qd, tau, locked) -> np.ndarray:
        """Accelerations with the ``locked`` joints held at ``q`` (Pinocchio's reduced model):
        zero for the locked ones, the reduced model's ABA for the others (fixed-base models only)."""
        import pinocchio as pin

        assert self.G is None and self.model.nq == self.model.nv, "aba_locked: fixed-base models without mimic"
        locked = np.asarray(locked, dtype=bool)
        q, qd, tau = (np.asarray(v, dtype=float) for v in (q, qd, tau))
        out = np.zeros(len(q))
        if locked.all():
            return out
        ids = [int(i) + 1 for i in np.flatnonzero(locked)]  # joint ids: universe is 0, then q order
        full = pin.Model(self.model)
        for jid in range(1, full.njoints):
            full.addJointFrame(jid)  # buildReducedModel walks the joints' frames (it crashes without)
        reduced = pin.buildReducedModel(full, ids, q) if ids else full
        free = ~locked
        out[free] = pin.aba(reduced, reduced.createData(), q[free], qd[free], tau[free])
        return out

    def crba(self, q):
        """The full symmetric mass matrix (Pinocchio fills the upper triangle)."""
        import pinocchio as pin

        m = pin.crba(self.model, self.data, self.full_q(q)).copy()
        m = np.triu(m) + np.triu(m, 1).T
        return m if self.G is None else self.G.T @ m @ self.G

    def frame_jacobian(self, q, body: str, placement: Pose):
        """computeFrameJacobian(LOCAL_WORLD_ALIGNED) of a frame on ``body``, rows reordered [angular; linear]."""
        import pinocchio as pin

        jid, x = self.attach[body]
        pm = pin.Model(self.model)
        fid = pm.addFrame(pin.Frame("exsce_end", jid, x * _se3(placement), pin.FrameType.OP_FRAME))
        data = pm.createData()
        j = pin.computeFrameJacobian(pm, data, self.full_q(q), fid, pin.LOCAL_WORLD_ALIGNED)
        j = np.asarray(j).reshape(6, -1)
        j = np.vstack([j[3:], j[:3]])
        return j if self.G is None else j @ self.G

    def support_columns(self, body: str) -> list[int]:
        """The columns of the Jacobian of a frame on ``body`` that Pinocchio writes: the velocity
        coordinates of the joints in ``model.supports`` of its joint (with mimic joints, the coordinates
        they follow)."""
        rows = np.zeros(self.model.nv, dtype=bool)
        for jid in self.model.supports[self.attach[body][0]]:
            if jid > 0:
                jm = self.model.joints[jid]
                rows[jm.idx_v : jm.idx_v + jm.nv] = True
        if self.G is None:
            return [int(c) for c in np.flatnonzero(rows)]
        return [int(c) for c in np.flatnonzero(np.any(self.G[rows] != 0.0, axis=0))]

    def twists(self, q, qd, qdd=None):
        """Body twists and spatial accelerations [angular; linear] in the body frames."""
        import pinocchio as pin

        qdd = np.zeros(len(qd)) if qdd is None else qdd
        pin.forwardKinematics(self.model, self.data, self.full_q(q), self._v(qd), self._v(qdd))
        tw, ac = [], []
        for b in self.bodies:
            jid, x = self.attach[b]
            v = x.actInv(self.data.v[jid])
            a = x.actInv(self.data.a[jid])
            tw.append(np.r_[v.angular, v.linear])
            ac.append(np.r_[a.angular, a.linear])
        return np.array(tw), np.array(ac)


def _pin_joint(j: Joint):
    import pinocchio as pin

    if j.type is JointType.FLOATING:
        return pin.JointModelFreeFlyer()
    axis = np.asarray(j.axis, dtype=float)
    if j.type is JointType.REVOLUTE:
        return pin.JointModelRevoluteUnaligned(axis)
    return pin.JointModelPrismaticUnaligned(axis)


def pin_oracle(model: RobotModel, gravity=(0.0, 0.0, -9.81)) -> PinOracle:
    """The same tree built through Pinocchio's Python API (no URDF round trip); see :class:`PinOracle`."""
    import pinocchio as pin

    pm = pin.Model()
    pm.gravity = pin.Motion(np.r_[np.asarray(gravity, dtype=float), 0.0, 0.0, 0.0])
    attach = {model.root: (0, pin.SE3.Identity())}
    jids: dict[str, int] = {}
    for j in model.joints:
        pj, xp = attach[j.parent]
        x = xp * _se3(j.placement) * pin.SE3(np.eye(3), np.asarray(j.offset, dtype=float))
        if j.type is JointType.FIXED:
            attach[j.child] = (pj, x)
        else:
            jid = pm.addJoint(pj, _pin_joint(j), x, j.name)
            jids[j.name] = jid
            attach[j.child] = (jid, pin.SE3.Identity())
        b = model.body(j.child)
        jid, xb = attach[j.child]
        if b.inertia is not None and b.inertia.mass > 0 and jid > 0:
            inertia = pin.Inertia(b.inertia.mass, np.asarray(b.inertia.com), np.asarray(b.inertia.rotational))
            pm.appendBodyToJoint(jid, inertia, xb)
    oracle = PinOracle(pm, pm.createData(), attach, [b.name for b in model.bodies[1:]])
    if model.mimic_joints():
        col: dict[str, int] = {}
        g = np.zeros((pm.nv, model.nv))
        k = 0
        for j in model.movable_joints():
            jm = pm.joints[jids[j.name]]
            oracle.owned_q += list(range(jm.idx_q, jm.idx_q + jm.nq))
            for i in range(jm.nv):
                g[jm.idx_v + i, k + i] = 1.0
            col[j.name] = k
            k += jm.nv
        for j in model.mimic_joints():
            assert j.mimic is not None
            jm, master = pm.joints[jids[j.name]], pm.joints[jids[j.mimic.joint]]
            g[jm.idx_v, col[j.mimic.joint]] = j.mimic.multiplier
            oracle.mimic_q.append((jm.idx_q, master.idx_q, j.mimic.multiplier, j.mimic.offset))
        oracle.G = g
    return oracle


def pinocchio_mimic_model(model: RobotModel, gravity=(0.0, 0.0, -9.81)):
    """Pinocchio's own constrained model (``JointModelMimic`` through ``transformJointIntoMimic``),
    or ``None`` when Pinocchio cannot build it (4.1 needs every master before its mimic joint).
    Its RNEA and CRBA check :class:`PinOracle`'s ``G`` route (Pinocchio 4.1 has no ABA with mimic joints)."""
    import pinocchio as pin

    base = pin_oracle(replace(model, joints=tuple(replace(j, mimic=None) for j in model.joints)), gravity).model
    ids = {base.names[i]: i for i in range(base.njoints)}
    pm = base
    for j in model.mimic_joints():
        assert j.mimic is not None
        if ids[j.mimic.joint] >= ids[j.name]:
            return None
        pm = pin.transformJointIntoMimic(pm, ids[j.mimic.joint], ids[j.name], j.mimic.multiplier, j.mimic.offset)
    return pm


def random_state(model: RobotModel, rng: np.random.Generator, scale: float = 2.0):
    """A random ``(q, qd, qdd)``: joint values uniform in ±scale, a floating base at a random position
    with a random unit quaternion (x, y, z, w) — as ``pin.randomConfiguration`` draws it."""
    q = []
    for j in model.movable_joints():
        if j.type is JointType.FLOATING:
            quat = rng.normal(size=4)
            q += list(rng.uniform(-scale, scale, size=3)) + list(quat / np.linalg.norm(quat))
        else:
            q.append(rng.uniform(-scale, scale))
    qd, qdd = rng.uniform(-scale, scale, size=(2, model.nv))
    return np.array(q), qd, qdd


def check_all(
    model: RobotModel, cs: CompiledSolvers, rng: np.random.Generator, states: int = 4, gravity=(0.0, 0.0, -9.81)
):
    """Every solver of ``cs`` against :func:`pin_oracle` at ``states`` random states (nq may differ
    from nv: floating bases get random unit quaternions; mimic joints follow their masters)."""
    from exsce.synth.solvers import default_end_frame

    po = pin_oracle(model, gravity)
    frame = model.frame(default_end_frame(model))
    n = model.nv
    for _ in range(states):
        q, qd, qdd = random_state(model, rng)
        body, end = cs.fpk(q)
        for name, got, ref in zip(po.bodies, body, po.body_poses(q), strict=True):
            assert_close(pose12_to_matrix(got), ref, what=f"fpk {name}")
        assert_close(pose12_to_matrix(end), po.frame_pose(q, frame.body, frame.placement), what="fpk end frame")
        assert_close(cs.rne(q, qd, qdd), po.rne(q, qd, qdd), what="rne")
        assert_close(cs.gravity(q), po.rne(q, np.zeros(n), np.zeros(n)), what="gravity")
        fe = rng.normal(size=(len(model.bodies) - 1, 6))
        assert_close(cs.rne(q, qd, qdd, fe), po.rne(q, qd, qdd, fe), what="rne_fext")
        tw, ac = po.twists(q, qd, qdd)
        assert_close(cs.fvk(q, qd), tw, what="fvk")
        assert_close(cs.fak(q, qd, qdd), ac, what="fak")
        tau = 5.0 * rng.uniform(-2.0, 2.0, size=n)
        assert_close(cs.aba(q, qd, tau), po.aba(q, qd, tau), what="aba")
        m = cs.crba(q)
        assert_close(m, po.crba(q), what="crba")
        assert np.array_equal(m, m.T)
        jac = po.frame_jacobian(q, frame.body, frame.placement)
        full = cs.jacobian(q, fill=np.nan)  # every element written
        assert not np.isnan(full).any(), "jacobian left elements of J unwritten"
        assert_close(full, jac, what="jacobian")
        # the support entry point: Pinocchio's support columns written, every other element untouched
        support = cs.jacobian(q, fill=np.nan, entry="jacobian_support")
        cols = po.support_columns(frame.body)
        assert np.isnan(np.delete(support, cols, axis=1)).all(), "jacobian_support wrote a non-support column"
        assert not np.isnan(support[:, cols]).any(), "jacobian_support left a support element unwritten"
        assert_close(support[:, cols], jac[:, cols], what="jacobian_support")


def assert_close(actual, expected, rtol=1e-9, what=""):
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    scale = max(1.0, float(np.max(np.abs(expected))) if expected.size else 1.0)
    err = float(np.max(np.abs(actual - expected))) if expected.size else 0.0
    assert err <= rtol * scale, f"{what}: max error {err:.3g} (scale {scale:.3g})\nactual={actual}\nexpected={expected}"


def pose12_to_matrix(p) -> np.ndarray:
    p = np.asarray(p)
    m = np.eye(4)
    m[:3, :3] = p[:9].reshape(3, 3).T  # column-major
    m[:3, 3] = p[9:]
    return m


def reference_path(*parts: str) -> Path:
    """A path under ../shared/reference; skips the test when it is absent (see conftest.reference)."""
    from conftest import reference

    return reference(*parts)


def build_project(directory: Path) -> Path:
    """Run the documented commands: cmake -S DIR -B DIR/build && cmake --build DIR/build; returns DIR/build/main.

    Built as Debug (-O0): these builds are oracle comparisons, and the generated solvers of a
    big tree take ten times the CPU at the default -O3 (Release, the documented default, is
    built by test_cli_generate and test_top_level_cmake)."""
    build = directory / "build"
    subprocess.run(
        ["cmake", "-S", str(directory), "-B", str(build), "-DEXSCE_WERROR=ON", "-DCMAKE_BUILD_TYPE=Debug"],
        check=True,
        capture_output=True,
        text=True,
    )
    r = subprocess.run(["cmake", "--build", str(build)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return build / "main"


def run_main(exe: Path, states: np.ndarray | None) -> tuple[np.ndarray, str]:
    text = "" if states is None else "\n".join(" ".join(repr(float(v)) for v in row) for row in states) + "\n"
    r = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True)
    rows = [[float(x) for x in line.split()] for line in r.stdout.splitlines()]
    return np.array(rows), r.stderr
