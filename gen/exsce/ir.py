"""The versioned JSON intermediate representation of a synthesized algorithm.

An :class:`Algorithm` is what synthesis (:mod:`exsce.synth`) produces and what code
generation (:mod:`exsce.codegen`) consumes. It is plain data: no model object, no
Python callables, so it can be written to disk, diffed and read back.

``Algorithm.to_json()`` gives (keys in this order)::

    {
      "ir-version": "exsce-ir/1",
      "name": "gen3_rne",            # C function name
      "solver": "rne",               # built-in solver kind (or a user's)
      "model": "gen3",               # model name
      "parameters": {...},           # e.g. {"gravity": [0, 0, -9.81]}
      "ports": [ {"name": "q", "direction": "in", "shape": [7], "quantity": "joint-position",
                  "elements": ["joint_1", ...]}, ... ],
      "data": { "<block>": {"quantity": ..., "role": "input|local|constant",
                            "about": ..., "represents": ..., "value": ..., "port": ...}, ... },
      "operators": { "<op>": {"operator": ..., "args": {...}, "params": {...},
                              "comment": ...}, ... },
      "schedule": ["<op>", ...]
    }

Data block values (constants only; all other blocks have ``"value": null``):

* ``pose``: ``{"rotation": [[r00, r01, r02], …] (rows), "position": [x, y, z]}`` — the
  pose of frame ``of`` with respect to frame ``wrt`` (see :mod:`exsce.model.index`).
* ``twist`` / ``acceleration-twist`` / ``wrench``: ``{"angular": [...], "linear": [...]}``.
* ``rigid-body-inertia``: ``{"mass": m, "first-moment": m·c, "rotational": I_o}`` about the
  body reference frame's origin, in that frame.

Inputs are data blocks with ``"port": {"name": "q", "index": [i]}`` (an element of a
function parameter). Outputs are written by ``output`` operators. Names are derived
from model names (sanitised to C identifiers); serialisation is deterministic: the
same algorithm always gives the same bytes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

from exsce.json_text import dumps_indent1

IR_VERSION = "exsce-ir/1"


@dataclass(frozen=True)
class Port:
    """A parameter of the generated function: a fixed-size ``double`` array.

    A name ``group.member`` (e.g. ``setpoint.q``, ``params.kp``) makes the array a member of a
    struct parameter ``group`` (C type ``<function>_<group>``, see :func:`exsce.codegen.emit.signature`);
    ``default`` (row-major, flattened) is the value of that member in ``<function>_<group>_default``.
    """

    name: str
    direction: str  # "in" or "out"
    shape: tuple[int, ...]
    quantity: str
    elements: tuple[str, ...] = ()  # what each first-index element is about (joint/body names)
    comment: str = ""
    default: tuple[float, ...] | None = None

    @property
    def group(self) -> str:
        """The struct parameter the port is a member of ("" for a plain array parameter)."""
        return self.name.split(".", 1)[0] if "." in self.name else ""

    @property
    def member(self) -> str:
        return self.name.split(".", 1)[1] if "." in self.name else self.name

    def to_json(self) -> dict[str, Any]:
        out = {
            "name": self.name,
            "direction": self.direction,
            "shape": list(self.shape),
            "quantity": self.quantity,
            "elements": list(self.elements),
            "comment": self.comment,
        }
        if self.default is not None:
            out["default"] = list(self.default)
        return out

    @staticmethod
    def from_json(d: dict[str, Any]) -> Port:
        default = d.get("default")
        return Port(
            d["name"],
            d["direction"],
            tuple(d["shape"]),
            d["quantity"],
            tuple(d["elements"]),
            d["comment"],
            None if default is None else tuple(float(v) for v in default),
        )


@dataclass(frozen=True)
class DataBlock:
    """A named quantity of the algorithm (a variable or a folded model constant)."""

    name: str
    quantity: str
    role: str  # "input", "local" or "constant"
    about: str = ""  # model entity (body/joint/frame) the block belongs to
    represents: str = ""  # IRI of the model element it comes from, if any
    value: Any = None
    port: dict[str, Any] | None = None
    comment: str = ""

    def to_json(self) -> dict[str, Any]:
        return {
            "quantity": self.quantity,
            "role": self.role,
            "about": self.about,
            "represents": self.represents,
            "value": self.value,
            "port": self.port,
            "comment": self.comment,
        }

    @staticmethod
    def from_json(name: str, d: dict[str, Any]) -> DataBlock:
        return DataBlock(
            name, d["quantity"], d["role"], d["about"], d["represents"], d["value"], d["port"], d["comment"]
        )


@dataclass(frozen=True)
class Operator:
    """An operator bound to its data blocks (a closure), see :mod:`exsce.synth.operators`."""

    name: str
    operator: str
    args: dict[str, str]
    params: dict[str, Any] = field(default_factory=dict)
    comment: str = ""

    def to_json(self) -> dict[str, Any]:
        return {"operator": self.operator, "args": dict(self.args), "params": self.params, "comment": self.comment}

    @staticmethod
    def from_json(name: str, d: dict[str, Any]) -> Operator:
        return Operator(name, d["operator"], dict(d["args"]), d["params"], d["comment"])


@dataclass
class Algorithm:
    """Data blocks, operators and their schedule (execution order)."""

    name: str
    solver: str
    model: str
    parameters: dict[str, Any] = field(default_factory=dict)
    ports: list[Port] = field(default_factory=list)
    data: dict[str, DataBlock] = field(default_factory=dict)
    operators: dict[str, Operator] = field(default_factory=dict)
    schedule: list[str] = field(default_factory=list)

    def port(self, name: str) -> Port:
        for p in self.ports:
            if p.name == name:
                return p
        raise KeyError(name)

    def to_json(self) -> dict[str, Any]:
        return {
            "ir-version": IR_VERSION,
            "name": self.name,
            "solver": self.solver,
            "model": self.model,
            "parameters": self.parameters,
            "ports": [p.to_json() for p in self.ports],
            "data": {k: v.to_json() for k, v in self.data.items()},
            "operators": {k: v.to_json() for k, v in self.operators.items()},
            "schedule": list(self.schedule),
        }

    def dumps(self) -> str:
        """Deterministic JSON text (ends with a newline)."""
        # = json.dumps(self.to_json(), indent=1, ensure_ascii=True, allow_nan=False), faster
        return dumps_indent1(self.to_json(), allow_nan=False) + "\n"

    @staticmethod
    def from_json(d: dict[str, Any]) -> Algorithm:
        version = d.get("ir-version")
        if version != IR_VERSION:
            raise ValueError(f"unsupported IR version {version!r} (expected {IR_VERSION!r})")
        return Algorithm(
            name=d["name"],
            solver=d["solver"],
            model=d["model"],
            parameters=d["parameters"],
            ports=[Port.from_json(p) for p in d["ports"]],
            data={k: DataBlock.from_json(k, v) for k, v in d["data"].items()},
            operators={k: Operator.from_json(k, v) for k, v in d["operators"].items()},
            schedule=list(d["schedule"]),
        )

    @staticmethod
    def loads(text: str) -> Algorithm:
        return Algorithm.from_json(json.loads(text))
