"""Tensors on the wire: shape + dtype + packed little-endian bytes, decoded with numpy.frombuffer
(one call, no Python loop per element, no copy)."""
import numpy as np

from ._proto import ferrogym_pb2 as pb

_DTYPES = {
    pb.DTYPE_FLOAT32: np.dtype("<f4"),
    pb.DTYPE_FLOAT64: np.dtype("<f8"),
    pb.DTYPE_UINT8: np.dtype("u1"),
    pb.DTYPE_UINT32: np.dtype("<u4"),
}


_BOOL = np.dtype(bool)


def decode(t: "pb.Tensor", as_bool: bool = False) -> np.ndarray:
    """The array a Tensor message holds, as a read-only view over the message bytes. With
    `as_bool`, a uint8 tensor of 0/1 bytes (how booleans travel) is viewed as bool."""
    dtype = _DTYPES.get(t.dtype)
    if dtype is None:
        if t.dtype == pb.DTYPE_UNSPECIFIED and not t.data and not t.shape:
            return np.zeros(0, dtype=bool if as_bool else np.float32)  # an absent tensor (no rows)
        raise ValueError(f"unknown tensor dtype {t.dtype}")
    if as_bool:
        if t.dtype != pb.DTYPE_UINT8:
            raise ValueError(f"a boolean tensor travels as uint8, got dtype {t.dtype}")
        dtype = _BOOL
    a = np.frombuffer(t.data, dtype=dtype)
    shape = t.shape
    return a if len(shape) == 1 else a.reshape(tuple(shape))  # most tensors are [rows]


def encode_f32(a) -> "pb.Tensor":
    """A float32 Tensor message of an array-like."""
    a = np.ascontiguousarray(a, dtype="<f4")
    return pb.Tensor(shape=list(a.shape), dtype=pb.DTYPE_FLOAT32, data=a.tobytes())
