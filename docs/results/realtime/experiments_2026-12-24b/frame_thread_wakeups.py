import threading, time, numpy as np, mujoco
from acorn.sim import AlohaSim
from acorn.sim.config import SimConfig
from acorn.sim.frames import make_renderer, TOP_CAMERA
sim = AlohaSim(SimConfig(image_height=480, image_width=640)); sim.reset(0)
def measure(label, seconds=2.5):
    lates = []; end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        t = time.perf_counter(); time.sleep(0.002); lates.append((time.perf_counter() - t - 0.002) * 1000)
    a = np.array(lates); print(f"{label:28s}: overshoot p50 {np.median(a):.2f} p99 {np.percentile(a,99):.2f} max {a.max():.2f} ms", flush=True)
data = mujoco.MjData(sim.model)
holder = {}
def work(kind):
    r = make_renderer(sim.model, sim.config) if kind != "forward" else None
    durs = []
    while not holder.get("stop"):
        s = time.perf_counter()
        if kind == "forward": mujoco.mj_forward(sim.model, data)
        elif kind == "update_scene": r.update_scene(data, camera=TOP_CAMERA)
        elif kind == "render": r.render()
        elif kind == "both": r.update_scene(data, camera=TOP_CAMERA); r.render()
        durs.append((time.perf_counter() - s) * 1000)
    holder[kind] = np.median(durs)
    if r is not None: r.close()
measure("alone")
for kind in ("forward", "update_scene", "render", "both"):
    holder["stop"] = False
    t = threading.Thread(target=work, args=(kind,)); t.start(); time.sleep(0.3)
    measure(f"beside {kind}")
    holder["stop"] = True; t.join(); print(f"   {kind} call median {holder[kind]:.2f} ms")
