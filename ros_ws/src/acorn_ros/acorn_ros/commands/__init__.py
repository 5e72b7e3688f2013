"""The ``acorn`` CLI's commands that run on ROS 2, added through the ``acorn.commands`` entry points (setup.py)."""
