"""Checks of exsce's Gazebo SDF before it is written: against the SDFormat 1.7 specification that exsce
ships, and by libsdformat's own check where the library is installed (:func:`check_sdf`).

* :func:`libsdformat_errors`: libsdformat's ``cmdCheck`` (what ``gz sdf -k`` runs: ``sdf::Root::Load``, the
  frame-graph and name checks) through :mod:`ctypes`, in a child process (it prints to the process's
  streams; a crash there is not exsce's), the files laid out in a temporary folder so that ``model://``
  URIs resolve through ``SDF_PATH``. None when no libsdformat 9 … 14 library with ``cmdCheck`` is found
  (Debian/Ubuntu ``libsdformat*``, conda's ``libsdformat``).
* :func:`spec_errors`: the document against the SDFormat 1.7 spec files as libsdformat reads them
  (``sdformat-1.7.json``, compiled from the spec's ``*.sdf`` files by :func:`compile_spec`, their
  descriptions left out): every element and attribute declared, required attributes given, at most one of
  a ``required="0"/"1"`` element, values of the declared type, required elements without a usable default
  given, sibling names unique (plugins excepted: their name is a class name). A ``<element
  copy_data="true">`` child (``<plugin>``) takes any child elements as they are: libsdformat copies them
  unread. ``model://`` references are not followed.

``python -m exsce.env.outputs.sdf_check SPEC_FOLDER`` rewrites the shipped spec from a folder of 1.7
spec files (e.g. Debian ``sdformat-sdf``'s ``/usr/share/sdformat12/1.7``).
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from exsce.errors import UsageError
from exsce.output import name_problem

#: The shipped, compiled SDFormat 1.7 specification (package data).
SPEC_FILE = "sdformat-1.7.json"
NUMBERS = {"double", "float", "int", "unsigned int", "time"}
VECTORS = {"vector3": 3, "vector2d": 2, "pose": 6, "color": 4}
#: libsdformat major versions whose library exports the C function ``cmdCheck``, newest first.
LIBSDFORMAT_VERSIONS = (14, 13, 12, 11, 10, 9)
#: How :func:`check_sdf` names the spec check.
SPEC_CHECKER = "the SDFormat 1.7 spec"
#: Exit status of the child process when it finds no usable libsdformat.
_NO_LIBRARY = 3
_CHILD = """
import ctypes, ctypes.util, sys
def load(name):
    try:
        return ctypes.CDLL(name).cmdCheck
    except (OSError, AttributeError):
        return None
versions = sys.argv[2].split(",")
# the Debian/Ubuntu sonames first (no search), then the linker's search
tries = [(v, lambda v=v: f"libsdformat{v}.so.{v}") for v in versions]
tries += [(v, lambda v=v: ctypes.util.find_library("sdformat" + v)) for v in versions]
for v, name in tries:
    found = name()
    check = load(found) if found else None
    if check is not None:
        print("libsdformat " + v, flush=True)
        check.argtypes, check.restype = [ctypes.c_char_p], ctypes.c_int
        sys.exit(0 if check(sys.argv[1].encode()) == 0 else 1)
sys.exit(int(sys.argv[3]))  # none found
"""
_ANSI = re.compile(r"\x1b\[[0-9;]*m")


def compile_spec(folder: Path) -> dict[str, Any]:
    """The spec files ``folder/*.sdf`` as the JSON that :func:`spec_errors` reads (descriptions dropped)."""

    def element(e: ET.Element) -> dict[str, Any]:
        out: dict[str, Any] = {k: e.get(k) for k in ("name", "type", "required") if e.get(k) is not None}
        if e.get("default") == "__default__":
            out["default"] = "__default__"
        attrs = {a.get("name", ""): a.get("required", "0") for a in e.findall("attribute")}
        if attrs:
            out["attributes"] = attrs
        children: list[dict[str, Any]] = []
        for c in e:
            if c.tag == "include":
                inc = {"include": c.get("filename", "")}
                if c.get("required") is not None:
                    inc["required"] = c.get("required", "")
                children.append(inc)
            elif c.tag == "element" and c.get("copy_data") == "true":
                out["copy_data"] = True
            elif c.tag == "element" and c.get("ref"):
                children.append(
                    {"name": c.get("name", ""), "ref": c.get("ref", ""), "required": c.get("required", "0")}
                )
            elif c.tag == "element":
                children.append(element(c))
        if children:
            out["children"] = children
        return out

    files = {p.name: element(ET.parse(p).getroot()) for p in sorted(folder.glob("*.sdf"))}
    return {
        "about": "SDFormat 1.7 specification files (sdformat, Apache-2.0, Open Source Robotics Foundation), "
        "compiled by exsce.env.outputs.sdf_check.compile_spec: elements, attributes, types, required, defaults",
        "files": files,
    }


def spec_text(spec: dict[str, Any]) -> str:
    """The shipped file's text of a compiled spec (deterministic)."""
    return json.dumps(spec, sort_keys=True, indent=0) + "\n"


@cache
def shipped_spec() -> dict[str, Any]:
    """The shipped compiled spec."""
    return json.loads(resources.files("exsce.env.outputs").joinpath(SPEC_FILE).read_text(encoding="utf-8"))


def _children(files: dict[str, Any], spec: dict[str, Any]) -> dict[str, tuple[str, dict[str, Any]]]:
    """Declared child elements of a spec element: name -> (required, spec), includes and refs resolved."""
    out = {}
    for c in spec.get("children", ()):
        if "include" in c:
            inc = files[c["include"]]
            out[inc["name"]] = (c.get("required", inc.get("required", "0")), inc)
        elif "ref" in c:
            out[c["name"]] = (c["required"], files[f"{c['ref']}.sdf"])
        else:
            out[c["name"]] = (c.get("required", "0"), c)
    return out


def _value_ok(kind: str | None, text: str) -> bool:
    words = text.split()
    try:
        if kind in NUMBERS:
            return len(words) == 1 and (
                float(words[0]) >= 0 if kind == "unsigned int" else math.isfinite(float(words[0]))
            )
        if kind in VECTORS:
            return len(words) == VECTORS[kind] and all(math.isfinite(float(w)) for w in words)
    except ValueError:
        return False
    return kind != "bool" or text.strip() in ("true", "false", "0", "1")


def spec_errors(el: ET.Element, spec: dict[str, Any] | None = None, path: str = "") -> list[str]:
    """The problems of the SDF element ``el`` (a whole ``<sdf>`` document by default) against the SDFormat
    1.7 spec (the shipped one unless given), one text per problem naming the element's path."""
    full = spec or shipped_spec()
    files = full["files"]
    return _errors(files, el, files["root.sdf"], path)


def _errors(files: dict[str, Any], el: ET.Element, spec: dict[str, Any], path: str) -> list[str]:
    path = f"{path}/{el.tag}" + (f"[{el.get('name')}]" if el.get("name") else "")
    attrs = spec.get("attributes", {})
    errors = [f"{path}: undeclared attribute '{a}'" for a in el.attrib if a not in attrs]
    errors += [f"{path}: missing attribute '{n}'" for n, r in attrs.items() if r == "1" and n not in el.attrib]
    if spec.get("type") and not _value_ok(spec.get("type"), el.text or ""):
        errors.append(f"{path}: '{el.text}' is not a {spec.get('type')}")
    declared = _children(files, spec)
    for name, (required, child) in declared.items():
        n = len(el.findall(name))
        if required in ("0", "1") and n > 1:
            errors.append(f"{path}: {n} <{name}> (at most one)")
        if required in ("1", "+") and n == 0 and child.get("default") == "__default__":
            errors.append(f"{path}: missing <{name}>")
    seen: set[str] = set()
    for c in el:
        if not isinstance(c.tag, str):  # a comment
            continue
        cname = c.get("name")
        if cname is not None and c.tag != "plugin" and c.tag in declared:
            if cname in seen:
                errors.append(f"{path}: two children named '{cname}' (sibling names must be unique)")
            seen.add(cname)
        if c.tag not in declared:
            if not spec.get("copy_data"):
                errors.append(f"{path}: undeclared element <{c.tag}>")
        else:
            errors += _errors(files, c, declared[c.tag][1], path)
    return errors


def libsdformat_errors(files: Mapping[str, str | bytes], document: str, models: str) -> tuple[str, list[str]] | None:
    """libsdformat's check of ``files[document]``, the ``files`` (relative path -> content) laid out in a
    temporary folder, ``model://`` resolved in its ``models`` folder: (which libsdformat, its error lines,
    with the folder's path left out), or None when no libsdformat is installed."""
    if not LIBSDFORMAT_VERSIONS:
        return None
    with tempfile.TemporaryDirectory(prefix="exsce-sdf-") as tmp:
        root = Path(tmp)
        for rel, data in files.items():
            problem = next((p for p in map(name_problem, rel.split("/")) if p), None)
            if problem:  # a name that would leave the folder, refused as exsce.output.write_tree does
                raise UsageError(f"refusing to write {rel!r}: {problem}")
            p = root / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            if isinstance(data, bytes):
                p.write_bytes(data)
            else:
                p.write_text(data, encoding="utf-8")
        env = {**os.environ, "SDF_PATH": str(root / models)}
        versions = ",".join(map(str, LIBSDFORMAT_VERSIONS))
        r = subprocess.run(
            [sys.executable, "-c", _CHILD, str(root / document), versions, str(_NO_LIBRARY)],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
            check=False,
        )
        if r.returncode == _NO_LIBRARY:
            return None
        which = (r.stdout.splitlines() or ["libsdformat"])[0]
        if r.returncode == 0:
            return which, []
        text = _ANSI.sub("", r.stderr).replace(f"{root}/", "").replace(str(root), ".")
        lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
        return which, lines or [f"{which} refused it (exit status {r.returncode}) without saying why"]


def check_sdf(
    files: Mapping[str, str | bytes], documents: list[str], models: str
) -> tuple[list[str], dict[str, list[str]]]:
    """Every SDF document of ``files`` named in ``documents`` against the shipped spec and, when it is
    installed, by libsdformat (it takes elements the spec does not declare, with a warning): (the checkers
    that ran, document -> its problems, each ``<checker>: <message>``; empty when all pass)."""
    problems: dict[str, list[str]] = {}
    checkers = [SPEC_CHECKER]
    for doc in documents:
        try:
            errors = [f"{SPEC_CHECKER}: {e}" for e in spec_errors(ET.fromstring(files[doc]))]
        except ET.ParseError as exc:
            errors = [f"{SPEC_CHECKER}: not XML: {exc}"]
        found = libsdformat_errors(files, doc, models)
        if found is not None:
            which, lib_errors = found
            checkers = [SPEC_CHECKER, which]
            errors += [f"{which}: {e}" for e in lib_errors]
        if errors:
            problems[doc] = errors
    return checkers, problems


def main(argv: list[str] | None = None) -> int:
    """Rewrite the shipped spec from a folder of SDFormat 1.7 spec files."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1 or not (Path(args[0]) / "root.sdf").is_file():
        print("usage: python -m exsce.env.outputs.sdf_check SPEC_FOLDER (holding the 1.7 root.sdf)", file=sys.stderr)
        return 2
    target = Path(__file__).with_name(SPEC_FILE)
    target.write_text(spec_text(compile_spec(Path(args[0]))), encoding="utf-8")
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
