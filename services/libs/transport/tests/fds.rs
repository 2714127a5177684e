//! Open files per port, by kind of iceoryx2 object. One test, alone in its process (its own
//! test binary), so that nothing else opens files meanwhile. A farm of 1,000 WECs in one
//! estimator must fit the machine's open-file limit (20,000 here): these counts are the
//! budget of README.md, "Open files".

use std::collections::BTreeMap;

use wec_messages::{Estimate, EstimatorStatus, FilterKind, SensorSample};
use wec_messages::{estimate_service, sensors_service, status_service};
use wec_transport::*;

/// Open files of this process by kind: the iceoryx2 file suffix (`service`, `dynamic`,
/// `port_tag`, `data`, `connection`, `event_mgmt`), `socket`, or `other`.
fn census() -> BTreeMap<String, i64> {
    let mut out = BTreeMap::new();
    for entry in std::fs::read_dir("/proc/self/fd").unwrap().flatten() {
        let Ok(target) = std::fs::read_link(entry.path()) else {
            continue;
        };
        let t = target.to_string_lossy();
        let kind = if t.starts_with("socket:") {
            "socket"
        } else {
            t.rsplit_once('.').map_or("other", |(_, suffix)| suffix)
        };
        *out.entry(kind.to_owned()).or_insert(0) += 1;
    }
    out
}

/// What `f` opened (and kept open), by kind; prints it.
fn opened_by(what: &str, f: impl FnOnce()) -> BTreeMap<String, i64> {
    let before = census();
    f();
    let mut d = census();
    for (k, b) in before {
        *d.entry(k).or_insert(0) -= b;
    }
    d.retain(|_, v| *v != 0);
    eprintln!("{what:55} {:3} {d:?}", d.values().sum::<i64>());
    d
}

fn kinds(pairs: &[(&str, i64)]) -> BTreeMap<String, i64> {
    pairs.iter().map(|&(k, v)| (k.to_owned(), v)).collect()
}

#[test]
fn open_files_per_port_and_per_wec() {
    let prefix = format!("wectest_{}_fds_", std::process::id());
    struct Guard(String);
    impl Drop for Guard {
        fn drop(&mut self) {
            let _ = remove_prefix_files(&self.0);
        }
    }
    let _guard = Guard(prefix.clone());
    let daemon = open_node(&prefix, "daemon").unwrap();
    let plant = open_node(&prefix, "plant").unwrap();
    let mut subs = Vec::new();
    let mut pubs = Vec::new();
    let mut outputs = Vec::new();
    let mut statuses = Vec::new();

    // A port holds the service's static config (`.service`) and dynamic config (`.dynamic`)
    // and its own port tag; a publisher its data segment too; a notifier no more.
    let sub = opened_by("subscriber without listener", || {
        subs.push(
            TopicSubscriber::<SensorSample>::open_without_listener(&daemon, &sensors_service(0))
                .unwrap(),
        )
    });
    assert_eq!(
        sub,
        kinds(&[("dynamic", 1), ("port_tag", 1), ("service", 1)])
    );
    let quiet = opened_by("publisher without notifier", || {
        outputs.push(
            TopicPublisher::<Estimate>::open_without_notifier(
                &daemon,
                &estimate_service(0, FilterKind::Ekf),
            )
            .unwrap(),
        )
    });
    assert_eq!(
        quiet,
        kinds(&[("data", 1), ("dynamic", 1), ("port_tag", 1), ("service", 1)])
    );
    let full = opened_by("publisher with notifier", || {
        statuses.push(
            TopicPublisher::<EstimatorStatus>::open(&daemon, &status_service(0, FilterKind::Ekf))
                .unwrap(),
        )
    });
    assert_eq!(
        full,
        kinds(&[("data", 1), ("dynamic", 2), ("port_tag", 2), ("service", 2)])
    );
    // A connection: one `.connection` on each side, and the subscriber maps the publisher's
    // data segment.
    opened_by("the plant's publisher with notifier (connects)", || {
        pubs.push(TopicPublisher::<SensorSample>::open(&plant, &sensors_service(0)).unwrap())
    });
    let connected = opened_by("subscriber side of the connection", || {
        pubs[0].send(&SensorSample::default()).unwrap();
        while subs[0].try_recv().unwrap().is_none() {}
    });
    assert_eq!(connected, kinds(&[("connection", 1), ("data", 1)]));
    // A subscriber with a listener: the subscriber's 3 and its connection's 2 as above, the
    // event service's configs, the listener's port tag, its event manager and its socket.
    let listener = opened_by("subscriber with listener (connects)", || {
        subs.push(TopicSubscriber::<SensorSample>::open(&plant, &sensors_service(0)).unwrap())
    });
    assert_eq!(
        listener,
        kinds(&[
            ("connection", 1),
            ("data", 1),
            ("dynamic", 2),
            ("event_mgmt", 1),
            ("port_tag", 2),
            ("service", 2),
            ("socket", 1)
        ])
    );

    // The daemon's share of one WEC (one filter, no forecast), before its peers connect:
    // topic events off 11, on 17. With the sensors' connection (2) and one reader of each
    // output (1 each): 15 and 21, i.e. 1,000 WECs in 15,000 open files, or 21,000 (over this
    // machine's limit of 20,000) with topic events on.
    let per_wec_off = opened_by("one WEC of the daemon, topic events off", || {
        subs.push(
            TopicSubscriber::<SensorSample>::open_without_listener(&daemon, &sensors_service(1))
                .unwrap(),
        );
        outputs.push(
            TopicPublisher::<Estimate>::open_without_notifier(
                &daemon,
                &estimate_service(1, FilterKind::Ekf),
            )
            .unwrap(),
        );
        statuses.push(
            TopicPublisher::<EstimatorStatus>::open_without_notifier(
                &daemon,
                &status_service(1, FilterKind::Ekf),
            )
            .unwrap(),
        );
    });
    let per_wec_on = opened_by("one WEC of the daemon, topic events on", || {
        subs.push(
            TopicSubscriber::<SensorSample>::open_without_listener(&daemon, &sensors_service(2))
                .unwrap(),
        );
        outputs.push(
            TopicPublisher::<Estimate>::open(&daemon, &estimate_service(2, FilterKind::Ekf))
                .unwrap(),
        );
        statuses.push(
            TopicPublisher::<EstimatorStatus>::open(&daemon, &status_service(2, FilterKind::Ekf))
                .unwrap(),
        );
    });
    assert_eq!(per_wec_off.values().sum::<i64>(), 11);
    assert_eq!(per_wec_on.values().sum::<i64>(), 17);
    assert!(!outputs[0].has_notifier() && statuses[0].has_notifier());
}
