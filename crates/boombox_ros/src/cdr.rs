//! CDR with its encapsulation header, as ROS 2 puts a message on the wire.
//!
//! A serialized ROS 2 message is the 4-byte encapsulation header — representation identifier
//! `CDR_LE` (`0x00 0x01`) and two option bytes (`0x00 0x00`) — then the message in plain
//! (XCDR1) CDR, little endian. Primitives are aligned to their size relative to the start of
//! the body, i.e. the byte after the header: `cdr_encoding` counts alignment from the first
//! byte it writes or reads, so the header is written before it and stripped before it reads.

use byteorder::LittleEndian;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::error::{Result, RosError, hex_bytes};

/// The encapsulation header of CDR little endian, as rmw_zenoh_cpp (Fast-CDR) writes it.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The most bytes a reader accepts after the message: padding that rounds it up to 4 bytes.
pub const MAX_TRAILING_PADDING: usize = 3;

/// Serializes `msg` as a ROS 2 message: [`CDR_LE_HEADER`], then the CDR body.
pub fn to_cdr<T: Serialize>(msg: &T) -> Result<Vec<u8>> {
    let mut out = Vec::with_capacity(64);
    out.extend_from_slice(&CDR_LE_HEADER);
    // The serializer counts alignment from its first byte, which is the first byte of the body.
    cdr_encoding::to_writer::<T, LittleEndian, _>(&mut out, msg)
        .map_err(|source| RosError::Encode { type_name: std::any::type_name::<T>(), source })?;
    Ok(out)
}

/// Reads a ROS 2 message written by [`to_cdr`] (or by a ROS 2 node): checks the encapsulation
/// header, decodes the body, and accepts at most [`MAX_TRAILING_PADDING`] bytes after it.
pub fn from_cdr<T: DeserializeOwned>(bytes: &[u8]) -> Result<T> {
    let type_name = std::any::type_name::<T>();
    let Some((header, body)) = bytes.split_first_chunk::<4>() else {
        return Err(RosError::Header {
            expected: hex_bytes(&CDR_LE_HEADER),
            found: format!("{} bytes in all ({})", bytes.len(), hex_bytes(bytes)),
        });
    };
    if *header != CDR_LE_HEADER {
        return Err(RosError::Header { expected: hex_bytes(&CDR_LE_HEADER), found: hex_bytes(header) });
    }
    let (value, consumed) = cdr_encoding::from_bytes::<T, LittleEndian>(body).map_err(|source| RosError::Decode {
        type_name,
        len: body.len(),
        source,
    })?;
    let trailing = body.len().saturating_sub(consumed);
    if trailing > MAX_TRAILING_PADDING {
        return Err(RosError::TrailingBytes {
            type_name,
            consumed,
            len: body.len(),
            max_padding: MAX_TRAILING_PADDING,
            trailing,
        });
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::msg::*;

    fn header(sec: i32, nanosec: u32, frame_id: &str) -> Header {
        Header { stamp: Time { sec, nanosec }, frame_id: frame_id.to_string() }
    }

    #[test]
    fn header_layout_is_pinned() {
        // Time (2 x 4 bytes), then the string: length (with the NUL), bytes, NUL.
        let bytes = to_cdr(&header(1, 2, "ab")).unwrap();
        assert_eq!(
            bytes,
            [
                0x00, 0x01, 0x00, 0x00, // encapsulation: CDR_LE
                0x01, 0x00, 0x00, 0x00, // stamp.sec
                0x02, 0x00, 0x00, 0x00, // stamp.nanosec
                0x03, 0x00, 0x00, 0x00, // frame_id length, NUL included
                b'a', b'b', 0x00, // "ab\0"
            ]
        );
    }

    #[test]
    fn alignment_counts_from_the_body_not_the_header() {
        // A 1-byte frame id ends the header at body offset 14; the pose's f64s that follow align
        // to 8 in the body, so they start at body offset 16 (message byte 20). Counted from the
        // start of the message instead, they would start at message byte 24 (body offset 20).
        let msg = PoseStamped {
            header: header(-1, 7, "m"),
            pose: Pose {
                position: Point { x: 1.0, y: 2.0, z: 3.0 },
                orientation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
            },
        };
        let bytes = to_cdr(&msg).unwrap();
        let body = &bytes[4..];
        assert_eq!(&body[0..4], &(-1i32).to_le_bytes());
        assert_eq!(&body[4..8], &7u32.to_le_bytes());
        assert_eq!(&body[8..12], &2u32.to_le_bytes());
        assert_eq!(&body[12..14], b"m\0");
        assert_eq!(&body[14..16], &[0, 0], "padding up to the 8-byte boundary of the body");
        assert_eq!(&body[16..24], &1.0f64.to_le_bytes());
        assert_eq!(body.len(), 16 + 7 * 8);
        assert_eq!(from_cdr::<PoseStamped>(&bytes).unwrap(), msg);
    }

    #[test]
    fn odd_strings_pad_before_the_next_u32() {
        // Image: header, height, width, encoding (odd length), is_bigendian (u8), step, data.
        let msg = Image {
            header: header(3, 4, "cam"),
            height: 1,
            width: 2,
            encoding: "mono8".to_string(),
            is_bigendian: 1,
            step: 2,
            data: vec![9, 8],
        };
        let bytes = to_cdr(&msg).unwrap();
        let body = &bytes[4..];
        // 0..8 stamp, 8..12 len 4, 12..16 "cam\0", 16..20 height, 20..24 width,
        // 24..28 len 6, 28..34 "mono8\0", 34 is_bigendian, 35 pad, 36..40 step, 40..44 len, 44..46 data
        assert_eq!(&body[24..28], &6u32.to_le_bytes());
        assert_eq!(&body[28..34], b"mono8\0");
        assert_eq!(body[34], 1);
        assert_eq!(body[35], 0);
        assert_eq!(&body[36..40], &2u32.to_le_bytes());
        assert_eq!(&body[40..44], &2u32.to_le_bytes());
        assert_eq!(&body[44..], &[9, 8]);
        assert_eq!(from_cdr::<Image>(&bytes).unwrap(), msg);
    }

    #[test]
    fn covariance_is_a_fixed_array_without_length() {
        let mut covariance = [0.0; 36];
        for (i, c) in covariance.iter_mut().enumerate() {
            *c = i as f64 * 0.5;
        }
        let msg = PoseWithCovariance { pose: Pose::default(), covariance };
        let bytes = to_cdr(&msg).unwrap();
        assert_eq!(bytes.len(), 4 + 7 * 8 + 36 * 8, "no length prefix before the 36 doubles");
        assert_eq!(&bytes[4 + 56..4 + 64], &0.0f64.to_le_bytes());
        assert_eq!(&bytes[bytes.len() - 8..], &17.5f64.to_le_bytes());
        assert_eq!(from_cdr::<PoseWithCovariance>(&bytes).unwrap(), msg);
    }

    #[test]
    fn round_trips() {
        let transform = |child: &str, x: f64| TransformStamped {
            header: header(10, 20, "world"),
            child_frame_id: child.to_string(),
            transform: Transform {
                translation: Vector3 { x, y: -x, z: 0.25 },
                rotation: Quaternion { x: 0.1, y: 0.2, z: 0.3, w: 0.9 },
            },
        };
        let tf = TFMessage { transforms: vec![transform("a", 1.0), transform("block_7", 2.0)] };
        assert_eq!(from_cdr::<TFMessage>(&to_cdr(&tf).unwrap()).unwrap(), tf);

        let detection = |id: &str, n: usize| Detection3D {
            header: header(5, 6, "bin"),
            results: (0..n)
                .map(|i| ObjectHypothesisWithPose {
                    hypothesis: ObjectHypothesis { class_id: format!("cube{i}"), score: 0.5 + i as f64 },
                    pose: PoseWithCovariance { pose: Pose::default(), covariance: [i as f64; 36] },
                })
                .collect(),
            bbox: BoundingBox3D { center: Pose::default(), size: Vector3 { x: 0.1, y: 0.2, z: 0.3 } },
            id: id.to_string(),
        };
        let array = Detection3DArray {
            header: header(5, 6, "bin"),
            detections: vec![detection("1", 2), detection("", 0), detection("abc", 1)],
        };
        assert_eq!(from_cdr::<Detection3DArray>(&to_cdr(&array).unwrap()).unwrap(), array);

        let empty = Image::default();
        assert_eq!(from_cdr::<Image>(&to_cdr(&empty).unwrap()).unwrap(), empty);
    }

    #[test]
    fn header_and_length_are_checked() {
        let mut bytes = to_cdr(&header(1, 2, "ab")).unwrap();
        let err = from_cdr::<Header>(&[0x00, 0x01]).unwrap_err().to_string();
        assert!(err.contains("expected 00 01 00 00, found 2 bytes in all (00 01)"), "{err}");

        bytes[1] = 0x00; // big endian
        let err = from_cdr::<Header>(&bytes).unwrap_err().to_string();
        assert!(err.contains("expected 00 01 00 00, found 00 00 00 00"), "{err}");
        bytes[1] = 0x01;

        bytes.extend_from_slice(&[0, 0, 0]);
        assert_eq!(from_cdr::<Header>(&bytes).unwrap(), header(1, 2, "ab"));
        bytes.push(0);
        let err = from_cdr::<Header>(&bytes).unwrap_err().to_string();
        assert!(err.contains("expected at most 3 trailing padding bytes, found 4"), "{err}");

        let err = from_cdr::<Header>(&bytes[..10]).unwrap_err();
        assert!(matches!(err, RosError::Decode { len: 6, .. }), "{err}");
    }
}
