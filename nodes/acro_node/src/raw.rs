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

/// Writes CDR bytes as they are (their 4-byte encapsulation header names the
/// byte order, which RustDDS takes from the adapter: one adapter per order).
pub struct RawLittleEndian;
pub struct RawBigEndian;

impl ros2_client::dds::rustdds::no_key::SerializerAdapter<RawCdr> for RawLittleEndian {
    type Error = RawError;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(value: &RawCdr) -> Result<bytes::Bytes, RawError> {
        payload(value, [0x00, 0x01])
    }
}

impl ros2_client::dds::rustdds::no_key::SerializerAdapter<RawCdr> for RawBigEndian {
    type Error = RawError;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_BE
    }
    fn to_bytes(value: &RawCdr) -> Result<bytes::Bytes, RawError> {
        payload(value, [0x00, 0x00])
    }
}

fn payload(value: &RawCdr, header: [u8; 2]) -> Result<bytes::Bytes, RawError> {
    match value.0.get(..2) {
        Some(h) if h == header && value.0.len() >= 4 => Ok(bytes::Bytes::copy_from_slice(&value.0[4..])),
        _ => Err(RawError),
    }
}

/// The byte order a CDR message's encapsulation header names (None: not CDR).
pub fn is_little_endian(cdr: &[u8]) -> Option<bool> {
    match cdr.get(..4)? {
        [0x00, 0x01, _, _] => Some(true),
        [0x00, 0x00, _, _] => Some(false),
        _ => None,
    }
}

/// ROS 2's DDS type name for "pkg/msg/Name" (or "pkg/Name"): "pkg::msg::dds_::Name_".
pub fn dds_type_name(ros_name: &str) -> Option<String> {
    let parts: Vec<&str> = ros_name.split('/').collect();
    let valid = |s: &str| !s.is_empty() && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    match parts.as_slice() {
        [package, "msg", name] | [package, name] if valid(package) && valid(name) => Some(format!("{package}::msg::dds_::{name}_")),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ros2_client::dds::rustdds::no_key::SerializerAdapter;

    #[test]
    fn bytes_are_written_as_recorded_in_their_byte_order() {
        let le = RawCdr(vec![0, 1, 0, 0, 5, 0, 0, 0]);
        assert_eq!(&RawLittleEndian::to_bytes(&le).unwrap()[..], &[5, 0, 0, 0]);
        assert!(RawBigEndian::to_bytes(&le).is_err(), "a little-endian message is not sent as big-endian");
        assert!(RawLittleEndian::to_bytes(&RawCdr(vec![0, 1])).is_err(), "too short for a header");
        assert_eq!(is_little_endian(&[0, 0, 0, 0, 1]), Some(false));
        assert_eq!(is_little_endian(&[0, 7, 0, 0]), None);
    }

    #[test]
    fn ros_type_names_map_to_dds_type_names() {
        assert_eq!(dds_type_name("rcl_interfaces/msg/Log").as_deref(), Some("rcl_interfaces::msg::dds_::Log_"));
        assert_eq!(dds_type_name("std_msgs/String").as_deref(), Some("std_msgs::msg::dds_::String_"));
        assert_eq!(dds_type_name("std_msgs/srv/Empty"), None);
        assert_eq!(dds_type_name("bad name/msg/X"), None);
    }
}
