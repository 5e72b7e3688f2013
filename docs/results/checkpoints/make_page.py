"""Write docs/results/checkpoints/README.md: each shipped checkpoint's objective in one line, and
for the ACORN ones how much the contrastive hinge does (issue 26: "the checkpoint shipped as
ACT-ACORN is one in which the ACORN contrastive term is active").

Usage: python docs/results/checkpoints/make_page.py (from anywhere). Reads each checkpoint's
config.json (its training command), the training log of the run it was exported from (copied into
docs/results/, listed in CHECKPOINTS) and the gradient probes (``python -m acorn.policy.probes``,
commands in run.sh) on held-out chunks. Nothing on the page is typed by hand.

Shares of the loss: (loss - baseline_loss) / loss per logged row, where baseline_loss is the same
loss without the hinge (Huber + 10 KL); training rows are single batches, validation rows the
held-out split at that step.
"""

from __future__ import annotations

import csv
import json
import sys
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE.parent
ROOT = HERE.parents[2]


@dataclass(frozen=True)
class Shipped:
    name: str
    objective: str  # one line: what is inside
    train_log: str | None  # relative to docs/results/, the run the checkpoint was exported from
    probes: tuple[tuple[str, str, str], ...] = ()  # (label, probe JSON relative to docs/results/, key)


CHECKPOINTS = (
    Shipped("act_compact", "ACT, its own objective (L1 + 10 KL), trained from scratch: the start of every transfer-cube fine-tune", None),
    Shipped("acorn_compact", "ACT-ACORN: act_compact fine-tuned with the paper's literal ACORN objective "
            "(Huber + 10 KL + lambda_c x hinge averaged over steps), 1000 steps, batch 32, lr 1e-5, seed 7 (the seed study's A_s7)",
            "seed_study/train/A_s7/train_log.csv",
            (("start (act_compact)", "checkpoints/probe_acorn_compact.json", "start"),
             ("step 750", "checkpoints/probe_acorn_compact.json", "step750"),
             ("step 1000 (shipped)", "checkpoints/probe_acorn_compact.json", "step1000"))),
    Shipped("acorn_compact_elements", "act_compact fine-tuned with ACORN in the reading that averages the hinge over "
            "steps x joints as Huber is (arm E), 1000 steps, batch 32, lr 1e-5, seed 7: its hinge is small (below), "
            "in effect Huber + KL; shipped as ACT-ACORN until 2026-12-24 (the 500-episode Table I's ACT-ACORN column)",
            "acorn_measurement/arms/E/train_log.csv",
            (("start (act_compact)", "acorn_measurement/probes/start_contrastive_average_elements.json", "start"),
             ("step 1000 (shipped)", "acorn_measurement/probes/arms_ABCE.json", "E"))),
    Shipped("act_compact_insertion", "ACT, its own objective (L1 + 10 KL), on 50 insertion demonstrations, step 6500 of a "
            "20000-step run from scratch", None),
    Shipped("acorn_compact_insertion", "ACT-ACORN on insertion: act_compact_insertion fine-tuned with the paper's literal "
            "ACORN objective, 1000 steps, batch 32, lr 1e-5, seed 7 (the transfer cube's protocol)",
            "insertion/training_acorn/train_log.csv",
            (("start (act_compact_insertion)", "checkpoints/probe_acorn_compact_insertion.json", "start"),
             ("step 1000 (shipped)", "checkpoints/probe_acorn_compact_insertion.json", "step1000"))),
)


def shares(log: Path) -> tuple[list[float], list[tuple[int, float]]]:
    """Hinge share of the loss on each training row, and (step, share) of each validation row."""
    train: list[float] = []
    val: list[tuple[int, float]] = []
    with log.open() as handle:
        for row in csv.DictReader(handle):
            if not row["baseline_loss"] or not row["loss"]:
                continue
            share = (float(row["loss"]) - float(row["baseline_loss"])) / float(row["loss"])
            if row["split"] == "train":
                train.append(share)
            else:
                val.append((int(row["step"]), share))
    return train, val


def command_of(name: str) -> str:
    config = ROOT / "checkpoints" / name / "config.json"
    if not config.is_file():
        return "(not shipped in this checkout)"
    metadata = json.loads(config.read_text()).get("metadata", {})
    return str(metadata.get("command", "(no command in its metadata)"))


def section(item: Shipped) -> list[str]:
    lines = [f"### `checkpoints/{item.name}`", "", item.objective + ".", "",
             f"Trained by: `{command_of(item.name)}`", ""]
    if item.train_log is None:
        return lines
    log = RESULTS / item.train_log
    if not log.is_file():
        return lines + [f"Its training log (`{item.train_log}`) is not in this checkout.", ""]
    train, val = shares(log)
    if train:
        active = sum(share > 0 for share in train)
        lines.append(f"Hinge share of the training loss (`{item.train_log}`, {len(train)} logged batches): "
                     f"mean {100 * sum(train) / len(train):.2f} %, max {100 * max(train):.1f} %, "
                     f"non-zero in {active} of {len(train)} batches.")
    if val:
        lines.append("On the held-out split: " + ", ".join(f"step {step} {100 * share:.3f} %" for step, share in val) + ".")
    rows = []
    for label, path, key in item.probes:
        probe_file = RESULTS / path
        if not probe_file.is_file():
            rows.append(f"| {label} | (`{path}` not in this checkout) | | |")
            continue
        probe = json.loads(probe_file.read_text())[key]
        rows.append(f"| {label} | {100 * probe['hinge_active_fraction']:.2f} % | {probe['grad_ratio']:.2f} | "
                    f"{probe['grad_cosine']:+.3f} |")
    if rows:
        lines += ["", "Gradient probe on 256 held-out chunks (`acorn.policy.probes`, the hinge as this "
                  "checkpoint's objective weighs it):", "",
                  "| weights | hinge on (% of steps) | \\|grad hinge\\| / \\|grad Huber\\| | cosine |",
                  "|---|---:|---:|---:|", *rows]
    return lines + [""]


def main() -> int:
    lines = ["# The shipped checkpoints: what objective is inside each", "",
             "Generated by `python docs/results/checkpoints/make_page.py` from each checkpoint's config.json, "
             "the training log of its run and the probes of `run.sh`; do not edit by hand.", ""]
    for item in CHECKPOINTS:
        lines += section(item)
    (HERE / "README.md").write_text("\n".join(lines).rstrip() + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
