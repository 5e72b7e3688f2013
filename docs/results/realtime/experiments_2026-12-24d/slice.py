"""set_slice.py PID SLICE_US [--idle]: sched_setattr every thread of PID: SCHED_OTHER with custom slice (EEVDF sched_runtime), or SCHED_IDLE."""
import ctypes, os, struct, sys
libc = ctypes.CDLL(None, use_errno=True)
SYS_sched_setattr = 314
def setattr_(tid, policy, nice, runtime_ns):
    buf = struct.pack("IIQiIQQQII", 56, policy, 0, nice, 0, runtime_ns, 0, 0, 0, 0)
    b = ctypes.create_string_buffer(buf, 56)
    r = libc.syscall(SYS_sched_setattr, tid, b, 0)
    if r != 0:
        e = ctypes.get_errno(); print("fail", tid, os.strerror(e))
pid = int(sys.argv[1]); slice_us = int(sys.argv[2]); idle = "--idle" in sys.argv
for t in os.listdir(f"/proc/{pid}/task"):
    tid = int(t)
    nice = os.getpriority(os.PRIO_PROCESS, tid)
    setattr_(tid, 5 if idle else 0, nice, slice_us * 1000)
print("done", pid, slice_us, "idle" if idle else "")
