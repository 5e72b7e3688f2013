"""Write README.md of this folder from the runs' files copied here (one folder per fine-tune:
train_log.csv, run.json, nonoise.txt): the collapse control's table, regenerated, never typed.

usage: python docs/results/collapse_control/make_page.py   (after copy_runs below)
       python docs/results/collapse_control/make_page.py --copy runs/collapse   (copy, then write)
"""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "src"))
from acorn.evaluation.statistics import mcnemar_exact  # noqa: E402

HERE = Path(__file__).resolve().parent
#: name prefix -> (what the arm is, what changed against the collapse setting)
ARMS = {
    "A": ("ACORN, literal reading", "the collapse setting itself"),
    "C": ("ACT's L1 + KL", "objective"),
    "B": ("Huber + KL (no hinge)", "objective"),
    "E": ("ACORN, hinge averaged as Huber (acorn_compact_elements' reading)", "objective"),
    "A_lr1e-5": ("ACORN, literal reading", "lr 1e-4 → 1e-5 only"),
    "A_b32": ("ACORN, literal reading", "batch 8 → 32 only"),
}


def copy_runs(source: Path) -> None:
    for run in sorted(p for p in source.iterdir() if p.is_dir()):
        target = HERE / run.name
        target.mkdir(exist_ok=True)
        for name in ("train_log.csv", "run.json", "loss_curves.png"):
            if (run / name).is_file():
                shutil.copy2(run / name, target / name)
        nonoise = source / f"{run.name}.nonoise.txt"
        if nonoise.is_file():
            shutil.copy2(nonoise, target / "nonoise.txt")
        log = source / f"{run.name}.log"
        if log.is_file():
            (target / "time.txt").write_text(log.read_text().strip().splitlines()[-1] + "\n")


#: The reading of the table above; every number in it is in the tables this script writes.
WHAT_IT_SAYS = (
    "At the collapse setting only the literal reading loses success: 28/50 and 24/50 with two seeds, "
    "while Huber + KL (48/50), ACT's L1 + KL (46/50) and the elements reading (47/50) keep the start's "
    "47/50 (one seed each), and the literal reading's held-out Huber error is about 2.5 times the Huber + KL arm's. "
    "With everything else the same, lowering only the learning rate to 1e-5 brings the literal "
    "reading back to 41/50, and raising only the batch to 32 (at lr 1e-4) brings it back to 45/50. "
    "So the collapse is caused by the literal reading's hinge at batch 8 and lr 1e-4 together "
    "(measured: the same setting without the hinge does not collapse, and either change alone "
    "removes most of it), not by batch 8 or lr 1e-4 as such. Why the larger batch helps is not "
    "measured; a guess: with 32 samples a batch's few active hinge steps weigh less against the "
    "Huber gradient of the rest. One seed for each one-at-a-time change, and the drop is smaller than "
    "the 9/50 of the first quick check, on a dataset whose frames were collected again (see above)."
)


def successes(folder: Path) -> dict[int, bool]:
    """Rollout seed -> success, from the run's nonoise.txt."""
    path = folder / "nonoise.txt"
    if not path.is_file():
        return {}
    found = re.findall(r"seed\s+(\d+): success=(\d)", path.read_text())
    return {int(seed): flag == "1" for seed, flag in found}


def wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return 100 * max(0.0, c - h), 100 * min(1.0, c + h)


def row(folder: Path) -> dict[str, object] | None:
    nonoise = folder / "nonoise.txt"
    if not nonoise.is_file() or not (folder / "train_log.csv").is_file():
        return None
    found = re.search(r"\((\d+)/(\d+)\)", nonoise.read_text().splitlines()[-1])
    if not found:
        return None
    k, n = int(found.group(1)), int(found.group(2))
    rows = list(csv.DictReader((folder / "train_log.csv").open()))
    train = [r for r in rows if r["split"] == "train"]
    val = [r for r in rows if r["split"] == "val"]
    # what the hinge adds to the optimised loss (loss - baseline); 0 where it is only logged (B, C)
    share = [(float(r["loss"]) - float(r["baseline_loss"])) / float(r["loss"])
             for r in train if r.get("baseline_loss") and float(r["loss"]) > 0]
    fit = "huber_loss" if val and val[-1].get("huber_loss") else "l1_loss"
    options = json.loads((folder / "run.json").read_text())["options"]
    return {"k": k, "n": n, "share": 100 * sum(share) / len(share) if share else 0.0,
            "val_fit": float(val[-1][fit]) if val else math.nan, "fit": fit.split("_")[0],
            "batch": options["batch_size"] or "8 (preset)",
            "lr": options["config_overrides"].get("optimizer_lr", "1e-4 (preset)"),
            "seed": options["seed"], "time": (folder / "time.txt").read_text().strip() if (folder / "time.txt").is_file() else ""}


def main() -> None:
    if "--copy" in sys.argv:
        copy_runs(Path(sys.argv[sys.argv.index("--copy") + 1]))
    lines = [
        "# The collapse control: every arm at the setting where the literal reading collapsed",
        "",
        "Generated by `python docs/results/collapse_control/make_page.py` from the files of each run copied",
        "here; the runs: `bash docs/results/collapse_control/run.sh` (800 steps from `checkpoints/act_compact`,",
        "the compact preset's batch 8 and lr 1e-4 unless a column says otherwise, one thread each, two at a",
        "time; then 50 episodes without noise in-process, seeds 2000–2049, the same for every run). The",
        "dataset was collected again by the script (`acorn collect --episodes 50`), so its frames may differ",
        "slightly from the ones the earlier arms were trained on (`acorn_measurement/README.md` §6).",
        "",
        "| run | objective | changed | batch | lr | seed | no noise: success [95 % Wilson] "
        "| hinge share of the training loss | final validation fit |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for folder in sorted(p for p in HERE.iterdir() if p.is_dir()):
        values = row(folder)
        if values is None:
            continue
        prefix = folder.name.rsplit("_s", 1)[0]
        objective, changed = ARMS.get(prefix, ("?", "?"))
        low, high = wilson(int(values["k"]), int(values["n"]))  # type: ignore[call-overload]
        lines.append(
            f"| {folder.name} | {objective} | {changed} | {values['batch']} | {values['lr']} | {values['seed']} | "
            f"{values['k']}/{values['n']} [{low:.0f}, {high:.0f}] | {values['share']:.2f} % | "
            f"{values['fit']} {values['val_fit']:.5f} |")
    lines += ["", "## Paired on the rollout seeds (McNemar's exact test; the same 50 seeds for every run)", "",
              "| pair | first only / second only | McNemar p |", "|---|---:|---:|"]
    for first, second in (("C_s7", "A_s7"), ("B_s7", "A_s7"), ("E_s7", "A_s7"), ("C_s7", "A_s8"),
                          ("A_s7", "A_lr1e-5_s7"), ("A_s7", "A_b32_s7")):
        a, b = successes(HERE / first), successes(HERE / second)
        if not a or not b:
            continue
        only_a = sum(a[k] and not b[k] for k in a if k in b)
        only_b = sum(b[k] and not a[k] for k in a if k in b)
        lines.append(f"| {first} → {second} | {only_a} / {only_b} | {mcnemar_exact(only_a, only_b):.2g} |")
    lines += ["", "## What it says", "", WHAT_IT_SAYS, ""]
    lines += ["", "Wall and CPU time of each fine-tune (`/usr/bin/time`, two runs sharing the two cores): `*/time.txt`.",
              "The converged start (`checkpoints/act_compact`) scores 47/50 on the same seeds.", ""]
    (HERE / "README.md").write_text("\n".join(lines))
    print(f"wrote {HERE / 'README.md'}")


if __name__ == "__main__":
    main()
