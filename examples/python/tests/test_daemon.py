"""wec_client against the real daemon: ``wec-estimator`` (and ``wec-sim``) under a prefix of the
test's own, sensor samples published from Python, estimates and heartbeats received in Python.

Generous timeouts and no latency assertions: the machine may be a loaded 2-core CI runner.
"""

from __future__ import annotations

import math
import time
from typing import List

import numpy as np
import pytest

from wec_client import (
    ESTIMATE_DTYPE,
    ESTIMATE_SAMPLE_REJECTED,
    FILTER_KIND_EKF,
    FILTER_KIND_KF,
    SENSOR_F_EM_VALID,
    SENSOR_Z_VALID,
    WAIT_MODE_EVENT,
    Deployment,
    SensorSample,
    WecTimeoutError,
    monotonic_ns,
    to_struct,
)

from conftest import Processes  # noqa: E402  (tests/ is on sys.path under pytest)

PERIOD_NS = 1_000_000  # the built-in config/wec.toml: 1 kHz
N = 2000  # below the 4096-sample subscriber queues: nothing is overwritten while we publish
REJECTED_SEQ = 1500  # published with z = NaN


def plant(seq: int) -> tuple:
    """A smooth, physically plausible measurement: heave 0.5 m at 0.125 Hz, a damping force."""
    t = seq * PERIOD_NS * 1e-9
    w = 2 * math.pi * 0.125
    return 0.5 * math.sin(w * t), -2.0e4 * 0.5 * w * math.cos(w * t)


def test_estimates_arrive_for_every_published_sample(estimator: Processes, deployment: Deployment) -> None:
    # Subscribe before publishing: history 0, only what is published afterwards arrives.
    ekf = deployment.estimates(wec=0, filter="ekf", timeout=60.0)
    kf = deployment.estimates(wec=0, filter="kf", timeout=60.0)
    status = deployment.status(wec=0, filter="ekf", timeout=15.0)
    publisher = deployment.sensor_publisher(wec=0)
    publisher.wait_for_subscribers(1, timeout=60.0)  # the estimator's subscriber

    sent: List[SensorSample] = []
    start = time.monotonic()
    for seq in range(N):
        # paced at 1 kHz (the sensor period the estimator is configured for); a late wake-up
        # only makes a burst
        delay = start + seq * 1e-3 - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        z, f = plant(seq)
        if seq == REJECTED_SEQ:
            z = math.nan
        sent.append(publisher.publish(seq, seq * PERIOD_NS, z, f))
    assert publisher.published == N
    assert sent[0].flags == SENSOR_Z_VALID | SENSOR_F_EM_VALID
    assert sent[REJECTED_SEQ].flags == SENSOR_F_EM_VALID
    assert all(s.wec_id == 0 for s in sent)
    send_times = np.array([s.send_time_ns for s in sent], dtype=np.uint64)
    assert (np.diff(send_times.astype(np.int64)) >= 0).all()

    for stream, kind in ((ekf, FILTER_KIND_EKF), (kf, FILTER_KIND_KF)):
        est = stream.collect(N)  # every one, or WecTimeoutError
        assert est.dtype == ESTIMATE_DTYPE
        assert (est["seq"] == np.arange(N, dtype=np.uint64)).all(), f"{stream.service}: seq"
        assert (est["wec_id"] == 0).all()
        assert (est["filter_kind"] == kind).all()
        assert (est["sample_time_ns"] == np.arange(N, dtype=np.uint64) * PERIOD_NS).all()
        # the estimator carries the sensor sample's send time through
        assert (est["sensor_send_time_ns"] == send_times).all(), f"{stream.service}: send times"
        assert (est["receive_time_ns"] >= est["sensor_send_time_ns"]).all()
        assert (est["send_time_ns"] >= est["receive_time_ns"]).all()
        for field in ("f_ex_n", "v_mps", "z_m", "var_f_ex_n2", "var_v_m2ps2", "var_z_m2", "nis"):
            assert np.isfinite(est[field]).all(), f"{stream.service}: {field} not finite"
        for field in ("var_f_ex_n2", "var_v_m2ps2", "var_z_m2", "nis"):
            assert (est[field] >= 0).all(), f"{stream.service}: {field} negative"
        assert est["flags"][REJECTED_SEQ] & ESTIMATE_SAMPLE_REJECTED, "the NaN sample is rejected"
        assert not (np.delete(est["flags"], REJECTED_SEQ) & ESTIMATE_SAMPLE_REJECTED).any()
        # the filter tracks the heave it measures (1 mm noise-free input, 0.5 m amplitude)
        z_true = np.array([plant(k)[0] for k in range(N)])
        assert np.abs(est["z_m"][100:] - z_true[100:]).max() < 0.05, f"{stream.service}: z"
        # one estimate per sample, no more
        assert stream.poll(0.5) == []
        # a record of the array is the struct bit for bit
        assert to_struct(est[7]).seq == 7 and bytes(to_struct(est[7])) == est[7:8].tobytes()

    # The heartbeat accounts for every sample (1 Hz; the first ones may predate the last sample).
    deadline = time.monotonic() + 30.0
    beat = status.get()
    while beat.received < N and time.monotonic() < deadline:
        beat = status.get()
    assert beat.received == N, f"heartbeat counted {beat.received} of {N} samples"
    assert beat.wec_id == 0 and beat.filter_kind == FILTER_KIND_EKF
    assert beat.wait_mode == WAIT_MODE_EVENT
    assert beat.used + beat.rejected + beat.dropped == beat.received
    assert beat.rejected == 1 and beat.dropped == 0
    assert beat.published >= N and beat.last_seq == N - 1
    assert beat.uptime_ns > 0 and beat.send_time_ns <= monotonic_ns()
    assert status.received >= 1


def test_iterating_estimates_of_the_simulated_plant(estimator: Processes, deployment: Deployment) -> None:
    stream = deployment.estimates(wec=0, filter="ekf", timeout=60.0)
    status = deployment.status(wec=0, filter="kf", timeout=15.0)
    estimator.start("sim", "wec-sim", "run", "--scenario", "s1", "--wecs", "1", "--duration", "3")
    seqs: List[int] = []
    latencies_ns: List[int] = []
    for est in stream:  # the package's generator: a copy per estimate, the sample released
        seqs.append(est.seq)
        latencies_ns.append(stream.last_receive_ns - est.sensor_send_time_ns)
        assert est.wec_id == 0 and est.filter_kind == FILTER_KIND_EKF
        assert math.isfinite(est.f_ex_n) and math.isfinite(est.v_mps)
        if est.seq >= 2999:
            break
    assert estimator.wait("sim", 60.0) == 0, estimator.log("sim")
    assert seqs == list(range(3000)), f"seq {seqs[:3]}..{seqs[-3:]}, {len(seqs)} estimates"
    assert stream.poll(0.5) == []
    beat = status.get()
    assert beat.wec_id == 0 and beat.filter_kind == FILTER_KIND_KF
    lat = np.sort(np.array(latencies_ns)) / 1e3
    print(
        f"{len(seqs)} estimates of wec-sim's 3000 samples; latency sensor -> Python p50 "
        f"{lat[len(lat) // 2]:.0f} us, p99 {lat[int(len(lat) * 0.99)]:.0f} us, max {lat[-1]:.0f} us"
    )


def test_a_wec_nobody_serves_times_out(estimator: Processes, deployment: Deployment) -> None:
    # The estimator serves WEC 0 only.
    stream = deployment.estimates(wec=7, filter="ekf", timeout=1.0)
    t0 = time.monotonic()
    with pytest.raises(TimeoutError, match=r"no estimate on wec/7/estimate/ekf .* within 1 s") as e:
        next(stream)
    elapsed = time.monotonic() - t0
    assert 0.9 <= elapsed < 20.0, elapsed
    assert isinstance(e.value, WecTimeoutError)
    assert e.value.service == "wec/7/estimate/ekf" and e.value.prefix == deployment.prefix
    assert "serving WEC 7" in str(e.value) and "no process publishes it" in str(e.value)

    with pytest.raises(TimeoutError, match="wec/7/status/kf"):
        for _ in deployment.status(wec=7, filter="kf", timeout=0.5):
            pass
    t0 = time.monotonic()
    with pytest.raises(WecTimeoutError, match=r"\(0 of 10 received\)") as e:
        deployment.collect_estimates(10, wec=7, timeout=0.5)
    assert e.value.received == 0 and time.monotonic() - t0 < 20.0


def test_bad_inputs_raise(prefix: str, deployment: Deployment) -> None:
    with pytest.raises(ValueError, match="unknown filter 'ukf': must be 'ekf' or 'kf'"):
        deployment.estimates(wec=0, filter="ukf")
    with pytest.raises(ValueError, match="unknown filter"):
        deployment.status(wec=0, filter="EKF")
    with pytest.raises(ValueError, match="invalid WEC id"):
        deployment.estimates(wec=-1)
    with pytest.raises(ValueError, match="invalid WEC id"):
        deployment.sensor_publisher(wec=2**32)
    with pytest.raises(ValueError, match="invalid timeout"):
        deployment.estimates(wec=0, timeout=-1)
    with pytest.raises(ValueError, match="prefix"):
        Deployment(prefix + "/sub")
    publisher = deployment.sensor_publisher(wec=3)
    with pytest.raises(ValueError, match="invalid seq"):
        publisher.publish(-1, 0, 0.0, 0.0)
    with pytest.raises(ValueError, match="invalid sample_time_ns"):
        publisher.publish(0, 1.5, 0.0, 0.0)  # type: ignore[arg-type]
    publisher.close()
    with pytest.raises(ValueError, match="closed"):
        publisher.publish(0, 0, 0.0, 0.0)


def test_the_publisher_stamps_flags_and_notifies(deployment: Deployment) -> None:
    # Python to Python, no daemon: what the estimator would see.
    with deployment.sensors(wec=5, timeout=10.0) as sensors, deployment.sensor_publisher(wec=5) as pub:
        assert pub.subscriber_count == 1 and sensors.publisher_count == 1
        before = monotonic_ns()
        sent = [
            pub.publish(0, 0, 0.25, -10.0),
            pub.publish(1, PERIOD_NS, math.nan, 5.0),
            pub.publish(2, 2 * PERIOD_NS, 0.5, math.inf),
        ]
        # notified after every sample: the listener has pending events before anyone waits
        assert sensors._listener.try_wait(), "no notification pending after publish"
        got = [sensors.get(10.0) for _ in sent]
        assert [bytes(g) for g in got] == [bytes(s) for s in sent]
        assert [g.flags for g in got] == [
            SENSOR_Z_VALID | SENSOR_F_EM_VALID,
            SENSOR_F_EM_VALID,
            SENSOR_Z_VALID,
        ]
        assert all(g.wec_id == 5 for g in got)
        assert before <= got[0].send_time_ns <= got[1].send_time_ns <= got[2].send_time_ns <= monotonic_ns()
        assert math.isnan(got[1].z_m) and got[2].f_em_n == math.inf
    assert sensors.closed and pub.closed
    with pytest.raises(StopIteration):
        next(sensors)
