"""RDF namespaces of the comp-rob2b metamodels and of exsce's own extension terms."""

from rdflib import Namespace

_MM = "https://comp-rob2b.github.io/metamodels/"

GEOM = Namespace(_MM + "geometry/structural-entities#")
GEOM_REL = Namespace(_MM + "geometry/spatial-relations#")
GEOM_COORD = Namespace(_MM + "geometry/coordinates#")
GEOM_OP = Namespace(_MM + "geometry/spatial-operators#")
KC = Namespace(_MM + "kinematic-chain/structural-entities#")
KC_STAT = Namespace(_MM + "kinematic-chain/state#")
KC_OP = Namespace(_MM + "kinematic-chain/operators#")
DYN = Namespace(_MM + "newtonian-rigid-body-dynamics/structural-entities#")
DYN_COORD = Namespace(_MM + "newtonian-rigid-body-dynamics/coordinates#")
ALGO = Namespace(_MM + "algorithm#")
QUDT = Namespace("http://qudt.org/schema/qudt/")
UNIT = Namespace("http://qudt.org/vocab/unit/")
QK = Namespace("http://qudt.org/vocab/quantitykind/")

#: exsce's extension terms (prismatic and fixed joints, arbitrary axes, limits).
KC_EXT = Namespace("https://w3id.org/exsce/metamodels/kinematic-chain-extension#")
#: Terms used by published comp-rob2b models that no comp-rob2b context defines.
LEGACY = Namespace("https://w3id.org/exsce/metamodels/legacy-terms#")
