# Full ROS 2 Jazzy image for the belt assembly workspace.
#
#   docker build -f docker/Dockerfile -t belt-assembly .
#   docker run --rm belt-assembly                       # the test suite
#   docker run --rm -it belt-assembly bash              # ros2 run / ros2 launch / ros2 bag
#
# ROS itself (rclpy, message packages, Fast DDS, ros2cli, launch_ros, rosbag2) comes from the
# official image's apt packages; the project's Python dependencies come from the same pinned
# file scripts/setup.sh installs: requirements/python.txt (one source of truth).
FROM ros:jazzy-ros-base

ENV DEBIAN_FRONTEND=noninteractive
RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-venv python3-pip \
        ros-jazzy-rmw-fastrtps-cpp ros-jazzy-common-interfaces ros-jazzy-launch-ros \
        ros-jazzy-ros2bag ros-jazzy-rosbag2-storage-mcap \
    && rm -rf /var/lib/apt/lists/*

WORKDIR /workspace
COPY requirements/python.txt requirements/python.txt
# A venv that still sees /opt/ros/jazzy's Python packages (rclpy and the messages).
# torch==2.13.0 from the CPU wheel index keeps the multi-GB CUDA build out of the image.
RUN python3 -m venv --system-site-packages /opt/venv \
    && /opt/venv/bin/pip install --no-cache-dir \
        --extra-index-url https://download.pytorch.org/whl/cpu \
        -r requirements/python.txt
ENV PATH=/opt/venv/bin:$PATH \
    RMW_IMPLEMENTATION=rmw_fastrtps_cpp

# The workspace packages: belt_description (URDF, robot and task board), belt_common (shared
# runtime code), sim_bridge, belt_planner, hybrid_controller, demo_recorder, bc_policy,
# belt_bringup (the cell's graph), belt_client (a client of a running cell) and
# belt_experiment (the experiment).
COPY ros2_ws/src ros2_ws/src
COPY tests tests
COPY pytest.ini pytest.ini
RUN . /opt/ros/jazzy/setup.sh \
    && cd ros2_ws \
    && colcon build --packages-select belt_description belt_common sim_bridge belt_planner \
        hybrid_controller demo_recorder bc_policy belt_bringup belt_client belt_experiment

SHELL ["/bin/bash", "-c"]
RUN printf 'source /opt/ros/jazzy/setup.bash\nsource /workspace/ros2_ws/install/setup.bash\n' \
    >> /root/.bashrc
CMD ["bash", "-c", "source /opt/ros/jazzy/setup.bash && source ros2_ws/install/setup.bash && python -m pytest ros2_ws/src/*/test tests"]
