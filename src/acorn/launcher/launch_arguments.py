"""The launch file's arguments: :class:`~acorn.launcher.config.RunConfig`'s fields that shape the
nodes, as text (``ros2 launch <the ROS package> acorn.launch.py NAME:=VALUE``), with RunConfig's defaults
and its checks."""

from __future__ import annotations

from dataclasses import fields
from pathlib import Path
from typing import Final

from acorn.errors import ConfigError
from acorn.launcher.config import RunConfig

#: RunConfig's fields the launch file takes as arguments (``ros2 launch <the ROS package>
#: acorn.launch.py NAME:=VALUE``): the options of ``acorn run`` that shape the nodes.
LAUNCH_FIELDS: Final = ("policy", "task", "noise", "mode", "seed", "image_size", "max_steps", "record", "bag_dir", "references",
                        "image_period", "cpu_threads", "namespace", "realtime_priority", "background_nice",
                        "background_scheduler", "time_slice_ms", "margin_steps", "render")


def _launch_arguments() -> dict[str, str]:
    """Each launch argument's description, from its field's option help (the image size as two
    arguments; a field that may be None takes "" for it)."""
    import typing

    hints = typing.get_type_hints(RunConfig)
    described: dict[str, str] = {}
    for spec in fields(RunConfig):
        if spec.name not in LAUNCH_FIELDS:
            continue
        text = spec.metadata["option"].help
        if spec.name == "image_size":
            described["image_height"], described["image_width"] = "camera frame height [px]", "camera frame width [px]"
        elif spec.name == "record":
            described["record"] = "start the safety monitor, which writes a bag per episode (true/false)"
        elif hints[spec.name] is bool:
            described[spec.name] = f"{text} (true/false)"
        else:
            optional = type(None) in typing.get_args(hints[spec.name])
            described[spec.name] = f"{text}; empty: none" if optional else text
    return described


#: The launch file's arguments and their descriptions, with RunConfig's defaults (""
#: stands for None).
LAUNCH_ARGUMENTS: Final[dict[str, str]] = _launch_arguments()


def launch_defaults() -> dict[str, str]:
    """The launch arguments' defaults, as text: RunConfig's."""
    config = RunConfig()
    def optional(value: object) -> str:
        return "" if value is None else str(value)

    text = {
        "policy": config.policy, "task": config.task, "noise": config.noise, "mode": config.mode, "seed": str(config.seed),
        "image_height": str(config.image_size[0]), "image_width": str(config.image_size[1]),
        "max_steps": str(config.max_steps), "record": str(config.record).lower(), "bag_dir": str(config.bag_dir),
        "references": optional(config.references), "image_period": optional(config.image_period),
        "cpu_threads": optional(config.cpu_threads), "namespace": config.namespace,
        "realtime_priority": str(config.realtime_priority), "background_nice": str(config.background_nice),
        "background_scheduler": config.background_scheduler, "time_slice_ms": str(config.time_slice_ms),
        "margin_steps": str(config.margin_steps), "render": config.render,
    }
    assert set(text) == set(LAUNCH_ARGUMENTS)
    return text


def run_config_from_launch(values: dict[str, str]) -> RunConfig:
    """The RunConfig of launch arguments given as text (missing ones take their defaults).

    Raises:
        ConfigError: an unknown argument, a value that is not of its type, or one RunConfig refuses.
    """
    unknown = sorted(set(values) - set(LAUNCH_ARGUMENTS))
    if unknown:
        raise ConfigError(f"unknown launch argument(s) {', '.join(unknown)}; the arguments are: {', '.join(LAUNCH_ARGUMENTS)}")
    text = {**launch_defaults(), **values}

    def integer(name: str) -> int:
        try:
            return int(text[name].strip())
        except ValueError:
            raise ConfigError(f"launch argument {name}:={text[name].strip()!r} is not an integer") from None

    def number(name: str) -> float:
        try:
            return float(text[name].strip())
        except ValueError:
            raise ConfigError(f"launch argument {name}:={text[name].strip()!r} is not a number") from None

    def optional_integer(name: str) -> int | None:
        return integer(name) if text[name].strip() else None

    def boolean(name: str) -> bool:
        value = text[name].strip().lower()
        if value not in ("true", "false"):
            raise ConfigError(f"launch argument {name}:={text[name]!r} must be true or false")
        return value == "true"

    return RunConfig(
        policy=text["policy"], task=text["task"].strip(), noise=text["noise"], seed=integer("seed"),
        mode=text["mode"],  # type: ignore[arg-type]  # RunConfig checks it
        image_size=(integer("image_height"), integer("image_width")),
        max_steps=integer("max_steps"), record=boolean("record"), bag_dir=Path(text["bag_dir"]),
        references=Path(text["references"]) if text["references"].strip() else None,
        image_period=optional_integer("image_period"), cpu_threads=optional_integer("cpu_threads"),
        namespace=text["namespace"], realtime_priority=integer("realtime_priority"),
        background_nice=integer("background_nice"),
        background_scheduler=text["background_scheduler"].strip(),  # type: ignore[arg-type]  # RunConfig checks it
        time_slice_ms=number("time_slice_ms"), margin_steps=integer("margin_steps"),
        render=text["render"].strip(),  # type: ignore[arg-type]  # RunConfig checks it
    )
