//! `convert --profile ros2`: a rosbag2 file that `rosbags` (a ROS 2 client library) opens,
//! every channel a ROS 2 type (the plot channels for Rerun too), with the values of the protobuf
//! profile's conversion.
use armcomfort_e2e::*;
use std::process::Command;

#[test]
fn the_ros2_profile_opens_in_rosbags_with_the_protobuf_profiles_values() {
    let python = std::env::var("ARMCOMFORT_PYTHON").unwrap_or_else(|_| "python3".into());
    if !tool_available(
        "rosbags (python)",
        Command::new(&python).args(["-c", "import rosbags"]),
        "pip install rosbags",
    ) {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let bin = env!("CARGO_BIN_EXE_armcomfort");
    let (pb, r2) = (dir.path().join("pb.mcap"), dir.path().join("r2.mcap"));
    for (out, extra) in [(&pb, &[][..]), (&r2, &["--profile", "ros2"][..])] {
        let r = convert_with(bin, &sample("box_transfer.mcap"), out, extra);
        assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    }
    let bytes = std::fs::read(&r2).unwrap();
    match mcap::read::LinearReader::new(&bytes).unwrap().next() {
        Some(Ok(mcap::records::Record::Header(h))) => assert_eq!(h.profile, "ros2"),
        other => panic!("the file starts with {other:?}"),
    }
    let o = Command::new(&python)
        .arg(repo().join("tests/python/read_ros2.py"))
        .arg(&r2)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let topics = v["topics"].as_object().unwrap();
    for (topic, ty) in [
        ("/arm/joint_angles", "armcomfort_msgs/msg/JointAngles"),
        ("/arm/joint_torques", "armcomfort_msgs/msg/JointTorques"),
        ("/arm/comfort", "armcomfort_msgs/msg/Comfort"),
        ("/arm/landmarks", "armcomfort_msgs/msg/Landmarks"),
        ("/joint_states", "sensor_msgs/msg/JointState"),
        ("/tf", "tf2_msgs/msg/TFMessage"),
        ("/tf_static", "tf2_msgs/msg/TFMessage"),
        ("/robot_description", "std_msgs/msg/String"),
        ("/arm/plot/capacity", "sensor_msgs/msg/JointState"),
        ("/arm/plot/comfort", "sensor_msgs/msg/JointState"),
        ("/arm/plot/discomfort", "sensor_msgs/msg/JointState"),
    ] {
        assert_eq!(topics[topic]["msgtype"], ty, "{topic}");
    }
    let p = read_mcap(&pb);
    let angles = p.channels["/arm/joint_angles"].decoded();
    let torques = p.channels["/arm/joint_torques"].decoded();
    let comfort = p.channels["/arm/comfort"].decoded();
    let msgs = &v["messages"];
    assert_eq!(
        msgs["/arm/joint_angles"].as_array().unwrap().len(),
        angles.len()
    );
    assert_eq!(
        msgs["/joint_states"].as_array().unwrap().len(),
        angles.len()
    );
    let num = |x: &serde_json::Value| x.as_f64().unwrap();
    let a_time = |k: usize| p.channels["/arm/joint_angles"].messages[k].log_time;
    for topic in [
        "/arm/plot/capacity",
        "/arm/plot/comfort",
        "/arm/plot/discomfort",
    ] {
        assert_eq!(
            msgs[topic].as_array().unwrap().len(),
            angles.len(),
            "{topic}"
        );
    }
    let mut worst = 0.0_f64;
    for k in 0..angles.len() {
        let a = &msgs["/arm/joint_angles"][k];
        assert_eq!(
            a["log_time"],
            p.channels["/arm/joint_angles"].messages[k].log_time
        );
        let a = &a["msg"];
        let t = &msgs["/arm/joint_torques"][k]["msg"];
        let c = &msgs["/arm/comfort"][k]["msg"];
        let js = &msgs["/joint_states"][k]["msg"];
        let (q, tau, tau_max, cl, dcl) = (
            joints(&angles[k], "angle"),
            joints(&torques[k], "torque"),
            joints(&torques[k], "max_torque"),
            joints(&comfort[k], "comfort"),
            joints(&comfort[k], "discomfort"),
        );
        // The plot channels: one array filled (the others empty), one entry per joint in the
        // order of /arm/joint_angles, and dcl* last on the discomfort plot.
        let names = a["name"].as_array().unwrap();
        let plot = |topic: &str, filled: &str| {
            let m = &msgs[topic][k];
            assert_eq!(m["log_time"], a_time(k), "{topic}");
            let m = &m["msg"];
            for array in ["position", "velocity", "effort"] {
                if array != filled {
                    assert_eq!(m[array].as_array().unwrap().len(), 0, "{topic}.{array}");
                }
            }
            m.clone()
        };
        let capacity = plot("/arm/plot/capacity", "effort");
        let comfort_plot = plot("/arm/plot/comfort", "position");
        let discomfort_plot = plot("/arm/plot/discomfort", "position");
        assert_eq!(capacity["name"].as_array().unwrap(), names);
        assert_eq!(comfort_plot["name"].as_array().unwrap(), names);
        let dnames = discomfort_plot["name"].as_array().unwrap();
        assert_eq!(&dnames[..names.len()], names.as_slice());
        assert_eq!(dnames[names.len()], "dcl_star");
        assert_eq!(dnames.len(), names.len() + 1);
        let dcl_star = f64_of(&field(&comfort[k], "arm_discomfort"));
        worst = worst.max((num(&discomfort_plot["position"][names.len()]) - dcl_star).abs());
        for (i, name) in names.iter().enumerate() {
            let name = name.as_str().unwrap();
            for (got, want) in [
                (num(&capacity["effort"][i]), tau_max[name]),
                (num(&comfort_plot["position"][i]), cl[name]),
                (num(&discomfort_plot["position"][i]), dcl[name]),
            ] {
                worst = worst.max((got - want).abs());
            }
        }
        for (i, name) in a["name"].as_array().unwrap().iter().enumerate() {
            let name = name.as_str().unwrap();
            // /joint_states starts with the three thorax joints.
            for (got, want) in [
                (num(&a["angle"][i]), q[name]),
                (num(&js["position"][3 + i]), q[name]),
                (num(&t["torque"][i]), tau[name]),
                (num(&js["effort"][3 + i]), tau[name]),
                (num(&t["max_torque"][i]), tau_max[name]),
                (num(&c["comfort"][i]), cl[name]),
            ] {
                worst = worst.max((got - want).abs());
            }
        }
    }
    // Equal but for the last digit serde_json's float parsing may round.
    assert!(worst < 1e-12, "largest difference {worst}");
}
