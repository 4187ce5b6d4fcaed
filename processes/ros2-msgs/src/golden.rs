//! The CDR bytes of each message against those Cyclone DDS's own serializer produced for the
//! same values (`golden/*.cdr`, written by `golden/make_golden.py`), both ways: encoding ours
//! gives theirs, and decoding theirs gives ours.

use super::*;

fn golden(name: &str) -> Vec<u8> {
    let path = format!("{}/golden/{name}.cdr", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// Ours encodes to Cyclone's bytes, and Cyclone's bytes decode to ours.
fn check<T>(name: &str, msg: &T)
where
    T: Serialize + DeserializeOwned + PartialEq + std::fmt::Debug,
{
    let theirs = golden(name);
    let ours = encode(msg).unwrap();
    assert_eq!(
        ours, theirs,
        "{name}: ours (left) against Cyclone DDS's (right)"
    );
    let back: T = decode(&theirs).unwrap();
    assert_eq!(&back, msg, "{name}");
}

fn cov() -> [f64; 36] {
    std::array::from_fn(|i| 0.5 * i as f64 - 3.25)
}

fn header(sec: i32, nanosec: u32, frame: &str) -> Header {
    Header {
        stamp: Time { sec, nanosec },
        frame_id: frame.into(),
    }
}

fn pose() -> Pose {
    Pose {
        position: Point {
            x: 1.5,
            y: -2.25,
            z: 0.125,
        },
        orientation: Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.6,
            w: 0.8,
        },
    }
}

fn twist() -> Twist {
    Twist {
        linear: Vector3 {
            x: 0.3,
            y: -0.01,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: -1.25,
        },
    }
}

#[test]
fn time_and_header_are_cyclone_s_bytes() {
    check(
        "time",
        &Time {
            sec: -7,
            nanosec: 999_999_999,
        },
    );
    check("header", &header(3, 4, "map"));
}

#[test]
fn poses_are_cyclone_s_bytes() {
    check(
        "pose_stamped",
        &PoseStamped {
            header: header(1_766_545_200, 123_456_789, "odom"),
            pose: pose(),
        },
    );
    check(
        "pose_with_covariance_stamped",
        &PoseWithCovarianceStamped {
            header: header(1_766_545_200, 5, "map"),
            pose: PoseWithCovariance {
                pose: pose(),
                covariance: cov(),
            },
        },
    );
}

#[test]
fn twists_are_cyclone_s_bytes() {
    check("twist", &twist());
    check(
        "twist_stamped",
        &TwistStamped {
            header: header(9, 10, "base_link"),
            twist: twist(),
        },
    );
}

#[test]
fn odometry_is_cyclone_s_bytes() {
    let mut reversed = cov();
    reversed.reverse();
    check(
        "odometry",
        &Odometry {
            header: header(1_766_545_200, 123_456_789, "odom"),
            child_frame_id: "base_link".into(),
            pose: PoseWithCovariance {
                pose: pose(),
                covariance: cov(),
            },
            twist: TwistWithCovariance {
                twist: twist(),
                covariance: reversed,
            },
        },
    );
}

#[test]
fn tf_messages_are_cyclone_s_bytes() {
    check(
        "tf_message",
        &TfMessage {
            transforms: vec![
                TransformStamped {
                    header: header(11, 12, "map"),
                    child_frame_id: "odom".into(),
                    transform: Transform {
                        translation: Vector3 {
                            x: 0.5,
                            y: 0.25,
                            z: 0.0,
                        },
                        rotation: Quaternion {
                            x: 0.0,
                            y: 0.0,
                            z: -0.6,
                            w: 0.8,
                        },
                    },
                },
                TransformStamped {
                    header: header(13, 14, "odom"),
                    child_frame_id: "base_link".into(),
                    transform: Transform {
                        translation: Vector3 {
                            x: -1.0,
                            y: 2.0,
                            z: 0.0,
                        },
                        rotation: Quaternion::default(),
                    },
                },
            ],
        },
    );
    check("tf_message_empty", &TfMessage::default());
}
