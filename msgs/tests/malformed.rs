//! Bytes from the network never panic the decoder: random bytes, truncated
//! messages and absurd sequence lengths give an error (or a value), nothing else.

use acro_msgs::{builtin_interfaces::Time, codec, registry, sensor_msgs::JointState, std_msgs::Header};
use proptest::prelude::*;

fn sample_joint_state() -> Vec<u8> {
    codec::encode(&JointState {
        header: Header::new(Time { sec: 12, nanosec: 5 }, "base"),
        name: vec!["LF_HAA".into(), "LF_HFE".into()],
        position: vec![0.0, 0.4],
        velocity: vec![0.1, -0.2],
        effort: vec![],
    })
    .unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..256)) {
        for def in registry::all() {
            let _ = registry::decode_to_value(&def.ros_name(), &bytes);
        }
    }

    #[test]
    fn header_then_random_body_never_panics(body in proptest::collection::vec(any::<u8>(), 0..512)) {
        let mut bytes = codec::CDR_LE_HEADER.to_vec();
        bytes.extend(body);
        for def in registry::all() {
            let _ = registry::decode_to_value(&def.ros_name(), &bytes);
        }
    }

    #[test]
    fn flipped_bytes_never_panic(index in 4usize..60, value in any::<u8>()) {
        let mut bytes = sample_joint_state();
        let i = index % bytes.len();
        bytes[i] = value;
        let _ = codec::decode::<JointState>(&bytes);
    }
}

#[test]
fn every_truncation_is_an_error() {
    let bytes = sample_joint_state();
    assert_eq!(codec::decode::<JointState>(&bytes).unwrap().position, vec![0.0, 0.4]);
    for len in 0..bytes.len() - 3 {
        assert!(codec::decode::<JointState>(&bytes[..len]).is_err(), "{len} of {} bytes decoded", bytes.len());
    }
}

#[test]
fn huge_sequence_length_is_an_error_not_an_allocation() {
    // A JointState whose name sequence claims 4 billion entries.
    let mut bytes = codec::CDR_LE_HEADER.to_vec();
    bytes.extend(0i32.to_le_bytes());
    bytes.extend(0u32.to_le_bytes());
    bytes.extend(1u32.to_le_bytes());
    bytes.extend([0, 0, 0, 0]);
    bytes.extend(u32::MAX.to_le_bytes());
    let err = codec::decode::<JointState>(&bytes).unwrap_err();
    assert!(matches!(err, codec::CodecError::Cdr(_)), "{err}");
}

#[test]
fn wrong_encapsulation_is_named() {
    let mut bytes = sample_joint_state();
    bytes[1] = 0x07;
    let err = codec::decode::<JointState>(&bytes).unwrap_err().to_string();
    assert!(err.contains("0x07"), "{err}");
    let err = codec::decode::<JointState>(&bytes[..2]).unwrap_err().to_string();
    assert!(err.contains("shorter than"), "{err}");
}

#[test]
fn trailing_garbage_is_refused() {
    let mut bytes = sample_joint_state();
    bytes.extend([1, 2, 3, 4, 5, 6, 7, 8]);
    assert!(matches!(codec::decode::<JointState>(&bytes), Err(codec::CodecError::TrailingBytes(_))));
}
