//! One frame step of the comfort IK with full dynamics, and RNEA alone.
//! `cargo bench -p armcomfort-solver`; figures in the crate README.
use armcomfort_solver::kinematics::{Data, forward_kinematics, landmark_position};
use armcomfort_solver::rnea::rnea;
use armcomfort_solver::{FrameInput, MAX_DOF, MAX_LANDMARKS, Model, Objective, Settings, Solver};
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use std::hint::black_box;

fn start(m: &Model) -> ([f64; MAX_DOF], [Option<Vector3<f64>>; MAX_LANDMARKS]) {
    let q = [0.35, 0.25, 0.3, 1.3, 0.4, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let mut d = Data::new(m);
    forward_kinematics(m, &mut d, &q[..m.dof()]);
    let mut l = [None; MAX_LANDMARKS];
    for (i, x) in l.iter_mut().enumerate().take(m.landmarks.len()) {
        *x = Some(landmark_position(m, &d, i));
    }
    (q, l)
}

/// A hand circling 10 cm around its start at 0.5 Hz, sampled at 240 Hz.
fn target(centre: Vector3<f64>, k: u64) -> FrameInput {
    let t = k as f64 / 240.0;
    let w = std::f64::consts::TAU * 0.5 * t;
    FrameInput::hand(
        t,
        centre + Vector3::new(0.1 * (w.cos() - 1.0), 0.05 * w.sin(), 0.1 * w.sin()),
    )
}

fn frame_step(c: &mut Criterion) {
    let m = Model::default_right_arm().expect("default model");
    let (_, lms) = start(&m);
    let centre = lms[m.hand].expect("hand");
    for objective in [Objective::Comfort, Objective::MinTorque, Objective::MinNorm] {
        let mut solver = Solver::new(m.clone(), Settings::for_objective(objective));
        let mut first = target(centre, 0);
        first.landmarks = lms;
        solver.push(&first).expect("first frame");
        let mut k = 1;
        // Warm up past the start-up frames.
        for _ in 0..240 {
            solver.push(&target(centre, k)).expect("frame");
            k += 1;
        }
        c.bench_function(&format!("frame step ({})", objective.as_str()), |b| {
            b.iter(|| {
                let out = solver.push(black_box(&target(centre, k))).expect("frame");
                k += 1;
                black_box(out)
            })
        });
    }
}

/// The comfort objective with the 6-D task: the hand also turns 0.2 rad about the vertical.
fn frame_step_6d(c: &mut Criterion) {
    let m = Model::default_right_arm().expect("default model");
    let (q, lms) = start(&m);
    let centre = lms[m.hand].expect("hand");
    let mut d = Data::new(&m);
    forward_kinematics(&m, &mut d, &q[..m.dof()]);
    let r0 = armcomfort_solver::kinematics::hand_rotation(&m, &d);
    let pose = |k: u64| {
        let mut f = target(centre, k);
        let w = std::f64::consts::TAU * 0.5 * f.time;
        f.hand_orientation = Some(
            nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.2 * w.sin()).into_inner()
                * r0,
        );
        f
    };
    let mut solver = Solver::new(m.clone(), Settings::default());
    let mut first = pose(0);
    first.landmarks = lms;
    solver.push(&first).expect("first frame");
    let mut k = 1;
    for _ in 0..240 {
        solver.push(&pose(k)).expect("frame");
        k += 1;
    }
    c.bench_function("frame step (comfort, 6-D task by priority)", |b| {
        b.iter(|| {
            let out = solver.push(black_box(&pose(k))).expect("frame");
            k += 1;
            black_box(out)
        })
    });
}

/// The default conversion's step with a hand cluster: every landmark tracked (elbow, wrist,
/// hand and the hand's orientation), markers from a rigid arm moving 0.2 rad on every joint
/// at 0.5 Hz, sampled at 100 Hz (the box recording's rate).
fn frame_step_tracking(c: &mut Criterion) {
    let m = Model::default_right_arm().expect("default model");
    let (q0, _) = start(&m);
    let n = m.dof();
    let mut d = Data::new(&m);
    let mut frame = |k: u64| {
        let t = k as f64 / 100.0;
        let mut q = q0;
        for (i, v) in q.iter_mut().enumerate().take(n) {
            *v += 0.2 * (std::f64::consts::TAU * 0.5 * t + i as f64).sin();
        }
        forward_kinematics(&m, &mut d, &q[..n]);
        let mut f = FrameInput::hand(t, landmark_position(&m, &d, m.hand));
        for (i, x) in f.landmarks.iter_mut().enumerate().take(m.landmarks.len()) {
            *x = Some(landmark_position(&m, &d, i));
        }
        f.hand_orientation = Some(armcomfort_solver::kinematics::hand_rotation(&m, &d));
        f
    };
    let mut solver = Solver::new(m.clone(), Settings::default());
    solver.push(&frame(0)).expect("first frame");
    let mut k = 1;
    for _ in 0..240 {
        solver.push(&frame(k)).expect("frame");
        k += 1;
    }
    // The markers are made outside the timing (their forward kinematics is not the step's).
    c.bench_function(
        "frame step (comfort, tracking every landmark and the hand's orientation)",
        |b| {
            b.iter_batched(
                || {
                    k += 1;
                    frame(k)
                },
                |f| black_box(solver.push(black_box(&f)).expect("frame")),
                BatchSize::SmallInput,
            )
        },
    );
}

fn rnea_alone(c: &mut Criterion) {
    let m = Model::default_right_arm().expect("default model");
    let n = m.dof();
    let (q, _) = start(&m);
    let mut d = Data::new(&m);
    let qd = [
        0.3, -0.2, 0.5, 1.0, -0.4, 0.2, 0.1, -0.1, 0.0, 0.0, 0.0, 0.0,
    ];
    let qdd = [
        2.0, -1.0, 3.0, -4.0, 1.0, 0.5, -0.5, 0.2, 0.0, 0.0, 0.0, 0.0,
    ];
    let g = Vector3::new(0.0, 0.0, -9.81);
    forward_kinematics(&m, &mut d, &q[..n]);
    c.bench_function("rnea (8 dof, kinematics done)", |b| {
        b.iter(|| {
            let tau = rnea(&m, &mut d, black_box(&qd[..n]), black_box(&qdd[..n]), &g);
            black_box(tau[0])
        })
    });
    c.bench_function("forward kinematics + rnea (8 dof)", |b| {
        b.iter(|| {
            forward_kinematics(&m, &mut d, black_box(&q[..n]));
            let tau = rnea(&m, &mut d, &qd[..n], &qdd[..n], &g);
            black_box(tau[0])
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(50).measurement_time(std::time::Duration::from_secs(3));
    targets = frame_step, frame_step_6d, frame_step_tracking, rnea_alone
}
criterion_main!(benches);
