"""The config reference, generated from the schema: every key with its type, default, unit and description.

``rlc config schema`` prints :func:`reference_markdown`; the README's "Config reference" section is this text
between the markers ``<!-- config-reference:start -->`` and ``<!-- config-reference:end -->`` (a test fails
when they differ; regenerate with :func:`update_readme`).
"""

from __future__ import annotations

import math
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel

from rlc.experiments import schema
from rlc.experiments import sweepschema as sweep_schema
from rlc.robots.franka import schema as robot_schema

START, END = "<!-- config-reference:start -->", "<!-- config-reference:end -->"
SECTION_MODELS: list[tuple[str, type[BaseModel]]] = [
    ("plant", schema.TwoLinkPlantConfig), ("plant.parameters", schema.TwoLinkParametersConfig),
    ("plant", schema.NormalFormPlantConfig), ("plant", schema.SerialPlantConfig),
    ("partition", schema.TwoLinkPartitionConfig), ("partition", schema.NormalFormPartitionConfig),
    ("partition", schema.SerialPartitionConfig),
    ("trajectory", schema.SineCubedConfig), ("trajectory", schema.FourierConfig),
    ("controller", schema.RLCConfig), ("controller", schema.ILCConfig), ("controller", schema.ComputedTorqueConfig),
    ("controller", schema.AdaptiveConfig),
    ("run", schema.RunConfig), ("disturbance", schema.DisturbanceConfig), ("sensor", schema.SensorConfig),
    ("actuator", schema.ActuatorConfig),
]
"""Every table of a config and the model of its keys, in reference order."""
ROBOT_SECTION_MODELS: list[tuple[str, type[BaseModel]]] = [
    ("robot", robot_schema.RobotSection), ("partition", robot_schema.RobotPartitionSection),
    ("run", robot_schema.RobotRunSection), ("approach", robot_schema.ApproachSection),
    ("safety", robot_schema.SafetySection),
]
"""The tables of a robot config (``rlc robot run``) of its own; its ``[trajectory]`` and ``[controller]`` are an
experiment's."""
SWEEP_MODELS: list[tuple[str, type[BaseModel]]] = [
    ("sweep", sweep_schema.SweepSection), *((("sweep.random.<key>", model) for model in
                                            (sweep_schema.Uniform, sweep_schema.Normal, sweep_schema.LogUniform,
                                             sweep_schema.Choice))),
]
"""The ``[sweep]`` table of a sweep config (``rlc sweep``) and the distributions of its random keys."""


def type_name(annotation: Any) -> str:
    """A short readable name of a key's type: ``float``, ``list of float``, ``"sat" | "sgn"``, ``float or unset``."""
    origin = typing.get_origin(annotation)
    arguments = typing.get_args(annotation)
    if origin is Literal:
        return " \\| ".join(f'"{a}"' if isinstance(a, str) else str(a) for a in arguments)
    if origin is Annotated:
        return type_name(arguments[0])
    if origin in (Union, types.UnionType):
        members = [a for a in arguments if a is not type(None)]
        text = " or ".join(dict.fromkeys(type_name(a) for a in members))  # in order, each name once
        return f"{text} or unset" if len(members) < len(arguments) else text
    if origin in (list, tuple):
        return f"list of {type_name(arguments[0])}"
    if origin is dict:
        return f"table of {type_name(arguments[1])}"
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return "table"
    return getattr(annotation, "__name__", str(annotation))


def default_text(value: Any) -> str:
    """A default as it would be written in TOML (``unset`` for none)."""
    if value is None:
        return "unset"
    if isinstance(value, BaseModel):
        return "(table)"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float):
        return repr(value) if not math.isfinite(value) or abs(value) >= 1e-3 or value == 0 else f"{value:g}"
    if isinstance(value, dict):
        return "{}" if not value else "{ " + ", ".join(f"{k} = {default_text(v)}" for k, v in value.items()) + " }"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(default_text(v) for v in value) + "]"
    return str(value)


def _rows(model: type[BaseModel]) -> list[str]:
    rows = []
    for name, field in model.model_fields.items():
        if isinstance(field.default, BaseModel):
            continue  # a nested table has its own section
        extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
        description = (field.description or "").replace("|", "\\|")
        value = field.default_factory() if field.default_factory is not None else field.default
        default = "required" if field.is_required() else f"`{default_text(value)}`"
        rows.append(f"| `{name}` | {type_name(field.annotation)} | {default} | {extra.get('unit', '')} | "
                    f"{description} |")
    return rows


SELECTORS = ("kind", "distribution")
"""Keys that select which model a table is (shown in the table's title)."""


def _title(section: str, model: type[BaseModel]) -> str:
    for selector in SELECTORS:
        field = model.model_fields.get(selector)
        if field is not None:
            value = field.default if not field.is_required() else typing.get_args(field.annotation)[0]
            return f"`[{section}]` {selector} = \"{value}\""
    return f"`[{section}]`"


def _sections(models: list[tuple[str, type[BaseModel]]], header: list[str]) -> list[str]:
    lines = []
    for section, model in models:
        doc = " ".join((model.__doc__ or "").strip().split("\n\n")[0].split()).replace("``", "`")
        lines += [f"#### {_title(section, model)}", "", doc, "", *header, *_rows(model), ""]
    return lines


def reference_markdown() -> str:
    """The whole reference as Markdown: the top-level keys, then one table per section (and kind)."""
    header = ["| key | type | default | unit | description |", "|---|---|---|---|---|"]
    top = [row for row in _rows(schema.ExperimentConfig) if not row.startswith("| `cases`")]
    lines = ["#### top level", "", *header, *top,
             "| `cases` | table of tables | one case `main` | | `[cases.<name>]`: any of the sections below, "
             "overriding the base for that case |", ""]
    lines += _sections(SECTION_MODELS, header)
    robot_top = [row for row in _rows(robot_schema.RobotConfig) if row.startswith(("| `name`", "| `description`"))]
    lines += ["### Robot configs (`rlc robot run`)", "",
              "The tables below, and `[trajectory]` and `[controller]` as in an experiment config.", "",
              "#### top level", "", *header, *robot_top, "", *_sections(ROBOT_SECTION_MODELS, header)]
    lines += ["### Sweep configs (`rlc sweep`)", "",
              "An experiment config with a `[sweep]` table; the keys of `grid` and `random` are key paths of the "
              "swept case.", "", *_sections(SWEEP_MODELS, header)]
    return "\n".join(lines)


def readme_section(text: str) -> str:
    """The generated reference as it stands in a README's text (between the markers)."""
    start, end = text.index(START) + len(START), text.index(END)
    return text[start:end].strip("\n") + "\n"


def update_readme(path: str | Path) -> bool:
    """Replace the reference in the README at ``path`` with the generated one; True if it changed."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    start, end = text.index(START) + len(START), text.index(END)
    updated = text[:start] + "\n" + reference_markdown() + "\n" + text[end:]
    if updated != text:
        path.write_text(updated, encoding="utf-8")
    return updated != text
