//! The few ROS 2 message types the bridge speaks, as serde structs that `cdr` writes as ROS 2 does:
//! CDR little-endian behind the 4-byte encapsulation header `00 01 00 00`. Each type carries its
//! name and its RIHS01 type hash (REP 2011) for the Jazzy definitions; `tests/ros2.rs` checks every
//! hash and every encoding against PyPI `rosbags`, which computes them from the message definitions.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A ROS 2 message type of the bridge.
pub trait RosMessage: Serialize + DeserializeOwned {
    /// `package/msg/Type`.
    const NAME: &'static str;
    /// `RIHS01_` and the SHA-256 of the type description, as rmw_zenoh puts it in keys.
    const HASH: &'static str;
    /// `Err(what)` if a number is not finite or the fields disagree.
    fn check(&self) -> Result<(), String>;
}

/// The DDS-mangled name of a type, as keys and liveliness tokens carry it:
/// `sensor_msgs/msg/JointState` → `sensor_msgs::msg::dds_::JointState_`.
pub fn dds_name(name: &str) -> String {
    match name.rsplit_once('/') {
        Some((package, ty)) => format!("{}::dds_::{ty}_", package.replace('/', "::")),
        None => format!("{name}_"),
    }
}

#[derive(Debug, Error)]
pub enum CdrError {
    #[error("{len} bytes: shorter than the 4-byte CDR header")]
    NoHeader { len: usize },
    #[error("encapsulation {0:02x}{1:02x}: not plain CDR")]
    Encapsulation(u8, u8),
    #[error("not a {ty}: {source}")]
    Decode {
        ty: &'static str,
        #[source]
        source: cdr::Error,
    },
    #[error("{ty}: {why}")]
    Invalid { ty: &'static str, why: String },
}

/// The CDR bytes of `msg`, little-endian, with the encapsulation header.
pub fn encode<M: RosMessage>(msg: &M) -> Vec<u8> {
    cdr::serialize::<_, _, cdr::CdrLe>(msg, cdr::Infinite)
        .expect("CDR of a message of owned fields cannot fail")
}

/// Decode and check one message: plain CDR in either byte order, every number finite.
pub fn decode<M: RosMessage>(bytes: &[u8]) -> Result<M, CdrError> {
    let [a, b, ..] = *bytes else {
        return Err(CdrError::NoHeader { len: bytes.len() });
    };
    // 00 00 CDR_BE, 00 01 CDR_LE; the parameter-list and XCDR2 forms are not what rmw_zenoh sends.
    if bytes.len() < 4 || a != 0 || b > 1 {
        return Err(if bytes.len() < 4 {
            CdrError::NoHeader { len: bytes.len() }
        } else {
            CdrError::Encapsulation(a, b)
        });
    }
    let msg: M = cdr::deserialize(bytes).map_err(|source| CdrError::Decode {
        ty: M::NAME,
        source,
    })?;
    msg.check()
        .map_err(|why| CdrError::Invalid { ty: M::NAME, why })?;
    Ok(msg)
}

fn finite(field: &str, v: &[f64]) -> Result<(), String> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(format!("{field} is not finite ({x})")),
        None => Ok(()),
    }
}

/// `builtin_interfaces/msg/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// Seconds (the cell's clock: since the UNIX epoch on wall time, as ROS time is) to a stamp.
    pub fn from_secs(t: f64) -> Self {
        if !t.is_finite() {
            return Self::default();
        }
        let mut sec = t.floor();
        let mut nanosec = ((t - sec) * 1e9).round();
        if nanosec >= 1e9 {
            sec += 1.0;
            nanosec -= 1e9;
        }
        Self {
            sec: sec.clamp(i32::MIN as f64, i32::MAX as f64) as i32,
            nanosec: nanosec as u32,
        }
    }

    pub fn as_secs(self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }
}

/// `std_msgs/msg/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `sensor_msgs/msg/JointState`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

impl RosMessage for JointState {
    const NAME: &'static str = "sensor_msgs/msg/JointState";
    const HASH: &'static str =
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e";
    fn check(&self) -> Result<(), String> {
        finite("position", &self.position)?;
        finite("velocity", &self.velocity)?;
        finite("effort", &self.effort)?;
        let n = self.name.len();
        for (field, len) in [
            ("position", self.position.len()),
            ("velocity", self.velocity.len()),
            ("effort", self.effort.len()),
        ] {
            // Empty is allowed for any of the three (the message's own convention).
            if len != 0 && len != n {
                return Err(format!("{len} {field} entries for {n} names"));
            }
        }
        Ok(())
    }
}

/// `geometry_msgs/msg/Point`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// `geometry_msgs/msg/PointStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointStamped {
    pub header: Header,
    pub point: Point,
}

impl RosMessage for PointStamped {
    const NAME: &'static str = "geometry_msgs/msg/PointStamped";
    const HASH: &'static str =
        "RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897";
    fn check(&self) -> Result<(), String> {
        let p = self.point;
        finite("point", &[p.x, p.y, p.z])
    }
}

/// `geometry_msgs/msg/Quaternion`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

/// `geometry_msgs/msg/Pose`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// `geometry_msgs/msg/PoseStamped`: a body tracker's hand, of which the bridge takes the position.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseStamped {
    pub header: Header,
    pub pose: Pose,
}

impl RosMessage for PoseStamped {
    const NAME: &'static str = "geometry_msgs/msg/PoseStamped";
    const HASH: &'static str =
        "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8";
    fn check(&self) -> Result<(), String> {
        let (p, q) = (self.pose.position, self.pose.orientation);
        finite("pose", &[p.x, p.y, p.z, q.x, q.y, q.z, q.w])
    }
}

/// `std_msgs/msg/String`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StringMsg {
    pub data: String,
}

impl RosMessage for StringMsg {
    const NAME: &'static str = "std_msgs/msg/String";
    const HASH: &'static str =
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18";
    fn check(&self) -> Result<(), String> {
        Ok(())
    }
}

/// `std_msgs/msg/MultiArrayDimension`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    pub label: String,
    pub size: u32,
    pub stride: u32,
}

/// `std_msgs/msg/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    pub dim: Vec<MultiArrayDimension>,
    pub data_offset: u32,
}

/// `std_msgs/msg/Float64MultiArray`: what a ros2_control `forward_command_controller` takes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    pub layout: MultiArrayLayout,
    pub data: Vec<f64>,
}

impl RosMessage for Float64MultiArray {
    const NAME: &'static str = "std_msgs/msg/Float64MultiArray";
    const HASH: &'static str =
        "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f";
    fn check(&self) -> Result<(), String> {
        finite("data", &self.data)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_mangle_as_dds_does() {
        assert_eq!(
            dds_name(JointState::NAME),
            "sensor_msgs::msg::dds_::JointState_"
        );
        assert_eq!(dds_name(StringMsg::NAME), "std_msgs::msg::dds_::String_");
    }

    #[test]
    fn a_string_is_laid_out_as_cdr_says() {
        // Header, then u32 length counting the NUL, the bytes, the NUL.
        let bytes = encode(&StringMsg { data: "hi".into() });
        assert_eq!(bytes, [0, 1, 0, 0, 3, 0, 0, 0, b'h', b'i', 0]);
        assert_eq!(decode::<StringMsg>(&bytes).unwrap().data, "hi");
    }

    #[test]
    fn doubles_align_to_eight_from_the_end_of_the_header() {
        let m = PointStamped {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "w".into(),
            },
            point: Point {
                x: 1.0,
                y: 2.0,
                z: 3.0,
            },
        };
        let bytes = encode(&m);
        // 4 header + 8 stamp + 4 length + 2 ("w\0") = 18 → pad to 16 + 8 = 24 past the header.
        assert_eq!(bytes.len(), 4 + 16 + 24);
        assert_eq!(&bytes[20..28], &1.0f64.to_le_bytes());
        assert_eq!(decode::<PointStamped>(&bytes).unwrap(), m);
    }

    #[test]
    fn bad_bytes_are_errors_not_panics() {
        let good = encode(&JointState {
            name: vec!["j1".into()],
            position: vec![0.5],
            ..Default::default()
        });
        for n in 0..good.len() {
            assert!(decode::<JointState>(&good[..n]).is_err(), "{n} bytes");
        }
        let nan = encode(&JointState {
            name: vec!["j1".into()],
            position: vec![f64::NAN],
            ..Default::default()
        });
        assert!(matches!(
            decode::<JointState>(&nan),
            Err(CdrError::Invalid { .. })
        ));
        let mismatched = encode(&JointState {
            name: vec!["j1".into(), "j2".into()],
            position: vec![0.5],
            ..Default::default()
        });
        assert!(decode::<JointState>(&mismatched).is_err());
        let mut xcdr2 = good.clone();
        xcdr2[1] = 7;
        assert!(matches!(
            decode::<JointState>(&xcdr2),
            Err(CdrError::Encapsulation(0, 7))
        ));
    }

    #[test]
    fn stamps_round_trip_to_the_nanosecond() {
        let t = Time::from_secs(1_765_000_000.123_456_7);
        assert_eq!(t.sec, 1_765_000_000);
        assert!((i64::from(t.nanosec) - 123_456_700).abs() < 1000);
        assert_eq!(Time::from_secs(2.999_999_999_8).nanosec, 0);
        assert_eq!(Time::from_secs(2.999_999_999_8).sec, 3);
    }
}
