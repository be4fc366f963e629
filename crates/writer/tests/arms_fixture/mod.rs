//! Deterministic arm frames for the one- and two-arm output tests: a right and a left model,
//! angles inside their ranges, landmarks from the solver's FK at a known shoulder and base.
#![allow(dead_code)]

use armcomfort_solver::kinematics::{forward_kinematics, landmark_position};
use armcomfort_solver::{Data, Model, ModelSpec, StrengthProfile, Subject};
use armcomfort_writer::ArmFrame;
use armcomfort_writer::viz::VizFrame;
use nalgebra::{Matrix3, Rotation3, Vector3};

pub const LAB: &str = "lab";
pub const T0: u64 = 1_700_000_000_123_456_789;
pub const DT: u64 = 10_000_000;
pub const FRAMES: usize = 6;
pub const LANDMARKS: [&str; 4] = ["shoulder", "elbow", "wrist", "hand"];

pub fn right() -> Model {
    Model::default_right_arm().unwrap()
}

pub fn left() -> Model {
    Model::build(
        &ModelSpec::left_arm().unwrap(),
        &Subject::default(),
        &StrengthProfile::default_profile().unwrap(),
    )
    .unwrap()
}

pub fn rot(axis: Vector3<f64>, angle: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle).into_inner()
}

/// Owned data behind one arm's `ArmFrame` and `VizFrame`.
pub struct Frame {
    pub t: u64,
    pub joint_names: Vec<String>,
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    pub qdd: Vec<f64>,
    pub tau: Vec<f64>,
    pub tau_max: Vec<f64>,
    pub comfort: Vec<f64>,
    pub limiting_joint: usize,
    pub arm_discomfort: f64,
    pub shoulder: [f64; 3],
    pub base: Matrix3<f64>,
    pub up: [f64; 3],
    pub landmark_names: Vec<String>,
    pub landmarks: Vec<[f64; 3]>,
    pub predicted: [Option<[f64; 3]>; 4],
    pub measured: [Option<[f64; 3]>; 4],
    pub marker_names: Vec<String>,
    pub markers: Vec<Option<[f64; 3]>>,
    pub errors: Vec<Option<f64>>,
    pub tracked: Vec<bool>,
}

/// Frame `k` of an arm: `seed` varies the angles between arms, `shoulder` and `base` place it.
pub fn frame(model: &Model, k: usize, seed: f64, shoulder: [f64; 3], base: Matrix3<f64>) -> Frame {
    let x = k as f64;
    let n = model.dof();
    let q: Vec<f64> = model
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let s = 0.5 + 0.45 * (0.7 * x + 1.3 * i as f64 + seed).sin();
            j.lower + (j.upper - j.lower) * s
        })
        .collect();
    let mut data = Data::new(model);
    forward_kinematics(model, &mut data, &q);
    let s = Vector3::from(shoulder);
    let predicted = LANDMARKS.map(|name| {
        let l = model.landmark(name).unwrap();
        Some((s + base * landmark_position(model, &data, l)).into())
    });
    let mut measured =
        predicted.map(|p: Option<[f64; 3]>| p.map(|p| [p[0] + 0.01, p[1], p[2] - 0.02]));
    if k % 3 == 2 {
        measured[2] = None;
    }
    let comfort: Vec<f64> = (0..n)
        .map(|i| 1.0 - 0.12 * x - 0.03 * i as f64 - 0.1 * seed)
        .collect();
    let limiting_joint = if k == 1 { 99 } else { (3 * k) % n };
    let marker_names: Vec<String> = (0..5).map(|i| format!("M{i}")).collect();
    let mut markers: Vec<Option<[f64; 3]>> = (0..5)
        .map(|i| {
            Some([
                0.1 * i as f64 + x + seed,
                0.25 - 0.5 * x,
                1.0 + 0.01 * i as f64,
            ])
        })
        .collect();
    markers[1 + k % 3] = None;
    Frame {
        t: T0 + k as u64 * DT,
        joint_names: model.joint_names(),
        qd: (0..n).map(|i| 0.1 * i as f64 - x + seed).collect(),
        qdd: (0..n).map(|i| 2.0 - 0.3 * i as f64 + x).collect(),
        tau: (0..n).map(|i| 3.0 * i as f64 + x - seed).collect(),
        tau_max: (0..n).map(|i| 40.0 + 5.0 * i as f64 + seed).collect(),
        arm_discomfort: 1.0 - comfort.iter().copied().fold(f64::INFINITY, f64::min),
        q,
        comfort,
        limiting_joint,
        shoulder,
        base,
        up: [0.0, 0.0, 1.0],
        landmark_names: LANDMARKS.map(String::from).to_vec(),
        landmarks: predicted.iter().map(|p| p.unwrap()).collect(),
        predicted,
        measured,
        marker_names,
        markers,
        errors: vec![Some(0.01 + 0.001 * x), None, Some(0.02), Some(f64::NAN)],
        tracked: vec![true, false, true, k.is_multiple_of(2)],
    }
}

impl Frame {
    pub fn arm(&self) -> ArmFrame<'_> {
        ArmFrame {
            log_time_ns: self.t,
            joint_names: &self.joint_names,
            q: &self.q,
            qd: &self.qd,
            qdd: &self.qdd,
            tau: &self.tau,
            tau_max: &self.tau_max,
            comfort: &self.comfort,
            arm_discomfort: self.arm_discomfort,
            limiting_joint: self.limiting_joint,
            flags: 3,
            landmark_names: &self.landmark_names,
            landmarks: &self.landmarks,
            frame_id: LAB,
        }
    }

    pub fn viz(&self) -> VizFrame<'_> {
        VizFrame {
            log_time_ns: self.t,
            q: &self.q,
            qd: &self.qd,
            qdd: &self.qdd,
            tau: &self.tau,
            comfort: &self.comfort,
            limiting_joint: self.limiting_joint,
            arm_discomfort: self.arm_discomfort,
            shoulder: self.shoulder,
            base_rotation: [0, 1, 2].map(|r| [0, 1, 2].map(|c| self.base[(r, c)])),
            up: self.up,
            predicted: self.predicted,
            measured: self.measured,
            marker_names: &self.marker_names,
            markers: &self.markers,
        }
    }
}

/// The right arm's frames (a tilted base), and the left arm's (the same base, shoulder 0.35 m
/// to the left).
pub fn right_frames() -> Vec<Frame> {
    let base = rot(Vector3::new(0.2, -0.3, 1.0), 0.6);
    (0..FRAMES)
        .map(|k| frame(&right(), k, 0.0, [0.1, -0.2, 1.4], base))
        .collect()
}

pub fn left_frames(base: Matrix3<f64>) -> Vec<Frame> {
    (0..FRAMES)
        .map(|k| frame(&left(), k, 0.8, [0.12, 0.15, 1.41], base))
        .collect()
}
