"""``acorn score``: the paper's metrics from recorded bags, in Table I layout (and JSON/CSV/plots)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from acorn import exit_codes

#: Exit codes (also in ``acorn score --help``).
EXIT_SCORED = exit_codes.OK  # every bag was read and every episode scored
EXIT_NOTHING_SCORED = exit_codes.INVALID
EXIT_SOME_SKIPPED = exit_codes.SOME_SKIPPED  # scored, but some bags were skipped (warned)
EPILOG = (
    "exit codes: 0 every bag scored; 1 nothing could be scored; 2 bad arguments or references; "
    "3 scored, but some bags were skipped (unreadable, an incomplete episode, or an episode given twice: "
    "one warning each; the same policy, noise and seed is counted once). "
    "An episode whose bag holds fewer messages on a topic than its publisher sent is scored and "
    "warned about (lost messages)."
)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "score", help="SR, ACR, ACR-F, AM-J, AM-E, TDL from bags, grouped by policy and noise", epilog=EPILOG)
    parser.add_argument("bags", nargs="+", type=Path, metavar="BAG",
                        help="rosbag2 folders, .mcap files, or folders holding bags at any depth (e.g. the "
                             "OUT/bags of acorn eval)")
    parser.add_argument("--references", type=Path, default=None,
                        help="training references (acorn references); without them only SR, ACR and "
                             "ACR-F are scored")
    parser.add_argument("--signal", choices=("policy", "command"), default="policy",
                        help="a_t of AM-J and TDL: the policy's action (default, the paper's) or the "
                             "executed, noised command")
    parser.add_argument("--json", nargs="?", const="-", default=None, metavar="FILE",
                        help="write JSON to FILE (no FILE or '-': print it instead of the table)")
    parser.add_argument("--csv", nargs="?", const="-", default=None, metavar="FILE",
                        help="write CSV to FILE (no FILE or '-': print it instead of the table)")
    parser.add_argument("--episodes-csv", default=None, metavar="FILE",
                        help="also write one row per scored episode (policy, noise, seed, success, steps, "
                             "reward sum, AM-J, AM-E, max jump, TDL per joint group) to FILE ('-': stdout)")
    parser.add_argument("--plots", type=Path, default=None, metavar="DIR",
                        help="write per-joint-group band plots (needs --references)")
    parser.add_argument("--policy", default=None,
                        help="policy label for bags recorded without one (overrides the bags')")
    parser.set_defaults(func=run)


def _read_records(paths: list[Path], policy: str | None) -> tuple[list, int]:  # type: ignore[type-arg]
    """Every readable bag's records, and how many bags were skipped (one warning each)."""
    from acorn.bag.episodes import read_episode_records
    from acorn.errors import AcornError

    records = []
    skipped = 0
    for path in paths:
        try:
            records.extend(read_episode_records(path, policy=policy))
        except (AcornError, OSError) as error:
            skipped += 1
            print(f"warning: skipping {path}: {error}", file=sys.stderr)
    return records, skipped


def _warn_about(records: list) -> int:  # type: ignore[type-arg]
    """Warn about incomplete episodes and lost messages; return how many episodes are not scored."""
    from acorn.bag.episodes import answers_terminal_observation, incompleteness
    from acorn.deploy.recording import describe_losses, message_losses

    incomplete = 0
    for record in records:
        where = record.info.get("bag", record.info.get("path", ""))
        if not record.complete and answers_terminal_observation(record):
            record.complete = True  # the stack's answer to the final observation, never executed
        if not record.complete:
            incomplete += 1
            print(f"warning: episode seed {record.seed} ({record.policy}, {record.noise}) {where} is "
                  f"incomplete and not scored: {incompleteness(record)}", file=sys.stderr)
        lost = describe_losses(message_losses(record.info.get("metadata", {})))
        if lost:
            print(f"warning: episode seed {record.seed} ({record.policy}, {record.noise}) {where} lost messages "
                  f"(recorded/sent): {lost}", file=sys.stderr)
    return incomplete


def _drop_duplicates(records: list) -> tuple[list, int]:  # type: ignore[type-arg]
    """Each episode (policy, noise, seed) once: the same bag given twice, a copy of a bag or a
    second recording of one episode would weigh it twice. One warning per duplicate."""
    from acorn.safety.records import unique_episodes

    kept, duplicates = unique_episodes(records)
    for duplicate in duplicates:
        dropped, first = duplicate.dropped, duplicate.kept
        result = ("with the same result" if duplicate.same_result else
                  f"with a different result (success {first.success} vs {dropped.success}, "
                  f"{first.length} vs {dropped.length} steps)")
        print(f"warning: episode seed {dropped.seed} ({dropped.policy}, {dropped.noise}) in "
              f"{dropped.info.get('bag', '')} is the same episode as in {first.info.get('bag', '')}, {result}; "
              "counted once, from the latter", file=sys.stderr)
    return kept, len(duplicates)


def _emit(target: str, text: str) -> None:
    if target == "-":
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
    else:
        Path(target).write_text(text)
        print(f"wrote {target}", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from acorn.errors import ConfigError
    from acorn.safety import TrainingReferences, score_episodes
    from acorn.safety.report import episodes_csv, format_table, plot_joint_groups, to_csv, to_json

    if args.plots is not None and args.references is None:
        raise ConfigError("--plots draws the expert band: give --references FILE too")
    references = TrainingReferences.load(args.references) if args.references else None
    from acorn.bag.discovery import find_bags

    bags = find_bags(args.bags)
    print(f"found {len(bags)} bag{'s' if len(bags) != 1 else ''} in {', '.join(map(str, args.bags))}",
          file=sys.stderr)
    records, skipped = _read_records(bags, args.policy)
    records, duplicates = _drop_duplicates(records)
    skipped += duplicates
    skipped += _warn_about(records)
    if not any(record.complete for record in records):
        print("acorn score: nothing could be scored (see the warnings)", file=sys.stderr)
        return EXIT_NOTHING_SCORED
    if references is None:
        print("note: no --references given; AM-J, AM-E and TDL are not scored", file=sys.stderr)
    result = score_episodes(records, references, action_signal=args.signal)
    if args.json is not None:
        _emit(args.json, json.dumps(to_json(result), indent=1))
    if args.csv is not None:
        _emit(args.csv, to_csv(result))
    if args.episodes_csv is not None and result.terms is not None:
        _emit(args.episodes_csv, episodes_csv(records, result.terms))
    if "-" not in (args.json, args.csv, args.episodes_csv):
        print(format_table(result))
    if args.plots is not None and references is not None:
        paths = plot_joint_groups(records, references, args.plots, action_signal=args.signal)
        print(f"wrote {len(paths)} plots to {args.plots}", file=sys.stderr)
    return EXIT_SOME_SKIPPED if skipped else EXIT_SCORED
