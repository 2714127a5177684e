//! The text of a value: the one place where floats and times are formatted and parsed.
//!
//! * [`F64Text`]: an `f64` as Rust's `{}` Display writes it — the shortest text that parses back
//!   to the same bits, `NaN`, `inf`, `-inf`, `-0` for negative zero, never an exponent
//!   (`1e300` is written as `1` and 300 zeros, `1e-7` as `0.0000001`). Not `csv`'s serde
//!   serializer, which uses `ryu` and writes `1.0`, `1e300` and `1e-7` (a test pins that down):
//!   the files must be textually identical to what the Python client writes with Rust's rules.
//! * [`TimeText`]: a sample time in integer nanoseconds as a decimal number of seconds, from
//!   integer arithmetic: `{seconds}.{nanoseconds:09}` with the trailing zeros (and a bare `.`)
//!   trimmed, so 9 000 000 ns is `0.009`, 1.5e9 ns is `1.5`, 0 ns is `0` and 2e9 ns is `2` (the
//!   same style as Display writes a whole `f64`).
//! * [`parse_t_s`]: the inverse, exact from the decimal text (at most 9 significant fraction
//!   digits); any other number text (`1e-3`, more fraction digits, as older writers produced
//!   with `ns as f64 * 1e-9`) is parsed as an `f64` and rounded to whole nanoseconds
//!   ([`sample_time_ns_from_t_s`]).

use std::fmt::{self, Write as _};

/// Bytes of the longest `{}` text of an `f64`: a negative subnormal with 17 significant digits
/// is `-0.` + 307 zeros + 17 digits = 327 bytes; `-f64::MAX` is 310.
const F64_TEXT_CAPACITY: usize = 336;

/// An `f64` formatted with `{}` into a stack buffer (no allocation).
#[derive(Clone, Copy)]
pub struct F64Text {
    buf: [u8; F64_TEXT_CAPACITY],
    len: usize,
}

impl F64Text {
    /// Formats `x`.
    #[inline]
    pub fn new(x: f64) -> Self {
        let mut t = Self {
            buf: [0; F64_TEXT_CAPACITY],
            len: 0,
        };
        // Cannot fail: the buffer holds the longest text (tested over every exponent).
        let _ = write!(t, "{x}");
        t
    }

    /// The text.
    #[inline]
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[..self.len]
    }

    /// The text.
    #[inline]
    pub fn as_str(&self) -> &str {
        // Only `write_str` fills the buffer, with whole `str`s.
        std::str::from_utf8(self.as_bytes()).unwrap_or_default()
    }
}

impl fmt::Write for F64Text {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        let end = self.len + s.len();
        self.buf
            .get_mut(self.len..end)
            .ok_or(fmt::Error)?
            .copy_from_slice(s.as_bytes());
        self.len = end;
        Ok(())
    }
}

impl fmt::Debug for F64Text {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A sample time in nanoseconds as exact decimal seconds ([module docs](self)); at most
/// 20 + 1 + 9 bytes.
#[derive(Clone, Copy)]
pub struct TimeText {
    buf: [u8; 32],
    start: usize,
    end: usize,
}

impl TimeText {
    /// Formats `sample_time_ns` as seconds.
    #[inline]
    pub fn new(sample_time_ns: u64) -> Self {
        let mut buf = [0u8; 32];
        let (secs, mut frac) = (
            sample_time_ns / 1_000_000_000,
            sample_time_ns % 1_000_000_000,
        );
        // The fraction: 9 digits at buf[21..30], trailing zeros trimmed.
        let mut end = 20;
        if frac != 0 {
            let mut digits = 9;
            while frac % 10 == 0 {
                frac /= 10;
                digits -= 1;
            }
            buf[20] = b'.';
            end = 21 + digits;
            let mut i = end;
            for _ in 0..digits {
                i -= 1;
                buf[i] = b'0' + (frac % 10) as u8;
                frac /= 10;
            }
        }
        // The whole seconds, right-aligned before buf[20].
        let mut start = 20;
        let mut s = secs;
        loop {
            start -= 1;
            buf[start] = b'0' + (s % 10) as u8;
            s /= 10;
            if s == 0 {
                break;
            }
        }
        Self { buf, start, end }
    }

    /// The text.
    #[inline]
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf[self.start..self.end]
    }

    /// The text.
    #[inline]
    pub fn as_str(&self) -> &str {
        // ASCII digits and `.` only.
        std::str::from_utf8(self.as_bytes()).unwrap_or_default()
    }
}

impl fmt::Debug for TimeText {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The `t_s` text of a sample time ([`TimeText`]) as an owned string (tests, messages).
pub fn t_s_text(sample_time_ns: u64) -> String {
    TimeText::new(sample_time_ns).as_str().to_owned()
}

/// The `t_s` column as a reader sees it: the `f64` nearest to the exact decimal
/// [`TimeText`] of `sample_time_ns` (what `"{t_s}".parse::<f64>()` gives).
pub fn t_s(sample_time_ns: u64) -> f64 {
    TimeText::new(sample_time_ns)
        .as_str()
        .parse()
        .unwrap_or(f64::NAN)
}

/// Seconds to whole nanoseconds (rounded): the fallback of [`parse_t_s`] for text that is not a
/// plain decimal of at most 9 fraction digits. `None` unless `t_s` is a finite number >= 0 whose
/// nanoseconds fit a `u64` (t_s < 1.8e10 s).
///
/// `sample_time_ns_from_t_s(ns as f64 * 1e-9) == Some(ns)` for every `ns` < 10^15 (the files of
/// older writers).
#[inline]
pub fn sample_time_ns_from_t_s(t_s: f64) -> Option<u64> {
    if !(t_s.is_finite() && t_s >= 0.0) {
        return None;
    }
    let ns = (t_s * 1e9).round();
    // 2^64 is exactly representable; anything below it fits.
    (ns < u64::MAX as f64).then_some(ns as u64)
}

/// Parses a `t_s` field to nanoseconds: exactly for a plain decimal `digits[.digits]` whose
/// fraction has at most 9 digits after trailing zeros are dropped; otherwise via `f64` with
/// [`sample_time_ns_from_t_s`] (so `1e-3`, `0.0010000000000000002` and `+1` are read too).
/// `None` for text that is not a number, or a time that is negative, non-finite or beyond
/// `u64` nanoseconds.
pub fn parse_t_s(text: &str) -> Option<u64> {
    match parse_decimal_ns(text.as_bytes()) {
        Decimal::Exact(ns) => Some(ns),
        Decimal::Overflow => None,
        Decimal::NotPlain => sample_time_ns_from_t_s(text.parse().ok()?),
    }
}

enum Decimal {
    Exact(u64),
    Overflow,
    NotPlain,
}

fn parse_decimal_ns(b: &[u8]) -> Decimal {
    let (whole, frac) = match b.iter().position(|&c| c == b'.') {
        Some(dot) => (&b[..dot], &b[dot + 1..]),
        None => (b, &b[b.len()..]),
    };
    let digits = |s: &[u8]| s.iter().all(u8::is_ascii_digit);
    if (whole.is_empty() && frac.is_empty()) || !digits(whole) || !digits(frac) {
        return Decimal::NotPlain;
    }
    let frac = match frac.iter().rposition(|&c| c != b'0') {
        Some(last) => &frac[..=last],
        None => &frac[..0],
    };
    if frac.len() > 9 {
        return Decimal::NotPlain;
    }
    let mut secs = 0u64;
    for &c in whole {
        match secs
            .checked_mul(10)
            .and_then(|s| s.checked_add(u64::from(c - b'0')))
        {
            Some(s) => secs = s,
            None => return Decimal::Overflow,
        }
    }
    let mut ns_frac = 0u64;
    for i in 0..9 {
        ns_frac = ns_frac * 10 + frac.get(i).map_or(0, |&c| u64::from(c - b'0'));
    }
    match secs
        .checked_mul(1_000_000_000)
        .and_then(|s| s.checked_add(ns_frac))
    {
        Some(ns) => Decimal::Exact(ns),
        None => Decimal::Overflow,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_text_is_exact_decimal_seconds() {
        let cases = [
            (0, "0"),
            (1, "0.000000001"),
            (9_000_000, "0.009"),
            (1_000, "0.000001"),
            (1_500_000_000, "1.5"),
            (2_000_000_000, "2"),
            (123_456_789_012, "123.456789012"),
            (u64::MAX, "18446744073.709551615"),
        ];
        for (ns, text) in cases {
            assert_eq!(TimeText::new(ns).as_str(), text);
            assert_eq!(parse_t_s(text), Some(ns), "{text}");
        }
        // `ns as f64 * 1e-9` would have been 0.009000000000000001
        let ns: u64 = 9_000_000;
        assert_ne!(format!("{}", ns as f64 * 1e-9), "0.009");
    }

    #[test]
    fn t_s_parses_other_number_text_via_f64() {
        assert_eq!(parse_t_s("1e-3"), Some(1_000_000));
        assert_eq!(parse_t_s("0.0000010000000000000002"), Some(1_000));
        assert_eq!(parse_t_s("0.0090000000000"), Some(9_000_000));
        assert_eq!(parse_t_s("5."), Some(5_000_000_000));
        assert_eq!(parse_t_s(".25"), Some(250_000_000));
        assert_eq!(parse_t_s("-0"), Some(0));
        assert_eq!(parse_t_s("+2"), Some(2_000_000_000));
        for bad in [
            "",
            ".",
            "-1",
            "x",
            "NaN",
            "inf",
            "1e30",
            "18446744073.709551616",
            "1.2.3",
        ] {
            assert_eq!(parse_t_s(bad), None, "{bad}");
        }
    }

    #[test]
    fn f64_text_is_display() {
        for x in [
            0.0,
            -0.0,
            0.1 + 0.2,
            1e300,
            1e-7,
            -f64::MAX,
            -f64::from_bits(0x000f_ffff_ffff_ffff),
            f64::MIN_POSITIVE,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            assert_eq!(F64Text::new(x).as_str(), x.to_string());
        }
        // The longest texts fit: every exponent, 17 significant digits, both signs.
        for e in 0..2047u64 {
            let x = f64::from_bits((e << 52) | 0x000f_ffff_ffff_fff3);
            for x in [x, -x] {
                assert_eq!(F64Text::new(x).as_str(), x.to_string());
            }
        }
    }

    #[test]
    fn csv_serde_floats_are_not_display() {
        // Why the writers do not serialize floats with `csv`'s serde support: it uses `ryu`.
        let mut w = ::csv::WriterBuilder::new()
            .has_headers(false)
            .from_writer(Vec::new());
        w.serialize((1.0f64, 1e300f64, 1e-7f64, f64::NAN, f64::NEG_INFINITY))
            .unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text, "1.0,1e300,1e-7,NaN,-inf\n");
        let display: Vec<String> = [1.0f64, 1e300, 1e-7]
            .iter()
            .map(|x| F64Text::new(*x).as_str().to_owned())
            .collect();
        assert_eq!(display[0], "1");
        assert_eq!(display[1].len(), 301);
        assert_eq!(display[2], "0.0000001");
    }
}
