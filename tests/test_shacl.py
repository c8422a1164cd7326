"""Tests of exsce's SHACL shapes and of the runner in :mod:`exsce.model.shacl`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
import rdflib

from exsce.errors import Problem, Severity
from exsce.model.shacl import shacl_problems, shapes_graph

from conftest import reference

# rdflib's JSON-LD parser uses its own deprecated ConjunctiveGraph internally.
pytestmark = [
    pytest.mark.filterwarnings("ignore:ConjunctiveGraph is deprecated:DeprecationWarning"),
    pytest.mark.filterwarnings("ignore:Dataset.default_context is deprecated:DeprecationWarning"),
]

#: the reference models and the 2023 comp-rob2b contexts they are read with: shipped in
#: tests/data/reference (see its PROVENANCE.md), else ../shared/reference (conftest.reference)
CONTEXTS_2023 = ("comp-rob2b-models", "metamodels-2023-6d34a4f")
KINOVA = ("kindyngen-models", "robot-models", "kinova", "gen3", "7dof")
TUTORIAL = ("comp-rob2b-models", "modelling-tutorial", "models")
REMOTE = "https://comp-rob2b.github.io/metamodels/"

PREFIXES = """
@prefix rdf: <http://www.w3.org/1999/02/22-rdf-syntax-ns#> .
@prefix xsd: <http://www.w3.org/2001/XMLSchema#> .
@prefix geom: <https://comp-rob2b.github.io/metamodels/geometry/structural-entities#> .
@prefix geom-rel: <https://comp-rob2b.github.io/metamodels/geometry/spatial-relations#> .
@prefix geom-coord: <https://comp-rob2b.github.io/metamodels/geometry/coordinates#> .
@prefix kc: <https://comp-rob2b.github.io/metamodels/kinematic-chain/structural-entities#> .
@prefix kc-stat: <https://comp-rob2b.github.io/metamodels/kinematic-chain/state#> .
@prefix kc-ext: <https://w3id.org/exsce/metamodels/kinematic-chain-extension#> .
@prefix dyn: <https://comp-rob2b.github.io/metamodels/newtonian-rigid-body-dynamics/structural-entities#> .
@prefix dyn-coord: <https://comp-rob2b.github.io/metamodels/newtonian-rigid-body-dynamics/coordinates#> .
@prefix qudt: <http://qudt.org/schema/qudt/> .
@prefix unit: <http://qudt.org/vocab/unit/> .
@prefix ex: <http://example.org/robot#> .
"""

EX = "http://example.org/robot#"


# ---------------------------------------------------------------- helpers


def _inline(ctx: Any) -> Any:
    """Replace remote comp-rob2b context URLs by the 2023 snapshot's context objects."""
    if isinstance(ctx, list):
        return [_inline(c) for c in ctx]
    if isinstance(ctx, str) and ctx.startswith(REMOTE):
        doc = json.loads(reference(*CONTEXTS_2023, *ctx[len(REMOTE) :].split("/")).read_text(encoding="utf-8"))
        return doc["@context"]
    return ctx


def _load_reference(paths: list[Path]) -> tuple[rdflib.Dataset, dict[rdflib.term.Node, str]]:
    """Parse JSON-LD files into one Dataset, and map each subject to its file name."""
    dataset = rdflib.Dataset(default_union=True)
    origin: dict[rdflib.term.Node, str] = {}
    for path in paths:
        doc = json.loads(path.read_text(encoding="utf-8"))
        doc["@context"] = _inline(doc["@context"])
        single = rdflib.Dataset(default_union=True)
        single.parse(data=json.dumps(doc), format="json-ld", publicID=path.as_uri())
        for s, p, o, g in single.quads((None, None, None, None)):
            dataset.graph(g).add((s, p, o))
            origin.setdefault(s, path.name)
    return dataset, origin


def _turtle(text: str) -> rdflib.Graph:
    return rdflib.Graph().parse(data=PREFIXES + text, format="turtle")


def _problems(text: str) -> list[Problem]:
    return shacl_problems(_turtle(text), lambda node: "test.ttl")


def _errors(problems: list[Problem]) -> list[Problem]:
    return [p for p in problems if p.severity is Severity.ERROR]


def _assert_only(problems: list[Problem], node: str, *phrases: str) -> None:
    """Every error is about ``node``, and each phrase occurs in one of the messages."""
    errors = _errors(problems)
    assert errors, "expected a violation, got none"
    assert {p.node for p in errors} == {EX + node}, [p.render() for p in errors]
    for phrase in phrases:
        assert any(phrase in p.message for p in errors), (phrase, [p.message for p in errors])
    assert all(p.file == "test.ttl" for p in errors)


#: Two frames and the points and axes they need; joints in the tests attach to them.
FRAMES = """
ex:o1 a geom:Point .
ex:o2 a geom:Point .
ex:z1 a geom:BoundVector ; geom:start ex:o1 .
ex:z2 a geom:BoundVector ; geom:start ex:o2 .
ex:f1 a geom:Frame ; geom:origin ex:o1 ; geom:vector-z ex:z1 .
ex:f2 a geom:Frame ; geom:origin ex:o2 ; geom:vector-z ex:z2 .
ex:f3 a geom:Frame .
ex:axis a geom-rel:LineCollinearity ; geom-rel:lines ex:z1 , ex:z2 .
ex:pose a geom-rel:Pose ; geom-rel:of ex:f2 ; geom-rel:with-respect-to ex:f1 .
"""

VALID = (
    FRAMES
    + """
ex:link1 a geom:SimplicialComplex , geom:RigidBody ; geom:simplices ex:f1 , ex:o1 , ex:z1 .
ex:j1 a kc:Joint , kc:RevoluteJoint ;
    kc:between-attachments ex:f1 , ex:f2 ;
    kc:common-axis ex:axis ;
    kc:origin-offset ex:offset .
ex:offset a geom-rel:Position ; geom-rel:of ex:o2 ; geom-rel:with-respect-to ex:o1 .
ex:j2 a kc:Joint , kc-ext:PrismaticJoint ;
    kc:between-attachments ex:f2 , ex:f3 ;
    kc-ext:axis-direction ( 0 0 1 ) .
ex:j3 a kc:Joint , kc-ext:FixedJoint ; kc:between-attachments ex:f1 , ex:f3 .
ex:j4 a kc:Joint ; kc:between-attachments ex:f2 , ex:f3 .
ex:chain a kc:KinematicChain ; kc:joints ex:j1 , ex:j2 , ex:j3 .
ex:q1 a kc-stat:JointReference ; kc-stat:of-joint ex:j1 ; qudt:value 0 .
ex:limits a kc-ext:JointLimits ; kc-stat:of-joint ex:j1 ;
    kc-ext:lower-position -3.14 ; kc-ext:upper-position 3.14 ;
    kc-ext:maximum-velocity 1.5e0 ; kc-ext:maximum-effort 39 .
ex:pose-coord a geom-coord:PoseReference , geom-coord:PoseCoordinate ,
        geom-coord:DirectionCosineXYZ , geom-coord:VectorXYZ ;
    geom-coord:of-pose ex:pose ;
    geom-coord:as-seen-by ex:f1 ;
    qudt:unit unit:UNITLESS , unit:M ;
    geom-coord:direction-cosine-x ( 1.0 0 0 ) ;
    geom-coord:direction-cosine-y ( 0.0 1.0 0.0 ) ;
    geom-coord:direction-cosine-z ( "0"^^xsd:float 0.0 "1"^^xsd:double ) ;
    geom-coord:x 0.1 ; geom-coord:y 0 ; geom-coord:z 1.0e-3 .
ex:inertia a dyn:RigidBodyInertia ; dyn:of ex:link1 .
ex:inertia-coord a dyn-coord:RigidBodyInertiaCoordinate ;
    dyn-coord:of-inertia ex:inertia ;
    qudt:unit unit:KiloGM , unit:KiloGM-M2 ;
    dyn-coord:mass 1.5 ;
    dyn-coord:ixx 0.1 ; dyn-coord:iyy 0.1 ; dyn-coord:izz 0.2 ; dyn-coord:ixy 0 .
"""
)


# ---------------------------------------------------------------- the runner


def test_shapes_are_loaded_once_and_nonempty() -> None:
    assert shapes_graph() is shapes_graph()
    assert len(shapes_graph()) > 100


def test_valid_hand_written_model_has_no_problems() -> None:
    assert _problems(VALID) == []


def test_problems_are_sorted_and_name_the_file() -> None:
    text = FRAMES + "ex:j a kc:Joint . ex:k a kc:Joint ; kc:between-attachments ex:f1 ."
    files = {rdflib.URIRef(EX + "j"): "a.json", rdflib.URIRef(EX + "k"): "b.json"}
    problems = shacl_problems(_turtle(text), lambda node: files.get(node, "?"))
    assert problems == sorted(problems)
    assert [(p.file, p.node) for p in problems] == [("a.json", EX + "j"), ("b.json", EX + "k")]


def test_dataset_is_validated_as_one_union() -> None:
    """A reference from one named graph to a node typed in another one is fine."""
    dataset = rdflib.Dataset(default_union=True)
    dataset.graph(rdflib.URIRef(EX + "g1")).parse(data=PREFIXES + FRAMES, format="turtle")
    joint = "ex:j a kc:Joint ; kc:between-attachments ex:f1 , ex:f2 ."
    dataset.graph(rdflib.URIRef(EX + "g2")).parse(data=PREFIXES + joint, format="turtle")
    assert shacl_problems(dataset, lambda node: "") == []


# ---------------------------------------------------------------- broken models


def test_joint_with_one_attachment() -> None:
    text = FRAMES + "ex:j a kc:Joint ; kc:between-attachments ex:f1 ."
    _assert_only(_problems(text), "j", "exactly two attachment frames")


def test_joint_with_three_attachments() -> None:
    text = FRAMES + "ex:j a kc:Joint ; kc:between-attachments ex:f1 , ex:f2 , ex:f3 ."
    _assert_only(_problems(text), "j", "exactly two attachment frames")


def test_joint_attached_to_a_link() -> None:
    text = FRAMES + (
        "ex:link a geom:SimplicialComplex , geom:RigidBody ; geom:simplices ex:f1 .\n"
        "ex:j a kc:Joint ; kc:between-attachments ex:f1 , ex:link ."
    )
    _assert_only(_problems(text), "j", "must be a Frame")


def test_revolute_joint_without_axis() -> None:
    text = FRAMES + "ex:j a kc:Joint , kc:RevoluteJoint ; kc:between-attachments ex:f1 , ex:f2 ."
    _assert_only(_problems(text), "j", "must have an axis")


def test_prismatic_joint_without_axis() -> None:
    text = FRAMES + "ex:j a kc-ext:PrismaticJoint ; kc:between-attachments ex:f1 , ex:f2 ."
    _assert_only(_problems(text), "j", "must have an axis")


def test_revolute_joint_with_both_axis_forms_is_allowed() -> None:
    text = FRAMES + (
        "ex:j a kc:RevoluteJoint ; kc:between-attachments ex:f1 , ex:f2 ;"
        " kc:common-axis ex:axis ; kc-ext:axis-direction ( 0 0 1 ) ."
    )
    assert _problems(text) == []


def test_common_axis_must_be_a_line_collinearity() -> None:
    text = FRAMES + ("ex:j a kc:RevoluteJoint ; kc:between-attachments ex:f1 , ex:f2 ; kc:common-axis ex:z1 .")
    _assert_only(_problems(text), "j", "LineCollinearity")


def test_axis_direction_with_two_numbers() -> None:
    text = FRAMES + (
        "ex:j a kc-ext:PrismaticJoint ; kc:between-attachments ex:f1 , ex:f2 ; kc-ext:axis-direction ( 0 1 ) ."
    )
    _assert_only(_problems(text), "j", "exactly three numbers")


def test_axis_direction_zero_is_an_error_and_non_unit_a_warning() -> None:
    zero = FRAMES + (
        "ex:j a kc-ext:PrismaticJoint ; kc:between-attachments ex:f1 , ex:f2 ; kc-ext:axis-direction ( 0 0 0.0 ) ."
    )
    _assert_only(_problems(zero), "j", "zero vector")
    long = zero.replace("( 0 0 0.0 )", "( 0 0 2.0 )")
    problems = _problems(long)
    assert _errors(problems) == []
    assert [(p.node, p.severity) for p in problems] == [(EX + "j", Severity.WARNING)]
    assert "unit vector" in problems[0].message


def test_node_both_revolute_and_prismatic() -> None:
    text = FRAMES + (
        "ex:j a kc:Joint , kc:RevoluteJoint , kc-ext:PrismaticJoint ;"
        " kc:between-attachments ex:f1 , ex:f2 ; kc:common-axis ex:axis ."
    )
    _assert_only(_problems(text), "j", "both revolute")


def test_kinematic_chain_without_joints_and_with_a_non_joint() -> None:
    _assert_only(_problems("ex:c a kc:KinematicChain ."), "c", "at least one joint")
    text = FRAMES + "ex:c a kc:KinematicChain ; kc:joints ex:f1 ."
    _assert_only(_problems(text), "c", "must be a Joint")


def test_pose_coordinate_without_as_seen_by() -> None:
    text = FRAMES + (
        "ex:c a geom-coord:PoseReference , geom-coord:PoseCoordinate ; geom-coord:of-pose ex:pose ; qudt:unit unit:M ."
    )
    _assert_only(_problems(text), "c", "as-seen-by")


def test_pose_coordinate_without_unit() -> None:
    text = FRAMES + (
        "ex:c a geom-coord:PoseReference , geom-coord:PoseCoordinate ;"
        " geom-coord:of-pose ex:pose ; geom-coord:as-seen-by ex:f1 ."
    )
    _assert_only(_problems(text), "c", "unit")


def test_pose_reference_to_a_position() -> None:
    text = FRAMES + (
        "ex:p a geom-rel:Position ; geom-rel:of ex:o2 ; geom-rel:with-respect-to ex:o1 .\n"
        "ex:c a geom-coord:PoseReference ; geom-coord:of-pose ex:p ."
    )
    _assert_only(_problems(text), "c", "of-pose")


def test_pose_without_reference_frame() -> None:
    text = FRAMES + "ex:p a geom-rel:Pose ; geom-rel:of ex:f1 ."
    _assert_only(_problems(text), "p", "with-respect-to")


@pytest.mark.parametrize(
    "column",
    ["( 1.0 0.0 )", "( 1.0 0.0 0.0 0.0 )", "1.0", "( )", '( 1.0 "zero" 0.0 )'],
)
def test_direction_cosines_not_three_numbers(column: str) -> None:
    text = (
        FRAMES
        + f"""
ex:c a geom-coord:DirectionCosineXYZ ;
    geom-coord:direction-cosine-x {column} ;
    geom-coord:direction-cosine-y ( 0.0 1.0 0.0 ) ;
    geom-coord:direction-cosine-z ( 0.0 0.0 1.0 ) .
"""
    )
    problems = _problems(text)
    _assert_only(problems, "c", "exactly three numbers")
    assert all("direction-cosine-x" in p.message for p in _errors(problems))


def test_direction_cosines_missing_column() -> None:
    text = """
ex:c a geom-coord:DirectionCosineXYZ ;
    geom-coord:direction-cosine-x ( 1.0 0.0 0.0 ) ;
    geom-coord:direction-cosine-y ( 0.0 1.0 0.0 ) .
"""
    _assert_only(_problems(text), "c", "direction-cosine-z")


def test_non_numeric_x() -> None:
    text = 'ex:v a geom-coord:VectorXYZ ; geom-coord:x "one" ; geom-coord:y 0.0 ; geom-coord:z 0 .'
    problems = _problems(text)
    _assert_only(problems, "v", "x component", "must be a number")
    assert len(_errors(problems)) == 1
    assert "Found: one" in problems[0].message


def test_ill_typed_number_is_not_a_number() -> None:
    text = 'ex:v a geom-coord:VectorXYZ ; geom-coord:x "abc"^^xsd:double ; geom-coord:y 0.0 ; geom-coord:z 0 .'
    _assert_only(_problems(text), "v", "must be a number")


def test_vector_with_two_x_values() -> None:
    text = "ex:v a geom-coord:VectorXYZ ; geom-coord:x 0.0 , 1.0 ; geom-coord:y 0.0 ; geom-coord:z 0 ."
    _assert_only(_problems(text), "v", "exactly one x component")


def test_inertia_coordinate_without_mass() -> None:
    text = """
ex:link a geom:RigidBody , geom:SimplicialComplex ; geom:simplices ex:f .
ex:f a geom:Frame .
ex:i a dyn:RigidBodyInertia ; dyn:of ex:link .
ex:c a dyn-coord:RigidBodyInertiaCoordinate ; dyn-coord:of-inertia ex:i ; qudt:unit unit:KiloGM ;
    dyn-coord:ixx 0.1 ; dyn-coord:iyy 0.1 ; dyn-coord:izz 0.1 .
"""
    _assert_only(_problems(text), "c", "exactly one mass")


def test_inertia_with_both_of_and_of_body() -> None:
    text = """
ex:link a geom:RigidBody , geom:SimplicialComplex ; geom:simplices ex:f .
ex:f a geom:Frame .
ex:i a dyn:RigidBodyInertia ; dyn:of ex:link ; dyn:of-body ex:link .
"""
    _assert_only(_problems(text), "i", "either of or of-body")
    _assert_only(_problems("ex:i a dyn:RigidBodyInertia ."), "i", "either of or of-body")


def test_tutorial_style_inertia_is_valid() -> None:
    text = """
ex:link a geom:RigidBody , geom:SimplicialComplex ; geom:simplices ex:f .
ex:f a geom:Frame .
ex:i a dyn:RigidBodyInertia , dyn:Mass ; dyn:of-body ex:link ;
    dyn:mass 1.0 ; dyn:xx 0.1 ; dyn:yy 0.1 ; dyn:zz 0.1 .
"""
    assert _problems(text) == []


def test_negative_maximum_effort() -> None:
    text = (
        FRAMES
        + """
ex:j a kc:Joint ; kc:between-attachments ex:f1 , ex:f2 .
ex:l a kc-ext:JointLimits ; kc-stat:of-joint ex:j ;
    kc-ext:maximum-effort "-1.0"^^xsd:double ; kc-ext:maximum-velocity 0 .
"""
    )
    problems = _problems(text)
    _assert_only(problems, "l", "maximum effort", "must not be negative")
    assert len(_errors(problems)) == 1


def test_negative_maximum_velocity_and_swapped_position_limits() -> None:
    text = (
        FRAMES
        + """
ex:j a kc:Joint ; kc:between-attachments ex:f1 , ex:f2 .
ex:l a kc-ext:JointLimits ; kc-stat:of-joint ex:j ;
    kc-ext:lower-position 1.0 ; kc-ext:upper-position -1.0 ; kc-ext:maximum-velocity -2 .
"""
    )
    _assert_only(_problems(text), "l", "maximum velocity", "lower position limit")


def test_joint_limits_without_joint() -> None:
    _assert_only(_problems("ex:l a kc-ext:JointLimits ."), "l", "exactly one joint")


def test_joint_reference_to_a_frame() -> None:
    text = FRAMES + "ex:q a kc-stat:JointReference ; kc-stat:of-joint ex:f1 ; qudt:value 1 ."
    _assert_only(_problems(text), "q", "must refer to a Joint")


def test_bound_vector_without_start() -> None:
    _assert_only(_problems("ex:v a geom:BoundVector ."), "v", "start point")


def test_bound_vector_with_axes_is_a_warning() -> None:
    text = "ex:o a geom:Point . ex:v a geom:BoundVector ; geom:start ex:o ; geom:vector-z ex:v ."
    problems = _problems(text)
    assert [(p.node, p.severity) for p in problems] == [(EX + "v", Severity.WARNING)]


def test_origin_vectors_xyz_frame_needs_all_axes() -> None:
    text = FRAMES + "ex:f a geom:Frame , geom:OriginVectorsXYZ ; geom:origin ex:o1 ; geom:vector-z ex:z1 ."
    _assert_only(_problems(text), "f", "vector-x", "vector-y")


def test_simplicial_complex_and_line_collinearity_need_members() -> None:
    _assert_only(_problems("ex:l a geom:SimplicialComplex ."), "l", "simplices")
    _assert_only(_problems("ex:a a geom-rel:LineCollinearity ; geom-rel:lines ex:v ."), "a", "two lines")


# ---------------------------------------------------------------- reference models


def test_kinova_gen3_has_no_violations() -> None:
    paths = sorted(reference(*KINOVA).glob("*.json"))
    assert len(paths) == 4
    dataset, origin = _load_reference(paths)
    problems = shacl_problems(dataset, lambda node: origin.get(node, ""))
    assert _errors(problems) == [], [p.render() for p in problems]
    # Known data bug: link5-root and link6-root have no vector-z; instead their
    # z vectors carry a stray vector-z pointing to themselves.
    assert sorted((p.file, p.node.rsplit("/", 1)[-1]) for p in problems) == [
        ("robot.geom.json", "link5-root-vector-z"),
        ("robot.geom.json", "link6-root-vector-z"),
    ]


def test_tutorial_has_no_violations() -> None:
    paths = sorted(reference(*TUTORIAL).glob("*.json"))
    assert len(paths) == 7
    dataset, origin = _load_reference(paths)
    problems = shacl_problems(dataset, lambda node: origin.get(node, ""))
    assert problems == [], [p.render() for p in problems]
