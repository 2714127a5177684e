//! Configuration errors: every message names the file, the key, the value and the rule.

use std::path::PathBuf;

/// Where a configuration came from: a file on disk or a built-in default.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Origin {
    /// A file the user named.
    File(PathBuf),
    /// A file shipped in `config/` and compiled into the binaries.
    Builtin(&'static str),
}

impl std::fmt::Display for Origin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Origin::File(p) => write!(f, "{}", p.display()),
            Origin::Builtin(name) => write!(f, "<built-in {name}>"),
        }
    }
}

/// A configuration that cannot be used. Displayed on one line.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{origin}: cannot read: {source}")]
    Read {
        origin: Origin,
        #[source]
        source: std::io::Error,
    },
    /// TOML syntax error, unknown key or wrong type (the message of the TOML parser, which names
    /// the key and the line).
    #[error("{origin}: {message}")]
    Parse { origin: Origin, message: String },
    /// A value that parses but is physically or operationally meaningless.
    #[error("{origin}: `{key}` = {value}: {rule}")]
    Invalid {
        origin: Origin,
        key: String,
        value: String,
        rule: String,
    },
    /// A scenario name that is neither built in nor a readable file.
    #[error("unknown scenario `{name}`: not a built-in scenario ({known}) and not a file")]
    UnknownScenario { name: String, known: String },
}

impl ConfigError {
    /// Exit code a binary uses for a configuration error.
    pub const EXIT_CODE: i32 = 2;
}

/// Collects the first validation failure with the key path and the rule.
pub(crate) struct Validator<'a> {
    pub origin: &'a Origin,
}

impl Validator<'_> {
    fn fail(&self, key: &str, value: impl std::fmt::Display, rule: &str) -> ConfigError {
        ConfigError::Invalid {
            origin: self.origin.clone(),
            key: key.to_string(),
            value: value.to_string(),
            rule: rule.to_string(),
        }
    }

    /// A finite number strictly greater than zero.
    pub fn positive(&self, key: &str, value: f64, unit: &str) -> Result<(), ConfigError> {
        if value.is_finite() && value > 0.0 {
            Ok(())
        } else {
            Err(self.fail(
                key,
                value,
                &format!("must be a finite number of {unit} > 0"),
            ))
        }
    }

    /// A finite number greater than or equal to zero.
    pub fn non_negative(&self, key: &str, value: f64, unit: &str) -> Result<(), ConfigError> {
        if value.is_finite() && value >= 0.0 {
            Ok(())
        } else {
            Err(self.fail(
                key,
                value,
                &format!("must be a finite number of {unit} >= 0"),
            ))
        }
    }

    /// A finite number.
    pub fn finite(&self, key: &str, value: f64) -> Result<(), ConfigError> {
        if value.is_finite() {
            Ok(())
        } else {
            Err(self.fail(key, value, "must be a finite number"))
        }
    }

    /// A finite number within `[lo, hi]`.
    pub fn within(
        &self,
        key: &str,
        value: f64,
        lo: f64,
        hi: f64,
        unit: &str,
    ) -> Result<(), ConfigError> {
        if value.is_finite() && (lo..=hi).contains(&value) {
            Ok(())
        } else {
            Err(self.fail(
                key,
                value,
                &format!("must be a finite number of {unit} within {lo} ..= {hi}"),
            ))
        }
    }

    /// An arbitrary rule.
    pub fn check(
        &self,
        ok: bool,
        key: &str,
        value: impl std::fmt::Display,
        rule: &str,
    ) -> Result<(), ConfigError> {
        if ok {
            Ok(())
        } else {
            Err(self.fail(key, value, rule))
        }
    }
}

/// Parses a TOML text into `T`, naming the origin in the error.
pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(
    text: &str,
    origin: &Origin,
) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        origin: origin.clone(),
        // The TOML error spans several lines (a source excerpt); keep the message on one line.
        message: one_line(&e, text),
    })
}

fn one_line(e: &toml::de::Error, text: &str) -> String {
    let msg = e.message().trim().replace('\n', " ");
    match e.span() {
        Some(span) => {
            let before = text.get(..span.start).unwrap_or(text);
            let line = before.matches('\n').count() + 1;
            let col = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            format!("line {line}, column {col}: {msg}")
        }
        None => msg,
    }
}

/// Reads a file, naming it in the error.
pub fn read_file(path: &std::path::Path) -> Result<(String, Origin), ConfigError> {
    let origin = Origin::File(path.to_path_buf());
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((text, origin)),
        Err(source) => Err(ConfigError::Read { origin, source }),
    }
}
