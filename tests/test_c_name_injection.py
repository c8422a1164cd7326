"""No text from a model file becomes C code: comment closers, newlines, backslashes, trigraphs, '#'.

Every name field of a URDF (robot, links, joints) and of a JSON-LD model (every node's IRI, through
its percent-decoded local name, the namespace, the chain's label) carries ``*/ int injected; /*``, a
newline and ``#define injected2 1``, a backslash line splice, the ``??/`` trigraph (a backslash where
trigraphs are on) and a quote. Every target that can take the model is generated, every C file
compiles with ``-Werror`` (gcc, ``-trigraphs`` on), and neither ``injected`` nor ``injected2`` is a
token of the comment-free text (gcc's own preprocessor strips the comments) or an identifier of the
solvers' pycparser AST (sim's: a superset of print's): the text stayed inside comments and identifiers.
"""

from __future__ import annotations

import json
import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path
from urllib.parse import quote

import mujoco
import pytest
from pycparser import c_ast, c_parser

from exsce.cli import main

from codegen_support import CFLAGS

HOSTILE = '*/ int injected; /*\n#define injected2 1\n\\\n??/\n# "q\\'
BASE_MODEL = Path(__file__).parent / "data" / "broken" / "base_valid.json"
INJECTED = re.compile(r"\binjected2?\b")


def hostile_urdf(path: Path, dof: int) -> Path:
    """A serial chain of ``dof`` revolute joints; every name ends in HOSTILE (ET escapes it as XML)."""
    robot = ET.Element("robot", name=f"r{HOSTILE}")
    links = [f"l{k}{HOSTILE}" for k in range(dof + 1)]
    for k, name in enumerate(links):
        link = ET.SubElement(robot, "link", name=name)
        if k:
            inertial = ET.SubElement(link, "inertial")
            ET.SubElement(inertial, "origin", xyz="0 0 0.05")
            ET.SubElement(inertial, "mass", value="1.0")
            ET.SubElement(inertial, "inertia", ixx="0.01", ixy="0", ixz="0", iyy="0.01", iyz="0", izz="0.005")
    for k in range(dof):
        joint = ET.SubElement(robot, "joint", name=f"j{k}{HOSTILE}", type="revolute")
        ET.SubElement(joint, "parent", link=links[k])
        ET.SubElement(joint, "child", link=links[k + 1])
        ET.SubElement(joint, "origin", xyz="0 0 0.1", rpy=f"{1.5707963267948966 * (k % 2)} 0 0")
        ET.SubElement(joint, "axis", xyz="0 0 1")
        ET.SubElement(joint, "limit", lower="-2", upper="2", velocity="1.5", effort="30")
    ET.ElementTree(robot).write(path, encoding="unicode", xml_declaration=True)
    assert HOSTILE in ET.parse(path).getroot().get("name", "")  # the file carries it unchanged
    return path


def hostile_jsonld(path: Path) -> Path:
    """The test chain of tests/data/broken with HOSTILE in every IRI's local name and in its label."""
    encoded = quote(HOSTILE, safe="")

    def sub(o: object) -> object:
        if isinstance(o, str):
            return o + encoded if o.startswith("rob:") else o
        if isinstance(o, list):
            return [sub(x) for x in o]
        if isinstance(o, dict):
            return {k: (HOSTILE if k == "label" else sub(v)) for k, v in o.items()}
        return o

    doc = sub(json.loads(BASE_MODEL.read_text()))
    assert isinstance(doc, dict)
    doc["@context"][-1]["rob"] = "https://example.org/*/int%20injected;/*/"
    path.write_text(json.dumps(doc, indent=1))
    return path


def _strip_comments(files: list[Path], include: list[str]) -> str:
    """The files' text without comments, directives kept (gcc's preprocessor, no expansion)."""
    r = subprocess.run(
        ["gcc", "-fpreprocessed", "-dD", "-E", "-trigraphs", *include, *map(str, files)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    return r.stdout


class _Names(c_ast.NodeVisitor):
    def __init__(self) -> None:
        self.names: set[str] = set()

    def visit_ID(self, node: c_ast.ID) -> None:
        self.names.add(node.name)

    def visit_Decl(self, node: c_ast.Decl) -> None:
        if node.name:
            self.names.add(node.name)
        self.generic_visit(node)


# one stand-in for every standard header: the typedef names pycparser must know (it checks no semantics)
FAKE_LIBC = """#ifndef FAKE_LIBC
#define FAKE_LIBC
typedef unsigned long size_t;
typedef struct FILE FILE;
typedef long ssize_t;
typedef long off_t;
typedef unsigned int mode_t;
#endif
"""
STD_HEADERS = (
    *("stddef.h", "stdio.h", "stdlib.h", "string.h", "math.h", "float.h"),
    *("fcntl.h", "unistd.h", "sys/stat.h"),  # the trajectory file is opened as a regular file only
)


def _solver_identifiers(out: Path, include: list[str], fake: Path) -> set[str]:
    """Every identifier of the generated solvers and trajectory code (src/*.c), parsed by pycparser."""
    fake.mkdir(exist_ok=True)
    for h in STD_HEADERS:
        (fake / h).parent.mkdir(exist_ok=True)
        (fake / h).write_text(FAKE_LIBC)
    parser, names = c_parser.CParser(), _Names()
    for src in sorted((out / "src").glob("*.c")):
        r = subprocess.run(
            ["gcc", "-E", "-P", "-nostdinc", "-trigraphs", *include, "-I", str(fake), str(src)],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0, r.stderr
        names.visit(parser.parse(r.stdout, filename=str(src)))
    return names.names


def check_generated(out: Path, parse: bool) -> None:
    """Compiles with -Werror, no injected token outside comments; ``parse``: nor in the solvers' AST."""
    sources = sorted(out.rglob("*.c"))
    headers = sorted(out.rglob("*.h"))
    assert sources and headers
    include = [f"-I{d}" for d in sorted({str(h.parent) for h in headers})]
    include += ["-isystem", str(Path(mujoco.__file__).parent / "include"), '-DEXSCE_MJCF_DEFAULT="world.xml"']
    r = subprocess.run(
        ["gcc", *CFLAGS, "-trigraphs", "-fsyntax-only", *include, *map(str, sources)], capture_output=True, text=True
    )
    assert r.returncode == 0 and not r.stderr, r.stderr
    code = _strip_comments([*sources, *headers], include)  # with line markers: '# N "file"'
    hit = INJECTED.search(code)
    assert hit is None, code[max(0, hit.start() - 300) : hit.end() + 100]
    if parse:
        identifiers = _solver_identifiers(out, include, out.parent / "fake-libc")
        assert identifiers and not {"injected", "injected2"} & identifiers


# a log path with what C can hold verbatim (sim and mujoco write it into main.c)
ODD_LOG = ["--log", "logs/#1 it's a (log) *.csv"]
EXTRA = {"print": [], "sim": ODD_LOG, "kinova_gen3": [], "mujoco": ODD_LOG}


@pytest.mark.parametrize("target", ["print", "sim", "kinova_gen3", "mujoco"])
def test_hostile_urdf_names_stay_out_of_the_c_code(tmp_path: Path, target: str) -> None:
    urdf = hostile_urdf(tmp_path / "hostile.urdf", 7 if target == "kinova_gen3" else 2)
    assert main(["--target", target, "--urdf", str(urdf), "-o", str(tmp_path / "out"), *EXTRA[target]]) == 0
    check_generated(tmp_path / "out", parse=target == "sim")  # sim's solvers: print's and more


@pytest.mark.parametrize("target", ["print", "sim"])
def test_hostile_jsonld_names_stay_out_of_the_c_code(tmp_path: Path, target: str) -> None:
    model = hostile_jsonld(tmp_path / "hostile.json")
    assert main(["--target", target, str(model), "-o", str(tmp_path / "out"), *EXTRA[target]]) == 0
    check_generated(tmp_path / "out", parse=target == "sim")


@pytest.mark.parametrize(
    "path",
    ["x*/ int injected; /*", "x/* y", "a??/", "a%n%s", 'a"b', "a\\b", "a\nb", "a\x01b", ""],
)
@pytest.mark.parametrize("target", ["sim", "mujoco"])
def test_a_log_path_c_cannot_hold_verbatim_is_refused(tmp_path: Path, capsys, target: str, path: str) -> None:
    out, urdf = tmp_path / "out", hostile_urdf(tmp_path / "r.urdf", 2)
    assert main(["--target", target, "--urdf", str(urdf), "-o", str(out), "--log", path]) == 2
    err = capsys.readouterr().err
    assert f"{target}: bad log path {path!r}" in err and "Traceback" not in err
    assert not out.exists()
