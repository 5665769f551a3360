"""Reading what ferrogym's experiment layer writes: `records` mirrors src/experiment/records.rs
(eval.json, schedule.json, sessions.json, curves.json, study.json, behaviour.json) as frozen
dataclasses, checked field for field when a file is read."""
from .records import (  # noqa: F401
    FORMAT_VERSION,
    BehaviourReport,
    EvalReport,
    GroupRecord,
    ScheduleReport,
    ScheduleSessions,
    StudyReport,
    load_behaviour,
    load_eval,
    load_groups,
    load_schedule,
    load_schedule_sessions,
    load_study,
)
