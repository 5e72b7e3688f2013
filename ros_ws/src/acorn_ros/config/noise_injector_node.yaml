# Parameters of noise_injector_node. The paper's presets (p, sigma): light (0.1, 0.04),
# normal (0.2, 0.06), heavy (0.3, 0.08), none. p and sigma apply only to preset "custom"
# (-1 = unset).
/**/noise_injector_node:
  ros__parameters:
    mode: lockstep            # lockstep: actions -> COMMAND; realtime: plans -> command/trajectory
    preset: none
    p: -1.0
    sigma: -1.0
