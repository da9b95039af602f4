# rosdep keys of the PyPI-only packages the workspace imports (rosdistro has none for them).
# To use: echo "yaml file://$PWD/ros_ws/rosdep.yaml" | sudo tee /etc/ros/rosdep/sources.list.d/50-ckdrive.list
#         rosdep update && rosdep install --from-paths ros_ws/src --ignore-src -y
python3-mcap-pip:
  ubuntu:
    pip:
      packages: [mcap]
  debian:
    pip:
      packages: [mcap]
python3-mcap-ros2-support-pip:
  ubuntu:
    pip:
      packages: [mcap-ros2-support]
  debian:
    pip:
      packages: [mcap-ros2-support]
python3-control-pip:
  ubuntu:
    pip:
      packages: [control]
  debian:
    pip:
      packages: [control]
python3-foxglove-sdk-pip:
  ubuntu:
    pip:
      packages: [foxglove-sdk]
  debian:
    pip:
      packages: [foxglove-sdk]
python3-pyarrow-pip:
  ubuntu:
    pip:
      packages: [pyarrow]
  debian:
    pip:
      packages: [pyarrow]
python3-distributed-pip:
  ubuntu:
    pip:
      packages: [distributed]
  debian:
    pip:
      packages: [distributed]
