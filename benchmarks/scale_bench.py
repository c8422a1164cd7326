# ruff: noqa: E501
"""Scaling benchmark (issue 14): generated solvers vs Pinocchio C++ from 7 to 100 joints, in one run.

Usage (from the repository root)::

    python benchmarks/scale_bench.py [--models chain7,chain25,chain50,chain100,tree30,tree60,humanoid]
                                     [--shapes auto,unrolled,compact] [--quick] [--json FILE] [--work DIR]

For every model of the suite and every code shape asked, it measures

* the generation time: ``generate_sources(model, <all built-in solvers>, shape=...)`` (the model is
  built before the clock starts; a tiny model is generated first so that imports are not counted);
* the C build time of the library (wall clock, ``--jobs`` (2) parallel compiles of the solver files,
  in name order as ``cmake --build -j2`` would, then the shared-library link) at ``-O2`` and at the
  speed flags ``-O3 -DNDEBUG`` (portable, as bench.py);
* the library size: ``text`` of Berkeley ``size`` (code + read-only data, so a compact shape's constant
  tables count) of the ``-O3`` shared library; the JSON also has the ``.text`` section alone and -O2;
* ns per call of every solver against Pinocchio C++ (rnea, rnea with fext, computeGeneralizedGravity,
  aba, crba + filling the lower triangle, forwardKinematics(q) / (q, v) / (q, v, a),
  computeFrameJacobian(LOCAL_WORLD_ALIGNED)), both harnesses cycling over the same inputs read from
  one file, repetitions of the two processes interleaved; the figure is the MINIMUM over all rounds
  (the JSON also has the median), and
* the correctness cross-check: every solver's outputs against Pinocchio's on the first 4 inputs
  (max absolute difference, and relative to max(1, max |Pinocchio value|)).

The Pinocchio harness is compiled ONCE (minutes; cached under ``$XDG_CACHE_HOME/exsce/scale-bench``,
keyed by its source, compiler and Pinocchio version) and reads each model from a table written here.
Pinocchio headers come from the ``pin`` wheel (``cmeel.prefix``), Eigen from ``pip install cmeel-eigen``.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import itertools
import json
import math
import os
import platform
import random
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "gen"))
sys.path.insert(0, str(REPO / "benchmarks"))

from bench import random_chain  # noqa: E402

from exsce.model.index import Body, Frame, Inertia, Joint, JointType, Pose, RobotModel  # noqa: E402
from exsce.model.tree import assemble_tree  # noqa: E402
from exsce.synth.solvers import DEFAULT_GRAVITY, SOLVERS, default_end_frame  # noqa: E402

SUITE = ("chain7", "chain25", "chain50", "chain100", "tree30", "tree60", "humanoid")
NCHECK = 4  # inputs compared against Pinocchio
#: issue 14's targets
RATIO_TARGET, RNE_TARGET, RNE_TARGET_JOINTS = 0.5, 0.3, 30
BUILD_TARGET_S, TEXT_TARGET_BYTES, GEN_TARGET_S, TARGET_JOINTS = 30.0, 1_000_000, 2.0, 100
CHECK_TOLERANCE = 1e-9  # relative, like the hypothesis tests
#: what is timed: every solver, and the Jacobian's support entry point (J zeroed once outside the loop, as
#: Pinocchio's computeFrameJacobian is timed for it; "jacobian" writes every element, Pinocchio's J.setZero() first)
TIMED = (*SOLVERS, "jacobian_support")

PIN_DEFS = (
    "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
    "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
)
SPEED_FLAGS = ("-O3", "-DNDEBUG")
BUILD_FLAGS = ("-O2",)
C_FLAGS = ("-std=c99", "-fPIC", "-Wall", "-Wextra", "-pedantic")

PIN_HARNESS = r"""
// Pinocchio C++ side of benchmarks/scale_bench.py: reads a model table and an input file.
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

using namespace pinocchio;
typedef std::vector<Force> ForceVector;
volatile double sink;

static SE3 read_se3(std::istream &in)
{
    Eigen::Matrix3d r; Eigen::Vector3d p;
    for (int i = 0; i < 3; i++) for (int k = 0; k < 3; k++) in >> r(i, k);
    for (int i = 0; i < 3; i++) in >> p[i];
    return SE3(r, p);
}

static void fail(const std::string &what) { std::fprintf(stderr, "scale_pinocchio: %s\n", what.c_str()); std::exit(2); }

static void put_se3(FILE *out, const SE3 &x)
{
    for (int c = 0; c < 3; c++) for (int r = 0; r < 3; r++) std::fprintf(out, " %.17g", x.rotation()(r, c));
    for (int r = 0; r < 3; r++) std::fprintf(out, " %.17g", x.translation()[r]);
}

static void put_motion(FILE *out, const Motion &m)
{
    for (int r = 0; r < 3; r++) std::fprintf(out, " %.17g", m.angular()[r]);
    for (int r = 0; r < 3; r++) std::fprintf(out, " %.17g", m.linear()[r]);
}

int main(int argc, char **argv)
{
    if (argc != 7) fail("usage: scale_pinocchio MODEL INPUTS CHECKS_OUT|- ROUNDS ROUND_NS SOLVER|all");
    const std::string only = argv[6];
    std::ifstream mf(argv[1]), inf(argv[2]);
    if (!mf || !inf) fail("cannot open the model or the input file");
    const int rounds = std::atoi(argv[4]);
    const double round_ns = std::atof(argv[5]);
    Model model;
    std::string tag;
    std::vector<std::pair<JointIndex, SE3>> bodies;
    JointIndex end_joint = 0; SE3 end_place = SE3::Identity();
    std::vector<JointIndex> ids(1, 0);
    while (mf >> tag) {
        if (tag == "gravity") { Eigen::Vector3d g; mf >> g[0] >> g[1] >> g[2]; model.gravity.linear(g); }
        else if (tag == "joint") {
            std::string name, type; int parent; Eigen::Vector3d a;
            mf >> name >> parent >> type >> a[0] >> a[1] >> a[2];
            SE3 x = read_se3(mf);
            JointIndex p = ids.at(parent), id = 0;
            if (type == "RX") id = model.addJoint(p, JointModelRX(), x, name);
            else if (type == "RY") id = model.addJoint(p, JointModelRY(), x, name);
            else if (type == "RZ") id = model.addJoint(p, JointModelRZ(), x, name);
            else if (type == "RU") id = model.addJoint(p, JointModelRevoluteUnaligned(a), x, name);
            else if (type == "PX") id = model.addJoint(p, JointModelPX(), x, name);
            else if (type == "PY") id = model.addJoint(p, JointModelPY(), x, name);
            else if (type == "PZ") id = model.addJoint(p, JointModelPZ(), x, name);
            else if (type == "PU") id = model.addJoint(p, JointModelPrismaticUnaligned(a), x, name);
            else if (type == "FF") id = model.addJoint(p, JointModelFreeFlyer(), x, name);
            else fail("unknown joint type " + type);
            ids.push_back(id);
        } else if (tag == "inertia") {
            int j; double m; Eigen::Vector3d c; Eigen::Matrix3d rot;
            mf >> j >> m >> c[0] >> c[1] >> c[2];
            for (int i = 0; i < 3; i++) for (int k = 0; k < 3; k++) mf >> rot(i, k);
            SE3 x = read_se3(mf);
            model.appendBodyToJoint(ids.at(j), Inertia(m, c, rot), x);
        } else if (tag == "body") {
            int j; mf >> j; SE3 x = read_se3(mf); bodies.push_back(std::make_pair(ids.at(j), x));
        } else if (tag == "end") {
            int j; mf >> j; end_joint = ids.at(j); end_place = read_se3(mf);
        } else fail("unknown model line " + tag);
    }
    FrameIndex fid = model.addFrame(Frame("exsce_end", end_joint, end_place, OP_FRAME));
    Data data(model);
    const int nq = model.nq, nv = model.nv, nb = (int)bodies.size();
    int nin = 0, fnq = 0, fnv = 0, fnb = 0;
    inf >> nin >> fnq >> fnv >> fnb;
    if (!inf || nin < 1 || (nin & (nin - 1)) || fnq != nq || fnv != nv || fnb != nb) fail("the input file does not match the model");
    std::vector<Eigen::VectorXd> Q(nin, Eigen::VectorXd(nq)), V(nin, Eigen::VectorXd(nv)), A(nin, Eigen::VectorXd(nv)), T(nin, Eigen::VectorXd(nv));
    std::vector<ForceVector> FE(nin, ForceVector(model.njoints, Force::Zero()));
    for (int i = 0; i < nin; i++) {
        for (int k = 0; k < nq; k++) inf >> Q[i][k];
        for (int k = 0; k < nv; k++) inf >> V[i][k];
        for (int k = 0; k < nv; k++) inf >> A[i][k];
        for (int k = 0; k < nv; k++) inf >> T[i][k];
        for (int b = 0; b < nb; b++) {
            Eigen::Vector3d t, f;  // exsce: [torque; force] in the body frame, about its origin
            inf >> t[0] >> t[1] >> t[2] >> f[0] >> f[1] >> f[2];
            FE[i][bodies[b].first] += bodies[b].second.act(Force(f, t));
        }
    }
    if (!inf) fail("the input file is too short");
    Data::Matrix6x J = Data::Matrix6x::Zero(6, nv);
    const char *names[] = {"fpk", "fvk", "fak", "rne", "rne_fext", "gravity", "aba", "crba", "jacobian", "jacobian_support"};
    const JointIndex last = (JointIndex)(model.njoints - 1);
    const long mask = nin - 1;  // nin is a power of two
    for (int s = 0; s < 10; s++) {
        if (only != "all" && only != names[s]) continue;
        long calls = 1;
        std::printf("time %s", names[s]);
        for (int r = -1; r < rounds; r++) {
            double ns;
            for (;;) {
                auto t0 = std::chrono::steady_clock::now();
                for (long n = 0; n < calls; n++) {
                    const int i = (int)(n & mask);
                    switch (s) {
                    case 0: forwardKinematics(model, data, Q[i]); sink += data.oMi[last].translation()[0]; break;
                    case 1: forwardKinematics(model, data, Q[i], V[i]); sink += data.v[last].linear()[0]; break;
                    case 2: forwardKinematics(model, data, Q[i], V[i], A[i]); sink += data.a[last].linear()[0]; break;
                    case 3: rnea(model, data, Q[i], V[i], A[i]); sink += data.tau[0]; break;
                    case 4: rnea(model, data, Q[i], V[i], A[i], FE[i]); sink += data.tau[0]; break;
                    case 5: computeGeneralizedGravity(model, data, Q[i]); sink += data.g[0]; break;
                    case 6: aba(model, data, Q[i], V[i], T[i]); sink += data.ddq[0]; break;
                    case 7:
                        crba(model, data, Q[i]);
                        data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
                        sink += data.M(nv - 1, 0); break;
                    case 8: J.setZero(); computeFrameJacobian(model, data, Q[i], fid, LOCAL_WORLD_ALIGNED, J); sink += J(0, 0); break;
                    default: computeFrameJacobian(model, data, Q[i], fid, LOCAL_WORLD_ALIGNED, J); sink += J(0, 0); break;  // J zeroed once
                    }
                }
                ns = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count();
                if (r >= 0 || ns >= round_ns) break;
                calls *= 2;  // calibration (round -1): double the calls until a round lasts round_ns
            }
            if (r >= 0) std::printf(" %.3f", ns / calls);
        }
        std::printf("\n");
        std::fflush(stdout);
    }
    // outputs on the first inputs, in exsce's conventions ([angular; linear], column-major rotations)
    if (std::string(argv[3]) == "-") return 0;
    FILE *out = std::fopen(argv[3], "w");
    if (!out) fail("cannot write the check file");
    for (int i = 0; i < std::min(nin, @NCHECK@); i++) {
        forwardKinematics(model, data, Q[i], V[i], A[i]);
        std::fprintf(out, "fpk %d", i);
        for (int b = 0; b < nb; b++) put_se3(out, data.oMi[bodies[b].first] * bodies[b].second);
        put_se3(out, data.oMi[end_joint] * end_place);
        std::fprintf(out, "\nfvk %d", i);
        for (int b = 0; b < nb; b++) put_motion(out, bodies[b].second.actInv(data.v[bodies[b].first]));
        std::fprintf(out, "\nfak %d", i);
        for (int b = 0; b < nb; b++) put_motion(out, bodies[b].second.actInv(data.a[bodies[b].first]));
        rnea(model, data, Q[i], V[i], A[i]);
        std::fprintf(out, "\nrne %d", i);
        for (int k = 0; k < nv; k++) std::fprintf(out, " %.17g", data.tau[k]);
        rnea(model, data, Q[i], V[i], A[i], FE[i]);
        std::fprintf(out, "\nrne_fext %d", i);
        for (int k = 0; k < nv; k++) std::fprintf(out, " %.17g", data.tau[k]);
        computeGeneralizedGravity(model, data, Q[i]);
        std::fprintf(out, "\ngravity %d", i);
        for (int k = 0; k < nv; k++) std::fprintf(out, " %.17g", data.g[k]);
        aba(model, data, Q[i], V[i], T[i]);
        std::fprintf(out, "\naba %d", i);
        for (int k = 0; k < nv; k++) std::fprintf(out, " %.17g", data.ddq[k]);
        crba(model, data, Q[i]);
        data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
        std::fprintf(out, "\ncrba %d", i);
        for (int r = 0; r < nv; r++) for (int c = 0; c < nv; c++) std::fprintf(out, " %.17g", data.M(r, c));
        J.setZero();
        computeFrameJacobian(model, data, Q[i], fid, LOCAL_WORLD_ALIGNED, J);
        for (int e = 0; e < 2; e++) {  // exsce's rows: [angular; linear]
            std::fprintf(out, e ? "\njacobian_support %d" : "\njacobian %d", i);
            for (int r = 0; r < 6; r++) for (int c = 0; c < nv; c++) std::fprintf(out, " %.17g", J((r + 3) % 6, c));
        }
        std::fprintf(out, "\n");
    }
    std::fclose(out);
    return 0;
}
""".replace("@NCHECK@", str(NCHECK))

C_HARNESS_HEAD = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "@HEADER@"
#define NQ @NQ@
#define NV @NV@
#define NB @NB@
volatile double sink;
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec; }
static double (*Q)[NQ], (*V)[NV], (*A)[NV], (*T)[NV], (*FE)[NB][6];
static double body[NB][12], frame[12], twist[NB][6], tau[NV], qdd[NV], M[NV][NV], J[6][NV];
static void fail(const char *what) { fprintf(stderr, "scale_exsce: %s\n", what); exit(2); }
static void put(FILE *out, const double *x, int n) { int k; for (k = 0; k < n; k++) fprintf(out, " %.17g", x[k]); }
static void call(int s, int i)
{
    switch (s) {
@CALLS@
    default: break;
    }
}
int main(int argc, char **argv)
{
    static const char *names[] = {@NAMES@};
    int nin, fnq, fnv, fnb, i, k, s, r, rounds;
    double round_ns;
    FILE *in, *out;
    if (argc != 6) fail("usage: scale_exsce INPUTS CHECKS_OUT|- ROUNDS ROUND_NS SOLVER|all");
    rounds = atoi(argv[3]);
    round_ns = atof(argv[4]);
    in = fopen(argv[1], "r");
    if (!in || fscanf(in, "%d %d %d %d", &nin, &fnq, &fnv, &fnb) != 4 || nin < 1 || (nin & (nin - 1)) || fnq != NQ || fnv != NV || fnb != NB)
        fail("the input file does not match the model");
    Q = malloc(sizeof *Q * nin); V = malloc(sizeof *V * nin); A = malloc(sizeof *A * nin);
    T = malloc(sizeof *T * nin); FE = malloc(sizeof *FE * nin);
    if (!Q || !V || !A || !T || !FE) fail("out of memory");
    for (i = 0; i < nin; i++) {
        int ok = 1;
        for (k = 0; k < NQ; k++) ok &= fscanf(in, "%lf", &Q[i][k]) == 1;
        for (k = 0; k < NV; k++) ok &= fscanf(in, "%lf", &V[i][k]) == 1;
        for (k = 0; k < NV; k++) ok &= fscanf(in, "%lf", &A[i][k]) == 1;
        for (k = 0; k < NV; k++) ok &= fscanf(in, "%lf", &T[i][k]) == 1;
        for (k = 0; k < NB * 6; k++) ok &= fscanf(in, "%lf", &FE[i][k / 6][k % 6]) == 1;
        if (!ok) fail("the input file is too short");
    }
    fclose(in);
    for (s = 0; s < (int)(sizeof names / sizeof names[0]); s++) {
        long calls = 1, n;
        if (strcmp(argv[5], "all") && strcmp(argv[5], names[s])) continue;
        printf("time %s", names[s]);
        for (r = -1; r < rounds; r++) {
            double t0, ns;
            for (;;) {
                t0 = now();
                for (n = 0; n < calls; n++) call(s, (int)(n & (nin - 1)));
                ns = now() - t0;
                if (r >= 0 || ns >= round_ns) break;
                calls *= 2; /* calibration (round -1): double the calls until a round lasts round_ns */
            }
            if (r >= 0) printf(" %.3f", ns / calls);
        }
        printf("\n");
        fflush(stdout);
    }
    if (!strcmp(argv[2], "-")) return 0;
    out = fopen(argv[2], "w");
    if (!out) fail("cannot write the check file");
    for (i = 0; i < nin && i < @NCHECK@; i++) {
@CHECKS@
    }
    fclose(out);
    return 0;
}
"""

#: per solver: the timed call (sink keeps it alive) and the check output (exsce's order)
C_CALLS = {
    "fpk": ("@P@_fpk(Q[i], body, frame); sink += frame[9];", "put(out, &body[0][0], NB * 12); put(out, frame, 12);"),
    "fvk": ("@P@_fvk(Q[i], V[i], twist); sink += twist[NB - 1][3];", "put(out, &twist[0][0], NB * 6);"),
    "fak": ("@P@_fak(Q[i], V[i], A[i], twist); sink += twist[NB - 1][3];", "put(out, &twist[0][0], NB * 6);"),
    "rne": ("@P@_rne(Q[i], V[i], A[i], tau); sink += tau[0];", "put(out, tau, NV);"),
    "rne_fext": (
        "@P@_rne_fext(Q[i], V[i], A[i], (const double (*)[6])FE[i], tau); sink += tau[0];",
        "put(out, tau, NV);",
    ),
    "gravity": ("@P@_gravity(Q[i], tau); sink += tau[0];", "put(out, tau, NV);"),
    "aba": ("@P@_aba(Q[i], V[i], T[i], qdd); sink += qdd[0];", "put(out, qdd, NV);"),
    "crba": ("@P@_crba(Q[i], M); sink += M[NV - 1][0];", "put(out, &M[0][0], NV * NV);"),
    "jacobian": ("@P@_jacobian(Q[i], J); sink += J[0][0];", "put(out, &J[0][0], 6 * NV);"),
    "jacobian_support": ("@P@_jacobian_support(Q[i], J); sink += J[0][0];", "put(out, &J[0][0], 6 * NV);"),
}
#: before a solver's checked call: the support entry point writes only its columns (J zeroed, as the caller must)
C_CHECK_BEFORE = {"jacobian_support": "memset(J, 0, sizeof J); "}


def timed_solvers(gen: Any) -> list[str]:
    """:data:`TIMED` without the Jacobian's support entry point where the generated header has none (older code)."""
    return [s for s in TIMED if s in SOLVERS or f"{gen.prefix}_{s}(" in gen.header]


# -- models ---------------------------------------------------------------------------------------
def _inertia(rnd: random.Random, scale: float = 1.0) -> Inertia:
    m = rnd.uniform(0.5, 2.0) * scale
    a, b, c = (rnd.uniform(0.001, 0.01) * scale for _ in range(3))
    com = (rnd.uniform(-0.1, 0.1), rnd.uniform(-0.05, 0.05), rnd.uniform(0.0, 0.1))
    return Inertia(m, com, ((m * (b + c), 0.0, 0.0), (0.0, m * (a + c), 0.0), (0.0, 0.0, m * (a + b))))


def _quarter_turn(rnd: random.Random) -> tuple[tuple[float, float, float], ...]:
    """A rotation of 0 or ±90° about x or y (so joint axes end up along every direction)."""
    ang = rnd.choice([0.0, math.pi / 2, -math.pi / 2])
    c, s = float(round(math.cos(ang))), float(round(math.sin(ang)))
    if rnd.random() < 0.5:
        return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))
    return ((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c))


@dataclass
class _TreeBuilder:
    """Bodies, frames and joints of a tree under construction (names as the URDF front end's)."""

    name: str
    root: str
    root_inertia: Inertia | None = None
    bodies: list[Body] = field(default_factory=list)
    frames: list[Frame] = field(default_factory=list)
    joints: list[Joint] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.add_body(self.root, self.root_inertia)

    def add_body(self, link: str, inertia: Inertia | None) -> None:
        self.bodies.append(Body(link, f"urn:scale:{link}", f"{link}_root", inertia))
        self.frames.append(Frame(f"{link}_root", f"urn:scale:{link}_root", link))

    def add_joint(
        self, jname: str, jtype: JointType, parent: str, child: str, placement: Pose, inertia: Inertia | None
    ) -> None:
        self.add_body(child, inertia)
        frame = f"{parent}_{jname}"
        self.frames.append(Frame(frame, f"urn:scale:{frame}", parent, placement))
        self.joints.append(Joint(jname, f"urn:scale:{jname}", jtype, parent, child, frame, f"{child}_root", placement))

    def model(self, floating: bool = False) -> RobotModel:
        """The tree; ``floating``: its root becomes the base of a free flyer (a massless root "world" and
        a FLOATING joint "root_joint", Pinocchio's names; ``exsce.model.floating.with_floating_base``
        where it exists)."""
        tree = assemble_tree(self.name, self.bodies, self.joints, self.frames, where=lambda item: ("<scale>", item))
        if not floating:
            return tree
        try:
            from exsce.model.floating import with_floating_base  # type: ignore[import-not-found]
        except ImportError:
            world = Body("world", "urn:scale:world", "world_root")
            frames = [Frame("world_root", "urn:scale:world_root", "world"), *self.frames]
            frames.append(Frame("world_root_joint", "urn:scale:world_root_joint", "world"))
            free = Joint(
                "root_joint",
                "urn:scale:root_joint",
                JointType.FLOATING,
                "world",
                self.root,
                "world_root_joint",
                f"{self.root}_root",
                Pose(),
            )
            return assemble_tree(
                self.name, [world, *self.bodies], [free, *self.joints], frames, where=lambda item: ("<scale>", item)
            )
        return with_floating_base(tree)


def random_tree(n: int, seed: int = 0, floating: bool = False) -> RobotModel:
    """A branched tree of ``n`` revolute joints: each new link continues the previous one with
    probability 0.6, else it branches off a random earlier link (seeded, deterministic).
    ``floating``: the base hangs from a massless "world" root by a free-flyer joint."""
    rnd = random.Random(1000 + seed + n)
    t = _TreeBuilder(f"{'ftree' if floating else 'tree'}{n}", "base", _inertia(rnd, 4.0) if floating else None)
    links = ["base"]
    for k in range(1, n + 1):
        parent = links[-1] if rnd.random() < 0.6 else links[rnd.randrange(len(links))]
        pos = (rnd.uniform(-0.1, 0.1), rnd.uniform(-0.1, 0.1), rnd.uniform(0.05, 0.3))
        t.add_joint(f"joint{k}", JointType.REVOLUTE, parent, f"link{k}", Pose(_quarter_turn(rnd), pos), _inertia(rnd))
        links.append(f"link{k}")
    return t.model(floating)


def humanoid() -> RobotModel:
    """A humanoid-like floating-base tree: free-flyer pelvis, 2 legs x 6, waist 3, 2 arms x 7, neck 2
    (31 revolute joints + 6 base DoF; nq = 38, nv = 37)."""
    rnd = random.Random(31)
    t = _TreeBuilder("humanoid", "pelvis", _inertia(rnd, 8.0))
    rx = ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0))  # joint axis z -> y of the parent
    ry = ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0))  # joint axis z -> x of the parent
    ident = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    def limb(prefix: str, parent: str, first: Pose, axes: Sequence[Any], step: tuple[float, float, float]) -> str:
        """A serial limb of len(axes) joints from ``parent``; returns its last link."""
        for k, rot in enumerate(axes):
            child = f"{prefix}_link{k + 1}"
            place = Pose(rot, first.translation if k == 0 else step)
            t.add_joint(f"{prefix}_joint{k + 1}", JointType.REVOLUTE, parent, child, place, _inertia(rnd))
            parent = child
        return parent

    leg = [ident, ry, rx, rx, rx, ry]  # hip yaw/roll/pitch, knee, ankle pitch/roll
    arm = [rx, ry, ident, rx, ident, rx, ry]  # shoulder pitch/roll/yaw, elbow, wrist yaw/pitch/roll
    for side, y in (("l", 0.1), ("r", -0.1)):
        limb(f"{side}_leg", "pelvis", Pose(translation=(0.0, y, -0.1)), leg, (0.0, 0.0, -0.2))
    torso = limb("waist", "pelvis", Pose(translation=(0.0, 0.0, 0.1)), [ident, rx, ry], (0.0, 0.0, 0.05))
    for side, y in (("l", 0.2), ("r", -0.2)):
        limb(f"{side}_arm", torso, Pose(translation=(0.0, y, 0.3)), arm, (0.0, 0.0, -0.12))
    limb("neck", torso, Pose(translation=(0.0, 0.0, 0.35)), [ident, rx], (0.0, 0.0, 0.05))
    return t.model(floating=True)


def build_model(name: str) -> RobotModel:
    """``chainN`` (bench.random_chain), ``treeN``, ``ftreeN`` (floating base) or ``humanoid``."""
    if name == "humanoid":
        return humanoid()
    m = re.fullmatch(r"(chain|tree|ftree)(\d+)", name)
    if not m or int(m.group(2)) < 1:
        raise SystemExit(f"scale_bench: unknown model {name!r} (chainN, treeN, ftreeN or humanoid)")
    n = int(m.group(2))
    return random_chain(n) if m.group(1) == "chain" else random_tree(n, floating=m.group(1) == "ftree")


# -- the Pinocchio model table and the inputs ----------------------------------------------------
def _se3_text(pose: Pose) -> str:
    return " ".join(repr(float(v)) for v in (*(x for row in pose.rotation for x in row), *pose.translation))


def _joint_code(j: Joint) -> str:
    if j.type is JointType.FLOATING:
        return "FF"
    kind = "R" if j.type is JointType.REVOLUTE else "P"
    aligned = {(1.0, 0.0, 0.0): "X", (0.0, 1.0, 0.0): "Y", (0.0, 0.0, 1.0): "Z"}  # as buildModelFromUrdf
    return kind + aligned.get(tuple(j.axis), "U")


def pinocchio_table(model: RobotModel, gravity: Sequence[float] = DEFAULT_GRAVITY) -> str:
    """The model as the Pinocchio harness reads it: fixed joints merged as the URDF parser does."""
    if model.mimic_joints():
        raise ValueError("the Pinocchio harness has no mimic joints")
    lines = [f"gravity {' '.join(repr(float(g)) for g in gravity)}"]
    attach: dict[str, tuple[int, Pose]] = {model.root: (0, Pose())}
    count = 0
    for j in model.joints:
        pj, xp = attach[j.parent]
        x = xp.compose(j.placement).compose(Pose(translation=j.offset))
        if j.type is JointType.FIXED:
            attach[j.child] = (pj, x)
        else:
            count += 1
            axis = " ".join(repr(float(v)) for v in j.axis)
            lines.append(f"joint {j.name} {pj} {_joint_code(j)} {axis} {_se3_text(x)}")
            attach[j.child] = (count, Pose())
        b = model.body(j.child)
        jid, xb = attach[j.child]
        if b.inertia is not None and b.inertia.mass > 0 and jid != 0:
            i = b.inertia
            rot = " ".join(repr(float(v)) for row in i.rotational for v in row)
            com = " ".join(repr(float(v)) for v in i.com)
            lines.append(f"inertia {jid} {i.mass!r} {com} {rot} {_se3_text(xb)}")
    for b in model.bodies[1:]:
        jid, xb = attach[b.name]
        lines.append(f"body {jid} {_se3_text(xb)}")
    end = model.frame(default_end_frame(model))
    jid, xb = attach[end.body]
    lines.append(f"end {jid} {_se3_text(xb.compose(end.placement))}")
    return "\n".join(lines) + "\n"


def inputs_text(model: RobotModel, count: int, seed: int = 7) -> str:
    """``count`` random states: q (revolute in [-pi, pi], prismatic in [-1, 1], free flyer: position in
    [-1, 1]^3 and a random unit quaternion x, y, z, w), qd, qdd, tau in [-1, 1], f_ext in [-1, 1]."""
    rnd = random.Random(seed)
    nb = len(model.bodies) - 1
    rows = [f"{count} {model.nq} {model.nv} {nb}"]
    for _ in range(count):
        q: list[float] = []
        for j in model.movable_joints():
            if j.type is JointType.FLOATING:
                quat = [rnd.gauss(0.0, 1.0) for _ in range(4)]
                norm = math.sqrt(sum(v * v for v in quat))
                q += [rnd.uniform(-1, 1) for _ in range(3)] + [v / norm for v in quat]
            elif j.type is JointType.REVOLUTE:
                q.append(rnd.uniform(-math.pi, math.pi))
            else:
                q.append(rnd.uniform(-1, 1))
        rest = [rnd.uniform(-1, 1) for _ in range(3 * model.nv + 6 * nb)]
        rows.append(" ".join(repr(v) for v in q + rest))
    return "\n".join(rows) + "\n"


# -- tools ---------------------------------------------------------------------------------------
def cmeel_prefixes() -> list[Path]:
    """Every ``cmeel.prefix`` folder on sys.path (a venv may chain to another's site-packages)."""
    out = []
    for entry in sys.path:
        cand = Path(entry) / "cmeel.prefix"
        if cand.is_dir() and cand not in out:
            out.append(cand)
    return out


def pinocchio_paths(eigen: Path | None) -> tuple[Path, Path]:
    """(the cmeel prefix holding Pinocchio's headers and libraries, the folder holding Eigen/)."""
    prefixes = cmeel_prefixes()
    pin = next((p for p in prefixes if (p / "include" / "pinocchio").is_dir()), None)
    if eigen is None:
        eigen = next(
            (p / "include" / "eigen3" for p in prefixes if (p / "include" / "eigen3" / "Eigen").is_dir()), None
        )
    if pin is None:
        raise SystemExit("scale_bench: Pinocchio's C++ headers not found (pip install pin)")
    if eigen is None or not (eigen / "Eigen").is_dir():
        raise SystemExit("scale_bench: Eigen headers not found (pip install cmeel-eigen, or --eigen DIR)")
    return pin, eigen


def _version(cmd: Sequence[str]) -> str:
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=30).stdout.splitlines()[0]
    except (OSError, IndexError, subprocess.TimeoutExpired):
        return "?"


def pinocchio_harness(cache: Path, eigen: Path | None, flags: Sequence[str] = SPEED_FLAGS) -> tuple[Path, float]:
    """The compiled Pinocchio harness (from the cache when its key matches) and its compile time (0 if
    cached); ``flags``: the optimisation flags (part of the key)."""
    import pinocchio

    pin, eig = pinocchio_paths(eigen)
    cmd = ["g++", "-std=c++17", *flags, *PIN_DEFS, "-I", str(pin / "include"), "-I", str(eig)]
    key = hashlib.sha256(
        "\n".join([PIN_HARNESS, *cmd, _version(["g++", "--version"]), pinocchio.__version__]).encode()
    ).hexdigest()[:16]
    exe = cache / f"scale_pinocchio-{key}"
    if exe.exists():
        return exe, 0.0
    cache.mkdir(parents=True, exist_ok=True)
    src = cache / f"scale_pinocchio-{key}.cpp"
    src.write_text(PIN_HARNESS)
    print("compiling the Pinocchio harness once (a few minutes)...", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    tmp = exe.with_suffix(f".{os.getpid()}.tmp")  # concurrent runs each compile, the last rename wins
    proc = subprocess.run(
        [*cmd, str(src), "-o", str(tmp), f"-L{pin / 'lib'}", f"-Wl,-rpath,{pin / 'lib'}"],
        capture_output=True,
        text=True,
        timeout=1800,
        check=False,
    )
    if proc.returncode != 0:
        raise SystemExit(f"scale_bench: compiling the Pinocchio harness failed:\n{proc.stderr[-2000:]}")
    tmp.replace(exe)
    return exe, time.perf_counter() - t0


def generate(model: RobotModel, shape: str) -> tuple[Any, float, str]:
    """(GeneratedSources, seconds, note) for every built-in solver in ``shape``."""
    from exsce.codegen import generate_sources

    t0 = time.perf_counter()
    try:
        gen = generate_sources(model, SOLVERS, shape=shape)  # type: ignore[call-arg]
        note = ""
    except TypeError as e:
        if "shape" not in str(e):
            raise
        if shape == "compact":
            raise RuntimeError("shape option not available (no compact code on this branch)") from None
        t0 = time.perf_counter()
        gen = generate_sources(model, SOLVERS)
        note = "shape option not available: unrolled code"
    return gen, time.perf_counter() - t0, note


def chosen_shapes(model: RobotModel, shape: str) -> dict[str, str]:
    """The shape of each solver (``exsce.codegen.shapes.choose_shape``), or unrolled without it."""
    try:
        from exsce.codegen.shapes import choose_shape  # type: ignore[import-not-found]
    except ImportError:
        return {s: "unrolled" for s in SOLVERS}
    return {s: choose_shape(model, s, shape) for s in SOLVERS}


def build_library(src: Path, out: Path, flags: Sequence[str], jobs: int, timeout: float) -> dict[str, Any]:
    """Compile every ``src/src/*.c`` (``jobs`` at a time, name order) and link a shared library:
    wall seconds, per-file seconds, sizes."""
    out.mkdir(parents=True, exist_ok=True)
    sources = sorted((src / "src").glob("*.c"))
    cc = shutil.which("gcc") or "cc"

    def compile_one(c: Path) -> tuple[str, float]:
        t0 = time.perf_counter()
        subprocess.run(
            [cc, *C_FLAGS, *flags, "-I", str(src / "include"), "-c", str(c), "-o", str(out / f"{c.stem}.o")],
            check=True,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        return c.stem, time.perf_counter() - t0

    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        per_file = dict(pool.map(compile_one, sources))
    objects = [out / f"{c.stem}.o" for c in sources]
    lib = out / "libsolvers.so"
    subprocess.run(
        [cc, "-shared", "-o", str(lib), *map(str, objects), "-lm"], check=True, capture_output=True, timeout=timeout
    )
    wall = time.perf_counter() - t0
    berkeley = subprocess.run(["size", str(lib)], check=True, capture_output=True, text=True).stdout.splitlines()[1]
    sections = subprocess.run(["size", "-A", str(lib)], check=True, capture_output=True, text=True).stdout
    text_section = next(int(ln.split()[1]) for ln in sections.splitlines() if ln.startswith(".text "))
    return {
        "wall_s": wall,
        "files_s": per_file,
        "text_bytes": int(berkeley.split()[0]),
        "text_section_bytes": text_section,
        "objects": [str(o) for o in objects],
    }


def exsce_harness(
    gen: Any, model: RobotModel, work: Path, objects: Sequence[str], flags: Sequence[str] = SPEED_FLAGS
) -> Path:
    """Compile the timing/check harness of the generated library (-O3 objects) for ``model``."""
    timed = timed_solvers(gen)
    calls = "\n".join(f"    case {k}: {C_CALLS[s][0].replace('@P@', gen.prefix)} break;" for k, s in enumerate(timed))
    checks = "\n".join(
        f'        {C_CHECK_BEFORE.get(s, "")}call({k}, i); fprintf(out, "{s} %d", i); {C_CALLS[s][1]} fprintf(out, "\\n");'
        for k, s in enumerate(timed)
    )
    subst = {
        "@HEADER@": gen.header_name,
        "@NQ@": str(model.nq),
        "@NV@": str(model.nv),
        "@NB@": str(len(model.bodies) - 1),
        "@NAMES@": ", ".join(f'"{s}"' for s in timed),
        "@CALLS@": calls,
        "@CHECKS@": checks,
        "@NCHECK@": str(NCHECK),
    }
    text = C_HARNESS_HEAD
    for k, v in subst.items():
        text = text.replace(k, v)
    (work / "scale_exsce.c").write_text(text)
    exe = work / "scale_exsce"
    cc = shutil.which("gcc") or "cc"
    subprocess.run(
        [
            cc,
            "-std=c99",
            *flags,
            "-I",
            str(work / "include"),
            str(work / "scale_exsce.c"),
            *objects,
            "-o",
            str(exe),
            "-lm",
        ],
        check=True,
        capture_output=True,
        text=True,
        timeout=600,
    )
    return exe


def _run(cmd: Sequence[str]) -> str:
    """Run a harness, return its stdout."""
    return subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=1800).stdout


def parse_times(stdout: str) -> dict[str, list[float]]:
    return {ln.split()[1]: [float(x) for x in ln.split()[2:]] for ln in stdout.splitlines() if ln.startswith("time ")}


def parse_checks(path: Path) -> dict[str, list[list[float]]]:
    out: dict[str, list[list[float]]] = {}
    for ln in path.read_text().splitlines():
        parts = ln.split()
        out.setdefault(parts[0], []).append([float(x) for x in parts[2:]])
    return out


def compare(
    ours: dict[str, list[list[float]]], ref: dict[str, list[list[float]]], solvers: Sequence[str] = SOLVERS
) -> dict[str, dict[str, float]]:
    """Per solver: max absolute difference and the same relative to max(1, max |reference|)."""
    out = {}
    for s in solvers:
        a, b = ours.get(s), ref.get(s)
        if not a or not b or len(a) != len(b) or any(len(x) != len(y) for x, y in zip(a, b, strict=True)):
            out[s] = {"max_abs": math.inf, "relative": math.inf}
            continue
        err = max(abs(x - y) for ra, rb in zip(a, b, strict=True) for x, y in zip(ra, rb, strict=True))
        scale = max(1.0, *(abs(y) for rb in b for y in rb))
        out[s] = {"max_abs": err, "relative": err / scale}
    return out


# -- one case ------------------------------------------------------------------------------------
def run_case(
    name: str,
    model: RobotModel,
    shape: str,
    args: argparse.Namespace,
    pin_exe: Path,
    work: Path,
    speed_flags: Sequence[str] = SPEED_FLAGS,
    build_o2: bool = True,
) -> dict[str, Any]:
    """Generation, builds, timing and checks of one model in one shape; ``speed_flags``: those of the
    timed library (``build_O3``), ``build_o2``: also time an ``-O2`` build."""
    joints = sum(1 for j in model.movable_joints() if j.type is not JointType.FLOATING)
    res: dict[str, Any] = {"model": name, "shape": shape, "joints": joints, "nq": model.nq, "nv": model.nv}
    res["floating"] = model.is_floating
    res["load_average_before"] = os.getloadavg()
    if shape == "unrolled" and joints > args.unrolled_up_to and not model.is_floating:
        res["error"] = f"skipped: unrolled above {args.unrolled_up_to} joints (minutes of build; --unrolled-up-to)"
        return res
    d = work / f"{name}-{shape}"
    d.mkdir(parents=True, exist_ok=True)
    try:
        gen, gen_s, note = generate(model, shape)
    except Exception as e:
        res["error"] = f"generation failed: {type(e).__name__}: {e}"
        return res
    res["generation_s"], res["note"], res["solver_shapes"] = gen_s, note, chosen_shapes(model, shape)
    timed = timed_solvers(gen)
    if "jacobian_support" in timed:
        res["solver_shapes"]["jacobian_support"] = res["solver_shapes"]["jacobian"]
    for rel, text in gen.files().items():
        if rel.startswith(("src/", "include/")):
            (d / rel).parent.mkdir(parents=True, exist_ok=True)
            (d / rel).write_text(text)
    try:
        if build_o2:
            res["build_O2"] = build_library(d, d / "O2", BUILD_FLAGS, args.jobs, args.build_timeout)
        res["build_O3"] = build_library(d, d / "O3", speed_flags, args.jobs, args.build_timeout)
        exe = exsce_harness(gen, model, d, res["build_O3"]["objects"], speed_flags)
    except subprocess.TimeoutExpired as e:
        res["error"] = f"build timed out after {e.timeout:.0f} s ({Path(str(e.cmd[-1])).name})"
        return res
    except subprocess.CalledProcessError as e:
        res["error"] = f"build failed: {(e.stderr or '').strip().splitlines()[:3]}"
        return res
    (d / "model.txt").write_text(pinocchio_table(model))
    (d / "inputs.txt").write_text(inputs_text(model, args.inputs))
    ours: dict[str, list[float]] = {s: [] for s in timed}
    theirs: dict[str, list[float]] = {s: [] for s in timed}
    runs = [
        ([str(exe), str(d / "inputs.txt")], d / "check-exsce.txt", ours),
        ([str(pin_exe), str(d / "model.txt"), str(d / "inputs.txt")], d / "check-pin.txt", theirs),
    ]
    for cmd, check, _ in runs:  # the outputs to cross-check, no timing
        _run([*cmd, str(check), "0", "0", "none"])
    # interleaved: per repetition and solver, one exsce and one Pinocchio process, alternating order
    for rep in range(args.reps):
        for k, solver in enumerate(timed):
            for cmd, _, sink in runs if (rep + k) % 2 == 0 else runs[::-1]:
                out = _run([*cmd, "-", str(args.rounds), str(args.round_ms * 1e6), solver])
                sink[solver] += parse_times(out)[solver]
    res["exsce_ns"] = {s: {"min": min(v), "median": statistics.median(v)} for s, v in ours.items() if v}
    res["pinocchio_ns"] = {s: {"min": min(v), "median": statistics.median(v)} for s, v in theirs.items() if v}
    res["ratio"] = {s: res["exsce_ns"][s]["min"] / res["pinocchio_ns"][s]["min"] for s in timed}
    res["check"] = compare(parse_checks(d / "check-exsce.txt"), parse_checks(d / "check-pin.txt"), timed)
    return res


# -- report --------------------------------------------------------------------------------------
def _mark(ok: bool) -> str:
    return "✓" if ok else "✗"


def ratio_target(res: dict[str, Any], solver: str) -> float:
    return (
        RNE_TARGET if solver == "rne" and res["joints"] <= RNE_TARGET_JOINTS and not res["floating"] else RATIO_TARGET
    )


def table(results: Sequence[dict[str, Any]]) -> str:
    """The markdown table: ratios marked against issue 14's targets."""
    head = ["model", "shape", "gen s", "build s (-O2)", "build s (-O3)", "text KB", *SOLVERS, "max rel. err"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in results:
        label = f"{r['model']} ({r['joints']} j{', floating' if r['floating'] else ''})"
        if "error" in r:
            error = r["error"] if len(r["error"]) <= 120 else r["error"][:117] + "..."
            lines.append(f"| {label} | {r['shape']} | {error} |" + " |" * (len(head) - 3))
            continue
        at_target = r["joints"] >= TARGET_JOINTS
        gen = f"{r['generation_s']:.2f}" + (f" {_mark(r['generation_s'] <= GEN_TARGET_S)}" if at_target else "")
        b2 = r["build_O2"]["wall_s"]
        build = f"{b2:.1f}" + (f" {_mark(b2 <= BUILD_TARGET_S)}" if at_target else "")
        text = r["build_O3"]["text_bytes"]
        size = f"{text / 1000:.0f}" + (f" {_mark(text <= TEXT_TARGET_BYTES)}" if at_target else "")
        ratios = [f"{r['ratio'][s]:.2f} {_mark(r['ratio'][s] <= ratio_target(r, s))}" for s in SOLVERS]
        err = max(c["relative"] for c in r["check"].values())
        shape = r["shape"] + (" (unrolled: no shape option)" if r.get("note") else "")
        compact = [s for s in SOLVERS if r["solver_shapes"].get(s) == "compact"]
        if r["shape"] == "auto" and not r.get("note"):
            shape += f" (compact: {', '.join(compact)})" if compact else " (all unrolled)"
        lines.append(
            f"| {label} | {shape} | {gen} | {build} | {r['build_O3']['wall_s']:.1f} | {size} | "
            + " | ".join(ratios)
            + f" | {err:.1e} {_mark(err <= CHECK_TOLERANCE)} |"
        )
    return "\n".join(lines)


def ns_table(results: Sequence[dict[str, Any]]) -> str:
    """exsce / Pinocchio ns per call (min of the repetitions)."""
    lines = ["| model | shape | " + " | ".join(SOLVERS) + " |", "|" + "---|" * (len(SOLVERS) + 2)]
    for r in results:
        if "error" in r:
            continue
        cells = [f"{r['exsce_ns'][s]['min']:.0f} / {r['pinocchio_ns'][s]['min']:.0f}" for s in SOLVERS]
        lines.append(f"| {r['model']} | {r['shape']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def growth(results: Sequence[dict[str, Any]]) -> list[str]:
    """Per shape, how build time and text grow from one chain to the next larger one of the run
    (linear: x2 per doubling of the joints)."""
    lines = []
    for shape in dict.fromkeys(r["shape"] for r in results):
        chains = sorted(
            (r for r in results if r["shape"] == shape and r["model"].startswith("chain") and "error" not in r),
            key=lambda r: r["joints"],
        )
        steps = []
        for a, b in itertools.pairwise(chains):
            build = b["build_O2"]["wall_s"] / a["build_O2"]["wall_s"]
            text = b["build_O3"]["text_bytes"] / a["build_O3"]["text_bytes"]
            steps.append(
                f"{a['joints']}->{b['joints']} joints (x{b['joints'] / a['joints']:.1f}): build x{build:.1f}, text x{text:.1f}"
            )
        if steps:
            lines.append(f"growth, {shape}: " + "; ".join(steps))
    return lines


def check_table(results: Sequence[dict[str, Any]]) -> str:
    """Max absolute difference to Pinocchio per solver (first inputs)."""
    lines = ["| model | shape | " + " | ".join(SOLVERS) + " |", "|" + "---|" * (len(SOLVERS) + 2)]
    for r in results:
        if "error" not in r:
            cells = [f"{r['check'][s]['max_abs']:.1e}" for s in SOLVERS]
            lines.append(f"| {r['model']} | {r['shape']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def machine() -> dict[str, Any]:
    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError, StopIteration):
        cpu = next(
            ln.split(":", 1)[1].strip()
            for ln in Path("/proc/cpuinfo").read_text().splitlines()
            if ln.startswith("model name")
        )
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "system": f"{platform.system()} {platform.release()}",
        "python": platform.python_version(),
        "gcc": _version(["gcc", "--version"]),
        "load_average": os.getloadavg(),
    }


def add_measurement_args(ap: argparse.ArgumentParser, defaults: tuple[str, str, str], unrolled_up_to: int) -> None:
    """The options of :func:`run_case` and of the harnesses; ``defaults``: how the help names the
    defaults of --rounds, --round-ms and --reps (each script fills them in after parsing)."""
    rounds, round_ms, reps = defaults
    ap.add_argument("--rounds", type=int, help=f"timed rounds per solver and process (default {rounds})")
    ap.add_argument("--round-ms", type=float, help=f"minimum duration of a round in ms (default {round_ms})")
    ap.add_argument("--reps", type=int, help=f"interleaved repetitions of the two processes (default {reps})")
    ap.add_argument("--inputs", type=int, default=64, help="random inputs the harnesses cycle over (a power of two)")
    ap.add_argument(
        "--unrolled-up-to",
        type=int,
        default=unrolled_up_to,
        help="skip the explicit unrolled shape above this many joints",
    )
    ap.add_argument("--jobs", type=int, default=2, help="parallel compiles of the library build")
    ap.add_argument("--build-timeout", type=float, default=1800.0, help="seconds per compile before giving up")
    ap.add_argument("--work", type=Path, help="build folder (default: a new temporary one, kept)")
    ap.add_argument("--cache", type=Path, help="folder of the compiled Pinocchio harness")
    ap.add_argument("--eigen", type=Path, help="folder containing Eigen/ (default: from the cmeel-eigen wheel)")


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--models", default=",".join(SUITE), help="comma-separated: chainN, treeN, ftreeN (floating), humanoid"
    )
    ap.add_argument("--shapes", "--shape", default="auto", help="comma-separated: auto, unrolled, compact")
    ap.add_argument("--quick", action="store_true", help="fewer, shorter rounds (3 x 2 ms, 2 repetitions)")
    add_measurement_args(ap, ("15", "2", "5"), 30)
    ap.add_argument("--json", type=Path, help="raw numbers (default: <work>/scale_bench.json)")
    args = ap.parse_args(argv)
    quick = {"rounds": 3, "round_ms": 2.0, "reps": 2}
    full = {"rounds": 15, "round_ms": 2.0, "reps": 5}
    for k, v in (quick if args.quick else full).items():
        if getattr(args, k) is None:
            setattr(args, k, v)
    if args.inputs < 1 or args.inputs & (args.inputs - 1):
        ap.error("--inputs must be a power of two")
    if args.cache is None:
        args.cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "exsce" / "scale-bench"
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    names = [m for m in args.models.split(",") if m]
    shapes = [s for s in args.shapes.split(",") if s]
    if not names or not shapes:
        raise SystemExit("scale_bench: no model or no shape to run")
    for s in shapes:
        if s not in ("auto", "unrolled", "compact"):
            raise SystemExit(f"scale_bench: unknown shape {s!r} (auto, unrolled, compact)")
    models = {n: build_model(n) for n in names}
    work = args.work or Path(tempfile.mkdtemp(prefix="exsce-scale-"))
    work.mkdir(parents=True, exist_ok=True)
    pin_exe, pin_compile_s = pinocchio_harness(args.cache, args.eigen)
    generate(random_chain(2), "auto")  # imports and template loading, not counted below
    results = []
    for name, model in models.items():
        for shape in shapes:
            print(f"{name} / {shape} ...", file=sys.stderr, flush=True)
            results.append(run_case(name, model, shape, args, pin_exe, work))
            r = results[-1]
            print(f"  {r.get('error') or 'done'}", file=sys.stderr, flush=True)
    info = machine()
    loads = [r["load_average_before"][0] for r in results]
    info["load_average_1min_before_cases"] = [min(loads), max(loads)] if loads else []
    report = {
        "machine": info,
        "protocol": {
            "rounds": args.rounds,
            "round_ms": args.round_ms,
            "reps": args.reps,
            "inputs": args.inputs,
            "jobs": args.jobs,
            "figure": "min over all rounds of all interleaved repetitions (median also given)",
            "build_flags": [*C_FLAGS, *BUILD_FLAGS],
            "speed_flags": [*C_FLAGS, *SPEED_FLAGS],
            "pinocchio_harness_compile_s": pin_compile_s,
        },
        "results": results,
    }
    out = args.json or work / "scale_bench.json"
    out.write_text(json.dumps(report, indent=1, default=str) + "\n")
    print(
        f"machine: {info['cpu']}, {info['cores']} cores, {info['system']}, python {info['python']}, {info['gcc']}; "
        f"1-min load average before the cases {min(loads):.2f}-{max(loads):.2f}, at the end "
        f"{', '.join(f'{x:.2f}' for x in info['load_average'])}"
    )
    print(
        f"ratios: exsce / Pinocchio C++ ns per call, min of {args.reps} interleaved repetitions x {args.rounds} rounds "
        f"(>= {args.round_ms:g} ms each), {args.inputs} cycled inputs; targets: <= {RATIO_TARGET} every solver, "
        f"RNE <= {RNE_TARGET} up to {RNE_TARGET_JOINTS} joints; at {TARGET_JOINTS} joints build (-O2) <= "
        f"{BUILD_TARGET_S:g} s, text <= {TEXT_TARGET_BYTES / 1e6:g} MB, generation <= {GEN_TARGET_S:g} s; "
        f"max rel. err: every solver vs Pinocchio on {NCHECK} inputs (<= {CHECK_TOLERANCE:g})\n"
    )
    print(table(results))
    for line in growth(results):
        print(line)
    print("\nns per call, exsce / Pinocchio (min):\n")
    print(ns_table(results))
    print(f"\nmax absolute difference to Pinocchio on the first {NCHECK} inputs:\n")
    print(check_table(results))
    print(f"\nraw numbers: {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
