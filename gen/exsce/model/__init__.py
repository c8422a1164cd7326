"""The model stage: load JSON-LD or URDF, validate, and close the world into a tree index."""

from exsce.model.api import LoadResult, default_model_path, load_default_model, load_model
from exsce.model.floating import with_floating_base, with_independent_mimic
from exsce.model.index import Body, Frame, Inertia, Joint, JointType, Limits, Mimic, Pose, RobotModel

__all__ = [
    "Body",
    "Frame",
    "Inertia",
    "Joint",
    "JointType",
    "Limits",
    "LoadResult",
    "Mimic",
    "Pose",
    "RobotModel",
    "default_model_path",
    "load_default_model",
    "load_model",
    "with_floating_base",
    "with_independent_mimic",
]
