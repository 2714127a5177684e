//! The estimator daemon's per-sample work, stage by stage, so the soak's "estimator processing"
//! figure (receipt to estimate sent) can be explained:
//!
//! * `channel/on_sample (validation + EKF step)`: `Channel::on_sample`, the input guard and one
//!   predict + update, building the estimate message;
//! * `publish/send_with (loan + write + send + notify)`: sending one estimate through
//!   wec-transport to one connected subscriber (drained untimed), listener not drained, as with
//!   a busy-polling consumer;
//! * `publish/send_with, listener armed`: the same when the consumer's listener consumed the
//!   last notification (an event-waiting consumer): the notify is a system call;
//! * `farm/...`: a farm batch's filtering of 1,000 random-walk WECs without the transport,
//!   against one channel stepped 1,000 times (what 1,000 channels' state costs the caches);
//! * `daemon/per_sample`: the daemon loop's body for one queued sample: `try_recv`, time stamp,
//!   `on_sample`, `send_with` with the send time stamp, and the processing-time histogram
//!   record. This is the soak's estimator-processing stage plus the send and the notify.
//!
//! `cargo bench -p wec-estimator --bench daemon_step`.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group};
use hdrhistogram::Histogram;
use wec_config::{EstimatorConfig, FilterKind, WecConfig};
use wec_filters::Filter;
use wec_filters::channel::Channel;
use wec_messages::{
    Estimate, SENSOR_F_EM_VALID, SENSOR_Z_VALID, SensorSample, estimate_service, sensors_service,
};
use wec_transport::{
    IpcNode, TopicPublisher, TopicSubscriber, monotonic_ns, open_node, remove_prefix_files,
};

const TS_NS: u64 = 1_000_000;

fn prefix() -> String {
    format!("bdaemon{}_", std::process::id())
}

/// A plausible heave record at 1 kHz: a slow oscillation, the generator opposing it.
fn sample(seq: u64) -> SensorSample {
    let t = seq as f64 * 1e-3;
    let w = 2.0 * std::f64::consts::PI / 8.0;
    SensorSample {
        seq,
        sample_time_ns: seq * TS_NS,
        send_time_ns: 0,
        z_m: 0.5 * (w * t).sin() + 0.3 * (1.3 * t + 1.0).sin(),
        f_em_n: -13_000.0 * 0.5 * w * (w * t).cos(),
        wec_id: 0,
        flags: SENSOR_Z_VALID | SENSOR_F_EM_VALID,
    }
}

/// An EKF channel past its transient, and the next sequence number.
fn warm_channel() -> (Channel, u64) {
    warm_channel_with(&EstimatorConfig::default(), 0)
}

/// An EKF channel of `est` for WEC `id` past its transient, and the next sequence number.
fn warm_channel_with(est: &EstimatorConfig, id: u32) -> (Channel, u64) {
    let wec = WecConfig::default();
    let filter = Filter::new(
        FilterKind::Ekf,
        &wec,
        &wec_model::HydroTable::default(),
        est.tuning(FilterKind::Ekf),
        wec.sensors.period_s,
    )
    .unwrap();
    let mut ch = Channel::new(id, filter, est.input.clone());
    let warm = 10_000;
    for k in 0..warm {
        let mut s = sample(k);
        s.wec_id = id;
        ch.on_sample(&s, k * TS_NS);
    }
    (ch, warm)
}

/// A farm batch's filtering without the transport: one sample through each of `n` random-walk
/// EKF channels (the soak's `--estimator-config config/estimator-random-walk.toml`), each
/// estimate queued for the batch reply, as `daemon::process_into_batch` does. Against one
/// channel stepped `n` times, the difference is what `n` channels' state costs the caches.
fn bench_farm(c: &mut Criterion) {
    const N: usize = 1_000;
    let est = EstimatorConfig::random_walk();
    let mut channels: Vec<Channel> = (0..N as u32)
        .map(|id| warm_channel_with(&est, id).0)
        .collect();
    let mut one = warm_channel_with(&est, 0).0;
    let mut batch: Vec<Estimate> = Vec::with_capacity(N);
    let mut seq = 10_000u64;
    let mut g = c.benchmark_group("farm");
    g.throughput(criterion::Throughput::Elements(N as u64));
    g.bench_function("1,000 random-walk channels, one sample each", |b| {
        b.iter(|| {
            let base = sample(seq);
            for ch in channels.iter_mut() {
                let mut s = base;
                s.wec_id = ch.wec_id();
                if let Some(e) = ch.on_sample(black_box(&s), seq * TS_NS) {
                    batch.push(e);
                }
            }
            seq += 1;
            black_box(&batch);
            batch.clear();
        })
    });
    let mut seq1 = 10_000u64;
    g.bench_function("one random-walk channel, 1,000 samples", |b| {
        b.iter(|| {
            for _ in 0..N {
                let s = sample(seq1);
                if let Some(e) = one.on_sample(black_box(&s), seq1 * TS_NS) {
                    batch.push(e);
                }
                seq1 += 1;
            }
            black_box(&batch);
            batch.clear();
        })
    });
    g.finish();
}

fn bench_channel(c: &mut Criterion) {
    let (mut ch, mut seq) = warm_channel();
    c.bench_function("channel/on_sample (validation + EKF step)", |b| {
        b.iter(|| {
            let s = sample(seq);
            let e = ch.on_sample(black_box(&s), seq * TS_NS);
            seq += 1;
            black_box(e)
        })
    });
}

fn bench_publish(c: &mut Criterion, node: &IpcNode) {
    let name = estimate_service(0, wec_messages::FilterKind::Ekf);
    let publisher = TopicPublisher::<Estimate>::open(node, &name).unwrap();
    let subscriber = TopicSubscriber::<Estimate>::open(node, &name).unwrap();
    let (mut ch, seq) = warm_channel();
    let estimate = ch.on_sample(&sample(seq), seq * TS_NS).unwrap();
    let mut g = c.benchmark_group("publish");
    g.bench_function("send_with (loan + write + send + notify)", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let t0 = Instant::now();
                publisher
                    .send_with(|slot| {
                        *slot = estimate;
                        slot.send_time_ns = monotonic_ns();
                    })
                    .unwrap();
                total += t0.elapsed();
                black_box(subscriber.try_recv().unwrap());
            }
            total
        })
    });
    g.bench_function("send_with, listener armed", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                subscriber.drain_events().unwrap();
                let t0 = Instant::now();
                publisher
                    .send_with(|slot| {
                        *slot = estimate;
                        slot.send_time_ns = monotonic_ns();
                    })
                    .unwrap();
                total += t0.elapsed();
                black_box(subscriber.try_recv().unwrap());
            }
            total
        })
    });
    g.finish();
    subscriber.drain_events().unwrap();
}

fn bench_daemon_body(c: &mut Criterion, node: &IpcNode) {
    let sensors_name = sensors_service(0);
    let sensors_pub = TopicPublisher::<SensorSample>::open(node, &sensors_name).unwrap();
    let sensors = TopicSubscriber::<SensorSample>::open(node, &sensors_name).unwrap();
    let est_name = estimate_service(0, wec_messages::FilterKind::Ekf);
    let estimates = TopicPublisher::<Estimate>::open(node, &est_name).unwrap();
    let consumer = TopicSubscriber::<Estimate>::open(node, &est_name).unwrap();
    let (mut ch, mut seq) = warm_channel();
    let mut processing_ns = Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3).unwrap();
    c.bench_function("daemon/per_sample", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let s = sample(seq);
                sensors_pub.send(&s).unwrap();
                seq += 1;
                // The daemon's loop body for one sample (services/estimator/src/daemon.rs).
                let t0 = Instant::now();
                let sample = sensors.try_recv().unwrap().unwrap();
                let receive_ns = monotonic_ns();
                if let Some(estimate) = ch.on_sample(&sample, receive_ns) {
                    estimates
                        .send_with(|slot| {
                            *slot = estimate;
                            slot.send_time_ns = monotonic_ns();
                        })
                        .unwrap();
                    let done = monotonic_ns();
                    processing_ns.saturating_record(done.saturating_sub(receive_ns).max(1));
                }
                total += t0.elapsed();
                black_box(consumer.try_recv().unwrap());
            }
            total
        })
    });
    println!(
        "daemon/per_sample: receipt to estimate sent (the daemon's own histogram): p50 {} ns, p99 {} ns, max {} ns over {} samples",
        processing_ns.value_at_quantile(0.5),
        processing_ns.value_at_quantile(0.99),
        processing_ns.max(),
        processing_ns.len()
    );
}

fn daemon_step(c: &mut Criterion) {
    let node = open_node(&prefix(), "bench-daemon-step").unwrap();
    bench_channel(c);
    bench_farm(c);
    bench_publish(c, &node);
    bench_daemon_body(c, &node);
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3))
        .sample_size(30);
    targets = daemon_step
}

fn main() {
    println!(
        "daemon_step: the estimator's per-sample work, time per sample, on {}",
        wec_process::machine::describe()
    );
    benches();
    Criterion::default().configure_from_args().final_summary();
    let _ = remove_prefix_files(&prefix());
}
