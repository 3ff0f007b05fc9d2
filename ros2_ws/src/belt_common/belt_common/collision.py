"""Pinocchio/coal collision model of the robot (from the URDF) and the task board."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from belt_common.kinematics import Kinematics
from belt_description.task_board import TaskBoard


def build_collision_model(kinematics: Kinematics, board: TaskBoard) -> pin.GeometryModel:
    """Robot link cylinders plus the board's primitives, fixed to the world.

    Collision pairs: every robot geometry against every board primitive; the base, which
    stands beside the board, is left out.
    """
    model = pin.buildGeomFromUrdf(kinematics.model, str(kinematics.config.urdf),
                                  pin.GeometryType.COLLISION)
    robot_geometries = [index for index, geometry in enumerate(model.geometryObjects)
                        if not geometry.name.startswith('base_link')]
    board_geometries = []
    for primitive in board.collision_primitives():
        if primitive.shape == 'box':
            shape = coal.Box(*primitive.size)
        else:
            shape = coal.Cylinder(*primitive.size)
        placement = pin.SE3(primitive.base_T_primitive[:3, :3],
                            np.asarray(primitive.base_T_primitive[:3, 3]))
        board_geometries.append(model.addGeometryObject(
            pin.GeometryObject(primitive.name, 0, placement, shape)))
    for robot_index in robot_geometries:
        for board_index in board_geometries:
            model.addCollisionPair(pin.CollisionPair(robot_index, board_index))
    return model
