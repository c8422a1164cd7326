"""The world's robot options on the command line (``exsce-env world``, ``exsce-bdd run``): each overrides
the key of the same meaning in the world file's robot entry (:mod:`exsce.env.world.robot_entry`)."""

from __future__ import annotations

import argparse

#: World-file keys of the robot entry that the command line overrides, and the option that does.
OVERRIDES = {
    "root": "--root",
    "mimic": "--mimic",
    "floating_base": "--floating-base",
    "planar_base": "--planar-base",
    "end_frame": "--end-frame",
}


def add_robot_arguments(p: argparse.ArgumentParser) -> None:
    """``--root``, ``--mimic``, ``--[no-]floating-base``, ``--[no-]planar-base``, ``--end-frame`` (read by
    :func:`robot_overrides`)."""
    g = p.add_argument_group("the world's robot (each overrides the world file's robot entry, docs/worlds.md)")
    g.add_argument("--root", metavar="BODY_OR_FRAME", help="root body or frame of the model (robot.root)")
    g.add_argument(
        "--mimic",
        choices=("constraint", "independent"),
        help="URDF <mimic> joints follow their master (constraint) or get their own coordinate (robot.mimic)",
    )
    g.add_argument(
        "--floating-base",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="put the model on a free-flyer, or not (robot.floating_base)",
    )
    g.add_argument(
        "--planar-base",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="put the model on a mobile base of x, y, yaw joints, or not (robot.planar_base)",
    )
    g.add_argument("--end-frame", metavar="FRAME", help="the robot's end frame (robot.end_frame)")


def robot_overrides(args: argparse.Namespace) -> dict[str, object]:
    """The robot options given on the command line, by world-file key (those not given left out)."""
    values = {
        "root": args.root,
        "mimic": args.mimic,
        "floating_base": args.floating_base,
        "planar_base": args.planar_base,
        "end_frame": args.end_frame,
    }
    return {k: v for k, v in values.items() if v is not None}
