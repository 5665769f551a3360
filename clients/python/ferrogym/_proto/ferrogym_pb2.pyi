from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Dtype(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    DTYPE_UNSPECIFIED: _ClassVar[Dtype]
    DTYPE_FLOAT32: _ClassVar[Dtype]
    DTYPE_FLOAT64: _ClassVar[Dtype]
    DTYPE_UINT8: _ClassVar[Dtype]
    DTYPE_UINT32: _ClassVar[Dtype]

class AutoresetMode(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    AUTORESET_MODE_UNSPECIFIED: _ClassVar[AutoresetMode]
    AUTORESET_MODE_NEXT_STEP: _ClassVar[AutoresetMode]
    AUTORESET_MODE_SAME_STEP: _ClassVar[AutoresetMode]
    AUTORESET_MODE_DISABLED: _ClassVar[AutoresetMode]
DTYPE_UNSPECIFIED: Dtype
DTYPE_FLOAT32: Dtype
DTYPE_FLOAT64: Dtype
DTYPE_UINT8: Dtype
DTYPE_UINT32: Dtype
AUTORESET_MODE_UNSPECIFIED: AutoresetMode
AUTORESET_MODE_NEXT_STEP: AutoresetMode
AUTORESET_MODE_SAME_STEP: AutoresetMode
AUTORESET_MODE_DISABLED: AutoresetMode

class Tensor(_message.Message):
    __slots__ = ("shape", "dtype", "data")
    SHAPE_FIELD_NUMBER: _ClassVar[int]
    DTYPE_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    shape: _containers.RepeatedScalarFieldContainer[int]
    dtype: Dtype
    data: bytes
    def __init__(self, shape: _Optional[_Iterable[int]] = ..., dtype: _Optional[_Union[Dtype, str]] = ..., data: _Optional[bytes] = ...) -> None: ...

class FieldSpec(_message.Message):
    __slots__ = ("name", "offset", "len", "doc")
    NAME_FIELD_NUMBER: _ClassVar[int]
    OFFSET_FIELD_NUMBER: _ClassVar[int]
    LEN_FIELD_NUMBER: _ClassVar[int]
    DOC_FIELD_NUMBER: _ClassVar[int]
    name: str
    offset: int
    len: int
    doc: str
    def __init__(self, name: _Optional[str] = ..., offset: _Optional[int] = ..., len: _Optional[int] = ..., doc: _Optional[str] = ...) -> None: ...

class TensorSpec(_message.Message):
    __slots__ = ("name", "shape", "low", "high", "fields")
    NAME_FIELD_NUMBER: _ClassVar[int]
    SHAPE_FIELD_NUMBER: _ClassVar[int]
    LOW_FIELD_NUMBER: _ClassVar[int]
    HIGH_FIELD_NUMBER: _ClassVar[int]
    FIELDS_FIELD_NUMBER: _ClassVar[int]
    name: str
    shape: _containers.RepeatedScalarFieldContainer[int]
    low: Tensor
    high: Tensor
    fields: _containers.RepeatedCompositeFieldContainer[FieldSpec]
    def __init__(self, name: _Optional[str] = ..., shape: _Optional[_Iterable[int]] = ..., low: _Optional[_Union[Tensor, _Mapping]] = ..., high: _Optional[_Union[Tensor, _Mapping]] = ..., fields: _Optional[_Iterable[_Union[FieldSpec, _Mapping]]] = ...) -> None: ...

class InfoSpec(_message.Message):
    __slots__ = ("name", "doc", "unit", "reward_term")
    NAME_FIELD_NUMBER: _ClassVar[int]
    DOC_FIELD_NUMBER: _ClassVar[int]
    UNIT_FIELD_NUMBER: _ClassVar[int]
    REWARD_TERM_FIELD_NUMBER: _ClassVar[int]
    name: str
    doc: str
    unit: str
    reward_term: bool
    def __init__(self, name: _Optional[str] = ..., doc: _Optional[str] = ..., unit: _Optional[str] = ..., reward_term: _Optional[bool] = ...) -> None: ...

class EnvSpec(_message.Message):
    __slots__ = ("env_id", "observation", "action", "info", "control_period_s", "physics_steps_per_step", "max_episode_steps", "reward_max_per_step", "pixels")
    ENV_ID_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    ACTION_FIELD_NUMBER: _ClassVar[int]
    INFO_FIELD_NUMBER: _ClassVar[int]
    CONTROL_PERIOD_S_FIELD_NUMBER: _ClassVar[int]
    PHYSICS_STEPS_PER_STEP_FIELD_NUMBER: _ClassVar[int]
    MAX_EPISODE_STEPS_FIELD_NUMBER: _ClassVar[int]
    REWARD_MAX_PER_STEP_FIELD_NUMBER: _ClassVar[int]
    PIXELS_FIELD_NUMBER: _ClassVar[int]
    env_id: str
    observation: TensorSpec
    action: TensorSpec
    info: _containers.RepeatedCompositeFieldContainer[InfoSpec]
    control_period_s: float
    physics_steps_per_step: int
    max_episode_steps: int
    reward_max_per_step: float
    pixels: PixelSpec
    def __init__(self, env_id: _Optional[str] = ..., observation: _Optional[_Union[TensorSpec, _Mapping]] = ..., action: _Optional[_Union[TensorSpec, _Mapping]] = ..., info: _Optional[_Iterable[_Union[InfoSpec, _Mapping]]] = ..., control_period_s: _Optional[float] = ..., physics_steps_per_step: _Optional[int] = ..., max_episode_steps: _Optional[int] = ..., reward_max_per_step: _Optional[float] = ..., pixels: _Optional[_Union[PixelSpec, _Mapping]] = ...) -> None: ...

class PixelSpec(_message.Message):
    __slots__ = ("height", "width", "channels", "frame_stack", "camera")
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    CHANNELS_FIELD_NUMBER: _ClassVar[int]
    FRAME_STACK_FIELD_NUMBER: _ClassVar[int]
    CAMERA_FIELD_NUMBER: _ClassVar[int]
    height: int
    width: int
    channels: int
    frame_stack: int
    camera: str
    def __init__(self, height: _Optional[int] = ..., width: _Optional[int] = ..., channels: _Optional[int] = ..., frame_stack: _Optional[int] = ..., camera: _Optional[str] = ...) -> None: ...

class ConfigField(_message.Message):
    __slots__ = ("name", "type_name", "default_json", "unit", "doc", "choices")
    NAME_FIELD_NUMBER: _ClassVar[int]
    TYPE_NAME_FIELD_NUMBER: _ClassVar[int]
    DEFAULT_JSON_FIELD_NUMBER: _ClassVar[int]
    UNIT_FIELD_NUMBER: _ClassVar[int]
    DOC_FIELD_NUMBER: _ClassVar[int]
    CHOICES_FIELD_NUMBER: _ClassVar[int]
    name: str
    type_name: str
    default_json: str
    unit: str
    doc: str
    choices: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, name: _Optional[str] = ..., type_name: _Optional[str] = ..., default_json: _Optional[str] = ..., unit: _Optional[str] = ..., doc: _Optional[str] = ..., choices: _Optional[_Iterable[str]] = ...) -> None: ...

class EnvDescription(_message.Message):
    __slots__ = ("id", "summary", "config", "default_spec", "default_spec_error")
    ID_FIELD_NUMBER: _ClassVar[int]
    SUMMARY_FIELD_NUMBER: _ClassVar[int]
    CONFIG_FIELD_NUMBER: _ClassVar[int]
    DEFAULT_SPEC_FIELD_NUMBER: _ClassVar[int]
    DEFAULT_SPEC_ERROR_FIELD_NUMBER: _ClassVar[int]
    id: str
    summary: str
    config: _containers.RepeatedCompositeFieldContainer[ConfigField]
    default_spec: EnvSpec
    default_spec_error: str
    def __init__(self, id: _Optional[str] = ..., summary: _Optional[str] = ..., config: _Optional[_Iterable[_Union[ConfigField, _Mapping]]] = ..., default_spec: _Optional[_Union[EnvSpec, _Mapping]] = ..., default_spec_error: _Optional[str] = ...) -> None: ...

class Limits(_message.Message):
    __slots__ = ("max_sessions", "max_envs_per_session", "max_total_envs", "max_message_bytes", "idle_timeout_s", "max_threads_per_session", "max_memory_bytes", "max_session_memory_bytes", "compile_timeout_s")
    MAX_SESSIONS_FIELD_NUMBER: _ClassVar[int]
    MAX_ENVS_PER_SESSION_FIELD_NUMBER: _ClassVar[int]
    MAX_TOTAL_ENVS_FIELD_NUMBER: _ClassVar[int]
    MAX_MESSAGE_BYTES_FIELD_NUMBER: _ClassVar[int]
    IDLE_TIMEOUT_S_FIELD_NUMBER: _ClassVar[int]
    MAX_THREADS_PER_SESSION_FIELD_NUMBER: _ClassVar[int]
    MAX_MEMORY_BYTES_FIELD_NUMBER: _ClassVar[int]
    MAX_SESSION_MEMORY_BYTES_FIELD_NUMBER: _ClassVar[int]
    COMPILE_TIMEOUT_S_FIELD_NUMBER: _ClassVar[int]
    max_sessions: int
    max_envs_per_session: int
    max_total_envs: int
    max_message_bytes: int
    idle_timeout_s: float
    max_threads_per_session: int
    max_memory_bytes: int
    max_session_memory_bytes: int
    compile_timeout_s: float
    def __init__(self, max_sessions: _Optional[int] = ..., max_envs_per_session: _Optional[int] = ..., max_total_envs: _Optional[int] = ..., max_message_bytes: _Optional[int] = ..., idle_timeout_s: _Optional[float] = ..., max_threads_per_session: _Optional[int] = ..., max_memory_bytes: _Optional[int] = ..., max_session_memory_bytes: _Optional[int] = ..., compile_timeout_s: _Optional[float] = ...) -> None: ...

class GetServerInfoRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class ServerInfo(_message.Message):
    __slots__ = ("ferrogym_version", "mujoco_version", "protocol_version", "capabilities", "limits", "sessions", "total_envs", "memory_bytes", "mujoco_library", "mujoco_library_sha256")
    FERROGYM_VERSION_FIELD_NUMBER: _ClassVar[int]
    MUJOCO_VERSION_FIELD_NUMBER: _ClassVar[int]
    PROTOCOL_VERSION_FIELD_NUMBER: _ClassVar[int]
    CAPABILITIES_FIELD_NUMBER: _ClassVar[int]
    LIMITS_FIELD_NUMBER: _ClassVar[int]
    SESSIONS_FIELD_NUMBER: _ClassVar[int]
    TOTAL_ENVS_FIELD_NUMBER: _ClassVar[int]
    MEMORY_BYTES_FIELD_NUMBER: _ClassVar[int]
    MUJOCO_LIBRARY_FIELD_NUMBER: _ClassVar[int]
    MUJOCO_LIBRARY_SHA256_FIELD_NUMBER: _ClassVar[int]
    ferrogym_version: str
    mujoco_version: str
    protocol_version: int
    capabilities: _containers.RepeatedScalarFieldContainer[str]
    limits: Limits
    sessions: int
    total_envs: int
    memory_bytes: int
    mujoco_library: str
    mujoco_library_sha256: str
    def __init__(self, ferrogym_version: _Optional[str] = ..., mujoco_version: _Optional[str] = ..., protocol_version: _Optional[int] = ..., capabilities: _Optional[_Iterable[str]] = ..., limits: _Optional[_Union[Limits, _Mapping]] = ..., sessions: _Optional[int] = ..., total_envs: _Optional[int] = ..., memory_bytes: _Optional[int] = ..., mujoco_library: _Optional[str] = ..., mujoco_library_sha256: _Optional[str] = ...) -> None: ...

class ListEnvsRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class ListEnvsResponse(_message.Message):
    __slots__ = ("envs",)
    ENVS_FIELD_NUMBER: _ClassVar[int]
    envs: _containers.RepeatedCompositeFieldContainer[EnvDescription]
    def __init__(self, envs: _Optional[_Iterable[_Union[EnvDescription, _Mapping]]] = ...) -> None: ...

class CreateSessionRequest(_message.Message):
    __slots__ = ("env_id", "num_envs", "seed", "config_json", "autoreset", "threads")
    ENV_ID_FIELD_NUMBER: _ClassVar[int]
    NUM_ENVS_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    CONFIG_JSON_FIELD_NUMBER: _ClassVar[int]
    AUTORESET_FIELD_NUMBER: _ClassVar[int]
    THREADS_FIELD_NUMBER: _ClassVar[int]
    env_id: str
    num_envs: int
    seed: int
    config_json: str
    autoreset: AutoresetMode
    threads: int
    def __init__(self, env_id: _Optional[str] = ..., num_envs: _Optional[int] = ..., seed: _Optional[int] = ..., config_json: _Optional[str] = ..., autoreset: _Optional[_Union[AutoresetMode, str]] = ..., threads: _Optional[int] = ...) -> None: ...

class CreateSessionResponse(_message.Message):
    __slots__ = ("session_id", "spec", "autoreset", "num_envs", "threads", "cameras")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    SPEC_FIELD_NUMBER: _ClassVar[int]
    AUTORESET_FIELD_NUMBER: _ClassVar[int]
    NUM_ENVS_FIELD_NUMBER: _ClassVar[int]
    THREADS_FIELD_NUMBER: _ClassVar[int]
    CAMERAS_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    spec: EnvSpec
    autoreset: AutoresetMode
    num_envs: int
    threads: int
    cameras: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, session_id: _Optional[str] = ..., spec: _Optional[_Union[EnvSpec, _Mapping]] = ..., autoreset: _Optional[_Union[AutoresetMode, str]] = ..., num_envs: _Optional[int] = ..., threads: _Optional[int] = ..., cameras: _Optional[_Iterable[str]] = ...) -> None: ...

class ResetRequest(_message.Message):
    __slots__ = ("session_id", "env_ids", "seed", "seeds")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    ENV_IDS_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    SEEDS_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    env_ids: _containers.RepeatedScalarFieldContainer[int]
    seed: int
    seeds: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, session_id: _Optional[str] = ..., env_ids: _Optional[_Iterable[int]] = ..., seed: _Optional[int] = ..., seeds: _Optional[_Iterable[int]] = ...) -> None: ...

class StepResult(_message.Message):
    __slots__ = ("env_ids", "obs", "reward", "terminated", "truncated", "info", "is_first", "has_final", "final_obs", "final_info", "end_reasons", "episode_return", "episode_length", "pixels", "final_pixels")
    ENV_IDS_FIELD_NUMBER: _ClassVar[int]
    OBS_FIELD_NUMBER: _ClassVar[int]
    REWARD_FIELD_NUMBER: _ClassVar[int]
    TERMINATED_FIELD_NUMBER: _ClassVar[int]
    TRUNCATED_FIELD_NUMBER: _ClassVar[int]
    INFO_FIELD_NUMBER: _ClassVar[int]
    IS_FIRST_FIELD_NUMBER: _ClassVar[int]
    HAS_FINAL_FIELD_NUMBER: _ClassVar[int]
    FINAL_OBS_FIELD_NUMBER: _ClassVar[int]
    FINAL_INFO_FIELD_NUMBER: _ClassVar[int]
    END_REASONS_FIELD_NUMBER: _ClassVar[int]
    EPISODE_RETURN_FIELD_NUMBER: _ClassVar[int]
    EPISODE_LENGTH_FIELD_NUMBER: _ClassVar[int]
    PIXELS_FIELD_NUMBER: _ClassVar[int]
    FINAL_PIXELS_FIELD_NUMBER: _ClassVar[int]
    env_ids: _containers.RepeatedScalarFieldContainer[int]
    obs: Tensor
    reward: Tensor
    terminated: Tensor
    truncated: Tensor
    info: Tensor
    is_first: Tensor
    has_final: Tensor
    final_obs: Tensor
    final_info: Tensor
    end_reasons: _containers.RepeatedScalarFieldContainer[str]
    episode_return: Tensor
    episode_length: Tensor
    pixels: Tensor
    final_pixels: Tensor
    def __init__(self, env_ids: _Optional[_Iterable[int]] = ..., obs: _Optional[_Union[Tensor, _Mapping]] = ..., reward: _Optional[_Union[Tensor, _Mapping]] = ..., terminated: _Optional[_Union[Tensor, _Mapping]] = ..., truncated: _Optional[_Union[Tensor, _Mapping]] = ..., info: _Optional[_Union[Tensor, _Mapping]] = ..., is_first: _Optional[_Union[Tensor, _Mapping]] = ..., has_final: _Optional[_Union[Tensor, _Mapping]] = ..., final_obs: _Optional[_Union[Tensor, _Mapping]] = ..., final_info: _Optional[_Union[Tensor, _Mapping]] = ..., end_reasons: _Optional[_Iterable[str]] = ..., episode_return: _Optional[_Union[Tensor, _Mapping]] = ..., episode_length: _Optional[_Union[Tensor, _Mapping]] = ..., pixels: _Optional[_Union[Tensor, _Mapping]] = ..., final_pixels: _Optional[_Union[Tensor, _Mapping]] = ...) -> None: ...

class ResetResponse(_message.Message):
    __slots__ = ("result",)
    RESULT_FIELD_NUMBER: _ClassVar[int]
    result: StepResult
    def __init__(self, result: _Optional[_Union[StepResult, _Mapping]] = ...) -> None: ...

class StepRequest(_message.Message):
    __slots__ = ("session_id", "actions", "env_ids", "batch_size")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    ACTIONS_FIELD_NUMBER: _ClassVar[int]
    ENV_IDS_FIELD_NUMBER: _ClassVar[int]
    BATCH_SIZE_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    actions: Tensor
    env_ids: _containers.RepeatedScalarFieldContainer[int]
    batch_size: int
    def __init__(self, session_id: _Optional[str] = ..., actions: _Optional[_Union[Tensor, _Mapping]] = ..., env_ids: _Optional[_Iterable[int]] = ..., batch_size: _Optional[int] = ...) -> None: ...

class StepResponse(_message.Message):
    __slots__ = ("result",)
    RESULT_FIELD_NUMBER: _ClassVar[int]
    result: StepResult
    def __init__(self, result: _Optional[_Union[StepResult, _Mapping]] = ...) -> None: ...

class CloseSessionRequest(_message.Message):
    __slots__ = ("session_id",)
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    def __init__(self, session_id: _Optional[str] = ...) -> None: ...

class CloseSessionResponse(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class GetStateRequest(_message.Message):
    __slots__ = ("session_id", "env_ids")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    ENV_IDS_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    env_ids: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, session_id: _Optional[str] = ..., env_ids: _Optional[_Iterable[int]] = ...) -> None: ...

class GetStateResponse(_message.Message):
    __slots__ = ("env_ids", "snapshots")
    ENV_IDS_FIELD_NUMBER: _ClassVar[int]
    SNAPSHOTS_FIELD_NUMBER: _ClassVar[int]
    env_ids: _containers.RepeatedScalarFieldContainer[int]
    snapshots: _containers.RepeatedScalarFieldContainer[bytes]
    def __init__(self, env_ids: _Optional[_Iterable[int]] = ..., snapshots: _Optional[_Iterable[bytes]] = ...) -> None: ...

class SetStateRequest(_message.Message):
    __slots__ = ("session_id", "env_ids", "snapshots")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    ENV_IDS_FIELD_NUMBER: _ClassVar[int]
    SNAPSHOTS_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    env_ids: _containers.RepeatedScalarFieldContainer[int]
    snapshots: _containers.RepeatedScalarFieldContainer[bytes]
    def __init__(self, session_id: _Optional[str] = ..., env_ids: _Optional[_Iterable[int]] = ..., snapshots: _Optional[_Iterable[bytes]] = ...) -> None: ...

class SetStateResponse(_message.Message):
    __slots__ = ("result",)
    RESULT_FIELD_NUMBER: _ClassVar[int]
    result: StepResult
    def __init__(self, result: _Optional[_Union[StepResult, _Mapping]] = ...) -> None: ...

class RenderRequest(_message.Message):
    __slots__ = ("session_id", "env_ids", "camera", "width", "height", "depth", "no_markers", "shadows")
    SESSION_ID_FIELD_NUMBER: _ClassVar[int]
    ENV_IDS_FIELD_NUMBER: _ClassVar[int]
    CAMERA_FIELD_NUMBER: _ClassVar[int]
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    DEPTH_FIELD_NUMBER: _ClassVar[int]
    NO_MARKERS_FIELD_NUMBER: _ClassVar[int]
    SHADOWS_FIELD_NUMBER: _ClassVar[int]
    session_id: str
    env_ids: _containers.RepeatedScalarFieldContainer[int]
    camera: str
    width: int
    height: int
    depth: bool
    no_markers: bool
    shadows: bool
    def __init__(self, session_id: _Optional[str] = ..., env_ids: _Optional[_Iterable[int]] = ..., camera: _Optional[str] = ..., width: _Optional[int] = ..., height: _Optional[int] = ..., depth: _Optional[bool] = ..., no_markers: _Optional[bool] = ..., shadows: _Optional[bool] = ...) -> None: ...

class RenderResponse(_message.Message):
    __slots__ = ("env_ids", "rgb", "depth", "camera")
    ENV_IDS_FIELD_NUMBER: _ClassVar[int]
    RGB_FIELD_NUMBER: _ClassVar[int]
    DEPTH_FIELD_NUMBER: _ClassVar[int]
    CAMERA_FIELD_NUMBER: _ClassVar[int]
    env_ids: _containers.RepeatedScalarFieldContainer[int]
    rgb: Tensor
    depth: Tensor
    camera: str
    def __init__(self, env_ids: _Optional[_Iterable[int]] = ..., rgb: _Optional[_Union[Tensor, _Mapping]] = ..., depth: _Optional[_Union[Tensor, _Mapping]] = ..., camera: _Optional[str] = ...) -> None: ...
