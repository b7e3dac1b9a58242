"""The robot engine: the :class:`Robot` class (pinocchio), the catalog of built-in robots, DH
tables, URDF loading (any URDF's serial chain; example-robot-data's files by name), robots
defined by the user, and the casadi symbolic engine built from the same model data."""

from problems.robots.catalog import list_robots
from problems.robots.definitions import known_robot_names, load_robot, robot_definition
from problems.robots.robot import Robot
from problems.robots.urdf import erd_robots_dir

__all__ = [
    "Robot",
    "erd_robots_dir",
    "known_robot_names",
    "list_robots",
    "load_robot",
    "robot_definition",
]
