//! CDR (XCDR1, plain) with the 4-byte encapsulation header, as ROS 2 puts it on the wire.

use byteorder::{BigEndian, LittleEndian};
use serde::de::DeserializeOwned;
use serde::Serialize;

/// Encapsulation header of little-endian plain CDR (`CDR_LE`).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A CDR payload that cannot be encoded or decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CodecError {
    /// Payload shorter than the 4-byte encapsulation header.
    #[error("CDR payload of {len} bytes is shorter than the 4-byte encapsulation header")]
    TooShort {
        /// Payload length.
        len: usize,
    },
    /// Encapsulation kind other than plain CDR (big or little endian).
    #[error("unsupported CDR encapsulation {kind:#06x} (only CDR_BE 0x0000 and CDR_LE 0x0001)")]
    Encapsulation {
        /// The encapsulation identifier.
        kind: u16,
    },
    /// The body does not decode as the type.
    #[error("CDR body does not decode as {type_name}: {reason}")]
    Body {
        /// Type asked for.
        type_name: String,
        /// Decoder message.
        reason: String,
    },
    /// Bytes left after the message (more than CDR's up-to-3 bytes of padding).
    #[error("{extra} bytes left after a {type_name} (at most 3 bytes of padding allowed)")]
    Trailing {
        /// Type decoded.
        type_name: String,
        /// Extra bytes.
        extra: usize,
    },
    /// Serialization failed.
    #[error("cannot encode {type_name}: {reason}")]
    Encode {
        /// Type being encoded.
        type_name: String,
        /// Encoder message.
        reason: String,
    },
}

/// Encodes a message as little-endian CDR with the `00 01 00 00` header.
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, CodecError> {
    let body = cdr_encoding::to_vec::<T, LittleEndian>(msg).map_err(|e| CodecError::Encode {
        type_name: std::any::type_name::<T>().to_string(),
        reason: e.to_string(),
    })?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&CDR_LE_HEADER);
    out.extend_from_slice(&body);
    Ok(out)
}

/// Whether the payload's body is little endian (checks the encapsulation header).
pub fn body_is_little_endian(payload: &[u8]) -> Result<bool, CodecError> {
    if payload.len() < 4 {
        return Err(CodecError::TooShort { len: payload.len() });
    }
    match u16::from_be_bytes([payload[0], payload[1]]) {
        0x0000 => Ok(false),
        0x0001 => Ok(true),
        kind => Err(CodecError::Encapsulation { kind }),
    }
}

/// Decodes a CDR payload (with header; BE or LE) into a message.
pub fn decode<T: DeserializeOwned>(payload: &[u8]) -> Result<T, CodecError> {
    let le = body_is_little_endian(payload)?;
    let body = &payload[4..];
    let type_name = || std::any::type_name::<T>().to_string();
    let result = if le {
        cdr_encoding::from_bytes::<T, LittleEndian>(body)
    } else {
        cdr_encoding::from_bytes::<T, BigEndian>(body)
    };
    let (value, used) = result.map_err(|e| CodecError::Body {
        type_name: type_name(),
        reason: e.to_string(),
    })?;
    let extra = body.len() - used.min(body.len());
    if extra > 3 {
        return Err(CodecError::Trailing {
            type_name: type_name(),
            extra,
        });
    }
    Ok(value)
}
