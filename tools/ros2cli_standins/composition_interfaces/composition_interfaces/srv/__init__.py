"""Stand-in service types: importable, never usable (see the package docstring)."""


class _StandIn:
    def __init__(self, *args: object, **kwargs: object) -> None:
        raise RuntimeError(
            f"composition_interfaces.srv.{type(self).__name__} is a test-only stand-in (make ros2-cli): "
            "composable nodes need the real composition_interfaces package of a ROS 2 install"
        )

    class Request:  # launch_ros refers to these at call time only
        def __init__(self, *args: object, **kwargs: object) -> None:
            raise RuntimeError("composition_interfaces is a test-only stand-in: composable nodes are not supported here")

    Response = Request


class LoadNode(_StandIn):
    pass


class UnloadNode(_StandIn):
    pass


class ListNodes(_StandIn):
    pass
