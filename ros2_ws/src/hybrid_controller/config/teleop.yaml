# Node `teleop` (push the arm from the keyboard): a standard ROS 2 parameter file; the
# parameters are declared with their ranges in hybrid_controller/teleop.py.
teleop:
  ros__parameters:
    force: 10.0               # N per key press (+/- change it by 2 N)
    hold: 0.4                 # s a key press keeps pushing
