//! The closed loop across processes: `wec-sim run --pto active`, `wec-estimator` and
//! `wec-controller --controller passive`, started as a user starts them. The plant applies the
//! controller's commands; it clamps a command beyond the force limit and rejects a non-finite
//! one, one for another WEC and a stale one, counting each; when the controller is killed it
//! falls back to its passive damping, says so in its truth and its log, and a new controller
//! takes over again. The buoy stays within its stroke and finite throughout.
//!
//! Nothing here asserts a latency: the waits are generous, and a command that a loaded machine
//! delays past the plant's timeout is simply sent again.

use std::time::{Duration, Instant};

use wec_config::WecConfig;
use wec_messages::{
    PlantTruth, PtoCommand, TRUTH_COMMAND_CLAMPED, TRUTH_COMMAND_REJECTED, TRUTH_PTO_ACTIVE,
    TRUTH_PTO_FALLBACK, pto_command_service, truth_service,
};
use wec_tests::Deployment;
use wec_transport::{Shutdown, TopicPublisher, TopicSubscriber, WaitConfig, Waiter, open_node};

const LONG: Duration = Duration::from_secs(60);
const STOP: Duration = Duration::from_secs(10);

/// Reads the truth (event-driven) until `pred` holds for a sample or `timeout` passes; checks
/// every sample it reads on the way: finite, and within reach of the stroke's end stops.
/// Returns the last sample read and whether `pred` held.
fn watch(
    truth: &TopicSubscriber<PlantTruth>,
    timeout: Duration,
    mut pred: impl FnMut(&PlantTruth) -> bool,
) -> (Option<PlantTruth>, bool) {
    let limit = WecConfig::default().stroke.limit_m;
    let mut waiter = Waiter::new(WaitConfig::event()).unwrap();
    let shutdown = Shutdown::new();
    let t0 = Instant::now();
    let mut last = None;
    while t0.elapsed() < timeout {
        waiter.wait(std::slice::from_ref(truth), &shutdown).unwrap();
        while let Some(t) = truth.try_recv().unwrap() {
            assert!(
                t.z_m.is_finite() && t.v_mps.is_finite() && t.f_em_n.is_finite(),
                "the plant diverged: {t:?}"
            );
            assert!(t.z_m.abs() < limit + 0.3, "beyond the end stops: {t:?}");
            last = Some(t);
            if pred(&t) {
                return (last, true);
            }
        }
    }
    (last, false)
}

fn controlled(t: &PlantTruth) -> bool {
    t.flags & TRUTH_PTO_ACTIVE != 0 && t.flags & TRUTH_PTO_FALLBACK == 0
}

/// Sends `cmd` (for the plant's newest sample) until a truth sample shows `flag`, a few times.
fn send_until_flagged(
    publisher: &TopicPublisher<PtoCommand>,
    truth: &TopicSubscriber<PlantTruth>,
    mut cmd: PtoCommand,
    source_offset: i64,
    flag: u32,
) -> bool {
    for _ in 0..20 {
        let (last, _) = watch(truth, Duration::from_millis(50), |_| false);
        let Some(last) = last else { continue };
        cmd.source_seq = last.seq.saturating_add_signed(source_offset);
        publisher.send_with(|m| *m = cmd).unwrap();
        if watch(truth, Duration::from_secs(2), |t| t.flags & flag != 0).1 {
            return true;
        }
    }
    false
}

#[test]
fn the_plant_applies_commands_rejects_bad_ones_and_falls_back_when_the_controller_dies() {
    let mut d = Deployment::new("closedloop");
    let summary = d.path("plant.json");
    d.start(
        "estimator",
        "wec-estimator",
        &["--wec-ids", "0", "--filter", "ekf"],
    );
    assert!(
        d.wait_for_log("estimator", "estimator running", LONG),
        "{}",
        d.log("estimator")
    );
    let controller = ["--wec", "0", "--controller", "passive"];
    d.start("controller", "wec-controller", &controller);
    let node = open_node(&d.prefix, "test-probe").unwrap();
    let truth = TopicSubscriber::<PlantTruth>::open(&node, &truth_service(0)).unwrap();
    d.start(
        "plant",
        "wec-sim",
        &[
            "run",
            "--scenario",
            "s3",
            "--duration",
            "0",
            "--pto",
            "active",
            "--json-summary",
            summary.to_str().unwrap(),
        ],
    );

    // 1. The controller's commands drive the converter, period after period (2 s of them).
    let mut run = 0u32;
    assert!(
        watch(&truth, LONG, |t| {
            run = if controlled(t) { run + 1 } else { 0 };
            run >= 2000
        })
        .1,
        "the plant never followed the controller\n{}\n{}",
        d.log("plant"),
        d.log("controller")
    );

    // 2. The controller dies: the converter falls back, flags it and logs it.
    d.signal("controller", libc::SIGKILL);
    let _ = d.wait("controller", STOP);
    assert!(
        watch(&truth, LONG, |t| t.flags & TRUTH_PTO_FALLBACK != 0).1,
        "no fallback after the controller died\n{}",
        d.log("plant")
    );
    assert!(
        d.wait_for_log("plant", "falls back to its passive damping", LONG),
        "{}",
        d.log("plant")
    );

    // 3. Bad commands from another publisher.
    {
        let publisher = TopicPublisher::<PtoCommand>::open(&node, &pto_command_service(0)).unwrap();
        let limit = WecConfig::default().converter.force_limit_n;
        let valid = PtoCommand {
            wec_id: 0,
            ..PtoCommand::default()
        };
        let cases = [
            (
                "beyond the force limit",
                PtoCommand {
                    force_n: 3.0 * limit,
                    ..valid
                },
                0,
                TRUTH_COMMAND_CLAMPED,
            ),
            (
                "non-finite",
                PtoCommand {
                    force_n: f64::NAN,
                    ..valid
                },
                0,
                TRUTH_COMMAND_REJECTED,
            ),
            (
                "for another WEC",
                PtoCommand { wec_id: 7, ..valid },
                0,
                TRUTH_COMMAND_REJECTED,
            ),
            ("stale", valid, -1000, TRUTH_COMMAND_REJECTED),
        ];
        for (what, cmd, offset, flag) in cases {
            assert!(
                send_until_flagged(&publisher, &truth, cmd, offset, flag),
                "a command {what}: never flagged\n{}",
                d.log("plant")
            );
        }
        // Without a controller the converter is back in its fallback.
        assert!(watch(&truth, LONG, |t| t.flags & TRUTH_PTO_FALLBACK != 0).1);
    }

    // 4. A new controller takes over.
    d.start("controller", "wec-controller", &controller);
    assert!(
        watch(&truth, LONG, controlled).1,
        "the new controller did not take over\n{}",
        d.log("plant")
    );
    assert!(
        d.wait_for_log("plant", "PTO commands resumed", LONG),
        "{}",
        d.log("plant")
    );

    d.stop("controller", STOP);
    d.stop("plant", STOP);
    d.stop("estimator", STOP);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    let c = &json["pto"]["counters"];
    eprintln!("plant's PTO counters: {c}");
    for key in [
        "clamped",
        "rejected_non_finite",
        "rejected_wrong_wec",
        "rejected_stale",
        "accepted",
    ] {
        assert!(c[key].as_u64().unwrap() >= 1, "{key}: {c}");
    }
    assert!(c["fallback_entries"].as_u64().unwrap() >= 2, "{c}");
    assert!(json["pto"]["latency_ns"]["count"].as_u64().unwrap() > 0);
}
