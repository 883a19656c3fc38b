"""Robot descriptions: a URDF plus a TOML config, loaded and checked into a `Robot`.

    >>> from locoqp.robots import Robot
    >>> talos = Robot.load("talos")          # built-in (example-robot-data's talos_reduced.urdf)
    >>> atlas = Robot.load("atlas")          # built-in (locoqp's own Atlas v3 model)
    >>> mine = Robot.load("path/to/robot.toml")

The config schema is documented in `locoqp.robots.config` and in ``README.md`` beside this file.
"""

from .config import Gains, RobotConfig, RobotConfigError, WalkingLimits, parse_config
from .robot import Foot, Robot, builtin_robots

__all__ = ["Robot", "RobotConfigError", "RobotConfig", "Foot", "Gains", "WalkingLimits", "parse_config", "builtin_robots"]
