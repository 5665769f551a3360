"""Tensors on the wire: shape + dtype + packed little-endian bytes, decoded with numpy.frombuffer
(one call, no Python loop per element)."""
import numpy as np

from ._proto import ferrogym_pb2 as pb

_DTYPES = {
    pb.DTYPE_FLOAT32: np.dtype("<f4"),
    pb.DTYPE_FLOAT64: np.dtype("<f8"),
    pb.DTYPE_UINT8: np.dtype("u1"),
    pb.DTYPE_UINT32: np.dtype("<u4"),
}


def decode(t: "pb.Tensor", as_bool: bool = False) -> np.ndarray:
    """The array a Tensor message holds (read-only view over the message bytes)."""
    if t.dtype == pb.DTYPE_UNSPECIFIED and not t.data and not t.shape:
        return np.zeros(0, dtype=bool if as_bool else np.float32)  # an absent tensor (no rows)
    dtype = _DTYPES.get(t.dtype)
    if dtype is None:
        raise ValueError(f"unknown tensor dtype {t.dtype}")
    a = np.frombuffer(t.data, dtype=dtype).reshape(tuple(t.shape))
    return a.astype(bool) if as_bool else a


def encode_f32(a) -> "pb.Tensor":
    """A float32 Tensor message of an array-like."""
    a = np.ascontiguousarray(a, dtype="<f4")
    return pb.Tensor(shape=list(a.shape), dtype=pb.DTYPE_FLOAT32, data=a.tobytes())
