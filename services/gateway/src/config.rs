//! The gateway's configuration file (`config/gateway.toml`): how Zenoh connects and which
//! topics cross in which direction.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::Deserialize;

use crate::pattern::TopicPattern;

/// A configuration that cannot be used: names the file (or the command line), the key and the
/// value.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("reading {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not valid TOML for this schema (unknown key, wrong type, ...).
    #[error("{}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// toml's message (line, column, key).
        message: String,
    },
    /// A value breaks a rule.
    #[error("{origin}: `{key}` = {value}: {rule}")]
    Invalid {
        /// The file, or `command line`.
        origin: String,
        /// The key (`zenoh.listen[0]`, `route[1].pattern`, `--connect`).
        key: String,
        /// The value as given.
        value: String,
        /// The rule it breaks.
        rule: String,
    },
}

/// Zenoh's session mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// A peer: listens and/or connects to other peers directly.
    #[default]
    Peer,
    /// A client: connects to one router or peer.
    Client,
}

impl Mode {
    fn as_str(self) -> &'static str {
        match self {
            Mode::Peer => "peer",
            Mode::Client => "client",
        }
    }
}

/// What the exporter does when Zenoh's transmission queue is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Congestion {
    /// Wait for room (back-pressure onto the iceoryx2 queue, whose overflow is counted as
    /// lost): nothing is dropped inside Zenoh.
    #[default]
    Block,
    /// Let Zenoh drop the sample (uncounted by Zenoh; the importer sees the seq gap).
    Drop,
}

/// Which way a route carries its topics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// iceoryx2 of this deployment -> Zenoh.
    Export,
    /// Zenoh -> iceoryx2 of this deployment.
    Import,
}

/// `[zenoh]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ZenohSection {
    /// `peer` or `client`.
    pub mode: Mode,
    /// Endpoints to listen on (`tcp/0.0.0.0:7447`).
    pub listen: Vec<String>,
    /// Endpoints to connect to (`tcp/10.0.0.2:7447`); retried until they answer, and again
    /// after a connection is lost.
    pub connect: Vec<String>,
    /// Multicast and gossip scouting (automatic discovery of peers). Off by default: a farm's
    /// links are explicit endpoints.
    pub scouting: bool,
    /// Prepended to every key: `site-a` makes `site-a/wec/1/estimate/ekf`. Empty: none.
    pub key_prefix: String,
    /// `block` (default) or `drop`, for the exporter's publishers.
    pub congestion: Congestion,
    /// Longest wait between two attempts to reach a `connect` endpoint, ms.
    pub reconnect_max_ms: u64,
    /// Send each exported sample at once instead of letting Zenoh batch samples (lower
    /// latency, more system calls and packets at high rates).
    pub express: bool,
}

impl Default for ZenohSection {
    fn default() -> Self {
        Self {
            mode: Mode::Peer,
            listen: Vec::new(),
            connect: Vec::new(),
            scouting: false,
            key_prefix: String::new(),
            congestion: Congestion::Block,
            reconnect_max_ms: 1000,
            express: false,
        }
    }
}

/// `[gateway]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GatewaySection {
    /// Seconds between two looks for new iceoryx2 services matching an export route.
    pub discovery_interval_s: f64,
    /// Seconds between two counter lines in the log.
    pub stats_interval_s: f64,
    /// Most topics the gateway carries (each is an iceoryx2 port and a Zenoh declaration);
    /// further keys are rejected and counted.
    pub max_topics: usize,
    /// Zenoh samples the importer queues before Zenoh's receive path waits for it.
    pub import_queue: usize,
}

impl Default for GatewaySection {
    fn default() -> Self {
        Self {
            discovery_interval_s: 1.0,
            stats_interval_s: 10.0,
            max_topics: 4096,
            import_queue: 65_536,
        }
    }
}

/// `[[route]]`: one pattern in one direction.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RouteSpec {
    /// The topic pattern, e.g. `wec/*/estimate/ekf`.
    pub pattern: String,
    /// `export` or `import`.
    pub direction: Direction,
}

/// The file as written.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GatewayFile {
    /// `[zenoh]`.
    #[serde(default)]
    pub zenoh: ZenohSection,
    /// `[gateway]`.
    #[serde(default)]
    pub gateway: GatewaySection,
    /// `[[route]]`s.
    #[serde(default, rename = "route")]
    pub routes: Vec<RouteSpec>,
}

/// A checked route.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Route {
    /// The pattern.
    pub pattern: TopicPattern,
    /// The direction.
    pub direction: Direction,
}

/// The checked configuration a gateway runs with.
#[derive(Debug, Clone, PartialEq)]
pub struct GatewayConfig {
    /// iceoryx2 deployment prefix.
    pub prefix: String,
    /// WEC ids the deployment serves: only their topics cross (`None`: every id).
    pub wec_ids: Option<Vec<u32>>,
    /// `[zenoh]`.
    pub zenoh: ZenohSection,
    /// Discovery period.
    pub discovery_interval: Duration,
    /// Counter log period.
    pub stats_interval: Duration,
    /// Topic limit.
    pub max_topics: usize,
    /// Import queue length.
    pub import_queue: usize,
    /// Routes.
    pub routes: Vec<Route>,
}

/// What the command line overrides or adds (`None`/empty: the file's value).
#[derive(Debug, Clone, Default)]
pub struct Overrides {
    /// `--prefix`.
    pub prefix: String,
    /// `--wec-ids`.
    pub wec_ids: Option<String>,
    /// `--mode`.
    pub mode: Option<Mode>,
    /// `--listen` (replaces the file's list when given).
    pub listen: Vec<String>,
    /// `--connect` (replaces the file's list when given).
    pub connect: Vec<String>,
    /// `--key-prefix`.
    pub key_prefix: Option<String>,
    /// `--export` patterns; with `--import`, replace the file's routes when any is given.
    pub export: Vec<String>,
    /// `--import` patterns.
    pub import: Vec<String>,
    /// `--stats-interval` seconds.
    pub stats_interval: Option<Duration>,
    /// `--express`.
    pub express: bool,
}

impl GatewayFile {
    /// Reads and parses a file (unknown keys are errors).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_owned(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses `text` as the file `path`.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_owned(),
            message: e.to_string().trim_end().replace('\n', " "),
        })
    }
}

fn check_endpoint(origin: &str, key: &str, value: &str) -> Result<(), ConfigError> {
    let invalid = |rule: String| ConfigError::Invalid {
        origin: origin.to_owned(),
        key: key.to_owned(),
        value: format!("\"{value}\""),
        rule,
    };
    value.parse::<zenoh::config::EndPoint>().map_err(|e| {
        invalid(format!(
            "not a Zenoh endpoint like `tcp/127.0.0.1:7447`: {e}"
        ))
    })?;
    // Zenoh checks a TCP address only when it listens or connects: check the port now.
    if let Some(rest) = value.strip_prefix("tcp/") {
        let address = rest.split(['?', '#']).next().unwrap_or("");
        let port_ok = address
            .rsplit_once(':')
            .is_some_and(|(host, port)| !host.is_empty() && port.parse::<u16>().is_ok());
        if !port_ok {
            return Err(invalid(
                "a TCP endpoint is `tcp/<host>:<port>`, e.g. `tcp/127.0.0.1:7447`".into(),
            ));
        }
    }
    Ok(())
}

impl GatewayConfig {
    /// Merges a file (or the defaults) and the command line, and checks the result.
    pub fn build(
        file: Option<(&Path, GatewayFile)>,
        cli: &Overrides,
    ) -> Result<GatewayConfig, ConfigError> {
        let (origin, file) = match file {
            Some((path, f)) => (path.display().to_string(), f),
            None => ("built-in defaults".to_owned(), GatewayFile::default()),
        };
        let cl = "command line";
        let invalid = |origin: &str, key: String, value: String, rule: &str| ConfigError::Invalid {
            origin: origin.to_owned(),
            key,
            value,
            rule: rule.to_owned(),
        };
        let mut zenoh = file.zenoh.clone();
        if let Some(mode) = cli.mode {
            zenoh.mode = mode;
        }
        if cli.express {
            zenoh.express = true;
        }
        if let Some(k) = &cli.key_prefix {
            zenoh.key_prefix = k.clone();
        }
        let listen_origin = if cli.listen.is_empty() {
            origin.as_str()
        } else {
            zenoh.listen = cli.listen.clone();
            cl
        };
        let connect_origin = if cli.connect.is_empty() {
            origin.as_str()
        } else {
            zenoh.connect = cli.connect.clone();
            cl
        };
        for (i, ep) in zenoh.listen.iter().enumerate() {
            check_endpoint(listen_origin, &format!("zenoh.listen[{i}]"), ep)?;
        }
        for (i, ep) in zenoh.connect.iter().enumerate() {
            check_endpoint(connect_origin, &format!("zenoh.connect[{i}]"), ep)?;
        }
        if zenoh.mode == Mode::Client && zenoh.connect.is_empty() {
            return Err(invalid(
                connect_origin,
                "zenoh.connect".into(),
                "[]".into(),
                "a client needs an endpoint to connect to",
            ));
        }
        if !zenoh.key_prefix.is_empty() && TopicPattern::parse(&zenoh.key_prefix).is_err()
            || zenoh.key_prefix.contains('*')
        {
            return Err(invalid(
                &origin,
                "zenoh.key_prefix".into(),
                format!("\"{}\"", zenoh.key_prefix),
                "must be literal key segments (letters, digits, `_`, `-`, `.`, separated by `/`)",
            ));
        }
        if zenoh.reconnect_max_ms == 0 || zenoh.reconnect_max_ms > 600_000 {
            return Err(invalid(
                &origin,
                "zenoh.reconnect_max_ms".into(),
                zenoh.reconnect_max_ms.to_string(),
                "must be 1 ..= 600000",
            ));
        }
        let g = &file.gateway;
        let seconds = |key: &str, v: f64| {
            if v.is_finite() && v > 0.0 && v <= 3600.0 {
                Ok(Duration::from_secs_f64(v))
            } else {
                Err(invalid(
                    &origin,
                    format!("gateway.{key}"),
                    v.to_string(),
                    "must be a number of seconds > 0 and <= 3600",
                ))
            }
        };
        let discovery_interval = seconds("discovery_interval_s", g.discovery_interval_s)?;
        let mut stats_interval = seconds("stats_interval_s", g.stats_interval_s)?;
        if let Some(s) = cli.stats_interval {
            stats_interval = s;
        }
        if g.max_topics == 0 || g.max_topics > 65_536 {
            return Err(invalid(
                &origin,
                "gateway.max_topics".into(),
                g.max_topics.to_string(),
                "must be 1 ..= 65536",
            ));
        }
        if g.import_queue == 0 || g.import_queue > 1 << 22 {
            return Err(invalid(
                &origin,
                "gateway.import_queue".into(),
                g.import_queue.to_string(),
                "must be 1 ..= 4194304",
            ));
        }
        let mut routes = Vec::new();
        if cli.export.is_empty() && cli.import.is_empty() {
            for (i, r) in file.routes.iter().enumerate() {
                let pattern = TopicPattern::parse(&r.pattern).map_err(|e| {
                    invalid(
                        &origin,
                        format!("route[{i}].pattern"),
                        format!("\"{}\"", r.pattern),
                        e.rule,
                    )
                })?;
                routes.push(Route {
                    pattern,
                    direction: r.direction,
                });
            }
        } else {
            for (flag, list, direction) in [
                ("--export", &cli.export, Direction::Export),
                ("--import", &cli.import, Direction::Import),
            ] {
                for p in list {
                    let pattern = TopicPattern::parse(p)
                        .map_err(|e| invalid(cl, flag.into(), format!("\"{p}\""), e.rule))?;
                    routes.push(Route { pattern, direction });
                }
            }
        }
        if routes.is_empty() {
            return Err(invalid(
                &origin,
                "route".into(),
                "[]".into(),
                "no topic to carry: add a [[route]] or give --export / --import",
            ));
        }
        // An exported topic that is also imported would loop through the deployment.
        for e in routes.iter().filter(|r| r.direction == Direction::Export) {
            for i in routes.iter().filter(|r| r.direction == Direction::Import) {
                let (a, b) = (
                    zenoh::key_expr::KeyExpr::try_from(e.pattern.as_str()),
                    zenoh::key_expr::KeyExpr::try_from(i.pattern.as_str()),
                );
                if let (Ok(a), Ok(b)) = (a, b)
                    && a.intersects(&b)
                {
                    return Err(invalid(
                        &origin,
                        "route".into(),
                        format!("export \"{}\", import \"{}\"", e.pattern, i.pattern),
                        "an exported pattern overlaps an imported one: the topics would loop",
                    ));
                }
            }
        }
        let wec_ids = match &cli.wec_ids {
            None => None,
            Some(text) => Some(wec_process::cli::parse_wec_ids(text).map_err(|e| {
                invalid(
                    cl,
                    "--wec-ids".into(),
                    format!("\"{text}\""),
                    &e.to_string(),
                )
            })?),
        };
        wec_transport::iceoryx_config(&cli.prefix).map_err(|e| {
            invalid(
                cl,
                "--prefix".into(),
                format!("\"{}\"", cli.prefix),
                &e.to_string(),
            )
        })?;
        Ok(GatewayConfig {
            prefix: cli.prefix.clone(),
            wec_ids,
            zenoh,
            discovery_interval,
            stats_interval,
            max_topics: g.max_topics,
            import_queue: g.import_queue,
            routes,
        })
    }

    /// The Zenoh key of service `name`: the key prefix, `/`, the name (or the name alone).
    pub fn key_of(&self, name: &str) -> String {
        if self.zenoh.key_prefix.is_empty() {
            name.to_owned()
        } else {
            format!("{}/{name}", self.zenoh.key_prefix)
        }
    }

    /// The service name a Zenoh key stands for (the key without the key prefix), `None` if the
    /// key lies outside the prefix. Does not allocate.
    pub fn service_of<'k>(&self, key: &'k str) -> Option<&'k str> {
        if self.zenoh.key_prefix.is_empty() {
            Some(key)
        } else {
            key.strip_prefix(self.zenoh.key_prefix.as_str())?
                .strip_prefix('/')
        }
    }

    /// Whether the deployment serves WEC `id`.
    pub fn serves(&self, id: u32) -> bool {
        self.wec_ids.as_ref().is_none_or(|ids| ids.contains(&id))
    }

    /// The Zenoh session configuration: mode, endpoints, scouting, reconnection.
    pub fn zenoh_config(&self) -> Result<zenoh::Config, ConfigError> {
        let z = &self.zenoh;
        let mut c = zenoh::Config::default();
        let json = |v: &[String]| {
            let items: Vec<String> = v.iter().map(|s| format!("{s:?}")).collect();
            format!("[{}]", items.join(","))
        };
        let settings = [
            ("mode", format!("\"{}\"", z.mode.as_str())),
            ("listen/endpoints", json(&z.listen)),
            ("connect/endpoints", json(&z.connect)),
            ("scouting/multicast/enabled", z.scouting.to_string()),
            ("scouting/gossip/enabled", z.scouting.to_string()),
            (
                "connect/retry",
                format!(
                    "{{\"period_init_ms\": 100, \"period_max_ms\": {}, \"period_increase_factor\": 2}}",
                    z.reconnect_max_ms.max(100)
                ),
            ),
        ];
        for (key, value) in settings {
            c.insert_json5(key, &value)
                .map_err(|e| ConfigError::Invalid {
                    origin: "zenoh configuration".into(),
                    key: key.into(),
                    value: value.clone(),
                    rule: e.to_string(),
                })?;
        }
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cli() -> Overrides {
        Overrides {
            prefix: "wec_unit_".into(),
            ..Default::default()
        }
    }

    fn file(text: &str) -> Result<GatewayConfig, ConfigError> {
        let p = Path::new("gateway.toml");
        let f = GatewayFile::parse(text, p)?;
        GatewayConfig::build(Some((p, f)), &cli())
    }

    #[test]
    fn the_shipped_file_parses() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/gateway.toml");
        let f = GatewayFile::load(&path).unwrap();
        let c = GatewayConfig::build(Some((&path, f)), &cli()).unwrap();
        assert!(!c.zenoh.scouting);
        assert!(!c.routes.is_empty());
        c.zenoh_config().unwrap();
    }

    #[test]
    fn defaults_and_a_full_file() {
        let c = file(
            r#"
            [zenoh]
            mode = "peer"
            listen = ["tcp/127.0.0.1:7447"]
            connect = ["tcp/127.0.0.1:7448"]
            key_prefix = "site-a"
            [gateway]
            stats_interval_s = 2
            [[route]]
            pattern = "wec/*/estimate/ekf"
            direction = "export"
            [[route]]
            pattern = "wec/*/pto/command"
            direction = "import"
            "#,
        )
        .unwrap();
        assert_eq!(c.routes.len(), 2);
        assert!(!c.zenoh.scouting);
        assert_eq!(c.stats_interval, Duration::from_secs(2));
        assert_eq!(c.key_of("wec/1/sensors"), "site-a/wec/1/sensors");
        assert_eq!(c.service_of("site-a/wec/1/sensors"), Some("wec/1/sensors"));
        assert_eq!(c.service_of("site-b/wec/1/sensors"), None);
        assert_eq!(c.service_of("site-awec/1/sensors"), None);
        c.zenoh_config().unwrap();
    }

    #[test]
    fn errors_name_the_file_the_key_and_the_value() {
        let msg = |text: &str| file(text).unwrap_err().to_string();
        let m = msg(
            "[zenoh]\nlisten = [\"tcp/127.0.0.1\"]\n[[route]]\npattern=\"wec/**\"\ndirection=\"export\"",
        );
        assert!(
            m.contains("gateway.toml")
                && m.contains("zenoh.listen[0]")
                && m.contains("tcp/127.0.0.1"),
            "{m}"
        );
        let m = msg("[zenoh]\nlisen = []");
        assert!(m.contains("gateway.toml") && m.contains("lisen"), "{m}");
        let m = msg("[zenoh]\nmode = \"router\"");
        assert!(m.contains("router"), "{m}");
        let m = msg("[[route]]\npattern = \"wec//x\"\ndirection = \"export\"");
        assert!(
            m.contains("route[0].pattern") && m.contains("wec//x"),
            "{m}"
        );
        let m = msg("[[route]]\npattern = \"wec/*/x\"\ndirection = \"sideways\"");
        assert!(m.contains("sideways"), "{m}");
        let m = msg("");
        assert!(m.contains("no topic to carry"), "{m}");
        let m = msg(
            "[gateway]\nstats_interval_s = -1\n[[route]]\npattern=\"wec/**\"\ndirection=\"export\"",
        );
        assert!(
            m.contains("gateway.stats_interval_s") && m.contains("-1"),
            "{m}"
        );
        let m = msg(
            "[[route]]\npattern=\"wec/*/estimate/*\"\ndirection=\"export\"\n[[route]]\npattern=\"wec/1/**\"\ndirection=\"import\"",
        );
        assert!(m.contains("loop"), "{m}");
        let m =
            msg("[zenoh]\nmode=\"client\"\n[[route]]\npattern=\"wec/**\"\ndirection=\"export\"");
        assert!(m.contains("zenoh.connect"), "{m}");
        let m =
            msg("[zenoh]\nkey_prefix=\"a/*\"\n[[route]]\npattern=\"wec/**\"\ndirection=\"export\"");
        assert!(m.contains("zenoh.key_prefix"), "{m}");
    }

    #[test]
    fn the_command_line_overrides_the_file() {
        let p = Path::new("g.toml");
        let f = GatewayFile::parse(
            "[zenoh]\nlisten=[\"tcp/127.0.0.1:1\"]\n[[route]]\npattern=\"wec/**\"\ndirection=\"export\"",
            p,
        )
        .unwrap();
        let mut o = cli();
        o.listen = vec!["tcp/127.0.0.1:2".into()];
        o.import = vec!["wec/*/estimate/ekf".into()];
        o.wec_ids = Some("..3".into());
        let c = GatewayConfig::build(Some((p, f)), &o).unwrap();
        assert_eq!(c.zenoh.listen, vec!["tcp/127.0.0.1:2".to_string()]);
        assert_eq!(c.routes.len(), 1);
        assert_eq!(c.routes[0].direction, Direction::Import);
        assert!(c.serves(2) && !c.serves(3));
        o.wec_ids = Some("1,x".into());
        let m = GatewayConfig::build(None, &o).unwrap_err().to_string();
        assert!(m.contains("--wec-ids") && m.contains("1,x"), "{m}");
        o.wec_ids = None;
        o.connect = vec!["nonsense".into()];
        let m = GatewayConfig::build(None, &o).unwrap_err().to_string();
        assert!(m.contains("command line") && m.contains("nonsense"), "{m}");
    }
}
