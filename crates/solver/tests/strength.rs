#![allow(clippy::needless_range_loop)]
mod common;
use armcomfort_solver::comfort::{ComfortLevels, comfort};
use armcomfort_solver::kinematics::{Data, forward_kinematics};
use armcomfort_solver::rnea::gravity_torques;
use armcomfort_solver::strength::{Direction, StrengthEntry, TAU_MAX_FLOOR};
use armcomfort_solver::strength_fit::{VELOCITY_GRID, angle_samples, fit_profile, gymnast_source};
use armcomfort_solver::subject::{Sex, lean_body_mass};
use armcomfort_solver::{MAX_DOF, Model, ModelError, ModelSpec, StrengthProfile, Subject};
use common::*;
use nalgebra::Vector3;

#[test]
fn shipped_default_profile_is_the_fit_of_the_source_curves() {
    let shipped = StrengthProfile::default_profile().unwrap();
    let fresh = fit_profile(&ModelSpec::right_arm().unwrap()).unwrap();
    assert_eq!(shipped.entries.len(), 16);
    assert_eq!(shipped.entries.len(), fresh.entries.len());
    for (a, b) in shipped.entries.iter().zip(&fresh.entries) {
        assert_eq!(
            (&a.joint, a.direction, &a.group, a.proxy),
            (&b.joint, b.direction, &b.group, b.proxy)
        );
        assert_eq!(a.velocities, b.velocities);
        for (x, y) in
            a.a0.iter()
                .chain(&a.a1)
                .chain(&a.a2)
                .zip(b.a0.iter().chain(&b.a1).chain(&b.a2))
        {
            assert!(
                (x - y).abs() <= 1e-9 * y.abs().max(1.0),
                "{} {:?}: {x} vs {y}: regenerate with `cargo run -p armcomfort-solver --example regen_strength`",
                a.joint,
                a.direction
            );
        }
        assert!(
            a.source.contains("GymnastWholeBody"),
            "{}: source {}",
            a.joint,
            a.source
        );
    }
    let proxies: Vec<_> = shipped
        .entries
        .iter()
        .filter(|e| e.proxy)
        .map(|e| e.joint.as_str())
        .collect();
    assert_eq!(
        proxies,
        [
            "shoulder_abduction",
            "shoulder_abduction",
            "wrist_rotation",
            "wrist_rotation"
        ]
    );
}

/// The stated tolerance of the fit, relative to the source curve's peak at that velocity
/// (`tau_iso * tV(w)`): at most 16 % at any angle of the joint's range and 5 % RMS over it, at
/// every tabulated velocity. A quadratic cannot follow a Gaussian over a 240 deg shoulder
/// range better; the worst cases are the ends of the widest ranges.
#[test]
fn fitted_quadratics_stay_within_tolerance_of_the_source_curves() {
    let spec = ModelSpec::right_arm().unwrap();
    let set = gymnast_source(&spec).unwrap();
    let profile = StrengthProfile::default_profile().unwrap();
    let model = Model::build(
        &spec,
        &Subject {
            strength_scale: Some(1.0),
            ..Subject::default()
        },
        &profile,
    )
    .unwrap();
    let (mut worst, mut worst_rms) = ((0.0, String::new()), (0.0, String::new()));
    for c in &set.curves {
        let j = model.joints.iter().find(|j| j.name == c.joint).unwrap();
        let curve = match c.direction {
            Direction::Positive => &j.strength.positive,
            Direction::Negative => &j.strength.negative,
        };
        for &w in &VELOCITY_GRID {
            let peak = (c.curve.tau_iso * c.curve.t_v(w)).max(TAU_MAX_FLOOR);
            let qs = angle_samples(c.range);
            let mut ss = 0.0;
            for &q in &qs {
                let src = c.torque(q, w).max(TAU_MAX_FLOOR);
                let err = (curve.eval(q, w).0 - src).abs() / peak;
                if err > worst.0 {
                    worst = (
                        err,
                        format!("{} {:?} at q {q:.3} w {w}", c.joint, c.direction),
                    );
                }
                ss += err * err;
            }
            let rms = (ss / qs.len() as f64).sqrt();
            if rms > worst_rms.0 {
                worst_rms = (rms, format!("{} {:?} at w {w}", c.joint, c.direction));
            }
        }
    }
    println!(
        "largest error {:.4} ({}), largest RMS {:.4} ({})",
        worst.0, worst.1, worst_rms.0, worst_rms.1
    );
    assert!(
        worst.0 < 0.16,
        "largest error {:.4} of the peak at {}",
        worst.0,
        worst.1
    );
    assert!(
        worst_rms.0 < 0.05,
        "largest RMS error {:.4} of the peak at {}",
        worst_rms.0,
        worst_rms.1
    );
}

#[test]
fn between_tabulated_velocities_the_interpolation_stays_close_to_the_source() {
    let spec = ModelSpec::right_arm().unwrap();
    let set = gymnast_source(&spec).unwrap();
    let model = Model::build(
        &spec,
        &Subject {
            strength_scale: Some(1.0),
            ..Subject::default()
        },
        &StrengthProfile::default_profile().unwrap(),
    )
    .unwrap();
    let c = set
        .curves
        .iter()
        .find(|c| c.joint == "elbow_flexion" && c.direction == Direction::Positive)
        .unwrap();
    let j = model
        .joints
        .iter()
        .find(|j| j.name == "elbow_flexion")
        .unwrap();
    for w in [0.5, 2.5, 5.0, 10.0] {
        for q in [0.3, 1.0, 1.6, 2.2] {
            let err = (j.strength.positive.eval(q, w).0 - c.torque(q, w)).abs() / c.curve.tau_iso;
            assert!(err < 0.12, "q {q} w {w}: {err}");
        }
    }
}

#[test]
fn concentric_strength_falls_and_eccentric_rises_with_speed() {
    let m = Model::default_right_arm().unwrap();
    let e = &m.joints[3].strength; // elbow flexion
    let q = 1.2;
    let iso = e.tau_max(q, 0.0, 1.0).0;
    // Positive torque with positive velocity: flexors shortening (concentric).
    assert!(e.tau_max(q, 3.0, 1.0).0 < iso);
    // Positive torque while extending: flexors lengthening (eccentric).
    assert!(e.tau_max(q, -3.0, 1.0).0 > iso);
    // Negative torque while flexing: extensors lengthening.
    assert!(e.tau_max(q, 3.0, -1.0).0 > e.tau_max(q, 0.0, -1.0).0);
}

#[test]
fn strength_scales_with_lean_body_mass_unless_overridden() {
    let p = StrengthProfile::default_profile().unwrap();
    let s = Subject::default();
    let want = lean_body_mass(Sex::Male, 75.0, 1.75) / lean_body_mass(Sex::Male, 69.6, 1.732);
    assert_close(p.scale_for(&s), want, 1e-12, "lbm scale");
    assert_close(
        p.scale_for(&Subject {
            strength_scale: Some(0.7),
            ..s.clone()
        }),
        0.7,
        0.0,
        "override",
    );
    let m1 = Model::build(&ModelSpec::right_arm().unwrap(), &s, &p).unwrap();
    let m2 = Model::build(
        &ModelSpec::right_arm().unwrap(),
        &Subject {
            strength_scale: Some(2.0 * want),
            ..s
        },
        &p,
    )
    .unwrap();
    let (a, b) = (
        m1.joints[0].strength.tau_max(0.5, 0.0, 1.0).0,
        m2.joints[0].strength.tau_max(0.5, 0.0, 1.0).0,
    );
    assert_close(b / a, 2.0, 1e-12, "scaled tau_max");
}

fn static_comfort(m: &Model, q: &[f64; MAX_DOF]) -> ComfortLevels {
    let mut d = Data::new(m);
    let n = m.dof();
    forward_kinematics(m, &mut d, &q[..n]);
    let tau = gravity_torques(m, &mut d, &Vector3::new(0.0, 0.0, -9.81)).to_vec();
    let mut c = ComfortLevels::default();
    comfort(m, &q[..n], &[0.0; MAX_DOF][..n], &tau, &mut c);
    c
}

#[test]
fn weakening_a_joint_changes_which_joint_limits_the_arm_and_a_global_scale_does_not() {
    let mut s = round_subject();
    s.hand_load_kg = 3.0;
    let m = model_from(ModelSpec::right_arm().unwrap(), &s);
    // Reaching forward, elbow slightly bent, holding 3 kg.
    let mut q = [0.0; MAX_DOF];
    q[0] = 1.4;
    q[3] = 0.3;
    let base = static_comfort(&m, &q);
    assert_eq!(
        m.joints[base.limiting].name,
        "shoulder_flexion",
        "dcl {:?}",
        &base.dcl[..8]
    );
    // A global scale changes the numbers, not the limiting joint.
    let mut all = m.clone();
    for j in &mut all.joints {
        j.strength = j.strength.scaled(0.5);
    }
    let half = static_comfort(&all, &q);
    assert_eq!(half.limiting, base.limiting);
    assert_close(half.dcl_star, 2.0 * base.dcl_star, 1e-12, "dcl* doubles");
    // Weakening the elbow to a fifth makes it the limiting joint.
    let mut weak = m.clone();
    weak.joints[3].strength = weak.joints[3].strength.scaled(0.2);
    let w = static_comfort(&weak, &q);
    assert_eq!(
        weak.joints[w.limiting].name,
        "elbow_flexion",
        "dcl {:?}",
        &w.dcl[..8]
    );
    // Strengthening the shoulder instead hands the limit to another joint too.
    let mut strong = m.clone();
    strong.joints[0].strength = strong.joints[0].strength.scaled(5.0);
    let st = static_comfort(&strong, &q);
    assert_ne!(st.limiting, 0);
}

#[test]
fn a_user_profile_replaces_the_default_and_bad_entries_are_named() {
    let mut p = StrengthProfile::default_profile().unwrap();
    p.name = "lab-dynamometer".into();
    for e in &mut p.entries {
        for v in e.a0.iter_mut() {
            *v = 40.0;
        }
        e.a1.iter_mut().for_each(|v| *v = 0.0);
        e.a2.iter_mut().for_each(|v| *v = 0.0);
    }
    let text = p.to_toml().unwrap();
    let back = StrengthProfile::from_toml(&text, "lab.toml").unwrap();
    let m = Model::build(
        &ModelSpec::right_arm().unwrap(),
        &Subject {
            strength_scale: Some(1.0),
            ..Subject::default()
        },
        &back,
    )
    .unwrap();
    assert_eq!(m.strength_profile, "lab-dynamometer");
    assert_close(
        m.joints[5].strength.tau_max(0.2, 1.0, -3.0).0,
        40.0,
        1e-12,
        "flat profile",
    );

    let mut bad = p.clone();
    bad.entries[3].a1.pop();
    let err = StrengthProfile::from_toml(&bad.to_toml().unwrap(), "lab.toml")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("lab.toml") && err.contains("entries[3]") && err.contains("a1"),
        "{err}"
    );

    let mut missing = p.clone();
    missing.entries.retain(|e: &StrengthEntry| {
        !(e.joint == "wrist_flexion" && e.direction == Direction::Negative)
    });
    let err = Model::build(
        &ModelSpec::right_arm().unwrap(),
        &Subject::default(),
        &missing,
    )
    .unwrap_err();
    assert!(
        matches!(&err, ModelError::Invalid { message, .. } if message.contains("wrist_flexion")),
        "{err}"
    );

    let err = StrengthProfile::from_toml(
        "name = \"x\"\nsource = \"y\"\nentries = []\nbogus = 1\n",
        "x.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("x.toml") && err.contains("bogus"), "{err}");
}

#[test]
fn past_the_tabulated_speeds_tau_max_is_held_and_the_frame_says_so() {
    let m = round_right_arm();
    let j = m
        .joints
        .iter()
        .position(|j| j.name == "elbow_flexion")
        .unwrap();
    let s = &m.joints[j].strength;
    // The default table runs to +-12 rad/s.
    let (at_table_end, _) = s.tau_max(1.0, 12.0, 5.0);
    for qd in [12.5, 20.0, 60.0] {
        assert_eq!(
            s.tau_max(1.0, qd, 5.0).0,
            at_table_end,
            "concentric {qd} rad/s"
        );
        assert!(!s.covers(qd, 5.0) && !s.covers(-qd, -5.0));
    }
    assert!(
        at_table_end > 10.0 * TAU_MAX_FLOOR,
        "held well above the floor: {at_table_end}"
    );
    assert!(s.covers(11.9, 5.0) && s.covers(-11.9, 5.0));
    let n = m.dof();
    let q = [0.3, 0.2, 0.1, 1.0, 0.0, 0.0, 0.0, 0.0];
    let tau = [1.0; 8];
    let mut qd = [0.0; 8];
    let mut c = ComfortLevels::default();
    comfort(&m, &q[..n], &qd[..n], &tau[..n], &mut c);
    assert!(!c.outside_speeds);
    qd[j] = 15.0;
    comfort(&m, &q[..n], &qd[..n], &tau[..n], &mut c);
    assert!(c.outside_speeds);
}
