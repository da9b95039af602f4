"""Where rcl writes its log files, for a process started without a home folder.

``rclpy.init`` configures rcl's file logging, which needs a folder: ``ROS_LOG_DIR``, else
``$ROS_HOME/log``, else ``$HOME/.ros/log``. With none of the three variables set (a service, a
container or a scheduler that starts processes without ``HOME``) it raises "Failed to get logging
directory" before any node exists. :func:`use_log_dir` must run before ``rclpy.init``; a folder the
environment names is kept.
"""

from __future__ import annotations

import os
import tempfile

LOG_DIR_ENV = "ROS_LOG_DIR"
LOCATING_ENVS = (LOG_DIR_ENV, "ROS_HOME", "HOME")
"""The variables rcl finds its log folder from, in the order it reads them."""


def use_log_dir() -> str | None:
    """Set ``ROS_LOG_DIR`` to ``<temporary folder>/ros_log_<uid>`` when none of :data:`LOCATING_ENVS`
    is set (the child processes inherit it); returns that folder, or None when the environment
    names one already."""
    if any(os.environ.get(name) for name in LOCATING_ENVS):
        return None
    folder = os.path.join(tempfile.gettempdir(), f"ros_log_{os.getuid()}")
    os.environ[LOG_DIR_ENV] = folder
    return folder
