//! Continuous joint angles under `Track::All`: a wrist marker that comes back after a gap
//! blends in (`RETURN_BLEND_S`) instead of pulling the posture across in one frame, and what
//! `TrackWeights::continuity` costs a steady turn.
use armcomfort_solver::kinematics::{Data, forward_kinematics, hand_rotation, landmark_position};
use armcomfort_solver::{FrameInput, MAX_DOF, Model, Settings, Solver, Track};
use nalgebra::Vector3;

/// Two seconds at 100 Hz of a slow reach.
fn motion(k: usize) -> [f64; MAX_DOF] {
    let w = (std::f64::consts::PI * k as f64 / 200.0).sin();
    let mut q = [0.0; MAX_DOF];
    q[..8].copy_from_slice(&[0.6 + 0.3 * w, 0.2, 0.3, 1.0 - 0.3 * w, 0.3, 0.2, 0.1, 0.0]);
    q
}

/// The markers at frame `k`: the wrist marker 20 mm off the joint centre (a skin marker on
/// the styloids is not the wrist's centre) and missing for frames 60 to 89.
fn frame(m: &Model, k: usize) -> FrameInput {
    let q = motion(k);
    let mut d = Data::new(m);
    forward_kinematics(m, &mut d, &q[..m.dof()]);
    let mut f = FrameInput::hand(k as f64 / 100.0, landmark_position(m, &d, m.hand));
    for l in 0..m.landmarks.len() {
        f.landmarks[l] = Some(landmark_position(m, &d, l));
    }
    let w = m.landmark("wrist").unwrap();
    f.landmarks[w] = (!(60..90).contains(&k))
        .then(|| landmark_position(m, &d, w) + Vector3::new(0.0, 0.02, 0.0));
    f.hand_orientation = Some(hand_rotation(m, &d));
    f
}

#[test]
fn a_wrist_marker_back_from_a_gap_blends_in_without_a_step() {
    let m = Model::default_right_arm().unwrap();
    let mut s = Solver::new(
        m.clone(),
        Settings {
            track: Track::All,
            ..Settings::default()
        },
    );
    let inputs: Vec<FrameInput> = (0..200).map(|k| frame(&m, k)).collect();
    let out = s.solve_all(&inputs).unwrap();
    let step = |k: usize| {
        (0..m.dof())
            .map(|j| (out[k + 1].q[j] - out[k].q[j]).abs().to_degrees())
            .fold(0.0, f64::max)
    };
    // The motion itself moves a joint by at most 0.5 deg a frame; with the blend made instant
    // the return steps by 1.5 deg.
    let at_return = (88..100).map(step).fold(0.0, f64::max);
    let elsewhere = (100..198).map(step).fold(0.0, f64::max);
    assert!(at_return < 1.0, "{at_return:.2} deg at the marker's return");
    assert!(elsewhere < 1.0, "{elsewhere:.2} deg");
}

#[test]
fn the_continuity_task_lags_a_quick_pronation_by_about_two_frames() {
    // Exact markers of pronation turning at up to 90 deg/s (0.5 rad over a second) with the
    // hand's orientation tracked: the pronation is held by that orientation alone (0.02 m/rad),
    // as strongly as the continuity task (0.02) holds it back, so each frame closes about half
    // of the difference: today 2.25 deg behind at 90 deg/s (2.5 frames). Without the task, 0.
    let m = Model::default_right_arm().unwrap();
    let pron = 4;
    let lag = |continuity: f64| {
        let mut st = Settings {
            track: Track::All,
            ..Settings::default()
        };
        st.weights.continuity = continuity;
        let mut s = Solver::new(m.clone(), st);
        let inputs: Vec<FrameInput> = (0..=100)
            .map(|k| {
                let mut q = motion(60);
                q[pron] = 0.4 + 0.5 * (std::f64::consts::PI * k as f64 / 100.0).sin();
                let mut d = Data::new(&m);
                forward_kinematics(&m, &mut d, &q[..m.dof()]);
                let mut f = FrameInput::hand(k as f64 / 100.0, landmark_position(&m, &d, m.hand));
                for l in 0..m.landmarks.len() {
                    f.landmarks[l] = Some(landmark_position(&m, &d, l));
                }
                f.hand_orientation = Some(hand_rotation(&m, &d));
                f
            })
            .collect();
        let out = s.solve_all(&inputs).unwrap();
        // Against the first frame's: without a static trial its pronation is calibrated there
        // (the hand frame's offset takes whatever the points leave free).
        (0..=100)
            .map(|k| {
                let want = 0.5 * (std::f64::consts::PI * k as f64 / 100.0).sin();
                (out[k].q[pron] - out[0].q[pron] - want).abs().to_degrees()
            })
            .fold(0.0, f64::max)
    };
    let (with, without) = (lag(0.02), lag(0.0));
    println!("pronation lag: {with:.2} deg with the task, {without:.2} without");
    assert!(without < 0.3, "{without:.2} deg without the task");
    assert!(with > 1.0 && with < 3.0, "{with:.2} deg with it");
}
