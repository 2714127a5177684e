//! The sensor datagram of the UDP bridge: one datagram per sample, 40 bytes, little-endian.
//!
//! | offset | size | type  | field            | meaning                                              |
//! |-------:|-----:|-------|------------------|------------------------------------------------------|
//! | 0      | 4    | `u32` | `magic`          | [`MAGIC`] = `0x31434557`, the bytes `"WEC1"` in order |
//! | 4      | 4    | `u32` | `wec_id`         | WEC id; must equal the bridge's `--wec`              |
//! | 8      | 8    | `u64` | `seq`            | sequence number, +1 per sample, from 0               |
//! | 16     | 8    | `u64` | `sample_time_ns` | sample instant, ns, in the acquisition box's time base |
//! | 24     | 8    | `f64` | `z_m`            | heave position, m (IEEE-754 binary64)                |
//! | 32     | 8    | `f64` | `f_em_n`         | generator (PTO) force, N (IEEE-754 binary64)         |
//!
//! The magic doubles as the version: a future layout gets another magic (`"WEC2"`).
//! A datagram of any other length is rejected ([`DatagramError::Truncated`],
//! [`DatagramError::Oversized`]); there is no padding and no checksum (UDP has one).

/// `"WEC1"` read as a little-endian `u32`.
pub const MAGIC: u32 = u32::from_le_bytes(*b"WEC1");

/// Length of a datagram in bytes.
pub const DATAGRAM_LEN: usize = 40;

/// A decoded datagram.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Datagram {
    /// WEC id.
    pub wec_id: u32,
    /// Sequence number.
    pub seq: u64,
    /// Sample instant, ns, acquisition box time base.
    pub sample_time_ns: u64,
    /// Heave position, m (any bit pattern, NaN included).
    pub z_m: f64,
    /// Generator force, N (any bit pattern, NaN included).
    pub f_em_n: f64,
}

/// Why a datagram was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DatagramError {
    /// Shorter than [`DATAGRAM_LEN`].
    #[error("truncated datagram: {len} bytes, expected {DATAGRAM_LEN}")]
    Truncated {
        /// Its length.
        len: usize,
    },
    /// Longer than [`DATAGRAM_LEN`].
    #[error("oversized datagram: {len} bytes (or more), expected {DATAGRAM_LEN}")]
    Oversized {
        /// Its length (as far as it was read).
        len: usize,
    },
    /// The first four bytes are not [`MAGIC`].
    #[error("bad magic 0x{found:08x}, expected 0x{MAGIC:08x} (\"WEC1\")")]
    BadMagic {
        /// The magic found.
        found: u32,
    },
}

/// Encodes `d` as the 40-byte wire format.
pub fn encode_datagram(d: &Datagram) -> [u8; DATAGRAM_LEN] {
    let mut out = [0u8; DATAGRAM_LEN];
    out[0..4].copy_from_slice(&MAGIC.to_le_bytes());
    out[4..8].copy_from_slice(&d.wec_id.to_le_bytes());
    out[8..16].copy_from_slice(&d.seq.to_le_bytes());
    out[16..24].copy_from_slice(&d.sample_time_ns.to_le_bytes());
    out[24..32].copy_from_slice(&d.z_m.to_le_bytes());
    out[32..40].copy_from_slice(&d.f_em_n.to_le_bytes());
    out
}

/// Decodes one datagram; every byte slice gives a value or an error, never a panic.
#[inline]
pub fn decode_datagram(bytes: &[u8]) -> Result<Datagram, DatagramError> {
    let len = bytes.len();
    let bytes: &[u8; DATAGRAM_LEN] = match bytes.try_into() {
        Ok(b) => b,
        Err(_) if len < DATAGRAM_LEN => return Err(DatagramError::Truncated { len }),
        Err(_) => return Err(DatagramError::Oversized { len }),
    };
    let u32_at =
        |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let u64_at = |i: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&bytes[i..i + 8]);
        u64::from_le_bytes(b)
    };
    let magic = u32_at(0);
    if magic != MAGIC {
        return Err(DatagramError::BadMagic { found: magic });
    }
    Ok(Datagram {
        wec_id: u32_at(4),
        seq: u64_at(8),
        sample_time_ns: u64_at(16),
        z_m: f64::from_bits(u64_at(24)),
        f_em_n: f64::from_bits(u64_at(32)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn layout_is_the_documented_one() {
        assert_eq!(MAGIC, 0x3143_4557);
        let d = Datagram {
            wec_id: 2,
            seq: 0x0102_0304_0506_0708,
            sample_time_ns: 1_000,
            z_m: 1.0,
            f_em_n: -2.0,
        };
        let b = encode_datagram(&d);
        assert_eq!(&b[0..4], b"WEC1");
        assert_eq!(&b[4..8], &[2, 0, 0, 0]);
        assert_eq!(&b[8..16], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(&b[16..24], &[0xe8, 3, 0, 0, 0, 0, 0, 0]);
        assert_eq!(&b[24..32], &1.0f64.to_le_bytes());
        assert_eq!(&b[32..40], &(-2.0f64).to_le_bytes());
        assert_eq!(decode_datagram(&b), Ok(d));
    }

    #[test]
    fn rejects_wrong_lengths_and_magic() {
        let b = encode_datagram(&Datagram::default());
        assert_eq!(
            decode_datagram(&[]),
            Err(DatagramError::Truncated { len: 0 })
        );
        assert_eq!(
            decode_datagram(&b[..39]),
            Err(DatagramError::Truncated { len: 39 })
        );
        let mut long = [0u8; 64];
        long[..40].copy_from_slice(&b);
        assert_eq!(
            decode_datagram(&long[..41]),
            Err(DatagramError::Oversized { len: 41 })
        );
        let mut bad = b;
        bad[3] = b'2';
        assert_eq!(
            decode_datagram(&bad),
            Err(DatagramError::BadMagic { found: 0x3243_4557 })
        );
        assert_eq!(
            DatagramError::BadMagic { found: 0x3243_4557 }.to_string(),
            "bad magic 0x32434557, expected 0x31434557 (\"WEC1\")"
        );
    }

    proptest! {
        #[test]
        fn decode_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..128)) {
            let _ = decode_datagram(&bytes);
        }

        #[test]
        fn decode_inverts_encode(wec_id: u32, seq: u64, sample_time_ns: u64, z: u64, f: u64) {
            let d = Datagram { wec_id, seq, sample_time_ns, z_m: f64::from_bits(z), f_em_n: f64::from_bits(f) };
            let back = decode_datagram(&encode_datagram(&d)).unwrap();
            prop_assert_eq!((back.wec_id, back.seq, back.sample_time_ns), (wec_id, seq, sample_time_ns));
            prop_assert_eq!((back.z_m.to_bits(), back.f_em_n.to_bits()), (z, f));
        }

        #[test]
        fn any_40_bytes_with_the_magic_decode(rest in proptest::array::uniform32(any::<u8>()), id: u32) {
            let mut b = [0u8; DATAGRAM_LEN];
            b[..4].copy_from_slice(b"WEC1");
            b[4..8].copy_from_slice(&id.to_le_bytes());
            b[8..].copy_from_slice(&rest);
            prop_assert_eq!(decode_datagram(&b).map(|d| d.wec_id), Ok(id));
        }
    }
}
