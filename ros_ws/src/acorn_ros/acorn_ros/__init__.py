"""ROS 2 adapters of the ACT-ACORN stack; the work is done by the ``acorn`` library.

The stack's environment defaults (``MUJOCO_GL=egl``, the RMW, localhost discovery, the Fast DDS
profile: :mod:`acorn.environment`) are applied here, when the package is first imported, because
MuJoCo reads ``MUJOCO_GL`` when it is imported and each node module imports it at its top: a node
started bare, as ``ros2 run`` starts it, must not render through GLFW on a headless machine.
Values already set are kept.
"""

from acorn.environment import apply_defaults

apply_defaults()
