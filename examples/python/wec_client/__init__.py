"""``wec_client``: a Python client of the WEC estimation service over iceoryx2 0.10.0.

* :class:`Deployment` (``Deployment(prefix="wec_")``, a context manager): an iceoryx2 node in
  the deployment; ``deployment.estimates(wec=0, filter="ekf", timeout=None)`` and
  ``deployment.status(...)`` iterate estimates and heartbeats, ``deployment.sensor_publisher(wec)``
  publishes sensor samples, ``deployment.collect_estimates(n)`` returns a numpy array.
* Wave farms (``wec-estimator --wake farm``): ``deployment.farm_estimates(filter="ekf")``
  iterates the estimate batches (one ``ESTIMATE_DTYPE`` array per batch, a row per WEC),
  ``deployment.farm_sensor_publisher(wecs=[...])`` publishes sensor batches.
* :mod:`wec_client.messages`: the payloads (ctypes), type names, flags, service names, QoS.
* :mod:`wec_client.arrays`: numpy structured dtypes with the C layout (``ESTIMATE_DTYPE``).
* :mod:`wec_client.formats`: the estimates CSV exactly as ``wec-record`` writes it.

    from wec_client import Deployment

    with Deployment("wec_") as deployment:
        for est in deployment.estimates(wec=0, filter="ekf", timeout=5.0):
            print(est.seq, est.f_ex_n, est.v_mps)
"""

from .arrays import (
    DTYPES,
    ESTIMATE_DTYPE,
    ESTIMATOR_STATUS_DTYPE,
    PLANT_TRUTH_DTYPE,
    SENSOR_SAMPLE_DTYPE,
    dtype_of,
    to_array,
    to_struct,
)
from .deployment import (
    WAIT_SLICE_S,
    Deployment,
    FarmSensorPublisher,
    FarmStream,
    SensorPublisher,
    ServiceOpenError,
    Stream,
    WecClientError,
    WecTimeoutError,
    monotonic_ns,
)
from .formats import (
    CSV_HEADER,
    ESTIMATE_CSV_COLUMNS,
    EstimateCsvWriter,
    estimate_csv_row,
    rust_f64,
    t_s_text,
    write_estimates_csv,
)
from .messages import *  # noqa: F401,F403  (the wire contract: payloads, flags, names, QoS)
from .messages import __all__ as _messages_all

__version__ = "0.1.0"

__all__ = [
    "Deployment",
    "Stream",
    "SensorPublisher",
    "FarmStream",
    "FarmSensorPublisher",
    "WecClientError",
    "ServiceOpenError",
    "WecTimeoutError",
    "WAIT_SLICE_S",
    "monotonic_ns",
    "DTYPES",
    "ESTIMATE_DTYPE",
    "ESTIMATOR_STATUS_DTYPE",
    "PLANT_TRUTH_DTYPE",
    "SENSOR_SAMPLE_DTYPE",
    "dtype_of",
    "to_array",
    "to_struct",
    "CSV_HEADER",
    "ESTIMATE_CSV_COLUMNS",
    "EstimateCsvWriter",
    "estimate_csv_row",
    "rust_f64",
    "t_s_text",
    "write_estimates_csv",
    *_messages_all,
]
