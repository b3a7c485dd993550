//! FMU states: the opaque snapshot behind `fmi2FMUstate`, and its versioned byte format.
//!
//! Layout of a serialised state (integers little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `HDDFMUST` |
//! | 2 | format version |
//! | 16 | build tag ([`BuildTag`]) |
//! | 2 | GUID length `g` |
//! | g | GUID of the model the state belongs to (UTF-8) |
//! | 4 | payload length `p` |
//! | p | payload: the instance data in postcard |
//! | 32 | SHA-256 of everything before it |

use crate::fmi::layout;
use crate::fmi::model::ModelError;
use serde::{de::DeserializeOwned, Serialize};
use sha2::{Digest, Sha256};
use std::any::Any;
use std::fmt;

const MAGIC: [u8; 8] = *b"HDDFMUST";
const FORMAT_VERSION: u16 = 2;
const CHECKSUM_LEN: usize = 32;
const BUILD_TAG_LEN: usize = 16;
/// Where the build tag starts: after magic and version.
const BUILD_TAG_AT: usize = MAGIC.len() + 2;
/// Magic, version, build tag and GUID length.
const PREFIX_LEN: usize = BUILD_TAG_AT + BUILD_TAG_LEN + 2;

/// Which build of the FMU wrote a serialised state: a hash of the crate version and of the
/// name, size and serde shape ([`layout`]) of the instance data. The GUID only covers the
/// interface, and postcard bytes of a build with reordered fields would decode silently.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BuildTag([u8; BUILD_TAG_LEN]);

impl BuildTag {
    /// The tag of `T`; `canonical` must be the same value in every instance of a build
    /// (e.g. the data right after instantiation), as its shape is what is hashed.
    pub fn of<T: Serialize>(canonical: &T) -> Result<Self, SnapshotError> {
        let mut hasher = Sha256::new();
        for part in [env!("CARGO_PKG_VERSION"), std::any::type_name::<T>()] {
            hasher.update((part.len() as u64).to_le_bytes());
            hasher.update(part.as_bytes());
        }
        hasher.update((std::mem::size_of::<T>() as u64).to_le_bytes());
        layout::hash_shape(canonical, &mut hasher).map_err(SnapshotError::Payload)?;
        let mut tag = [0; BUILD_TAG_LEN];
        tag.copy_from_slice(&hasher.finalize()[..BUILD_TAG_LEN]);
        Ok(Self(tag))
    }
}

/// What an `fmi2FMUstate` points to: a deep copy of one instance's data, tagged with the
/// GUID of its model. It holds no pointer into the instance it came from.
pub struct Snapshot {
    guid: String,
    data: Box<dyn Any>,
}

impl Snapshot {
    pub fn new<T: Any>(guid: &str, data: T) -> Self {
        Self {
            guid: guid.to_owned(),
            data: Box::new(data),
        }
    }

    /// The data, if the snapshot belongs to the model with `guid` (and holds a `T`).
    pub fn data<T: Any>(&self, guid: &str) -> Result<&T, SnapshotError> {
        if self.guid != guid {
            return Err(SnapshotError::ForeignModel {
                guid: self.guid.clone(),
            });
        }
        self.data
            .downcast_ref()
            .ok_or_else(|| SnapshotError::ForeignModel {
                guid: self.guid.clone(),
            })
    }

    pub fn into_raw(self: Box<Self>) -> *mut std::ffi::c_void {
        Box::into_raw(self).cast()
    }

    /// # Safety
    /// `state` is NULL or came from [`Snapshot::into_raw`] and has not been freed since;
    /// nothing else uses it for `'a`.
    pub unsafe fn from_raw<'a>(state: *mut std::ffi::c_void) -> Option<&'a mut Snapshot> {
        // SAFETY: by the contract above, a non-NULL `state` is a live, exclusive `Snapshot`.
        unsafe { state.cast::<Snapshot>().as_mut() }
    }

    /// # Safety
    /// As for [`Snapshot::from_raw`]; `state` is not used again afterwards.
    pub unsafe fn free(state: *mut std::ffi::c_void) {
        if !state.is_null() {
            // SAFETY: by the contract above, `state` is the pointer of a leaked `Box<Snapshot>`.
            drop(unsafe { Box::from_raw(state.cast::<Snapshot>()) });
        }
    }
}

/// Why a snapshot or a serialised state was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum SnapshotError {
    /// The state belongs to another model (or to another version of its interface).
    ForeignModel {
        guid: String,
    },
    /// Fewer bytes than the format needs.
    Truncated {
        len: usize,
        needed: usize,
    },
    /// More bytes than the format describes.
    TrailingBytes {
        len: usize,
        expected: usize,
    },
    /// The bytes do not start with this FMU's magic number.
    NotAnFmuState,
    UnsupportedVersion {
        found: u16,
    },
    /// The checksum does not match: the bytes were altered.
    Corrupted,
    /// The state is of this model but was written by another build of the FMU, whose
    /// instance data may be laid out differently.
    DifferentBuild,
    /// The state decodes, but the model refuses its values (crafted bytes, fresh checksum).
    Refused(ModelError),
    /// The state holds a NaN or an infinity (in the struct field named): no state that
    /// carries one is written out or taken in.
    NonFinite {
        field: &'static str,
        value: f64,
    },
    /// The payload does not decode into the instance data.
    Payload(postcard::Error),
    /// The payload or the GUID is too large for the format's length fields.
    TooLarge,
    /// The importer's buffer size differs from `fmi2SerializedFMUstateSize`.
    BufferSize {
        given: usize,
        needed: usize,
    },
}

impl fmt::Display for SnapshotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::ForeignModel { guid } => write!(f, "the FMU state belongs to the model {guid}"),
            Self::Truncated { len, needed } => {
                write!(
                    f,
                    "serialized FMU state is truncated ({len} of {needed} bytes)"
                )
            }
            Self::TrailingBytes { len, expected } => write!(
                f,
                "serialized FMU state has {len} bytes where its header describes {expected}"
            ),
            Self::NotAnFmuState => f.write_str("the bytes are not a serialized FMU state"),
            Self::UnsupportedVersion { found } => write!(
                f,
                "serialized FMU state has format version {found}, this FMU reads {FORMAT_VERSION}"
            ),
            Self::Corrupted => f.write_str("serialized FMU state is corrupted (checksum mismatch)"),
            Self::DifferentBuild => f.write_str(
                "serialized FMU state was serialized by a different build of this FMU \
                 (build tag mismatch); states only move between instances of one build",
            ),
            Self::Refused(e) => write!(f, "serialized FMU state is refused by the model: {e}"),
            Self::NonFinite { field, value } => write!(
                f,
                "FMU state holds `{field}` = {value}: a state with a non-finite number is \
                 neither serialized nor taken in"
            ),
            Self::Payload(e) => write!(f, "serialized FMU state does not decode: {e}"),
            Self::TooLarge => f.write_str("FMU state is too large to serialize"),
            Self::BufferSize { given, needed } => write!(
                f,
                "buffer of {given} bytes given, fmi2SerializedFMUstateSize is {needed}"
            ),
        }
    }
}

impl std::error::Error for SnapshotError {}

/// Refuses `data` if it holds a number that is not finite.
pub fn check_finite<T: Serialize>(data: &T) -> Result<(), SnapshotError> {
    match layout::first_non_finite(data).map_err(SnapshotError::Payload)? {
        None => Ok(()),
        Some((field, value)) => Err(SnapshotError::NonFinite { field, value }),
    }
}

/// Serialises `data` of the model with `guid`, written by the build with `build`.
pub fn encode<T: Serialize>(
    guid: &str,
    build: BuildTag,
    data: &T,
) -> Result<Vec<u8>, SnapshotError> {
    let payload = postcard::to_allocvec(data).map_err(SnapshotError::Payload)?;
    let guid_len = u16::try_from(guid.len()).map_err(|_| SnapshotError::TooLarge)?;
    let payload_len = u32::try_from(payload.len()).map_err(|_| SnapshotError::TooLarge)?;
    let mut bytes = Vec::with_capacity(PREFIX_LEN + guid.len() + 4 + payload.len() + CHECKSUM_LEN);
    bytes.extend_from_slice(&MAGIC);
    bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    bytes.extend_from_slice(&build.0);
    bytes.extend_from_slice(&guid_len.to_le_bytes());
    bytes.extend_from_slice(guid.as_bytes());
    bytes.extend_from_slice(&payload_len.to_le_bytes());
    bytes.extend_from_slice(&payload);
    let checksum = Sha256::digest(&bytes);
    bytes.extend_from_slice(&checksum);
    Ok(bytes)
}

/// Checks every field of a serialised state and decodes the data of the model with `guid`
/// written by the build with `build`.
pub fn decode<T: DeserializeOwned>(
    guid: &str,
    build: BuildTag,
    bytes: &[u8],
) -> Result<T, SnapshotError> {
    let truncated = |needed| SnapshotError::Truncated {
        len: bytes.len(),
        needed,
    };
    let magic = bytes.get(..MAGIC.len()).ok_or(truncated(PREFIX_LEN))?;
    if magic != MAGIC {
        return Err(SnapshotError::NotAnFmuState);
    }
    let version = read_u16(bytes, MAGIC.len()).ok_or(truncated(PREFIX_LEN))?;
    if version != FORMAT_VERSION {
        return Err(SnapshotError::UnsupportedVersion { found: version });
    }
    let guid_len = usize::from(read_u16(bytes, PREFIX_LEN - 2).ok_or(truncated(PREFIX_LEN))?);
    let payload_at = PREFIX_LEN + guid_len + 4;
    let payload_len = read_u32(bytes, PREFIX_LEN + guid_len).ok_or(truncated(payload_at))?;
    let payload_len = usize::try_from(payload_len).map_err(|_| SnapshotError::TooLarge)?;
    let checksum_at = payload_at + payload_len;
    let total = checksum_at + CHECKSUM_LEN;
    if bytes.len() < total {
        return Err(truncated(total));
    }
    if bytes.len() > total {
        return Err(SnapshotError::TrailingBytes {
            len: bytes.len(),
            expected: total,
        });
    }
    if Sha256::digest(&bytes[..checksum_at]).as_slice() != &bytes[checksum_at..] {
        return Err(SnapshotError::Corrupted);
    }
    let found_guid = &bytes[PREFIX_LEN..PREFIX_LEN + guid_len];
    if found_guid != guid.as_bytes() {
        return Err(SnapshotError::ForeignModel {
            guid: String::from_utf8_lossy(found_guid).into_owned(),
        });
    }
    if bytes[BUILD_TAG_AT..BUILD_TAG_AT + BUILD_TAG_LEN] != build.0 {
        return Err(SnapshotError::DifferentBuild);
    }
    let (data, rest) = postcard::take_from_bytes(&bytes[payload_at..checksum_at])
        .map_err(SnapshotError::Payload)?;
    if !rest.is_empty() {
        return Err(SnapshotError::Payload(
            postcard::Error::DeserializeBadEncoding,
        ));
    }
    Ok(data)
}

fn read_u16(bytes: &[u8], at: usize) -> Option<u16> {
    Some(u16::from_le_bytes(bytes.get(at..at + 2)?.try_into().ok()?))
}

fn read_u32(bytes: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(bytes.get(at..at + 4)?.try_into().ok()?))
}

/// The bodies of the FMU-state functions, the same for `fmi2…FMUstate` and `fmi3…FMUState`:
/// each export is its guard and one of these.
pub(crate) mod calls {
    use crate::fmi::error::FmiError;
    use crate::fmi::exports::{array, array_mut, state, store, target};
    use crate::fmi::instance::Component;
    use crate::fmi::snapshot::{Snapshot, SnapshotError};
    use std::ffi::c_void;
    use std::ptr;

    /// `GetFMUstate`: a deep copy; a non-NULL `*slot` is overwritten in place.
    ///
    /// # Safety
    /// `slot` is NULL or writable and points to NULL or to a live state of this library.
    pub(crate) unsafe fn get(
        component: &dyn Component,
        slot: *mut *mut c_void,
    ) -> Result<(), FmiError> {
        // SAFETY: a non-NULL `slot` is the importer's writable slot.
        let slot = unsafe { target(slot, "FMUstate") }?;
        // SAFETY: a non-NULL `*slot` is, by the standard, a state this FMU returned.
        unsafe { store(slot, component.snapshot()) };
        Ok(())
    }

    /// `SetFMUstate`: the instance continues exactly as from where the state was taken.
    ///
    /// # Safety
    /// `fmu_state` is NULL or a live state of this library.
    pub(crate) unsafe fn set(
        component: &mut dyn Component,
        fmu_state: *mut c_void,
    ) -> Result<(), FmiError> {
        // SAFETY: a non-NULL `fmu_state` is, by the standard, a state this FMU returned.
        let snapshot = unsafe { state(fmu_state) }?;
        component.restore(snapshot)
    }

    /// `FreeFMUstate`: frees `*slot` and sets it to NULL; NULL is ignored, as the standard says.
    ///
    /// # Safety
    /// `slot` is NULL or writable and points to NULL or to a live state of this library.
    pub(crate) unsafe fn free(slot: *mut *mut c_void) -> Result<(), FmiError> {
        if slot.is_null() {
            return Ok(());
        }
        // SAFETY: a non-NULL `slot` is the importer's writable slot.
        let slot = unsafe { target(slot, "FMUstate") }?;
        // SAFETY: `*slot` is NULL or a live state this FMU returned; it is cleared right
        // after, so the importer cannot free it twice through this slot.
        unsafe { Snapshot::free(*slot) };
        *slot = ptr::null_mut();
        Ok(())
    }

    /// `SerializedFMUstateSize`.
    ///
    /// # Safety
    /// `fmu_state` is NULL or a live state of this library; `size` is NULL or writable.
    pub(crate) unsafe fn size(
        component: &dyn Component,
        fmu_state: *mut c_void,
        size: *mut usize,
    ) -> Result<(), FmiError> {
        // SAFETY: a non-NULL `fmu_state` is a state this FMU returned; `size` is writable.
        let (snapshot, size) = unsafe { (state(fmu_state)?, target(size, "size")?) };
        *size = component.serialize(snapshot)?.len();
        Ok(())
    }

    /// `SerializeFMUstate`: `size` must be what `SerializedFMUstateSize` said.
    ///
    /// # Safety
    /// `fmu_state` is NULL or a live state of this library; `buffer` holds `size` writable bytes.
    pub(crate) unsafe fn serialize(
        component: &dyn Component,
        fmu_state: *mut c_void,
        buffer: *mut u8,
        size: usize,
    ) -> Result<(), FmiError> {
        // SAFETY: a non-NULL `fmu_state` is a state this FMU returned; the buffer holds
        // `size` bytes, as the standard requires.
        let (snapshot, buffer) = unsafe {
            let buffer = array_mut(buffer, size, "serializedState")?;
            (state(fmu_state)?, buffer)
        };
        let bytes = component.serialize(snapshot)?;
        if bytes.len() != buffer.len() {
            return Err(SnapshotError::BufferSize {
                given: buffer.len(),
                needed: bytes.len(),
            }
            .into());
        }
        buffer.copy_from_slice(&bytes);
        Ok(())
    }

    /// `DeSerializeFMUstate`: every field is checked; on failure nothing changes.
    ///
    /// # Safety
    /// `bytes` holds `size` bytes; `slot` is NULL or writable and points to NULL or to a
    /// live state of this library.
    pub(crate) unsafe fn deserialize(
        component: &dyn Component,
        bytes: *const u8,
        size: usize,
        slot: *mut *mut c_void,
    ) -> Result<(), FmiError> {
        // SAFETY: the buffer holds `size` bytes; a non-NULL `slot` is writable.
        let (bytes, slot) = unsafe {
            (
                array(bytes, size, "serializedState")?,
                target(slot, "FMUstate")?,
            )
        };
        let snapshot = component.deserialize(bytes)?;
        // SAFETY: a non-NULL `*slot` is, by the standard, a state this FMU returned.
        unsafe { store(slot, snapshot) };
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    const GUID: &str = "{00000000-1111-2222-3333-444444444444}";

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    struct Data {
        time: f64,
        stop: Option<f64>,
        weights: Vec<f64>,
        flag: bool,
    }

    fn data() -> Data {
        Data {
            time: 0.1 + 0.2,
            stop: None,
            weights: vec![f64::MIN_POSITIVE, -0.0, 1e300, f64::NAN],
            flag: true,
        }
    }

    fn build() -> BuildTag {
        BuildTag::of(&data()).unwrap()
    }

    /// `bytes` with its checksum recomputed, as someone crafting a state would.
    fn resealed(mut bytes: Vec<u8>) -> Vec<u8> {
        let at = bytes.len() - CHECKSUM_LEN;
        let checksum = Sha256::digest(&bytes[..at]);
        bytes[at..].copy_from_slice(&checksum);
        bytes
    }

    fn same_bits(a: &Data, b: &Data) -> bool {
        let bits = |d: &Data| d.weights.iter().map(|w| w.to_bits()).collect::<Vec<_>>();
        a.time.to_bits() == b.time.to_bits()
            && a.stop == b.stop
            && bits(a) == bits(b)
            && a.flag == b.flag
    }

    #[test]
    fn round_trip_keeps_every_bit() {
        let bytes = encode(GUID, build(), &data()).unwrap();
        let back: Data = decode(GUID, build(), &bytes).unwrap();
        assert!(same_bits(&back, &data()));
        assert_eq!(&bytes[..8], b"HDDFMUST");
    }

    #[test]
    fn every_truncation_is_refused() {
        let bytes = encode(GUID, build(), &data()).unwrap();
        for len in 0..bytes.len() {
            let err = decode::<Data>(GUID, build(), &bytes[..len]).unwrap_err();
            assert!(
                matches!(err, SnapshotError::Truncated { needed, .. } if needed > len),
                "{len}: {err:?}"
            );
        }
    }

    #[test]
    fn every_single_bit_flip_is_refused() {
        let bytes = encode(GUID, build(), &data()).unwrap();
        for i in 0..bytes.len() {
            for bit in 0..8 {
                let mut bad = bytes.clone();
                bad[i] ^= 1 << bit;
                assert!(
                    decode::<Data>(GUID, build(), &bad).is_err(),
                    "byte {i} bit {bit}"
                );
            }
        }
    }

    #[test]
    fn payload_flip_is_reported_as_corruption_and_trailing_bytes_as_such() {
        let bytes = encode(GUID, build(), &data()).unwrap();
        let mut bad = bytes.clone();
        let payload_byte = PREFIX_LEN + GUID.len() + 4 + 1;
        bad[payload_byte] ^= 0x10;
        assert_eq!(
            decode::<Data>(GUID, build(), &bad).unwrap_err(),
            SnapshotError::Corrupted
        );
        let mut long = bytes.clone();
        long.push(0);
        assert!(matches!(
            decode::<Data>(GUID, build(), &long).unwrap_err(),
            SnapshotError::TrailingBytes { .. }
        ));
    }

    #[test]
    fn state_of_another_model_is_refused_by_guid() {
        let other = "{99999999-1111-2222-3333-444444444444}";
        let bytes = encode(other, build(), &data()).unwrap();
        assert_eq!(
            decode::<Data>(GUID, build(), &bytes).unwrap_err(),
            SnapshotError::ForeignModel {
                guid: other.to_owned()
            }
        );
    }

    #[test]
    fn wrong_magic_and_future_version_are_refused() {
        let bytes = encode(GUID, build(), &data()).unwrap();
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert_eq!(
            decode::<Data>(GUID, build(), &bad).unwrap_err(),
            SnapshotError::NotAnFmuState
        );
        let mut future = bytes;
        future[8] = 3;
        assert_eq!(
            decode::<Data>(GUID, build(), &future).unwrap_err(),
            SnapshotError::UnsupportedVersion { found: 3 }
        );
    }

    #[test]
    fn a_state_of_another_build_is_refused_even_with_a_valid_checksum() {
        let bytes = encode(GUID, build(), &data()).unwrap();
        assert_eq!(
            resealed(bytes.clone()),
            bytes,
            "resealing alone changes nothing"
        );
        let mut other_build = bytes.clone();
        other_build[BUILD_TAG_AT + BUILD_TAG_LEN - 1] ^= 1;
        assert_eq!(
            decode::<Data>(GUID, build(), &resealed(other_build)).unwrap_err(),
            SnapshotError::DifferentBuild
        );
        // The tag a reader expects is its own: bytes of one type do not pass for another.
        let tuple = BuildTag::of(&(0.0f64, None::<f64>, vec![0.0f64; 4], false)).unwrap();
        assert_ne!(tuple, build());
        assert_eq!(
            decode::<Data>(GUID, tuple, &bytes).unwrap_err(),
            SnapshotError::DifferentBuild
        );
    }

    #[test]
    fn the_build_tag_depends_on_the_shape_of_the_canonical_value_only() {
        let other_values = Data {
            time: -1.0,
            stop: None,
            weights: vec![1.0; 4],
            flag: false,
        };
        assert_eq!(BuildTag::of(&other_values).unwrap(), build());
        let other_shape = Data {
            stop: Some(1.0),
            ..data()
        };
        assert_ne!(BuildTag::of(&other_shape).unwrap(), build());
    }

    #[test]
    fn snapshot_hands_out_its_data_only_to_its_model() {
        let s = Snapshot::new(GUID, data());
        assert!(same_bits(s.data::<Data>(GUID).unwrap(), &data()));
        assert!(s.data::<Data>("{other}").is_err());
        assert!(s.data::<u32>(GUID).is_err());
    }
}
