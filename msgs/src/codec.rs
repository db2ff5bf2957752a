//! CDR (XCDR1, little-endian) with the 4-byte encapsulation header, as
//! ROS 2 puts messages on the wire and in bags.

use serde::{Serialize, de::DeserializeOwned};

/// Encapsulation header for plain CDR, little-endian (`CDR_LE`).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

#[derive(Debug, thiserror::Error)]
pub enum CodecError {
    #[error("message is {0} bytes, shorter than the 4-byte CDR encapsulation header")]
    TooShort(usize),
    #[error("unsupported CDR encapsulation {0:#04x} {1:#04x} (expected CDR_LE 0x00 0x01 or CDR_BE 0x00 0x00)")]
    Encapsulation(u8, u8),
    #[error("malformed CDR payload: {0}")]
    Cdr(String),
    #[error("{0} bytes left over after the message (more than CDR alignment padding)")]
    TrailingBytes(usize),
}

/// Serialise a message into CDR bytes with the `CDR_LE` header.
pub fn encode<M: Serialize>(message: &M) -> Result<Vec<u8>, CodecError> {
    let mut bytes = CDR_LE_HEADER.to_vec();
    let body = cdr_encoding::to_vec::<M, byteorder::LittleEndian>(message).map_err(|e| CodecError::Cdr(e.to_string()))?;
    bytes.extend_from_slice(&body);
    Ok(bytes)
}

/// Parse CDR bytes (with encapsulation header, either byte order).
/// Up to 3 trailing bytes are accepted: some writers pad to 4 bytes.
pub fn decode<M: DeserializeOwned>(bytes: &[u8]) -> Result<M, CodecError> {
    if bytes.len() < 4 {
        return Err(CodecError::TooShort(bytes.len()));
    }
    let body = &bytes[4..];
    let (message, used) = match (bytes[0], bytes[1]) {
        (0x00, 0x01) => cdr_encoding::from_bytes::<M, byteorder::LittleEndian>(body),
        (0x00, 0x00) => cdr_encoding::from_bytes::<M, byteorder::BigEndian>(body),
        (a, b) => return Err(CodecError::Encapsulation(a, b)),
    }
    .map_err(|e| CodecError::Cdr(e.to_string()))?;
    let left = body.len().saturating_sub(used);
    if left > 3 {
        return Err(CodecError::TrailingBytes(left));
    }
    Ok(message)
}
