//! The active power take-off's command handling: what the converter does with each
//! [`PtoCommand`] a controller sends, and when it falls back to its safe passive damping.
//!
//! The plant is at sample k; a command that arrives before the plant steps to k + 1 acts on
//! the period [k, k+1] from its arrival (a fraction of the period, see [`PtoSupervisor::receive`]):
//!
//! | command | verdict |
//! |---|---|
//! | for another WEC | rejected ([`Verdict::WrongWec`]) |
//! | a non-finite field | rejected ([`Verdict::NonFinite`]) |
//! | damping < 0, \|damping\| or \|stiffness\| > [`MAX_FEEDBACK_GAIN`] | rejected ([`Verdict::OutOfRange`]) |
//! | computed from a sample more than `command_timeout_periods` before k, after k, or before the command in force | rejected ([`Verdict::Stale`]) |
//! | \|force\| beyond the force limit | clamped to the limit and applied ([`Verdict::Clamped`]) |
//! | otherwise | applied ([`Verdict::Accepted`]) |
//!
//! The newest accepted command stays in force until the next. With no accepted command in the
//! last `command_timeout_periods` periods (and before the first), the converter applies the
//! fallback damping `f = -B_fb v` (`converter.fallback_damping_n_s_per_m`), which keeps the buoy
//! stable whatever the sea; the next accepted command resumes control. The converter saturates
//! every reference at its force limit, so no command can make the plant diverge.
//!
//! Nothing here allocates, locks or logs: the process counts ([`PtoCounters`]) and logs the
//! fallback's transitions ([`PtoSupervisor::take_transition`]).

use serde::{Deserialize, Serialize};
use wec_config::WecConfig;
use wec_messages::{
    PtoCommand, TRUTH_COMMAND_CLAMPED, TRUTH_COMMAND_REJECTED, TRUTH_PTO_ACTIVE, TRUTH_PTO_FALLBACK,
};
use wec_model::pto::ConverterLaw;

use crate::generator::PtoReference;

/// The largest damping (N s/m) or stiffness magnitude (N/m) a command may ask the converter to
/// apply from its own measurement: 10 MN/m or N s/m, fifty times the hydrostatic stiffness.
pub const MAX_FEEDBACK_GAIN: f64 = 1e7;

/// What the converter did with one command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Applied as sent.
    Accepted,
    /// Applied with its force clamped to the force limit.
    Clamped,
    /// Rejected: for another WEC.
    WrongWec,
    /// Rejected: a non-finite field.
    NonFinite,
    /// Rejected: a negative damping or a feedback gain above [`MAX_FEEDBACK_GAIN`].
    OutOfRange,
    /// Rejected: computed from too old a sample, from one the plant has not produced, or from
    /// one older than the command in force.
    Stale,
}

impl Verdict {
    /// Whether the command was applied.
    pub fn applied(self) -> bool {
        matches!(self, Verdict::Accepted | Verdict::Clamped)
    }
}

/// Counts of the commands and of the periods, since the plant started.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PtoCounters {
    /// Commands received.
    pub received: u64,
    /// Commands applied as sent.
    pub accepted: u64,
    /// Commands applied with their force clamped to the limit.
    pub clamped: u64,
    /// Commands rejected: for another WEC.
    pub rejected_wrong_wec: u64,
    /// Commands rejected: a non-finite field.
    pub rejected_non_finite: u64,
    /// Commands rejected: damping or stiffness out of range.
    pub rejected_out_of_range: u64,
    /// Commands rejected: stale.
    pub rejected_stale: u64,
    /// Periods that ended in the fallback damping.
    pub fallback_periods: u64,
    /// Times the converter fell back (the first period without a command included).
    pub fallback_entries: u64,
}

impl PtoCounters {
    /// Every rejected command.
    pub fn rejected(&self) -> u64 {
        self.rejected_wrong_wec
            + self.rejected_non_finite
            + self.rejected_out_of_range
            + self.rejected_stale
    }
}

/// A change between control and fallback, for the process to log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transition {
    /// No accepted command for the timeout: the fallback damping took over at this sample.
    FellBack {
        /// The sample at whose period's start the fallback took over.
        seq: u64,
        /// The last sample a command was accepted in, if any.
        last_command_seq: Option<u64>,
    },
    /// A command was accepted again: control resumed in the period starting at this sample.
    Resumed {
        /// The sample.
        seq: u64,
    },
}

/// The references over the period being integrated: `before` up to RK4 step `switch_step`,
/// `after` from there (equal when nothing arrived).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PeriodSchedule {
    /// The reference in force at the period's start.
    pub before: PtoReference,
    /// The reference from `switch_step` on.
    pub after: PtoReference,
    /// RK4 step (0 ..= substeps) at which `after` takes over.
    pub switch_step: u32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct InForce {
    reference: PtoReference,
    source_seq: u64,
    /// The plant sample (period start) at which it was accepted.
    accepted_at: u64,
}

/// The converter's command handling for one WEC (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct PtoSupervisor {
    wec_id: u32,
    force_limit_n: f64,
    fallback: PtoReference,
    timeout_periods: u64,
    in_force: Option<InForce>,
    /// Accepted in the current period, with the fraction of the period at its arrival.
    pending: Option<(InForce, f64)>,
    in_fallback: bool,
    period_flags: u32,
    counters: PtoCounters,
    transition: Option<Transition>,
}

impl PtoSupervisor {
    /// The command handling of WEC `wec_id`'s converter (`config/wec.toml` `[converter]`).
    pub fn new(wec: &WecConfig, wec_id: u32) -> Self {
        let c = &wec.converter;
        Self {
            wec_id,
            force_limit_n: ConverterLaw::from_wec(wec).force_limit_n,
            fallback: PtoReference::damping(c.fallback_damping_n_s_per_m),
            timeout_periods: u64::from(c.command_timeout_periods),
            in_force: None,
            pending: None,
            in_fallback: true,
            period_flags: 0,
            counters: PtoCounters::default(),
            transition: None,
        }
    }

    /// The WEC whose commands this converter takes.
    pub fn wec_id(&self) -> u32 {
        self.wec_id
    }

    /// The counters.
    pub fn counters(&self) -> &PtoCounters {
        &self.counters
    }

    /// Whether the fallback damping is in force.
    pub fn in_fallback(&self) -> bool {
        self.in_fallback
    }

    /// The fallback reference.
    pub fn fallback(&self) -> PtoReference {
        self.fallback
    }

    /// The last change between control and fallback, once (for the process's log).
    pub fn take_transition(&mut self) -> Option<Transition> {
        self.transition.take()
    }

    /// Judges a command that arrived `fraction` (0 ..= 1) into the period following sample
    /// `plant_seq` and, if it is applied, schedules it from there. A later accepted command in
    /// the same period replaces an earlier one (the newest wins; only one switch per period).
    pub fn receive(&mut self, cmd: &PtoCommand, plant_seq: u64, fraction: f64) -> Verdict {
        self.counters.received += 1;
        let verdict = self.judge(cmd, plant_seq);
        match verdict {
            Verdict::Accepted => self.counters.accepted += 1,
            Verdict::Clamped => self.counters.clamped += 1,
            Verdict::WrongWec => self.counters.rejected_wrong_wec += 1,
            Verdict::NonFinite => self.counters.rejected_non_finite += 1,
            Verdict::OutOfRange => self.counters.rejected_out_of_range += 1,
            Verdict::Stale => self.counters.rejected_stale += 1,
        }
        if !verdict.applied() {
            self.period_flags |= TRUTH_COMMAND_REJECTED;
            return verdict;
        }
        if verdict == Verdict::Clamped {
            self.period_flags |= TRUTH_COMMAND_CLAMPED;
        }
        let lim = self.force_limit_n;
        let reference = PtoReference {
            force_n: cmd.force_n.clamp(-lim, lim),
            damping_n_s_per_m: cmd.damping_n_s_per_m,
            stiffness_n_per_m: cmd.stiffness_n_per_m,
        };
        let fraction = if fraction.is_finite() {
            fraction.clamp(0.0, 1.0)
        } else {
            0.0
        };
        // The first arrival of the period sets the switch; a newer command replaces the
        // reference from the same step (only one switch per period).
        let fraction = self.pending.map_or(fraction, |(_, f)| f);
        self.pending = Some((
            InForce {
                reference,
                source_seq: cmd.source_seq,
                accepted_at: plant_seq,
            },
            fraction,
        ));
        verdict
    }

    fn judge(&self, cmd: &PtoCommand, plant_seq: u64) -> Verdict {
        if cmd.wec_id != self.wec_id {
            return Verdict::WrongWec;
        }
        if !cmd.is_finite() {
            return Verdict::NonFinite;
        }
        if !(0.0..=MAX_FEEDBACK_GAIN).contains(&cmd.damping_n_s_per_m)
            || cmd.stiffness_n_per_m.abs() > MAX_FEEDBACK_GAIN
        {
            return Verdict::OutOfRange;
        }
        let newest = self
            .pending
            .map(|(p, _)| p.source_seq)
            .or(self.in_force.map(|f| f.source_seq));
        if cmd.source_seq > plant_seq
            || cmd.source_seq.saturating_add(self.timeout_periods) < plant_seq
            || newest.is_some_and(|n| cmd.source_seq < n)
        {
            return Verdict::Stale;
        }
        if cmd.force_n.abs() > self.force_limit_n {
            Verdict::Clamped
        } else {
            Verdict::Accepted
        }
    }

    /// The references for the period from sample `plant_seq` to the next, integrated in
    /// `substeps` RK4 steps; consumes the period's arrivals. Called once per period by the plant.
    pub fn schedule(&mut self, plant_seq: u64, substeps: u32) -> PeriodSchedule {
        let timed_out = self
            .in_force
            .is_none_or(|f| plant_seq.saturating_sub(f.accepted_at) >= self.timeout_periods);
        let before = if timed_out {
            if !self.in_fallback {
                self.in_fallback = true;
                self.counters.fallback_entries += 1;
                self.transition = Some(Transition::FellBack {
                    seq: plant_seq,
                    last_command_seq: self.in_force.map(|f| f.accepted_at),
                });
            } else if self.counters.fallback_entries == 0 {
                // The start: no command yet.
                self.counters.fallback_entries = 1;
            }
            self.fallback
        } else {
            self.in_force.map_or(self.fallback, |f| f.reference)
        };
        match self.pending.take() {
            Some((p, fraction)) => {
                self.in_force = Some(p);
                if self.in_fallback {
                    self.in_fallback = false;
                    self.transition = Some(Transition::Resumed { seq: plant_seq });
                }
                PeriodSchedule {
                    before,
                    after: p.reference,
                    switch_step: ((fraction * f64::from(substeps)).ceil() as u32).min(substeps),
                }
            }
            None => PeriodSchedule {
                before,
                after: before,
                switch_step: substeps,
            },
        }
    }

    /// The truth flags of the sample ending the period just integrated (clears the period's
    /// command flags); counts a fallback period.
    pub fn end_period(&mut self) -> u32 {
        let mut flags = TRUTH_PTO_ACTIVE | std::mem::take(&mut self.period_flags);
        if self.in_fallback {
            flags |= TRUTH_PTO_FALLBACK;
            self.counters.fallback_periods += 1;
        }
        flags
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sup() -> PtoSupervisor {
        PtoSupervisor::new(&WecConfig::default(), 3)
    }

    fn cmd(source_seq: u64, force_n: f64) -> PtoCommand {
        PtoCommand {
            source_seq,
            force_n,
            wec_id: 3,
            ..PtoCommand::default()
        }
    }

    #[test]
    fn starts_in_fallback_and_a_valid_command_takes_over_at_its_arrival() {
        let mut s = sup();
        assert!(s.in_fallback());
        let p = s.schedule(0, 10);
        assert_eq!(p.before, s.fallback());
        assert_eq!(p.switch_step, 10);
        assert_ne!(s.end_period() & TRUTH_PTO_FALLBACK, 0);
        assert_eq!(s.receive(&cmd(1, 5e4), 1, 0.25), Verdict::Accepted);
        let p = s.schedule(1, 10);
        assert_eq!(
            (p.before, p.after.force_n, p.switch_step),
            (s.fallback(), 5e4, 3)
        );
        assert_eq!(s.take_transition(), Some(Transition::Resumed { seq: 1 }));
        assert_eq!(s.end_period() & TRUTH_PTO_FALLBACK, 0);
        // The command stays in force over the next periods.
        let p = s.schedule(2, 10);
        assert_eq!((p.before.force_n, p.after.force_n), (5e4, 5e4));
    }

    #[test]
    fn rejects_and_counts_bad_commands() {
        let mut s = sup();
        let lim = WecConfig::default().converter.force_limit_n;
        assert_eq!(s.receive(&cmd(100, f64::NAN), 100, 0.0), Verdict::NonFinite);
        let mut c = cmd(100, 1.0);
        c.stiffness_n_per_m = f64::INFINITY;
        assert_eq!(s.receive(&c, 100, 0.0), Verdict::NonFinite);
        let mut c = cmd(100, 1.0);
        c.wec_id = 4;
        assert_eq!(s.receive(&c, 100, 0.0), Verdict::WrongWec);
        let mut c = cmd(100, 1.0);
        c.damping_n_s_per_m = -1.0;
        assert_eq!(s.receive(&c, 100, 0.0), Verdict::OutOfRange);
        c.damping_n_s_per_m = 2e7;
        assert_eq!(s.receive(&c, 100, 0.0), Verdict::OutOfRange);
        // Computed from a sample 21 periods ago (timeout 20), or from the future.
        assert_eq!(s.receive(&cmd(79, 1.0), 100, 0.0), Verdict::Stale);
        assert_eq!(s.receive(&cmd(101, 1.0), 100, 0.0), Verdict::Stale);
        assert_eq!(s.counters().rejected(), 7);
        assert_eq!(s.counters().accepted, 0);
        assert!(s.in_fallback(), "nothing was applied");
        assert_ne!(s.end_period() & TRUTH_COMMAND_REJECTED, 0);
        // Beyond the force limit: clamped, applied.
        assert_eq!(s.receive(&cmd(80, 3.0 * lim), 100, 0.0), Verdict::Clamped);
        assert_eq!(s.schedule(100, 10).after.force_n, lim);
        assert_ne!(s.end_period() & TRUTH_COMMAND_CLAMPED, 0);
        // Older than the command in force: stale.
        assert_eq!(s.receive(&cmd(79, 1.0), 101, 0.0), Verdict::Stale);
        assert_eq!(s.receive(&cmd(81, -3.0 * lim), 101, 0.0), Verdict::Clamped);
        assert_eq!(s.schedule(101, 10).after.force_n, -lim);
        let c = s.counters();
        assert_eq!((c.received, c.clamped, c.rejected_stale), (10, 2, 3));
    }

    #[test]
    fn falls_back_after_the_timeout_and_resumes() {
        let mut s = sup();
        let timeout = u64::from(WecConfig::default().converter.command_timeout_periods);
        s.receive(&cmd(0, 1e4), 0, 0.0);
        s.schedule(0, 10);
        s.end_period();
        assert_eq!(s.take_transition(), Some(Transition::Resumed { seq: 0 }));
        for k in 1..timeout {
            assert_eq!(s.schedule(k, 10).before.force_n, 1e4, "period {k}");
            assert_eq!(s.end_period() & TRUTH_PTO_FALLBACK, 0);
        }
        // `timeout` periods without a command: the fallback.
        let p = s.schedule(timeout, 10);
        assert_eq!(p.before, s.fallback());
        assert_ne!(s.end_period() & TRUTH_PTO_FALLBACK, 0);
        assert_eq!(
            s.take_transition(),
            Some(Transition::FellBack {
                seq: timeout,
                last_command_seq: Some(0)
            })
        );
        assert_eq!(s.counters().fallback_entries, 2);
        assert_eq!(
            s.receive(&cmd(timeout, 2e4), timeout + 1, 0.5),
            Verdict::Accepted
        );
        assert_eq!(s.schedule(timeout + 1, 10).switch_step, 5);
        assert_eq!(
            s.take_transition(),
            Some(Transition::Resumed { seq: timeout + 1 })
        );
    }

    #[test]
    fn the_newest_command_of_a_period_wins() {
        let mut s = sup();
        s.receive(&cmd(5, 1.0), 5, 0.1);
        s.receive(&cmd(5, 2.0), 5, 0.6);
        let p = s.schedule(5, 10);
        assert_eq!((p.after.force_n, p.switch_step), (2.0, 1));
    }
}
