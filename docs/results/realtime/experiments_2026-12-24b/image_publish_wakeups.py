"""Does publishing a 480x640 rgb8 Image from a second thread hold the GIL long enough to delay the
main thread's wake-ups? A subscriber in another process makes the publish real (DDS delivers it)."""
import subprocess, sys, threading, time
import numpy as np, rclpy
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
sys.path.insert(0, "ros_ws/src/acorn_ros")
from acorn_ros.messages import image_message
SUB = """
import rclpy, time
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
rclpy.init(); n = rclpy.create_node('sub'); got = [0]
n.create_subscription(Image, '/gil_test', lambda m: got.__setitem__(0, got[0] + 1), qos_profile_sensor_data)
end = time.time() + 14
while time.time() < end: rclpy.spin_once(n, timeout_sec=0.1)
print('received', got[0])
"""
sub = subprocess.Popen([sys.executable, "-c", SUB], stdout=subprocess.PIPE, text=True)
rclpy.init(); node = rclpy.create_node("pub")
pub = node.create_publisher(Image, "/gil_test", qos_profile_sensor_data)
time.sleep(3)
frame = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
def measure(label, seconds=3.0):
    lates = []; end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        t = time.perf_counter(); time.sleep(0.002); lates.append((time.perf_counter() - t - 0.002) * 1000)
    a = np.array(lates); print(f"{label:34s}: main-thread sleep(2 ms) overshoot p50 {np.median(a):.2f} p99 {np.percentile(a, 99):.2f} max {a.max():.2f} ms", flush=True)
measure("alone")
stop = False; durations = []
def publisher():
    while not stop:
        t = time.perf_counter(); pub.publish(image_message(frame, time.time_ns())); durations.append((time.perf_counter() - t) * 1000)
        time.sleep(0.02)
th = threading.Thread(target=publisher); th.start()
measure("beside a 50 Hz Image publisher")
stop = True; th.join()
print(f"publish + message: p50 {np.median(durations):.2f} ms, p99 {np.percentile(durations, 99):.2f} ms (n={len(durations)})")
print(sub.communicate()[0].strip())
