"""The belt's RViz markers (`/sim/belt_markers`)."""

from __future__ import annotations

import numpy as np
from geometry_msgs.msg import Point
from visualization_msgs.msg import Marker, MarkerArray


def belt_markers(belt, frame: str) -> MarkerArray:
    """The belt as a line strip of its nodes (closed), and the held node as a sphere."""
    strip = Marker(ns='belt', id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
    strip.header.frame_id = frame
    strip.scale.x = belt.parameters.diameter
    strip.pose.orientation.w = 1.0
    strip.color.r, strip.color.g, strip.color.b, strip.color.a = 0.9, 0.5, 0.1, 1.0
    positions = belt.positions
    strip.points = [Point(x=float(x), y=float(y), z=float(z))
                    for x, y, z in np.vstack([positions, positions[:1]])]
    held = Marker(ns='belt', id=1, type=Marker.SPHERE,
                  action=Marker.ADD if belt.held is not None else Marker.DELETE)
    held.header.frame_id = strip.header.frame_id
    held.scale.x = held.scale.y = held.scale.z = 0.008
    held.pose.orientation.w = 1.0
    held.color.g, held.color.a = 1.0, 1.0
    if belt.held is not None:
        held.pose.position = Point(**dict(zip('xyz', map(float, positions[belt.held]))))
    return MarkerArray(markers=[strip, held])
