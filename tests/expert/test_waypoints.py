import numpy as np

from acorn.expert.waypoints import MEET_XYZ, Waypoint, interpolate, transfer_waypoints


def two_waypoints() -> list[Waypoint]:
    return [
        Waypoint(0, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), 0.0),
        Waypoint(10, np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.0, 0.0, 1.0]), 1.0),
    ]


def test_interpolation_is_linear_in_position_and_gripper():
    xyz, _, gripper = interpolate(two_waypoints(), 5)
    np.testing.assert_allclose(xyz, [0.5, 1.0, 1.5])
    assert gripper == 0.5


def test_interpolated_quaternion_is_unit_and_halfway():
    _, quat, _ = interpolate(two_waypoints(), 5)
    np.testing.assert_allclose(quat, [np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5)])


def test_interpolation_holds_the_ends_outside_the_waypoint_times():
    waypoints = two_waypoints()
    np.testing.assert_array_equal(interpolate(waypoints, -3)[0], waypoints[0].xyz)
    np.testing.assert_array_equal(interpolate(waypoints, 99)[0], waypoints[-1].xyz)


def test_right_arm_goes_down_to_the_cube_and_left_meets_it():
    cube = np.array([0.1, 0.5, 0.05])
    start = (np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    left, right = transfer_waypoints(cube, start, start)
    times = [w.t for w in right]
    assert times == sorted(times) and [w.t for w in left] == sorted(w.t for w in left)
    grasp = next(w for w in right if w.t == 130)
    np.testing.assert_allclose(grasp.xyz, cube + [0.0, 0.0, -0.015])
    np.testing.assert_allclose(next(w for w in right if w.t == 220).xyz, MEET_XYZ)
    assert next(w for w in left if w.t == 310).gripper == 0.0  # left closed at the meeting point
