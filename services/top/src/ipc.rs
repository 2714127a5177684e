//! The iceoryx2 side: discovering the deployment's topics and draining the subscribers into a
//! [`Model`], never blocking.
//!
//! Discovery lists the deployment's services (`ipc::Service::list`) at most once per
//! [`DISCOVERY_PERIOD`] and subscribes to the status topic `wec/{id}/status/{filter}` of every
//! watched WEC and filter found (at most [`MAX_STATUS_SUBSCRIPTIONS`]). Estimates and truth are
//! subscribed for the selected WEC only, and only when their topics exist: each subscriber is a
//! port in the deployment (a topic admits 16, `TopicSpec`) and costs the publisher, the
//! real-time estimator, one more delivery per sample. If listing fails (permissions), the
//! status topics of the watched ids are opened directly (`open_or_create`, as every process
//! does).

use std::collections::{BTreeMap, BTreeSet};
use std::time::{Duration, Instant};

use iceoryx2::prelude::CallbackProgression;
use iceoryx2::service::Service as _;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern;
use wec_messages::{
    Estimate, EstimatorStatus, FilterKind, PlantTruth, estimate_service, status_service,
    truth_service,
};
use wec_transport::{IpcNode, TopicSubscriber, ipc, open_node};

use crate::model::Model;

/// How often the service list is read.
pub const DISCOVERY_PERIOD: Duration = Duration::from_secs(1);

/// Status topics subscribed at most (16 WECs with both filters by default).
pub const MAX_STATUS_SUBSCRIPTIONS: usize = 64;

/// A topic of the project, parsed from a service name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum TopicName {
    /// `wec/{id}/status/{filter}`.
    Status(u32, FilterKind),
    /// `wec/{id}/estimate/{filter}`.
    Estimate(u32, FilterKind),
    /// `wec/{id}/truth`.
    Truth(u32),
}

impl TopicName {
    /// Parses `wec/{id}/status/{ekf|kf}`, `wec/{id}/estimate/{ekf|kf}`, `wec/{id}/truth`;
    /// `None` for any other name.
    pub fn parse(name: &str) -> Option<TopicName> {
        let mut parts = name.split('/');
        if parts.next()? != "wec" {
            return None;
        }
        let id: u32 = parts.next()?.parse().ok()?;
        let what = parts.next()?;
        let filter = parts.next();
        if parts.next().is_some() {
            return None;
        }
        let kind = || -> Option<FilterKind> {
            match filter? {
                "ekf" => Some(FilterKind::Ekf),
                "kf" => Some(FilterKind::Kf),
                _ => None,
            }
        };
        match what {
            "status" => Some(TopicName::Status(id, kind()?)),
            "estimate" => Some(TopicName::Estimate(id, kind()?)),
            "truth" if filter.is_none() => Some(TopicName::Truth(id)),
            _ => None,
        }
    }
}

/// The project's publish-subscribe topics of the deployment.
pub fn list_topics(config: &iceoryx2::config::Config) -> Result<BTreeSet<TopicName>, String> {
    let mut found = BTreeSet::new();
    ipc::Service::list(config, |details| {
        if let MessagingPattern::PublishSubscribe(_) = details.static_details.messaging_pattern()
            && let Some(t) = TopicName::parse(details.static_details.name().as_str())
        {
            found.insert(t);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| format!("listing the services of the deployment: {e}"))?;
    Ok(found)
}

/// The node and the subscribers of a running view.
pub struct Ipc {
    node: IpcNode,
    config: iceoryx2::config::Config,
    topics: BTreeSet<TopicName>,
    listing_failed: bool,
    last_discovery: Option<Instant>,
    status: BTreeMap<(u32, FilterKind), TopicSubscriber<EstimatorStatus>>,
    failed: BTreeSet<TopicName>,
    chart_wec: Option<u32>,
    chart_topics: BTreeSet<TopicName>,
    estimates: Vec<TopicSubscriber<Estimate>>,
    truth: Option<TopicSubscriber<PlantTruth>>,
}

impl Ipc {
    /// Opens the node of the view in deployment `prefix`.
    pub fn open(prefix: &str) -> anyhow::Result<Self> {
        let config = wec_transport::iceoryx_config(prefix)?;
        let node = open_node(prefix, "wec-top")?;
        Ok(Self {
            node,
            config,
            topics: BTreeSet::new(),
            listing_failed: false,
            last_discovery: None,
            status: BTreeMap::new(),
            failed: BTreeSet::new(),
            chart_wec: None,
            chart_topics: BTreeSet::new(),
            estimates: Vec::new(),
            truth: None,
        })
    }

    /// Discovers (when due), subscribes, and drains every subscriber into `model`. Never
    /// blocks.
    pub fn poll(&mut self, model: &mut Model) -> anyhow::Result<()> {
        if self
            .last_discovery
            .is_none_or(|t| t.elapsed() >= DISCOVERY_PERIOD)
        {
            self.last_discovery = Some(Instant::now());
            self.discover(model);
        }
        for sub in self.status.values() {
            while let Some(s) = sub.try_recv()? {
                model.on_status(s);
            }
        }
        self.follow_selection(model);
        for sub in &self.estimates {
            while let Some(e) = sub.try_recv()? {
                model.on_estimate(&e);
            }
        }
        if let Some(sub) = &self.truth {
            while let Some(t) = sub.try_recv()? {
                model.on_truth(&t);
            }
        }
        Ok(())
    }

    fn discover(&mut self, model: &mut Model) {
        let watch = model.watch().clone();
        match list_topics(&self.config) {
            Ok(topics) => {
                self.topics = topics;
                self.listing_failed = false;
            }
            Err(e) => {
                if !self.listing_failed {
                    tracing::warn!("{e}; subscribing to the watched ids instead");
                }
                self.listing_failed = true;
                model.notice = Some(format!("{e}: watching the given ids"));
                // open the watched ids directly, bounded
                self.topics = watch
                    .wecs
                    .ids()
                    .into_iter()
                    .flat_map(|id| watch.filters.iter().map(move |&k| TopicName::Status(id, k)))
                    .take(MAX_STATUS_SUBSCRIPTIONS)
                    .collect();
            }
        }
        let wanted: Vec<(u32, FilterKind)> = self
            .topics
            .iter()
            .filter_map(|t| match *t {
                TopicName::Status(id, k) if watch.admits(id, k) => Some((id, k)),
                _ => None,
            })
            .collect();
        model.discovered = wanted.len();
        for (id, kind) in wanted {
            if self.status.contains_key(&(id, kind)) {
                continue;
            }
            if self.status.len() >= MAX_STATUS_SUBSCRIPTIONS {
                model.notice = Some(format!(
                    "more than {MAX_STATUS_SUBSCRIPTIONS} status topics: narrow --wecs"
                ));
                break;
            }
            let topic = TopicName::Status(id, kind);
            if self.failed.contains(&topic) {
                continue;
            }
            let name = status_service(id, kind);
            match TopicSubscriber::<EstimatorStatus>::open(&self.node, &name) {
                Ok(sub) => {
                    tracing::info!(service = name, "subscribed");
                    self.status.insert((id, kind), sub);
                }
                Err(e) => self.give_up(model, topic, &e),
            }
        }
    }

    fn give_up(&mut self, model: &mut Model, topic: TopicName, e: &wec_transport::TransportError) {
        let line = wec_process::cli::describe([e as &(dyn std::error::Error + 'static)]);
        tracing::warn!("{line}");
        model.notice = Some(line);
        self.failed.insert(topic);
    }

    /// Keeps the estimate and truth subscriptions on the selected WEC, opening the topics that
    /// exist (or, without a listing, the filters that have a row).
    fn follow_selection(&mut self, model: &mut Model) {
        let Some(id) = model.selected() else {
            return;
        };
        let watch = model.watch().clone();
        let mut wanted: BTreeSet<TopicName> = if self.listing_failed {
            model
                .filters_of(id)
                .into_iter()
                .map(|k| TopicName::Estimate(id, k))
                .collect()
        } else {
            self.topics
                .iter()
                .copied()
                .filter(|t| match *t {
                    TopicName::Estimate(w, k) => w == id && watch.admits(w, k),
                    TopicName::Truth(w) => w == id,
                    TopicName::Status(..) => false,
                })
                .collect()
        };
        wanted.retain(|t| !self.failed.contains(t));
        if self.chart_wec != Some(id) {
            self.estimates.clear();
            self.truth = None;
            self.chart_topics.clear();
            self.chart_wec = Some(id);
        }
        for topic in wanted {
            if self.chart_topics.contains(&topic) {
                continue;
            }
            let result = match topic {
                TopicName::Estimate(w, k) => {
                    TopicSubscriber::<Estimate>::open(&self.node, &estimate_service(w, k))
                        .map(|s| self.estimates.push(s))
                }
                TopicName::Truth(w) => {
                    TopicSubscriber::<PlantTruth>::open(&self.node, &truth_service(w))
                        .map(|s| self.truth = Some(s))
                }
                TopicName::Status(..) => Ok(()),
            };
            match result {
                Ok(()) => {
                    tracing::info!(?topic, "subscribed");
                    self.chart_topics.insert(topic);
                }
                Err(e) => self.give_up(model, topic, &e),
            }
        }
        model.truth_available = self.truth.is_some();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_names() {
        use TopicName::*;
        assert_eq!(
            TopicName::parse("wec/3/status/ekf"),
            Some(Status(3, FilterKind::Ekf))
        );
        assert_eq!(
            TopicName::parse("wec/12/estimate/kf"),
            Some(Estimate(12, FilterKind::Kf))
        );
        assert_eq!(TopicName::parse("wec/0/truth"), Some(Truth(0)));
        for other in [
            "wec/0/sensors",
            "wec/x/status/ekf",
            "wec/0/status/ukf",
            "wec/0/status",
            "wec/0/truth/ekf",
            "wec/0/status/ekf/more",
            "other/0/truth",
            "",
        ] {
            assert_eq!(TopicName::parse(other), None, "{other}");
        }
    }
}
