"""The replanning lead of each real-time episode's chunks, from a bench's bags: per chunk after the
first, the steps the old plan had left at the new chunk's observation (the lead asked for) and the
steps from that observation to the sim's switch to the new plan (the lead needed); a step is missed
where the second exceeds the first. usage: python chunk_leads.py BAG_FOLDER (one arm's bags)"""
import sys
from pathlib import Path

from acorn.bag.reader import BagReader

CHUNK = 50  # the compact ACT's n_action_steps
for episode, bag in enumerate(sorted(Path(sys.argv[1]).iterdir(), key=lambda p: p.name.split("_ep")[-1])):
    with BagReader(bag) as reader:
        switches = [(m.message.step, m.message.anchor_step) for m in reader.messages(topics=["/acorn/sim/chunk_switch"])]
    pairs = [(old_anchor + CHUNK - anchor, step - anchor) for (_, old_anchor), (step, anchor) in zip(switches, switches[1:])]
    short = sum(max(0, needed - asked) for asked, needed in pairs)
    if episode < 3 or short:
        print(f"{bag.name}: lead asked/needed " + " ".join(f"{a}/{n}" for a, n in pairs) + f"; short by {short} steps")
