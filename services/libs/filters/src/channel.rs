//! One WEC's input handling and filters: the per-sample logic of the daemon, free of IPC so that
//! tests (and property tests) drive it directly.
//!
//! For every sensor sample, in this order:
//! 1. a sample for another WEC id is rejected (counted, nothing published: its contents belong to
//!    another buoy);
//! 2. a sequence number at or below the last one is a duplicate or out of order: dropped,
//!    counted, nothing published. Exception: after the input went stale, or after a backward
//!    jump longer than the gap limit, a lower number is a restarted publisher: the filter resets
//!    and the new stream is accepted;
//! 3. a gap of missing sequence numbers is bridged by predicting through the missing periods
//!    with the last generator force held (flag GAP_FILLED); a gap longer than the configured
//!    limit resets the filter instead (flag FILTER_RESET);
//! 4. a non-finite or physically impossible value, a sample not flagged valid, or a sample time
//!    that goes backwards is rejected: the filter predicts only (flag SAMPLE_REJECTED);
//! 5. an innovation whose NIS exceeds the gate skips the update (flag UPDATE_GATED), unless the
//!    gate is suspended: when the median NIS of a second's innovations exceeded
//!    `suspend_gate_median_nis`, every innovation is wide, not a few: the filter's measurement
//!    noise is understated (a sensor noisier than its data sheet), and gating the tails of
//!    every second starves the filter of its measurements; updates are then applied (counted in
//!    `gate_suspended`) until a second's median is back under the limit;
//! 6. a non-finite state or covariance after the step resets the filter (flag FILTER_RESET) and
//!    the reset state is published instead, so a controller never receives a non-finite number.
//!
//! Counters add up: `received = used + rejected + dropped`, where `used` counts samples that
//! reached the filter (whether its update was applied or gated).

use wec_config::estimator::InputRules;
use wec_messages::{
    ESTIMATE_CONVERGING, ESTIMATE_FILTER_RESET, ESTIMATE_GAP_FILLED, ESTIMATE_SAMPLE_REJECTED,
    ESTIMATE_STALE_INPUT, ESTIMATE_UPDATE_GATED, Estimate as EstimateMsg, ExcitationForecast,
    FORECAST_MAX_HORIZONS, FilterKind, SENSOR_F_EM_VALID, SENSOR_Z_VALID, SensorSample,
};

use crate::{ExcitationForecaster, Filter, StateEstimator};

/// What happened to the samples of one channel. `received = used + rejected + dropped`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    /// Samples taken from the topic.
    pub received: u64,
    /// Samples that reached the filter (update applied or gated).
    pub used: u64,
    /// Samples with a wrong WEC id, a non-finite or impossible value, a missing validity flag or
    /// a time stamp that went backwards.
    pub rejected: u64,
    /// Duplicate or out-of-order samples.
    pub dropped: u64,
    /// Missing sensor periods predicted through.
    pub gap_filled: u64,
    /// Used samples whose update the NIS gate skipped.
    pub gated: u64,
    /// Used samples whose NIS exceeded the gate but were applied, the gate being suspended.
    pub gate_suspended: u64,
    /// Filter resets (long gap, publisher restart, non-finite state).
    pub resets: u64,
    /// Estimates published.
    pub published: u64,
}

impl Counters {
    /// Whether every received sample is accounted for exactly once.
    pub fn add_up(&self) -> bool {
        self.received == self.used + self.rejected + self.dropped
    }
}

/// Whether an innovation's NIS is beyond the gate (a NIS that is not a number is).
#[inline]
fn beyond(nis: f64, gate: f64) -> bool {
    nis.is_nan() || nis > gate
}

/// One WEC and one filter: the input guard in front of the filter.
#[derive(Debug, Clone)]
pub struct Channel {
    wec_id: u32,
    kind: FilterKind,
    filter: Filter,
    rules: InputRules,
    stale_after_ns: u64,
    last_seq: Option<u64>,
    last_sample_time_ns: u64,
    last_receive_ns: Option<u64>,
    /// f_em of the last used sample: the input u of the next prediction (held through gaps and
    /// rejected samples).
    last_f_em_n: f64,
    counters: Counters,
    /// The gate's check: innovations in this second, those whose NIS exceeded
    /// `suspend_gate_median_nis`, and whether the gate is suspended.
    gate_checked: u32,
    gate_exceeded: u32,
    gate_off: bool,
    gate_window: u32,
}

impl Channel {
    /// A channel for WEC `wec_id` running `filter`, with samples expected every `period_s`.
    pub fn new(wec_id: u32, filter: Filter, rules: InputRules) -> Self {
        let period_s = filter.sample_period_s();
        let kind = filter.kind();
        Self {
            wec_id,
            kind,
            stale_after_ns: (rules.stale_after_periods * period_s * 1e9) as u64,
            filter,
            rules,
            last_seq: None,
            last_sample_time_ns: 0,
            last_receive_ns: None,
            last_f_em_n: 0.0,
            counters: Counters::default(),
            gate_checked: 0,
            gate_exceeded: 0,
            gate_off: false,
            gate_window: ((1.0 / period_s).round() as u32).max(1),
        }
    }

    /// The WEC this channel serves.
    pub fn wec_id(&self) -> u32 {
        self.wec_id
    }

    /// The filter kind.
    pub fn kind(&self) -> FilterKind {
        self.kind
    }

    /// The counters so far.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The filter.
    pub fn filter(&self) -> &Filter {
        &self.filter
    }

    /// The sequence number of the last accepted sample.
    pub fn last_seq(&self) -> Option<u64> {
        self.last_seq
    }

    /// When the last sample of this WEC arrived (monotonic ns).
    pub fn last_receive_ns(&self) -> Option<u64> {
        self.last_receive_ns
    }

    /// Whether no sample arrived for longer than the stale limit before `now_ns`.
    pub fn is_stale(&self, now_ns: u64) -> bool {
        self.last_receive_ns
            .is_some_and(|t| now_ns.saturating_sub(t) > self.stale_after_ns)
    }

    /// Writes the forecast that follows `estimate` (this channel's latest) into `slot`: f_ex at
    /// `horizon_count` horizons `horizon_step_s` apart (at most [`FORECAST_MAX_HORIZONS`]),
    /// the later entries zeroed; `send_time_ns` is left 0 for the publisher to stamp. The
    /// filter's own excitation model predicts (`[forecast] method = "filter"`).
    /// Allocation-free: the daemon writes straight into the loaned shared-memory sample.
    pub fn write_forecast(
        &self,
        estimate: &EstimateMsg,
        horizon_step_s: f64,
        horizon_count: usize,
        slot: &mut ExcitationForecast,
    ) {
        self.write_forecast_with(
            &mut ExcitationForecaster::Filter,
            estimate,
            horizon_step_s,
            horizon_count,
            slot,
        );
    }

    /// [`Channel::write_forecast`] with the predictions of `forecaster` (fed with this
    /// channel's estimates by [`ExcitationForecaster::observe`]; it falls back to the filter's
    /// own model until it is ready). Allocation-free.
    pub fn write_forecast_with(
        &self,
        forecaster: &mut ExcitationForecaster,
        estimate: &EstimateMsg,
        horizon_step_s: f64,
        horizon_count: usize,
        slot: &mut ExcitationForecast,
    ) {
        let n = horizon_count.clamp(1, FORECAST_MAX_HORIZONS);
        slot.seq = estimate.seq;
        slot.sample_time_ns = estimate.sample_time_ns;
        slot.sensor_send_time_ns = estimate.sensor_send_time_ns;
        slot.send_time_ns = 0;
        slot.horizon_step_s = horizon_step_s;
        forecaster.forecast_into(
            &self.filter,
            horizon_step_s,
            &mut slot.f_ex_n[..n],
            &mut slot.var_f_ex_n2[..n],
        );
        slot.f_ex_n[n..].fill(0.0);
        slot.var_f_ex_n2[n..].fill(0.0);
        slot.wec_id = self.wec_id;
        slot.filter_kind = self.kind.as_u32();
        slot.horizon_count = n as u32;
        slot.flags = estimate.flags;
    }

    /// Whether the filter is still in its initial transient.
    pub fn is_converging(&self) -> bool {
        self.filter.estimate().converging
    }

    fn reset(&mut self) {
        self.filter.reset();
        self.last_f_em_n = 0.0;
        self.counters.resets += 1;
        (self.gate_checked, self.gate_exceeded, self.gate_off) = (0, 0, false);
    }

    /// Whether the NIS gate is suspended (module docs, step 5).
    pub fn gate_suspended(&self) -> bool {
        self.gate_off
    }

    /// One innovation's NIS into the gate's check; at the end of each second, whether the gate
    /// is suspended for the next (more than half the second's NIS above the limit: its median).
    #[inline]
    fn check_gate_rate(&mut self, nis: f64) {
        self.gate_checked += 1;
        if beyond(nis, self.rules.suspend_gate_median_nis) {
            self.gate_exceeded += 1;
        }
        if self.gate_checked >= self.gate_window {
            self.gate_off = 2 * self.gate_exceeded > self.gate_window;
            (self.gate_checked, self.gate_exceeded) = (0, 0);
        }
    }

    /// Handles one sensor sample received at `receive_ns` (monotonic). Returns the estimate to
    /// publish, or `None` for a sample that is dropped or belongs to another WEC. The estimate's
    /// `send_time_ns` is left 0 for the publisher to stamp.
    pub fn on_sample(&mut self, s: &SensorSample, receive_ns: u64) -> Option<EstimateMsg> {
        self.counters.received += 1;
        if s.wec_id != self.wec_id {
            self.counters.rejected += 1;
            return None;
        }
        let mut flags = 0u32;
        let stale = self.is_stale(receive_ns);
        if stale {
            flags |= ESTIMATE_STALE_INPUT;
        }
        let mut restarted = false;
        if let Some(last) = self.last_seq {
            if s.seq <= last {
                // A publisher that restarted counts from 0 again: after a silence, or a jump
                // back beyond anything a reordering could explain, take the new stream.
                if stale || last - s.seq > self.rules.max_gap_samples {
                    self.reset();
                    restarted = true;
                    flags |= ESTIMATE_FILTER_RESET;
                } else {
                    self.counters.dropped += 1;
                    return None;
                }
            } else {
                let missing = s.seq - last - 1;
                if missing > self.rules.max_gap_samples {
                    self.reset();
                    restarted = true;
                    flags |= ESTIMATE_FILTER_RESET;
                } else if missing > 0 {
                    for _ in 0..missing {
                        self.filter.predict(self.last_f_em_n);
                    }
                    self.counters.gap_filled += missing;
                    flags |= ESTIMATE_GAP_FILLED;
                }
            }
        }
        self.last_receive_ns = Some(receive_ns);

        let time_ok =
            restarted || self.last_seq.is_none() || s.sample_time_ns >= self.last_sample_time_ns;
        let valid = time_ok
            && s.flags & (SENSOR_Z_VALID | SENSOR_F_EM_VALID) == SENSOR_Z_VALID | SENSOR_F_EM_VALID
            && s.z_m.is_finite()
            && s.z_m.abs() <= self.rules.max_abs_z_m
            && s.f_em_n.is_finite()
            && s.f_em_n.abs() <= self.rules.max_abs_f_em_n;
        self.last_seq = Some(s.seq);
        if time_ok {
            self.last_sample_time_ns = s.sample_time_ns;
        }

        self.filter.predict(self.last_f_em_n);
        let (mut innovation_m, mut nis) = (0.0, 0.0);
        if valid {
            let gate = if self.gate_off {
                f64::INFINITY
            } else {
                self.rules.nis_gate
            };
            let upd = self.filter.update(s.z_m, gate);
            self.check_gate_rate(upd.nis);
            if upd.applied {
                innovation_m = upd.innovation_m;
                nis = upd.nis;
                if beyond(upd.nis, self.rules.nis_gate) {
                    self.counters.gate_suspended += 1;
                }
            } else {
                flags |= ESTIMATE_UPDATE_GATED;
                self.counters.gated += 1;
                if upd.innovation_m.is_finite() && upd.nis.is_finite() {
                    innovation_m = upd.innovation_m;
                    nis = upd.nis;
                }
            }
            self.counters.used += 1;
            self.last_f_em_n = s.f_em_n;
        } else {
            flags |= ESTIMATE_SAMPLE_REJECTED;
            self.counters.rejected += 1;
        }

        let mut est = self.filter.estimate();
        let finite = [
            est.excitation_force_n,
            est.excitation_force_var_n2,
            est.heave_velocity_mps,
            est.heave_velocity_var_m2ps2,
            est.heave_displacement_m,
            est.heave_displacement_var_m2,
        ]
        .iter()
        .all(|x| x.is_finite());
        if !finite || self.filter.health().is_err() {
            self.reset();
            flags |= ESTIMATE_FILTER_RESET;
            innovation_m = 0.0;
            nis = 0.0;
            est = self.filter.estimate();
        }
        if est.converging {
            flags |= ESTIMATE_CONVERGING;
        }
        self.counters.published += 1;
        Some(EstimateMsg {
            seq: s.seq,
            sample_time_ns: s.sample_time_ns,
            sensor_send_time_ns: s.send_time_ns,
            receive_time_ns: receive_ns,
            send_time_ns: 0,
            f_ex_n: est.excitation_force_n,
            v_mps: est.heave_velocity_mps,
            z_m: est.heave_displacement_m,
            var_f_ex_n2: est.excitation_force_var_n2,
            var_v_m2ps2: est.heave_velocity_var_m2ps2,
            var_z_m2: est.heave_displacement_var_m2,
            innovation_m,
            nis,
            wec_id: self.wec_id,
            filter_kind: self.kind.as_u32(),
            flags,
            _reserved: 0,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use wec_config::{EstimatorConfig, FilterKind, WecConfig};

    const TS_NS: u64 = 1_000_000;

    fn channel(choice: FilterKind) -> Channel {
        channel_adapting(choice, true)
    }

    /// The shipped filter, with its noise adaptation or with the configured noise held.
    fn channel_adapting(choice: FilterKind, adapt: bool) -> Channel {
        let est = EstimatorConfig::default();
        let mut tuning = est.tuning(choice).clone();
        if !adapt {
            tuning.noise_adaptation = None;
        }
        let filter = Filter::new(
            choice,
            &WecConfig::default(),
            &wec_model::HydroTable::default(),
            &tuning,
            1e-3,
        )
        .unwrap();
        Channel::new(7, filter, est.input)
    }

    /// A plausible sample: a slow heave oscillation with the generator opposing it.
    fn sample(seq: u64) -> SensorSample {
        let t = seq as f64 * 1e-3;
        let w = 2.0 * std::f64::consts::PI / 8.0;
        SensorSample {
            seq,
            sample_time_ns: seq * TS_NS,
            send_time_ns: 0,
            z_m: 0.5 * (w * t).sin(),
            f_em_n: -13_000.0 * 0.5 * w * (w * t).cos(),
            wec_id: 7,
            flags: SENSOR_Z_VALID | SENSOR_F_EM_VALID,
        }
    }

    fn assert_finite(e: &EstimateMsg) {
        assert!(e.is_finite(), "non-finite field in {e:?}");
    }

    #[test]
    fn clean_stream_gives_one_estimate_per_sample() {
        let mut ch = channel(FilterKind::Ekf);
        for k in 0..2000 {
            let e = ch.on_sample(&sample(k), k * TS_NS).expect("estimate");
            assert_eq!(e.seq, k);
            assert_eq!(
                e.flags & !ESTIMATE_CONVERGING,
                0,
                "seq {k}: flags {:#x}",
                e.flags
            );
            assert_finite(&e);
        }
        let c = ch.counters();
        assert_eq!((c.received, c.used, c.published), (2000, 2000, 2000));
        assert!(c.add_up());
    }

    /// Outliers stay gated, even 100 a second; a sensor four times noisier than the filter's R
    /// widens every innovation, and the gate steps aside (counted) instead of starving the
    /// filter, then returns when the noise does (a filter with its configured noise held: the
    /// shipped one also rescales its noise, next test).
    #[test]
    fn the_gate_holds_outliers_and_steps_aside_for_understated_noise() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let noise =
            |sd: f64, rng: &mut rand_chacha::ChaCha8Rng| Normal::new(0.0, sd).unwrap().sample(rng);
        let mut ch = channel_adapting(FilterKind::Ekf, false);
        let mut seq = 0u64;
        // 20 s of the filter's own noise (1 mm), with 100 outliers of 0.1 m every second.
        for _ in 0..20_000 {
            let mut s = sample(seq);
            s.z_m += noise(1e-3, &mut rng);
            if seq.is_multiple_of(10) && seq > 5000 {
                s.z_m += 0.1;
            }
            ch.on_sample(&s, seq * TS_NS);
            seq += 1;
        }
        let c = *ch.counters();
        assert!(c.gated >= 100 * 14, "outliers gated: {c:?}");
        assert_eq!(c.gate_suspended, 0, "{c:?}");
        assert!(!ch.gate_suspended());
        // 10 s of 4 mm noise: the gate steps aside.
        for _ in 0..10_000 {
            let mut s = sample(seq);
            s.z_m += noise(4e-3, &mut rng);
            ch.on_sample(&s, seq * TS_NS);
            seq += 1;
        }
        assert!(ch.gate_suspended(), "{:?}", ch.counters());
        let c2 = *ch.counters();
        assert!(c2.gate_suspended > 500, "{c2:?}");
        assert!(c2.add_up());
        // and back to 1 mm: the gate returns within a few seconds.
        for _ in 0..5_000 {
            let mut s = sample(seq);
            s.z_m += noise(1e-3, &mut rng);
            ch.on_sample(&s, seq * TS_NS);
            seq += 1;
        }
        assert!(!ch.gate_suspended(), "{:?}", ch.counters());
    }

    /// The shipped filter matches its noise to a sensor four times noisier than configured: the
    /// noise scale rises towards 16 (the variance's factor) and the gate, after stepping aside
    /// while it does, is back before the noise ends; back at 1 mm the scale comes down again.
    #[test]
    fn the_noise_adaptation_takes_over_from_the_gate() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(12);
        let noise =
            |sd: f64, rng: &mut rand_chacha::ChaCha8Rng| Normal::new(0.0, sd).unwrap().sample(rng);
        let mut ch = channel(FilterKind::Ekf);
        let mut seq = 0u64;
        let mut run = |ch: &mut Channel, seconds: u64, sd: f64| {
            for _ in 0..seconds * 1000 {
                let mut s = sample(seq);
                s.z_m += noise(sd, &mut rng);
                ch.on_sample(&s, seq * TS_NS);
                seq += 1;
            }
        };
        run(&mut ch, 20, 1e-3);
        let nominal = ch.filter().noise_scale();
        assert!((0.5..2.0).contains(&nominal), "{nominal}");
        run(&mut ch, 90, 4e-3);
        let noisy = ch.filter().noise_scale();
        assert!((8.0..=24.0).contains(&noisy), "{noisy}");
        assert!(!ch.gate_suspended(), "{:?}", ch.counters());
        run(&mut ch, 90, 1e-3);
        let back = ch.filter().noise_scale();
        assert!(back < 3.0, "{back}");
        assert!(ch.counters().add_up());
    }

    #[test]
    fn duplicates_and_reordered_samples_are_dropped() {
        let mut ch = channel(FilterKind::Kf);
        for k in 0..10 {
            ch.on_sample(&sample(k), k * TS_NS).unwrap();
        }
        assert!(ch.on_sample(&sample(9), 10 * TS_NS).is_none());
        assert!(ch.on_sample(&sample(5), 10 * TS_NS).is_none());
        let c = ch.counters();
        assert_eq!((c.received, c.dropped, c.published), (12, 2, 10));
        assert!(c.add_up());
    }

    #[test]
    fn a_gap_is_bridged_and_a_long_gap_resets() {
        let mut ch = channel(FilterKind::Ekf);
        let max_gap = EstimatorConfig::default().input.max_gap_samples;
        for k in 0..100 {
            ch.on_sample(&sample(k), k * TS_NS).unwrap();
        }
        let e = ch.on_sample(&sample(105), 105 * TS_NS).unwrap();
        assert_ne!(e.flags & ESTIMATE_GAP_FILLED, 0);
        assert_eq!(ch.counters().gap_filled, 5);
        let far = 106 + max_gap + 1;
        let e = ch.on_sample(&sample(far), far * TS_NS).unwrap();
        assert_ne!(e.flags & ESTIMATE_FILTER_RESET, 0);
        assert_eq!(ch.counters().resets, 1);
        assert_finite(&e);
    }

    #[test]
    fn bad_values_are_rejected_and_predicted_through() {
        let mut ch = channel(FilterKind::Ekf);
        for k in 0..100 {
            ch.on_sample(&sample(k), k * TS_NS).unwrap();
        }
        let bad = [
            (f64::NAN, 0.0),
            (f64::INFINITY, 0.0),
            (0.0, f64::NEG_INFINITY),
            (1e300, 0.0),
            (0.1, 1e300),
            (50.0, 0.0),
        ];
        for (i, (z, f)) in bad.iter().enumerate() {
            let k = 100 + i as u64;
            let mut s = sample(k);
            s.z_m = *z;
            s.f_em_n = *f;
            let e = ch.on_sample(&s, k * TS_NS).unwrap();
            assert_ne!(e.flags & ESTIMATE_SAMPLE_REJECTED, 0, "{z} {f}");
            assert_finite(&e);
        }
        let mut s = sample(200);
        s.flags = SENSOR_F_EM_VALID;
        assert_ne!(
            ch.on_sample(&s, 200 * TS_NS).unwrap().flags & ESTIMATE_SAMPLE_REJECTED,
            0
        );
        let c = ch.counters();
        assert_eq!(c.rejected, 7);
        assert!(c.add_up());
    }

    #[test]
    fn another_wec_and_a_backward_time_are_rejected() {
        let mut ch = channel(FilterKind::Ekf);
        for k in 0..10 {
            ch.on_sample(&sample(k), k * TS_NS).unwrap();
        }
        let mut other = sample(10);
        other.wec_id = 8;
        assert!(ch.on_sample(&other, 10 * TS_NS).is_none());
        let mut back = sample(10);
        back.sample_time_ns = 0;
        let e = ch.on_sample(&back, 10 * TS_NS).unwrap();
        assert_ne!(e.flags & ESTIMATE_SAMPLE_REJECTED, 0);
        assert_eq!(ch.counters().rejected, 2);
        assert!(ch.counters().add_up());
    }

    #[test]
    fn a_restarted_publisher_is_taken_after_the_input_went_stale() {
        let mut ch = channel(FilterKind::Ekf);
        for k in 0..500 {
            ch.on_sample(&sample(k), k * TS_NS).unwrap();
        }
        // Silence of one second (stale after 10 periods), then a new stream from seq 0.
        let t = 1500 * TS_NS;
        assert!(ch.is_stale(t));
        let e = ch.on_sample(&sample(0), t).expect("new stream accepted");
        assert_ne!(e.flags & ESTIMATE_FILTER_RESET, 0);
        assert_ne!(e.flags & ESTIMATE_STALE_INPUT, 0);
        let e = ch.on_sample(&sample(1), t + TS_NS).unwrap();
        assert_eq!(e.flags & (ESTIMATE_FILTER_RESET | ESTIMATE_STALE_INPUT), 0);
    }

    /// One thing that can happen to a sample on its way in.
    #[derive(Debug, Clone)]
    enum Fault {
        Clean,
        Value(f64, f64),
        Duplicate,
        Reorder(u64),
        Gap(u64),
        TimeBack,
        OtherWec,
        NotValid,
    }

    fn fault() -> impl Strategy<Value = Fault> {
        let wild = prop_oneof![
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(1e300),
            Just(-1e300),
            -1e7..1e7f64,
            -10.0..10.0f64,
        ];
        prop_oneof![
            6 => Just(Fault::Clean),
            1 => (wild.clone(), wild).prop_map(|(z, f)| Fault::Value(z, f)),
            1 => Just(Fault::Duplicate),
            1 => (1..50u64).prop_map(Fault::Reorder),
            1 => prop_oneof![1..10u64, 10..1000u64, 1000..1_000_000u64].prop_map(Fault::Gap),
            1 => Just(Fault::TimeBack),
            1 => Just(Fault::OtherWec),
            1 => Just(Fault::NotValid),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// Whatever arrives: no panic, nothing non-finite published, every sample accounted for.
        #[test]
        fn any_input_is_handled(faults in proptest::collection::vec(fault(), 1..400), kf in any::<bool>()) {
            let mut ch = channel(if kf { FilterKind::Kf } else { FilterKind::Ekf });
            let mut seq = 0u64;
            let mut now = 0u64;
            for f in faults {
                now += TS_NS;
                let mut s = sample(seq);
                match f {
                    Fault::Clean => {}
                    Fault::Value(z, fe) => { s.z_m = z; s.f_em_n = fe; }
                    Fault::Duplicate => { s = sample(seq.saturating_sub(1)); }
                    Fault::Reorder(back) => { s = sample(seq.saturating_sub(back)); }
                    Fault::Gap(n) => { seq += n; s = sample(seq); now += n * TS_NS; }
                    Fault::TimeBack => { s.sample_time_ns = s.sample_time_ns.saturating_sub(5 * TS_NS); }
                    Fault::OtherWec => { s.wec_id = 3; }
                    Fault::NotValid => { s.flags = 0; }
                }
                if let Some(e) = ch.on_sample(&s, now) {
                    assert_finite(&e);
                    prop_assert_eq!(e.seq, s.seq);
                }
                seq += 1;
            }
            let c = *ch.counters();
            prop_assert!(c.add_up(), "{:?}", c);
            prop_assert!(ch.filter().health().is_ok());
        }
    }
}
