//! The set of WECs a bridge of many WECs serves (`wec-bridge udp --wec-ids`).
//!
//! Written as a list (`0,3,7`), a range (`0..100`: ids 0 to 99) or a count (`..100`, the same
//! as `0..100`, as the estimator's `--wec-ids` takes it). The set is checked once, at start:
//! not empty, no id twice, at most [`MAX_FARM_WECS`] ids. A range is checked before any id is
//! made, so `0..4000000000` is an error, not 16 GB of memory.

use std::fmt;

/// Most WECs one bridge serves. The farm batch publisher sizes its shared memory once for the
/// whole set: `max_subscribers x (queue + borrowed)` batches of this many 48-byte samples
/// (`wec_transport::BATCH_QOS`: 4 x 258 batches, about 495 MB of virtual memory at 10,000
/// WECs, touched only as used); the estimator names topics for ids up to 9,999.
pub const MAX_FARM_WECS: usize = 10_000;

/// Why a `--wec-ids` value was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WecSetError {
    /// Nothing, `..0`, or a range whose end is not above its start.
    #[error("`{text}` is an empty set of WECs: give a list like `0,3,7` or a range like `0..100`")]
    Empty {
        /// The value given.
        text: String,
    },
    /// An id that is not a number in `0 ..= 4294967295`, or a malformed range.
    #[error(
        "`{text}`: `{item}` is not a WEC id (a number from 0 to 4294967295); give a list like \
         `0,3,7` or a range like `0..100`"
    )]
    Malformed {
        /// The value given.
        text: String,
        /// The part that does not parse.
        item: String,
    },
    /// The same id twice.
    #[error("`{text}`: WEC {id} is listed twice")]
    Duplicate {
        /// The value given.
        text: String,
        /// The id.
        id: u32,
    },
    /// More ids than one batch holds.
    #[error(
        "`{text}` has {count} WECs, more than the {MAX_FARM_WECS} one bridge serves (the farm \
         batch is sized for the whole set at start): split the farm over several bridges"
    )]
    TooMany {
        /// The value given.
        text: String,
        /// How many ids it has (or would have).
        count: u64,
    },
}

/// A non-empty set of distinct WEC ids, with the index of each in the order given (list) or
/// ascending (range). [`index_of`](Self::index_of) allocates nothing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WecSet {
    /// The ids in the order given.
    ids: Vec<u32>,
    /// `(id, index)` sorted by id, for the lookup of a list.
    sorted: Vec<(u32, u32)>,
    /// `Some(first)` if the ids are `first, first + 1, ...` in this order.
    contiguous_from: Option<u32>,
}

impl WecSet {
    /// Parses a list (`0,3,7`), a range (`0..100`) or a count (`..100`); spaces around the
    /// parts are ignored.
    pub fn parse(text: &str) -> Result<Self, WecSetError> {
        let malformed = |item: &str| WecSetError::Malformed {
            text: text.to_owned(),
            item: item.trim().to_owned(),
        };
        let trimmed = text.trim();
        if trimmed.is_empty() {
            return Err(WecSetError::Empty {
                text: text.to_owned(),
            });
        }
        let id = |s: &str| s.trim().parse::<u32>().map_err(|_| malformed(s));
        if let Some((start, end)) = trimmed.split_once("..") {
            let start = if start.trim().is_empty() {
                0
            } else {
                id(start)?
            };
            let end = id(end)?;
            let count = u64::from(end.saturating_sub(start));
            if count == 0 {
                return Err(WecSetError::Empty {
                    text: text.to_owned(),
                });
            }
            if count > MAX_FARM_WECS as u64 {
                return Err(WecSetError::TooMany {
                    text: text.to_owned(),
                    count,
                });
            }
            return Ok(Self::from_ids((start..end).collect()));
        }
        let mut ids = Vec::new();
        for item in trimmed.split(',') {
            ids.push(id(item)?);
            if ids.len() > MAX_FARM_WECS {
                return Err(WecSetError::TooMany {
                    text: text.to_owned(),
                    count: trimmed.split(',').count() as u64,
                });
            }
        }
        let set = Self::from_ids(ids);
        if let Some(w) = set.sorted.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(WecSetError::Duplicate {
                text: text.to_owned(),
                id: w[0].0,
            });
        }
        Ok(set)
    }

    fn from_ids(ids: Vec<u32>) -> Self {
        let mut sorted: Vec<(u32, u32)> = ids.iter().zip(0u32..).map(|(&id, i)| (id, i)).collect();
        sorted.sort_unstable();
        let contiguous_from = ids.first().copied().filter(|&first| {
            ids.iter()
                .zip(0u32..)
                .all(|(&id, i)| u64::from(id) == u64::from(first) + u64::from(i))
        });
        Self {
            ids,
            sorted,
            contiguous_from,
        }
    }

    /// The ids, in the order given.
    pub fn ids(&self) -> &[u32] {
        &self.ids
    }

    /// How many WECs (at least 1, at most [`MAX_FARM_WECS`]).
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    /// Always false: an empty set is refused by [`parse`](Self::parse).
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// The index of WEC `id` in [`ids`](Self::ids), `None` if the set does not hold it.
    #[inline]
    pub fn index_of(&self, id: u32) -> Option<usize> {
        if let Some(first) = self.contiguous_from {
            let i = id.checked_sub(first)? as usize;
            return (i < self.ids.len()).then_some(i);
        }
        self.sorted
            .binary_search_by_key(&id, |&(id, _)| id)
            .ok()
            .map(|k| self.sorted[k].1 as usize)
    }
}

impl std::str::FromStr for WecSet {
    type Err = WecSetError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::parse(s)
    }
}

/// `0..100` for a contiguous set, else the list (the first 16 ids and a count of the rest).
impl fmt::Display for WecSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.contiguous_from {
            Some(first) if self.ids.len() > 1 => {
                write!(f, "{first}..{}", u64::from(first) + self.ids.len() as u64)
            }
            _ => {
                for (i, id) in self.ids.iter().take(16).enumerate() {
                    if i > 0 {
                        f.write_str(",")?;
                    }
                    write!(f, "{id}")?;
                }
                if self.ids.len() > 16 {
                    write!(f, ",... ({} WECs)", self.ids.len())?;
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_ranges_and_counts() {
        let list = WecSet::parse("3, 7,0").unwrap();
        assert_eq!(list.ids(), [3, 7, 0]);
        assert_eq!(
            [0, 3, 7, 1, 8].map(|id| list.index_of(id)),
            [Some(2), Some(0), Some(1), None, None]
        );
        assert_eq!(list.to_string(), "3,7,0");
        let range = WecSet::parse("5..9").unwrap();
        assert_eq!(range.ids(), [5, 6, 7, 8]);
        assert_eq!(
            [4, 5, 8, 9].map(|id| range.index_of(id)),
            [None, Some(0), Some(3), None]
        );
        assert_eq!(range.to_string(), "5..9");
        assert_eq!(WecSet::parse("..3").unwrap().ids(), [0, 1, 2]);
        assert_eq!(WecSet::parse("0..100").unwrap().len(), 100);
        assert_eq!(WecSet::parse("9").unwrap().ids(), [9]);
        // a list that happens to be contiguous takes the fast lookup
        let c = WecSet::parse("4,5,6").unwrap();
        assert_eq!(
            (c.index_of(6), c.index_of(7), c.index_of(3)),
            (Some(2), None, None)
        );
        let top = WecSet::parse("4294967294,4294967295").unwrap();
        assert_eq!(top.index_of(u32::MAX), Some(1));
    }

    #[test]
    fn bad_sets_are_refused_with_what_is_wrong() {
        for empty in ["", "  ", "..0", "5..5", "9..3"] {
            assert!(
                matches!(WecSet::parse(empty), Err(WecSetError::Empty { .. })),
                "{empty:?}"
            );
        }
        for (bad, item) in [
            ("1,,2", ""),
            ("1,x", "x"),
            ("-1", "-1"),
            ("0..", ""),
            ("a..4", "a"),
            ("0..4..6", "4..6"),
            ("4294967296", "4294967296"),
            ("1.5", "1.5"),
        ] {
            match WecSet::parse(bad) {
                Err(WecSetError::Malformed { item: found, .. }) => {
                    assert_eq!(found, item, "{bad:?}")
                }
                other => panic!("{bad:?}: {other:?}"),
            }
        }
        assert_eq!(
            WecSet::parse("1,2,1"),
            Err(WecSetError::Duplicate {
                text: "1,2,1".into(),
                id: 1
            })
        );
        let e = WecSet::parse("0..4000000000").unwrap_err();
        assert!(
            matches!(
                e,
                WecSetError::TooMany {
                    count: 4_000_000_000,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("10000"), "{e}");
        assert!(WecSet::parse("..10000").is_ok());
        assert!(WecSet::parse("..10001").is_err());
        let many: Vec<String> = (0..=MAX_FARM_WECS).map(|i| (i * 2).to_string()).collect();
        assert!(matches!(
            WecSet::parse(&many.join(",")),
            Err(WecSetError::TooMany { .. })
        ));
    }
}
