"""``acorn references``: extract the safety metrics' training references from a dataset."""

from __future__ import annotations

import argparse
from pathlib import Path

from acorn.data.references import DEFAULT_MIN_HALF_WIDTH, DEFAULT_Z


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "references", help="training actions, EE positions and joint bands for AM-J / AM-E / TDL")
    parser.add_argument("dataset", type=Path, help="dataset folder written by acorn collect")
    parser.add_argument("--out", type=Path, required=True, help="references file to write (.safetensors)")
    parser.add_argument("--z", type=float, default=DEFAULT_Z,
                        help=f"band half width in standard deviations (default {DEFAULT_Z})")
    parser.add_argument("--min-half-width", type=float, default=DEFAULT_MIN_HALF_WIDTH,
                        help=f"smallest band half width [rad] (default {DEFAULT_MIN_HALF_WIDTH})")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from acorn.data.dataset import EpisodeDataset
    from acorn.data.references import TrainingReferences

    dataset = EpisodeDataset.open(args.dataset)
    references = TrainingReferences.from_dataset(dataset, z=args.z, min_half_width=args.min_half_width)
    path = references.save(args.out, overwrite=args.overwrite)
    print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB): {references.actions.shape[0]} actions, "
          f"{references.ee_positions.shape[0]} EE samples, joint bands over "
          f"{references.band_length} steps from {references.metadata['episodes']} episodes "
          f"(z {args.z}, min half width {args.min_half_width})")
    return 0
