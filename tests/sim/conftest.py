import pytest

from acorn.environment import apply_defaults

# MUJOCO_GL must be set before mujoco creates its first GL context.
apply_defaults()


@pytest.fixture
def state_sim():
    """A sim without rendering (state-only tests)."""
    from acorn.sim import AlohaSim, SimConfig

    sim = AlohaSim(SimConfig(render_images=False))
    yield sim
    sim.close()

