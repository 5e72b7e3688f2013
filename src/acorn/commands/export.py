"""``acorn export SOURCE --lerobot OUT``: a checkpoint or a dataset in LeRobot's format."""

from __future__ import annotations

import argparse
from pathlib import Path

from acorn.errors import ConfigError


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "export", help="write a checkpoint or a dataset in LeRobot 0.4's format (docs/LEROBOT.md)",
        description="SOURCE is a policy checkpoint folder (ours or LeRobot's legacy format: it holds "
        "config.json) or a dataset folder (acorn collect's: it holds meta/info.json). A checkpoint becomes a "
        "LeRobot processor-format ACT checkpoint (ACTPolicy.from_pretrained and make_pre_post_processors load "
        "it); a dataset becomes LeRobot dataset format v3.0 (LeRobotDataset opens it). OUT must not exist.",
    )
    parser.add_argument("source", type=Path, metavar="SOURCE", help="checkpoint folder or dataset folder")
    parser.add_argument("--lerobot", type=Path, required=True, metavar="OUT",
                        help="LeRobot folder to create (refused if it exists)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    source: Path = args.source
    if args.lerobot.exists():
        raise ConfigError(f"{args.lerobot} exists already, not overwriting (choose another --lerobot folder)")
    if (source / "config.json").is_file():
        from acorn.policy.checkpoint import load_act_policy
        from acorn.policy.lerobot_export import save_lerobot_checkpoint

        out = save_lerobot_checkpoint(load_act_policy(source), args.lerobot)
        print(f"wrote a LeRobot ACT checkpoint (processor format, float32) to {out}")
        return 0
    if (source / "meta" / "info.json").is_file():
        from acorn.data.dataset import EpisodeDataset
        from acorn.data.lerobot_v3 import export_lerobot_dataset

        dataset = EpisodeDataset.open(source)
        out = export_lerobot_dataset(dataset, args.lerobot)
        print(f"wrote {len(dataset)} episodes ({dataset.num_frames} frames) as a LeRobot v3.0 dataset to {out}")
        return 0
    what = "does not exist" if not source.exists() else "holds neither config.json nor meta/info.json"
    raise ConfigError(f"{source} {what}: give a checkpoint folder (config.json + model.safetensors) or a "
                      "dataset folder written by acorn collect (meta/info.json)")
