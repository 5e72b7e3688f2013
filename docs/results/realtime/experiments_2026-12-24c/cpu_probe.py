# A fixed amount of compute, timed: this VM's speed at the moment (1 thread).
import time, numpy as np
a = np.random.default_rng(0).random((300, 300))
best = []
for _ in range(5):
    t = time.perf_counter()
    for _ in range(40): a @ a
    best.append(time.perf_counter() - t)
print(f"probe: 40 matmuls of 300x300: min {min(best)*1e3:.1f} ms, median {sorted(best)[2]*1e3:.1f} ms")
