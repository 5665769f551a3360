"""The record files of src/experiment/records.rs, as frozen dataclasses.

Each `load_*` reads one file and checks it against the dataclass: a key the dataclass does not
know, or a field missing from the file, is a `RecordError` naming the file and the path to the
field — so a change on the Rust side that Python does not mirror fails loudly (the tests read
files written by the current binary and the ones kept under results/).

| file | reader | dataclass |
|---|---|---|
| eval.json | `load_eval` | `EvalReport` |
| schedule.json | `load_schedule` | `ScheduleReport` |
| sessions.json of a schedule | `load_schedule_sessions` | `ScheduleSessions` |
| sessions.json of `train --sessions`, curves.json | `load_groups` | list of `GroupRecord` |
| study.json | `load_study` | `StudyReport` |
| behaviour.json | `load_behaviour` | `BehaviourReport` |

Files carry `format_version` (`FORMAT_VERSION` today; files written before versions read as 0).
NaN means are written as null and read here as `math.nan` where the Rust field is a plain number.
Env-specific parts (a scenario's `metrics`, an env config) stay plain dicts.
"""
from __future__ import annotations

import dataclasses
import json
import math
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

FORMAT_VERSION = 1


class RecordError(ValueError):
    """A record file does not have the shape its dataclass mirrors."""


def _field(**meta):
    """A required field with metadata: `nan_as_null=True` marks a number (or list of numbers)
    that the Rust side writes as null when NaN, read back here as NaN."""
    return dataclasses.field(metadata=meta)


@dataclass(frozen=True, kw_only=True)
class Summary:
    episodes: int
    mean_return: float
    std_return: float
    mean_length: float
    final_info_mean: list = _field(nan_as_null=True)


@dataclass(frozen=True, kw_only=True)
class EpisodeRecord:
    env: int
    episode_return: float
    length: int
    end_reason: str
    final_info: list


@dataclass(frozen=True, kw_only=True)
class ScenarioRecord:
    scenario: str
    config: dict
    summary: Summary
    metrics: Any
    episodes: list[EpisodeRecord]


@dataclass(frozen=True, kw_only=True)
class SweepRecord:
    key: str
    value: Any
    summary: Summary
    metrics: Any


@dataclass(frozen=True, kw_only=True)
class EvalReport:
    """eval.json."""

    env: str
    policy: str
    seed: int
    scenarios: list[ScenarioRecord]
    sweep: Optional[list[SweepRecord]]
    mujoco_library: Optional[str] = None
    format_version: int = 0


@dataclass(frozen=True, kw_only=True)
class StageEval:
    summary: Summary
    metrics: Any


@dataclass(frozen=True, kw_only=True)
class StageRecord:
    name: str
    phase: str
    dir: str
    hours: float
    end_hours: float
    steps: int
    episodes: int
    milestone: bool
    level_reached_after_h: Optional[float]
    eval: Optional[StageEval]


@dataclass(frozen=True, kw_only=True)
class ScheduleReport:
    """schedule.json."""

    env: str
    description: str
    hours: float
    level: Optional[float]
    stages: list[StageRecord]
    #: Absent in files older than the field.
    criterion_met_at_h: Optional[float] = None
    format_version: int = 0


@dataclass(frozen=True, kw_only=True)
class ScheduleSession:
    dir: str
    hours: float
    criterion_met_at_h: Optional[float]


@dataclass(frozen=True, kw_only=True)
class CurvePoint:
    hours: float
    mean: float = _field(nan_as_null=True)
    std: float = _field(nan_as_null=True)


@dataclass(frozen=True, kw_only=True)
class ScheduleSessions:
    """sessions.json of a schedule."""

    env: str
    description: str
    sessions: list[ScheduleSession]
    curve: list[CurvePoint]
    format_version: int = 0


@dataclass(frozen=True, kw_only=True)
class GroupRecord:
    """One group of sessions (sessions.json of `train --sessions`, curves.json, a study cell)."""

    label: str
    sessions: int
    final_binned_return_mean: Optional[float]
    final_binned_return_std: Optional[float]
    final_binned_return_per_session: list = _field(nan_as_null=True)
    cumulative_regret_mean: Optional[float]
    cumulative_regret_std: Optional[float]
    #: Absent in files older than the field.
    cumulative_regret_per_session: list = dataclasses.field(default_factory=list, metadata={"nan_as_null": True})
    level: float
    first_step_mean_reaches_level: Optional[float]
    #: Absent in files older than the field.
    first_step_reaching_level_per_session: list[Optional[float]] = dataclasses.field(default_factory=list)
    wall_s_mean: Optional[float]
    steps_per_s_mean: Optional[float]
    format_version: int = 0


@dataclass(frozen=True, kw_only=True)
class Interval:
    """An estimate with its bootstrap confidence interval (src/experiment/stats.rs)."""

    estimate: float
    low: float
    high: float


@dataclass(frozen=True, kw_only=True)
class CellStatistics:
    confidence: float
    resamples: int
    cumulative_regret: Optional[Interval]
    steps_to_level: Optional[Interval]
    sessions_never_reaching: int
    final_binned_return: Optional[Interval]
    wall_s: Optional[Interval]


@dataclass(frozen=True, kw_only=True)
class OutcomeComparison:
    outcome: str
    difference: Optional[Interval]
    ratio: Optional[Interval]
    p_value: Optional[float]
    sd_ratio: Optional[Interval]
    spread_p_value: Optional[float]
    sessions_to_decide: Optional[float]


@dataclass(frozen=True, kw_only=True)
class Comparison:
    """Two cells of a study that differ on one axis."""

    axis: str
    a: str
    a_label: str
    b: str
    b_label: str
    outcomes: list[OutcomeComparison]


@dataclass(frozen=True, kw_only=True)
class StudyCell:
    name: str
    labels: dict
    state: str
    sessions_planned: int
    sessions_finished: int
    stats: Optional[GroupRecord]
    #: Absent in files written before statistics.
    statistics: Optional[CellStatistics] = None


@dataclass(frozen=True, kw_only=True)
class StudyReport:
    """study.json."""

    study: str
    env: str
    level: float
    cells: list[StudyCell]
    #: Absent in files written before statistics.
    comparisons: list[Comparison] = dataclasses.field(default_factory=list)
    format_version: int = 0


@dataclass(frozen=True, kw_only=True)
class SelectedSession:
    path: str
    seed: int
    max_training_return: Optional[float]
    reason: str


@dataclass(frozen=True, kw_only=True)
class BehaviourSession:
    path: str
    seed: int
    max_training_return: Optional[float]
    trained_return_mean: Optional[float]


@dataclass(frozen=True, kw_only=True)
class BehaviourEpisodes:
    count: int
    seed: int
    returns: list = _field(nan_as_null=True)
    mean: float = _field(nan_as_null=True)
    std: float = _field(nan_as_null=True)
    steps: int


@dataclass(frozen=True, kw_only=True)
class AngleStats:
    mean: float = _field(nan_as_null=True)
    std: float = _field(nan_as_null=True)
    min: float = _field(nan_as_null=True)
    max: float = _field(nan_as_null=True)


@dataclass(frozen=True, kw_only=True)
class ForceRange:
    min: float = _field(nan_as_null=True)
    max: float = _field(nan_as_null=True)


@dataclass(frozen=True, kw_only=True)
class ActionStats:
    index: int
    bounds: list
    fraction_at_bound: float
    mean: float = _field(nan_as_null=True)


@dataclass(frozen=True, kw_only=True)
class JointRecord:
    name: str
    actuator: int
    range: Optional[list]
    angle: AngleStats
    torque_limit: Optional[list]
    force: ForceRange
    fraction_at_torque_limit: Optional[float]
    mean_abs_force_over_limit: Optional[float]
    action: Optional[ActionStats]


@dataclass(frozen=True, kw_only=True)
class BehaviourReport:
    """behaviour.json."""

    env: str
    env_config: dict
    run: str
    selected: SelectedSession
    sessions: list[BehaviourSession]
    select: str
    threshold: float
    threshold_reached: bool
    episodes: BehaviourEpisodes
    at_limit_rule: str
    joints_at_torque_limit: int
    joints_at_action_bound: Optional[int]
    joints: list[JointRecord]
    format_version: int = 0


def _build(tp, value, where: str, nan_as_null: bool = False):
    """`value` (parsed JSON) as type `tp`, checking dataclasses' keys on the way."""
    origin = typing.get_origin(tp)
    if tp is Any or tp is dict and isinstance(value, dict):
        return value
    if origin is typing.Union:  # Optional[X]
        if value is None:
            return None
        (inner,) = [a for a in typing.get_args(tp) if a is not type(None)]
        return _build(inner, value, where)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise RecordError(f"{where}: expected an object for {tp.__name__}, got {type(value).__name__}")
        hints = typing.get_type_hints(tp)
        fields = {f.name: f for f in dataclasses.fields(tp)}
        unknown = sorted(set(value) - set(fields))
        if unknown:
            raise RecordError(f"{where}: {tp.__name__} has no field(s) {unknown} (records.py is behind records.rs?)")
        kwargs = {}
        for name, f in fields.items():
            if name not in value:
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                    raise RecordError(f"{where}: {tp.__name__}.{name} is missing")
                continue
            kwargs[name] = _build(hints[name], value[name], f"{where}.{name}", f.metadata.get("nan_as_null", False))
        return tp(**kwargs)
    if origin is list or tp is list:
        if not isinstance(value, list):
            raise RecordError(f"{where}: expected a list, got {type(value).__name__}")
        (inner,) = typing.get_args(tp) or (Any,)
        if nan_as_null:
            return [math.nan if v is None else v for v in value]
        return [_build(inner, v, f"{where}[{i}]") for i, v in enumerate(value)]
    if tp is float:
        if value is None and nan_as_null:
            return math.nan
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise RecordError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if tp in (int, str, bool, dict):
        if not isinstance(value, tp) or (tp is int and isinstance(value, bool)):
            raise RecordError(f"{where}: expected {tp.__name__}, got {value!r}")
        return value
    raise RecordError(f"{where}: no rule for {tp!r}")


def _load(path, tp):
    path = Path(path)
    return _build(tp, json.loads(path.read_text()), str(path))


def load_eval(path) -> EvalReport:
    """eval.json."""
    return _load(path, EvalReport)


def load_schedule(path) -> ScheduleReport:
    """schedule.json."""
    return _load(path, ScheduleReport)


def load_schedule_sessions(path) -> ScheduleSessions:
    """sessions.json written by `train --schedule`."""
    return _load(path, ScheduleSessions)


def load_groups(path) -> list[GroupRecord]:
    """sessions.json written by `train --sessions`, or curves.json."""
    return _load(path, list[GroupRecord])


def load_study(path) -> StudyReport:
    """study.json."""
    return _load(path, StudyReport)


def load_behaviour(path) -> BehaviourReport:
    """behaviour.json."""
    return _load(path, BehaviourReport)
