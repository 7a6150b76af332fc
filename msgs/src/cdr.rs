//! CDR encoding with the 4-byte encapsulation header that rosbag2 and DDS payloads carry.

use serde::{de::DeserializeOwned, Serialize};

/// Encapsulation header of little-endian plain CDR (`CDR_LE`).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
/// Encapsulation header of big-endian plain CDR (`CDR_BE`).
pub const CDR_BE_HEADER: [u8; 4] = [0x00, 0x00, 0x00, 0x00];

#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    #[error("CDR payload of {0} bytes is shorter than its 4-byte encapsulation header")]
    TooShort(usize),
    #[error("unsupported CDR encapsulation {0:02x?} (only plain CDR_LE / CDR_BE)")]
    UnsupportedEncapsulation([u8; 2]),
    #[error("CDR decode failed: {0}")]
    Decode(String),
    #[error("CDR encode failed: {0}")]
    Encode(String),
}

/// Serialise `msg` as little-endian CDR, header included (what rosbag2 stores).
pub fn to_cdr<T: Serialize>(msg: &T) -> Result<Vec<u8>, CdrError> {
    let body = cdr_encoding::to_vec::<T, byteorder::LittleEndian>(msg).map_err(|e| CdrError::Encode(e.to_string()))?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&CDR_LE_HEADER);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Decode a CDR payload with its encapsulation header (either byte order).
pub fn from_cdr<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, CdrError> {
    if bytes.len() < 4 {
        return Err(CdrError::TooShort(bytes.len()));
    }
    let body = &bytes[4..];
    let result = match [bytes[0], bytes[1]] {
        [0x00, 0x01] => cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(body),
        [0x00, 0x00] => cdr_encoding::from_bytes::<T, byteorder::BigEndian>(body),
        other => return Err(CdrError::UnsupportedEncapsulation(other)),
    };
    result.map(|(msg, _)| msg).map_err(|e| CdrError::Decode(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::std_msgs::String as RosString;

    #[test]
    fn string_encoding_is_ros_layout() {
        let bytes = to_cdr(&RosString { data: "hi".into() }).unwrap();
        // header, u32 length including the NUL, 'h' 'i' NUL
        assert_eq!(bytes, [0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]);
        assert_eq!(from_cdr::<RosString>(&bytes).unwrap().data, "hi");
    }

    #[test]
    fn rejects_short_and_unknown_encapsulation() {
        assert!(matches!(from_cdr::<RosString>(&[0, 1]), Err(CdrError::TooShort(2))));
        assert!(matches!(from_cdr::<RosString>(&[0, 7, 0, 0, 0]), Err(CdrError::UnsupportedEncapsulation([0, 7]))));
        // A length prefix that runs past the end of the payload.
        assert!(matches!(from_cdr::<RosString>(&[0, 1, 0, 0, 200, 0, 0, 0, b'a']), Err(CdrError::Decode(_))));
    }
}
