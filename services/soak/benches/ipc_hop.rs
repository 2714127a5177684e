//! One iceoryx2 hop with our payloads, step by step, so the soak's stages can be explained:
//!
//! * `raw/<payload>/loan`: `Publisher::loan_uninit` (and the loan's drop);
//! * `raw/<payload>/loan_write_send`: loan, write the payload, send (one subscriber connected,
//!   drained by an untimed receive after each send);
//! * `raw/<payload>/receive`: `Subscriber::receive` of a queued sample and the copy out;
//! * `raw/notify/armed` and `raw/notify/unarmed`: `Notifier::notify` when the listener consumed
//!   the last notification (a unix-datagram send, what an event-waiting subscriber costs its
//!   publisher per sample), and when it did not (iceoryx2 then skips the system call);
//! * `raw/listener/drain`: `Listener::try_wait` consuming one pending notification;
//! * `transport/<payload>/send_with_try_recv`: what the estimator and the soak probe do per
//!   sample through wec-transport (loan, fill, send, notify, receive), listener not drained;
//! * `transport/<payload>/has_samples_empty`: the busy-poll check on an empty queue;
//! * `clock/monotonic_ns`: one time stamp;
//! * `round_trip/<wait mode>`: a sample to another thread and its reply back through a second
//!   topic, each side waiting with a `Waiter` in that mode: two hops with their wake-ups (divide
//!   by two for one hop). Needs two free cores; busy-poll on a loaded 2-core machine is slow.
//!
//! `cargo bench -p wec-soak --bench ipc_hop`. Times are per operation.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group};
use iceoryx2::prelude::{ServiceName, ZeroCopySend, ipc};
use wec_messages::{Estimate, SensorSample};
use wec_transport::{
    IpcNode, Shutdown, Topic, TopicPublisher, TopicSpec, TopicSubscriber, WaitConfig, WaitMode,
    WaitOutcome, Waiter, monotonic_ns, open_node, remove_prefix_files,
};

type RawPublisher<T> = iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>;
type RawSubscriber<T> = iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>;

fn prefix() -> String {
    format!("bench{}_", std::process::id())
}

fn raw_pair<T: Topic + Default + ZeroCopySend>(
    node: &IpcNode,
    name: &str,
) -> (RawPublisher<T>, RawSubscriber<T>) {
    let spec = TopicSpec::STREAM;
    let service = node
        .service_builder(&ServiceName::new(name).unwrap())
        .publish_subscribe::<T>()
        .max_publishers(spec.max_publishers)
        .max_subscribers(spec.max_subscribers)
        .max_nodes(spec.max_nodes)
        .subscriber_max_buffer_size(spec.subscriber_max_buffer_size)
        .subscriber_max_borrowed_samples(spec.subscriber_max_borrowed_samples)
        .history_size(spec.history_size)
        .enable_safe_overflow(spec.safe_overflow)
        .open_or_create()
        .unwrap();
    let publisher = service.publisher_builder().create().unwrap();
    let subscriber = service
        .subscriber_builder()
        .buffer_size(spec.subscriber_max_buffer_size)
        .create()
        .unwrap();
    (publisher, subscriber)
}

fn bench_raw<T: Topic + Default>(c: &mut Criterion, node: &IpcNode, payload: &str) {
    let (publisher, subscriber) = raw_pair::<T>(node, &format!("bench/raw/{payload}"));
    let mut g = c.benchmark_group(format!("raw/{payload}"));
    g.bench_function("loan", |b| {
        b.iter(|| black_box(publisher.loan_uninit().unwrap()));
    });
    g.bench_function("loan_write_send", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let t0 = Instant::now();
                let sample = publisher.loan_uninit().unwrap();
                let sample = sample.write_payload(black_box(T::default()));
                sample.send().unwrap();
                total += t0.elapsed();
                black_box(subscriber.receive().unwrap());
            }
            total
        });
    });
    g.bench_function("receive", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let sample = publisher.loan_uninit().unwrap();
                sample.write_payload(T::default()).send().unwrap();
                let t0 = Instant::now();
                let got = subscriber.receive().unwrap().map(|s| *s.payload());
                total += t0.elapsed();
                black_box(got);
            }
            total
        });
    });
    g.finish();
}

fn bench_notify(c: &mut Criterion, node: &IpcNode) {
    let event = node
        .service_builder(&ServiceName::new("bench/raw/event").unwrap())
        .event()
        .max_notifiers(2)
        .max_listeners(16)
        .max_nodes(32)
        .open_or_create()
        .unwrap();
    let notifier = event.notifier_builder().create().unwrap();
    let listener = event.listener_builder().create().unwrap();
    let mut g = c.benchmark_group("raw");
    g.bench_function("notify/armed", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let t0 = Instant::now();
                notifier.notify().unwrap();
                total += t0.elapsed();
                listener.try_wait(|_| {}).unwrap();
            }
            total
        });
    });
    notifier.notify().unwrap();
    g.bench_function("notify/unarmed", |b| {
        b.iter(|| notifier.notify().unwrap());
    });
    listener.try_wait(|_| {}).unwrap();
    g.bench_function("listener/drain", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                notifier.notify().unwrap();
                let t0 = Instant::now();
                listener.try_wait(|_| {}).unwrap();
                total += t0.elapsed();
            }
            total
        });
    });
    g.finish();
}

fn bench_transport<T: Topic + Default>(c: &mut Criterion, node: &IpcNode, payload: &str) {
    let name = format!("bench/transport/{payload}");
    let publisher = TopicPublisher::<T>::open(node, &name).unwrap();
    let subscriber = TopicSubscriber::<T>::open(node, &name).unwrap();
    let mut g = c.benchmark_group(format!("transport/{payload}"));
    g.bench_function("send_with_try_recv", |b| {
        b.iter(|| {
            publisher.send_with(|_| {}).unwrap();
            black_box(subscriber.try_recv().unwrap())
        });
    });
    g.bench_function("has_samples_empty", |b| {
        b.iter(|| black_box(subscriber.has_samples().unwrap()));
    });
    g.finish();
    subscriber.drain_events().unwrap();
}

/// The echo side of the round trip: every sample on `bench/ping` goes back on `bench/pong`.
fn echo(prefix: String, mode: WaitMode, stop: Shutdown) {
    let node = open_node(&prefix, "bench-echo").unwrap();
    let ping = [TopicSubscriber::<SensorSample>::open(&node, "bench/ping").unwrap()];
    let pong = TopicPublisher::<SensorSample>::open(&node, "bench/pong").unwrap();
    let cfg = WaitConfig::new(mode).with_timeout(Duration::from_millis(20));
    let mut waiter = Waiter::new(cfg).unwrap();
    while waiter.wait(&ping, &stop).unwrap() != WaitOutcome::Shutdown {
        while let Some(s) = ping[0].try_recv().unwrap() {
            pong.send(&s).unwrap();
        }
    }
}

fn bench_round_trip(c: &mut Criterion, node: &IpcNode) {
    let mut g = c.benchmark_group("round_trip");
    for mode in [WaitMode::Event, WaitMode::BusyPoll] {
        let ping = TopicPublisher::<SensorSample>::open(node, "bench/ping").unwrap();
        let pong = [TopicSubscriber::<SensorSample>::open(node, "bench/pong").unwrap()];
        let stop = Shutdown::new();
        let (p, s) = (prefix(), stop.clone());
        let thread = std::thread::spawn(move || echo(p, mode, s));
        // Let the echo thread subscribe before the first ping.
        std::thread::sleep(Duration::from_millis(200));
        let mut waiter = Waiter::new(WaitConfig::new(mode)).unwrap();
        let never = Shutdown::new();
        g.bench_function(mode.as_str(), |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                for k in 0..iters {
                    let t0 = Instant::now();
                    ping.send_with(|m| {
                        m.seq = k;
                        m.send_time_ns = monotonic_ns();
                    })
                    .unwrap();
                    let got = loop {
                        waiter.wait(&pong, &never).unwrap();
                        if let Some(s) = pong[0].try_recv().unwrap() {
                            break s;
                        }
                    };
                    total += t0.elapsed();
                    black_box(got);
                }
                total
            });
        });
        stop.request();
        thread.join().unwrap();
    }
    g.finish();
}

fn ipc_hop(c: &mut Criterion) {
    let node = open_node(&prefix(), "bench-ipc-hop").unwrap();
    bench_raw::<SensorSample>(c, &node, "sensor_sample_48B");
    bench_raw::<Estimate>(c, &node, "estimate_120B");
    bench_notify(c, &node);
    bench_transport::<SensorSample>(c, &node, "sensor_sample_48B");
    bench_transport::<Estimate>(c, &node, "estimate_120B");
    c.bench_function("clock/monotonic_ns", |b| b.iter(monotonic_ns));
    bench_round_trip(c, &node);
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .sample_size(30);
    targets = ipc_hop
}

fn main() {
    println!(
        "ipc_hop: time per operation of one iceoryx2 {} hop, on {}",
        iceoryx2_version(),
        wec_process::machine::describe()
    );
    benches();
    Criterion::default().configure_from_args().final_summary();
    let _ = remove_prefix_files(&prefix());
}

fn iceoryx2_version() -> &'static str {
    "0.10.0"
}
