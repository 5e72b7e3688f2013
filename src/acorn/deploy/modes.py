"""How the stack runs its control loop, defined once for the nodes, the launcher and the CLI.

``lockstep``: one step per command, the sim waits for it (deterministic, equal to the in-process
loop). ``realtime``: the sim executes streamed plans on its own 50 Hz clock.
"""

from __future__ import annotations

from typing import Final, Literal, get_args

Mode = Literal["lockstep", "realtime"]
MODES: Final[tuple[str, ...]] = get_args(Mode)

#: Where the sim renders its camera frames: in the control tick, or (real time only) off its path
#: on a thread of the sim's own or in a process of their own (acorn.deploy.sim_stage).
RenderPlace = Literal["tick", "thread", "process"]
RENDER_PLACES: Final[tuple[str, ...]] = get_args(RenderPlace)
#: The default: in the tick, as before the others existed.
DEFAULT_RENDER: Final = "tick"
