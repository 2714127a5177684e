//! Topic patterns (`wec/*/estimate/ekf`, `wec/*/status/*`, `wec/**`) and the parsing of a
//! service name into its WEC id and payload kind.
//!
//! A pattern has the syntax of a Zenoh key expression restricted to what our service names
//! need: segments separated by `/`, each a literal, `*` (exactly one segment) or `**` (zero or
//! more segments). The same pattern selects iceoryx2 services on the export side (matched
//! here, against the names iceoryx2 lists) and is the Zenoh subscription on the import side
//! (matched by Zenoh).

use core::fmt;

use wec_messages::frame::PayloadKind;

/// Why a pattern is not accepted.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("topic pattern `{pattern}`: {rule}")]
pub struct PatternError {
    /// The pattern as given.
    pub pattern: String,
    /// The rule it breaks.
    pub rule: &'static str,
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Segment {
    Literal(String),
    Star,
    StarStar,
}

/// A parsed topic pattern.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicPattern {
    text: String,
    segments: Vec<Segment>,
}

impl TopicPattern {
    /// Parses `text`: non-empty segments of letters, digits, `_`, `-`, `.`, or a whole-segment
    /// `*` / `**`; no leading or trailing `/`.
    pub fn parse(text: &str) -> Result<Self, PatternError> {
        let err = |rule| PatternError {
            pattern: text.to_owned(),
            rule,
        };
        if text.is_empty() {
            return Err(err("must not be empty"));
        }
        let mut segments = Vec::new();
        for seg in text.split('/') {
            let s = match seg {
                "" => return Err(err("empty segment (leading, trailing or double `/`)")),
                "*" => Segment::Star,
                "**" => {
                    if segments.last() == Some(&Segment::StarStar) {
                        return Err(err("`**/**` is not canonical: write `**`"));
                    }
                    Segment::StarStar
                }
                lit => {
                    if !lit
                        .bytes()
                        .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
                    {
                        return Err(err(
                            "segments are letters, digits, `_`, `-`, `.`, or a whole `*` / `**`",
                        ));
                    }
                    Segment::Literal(lit.to_owned())
                }
            };
            segments.push(s);
        }
        Ok(Self {
            text: text.to_owned(),
            segments,
        })
    }

    /// The pattern as written.
    pub fn as_str(&self) -> &str {
        &self.text
    }

    /// Whether service name `name` matches.
    pub fn matches(&self, name: &str) -> bool {
        let parts: Vec<&str> = name.split('/').collect();
        matches_from(&self.segments, &parts)
    }
}

fn matches_from(pattern: &[Segment], parts: &[&str]) -> bool {
    match pattern.split_first() {
        None => parts.is_empty(),
        Some((Segment::StarStar, rest)) => {
            (0..=parts.len()).any(|skip| matches_from(rest, &parts[skip..]))
        }
        Some((seg, rest)) => match parts.split_first() {
            None => false,
            Some((part, tail)) => {
                let ok = match seg {
                    Segment::Star => !part.is_empty(),
                    Segment::Literal(l) => l == part,
                    Segment::StarStar => unreachable!("handled above"),
                };
                ok && matches_from(rest, tail)
            }
        },
    }
}

impl fmt::Display for TopicPattern {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.text)
    }
}

/// What a service name of the wire contract says: whose topic it is and what it carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicName {
    /// The WEC id of the name.
    pub wec_id: u32,
    /// The payload the topic carries.
    pub kind: PayloadKind,
}

/// Parses a service name of the contract (`wec/{id}/sensors`, `wec/{id}/truth`,
/// `wec/{id}/estimate/{ekf|kf}`, `wec/{id}/status/{ekf|kf}`, `wec/{id}/forecast/{ekf|kf}`,
/// `wec/{id}/pto/command`); the id must be written as the services are (decimal, no leading
/// zero). `None` for any other name. Does not allocate.
pub fn parse_service(name: &str) -> Option<TopicName> {
    let mut parts = name.split('/');
    if parts.next()? != "wec" {
        return None;
    }
    let id = parts.next()?;
    let canonical = !id.is_empty()
        && id.bytes().all(|b| b.is_ascii_digit())
        && (id == "0" || !id.starts_with('0'));
    if !canonical {
        return None;
    }
    let wec_id: u32 = id.parse().ok()?;
    let kind = match (parts.next()?, parts.next(), parts.next()) {
        ("sensors", None, _) => PayloadKind::SensorSample,
        ("truth", None, _) => PayloadKind::PlantTruth,
        ("estimate", Some("ekf" | "kf"), None) => PayloadKind::Estimate,
        ("status", Some("ekf" | "kf"), None) => PayloadKind::EstimatorStatus,
        ("forecast", Some("ekf" | "kf"), None) => PayloadKind::ExcitationForecast,
        ("pto", Some("command"), None) => PayloadKind::PtoCommand,
        _ => return None,
    };
    Some(TopicName { wec_id, kind })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patterns_match_like_zenoh_key_expressions() {
        let p = TopicPattern::parse("wec/*/estimate/ekf").unwrap();
        assert!(p.matches("wec/1/estimate/ekf"));
        assert!(p.matches("wec/100/estimate/ekf"));
        assert!(!p.matches("wec/1/estimate/kf"));
        assert!(!p.matches("wec/estimate/ekf"));
        assert!(!p.matches("wec/1/estimate/ekf/x"));
        let p = TopicPattern::parse("wec/*/status/*").unwrap();
        assert!(p.matches("wec/3/status/kf"));
        assert!(!p.matches("wec/3/estimate/kf"));
        let p = TopicPattern::parse("wec/**").unwrap();
        assert!(p.matches("wec/3/status/kf"));
        assert!(p.matches("wec/3/sensors"));
        assert!(p.matches("wec"));
        let p = TopicPattern::parse("wec/**/ekf").unwrap();
        assert!(p.matches("wec/3/status/ekf"));
        assert!(!p.matches("wec/3/sensors"));
    }

    #[test]
    fn bad_patterns_are_named() {
        for bad in [
            "",
            "/wec",
            "wec/",
            "wec//x",
            "wec/a*",
            "wec/**/**",
            "wec/$x",
            "wec/ x",
        ] {
            let e = TopicPattern::parse(bad).unwrap_err();
            assert_eq!(e.pattern, bad);
            assert!(e.to_string().contains(&format!("`{bad}`")));
        }
    }

    #[test]
    fn service_names_parse_to_id_and_kind() {
        let t = |id, kind| Some(TopicName { wec_id: id, kind });
        assert_eq!(
            parse_service("wec/0/sensors"),
            t(0, PayloadKind::SensorSample)
        );
        assert_eq!(parse_service("wec/7/truth"), t(7, PayloadKind::PlantTruth));
        assert_eq!(
            parse_service("wec/12/estimate/ekf"),
            t(12, PayloadKind::Estimate)
        );
        assert_eq!(
            parse_service("wec/12/status/kf"),
            t(12, PayloadKind::EstimatorStatus)
        );
        assert_eq!(
            parse_service("wec/1/forecast/ekf"),
            t(1, PayloadKind::ExcitationForecast)
        );
        assert_eq!(
            parse_service("wec/4294967295/pto/command"),
            t(u32::MAX, PayloadKind::PtoCommand)
        );
        for bad in [
            "",
            "wec",
            "wec/1",
            "wec/01/sensors",
            "wec/-1/sensors",
            "wec/4294967296/sensors",
            "wec/1/estimate",
            "wec/1/estimate/ukf",
            "wec/1/estimate/ekf/x",
            "wec/1/sensors/x",
            "wec/x/sensors",
            "site/1/sensors",
        ] {
            assert_eq!(parse_service(bad), None, "{bad}");
        }
    }
}
