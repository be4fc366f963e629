//! A static calibration trial (`Solver::calibrate_static`) against markers made from known
//! postures, with a hand marker off the model's hand point and a hand cluster at an angle.
use armcomfort_solver::kinematics::{Data, forward_kinematics, hand_rotation, landmark_position};
use armcomfort_solver::{FrameInput, MAX_DOF, Model, Settings, SolveError, Solver, Track};
use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

/// Where the markers sit: the hand marker 18 mm dorsal and 9 mm radial of the model's hand
/// point, and the cluster's frame turned by 25 deg about a skew axis from the hand's.
struct Markers {
    hand_offset: Vector3<f64>,
    cluster: Matrix3<f64>,
}

fn markers() -> Markers {
    Markers {
        hand_offset: Vector3::new(0.009, -0.018, 0.0),
        cluster: *Rotation3::from_axis_angle(
            &Unit::new_normalize(Vector3::new(0.3, 1.0, 0.5)),
            25f64.to_radians(),
        )
        .matrix(),
    }
}

/// The frame the markers at posture `q` give.
fn frame(m: &Model, mk: &Markers, time: f64, q: &[f64; MAX_DOF]) -> FrameInput {
    let mut d = Data::new(m);
    forward_kinematics(m, &mut d, &q[..m.dof()]);
    let r = hand_rotation(m, &d);
    let hand = landmark_position(m, &d, m.hand) + r * mk.hand_offset;
    let mut f = FrameInput::hand(time, hand);
    for l in 0..m.landmarks.len() {
        if l != m.hand {
            f.landmarks[l] = Some(landmark_position(m, &d, l));
        }
    }
    f.landmarks[m.hand] = Some(hand);
    // The epicondyle and styloid lines, as markers on them measure them.
    for (k, a) in m.axes.iter().enumerate() {
        let rot = a.joint.map_or_else(Matrix3::identity, |j| d.rot[j]);
        f.axes[k] = Some(rot * a.vector);
    }
    f.hand_orientation = Some(r * mk.cluster);
    f
}

/// A second of arm motion at 100 Hz with the wrist flexed, deviated and moving throughout.
fn motion(k: usize) -> [f64; MAX_DOF] {
    let s = k as f64 / 100.0;
    let w = (std::f64::consts::PI * s).sin();
    [
        0.5 + 0.4 * w,
        0.2,
        0.3 - 0.2 * w,
        1.2 - 0.3 * w,
        0.4 + 0.5 * w,
        0.35 - 0.25 * w,
        0.15 + 0.1 * w,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ]
}

const WRIST: [usize; 2] = [5, 6];

/// The largest error (deg) of the solved wrist flexion and deviation over the motion.
fn wrist_error(solver: &mut Solver, m: &Model, mk: &Markers) -> f64 {
    joint_error(solver, m, mk, &WRIST)
}

/// The largest error (deg) of the solved `joints` over the motion.
fn joint_error(solver: &mut Solver, m: &Model, mk: &Markers, joints: &[usize]) -> f64 {
    let inputs: Vec<FrameInput> = (0..=100)
        .map(|k| frame(m, mk, k as f64 / 100.0, &motion(k)))
        .collect();
    let out = solver.solve_all(&inputs).unwrap();
    let mut worst: f64 = 0.0;
    for (k, s) in out.iter().enumerate() {
        for &j in joints {
            worst = worst.max((s.q[j] - motion(k)[j]).abs().to_degrees());
        }
    }
    worst
}

/// `Track::All` with the hand's axial rotation at the wrist pulled toward neutral
/// (`TrackWeights::wrist_twist`, the value the corpus study in docs/src/guide/tracking.md chose).
fn settings() -> Settings {
    let mut s = Settings {
        track: Track::All,
        ..Settings::default()
    };
    s.weights.wrist_twist = 0.03;
    s
}

#[test]
fn a_static_trial_makes_the_wrist_read_its_true_angles_through_offset_markers() {
    let m = Model::default_right_arm().unwrap();
    let mk = markers();
    // The calibration pose: arm forward, elbow bent, forearm half pronated, wrist neutral.
    let stat = [1.0, 0.15, 0.2, 0.6, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let mut with_static = Solver::new(m.clone(), settings());
    let fit = with_static
        .calibrate_static(&frame(&m, &mk, 0.0, &stat))
        .unwrap();
    assert!(fit.hand_frame);
    assert!(fit.rms < 0.02, "static fit {} m", fit.rms);
    let calibrated = wrist_error(&mut with_static, &m, &mk);
    // The recording's first frame, wrist flexed 20 deg and deviated 9: without a static trial
    // the offsets are taken there, so that wrist reads as neutral-ish and every later angle
    // carries the difference.
    let mut first_frame = Solver::new(m.clone(), settings());
    let uncalibrated = wrist_error(&mut first_frame, &m, &mk);
    assert!(
        calibrated < 0.5,
        "with the static trial the wrist is off by {calibrated:.2} deg"
    );
    assert!(
        uncalibrated > 4.0 * calibrated.max(0.5),
        "without it {uncalibrated:.2} deg, with it {calibrated:.2} deg"
    );
}

#[test]
fn a_static_hand_marker_further_out_keeps_its_direction_at_the_recordings_hand_length() {
    let m = Model::default_right_arm().unwrap();
    let mk = markers();
    let stat = [1.0, 0.15, 0.2, 0.6, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    // The static's hand marker 15 mm further from the wrist, along its own direction, than the
    // recording's frames put it (the UE_ADL corpus's statics differ by up to 17 mm): only the
    // direction is the static's to give.
    let mut pose = frame(&m, &mk, 0.0, &stat);
    let w = m.landmark("wrist").unwrap();
    let (wrist, hand) = (pose.landmarks[w].unwrap(), pose.hand.unwrap());
    let moved = wrist + (hand - wrist) * (1.0 + 0.015 / (hand - wrist).norm());
    pose.hand = Some(moved);
    pose.landmarks[m.hand] = Some(moved);
    let mut s = Solver::new(m.clone(), settings());
    s.calibrate_static(&pose).unwrap();
    let local = s.calibrated_points()[m.hand];
    let length = m.landmarks[m.hand].point.norm();
    assert!(
        (local.norm() - length).abs() < 1e-9,
        "{} against {length}",
        local.norm()
    );
    // The model a URDF is written from carries those points as they are.
    let calibrated = s.calibrated_model();
    assert_eq!(calibrated.landmarks[m.hand].point, local);
    assert!((local - m.landmarks[m.hand].point).norm() > 1e-3);
    for (l, p) in calibrated.landmarks.iter().zip(s.calibrated_points()) {
        assert_eq!(l.point, *p, "{}", l.name);
    }
    let err = wrist_error(&mut s, &m, &mk);
    assert!(err < 0.7, "wrist off by {err:.2} deg");
}

#[test]
fn without_the_wrist_twist_task_a_pronation_splits_onto_the_hands_axial_rotation() {
    let m = Model::default_right_arm().unwrap();
    let mk = markers();
    let stat = [1.0, 0.15, 0.2, 0.6, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let mut errors = Vec::new();
    for twist in [0.0, 0.03] {
        let mut st = settings();
        st.weights.wrist_twist = twist;
        // The twist task alone: `continuity` lags this quick turn (`tests/continuity.rs`).
        st.weights.continuity = 0.0;
        let mut s = Solver::new(m.clone(), st);
        s.calibrate_static(&frame(&m, &mk, 0.0, &stat)).unwrap();
        // Pronation (4) and the hand's axial rotation (7): parallel axes while the wrist is
        // near neutral, so the damped step shares a turn of the hand between them.
        errors.push(joint_error(&mut s, &m, &mk, &[4, 7]));
    }
    assert!(errors[0] > 3.0, "without the task: {:.2} deg", errors[0]);
    assert!(errors[1] < 0.5, "with it: {:.2} deg", errors[1]);
}

#[test]
fn a_static_calibration_after_the_first_frame_is_refused() {
    let m = Model::default_right_arm().unwrap();
    let mk = markers();
    let mut s = Solver::new(m.clone(), settings());
    s.push(&frame(&m, &mk, 0.0, &motion(0))).unwrap();
    let err = s.calibrate_static(&frame(&m, &mk, 0.0, &motion(0)));
    assert!(matches!(err, Err(SolveError::CalibrationAfterStart { .. })));
}

#[test]
fn a_static_pose_without_a_hand_is_refused() {
    let m = Model::default_right_arm().unwrap();
    let mut f = frame(&m, &markers(), 0.0, &motion(0));
    f.hand = None;
    let mut s = Solver::new(m, settings());
    assert!(matches!(
        s.calibrate_static(&f),
        Err(SolveError::StaticPoseIncomplete { .. })
    ));
}
