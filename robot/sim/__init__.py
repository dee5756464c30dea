"""The built-in simulator: 2.5D worlds, the true body and base, ground truth.

- :mod:`robot.sim.world`: the data model of a world (walls, doors, pillars,
  boxes, people, home base; or a solid grid for map worlds).
- :mod:`robot.sim.worldfile`: :func:`load_world` for world YAML files,
  built-in worlds by name, and ROS maps (via :mod:`robot.sim.mapworld`).
- :mod:`robot.sim.body`: exact kinematics and collisions (:class:`SimBody`).
- :mod:`robot.sim.base`: :class:`SimBase`, the simulator's
  :class:`~robot.core.interfaces.Base`.
- :mod:`robot.sim.truth`: ground truth for evaluation.
- The renderer and simulated cameras live in their own modules.
"""

from robot.sim.base import SimBase
from robot.sim.body import Contact, Obstacles, SimBody
from robot.sim.world import World
from robot.sim.worldfile import builtin_worlds, load_world

__all__ = ["Contact", "Obstacles", "SimBase", "SimBody", "World", "builtin_worlds", "load_world"]
