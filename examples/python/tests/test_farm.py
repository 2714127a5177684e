"""wec_client's farm batches (``messages/README.md``, "Farm batches"): sensor batches published
from Python to ``wec-estimator --wake farm`` and its estimate batches read back; the soak's farm
publisher read by the Python subscribers; the argument checks.

Generous timeouts and no timing assertions: the machine may be a loaded 2-core CI runner.
"""

from __future__ import annotations

import json
import math
import re
import time
from pathlib import Path
from typing import Dict, List

import numpy as np
import pytest

from wec_client import (
    BATCH_QOS,
    ESTIMATE_DTYPE,
    ESTIMATES_TICK_SERVICE,
    FARM_SENSORS_SERVICE,
    FILTER_KIND_EKF,
    FILTER_KIND_KF,
    SENSOR_F_EM_VALID,
    SENSOR_SAMPLE_DTYPE,
    SENSOR_Z_VALID,
    SENSORS_TICK_SERVICE,
    Deployment,
    FarmStream,
    ServiceOpenError,
    WecTimeoutError,
    farm_estimate_service,
    monotonic_ns,
)

from conftest import REPO, Processes  # noqa: E402  (tests/ is on sys.path under pytest)

PERIOD_NS = 1_000_000  # the built-in config/wec.toml: 1 kHz
WECS = list(range(8))
N = 1000  # batches: 1 s at 1 kHz
RANDOM_WALK = REPO / "config" / "estimator-random-walk.toml"
#: Batches a Python reader may miss at the end of an external publisher's run: iceoryx2 drops the
#: samples of a publisher that is gone, and the publisher may exit before this process took them.
TAIL = 50


def heave(wec: np.ndarray, seq: int) -> tuple:
    """Each WEC its own amplitude and phase (so a mixed-up row shows): heave at 0.125 Hz and a
    damping force."""
    t = seq * PERIOD_NS * 1e-9
    w = 2 * math.pi * 0.125
    amp = 0.2 + 0.05 * wec
    phase = w * t + 0.7 * wec
    return amp * np.sin(phase), -2.0e4 * amp * w * np.cos(phase)


def start_farm_daemon(processes: Processes, wecs: int) -> None:
    processes.start(
        "estimator",
        "wec-estimator",
        "--estimator-config",
        str(RANDOM_WALK),
        "--wec-ids",
        f"..{wecs}",
        "--filter",
        "both",
        "--wake",
        "farm",
    )
    processes.wait_for_log("estimator", "estimator running")


def rows_by_wec(batches: List[np.ndarray]) -> Dict[int, np.ndarray]:
    """Every row of ``batches``, per WEC, in arrival order."""
    rows = np.concatenate(batches) if batches else np.zeros(0, ESTIMATE_DTYPE)
    return {int(w): rows[rows["wec_id"] == w] for w in np.unique(rows["wec_id"])}


def test_the_farm_daemon_answers_every_python_batch(processes: Processes, deployment: Deployment) -> None:
    start_farm_daemon(processes, len(WECS))
    ekf = deployment.farm_estimates(filter="ekf", timeout=60.0)
    kf = deployment.farm_estimates(filter="kf", timeout=60.0)
    assert isinstance(ekf, FarmStream) and ekf.service == "wec/farm/estimate/ekf"
    assert ekf.tick == ESTIMATES_TICK_SERVICE
    publisher = deployment.farm_sensor_publisher(wecs=WECS)
    assert len(publisher) == len(WECS) and publisher.service == FARM_SENSORS_SERVICE
    publisher.wait_for_subscribers(1, timeout=60.0)  # the daemon's batch subscriber

    ids = np.array(WECS)
    sent: List[np.ndarray] = []
    got: Dict[str, List[np.ndarray]] = {"ekf": [], "kf": []}
    start = time.monotonic()
    for seq in range(N):
        # paced at 1 kHz (the sensor period the daemon is configured for); a late wake-up only
        # makes a burst
        delay = start + seq * 1e-3 - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        z, f = heave(ids, seq)
        if seq == 500:
            z[3] = math.nan  # one missing measurement: the flags say so
        sent.append(publisher.publish(seq, seq * PERIOD_NS, z, f))
        # read while publishing: the batch queue holds 256 batches
        for name, stream in (("ekf", ekf), ("kf", kf)):
            got[name] += stream.poll(0)
    assert publisher.published == N
    assert sent[500]["flags"][3] == SENSOR_F_EM_VALID
    assert (sent[500]["flags"][[0, 1, 2, 4, 5, 6, 7]] == SENSOR_Z_VALID | SENSOR_F_EM_VALID).all()
    assert all((s["wec_id"] == ids).all() and (s["seq"] == k).all() for k, s in enumerate(sent))

    for name, stream, kind in (("ekf", ekf, FILTER_KIND_EKF), ("kf", kf, FILTER_KIND_KF)):
        batches = got[name]
        while sum(len(b) for b in batches) < N * len(WECS):
            batches.append(stream.get())  # WecTimeoutError if one is lost
        assert stream.poll(0.5) == [], f"{stream.service}: more than one estimate per sample"
        assert stream.received == len(batches) and stream.received_rows == N * len(WECS)
        # one daemon thread: each sensor batch answered by one estimate batch, in its order
        assert len(batches) == N, f"{stream.service}: {len(batches)} batches for {N}"
        for k, b in enumerate(batches):
            assert b.dtype == ESTIMATE_DTYPE
            assert (b["wec_id"] == ids).all(), f"{stream.service} batch {k}: wec_id {b['wec_id']}"
            assert (b["seq"] == k).all(), f"{stream.service} batch {k}: seq {b['seq']}"
            # the batch's send time for all its estimates, the sensor batch's receipt time too
            assert len(set(b["send_time_ns"])) == 1 and len(set(b["receive_time_ns"])) == 1
            assert (b["sensor_send_time_ns"] == sent[k]["send_time_ns"]).all()
        per_wec = rows_by_wec(batches)
        assert sorted(per_wec) == WECS
        for w, est in per_wec.items():
            assert (est["seq"] == np.arange(N, dtype=np.uint64)).all(), f"WEC {w}: seq"
            assert (est["filter_kind"] == kind).all()
            assert (est["sample_time_ns"] == np.arange(N, dtype=np.uint64) * PERIOD_NS).all()
            assert (est["send_time_ns"] >= est["receive_time_ns"]).all()
            assert (est["receive_time_ns"] >= est["sensor_send_time_ns"]).all()
            for field in ("f_ex_n", "v_mps", "z_m", "var_f_ex_n2", "var_v_m2ps2", "var_z_m2"):
                assert np.isfinite(est[field]).all(), f"WEC {w} {name}: {field} not finite"
            # the filter of WEC w tracks WEC w's heave (noise-free, its own amplitude)
            z_true = np.array([heave(np.array([w]), k)[0][0] for k in range(N)])
            assert np.abs(est["z_m"][100:] - z_true[100:]).max() < 0.05, f"WEC {w} {name}: z"
    ekf.close()
    assert ekf.closed
    with pytest.raises(StopIteration):
        next(ekf)


def test_python_reads_the_soaks_farm_batches_and_their_estimates(
    processes: Processes, deployment: Deployment, tmp_path: Path
) -> None:
    wecs, rate, duration = 8, 500, 2
    start_farm_daemon(processes, wecs)
    sensors = deployment.farm_sensors(timeout=60.0)  # alongside the daemon's subscriber
    estimates = deployment.farm_estimates(filter="ekf", timeout=60.0)
    summary_path = tmp_path / "publish.json"
    processes.start(
        "soak",
        "wec-soak",
        "publish",
        "--farm",
        "--rate",
        str(rate),
        "--wec-count",
        str(wecs),
        "--duration",
        str(duration),
        "--json-summary",
        str(summary_path),
    )
    sensor_batches: List[np.ndarray] = []
    estimate_batches: List[np.ndarray] = []
    deadline = time.monotonic() + 120.0
    # Both streams in one loop, so neither queue (256 batches) overflows while the other is read.
    while processes.procs["soak"].poll() is None and time.monotonic() < deadline:
        sensor_batches += sensors.poll(0.05)
        estimate_batches += estimates.poll(0)
    assert processes.wait("soak", 30.0) == 0, processes.log("soak")
    sent = json.loads(summary_path.read_text())["sent_per_wec"]
    assert sent == rate * duration
    # iceoryx2 drops the samples of a publisher that is gone: batches the soak sent right before
    # it exited may be gone before this process took them (the daemon, alive, loses none).
    sensor_batches += sensors.poll(0.3)
    assert sent - TAIL <= len(sensor_batches) <= sent, f"{len(sensor_batches)} sensor batches of {sent}"
    while sum(len(b) for b in estimate_batches) < sent * wecs:
        estimate_batches.append(estimates.get())
    assert sensors.poll(0.3) == [] and estimates.poll(0.3) == []

    for k, b in enumerate(sensor_batches):
        assert b.dtype == SENSOR_SAMPLE_DTYPE
        assert (b["wec_id"] == np.arange(wecs)).all() and (b["seq"] == k).all(), f"sensor batch {k}"
        assert (b["flags"] == SENSOR_Z_VALID | SENSOR_F_EM_VALID).all()
        assert np.isfinite(b["z_m"]).all() and (np.abs(b["z_m"]) <= 0.5).all()
    per_wec = rows_by_wec(estimate_batches)
    assert sorted(per_wec) == list(range(wecs))
    for w, est in per_wec.items():
        assert (est["seq"] == np.arange(sent, dtype=np.uint64)).all(), f"WEC {w}: seq"
        assert (est["filter_kind"] == FILTER_KIND_EKF).all()
        assert np.isfinite(est["f_ex_n"]).all() and np.isfinite(est["v_mps"]).all()
    # every estimate carries the send time of the sensor batch it answers
    send_times = {int(b["seq"][0]): int(b["send_time_ns"][0]) for b in sensor_batches}
    for b in estimate_batches:
        assert all(
            int(s) == send_times.get(int(q), int(s)) for q, s in zip(b["seq"], b["sensor_send_time_ns"])
        )


def test_python_reads_the_simulated_plants_farm_batches(processes: Processes, deployment: Deployment) -> None:
    # wec-sim run --farm: the plant's buoys as one batch per period; the truth stays per WEC.
    wecs, n = 3, 1000
    sensors = deployment.farm_sensors(timeout=60.0)
    truth = deployment.truth(wec=7, timeout=60.0)  # the third buoy (first id 5)
    processes.start(
        "sim", "wec-sim", "run", "--scenario", "s1", "--wec-count", str(wecs), "--first-id", "5",
        "--farm", "--duration", "1",
    )  # fmt: skip
    batches: List[np.ndarray] = []
    truths: List[int] = []
    deadline = time.monotonic() + 120.0
    while processes.procs["sim"].poll() is None and time.monotonic() < deadline:
        batches += sensors.poll(0.05)
        truths += [t.seq for t in truth.poll(0)]
    assert processes.wait("sim", 30.0) == 0, processes.log("sim")
    batches += sensors.poll(0.3)
    truths += [t.seq for t in truth.poll(0)]
    # (as with the soak: the last samples of a publisher that has exited may be gone)
    assert n - TAIL <= len(batches) <= n, f"{len(batches)} batches of 1 s at 1 kHz"
    for k, b in enumerate(batches):
        assert (b["wec_id"] == np.arange(5, 5 + wecs)).all() and (b["seq"] == k).all(), f"batch {k}"
        assert (b["sample_time_ns"] == k * PERIOD_NS).all()
        assert np.isfinite(b["z_m"]).all() and np.isfinite(b["f_em_n"]).all()
    # the truth stays on each WEC's own topic
    assert n - TAIL <= len(truths) <= n and truths == list(range(len(truths)))


def test_the_farm_dashboard_summarises_every_wec(processes: Processes, tmp_path: Path) -> None:
    wecs, rate, duration = 4, 500, 2
    start_farm_daemon(processes, wecs)
    processes.start_script("dashboard", "farm_dashboard.py", "--filter", "kf", "--period", "0.5")
    processes.wait_for_log("dashboard", "ready: subscribed to wec/farm/estimate/kf")
    summary_path = tmp_path / "publish.json"
    processes.start(
        "soak", "wec-soak", "publish", "--farm", "--rate", str(rate), "--wec-count", str(wecs),
        "--duration", str(duration), "--json-summary", str(summary_path),
    )  # fmt: skip
    assert processes.wait("soak", 120.0) == 0, processes.log("soak")
    last = rate * duration - 1
    deadline = time.monotonic() + 60.0
    while time.monotonic() < deadline:
        lines = [line for line in processes.out("dashboard").splitlines() if line.startswith("  wec")]
        if sum(f"seq {last:9d}" in line for line in lines[-wecs:]) == wecs:
            break
        time.sleep(0.1)
    assert processes.stop("dashboard") == 0, processes.log("dashboard")
    out, err = processes.out("dashboard"), processes.log("dashboard")
    for w in range(wecs):
        assert re.search(rf"^  wec {w:5d}: .* seq {last:9d} .* lost 0$", out, re.M), f"WEC {w}:\n{out}"
    assert re.search(r"^t=.*s farm: 4 WECs \(0 silent this period\)", out, re.M), out
    n = rate * duration
    assert f"summary: received {n} batches, {n * wecs} estimates of {wecs} WECs ({n}..{n} per WEC), lost 0" in err, err


def test_a_python_farm_batch_arrives_whole(deployment: Deployment) -> None:
    # Python to Python, no daemon: what the daemon would see.
    wecs = [7, 3, 250, 0]  # any order, any ids
    with deployment.farm_sensors(timeout=10.0) as sensors, deployment.farm_sensor_publisher(wecs) as pub:
        assert pub.subscriber_count == 1 and sensors.publisher_count == 1
        before = monotonic_ns()
        first = pub.publish(0, 0, [0.25, math.nan, -0.5, 1.0], np.array([-10.0, 5.0, math.inf, 0.0]))
        second = pub.publish([1, 2, 3, 4], np.arange(4) * PERIOD_NS, np.zeros(4), np.ones(4))
        # the tick is notified after each batch: its listener has events before anyone waits
        assert sensors._listener.try_wait(), "no notification of wec/tick/sensors after publish"
        got = sensors.poll(10.0)  # both, drained after one wake-up
        assert len(got) == 2 and sensors.received == 2 and sensors.received_rows == 8
        assert got[0].tobytes() == first.tobytes() and got[1].tobytes() == second.tobytes()
        assert list(got[0]["wec_id"]) == wecs and list(got[1]["seq"]) == [1, 2, 3, 4]
        assert list(got[0]["flags"]) == [
            SENSOR_Z_VALID | SENSOR_F_EM_VALID,
            SENSOR_F_EM_VALID,
            SENSOR_Z_VALID,
            SENSOR_Z_VALID | SENSOR_F_EM_VALID,
        ]
        assert before <= got[0]["send_time_ns"][0] <= got[1]["send_time_ns"][0] <= monotonic_ns()
        assert len(set(got[0]["send_time_ns"])) == 1
        assert sensors.receive() is None and sensors.poll(0) == []
        assert before <= sensors.last_receive_ns <= monotonic_ns()
        # wait() then receive(): one batch at a time, each with its receipt time
        assert not sensors.wait(0.05)
        pub.publish(9, 9, np.zeros(4), np.zeros(4))
        assert sensors.wait(10.0)
        b9 = sensors.receive()
        assert b9 is not None and list(b9["seq"]) == [9] * 4
        assert b9["send_time_ns"][0] <= sensors.last_receive_ns <= monotonic_ns()
        assert sensors.receive() is None
        # a one-WEC publisher on the same service (several publishers, each its own WECs)
        with deployment.farm_sensor_publisher([9]) as one:
            one.publish(5, 5, [0.1], [0.2])
            (b,) = sensors.poll(10.0)
            assert list(b["wec_id"]) == [9] and list(b["seq"]) == [5]
    assert sensors.closed and pub.closed


def test_farm_estimates_time_out_without_a_daemon(deployment: Deployment) -> None:
    stream = deployment.farm_estimates(filter="kf", timeout=0.5)
    t0 = time.monotonic()
    with pytest.raises(TimeoutError, match=r"no estimate batch on wec/farm/estimate/kf .* within 0.5 s") as e:
        next(stream)
    assert time.monotonic() - t0 < 20.0
    assert isinstance(e.value, WecTimeoutError) and e.value.service == farm_estimate_service("kf")
    assert "--wake farm" in str(e.value) and "no process publishes it" in str(e.value)
    assert stream.receive() is None and stream.poll(0.05) == []


def test_bad_farm_inputs_raise(deployment: Deployment) -> None:
    with pytest.raises(ValueError, match="unknown filter 'ukf'"):
        deployment.farm_estimates(filter="ukf")
    with pytest.raises(ValueError, match="invalid timeout"):
        deployment.farm_estimates(timeout=-1)
    with pytest.raises(ValueError, match="empty WEC list"):
        deployment.farm_sensor_publisher([])
    with pytest.raises(ValueError, match=r"duplicate WEC id\(s\) \[2, 5\]"):
        deployment.farm_sensor_publisher([5, 2, 1, 5, 2])
    with pytest.raises(ValueError, match="invalid WEC id"):
        deployment.farm_sensor_publisher([0, 2**32])
    with pytest.raises(ValueError, match="invalid WEC id"):
        deployment.farm_sensor_publisher([0, -1])
    with pytest.raises(ValueError, match="invalid WEC id"):
        deployment.farm_sensor_publisher([0, 1.0])  # type: ignore[list-item]
    with pytest.raises(ValueError, match="invalid WEC list"):
        deployment.farm_sensor_publisher(3)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="invalid WEC list"):
        deployment.farm_sensor_publisher("012")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="invalid WEC list"):
        deployment.farm_sensor_publisher(np.array(3))

    with deployment.farm_sensors(timeout=1.0) as sensors:
        pub = deployment.farm_sensor_publisher(np.array([0, 1, 2]))
        zero = np.zeros(3)
        with pytest.raises(ValueError, match=r"invalid z_m: 2 values for 3 WEC\(s\)"):
            pub.publish(0, 0, [0.0, 0.0], zero)
        with pytest.raises(ValueError, match=r"invalid f_em_n: 4 values for 3 WEC\(s\)"):
            pub.publish(0, 0, zero, np.zeros(4))
        with pytest.raises(ValueError, match=r"invalid z_m: shape \(\)"):
            pub.publish(0, 0, 0.0, zero)
        with pytest.raises(ValueError, match=r"invalid f_em_n: shape \(3, 1\)"):
            pub.publish(0, 0, zero, np.zeros((3, 1)))
        with pytest.raises(ValueError, match="invalid z_m"):
            pub.publish(0, 0, ["a", "b", "c"], zero)
        with pytest.raises(ValueError, match=r"invalid seq: 2 values for 3 WEC\(s\)"):
            pub.publish([0, 1], 0, zero, zero)
        with pytest.raises(ValueError, match="invalid seq"):
            pub.publish(-1, 0, zero, zero)
        with pytest.raises(ValueError, match="invalid seq"):
            pub.publish([0, -1, 0], 0, zero, zero)
        with pytest.raises(ValueError, match="invalid seq"):
            pub.publish([0, 2**64, 0], 0, zero, zero)
        with pytest.raises(ValueError, match="invalid sample_time_ns"):
            pub.publish(0, 1.5, zero, zero)
        with pytest.raises(ValueError, match="invalid sample_time_ns"):
            pub.publish(0, np.array([0.0, 1.0, 2.0]), zero, zero)
        with pytest.raises(ValueError, match="invalid seq"):
            pub.publish(True, 0, zero, zero)
        # nothing was sent by the failed calls; a good one goes through
        assert pub.published == 0 and sensors.poll(0.05) == []
        pub.publish(2**64 - 1, np.uint64(7), zero, zero)
        (b,) = sensors.poll(5.0)
        assert list(b["seq"]) == [2**64 - 1] * 3 and list(b["sample_time_ns"]) == [7] * 3
        pub.close()
        with pytest.raises(ValueError, match="closed"):
            pub.publish(0, 0, zero, zero)
    with pytest.raises(ValueError, match="closed"):
        sensors.receive()


def test_a_fifth_batch_subscriber_is_refused_clearly(deployment: Deployment) -> None:
    streams = [deployment.farm_sensors() for _ in range(BATCH_QOS["max_subscribers"])]
    with pytest.raises(ServiceOpenError, match=r"wec/farm/sensors.*as many ports or nodes as its QoS allows"):
        deployment.farm_sensors()
    streams[0].close()
    deployment.farm_sensors().close()  # a slot is free again


def test_farm_constants_are_the_contract() -> None:
    assert FARM_SENSORS_SERVICE == "wec/farm/sensors"
    assert farm_estimate_service("ekf") == "wec/farm/estimate/ekf"
    assert farm_estimate_service("kf") == "wec/farm/estimate/kf"
    assert SENSORS_TICK_SERVICE == "wec/tick/sensors" and ESTIMATES_TICK_SERVICE == "wec/tick/estimates"
    assert BATCH_QOS == dict(
        max_publishers=16,
        max_subscribers=4,
        max_nodes=32,
        subscriber_max_buffer_size=256,
        subscriber_max_borrowed_samples=2,
        history_size=0,
        enable_safe_overflow=True,
    )
    with pytest.raises(ValueError, match="unknown filter"):
        farm_estimate_service("both")
