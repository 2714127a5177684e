//! The wire frame that carries one payload over a byte transport (Zenoh, between hosts).
//!
//! Shared memory needs no framing: iceoryx2 checks the type name, size and alignment when a
//! service is opened. A byte stream between hosts has no such check, so every sample sent over
//! Zenoh by `wec-gateway` is one *frame*: a 16-byte header that names the payload type and
//! version and its length, followed by the payload's bytes exactly as they are in memory
//! (`#[repr(C)]`, little-endian). Every field, sequence number and time stamp is carried bit
//! for bit; a receiver rejects a frame whose type, version or length it does not know instead
//! of misreading it.
//!
//! | offset | size | type  | field             | value                                                   |
//! |-------:|-----:|-------|-------------------|---------------------------------------------------------|
//! | 0      | 4    | `u32` | `magic`           | [`FRAME_MAGIC`], the bytes `W E C F`                    |
//! | 4      | 2    | `u16` | `frame_version`   | [`FRAME_VERSION`] (1)                                   |
//! | 6      | 2    | `u16` | `payload_version` | the `N` of the type name's `.vN` suffix                 |
//! | 8      | 4    | `u32` | `type_id`         | FNV-1a (32-bit) of the type name without `.vN`          |
//! | 12     | 4    | `u32` | `payload_len`     | payload bytes that follow (= the type's size)           |
//! | 16     | len  |       | payload           | the struct as in memory                                 |
//!
//! The header is 16 bytes, so the payload starts 8-aligned in a buffer that is. [`encode`]
//! writes into the caller's buffer (no allocation); [`decode`] checks everything and copies the
//! payload out (unaligned reads: any byte slice will do).

use core::fmt;

use crate::{Estimate, EstimatorStatus, ExcitationForecast, PlantTruth, PtoCommand, SensorSample};

/// First four bytes of every frame: `b"WECF"` read as a little-endian `u32` (0x4643_4557).
pub const FRAME_MAGIC: u32 = u32::from_le_bytes(*b"WECF");
/// The frame layout version this build writes and reads.
pub const FRAME_VERSION: u16 = 1;
/// Bytes of the header in front of the payload.
pub const FRAME_HEADER_LEN: usize = 16;
/// The longest frame of any payload of this crate (the header plus [`ExcitationForecast`]):
/// a stack buffer of this size fits every [`encode`].
pub const FRAME_MAX_LEN: usize = FRAME_HEADER_LEN + size_of::<ExcitationForecast>();

const _: () = assert!(
    cfg!(target_endian = "little"),
    "the wire contract is little-endian: payloads are sent as they are in memory"
);

/// FNV-1a, 32 bits, of `bytes[..len]`.
const fn fnv1a32(bytes: &[u8], len: usize) -> u32 {
    let mut hash: u32 = 0x811c_9dc5;
    let mut i = 0;
    while i < len {
        hash ^= bytes[i] as u32;
        hash = hash.wrapping_mul(0x0100_0193);
        i += 1;
    }
    hash
}

/// Position of the `.v` that starts the version suffix of `name` (the last one), or
/// `name.len()` if there is none.
const fn version_suffix_start(name: &str) -> usize {
    let b = name.as_bytes();
    let mut i = b.len();
    while i >= 2 {
        if b[i - 2] == b'.' && b[i - 1] == b'v' {
            return i - 2;
        }
        i -= 1;
    }
    b.len()
}

/// The frame's type id of a payload type name: FNV-1a (32-bit) of the name up to its `.vN`
/// suffix, e.g. of `wec::Estimate` for `wec::Estimate.v1`. Versions of one type share the id.
pub const fn type_id_of(type_name: &str) -> u32 {
    fnv1a32(type_name.as_bytes(), version_suffix_start(type_name))
}

/// The payload version of a type name: the decimal `N` of its `.vN` suffix (0 without one).
pub const fn type_version_of(type_name: &str) -> u16 {
    let b = type_name.as_bytes();
    let mut i = version_suffix_start(type_name) + 2;
    let mut v: u32 = 0;
    while i < b.len() {
        assert!(b[i].is_ascii_digit(), "version suffix must be decimal");
        v = v * 10 + (b[i] - b'0') as u32;
        assert!(v <= u16::MAX as u32, "version suffix too large");
        i += 1;
    }
    v as u16
}

/// A payload that can travel in a frame.
///
/// # Safety
///
/// The implementing type must be `#[repr(C)]` without padding bytes, made only of integers,
/// floats and arrays of them (every bit pattern is a valid value), and `TYPE_NAME` must be its
/// iceoryx2 type name. [`encode`] then views it as bytes and [`decode`] builds it from any bytes
/// of the right length.
pub unsafe trait Payload: Copy + 'static {
    /// The iceoryx2 type name with its version suffix, e.g. `wec::Estimate.v1`.
    const TYPE_NAME: &'static str;
    /// The frame's type id ([`type_id_of`] the name).
    const TYPE_ID: u32 = type_id_of(Self::TYPE_NAME);
    /// The frame's payload version ([`type_version_of`] the name).
    const VERSION: u16 = type_version_of(Self::TYPE_NAME);
    /// The payload's size in bytes.
    const SIZE: usize = size_of::<Self>();
    /// Which payload this is.
    const KIND: PayloadKind;

    /// The WEC id the payload carries.
    fn wec_id(&self) -> u32;
    /// The payload's sequence number, if it has one (the status heartbeat has none).
    fn seq(&self) -> Option<u64>;
}

macro_rules! payload {
    ($ty:ty, $kind:ident, seq: $seq:expr) => {
        // SAFETY: `#[repr(C)]`, only u64/u32/f64 fields (and arrays of f64), no implicit
        // padding (the layout tests of lib.rs pin every offset and the size).
        unsafe impl Payload for $ty {
            const TYPE_NAME: &'static str = <$ty>::TYPE_NAME;
            const KIND: PayloadKind = PayloadKind::$kind;
            #[inline]
            fn wec_id(&self) -> u32 {
                self.wec_id
            }
            #[inline]
            fn seq(&self) -> Option<u64> {
                let f: fn(&$ty) -> Option<u64> = $seq;
                f(self)
            }
        }
    };
}

payload!(SensorSample, SensorSample, seq: |p| Some(p.seq));
payload!(PlantTruth, PlantTruth, seq: |p| Some(p.seq));
payload!(Estimate, Estimate, seq: |p| Some(p.seq));
payload!(EstimatorStatus, EstimatorStatus, seq: |_| None);
payload!(PtoCommand, PtoCommand, seq: |p| Some(p.seq));
payload!(ExcitationForecast, ExcitationForecast, seq: |p| Some(p.seq));

/// Every payload type a frame can carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PayloadKind {
    /// [`SensorSample`].
    SensorSample,
    /// [`PlantTruth`].
    PlantTruth,
    /// [`Estimate`].
    Estimate,
    /// [`EstimatorStatus`].
    EstimatorStatus,
    /// [`PtoCommand`].
    PtoCommand,
    /// [`ExcitationForecast`].
    ExcitationForecast,
}

impl PayloadKind {
    /// Every kind.
    pub const ALL: [PayloadKind; 6] = [
        PayloadKind::SensorSample,
        PayloadKind::PlantTruth,
        PayloadKind::Estimate,
        PayloadKind::EstimatorStatus,
        PayloadKind::PtoCommand,
        PayloadKind::ExcitationForecast,
    ];

    /// The type name (with version) of this kind.
    pub const fn type_name(self) -> &'static str {
        match self {
            PayloadKind::SensorSample => SensorSample::TYPE_NAME,
            PayloadKind::PlantTruth => PlantTruth::TYPE_NAME,
            PayloadKind::Estimate => Estimate::TYPE_NAME,
            PayloadKind::EstimatorStatus => EstimatorStatus::TYPE_NAME,
            PayloadKind::PtoCommand => PtoCommand::TYPE_NAME,
            PayloadKind::ExcitationForecast => ExcitationForecast::TYPE_NAME,
        }
    }

    /// The frame's type id of this kind.
    pub const fn type_id(self) -> u32 {
        type_id_of(self.type_name())
    }

    /// The payload version of this kind.
    pub const fn version(self) -> u16 {
        type_version_of(self.type_name())
    }

    /// The payload size in bytes.
    pub const fn size(self) -> usize {
        match self {
            PayloadKind::SensorSample => size_of::<SensorSample>(),
            PayloadKind::PlantTruth => size_of::<PlantTruth>(),
            PayloadKind::Estimate => size_of::<Estimate>(),
            PayloadKind::EstimatorStatus => size_of::<EstimatorStatus>(),
            PayloadKind::PtoCommand => size_of::<PtoCommand>(),
            PayloadKind::ExcitationForecast => size_of::<ExcitationForecast>(),
        }
    }

    /// The kind whose type id this is, whatever its version.
    pub fn from_type_id(type_id: u32) -> Option<PayloadKind> {
        PayloadKind::ALL
            .into_iter()
            .find(|k| k.type_id() == type_id)
    }
}

impl fmt::Display for PayloadKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.type_name())
    }
}

/// The decoded header of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameHeader {
    /// [`FRAME_VERSION`] for frames of this build.
    pub frame_version: u16,
    /// The payload's version (the `.vN` of its type name).
    pub payload_version: u16,
    /// The payload's type id ([`type_id_of`]).
    pub type_id: u32,
    /// Payload bytes after the header.
    pub payload_len: u32,
}

impl FrameHeader {
    /// The header of a frame carrying `T`.
    pub const fn of<T: Payload>() -> Self {
        Self {
            frame_version: FRAME_VERSION,
            payload_version: T::VERSION,
            type_id: T::TYPE_ID,
            payload_len: T::SIZE as u32,
        }
    }

    /// The kind the header names, if this build knows its type id and version.
    pub fn kind(&self) -> Option<PayloadKind> {
        PayloadKind::from_type_id(self.type_id).filter(|k| k.version() == self.payload_version)
    }
}

/// Why a frame could not be encoded or decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// Fewer bytes than a header.
    #[error("frame of {len} bytes is shorter than the {FRAME_HEADER_LEN}-byte header")]
    TooShort {
        /// Bytes received.
        len: usize,
    },
    /// The first four bytes are not [`FRAME_MAGIC`].
    #[error("bad frame magic {found:#010x} (expected {FRAME_MAGIC:#010x}, `WECF`)")]
    BadMagic {
        /// The first four bytes, little-endian.
        found: u32,
    },
    /// A frame layout this build does not read.
    #[error("unsupported frame version {found} (this build reads {FRAME_VERSION})")]
    UnsupportedFrameVersion {
        /// The header's frame version.
        found: u16,
    },
    /// The header's length does not match the bytes that follow it.
    #[error(
        "frame length mismatch: the header announces {declared} payload bytes, {actual} follow"
    )]
    LengthMismatch {
        /// `payload_len` of the header.
        declared: u32,
        /// Bytes after the header.
        actual: usize,
    },
    /// A type id no payload of this build has.
    #[error("unknown payload type id {type_id:#010x} (version {version})")]
    UnknownType {
        /// The header's type id.
        type_id: u32,
        /// The header's payload version.
        version: u16,
    },
    /// A known type in a version this build does not have.
    #[error("payload {kind} has version {found} in the frame, this build knows v{known}")]
    UnknownVersion {
        /// The type the id names.
        kind: PayloadKind,
        /// The frame's version.
        found: u16,
        /// The version this build knows.
        known: u16,
    },
    /// A known type and version, but not the one expected.
    #[error("frame carries {found}, expected {expected}")]
    TypeMismatch {
        /// The type the caller decodes.
        expected: PayloadKind,
        /// The type the frame carries.
        found: PayloadKind,
    },
    /// The right type, but a payload length other than its size.
    #[error("payload {kind} must be {expected} bytes, the frame has {found}")]
    WrongSize {
        /// The type.
        kind: PayloadKind,
        /// Its size.
        expected: usize,
        /// The frame's payload length.
        found: usize,
    },
    /// [`encode`]'s buffer is too small.
    #[error("buffer of {len} bytes cannot hold a {needed}-byte frame")]
    BufferTooSmall {
        /// The buffer's length.
        len: usize,
        /// The frame's length.
        needed: usize,
    },
}

/// The frame length of payload `T`.
pub const fn frame_len<T: Payload>() -> usize {
    FRAME_HEADER_LEN + T::SIZE
}

/// Writes the frame of `value` to the start of `buf` and returns its length
/// ([`frame_len`]`::<T>()`). No allocation. Fails only if `buf` is too short.
#[inline]
pub fn encode<T: Payload>(value: &T, buf: &mut [u8]) -> Result<usize, FrameError> {
    let len = frame_len::<T>();
    let Some(frame) = buf.get_mut(..len) else {
        return Err(FrameError::BufferTooSmall {
            len: buf.len(),
            needed: len,
        });
    };
    let h = FrameHeader::of::<T>();
    frame[0..4].copy_from_slice(&FRAME_MAGIC.to_le_bytes());
    frame[4..6].copy_from_slice(&h.frame_version.to_le_bytes());
    frame[6..8].copy_from_slice(&h.payload_version.to_le_bytes());
    frame[8..12].copy_from_slice(&h.type_id.to_le_bytes());
    frame[12..16].copy_from_slice(&h.payload_len.to_le_bytes());
    // SAFETY: `Payload` guarantees a padding-free plain-data layout of `T::SIZE` bytes, so all
    // of its bytes are initialized and may be read as `u8`.
    let bytes = unsafe { core::slice::from_raw_parts((value as *const T).cast::<u8>(), T::SIZE) };
    frame[FRAME_HEADER_LEN..].copy_from_slice(bytes);
    Ok(len)
}

/// Reads and checks the header of `frame`: length, magic, frame version, and that the bytes
/// after the header are as many as it announces. The type is not checked here.
pub fn decode_header(frame: &[u8]) -> Result<FrameHeader, FrameError> {
    if frame.len() < FRAME_HEADER_LEN {
        return Err(FrameError::TooShort { len: frame.len() });
    }
    let u16_at = |i: usize| u16::from_le_bytes([frame[i], frame[i + 1]]);
    let u32_at =
        |i: usize| u32::from_le_bytes([frame[i], frame[i + 1], frame[i + 2], frame[i + 3]]);
    let magic = u32_at(0);
    if magic != FRAME_MAGIC {
        return Err(FrameError::BadMagic { found: magic });
    }
    let header = FrameHeader {
        frame_version: u16_at(4),
        payload_version: u16_at(6),
        type_id: u32_at(8),
        payload_len: u32_at(12),
    };
    if header.frame_version != FRAME_VERSION {
        return Err(FrameError::UnsupportedFrameVersion {
            found: header.frame_version,
        });
    }
    let actual = frame.len() - FRAME_HEADER_LEN;
    if header.payload_len as usize != actual {
        return Err(FrameError::LengthMismatch {
            declared: header.payload_len,
            actual,
        });
    }
    Ok(header)
}

/// Checks the header and returns the kind of payload the frame carries (type id and version
/// known to this build, length equal to the type's size).
pub fn frame_kind(frame: &[u8]) -> Result<PayloadKind, FrameError> {
    let header = decode_header(frame)?;
    let Some(kind) = PayloadKind::from_type_id(header.type_id) else {
        return Err(FrameError::UnknownType {
            type_id: header.type_id,
            version: header.payload_version,
        });
    };
    if kind.version() != header.payload_version {
        return Err(FrameError::UnknownVersion {
            kind,
            found: header.payload_version,
            known: kind.version(),
        });
    }
    if header.payload_len as usize != kind.size() {
        return Err(FrameError::WrongSize {
            kind,
            expected: kind.size(),
            found: header.payload_len as usize,
        });
    }
    Ok(kind)
}

/// Decodes a frame that must carry `T`: every check of [`frame_kind`], then that the kind is
/// `T`'s. The payload is copied out bit for bit. No allocation.
#[inline]
pub fn decode<T: Payload>(frame: &[u8]) -> Result<T, FrameError> {
    let kind = frame_kind(frame)?;
    if kind != T::KIND {
        return Err(FrameError::TypeMismatch {
            expected: T::KIND,
            found: kind,
        });
    }
    debug_assert_eq!(frame.len(), frame_len::<T>());
    let payload = &frame[FRAME_HEADER_LEN..];
    if payload.len() != T::SIZE {
        return Err(FrameError::WrongSize {
            kind,
            expected: T::SIZE,
            found: payload.len(),
        });
    }
    // SAFETY: `payload` holds exactly `T::SIZE` bytes; `Payload` guarantees every bit pattern
    // is a valid `T`; `read_unaligned` has no alignment requirement.
    Ok(unsafe { core::ptr::read_unaligned(payload.as_ptr().cast::<T>()) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn frame_of<T: Payload>(value: &T) -> Vec<u8> {
        let mut buf = [0u8; FRAME_MAX_LEN];
        let n = encode(value, &mut buf).unwrap();
        buf[..n].to_vec()
    }

    #[test]
    fn header_constants_are_pinned() {
        assert_eq!(FRAME_MAGIC, 0x4643_4557);
        assert_eq!(FRAME_HEADER_LEN, 16);
        assert_eq!(FRAME_MAX_LEN, 1096);
        // FNV-1a 32 reference values ("" and "a"), then the ids in README.md.
        assert_eq!(fnv1a32(b"", 0), 0x811c_9dc5);
        assert_eq!(fnv1a32(b"a", 1), 0xe40c_292c);
        assert_eq!(type_id_of("wec::Estimate.v1"), type_id_of("wec::Estimate"));
        assert_eq!(
            type_id_of("wec::Estimate.v1"),
            type_id_of("wec::Estimate.v7")
        );
        assert_eq!(type_version_of("wec::PlantTruth.v2"), 2);
        assert_eq!(type_version_of("wec::X.v12"), 12);
        assert_eq!(type_version_of("wec::X"), 0);
        let ids: Vec<(PayloadKind, u32, u16, usize)> = PayloadKind::ALL
            .iter()
            .map(|k| (*k, k.type_id(), k.version(), k.size()))
            .collect();
        assert_eq!(
            ids,
            vec![
                (PayloadKind::SensorSample, 0xc99c_2bae, 1, 48),
                (PayloadKind::PlantTruth, 0xe639_95d0, 2, 80),
                (PayloadKind::Estimate, 0xba48_816c, 1, 120),
                (PayloadKind::EstimatorStatus, 0x77fc_440a, 2, 152),
                (PayloadKind::PtoCommand, 0x7990_3c68, 1, 64),
                (PayloadKind::ExcitationForecast, 0x741d_cc1b, 1, 1080),
            ],
            "README.md's table of type ids"
        );
        // distinct ids
        for a in PayloadKind::ALL {
            for b in PayloadKind::ALL {
                assert_eq!(a == b, a.type_id() == b.type_id());
            }
        }
    }

    #[test]
    fn estimate_frame_layout() {
        let e = Estimate {
            seq: 0x0102_0304_0506_0708,
            wec_id: 7,
            f_ex_n: -1.5,
            ..Default::default()
        };
        let f = frame_of(&e);
        assert_eq!(f.len(), 136);
        assert_eq!(&f[0..4], b"WECF");
        assert_eq!(u16::from_le_bytes([f[4], f[5]]), 1);
        assert_eq!(u16::from_le_bytes([f[6], f[7]]), 1);
        assert_eq!(
            u32::from_le_bytes(f[8..12].try_into().unwrap()),
            PayloadKind::Estimate.type_id()
        );
        assert_eq!(u32::from_le_bytes(f[12..16].try_into().unwrap()), 120);
        assert_eq!(
            u64::from_le_bytes(f[16..24].try_into().unwrap()),
            0x0102_0304_0506_0708
        );
        assert_eq!(
            f64::from_le_bytes(f[16 + 40..16 + 48].try_into().unwrap()),
            -1.5
        );
        assert_eq!(
            u32::from_le_bytes(f[16 + 104..16 + 108].try_into().unwrap()),
            7
        );
        assert_eq!(decode::<Estimate>(&f), Ok(e));
        assert_eq!(frame_kind(&f), Ok(PayloadKind::Estimate));
    }

    #[test]
    fn decode_rejects_with_typed_errors() {
        let f = frame_of(&Estimate::default());
        assert_eq!(
            decode::<Estimate>(&f[..10]),
            Err(FrameError::TooShort { len: 10 })
        );
        assert_eq!(
            decode::<Estimate>(&f[..100]),
            Err(FrameError::LengthMismatch {
                declared: 120,
                actual: 84
            })
        );
        let mut longer = f.clone();
        longer.push(0);
        assert!(matches!(
            decode::<Estimate>(&longer),
            Err(FrameError::LengthMismatch { .. })
        ));
        let mut bad = f.clone();
        bad[0] = b'X';
        assert!(matches!(
            decode::<Estimate>(&bad),
            Err(FrameError::BadMagic { .. })
        ));
        let mut bad = f.clone();
        bad[4] = 2;
        assert_eq!(
            decode::<Estimate>(&bad),
            Err(FrameError::UnsupportedFrameVersion { found: 2 })
        );
        let mut bad = f.clone();
        bad[6] = 9;
        assert_eq!(
            decode::<Estimate>(&bad),
            Err(FrameError::UnknownVersion {
                kind: PayloadKind::Estimate,
                found: 9,
                known: 1
            })
        );
        let mut bad = f.clone();
        bad[8..12].copy_from_slice(&0xdead_beef_u32.to_le_bytes());
        assert_eq!(
            decode::<Estimate>(&bad),
            Err(FrameError::UnknownType {
                type_id: 0xdead_beef,
                version: 1
            })
        );
        // a consistent header whose length is not the type's size
        let mut bad = f[..FRAME_HEADER_LEN + 112].to_vec();
        bad[12..16].copy_from_slice(&112u32.to_le_bytes());
        assert_eq!(
            decode::<Estimate>(&bad),
            Err(FrameError::WrongSize {
                kind: PayloadKind::Estimate,
                expected: 120,
                found: 112
            })
        );
        let s = frame_of(&SensorSample::default());
        assert_eq!(
            decode::<Estimate>(&s),
            Err(FrameError::TypeMismatch {
                expected: PayloadKind::Estimate,
                found: PayloadKind::SensorSample
            })
        );
        let mut small = [0u8; 100];
        assert_eq!(
            encode(&Estimate::default(), &mut small),
            Err(FrameError::BufferTooSmall {
                len: 100,
                needed: 136
            })
        );
        // error messages name what is wrong
        let msg = decode::<Estimate>(&bad).unwrap_err().to_string();
        assert!(
            msg.contains("wec::Estimate.v1") && msg.contains("112"),
            "{msg}"
        );
    }

    fn round_trip<T: Payload + PartialEq + fmt::Debug>(value: T) {
        let f = frame_of(&value);
        assert_eq!(f.len(), frame_len::<T>());
        let back: T = decode(&f).unwrap();
        // bit for bit: compare the frames of both (NaN payloads compare unequal as f64)
        assert_eq!(frame_of(&back), f);
        // decoding from an unaligned slice works too
        let mut shifted = vec![0u8; f.len() + 1];
        shifted[1..].copy_from_slice(&f);
        assert_eq!(frame_of(&decode::<T>(&shifted[1..]).unwrap()), f);
    }

    proptest! {
        #[test]
        fn estimate_round_trips_bit_for_bit(
            ints in proptest::array::uniform5(any::<u64>()),
            floats in proptest::array::uniform8(any::<u64>()),
            small in proptest::array::uniform4(any::<u32>()),
        ) {
            let f = |i: usize| f64::from_bits(floats[i]);
            round_trip(Estimate {
                seq: ints[0], sample_time_ns: ints[1], sensor_send_time_ns: ints[2],
                receive_time_ns: ints[3], send_time_ns: ints[4],
                f_ex_n: f(0), v_mps: f(1), z_m: f(2), var_f_ex_n2: f(3), var_v_m2ps2: f(4),
                var_z_m2: f(5), innovation_m: f(6), nis: f(7),
                wec_id: small[0], filter_kind: small[1], flags: small[2], _reserved: small[3],
            });
        }

        #[test]
        fn every_payload_round_trips(words in proptest::collection::vec(any::<u64>(), 135)) {
            // fill each payload's bytes from random words, whatever they mean
            fn from_words<T: Payload + Default>(words: &[u64]) -> T {
                let mut value = T::default();
                // SAFETY: plain-data payload, every bit pattern valid (the Payload contract)
                let bytes = unsafe {
                    core::slice::from_raw_parts_mut((&mut value as *mut T).cast::<u8>(), T::SIZE)
                };
                for (i, b) in bytes.iter_mut().enumerate() {
                    *b = (words[i / 8] >> ((i % 8) * 8)) as u8;
                }
                value
            }
            round_trip(from_words::<SensorSample>(&words));
            round_trip(from_words::<PlantTruth>(&words));
            round_trip(from_words::<EstimatorStatus>(&words));
            round_trip(from_words::<PtoCommand>(&words));
            round_trip(from_words::<ExcitationForecast>(&words));
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..1200)) {
            let _ = decode::<Estimate>(&bytes);
            let _ = frame_kind(&bytes);
        }

        #[test]
        fn a_valid_header_with_random_payload_decodes(payload in proptest::collection::vec(any::<u8>(), 120)) {
            let mut f = frame_of(&Estimate::default());
            f[FRAME_HEADER_LEN..].copy_from_slice(&payload);
            let e: Estimate = decode(&f).unwrap();
            prop_assert_eq!(&frame_of(&e)[FRAME_HEADER_LEN..], &payload[..]);
        }
    }
}
