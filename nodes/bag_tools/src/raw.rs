//! A RustDDS reader that keeps the serialized payload: the recorder stores
//! CDR exactly as it arrived. (ros2-client's subscriptions always decode into
//! a type; RustDDS's adapter trait lets us skip that.)

use ros2_client::dds::rustdds::RepresentationIdentifier;
use ros2_client::dds::rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter};

/// CDR bytes with their 4-byte encapsulation header.
#[derive(Debug, Clone, PartialEq)]
pub struct RawCdr(pub Vec<u8>);

pub struct RawAdapter;

#[derive(Debug, thiserror::Error)]
#[error("unsupported payload representation")]
pub struct RawError;

#[derive(Clone)]
pub struct RawDecoder;

impl<'de> Decode<'de, RawCdr> for RawDecoder {
    type Error = RawError;
    fn decode_bytes(self, input_bytes: &'de [u8], encoding: RepresentationIdentifier) -> Result<RawCdr, RawError> {
        let header: [u8; 4] = if encoding == RepresentationIdentifier::CDR_LE {
            [0x00, 0x01, 0x00, 0x00]
        } else if encoding == RepresentationIdentifier::CDR_BE {
            [0x00, 0x00, 0x00, 0x00]
        } else {
            return Err(RawError);
        };
        let mut bytes = Vec::with_capacity(4 + input_bytes.len());
        bytes.extend_from_slice(&header);
        bytes.extend_from_slice(input_bytes);
        Ok(RawCdr(bytes))
    }
}

impl DeserializerAdapter<RawCdr> for RawAdapter {
    type Error = RawError;
    type Decoded = RawCdr;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[RepresentationIdentifier::CDR_LE, RepresentationIdentifier::CDR_BE]
    }
    fn transform_decoded(decoded: RawCdr) -> RawCdr {
        decoded
    }
}

impl DefaultDecoder<RawCdr> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}
