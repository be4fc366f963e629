#![allow(clippy::needless_range_loop)]
mod common;
use armcomfort_solver::{Model, ModelError, ModelSpec, StrengthProfile, Subject};

fn build(spec: &ModelSpec) -> Result<Model, ModelError> {
    Model::build(
        spec,
        &Subject::default(),
        &StrengthProfile::default_profile().unwrap(),
    )
}

#[test]
fn the_default_model_round_trips_through_toml_and_json() {
    let spec = ModelSpec::right_arm().unwrap();
    let toml_text = toml::to_string(&spec).unwrap();
    assert_eq!(ModelSpec::from_toml(&toml_text, "arm.toml").unwrap(), spec);
    let json = serde_json::to_string_pretty(&spec).unwrap();
    assert_eq!(ModelSpec::from_json(&json, "arm.json").unwrap(), spec);
    let m = build(&spec).unwrap();
    assert_eq!(m.joint_names()[3], "elbow_flexion");
    assert_eq!(m.dof(), 8);
    assert!((m.joints[3].upper - 150f64.to_radians()).abs() < 1e-12);
}

#[test]
fn model_errors_name_the_offending_field() {
    let base = ModelSpec::right_arm().unwrap();
    type Edit = Box<dyn Fn(&mut ModelSpec)>;
    let cases: Vec<(Edit, &str)> = vec![
        (
            Box::new(|s| s.joints[2].axis = [0.0, 0.0, 2.0]),
            "joints[2] (shoulder_rotation).axis",
        ),
        (
            Box::new(|s| s.joints[3].range_deg = [150.0, 0.0]),
            "joints[3] (elbow_flexion).range_deg",
        ),
        (
            Box::new(|s| {
                s.joints[5].offset =
                    Some(armcomfort_solver::model::OffsetSpec::Segment("shin".into()))
            }),
            "joints[5] (wrist_flexion).offset",
        ),
        (
            Box::new(|s| s.joints[4].name = "shoulder_flexion".into()),
            "joints[4].name",
        ),
        (
            Box::new(|s| s.segments[1].frame = "knee".into()),
            "segments[1] (forearm).frame",
        ),
        (
            Box::new(|s| {
                s.segments[0].inertia = armcomfort_solver::model::InertiaSpec::DeLeva {
                    deleva: "thigh".into(),
                }
            }),
            "segments[0] (upper_arm).inertia.deleva",
        ),
        (
            Box::new(|s| s.landmarks.retain(|l| l.name != "hand")),
            "landmarks",
        ),
        (
            Box::new(|s| s.landmarks[1].frame = "nowhere".into()),
            "landmarks[1] (elbow).frame",
        ),
        (Box::new(|s| s.joints.clear()), "joints"),
        (
            Box::new(|s| s.axes[0].frame = "nowhere".into()),
            "axes[0] (elbow_axis).frame",
        ),
        (
            Box::new(|s| s.axes[1].vector = [2.0, 0.0, 0.0]),
            "axes[1] (wrist_axis).vector",
        ),
        (
            Box::new(|s| s.axes[1].name = "elbow_axis".into()),
            "axes[1] (elbow_axis).name",
        ),
    ];
    for (edit, field) in cases {
        let mut spec = base.clone();
        edit(&mut spec);
        match build(&spec) {
            Err(ModelError::Invalid { field: f, .. }) => assert_eq!(f, field),
            other => panic!("expected an error at {field}, got {other:?}"),
        }
    }
}

#[test]
fn parse_errors_name_the_file_and_the_unknown_field() {
    let text = toml::to_string(&ModelSpec::right_arm().unwrap())
        .unwrap()
        .replace("range_deg", "range_degrees");
    let err = ModelSpec::from_toml(&text, "my_arm.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("my_arm.toml") && err.contains("range_degrees"),
        "{err}"
    );
}

#[test]
fn subject_files_are_validated_by_field() {
    let ok = Subject::from_toml("sex = \"female\"\nmass_kg = 61.0\nheight_m = 1.68\nhand_load_kg = 2.0\n[segment_lengths]\nforearm = 0.25\n", "s.toml").unwrap();
    assert_eq!(ok.segment_lengths["forearm"], 0.25);
    for (text, field) in [
        ("mass_kg = 7500\n", "mass_kg"),
        ("height_m = 175\n", "height_m"),
        ("weight = 70\n", "weight"),
        (
            "[segment_lengths]\nforearm = 25\n",
            "segment_lengths.forearm",
        ),
        ("strength_scale = -1\n", "strength_scale"),
    ] {
        let err = Subject::from_toml(text, "subject.toml")
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("subject.toml") && err.contains(field),
            "{text:?}: {err}"
        );
    }
    let mut s = Subject::default();
    s.segment_lengths.insert("shin".into(), 0.4);
    let err = Model::build(
        &ModelSpec::right_arm().unwrap(),
        &s,
        &StrengthProfile::default_profile().unwrap(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("segment_lengths.shin"), "{err}");
}
