//! A converted file's ros2-profile messages read back as their protobuf twins: the same frame
//! written by the writer in both profiles reads back as equal messages.

use armcomfort_reader::MessageReader;
use armcomfort_reader::mcap_input::InputMessage;
use armcomfort_reader::ros2::{FromRos2, Schema, Value, cdr};
use armcomfort_schemas::{Comfort, JointAngles, JointTorques, MarkerFrame};
use armcomfort_writer::{ArmFrame, OutputWriter, Profile, WriteOptions};
use prost::Message as _;
use std::collections::BTreeMap;
use std::path::Path;

/// Each message of `path` by topic: (schema name, schema text, encoding, payload).
fn messages(path: &Path) -> BTreeMap<String, (String, Vec<u8>, String, Vec<u8>)> {
    let mut r = MessageReader::open(path).unwrap();
    let mut m = InputMessage::default();
    let mut out = BTreeMap::new();
    while r.read_into(&mut m).unwrap() {
        let c = &m.channel;
        out.insert(
            c.topic.clone(),
            (
                c.schema_name.clone(),
                c.schema_data.to_vec(),
                c.message_encoding.clone(),
                m.data.clone(),
            ),
        );
    }
    out
}

fn written(dir: &Path, profile: Profile) -> BTreeMap<String, (String, Vec<u8>, String, Vec<u8>)> {
    let path = dir.join(format!("{profile:?}.mcap"));
    let opts = WriteOptions {
        profile,
        ..WriteOptions::default()
    };
    let mut w = OutputWriter::create(&path, &[], &opts).unwrap();
    let joints: Vec<String> = ["shoulder_flexion", "elbow_flexion"]
        .map(String::from)
        .to_vec();
    let landmarks: Vec<String> = ["elbow", "wrist"].map(String::from).to_vec();
    w.write_arm_frame(&ArmFrame {
        log_time_ns: 7_250_000_001,
        joint_names: &joints,
        q: &[0.5, -1.25],
        qd: &[0.125, 2.0],
        qdd: &[-3.5, 0.0625],
        tau: &[4.5, -1.75],
        tau_max: &[60.0, 40.5],
        comfort: &[0.875, 0.25],
        arm_discomfort: 0.75,
        limiting_joint: 1,
        flags: 4 | 32,
        landmark_names: &landmarks,
        landmarks: &[[0.1, 0.2, 0.3], [-0.4, 0.5, 1.5]],
        frame_id: "lab",
    })
    .unwrap();
    w.register_measured_landmarks_of(None).unwrap();
    w.write_measured_landmarks_of(
        None,
        7_250_000_001,
        "lab",
        &landmarks,
        &[Some([0.25, -0.5, 1.5]), None],
    )
    .unwrap();
    w.finish().unwrap();
    messages(&path)
}

fn twin<M: FromRos2>(ros2: &(String, Vec<u8>, String, Vec<u8>)) -> M {
    let (name, text, encoding, data) = ros2;
    assert_eq!((name.as_str(), encoding.as_str()), (M::ROS2_TYPE, "cdr"));
    let schema = Schema::parse(name, std::str::from_utf8(text).unwrap()).unwrap();
    M::from_ros2(&cdr::decode(&schema, data).unwrap()).unwrap()
}

#[test]
fn each_ros2_profile_message_reads_back_as_the_protobuf_profiles_message() {
    let dir = tempfile::tempdir().unwrap();
    let pb = written(dir.path(), Profile::Protobuf);
    let ros2 = written(dir.path(), Profile::Ros2);
    let proto = |t: &str| pb[t].3.as_slice();
    assert_eq!(
        twin::<JointAngles>(&ros2["/arm/joint_angles"]),
        JointAngles::decode(proto("/arm/joint_angles")).unwrap()
    );
    assert_eq!(
        twin::<JointTorques>(&ros2["/arm/joint_torques"]),
        JointTorques::decode(proto("/arm/joint_torques")).unwrap()
    );
    let comfort = twin::<Comfort>(&ros2["/arm/comfort"]);
    assert_eq!(comfort, Comfort::decode(proto("/arm/comfort")).unwrap());
    assert_eq!(
        (comfort.limiting_joint.as_str(), comfort.flags),
        ("elbow_flexion", 36)
    );
    for t in ["/arm/landmarks", "/arm/measured_landmarks"] {
        assert_eq!(
            twin::<MarkerFrame>(&ros2[t]),
            MarkerFrame::decode(proto(t)).unwrap(),
            "{t}"
        );
    }
    let measured = twin::<MarkerFrame>(&ros2["/arm/measured_landmarks"]);
    assert_eq!(measured.occluded, [false, true]);
    assert_eq!(measured.positions, [0.25, -0.5, 1.5, 0.0, 0.0, 0.0]);
}

#[test]
fn a_twin_whose_arrays_disagree_with_its_names_is_refused_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let (name, text, _, data) = &written(dir.path(), Profile::Ros2)["/arm/joint_angles"];
    let schema = Schema::parse(name, std::str::from_utf8(text).unwrap()).unwrap();
    let Value::Message(mut fields) = cdr::decode(&schema, data).unwrap() else {
        panic!("not a message");
    };
    for (n, v) in fields.iter_mut() {
        if &**n == "velocity"
            && let Value::Array(a) = v
        {
            a.pop();
        }
    }
    let e = JointAngles::from_ros2(&Value::Message(fields.clone())).unwrap_err();
    assert_eq!(e.to_string(), "field velocity: 1 values for 2 names");
    fields.retain(|(n, _)| &**n != "header");
    let e = JointAngles::from_ros2(&Value::Message(fields)).unwrap_err();
    assert_eq!(e.to_string(), "field header: missing");
}
