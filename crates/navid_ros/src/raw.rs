//! Topics of any type, carried as raw CDR: what a replayer needs to publish types navid has
//! never heard of byte for byte, and a recorder to store them. RustDDS adds and strips the
//! 4-byte encapsulation header; [`RawPayload`] keeps the body and its byte order.

use bytes::Bytes;
use rustdds::dds::adapters::no_key::{Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter};
use rustdds::RepresentationIdentifier;

/// A serialised message without its encapsulation header.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RawPayload {
    pub big_endian: bool,
    pub body: Bytes,
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum RawError {
    #[error("CDR payload of {0} bytes has no 4-byte encapsulation header")]
    TooShort(usize),
    #[error("encapsulation {0:02x?} is not plain CDR (only CDR_LE and CDR_BE are carried raw)")]
    Encapsulation([u8; 2]),
    #[error("big-endian CDR cannot be republished raw: navid's raw writers publish little-endian")]
    BigEndian,
}

impl RawPayload {
    /// From CDR with its header, as rosbag2 stores messages.
    pub fn from_cdr(cdr: &[u8]) -> Result<Self, RawError> {
        if cdr.len() < 4 {
            return Err(RawError::TooShort(cdr.len()));
        }
        let big_endian = match [cdr[0], cdr[1]] {
            [0x00, 0x01] => false,
            [0x00, 0x00] => true,
            other => return Err(RawError::Encapsulation(other)),
        };
        Ok(RawPayload { big_endian, body: Bytes::copy_from_slice(&cdr[4..]) })
    }

    /// CDR with its header, as rosbag2 stores messages.
    pub fn to_cdr(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.body.len() + 4);
        out.extend_from_slice(if self.big_endian { &[0, 0, 0, 0] } else { &[0, 1, 0, 0] });
        out.extend_from_slice(&self.body);
        out
    }
}

/// RustDDS (de)serializer adapter that passes bytes through untouched.
pub struct RawAdapter;

#[derive(Debug, thiserror::Error)]
#[error("raw CDR: {0}")]
pub struct RawAdapterError(String);

impl SerializerAdapter<RawPayload> for RawAdapter {
    type Error = RawAdapterError;

    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }

    fn to_bytes(value: &RawPayload) -> Result<Bytes, RawAdapterError> {
        if value.big_endian {
            return Err(RawAdapterError(RawError::BigEndian.to_string()));
        }
        Ok(value.body.clone())
    }
}

impl DeserializerAdapter<RawPayload> for RawAdapter {
    type Error = RawAdapterError;
    type Decoded = RawPayload;

    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[RepresentationIdentifier::CDR_LE, RepresentationIdentifier::CDR_BE]
    }

    fn transform_decoded(decoded: RawPayload) -> RawPayload {
        decoded
    }
}

#[derive(Clone)]
pub struct RawDecoder;

impl<'de> Decode<'de, RawPayload> for RawDecoder {
    type Error = RawAdapterError;

    fn decode_bytes(self, input: &'de [u8], encoding: RepresentationIdentifier) -> Result<RawPayload, RawAdapterError> {
        Ok(RawPayload { big_endian: encoding == RepresentationIdentifier::CDR_BE, body: Bytes::copy_from_slice(input) })
    }
}

impl DefaultDecoder<RawPayload> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

/// The DDS type name of a ROS type name: `sensor_msgs/msg/Image` → `sensor_msgs::msg::dds_::Image_`
/// (also for `srv` and `action` types).
pub fn dds_type_name(ros_type: &str) -> String {
    let parts: Vec<&str> = ros_type.split('/').collect();
    match parts.as_slice() {
        [pkg, kind, name] => format!("{pkg}::{kind}::dds_::{name}_"),
        [pkg, name] => format!("{pkg}::msg::dds_::{name}_"),
        _ => ros_type.to_string(),
    }
}

pub type RawWriter = rustdds::no_key::DataWriter<RawPayload, RawAdapter>;
pub type RawReader = rustdds::no_key::SimpleDataReader<RawPayload, RawAdapter>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdr_round_trip_keeps_byte_order() {
        let le = RawPayload::from_cdr(&[0, 1, 0, 0, 7, 8]).unwrap();
        assert!(!le.big_endian);
        assert_eq!(&le.body[..], &[7, 8]);
        assert_eq!(le.to_cdr(), vec![0, 1, 0, 0, 7, 8]);
        let be = RawPayload::from_cdr(&[0, 0, 0, 0, 9]).unwrap();
        assert!(be.big_endian);
        assert_eq!(be.to_cdr(), vec![0, 0, 0, 0, 9]);
        assert_eq!(RawPayload::from_cdr(&[0, 1]), Err(RawError::TooShort(2)));
        assert_eq!(RawPayload::from_cdr(&[0, 3, 0, 0]), Err(RawError::Encapsulation([0, 3])));
        assert!(RawAdapter::to_bytes(&be).is_err());
    }

    #[test]
    fn dds_type_names() {
        assert_eq!(dds_type_name("sensor_msgs/msg/Image"), "sensor_msgs::msg::dds_::Image_");
        assert_eq!(dds_type_name("test_msgs/srv/BasicTypes_Event"), "test_msgs::srv::dds_::BasicTypes_Event_");
        assert_eq!(dds_type_name("std_msgs/String"), "std_msgs::msg::dds_::String_");
    }
}
