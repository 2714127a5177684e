"""numpy structured dtypes with the C layout of the payloads, for bulk records.

``ESTIMATE_DTYPE`` has the field names, offsets and item size of ``Estimate`` (``messages/
README.md``: ``seq`` at 0, ``f_ex_n`` at 40, ..., 120 bytes), little-endian, so an array of it
is byte for byte a sequence of ``wec::Estimate.v1`` payloads: ``np.frombuffer(bytes(est),
ESTIMATE_DTYPE)`` and :func:`to_struct` convert both ways without changing a bit. The dtypes
are derived from the ctypes structures of :mod:`wec_client.messages`, the one definition.
"""

from __future__ import annotations

import ctypes
from typing import Dict, Iterable, Type, TypeVar

import numpy as np

from .messages import PAYLOADS, Estimate, EstimatorStatus, PlantTruth, SensorSample, fields_of

__all__ = [
    "dtype_of",
    "ESTIMATE_DTYPE",
    "SENSOR_SAMPLE_DTYPE",
    "PLANT_TRUTH_DTYPE",
    "ESTIMATOR_STATUS_DTYPE",
    "DTYPES",
    "to_array",
    "to_struct",
]

S = TypeVar("S", bound=ctypes.Structure)

_FORMATS = {ctypes.c_uint64: "<u8", ctypes.c_uint32: "<u4", ctypes.c_double: "<f8"}


def dtype_of(payload: Type[ctypes.Structure]) -> np.dtype:
    """The numpy structured dtype of a payload structure: the same field names, offsets and
    item size (explicit little-endian formats, as on the wire)."""
    names, formats, offsets = [], [], []
    for name, ctype in fields_of(payload):
        names.append(name)
        if hasattr(ctype, "_length_"):  # a fixed array: a numpy subarray of its elements
            formats.append((_FORMATS[ctype._type_], (ctype._length_,)))
        else:
            formats.append(_FORMATS[ctype])
        offsets.append(getattr(payload, name).offset)
    return np.dtype(
        {"names": names, "formats": formats, "offsets": offsets, "itemsize": ctypes.sizeof(payload)}
    )


#: ``Estimate`` (``wec::Estimate.v1``, 120 bytes) as a numpy structured dtype.
ESTIMATE_DTYPE: np.dtype = dtype_of(Estimate)
#: ``SensorSample`` (``wec::SensorSample.v1``, 48 bytes).
SENSOR_SAMPLE_DTYPE: np.dtype = dtype_of(SensorSample)
#: ``PlantTruth`` (``wec::PlantTruth.v2``, 80 bytes).
PLANT_TRUTH_DTYPE: np.dtype = dtype_of(PlantTruth)
#: ``EstimatorStatus`` (``wec::EstimatorStatus.v2``, 152 bytes).
ESTIMATOR_STATUS_DTYPE: np.dtype = dtype_of(EstimatorStatus)
#: The dtype of every payload structure.
DTYPES: Dict[Type[ctypes.Structure], np.dtype] = {t: dtype_of(t) for t in PAYLOADS}


def to_array(items: Iterable[ctypes.Structure], payload: Type[ctypes.Structure] = Estimate) -> np.ndarray:
    """A 1-d array of ``payload``'s dtype holding copies of ``items`` (structures of type
    ``payload``), bit for bit."""
    dtype = DTYPES[payload]
    chunks = []
    for item in items:
        if not isinstance(item, payload):
            raise TypeError(f"to_array: expected {payload.__name__}, got {type(item).__name__}")
        chunks.append(bytes(item))
    return np.frombuffer(b"".join(chunks), dtype=dtype).copy()


def to_struct(record: "np.void | np.ndarray", payload: Type[S] = Estimate) -> S:  # type: ignore[assignment]
    """The structure of type ``payload`` with the bytes of ``record`` (one element of an array of
    ``payload``'s dtype), bit for bit."""
    data = np.asarray(record)
    if data.dtype != DTYPES[payload] or data.size != 1:
        raise TypeError(
            f"to_struct: expected one record of the {payload.__name__} dtype, got {data.dtype} "
            f"with {data.size} elements"
        )
    return payload.from_buffer_copy(data.tobytes())
