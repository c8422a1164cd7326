"""A corpus of broken robot models: each must fail cleanly from the command line.

Every case gives exit status 2, a message on standard error that names the offending
node (its IRI or compact IRI; for URDF ``joint 'x'`` / ``link 'x'``) and a key word of
the problem, no Python traceback, and no output file left behind.

The JSON-LD cases start from ``tests/data/broken/base_valid.json`` (3 bodies, 2 revolute
joints, written in the style of the embedded Kinova model) and apply one small, named
mutation each; the mutated document is written to ``tmp_path``. The URDF cases and the
JSON syntax error are small hand-written files in ``tests/data/broken/``.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from exsce.cli import main

DATA = Path(__file__).resolve().parent / "data" / "broken"
BASE = DATA / "base_valid.json"
NS = "https://example.org/exsce-tests/broken/"

Doc = dict[str, Any]


# -- helpers ----------------------------------------------------------------------------


def base_doc() -> Doc:
    """A fresh copy of the valid base model."""
    return json.loads(BASE.read_text(encoding="utf-8"))


def node(doc: Doc, compact_id: str) -> dict[str, Any]:
    """The node of ``doc``'s ``@graph`` whose ``@id`` is ``compact_id``."""
    for n in doc["@graph"]:
        if n.get("@id") == compact_id:
            return n
    raise KeyError(compact_id)


def remove(doc: Doc, compact_id: str) -> None:
    doc["@graph"].remove(node(doc, compact_id))


def add(doc: Doc, *nodes: dict[str, Any]) -> None:
    doc["@graph"].extend(nodes)


def frame_nodes(name: str) -> list[dict[str, Any]]:
    """The point, three vectors and frame that make up frame ``rob:<name>``."""
    out: list[dict[str, Any]] = [{"@id": f"rob:{name}-origin", "@type": ["3D", "Euclidean", "Point"]}]
    for a in "xyz":
        out.append(
            {
                "@id": f"rob:{name}-{a}",
                "@type": ["3D", "Euclidean", "Vector", "BoundVector", "UnitLength"],
                "start": f"rob:{name}-origin",
            }
        )
    out.append(
        {
            "@id": f"rob:{name}",
            "@type": ["3D", "Euclidean", "Frame", "Orthonormal", "RightHanded", "OriginVectorsXYZ"],
            "origin": f"rob:{name}-origin",
            "vector-x": f"rob:{name}-x",
            "vector-y": f"rob:{name}-y",
            "vector-z": f"rob:{name}-z",
        }
    )
    return out


def revolute_joint(name: str, proximal: str, distal: str) -> list[dict[str, Any]]:
    """A revolute joint ``rob:<name>`` about the common z axis of its two attachments."""
    return [
        {
            "@id": f"rob:{name}-common-axis",
            "@type": "LineCollinearity",
            "lines": [f"rob:{proximal}-z", f"rob:{distal}-z"],
        },
        {
            "@id": f"rob:{name}",
            "@type": ["Joint", "RevoluteJoint"],
            "between-attachments": [f"rob:{proximal}", f"rob:{distal}"],
            "common-axis": f"rob:{name}-common-axis",
        },
    ]


def run_cli(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> tuple[int, str, str]:
    """``exsce-gen argv…`` in-process: (exit status, stdout, stderr)."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse errors
        code = exc.code if isinstance(exc.code, int) else 2
    out, err = capsys.readouterr()
    return code, out, err


def run_subprocess(*argv: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """``exsce-gen argv…`` as a separate Python process."""
    return subprocess.run(
        [sys.executable, "-m", "exsce.cli", *map(str, argv)],
        capture_output=True,
        text=True,
        check=False,
        timeout=60,
        cwd=cwd,
    )


def names(err: str, local: str) -> bool:
    """Whether ``err`` names node ``rob:<local>`` by full or compact IRI."""
    return f"{NS}{local}" in err or f"rob:{local}" in err


def assert_clean_failure(code: int, out: str, err: str, node_name: str | None, *words: str) -> None:
    """Exit 2, the node and every key word in stderr, no traceback, nothing on stdout."""
    assert code == 2, (code, out, err)
    assert "Traceback" not in err, err
    assert err.strip(), "no message on stderr"
    if node_name is not None:
        assert names(err, node_name), f"node rob:{node_name} not named in:\n{err}"
    for word in words:
        assert word.lower() in err.lower(), f"{word!r} not in:\n{err}"
    assert "valid:" not in out and "wrote " not in out, out


# -- the JSON-LD mutations --------------------------------------------------------------


def unknown_context(doc: Doc) -> None:
    doc["@context"][0] = "https://example.org/no-such-context.json"


def undefined_key(doc: Doc) -> None:
    node(doc, "rob:link1")["colour"] = "red"


def undefined_prefix_in_value(doc: Doc) -> None:
    node(doc, "rob:j1")["between-attachments"] = ["nope:base-j1", "rob:link1-root"]


def relative_node_id(doc: Doc) -> None:
    node(doc, "rob:link2-root-origin")["@id"] = "link2-root-origin"
    node(doc, "rob:link2-root")["origin"] = "link2-root-origin"


def reflection(doc: Doc) -> None:
    node(doc, "rob:base-j1-placement-coord")["direction-cosine-z"] = [0.0, 0.0, -1.0]


def not_orthonormal(doc: Doc) -> None:
    node(doc, "rob:link1-j2-placement-coord")["direction-cosine-x"] = [1.0, 0.2, 0.0]


def revolute_without_axis(doc: Doc) -> None:
    del node(doc, "rob:j2")["common-axis"]
    remove(doc, "rob:j2-common-axis")


def one_attachment(doc: Doc) -> None:
    node(doc, "rob:j2")["between-attachments"] = ["rob:link1-j2"]


def dangling_attachment(doc: Doc) -> None:
    node(doc, "rob:j2")["between-attachments"] = ["rob:link1-j2", "rob:link3-root"]


def cycle_to_root(doc: Doc) -> None:
    add(doc, *revolute_joint("j3", "link2-root", "base-root"))


def duplicate_joint(doc: Doc) -> None:
    add(doc, *revolute_joint("j3", "base-j1", "link2-root"))


def set_inertia(**values: float) -> Callable[[Doc], None]:
    def mutate(doc: Doc) -> None:
        node(doc, "rob:link1-inertia-coord").update(values)

    return mutate


def second_root(doc: Doc) -> None:
    add(doc, *frame_nodes("island-root"))
    add(
        doc,
        {
            "@id": "rob:island",
            "@type": ["SimplicialComplex", "RigidBody"],
            "simplices": [f"rob:island-root{s}" for s in ("", "-origin", "-x", "-y", "-z")],
        },
    )


def seen_by_not_wrt(doc: Doc) -> None:
    node(doc, "rob:link1-j2-placement-coord")["as-seen-by"] = "rob:link1-j2"


def missing_pose_unit(doc: Doc) -> None:
    del node(doc, "rob:link1-j2-placement-coord")["unit"]


def two_pose_coordinates(doc: Doc) -> None:
    extra = copy.deepcopy(node(doc, "rob:link1-j2-placement-coord"))
    extra["@id"] = "rob:link1-j2-placement-coord-2"
    extra["z"] = 0.25
    add(doc, extra)


def lower_above_upper(doc: Doc) -> None:
    node(doc, "rob:j1-limits").update({"lower-position": 1.0, "upper-position": -1.0})


def negative_effort(doc: Doc) -> None:
    node(doc, "rob:j1-limits")["maximum-effort"] = -5.0


# (case id, mutation, node that the message must name, key words of the problem)
JSONLD_CASES: list[tuple[str, Callable[[Doc], None], str | None, tuple[str, ...]]] = [
    ("unknown-context", unknown_context, None, ("https://example.org/no-such-context.json",)),
    ("undefined-key", undefined_key, "link1", ("colour",)),
    ("undefined-prefix", undefined_prefix_in_value, "j1", ("nope", "prefix")),
    ("relative-id", relative_node_id, None, ("link2-root-origin", "relative")),
    ("reflection", reflection, "base-j1-placement-coord", ("reflection",)),
    ("not-orthonormal", not_orthonormal, "link1-j2-placement-coord", ("orthonormal",)),
    ("revolute-without-axis", revolute_without_axis, "j2", ("axis",)),
    ("one-attachment", one_attachment, "j2", ("attachment",)),
    ("dangling-attachment", dangling_attachment, "j2", ("frame", "between-attachments")),
    ("cycle-to-root", cycle_to_root, None, ("closed loop", "no body is a root")),
    ("duplicate-joint", duplicate_joint, "link2", ("j2", "j3")),
    ("negative-mass", set_inertia(mass=-1.0), "link1-inertia", ("mass", "negative")),
    ("triangle", set_inertia(ixx=0.1, iyy=0.1, izz=1.0), "link1-inertia", ("triangle",)),
    ("negative-definite", set_inertia(ixx=-0.01, iyy=-0.01, izz=-0.01), "link1-inertia", ("positive semi-definite",)),
    ("two-roots", second_root, None, ("root", "base", "island")),
    ("seen-by-not-wrt", seen_by_not_wrt, "link1-j2-placement-coord", ("with-respect-to",)),
    ("missing-pose-unit", missing_pose_unit, "link1-j2-placement-coord", ("unit",)),
    ("two-pose-coordinates", two_pose_coordinates, "link1-j2-placement", ("2 pose coordinates",)),
    ("lower-above-upper", lower_above_upper, "j1-limits", ("lower", "upper")),
    ("negative-effort", negative_effort, "j1-limits", ("maximum-effort", "negative")),
]


def write_case(tmp_path: Path, name: str, mutate: Callable[[Doc], None]) -> Path:
    doc = base_doc()
    mutate(doc)
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(doc, indent=2), encoding="utf-8")
    return path


# -- tests ------------------------------------------------------------------------------


def test_base_model_is_valid(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, "validate", BASE)
    assert code == 0, err
    assert "2 DoF, 3 bodies, 2 joints" in out
    assert err == ""


def test_base_urdf_is_valid(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, "validate", "--urdf", DATA / "urdf_valid.urdf")
    assert code == 0, err
    assert "2 DoF, 3 bodies, 2 joints" in out


def test_mutations_change_the_base() -> None:
    for case_id, mutate, _, _ in JSONLD_CASES:
        doc = base_doc()
        mutate(doc)
        assert doc != base_doc(), case_id


def test_json_syntax_error(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, "validate", DATA / "syntax_error.json")
    assert_clean_failure(code, out, err, None, "syntax_error.json:8:5:", "not valid JSON")


@pytest.mark.parametrize(
    ("mutate", "node_name", "words"), [c[1:] for c in JSONLD_CASES], ids=[c[0] for c in JSONLD_CASES]
)
def test_broken_jsonld(
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
    mutate: Callable[[Doc], None],
    node_name: str | None,
    words: tuple[str, ...],
) -> None:
    path = write_case(tmp_path, "model", mutate)
    code, out, err = run_cli(capsys, "validate", path)
    assert_clean_failure(code, out, err, node_name, "model.json", *words)
    # inspect --dot must not leave a drawing of a model it rejected
    dot = tmp_path / "tree.dot"
    code, out, err = run_cli(capsys, "inspect", path, "--dot", dot)
    assert code == 2, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.json"]


def test_cycle_names_a_joint_of_the_loop(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, err = run_cli(capsys, "validate", write_case(tmp_path, "model", cycle_to_root))
    assert_clean_failure(code, out, err, None, "closed loop")
    assert any(names(err, j) for j in ("j1", "j2", "j3")), err


def test_dangling_attachment_names_the_missing_frame(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, err = run_cli(capsys, "validate", write_case(tmp_path, "model", dangling_attachment))
    assert_clean_failure(code, out, err, "j2", "link3-root")


# (file, node the message must name, key words)
URDF_CASES = [
    ("urdf_syntax_error.urdf", None, ("not valid XML", "line 21")),
    ("urdf_unknown_parent.urdf", "joint 'j2'", ("ghost", "not defined")),
    ("urdf_floating.urdf", "joint 'j2'", ("floating joint must connect the root body", "link1")),
    ("urdf_two_parents.urdf", "link 'link2'", ("j2", "j3")),
    ("urdf_loop.urdf", "joint 'j1'", ("closed loop",)),
    ("urdf_zero_axis.urdf", "joint 'j2'", ("zero vector",)),
    ("urdf_negative_mass.urdf", "link2", ("mass", "negative")),
]


@pytest.mark.parametrize(("file", "node_name", "words"), URDF_CASES, ids=[c[0] for c in URDF_CASES])
def test_broken_urdf(
    capsys: pytest.CaptureFixture[str], file: str, node_name: str | None, words: tuple[str, ...]
) -> None:
    code, out, err = run_cli(capsys, "validate", "--urdf", DATA / file)
    assert_clean_failure(code, out, err, None, file, *words)
    if node_name is not None:
        assert node_name in err, err


@pytest.mark.parametrize(("file", "node_name", "words"), URDF_CASES, ids=[c[0] for c in URDF_CASES])
def test_broken_urdf_import(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, file: str, node_name: str | None, words: tuple[str, ...]
) -> None:
    output = tmp_path / "out.json"
    code, out, err = run_cli(capsys, "import-urdf", DATA / file, "-o", output)
    assert_clean_failure(code, out, err, None, file, *words)


@pytest.mark.parametrize("file", [c[0] for c in URDF_CASES])
def test_broken_urdf_import_writes_nothing(capsys: pytest.CaptureFixture[str], tmp_path: Path, file: str) -> None:
    output = tmp_path / "out.json"
    code, out, err = run_cli(capsys, "import-urdf", DATA / file, "-o", output)
    assert_clean_failure(code, out, err, None)
    assert list(tmp_path.iterdir()) == []


def test_urdf_negative_mass_names_the_link(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, "validate", "--urdf", DATA / "urdf_negative_mass.urdf")
    assert_clean_failure(code, out, err, None, "link 'link2'", "negative")


def test_model_without_bodies() -> None:
    proc = run_subprocess("validate", DATA / "no_bodies.json")
    assert_clean_failure(proc.returncode, proc.stdout, proc.stderr, None, "no_bodies.json")


def test_non_numeric_coordinate_has_no_traceback(tmp_path: Path) -> None:
    def string_z(doc: Doc) -> None:
        node(doc, "rob:link1-j2-placement-coord")["z"] = "abc"

    proc = run_subprocess("validate", write_case(tmp_path, "model", string_z))
    assert_clean_failure(proc.returncode, proc.stdout, proc.stderr, "link1-j2-placement-coord", "number")


# -- command line mistakes -------------------------------------------------------------


def test_missing_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, err = run_cli(capsys, "validate", tmp_path / "nothing.json")
    assert_clean_failure(code, out, err, None, "nothing.json", "no such file")


def test_missing_urdf_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, err = run_cli(capsys, "validate", "--urdf", tmp_path / "nothing.urdf")
    assert_clean_failure(code, out, err, None, "nothing.urdf", "no such file")


def test_directory_as_model(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, err = run_cli(capsys, "validate", tmp_path)
    assert_clean_failure(code, out, err, None, str(tmp_path), "directory")


@pytest.mark.parametrize("command", [["validate"], ["validate", "--urdf"], ["import-urdf"]], ids=" ".join)
def test_a_directory_gives_one_message_for_every_input_kind(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, command: list[str]
) -> None:
    code, out, err = run_cli(
        capsys, *command, tmp_path, *(["-o", tmp_path / "x.json"] if "import-urdf" in command else [])
    )
    assert_clean_failure(code, out, err, None, str(tmp_path))
    assert err.strip().endswith(f"{tmp_path}: is a directory, not a model file"), err


def test_a_urdf_given_as_json_ld_hints_at_urdf(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    renamed = tmp_path / "robot.txt"  # the hint comes from the content, not only from the suffix
    renamed.write_text((DATA / "urdf_valid.urdf").read_text(encoding="utf-8"), encoding="utf-8")
    for path in (DATA / "urdf_valid.urdf", renamed):
        code, out, err = run_cli(capsys, "validate", path)
        assert_clean_failure(code, out, err, None, path.name, "not valid JSON", "--urdf FILE")


def test_a_json_ld_file_given_as_urdf_hints_at_dropping_urdf(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, "validate", "--urdf", BASE)
    assert_clean_failure(code, out, err, None, "base_valid.json", "not valid XML", "without --urdf")


def test_unknown_option(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, "validate", "--colour", BASE)
    assert_clean_failure(code, out, err, None, "--colour", "unrecognized")


def test_import_urdf_over_a_directory(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, out, err = run_cli(capsys, "import-urdf", DATA / "urdf_valid.urdf", "-o", tmp_path)
    assert_clean_failure(code, out, err, None, "directory")
    assert list(tmp_path.iterdir()) == []


def test_broken_import_keeps_an_existing_output(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    output = tmp_path / "out.json"
    output.write_text("previous content", encoding="utf-8")
    code, out, err = run_cli(capsys, "import-urdf", DATA / "urdf_floating.urdf", "-o", output)
    assert_clean_failure(code, out, err, None, "floating")
    assert output.read_text(encoding="utf-8") == "previous content"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


# -- a few cases through a real process (no traceback on stderr) -----------------------


def test_subprocess_json_syntax_error() -> None:
    proc = run_subprocess("validate", DATA / "syntax_error.json")
    assert_clean_failure(proc.returncode, proc.stdout, proc.stderr, None, "syntax_error.json:8:5:", "not valid JSON")


def test_subprocess_reflection(tmp_path: Path) -> None:
    path = write_case(tmp_path, "model", reflection)
    proc = run_subprocess("validate", path)
    assert_clean_failure(proc.returncode, proc.stdout, proc.stderr, "base-j1-placement-coord", "reflection")


def test_subprocess_two_roots(tmp_path: Path) -> None:
    path = write_case(tmp_path, "model", second_root)
    proc = run_subprocess("inspect", path, "--json")
    assert_clean_failure(proc.returncode, proc.stdout, proc.stderr, None, "root", "island")
    assert proc.stdout == ""


def test_subprocess_import_broken_urdf(tmp_path: Path) -> None:
    output = tmp_path / "out.json"
    proc = run_subprocess("import-urdf", DATA / "urdf_two_parents.urdf", "-o", output)
    assert_clean_failure(proc.returncode, proc.stdout, proc.stderr, None, "link 'link2'")
    assert list(tmp_path.iterdir()) == []


def test_subprocess_unknown_option() -> None:
    proc = run_subprocess("validate", "--colour")
    assert_clean_failure(proc.returncode, proc.stdout, proc.stderr, None, "--colour")
