//! A URDF of a resolved arm [`Model`], for viewers (Foxglove, Rerun) and for checking
//! armcomfort's joint torques with an independent rigid-body library (e.g. Pinocchio).
//!
//! Conventions:
//! - Root link `world`: z up, gravity along -Z, origin at the shoulder joint centre.
//! - Three massless `continuous` joints `thorax_yaw` (z), `thorax_pitch` (y), `thorax_roll` (x)
//!   carry the model's base frame, link `thorax`: R_world_from_thorax = Rz(yaw) Ry(pitch)
//!   Rx(roll), because the base (thorax or heading-aligned lab axes) may be tilted against
//!   gravity. [`thorax_angles`] gives the three angles of a rotation.
//! - One revolute joint per model joint, named like it, in chain order; its `<origin>` is the
//!   joint's offset in the previous frame (rpy 0) and its `<axis>` the model axis, so the URDF
//!   reproduces `frame_i = frame_(i-1) * translate(offset_i) * rotate(axis_i, q_i)`.
//! - A joint's child link is named after the segment its frame carries (`upper_arm`, ...),
//!   else `<joint>_link`; it has an `<inertial>` exactly when the model body has mass.
//! - One fixed joint `<landmark>_landmark_joint` and link `<landmark>_landmark` per landmark at
//!   its point (the shoulder is the `thorax` origin and gets none).
//!
//! Both arms on one thorax ([`arms_urdf`], entries (name prefix, model) such as
//! `[("right_", &r), ("left_", &l)]`):
//! - `world` and the thorax joints and links once; the thorax carries the first arm's base
//!   frame, and `world`'s origin lies between the shoulders (the viewer's `/tf` puts it at
//!   their midpoint).
//! - Per arm a `floating` joint `<prefix>base_mount` (parent `thorax`, origin 0) to the link
//!   `<prefix>base`, the arm's own base frame with its origin at that arm's shoulder: the two
//!   shoulders move against each other and against the trunk, so no fixed offset is true.
//! - Then the arm's chain as above, every joint and link name prefixed (`right_shoulder_flexion`,
//!   `right_upper_arm`, `right_wrist_landmark`), its first joint and its base landmarks on
//!   `<prefix>base`. [`arms_joint_names`] (the `JointState` names: the thorax joints, then each
//!   arm's prefixed joints, no mounts) and [`arms_link_names`] list them.
//! - One arm with prefix `""` is exactly [`arm_urdf`].

use std::collections::BTreeSet;
use std::fmt::Write as _;

use armcomfort_solver::Model;
use armcomfort_solver::model::Joint;
use nalgebra::{Matrix3, Vector3};

/// Root link.
pub const WORLD_LINK: &str = "world";
/// The link of the model's base frame.
pub const THORAX_LINK: &str = "thorax";
/// The three base-orientation joints, parent to child.
pub const THORAX_JOINTS: [&str; 3] = ["thorax_yaw", "thorax_pitch", "thorax_roll"];
const THORAX_AXES: [[f64; 3]; 3] = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]];
const THORAX_CHILDREN: [&str; 3] = ["thorax_yaw_link", "thorax_pitch_link", THORAX_LINK];

/// The model has no velocity limit; URDF requires one, so this placeholder (rad/s) is written.
pub const VELOCITY_LIMIT: f64 = 30.0;

/// Samples per joint range for the effort limit.
const EFFORT_SAMPLES: usize = 20_000;

/// Cylinder radii (m) by segment name; other segments get `DEFAULT_RADIUS`.
const SEGMENT_RADII: [(&str, f64); 3] = [("upper_arm", 0.03), ("forearm", 0.025), ("hand", 0.02)];
const DEFAULT_RADIUS: f64 = 0.025;
const JOINT_SPHERE_RADIUS: f64 = 0.035;
const BONE_RGBA: &str = "0.85 0.72 0.55 1";
/// The thorax frame drawn as three axes (x red, y green, z blue) so the arm does not float:
/// a display length and radius (m), not a body measure.
const THORAX_AXIS_LENGTH: f64 = 0.15;
const THORAX_AXIS_RADIUS: f64 = 0.004;
const THORAX_AXES_RGBA: [(&str, [f64; 3], &str); 3] = [
    ("x", [1.0, 0.0, 0.0], "0.85 0.15 0.15 1"),
    ("y", [0.0, 1.0, 0.0], "0.15 0.7 0.2 1"),
    ("z", [0.0, 0.0, 1.0], "0.15 0.3 0.85 1"),
];
const JOINT_RGBA: &str = "0.25 0.45 0.8 1";

/// Every name of one arm in the URDF, computed once so the text, the name lists and the
/// viewer's `/tf` agree.
pub(crate) struct ArmLayout {
    /// The arm's name prefix (`right_`; empty for one arm).
    pub(crate) prefix: String,
    /// With two or more arms: the floating mount joint and the arm's base link.
    pub(crate) mount: Option<(String, String)>,
    /// Per model joint: URDF joint name and child link name.
    pub(crate) joints: Vec<(String, String)>,
    /// (landmark index, joint name, link name).
    pub(crate) landmarks: Vec<(usize, String, String)>,
}

fn claim(used: &mut BTreeSet<String>, base: &str) -> String {
    let mut name = base.to_owned();
    let mut k = 2;
    while used.contains(&name) {
        name = format!("{base}_{k}");
        k += 1;
    }
    used.insert(name.clone());
    name
}

/// The layouts of `arms` in one URDF: the arms mounted on floating joints when there are two
/// or more, every name unique over the whole file.
pub(crate) fn arm_layouts(arms: &[(&str, &Model)]) -> Vec<ArmLayout> {
    let mut links: BTreeSet<String> = [WORLD_LINK]
        .into_iter()
        .chain(THORAX_CHILDREN)
        .map(str::to_owned)
        .collect();
    let mut joint_names: BTreeSet<String> = THORAX_JOINTS.iter().map(|s| (*s).to_owned()).collect();
    let mounted = arms.len() > 1;
    arms.iter()
        .map(|(prefix, model)| ArmLayout::new(model, prefix, mounted, &mut links, &mut joint_names))
        .collect()
}

impl ArmLayout {
    fn new(
        model: &Model,
        prefix: &str,
        mounted: bool,
        links: &mut BTreeSet<String>,
        joint_names: &mut BTreeSet<String>,
    ) -> ArmLayout {
        let mount = mounted.then(|| {
            let link = claim(links, &format!("{prefix}base"));
            (claim(joint_names, &format!("{prefix}base_mount")), link)
        });
        let joints = model
            .joints
            .iter()
            .enumerate()
            .map(|(i, j)| {
                let link = match model.segments.iter().find(|s| s.joint == i) {
                    Some(s) => format!("{prefix}{}", s.name),
                    None => format!("{prefix}{}_link", j.name),
                };
                let joint = claim(joint_names, &format!("{prefix}{}", j.name));
                (joint, claim(links, &link))
            })
            .collect();
        let landmarks = model
            .landmarks
            .iter()
            .enumerate()
            .filter(|(_, l)| !is_base_shoulder(l))
            .map(|(k, l)| {
                let link = claim(links, &format!("{prefix}{}_landmark", l.name));
                let joint = claim(joint_names, &format!("{prefix}{}_landmark_joint", l.name));
                (k, joint, link)
            })
            .collect();
        ArmLayout {
            prefix: prefix.to_owned(),
            mount,
            joints,
            landmarks,
        }
    }

    /// The link of the arm's base frame: its own with a mount, else `thorax`.
    pub(crate) fn base(&self) -> &str {
        self.mount.as_ref().map_or(THORAX_LINK, |(_, l)| l.as_str())
    }

    /// The child link of model joint `i`.
    pub(crate) fn link(&self, i: usize) -> &str {
        &self.joints[i].1
    }

    /// The parent link of model joint `i`.
    pub(crate) fn arm_parent(&self, i: usize) -> &str {
        match i.checked_sub(1) {
            Some(p) => self.link(p),
            None => self.base(),
        }
    }

    /// The link a landmark on `joint` (`None`: the base) is fixed to.
    pub(crate) fn landmark_parent(&self, joint: Option<usize>) -> &str {
        joint.map_or(self.base(), |j| self.link(j))
    }

    /// Links in text order: the base (with a mount), the chain, the landmarks.
    fn link_names(self) -> impl Iterator<Item = String> {
        self.mount
            .map(|(_, l)| l)
            .into_iter()
            .chain(self.joints.into_iter().map(|(_, l)| l))
            .chain(self.landmarks.into_iter().map(|(_, _, l)| l))
    }
}

// The shoulder landmark is the base origin, i.e. the `thorax` link itself.
fn is_base_shoulder(l: &armcomfort_solver::model::Landmark) -> bool {
    l.name == "shoulder" && l.joint.is_none() && l.point == Vector3::zeros()
}

/// URDF joint names in chain order: the three thorax joints, then the model's joints.
pub fn joint_names_with_thorax(model: &Model) -> Vec<String> {
    arms_joint_names(&[("", model)])
}

/// All URDF link names, root first: `world`, the thorax links, the arm's links in chain order,
/// then the landmark links.
pub fn link_names(model: &Model) -> Vec<String> {
    arms_link_names(&[("", model)])
}

/// The `JointState` joint names of [`arms_urdf`]`(arms)`: the three thorax joints, then each
/// arm's model joints with its prefix (`right_shoulder_flexion`, ...), in `arms` order. The
/// floating mounts are not among them.
pub fn arms_joint_names(arms: &[(&str, &Model)]) -> Vec<String> {
    THORAX_JOINTS
        .iter()
        .map(|s| (*s).to_owned())
        .chain(
            arm_layouts(arms)
                .into_iter()
                .flat_map(|a| a.joints.into_iter().map(|(j, _)| j)),
        )
        .collect()
}

/// All link names of [`arms_urdf`]`(arms)`, root first: `world`, the thorax links, then per arm
/// its base link (with two or more arms), its chain's links and its landmark links.
pub fn arms_link_names(arms: &[(&str, &Model)]) -> Vec<String> {
    [WORLD_LINK]
        .into_iter()
        .chain(THORAX_CHILDREN)
        .map(str::to_owned)
        .chain(
            arm_layouts(arms)
                .into_iter()
                .flat_map(ArmLayout::link_names),
        )
        .collect()
}

/// (yaw, pitch, roll) with `r = Rz(yaw) Ry(pitch) Rx(roll)`, for the `thorax_*` joints.
/// Pitch is in [-pi/2, pi/2]. At pitch +-90 deg only yaw -+ roll is defined: roll is then 0.
/// Roll is whatever rotation remains after yaw and pitch, so the angles reproduce `r` to
/// rounding however close to the singularity (the yaw/roll split is arbitrary there).
pub fn thorax_angles(r: &Matrix3<f64>) -> [f64; 3] {
    let cp = r[(0, 0)].hypot(r[(1, 0)]);
    let pitch = (-r[(2, 0)]).atan2(cp);
    let yaw = if cp > f64::EPSILON {
        r[(1, 0)].atan2(r[(0, 0)])
    } else {
        (-r[(0, 1)]).atan2(r[(1, 1)])
    };
    // Rx(roll) = Ry(pitch)^T Rz(yaw)^T r; best fit of a rotation about x.
    let m = rot_y(pitch).transpose() * rot_z(yaw).transpose() * r;
    let roll = (m[(2, 1)] - m[(1, 2)]).atan2(m[(1, 1)] + m[(2, 2)]);
    [yaw, pitch, roll]
}

fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

fn rot_z(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// The largest `tau_max` at zero velocity over `[lower, upper]`, either direction.
pub fn peak_strength(joint: &Joint) -> f64 {
    let (lo, hi) = (joint.lower, joint.upper);
    (0..=EFFORT_SAMPLES)
        .map(|k| {
            let q = lo + (hi - lo) * k as f64 / EFFORT_SAMPLES as f64;
            let pos = joint.strength.tau_max(q, 0.0, 1.0).0;
            let neg = joint.strength.tau_max(q, 0.0, -1.0).0;
            pos.max(neg)
        })
        .fold(0.0, f64::max)
}

/// The URDF of `model` (see the module docs for its conventions). Deterministic.
pub fn arm_urdf(model: &Model, robot_name: &str) -> String {
    arms_urdf(&[("", model)], robot_name)
}

/// The URDF of several arms on one thorax, each entry (name prefix, model), e.g.
/// `[("right_", &r), ("left_", &l)]` (see the module docs). One arm with prefix `""` is
/// [`arm_urdf`]. Deterministic.
pub fn arms_urdf(arms: &[(&str, &Model)], robot_name: &str) -> String {
    let layouts = arm_layouts(arms);
    let mut o = String::new();
    // Writing to a String cannot fail; `w!` drops the Ok.
    macro_rules! w {
        ($($arg:tt)*) => { let _ = writeln!(o, $($arg)*); };
    }
    w!(r#"<?xml version="1.0"?>"#);
    match arms {
        [(_, model)] => {
            w!(
                "<!-- Generated by armcomfort from model {} (hand load {} kg). Root link world: z \
             up, gravity -Z, origin at the shoulder. thorax_yaw/pitch/roll carry the base \
             frame: R_world_from_thorax = Rz(yaw) Ry(pitch) Rx(roll). -->",
                comment(&model.name),
                num(model.hand_load_kg)
            );
        }
        _ => {
            let models: Vec<String> = arms
                .iter()
                .map(|(prefix, m)| {
                    format!(
                        "{} ({}, hand load {} kg)",
                        comment(&m.name),
                        comment(prefix),
                        num(m.hand_load_kg)
                    )
                })
                .collect();
            w!(
                "<!-- Generated by armcomfort from models {}. Root link world: z up, gravity \
                 -Z, origin between the shoulders (a viewer puts it at their midpoint). \
                 thorax_yaw/pitch/roll carry the first arm's base frame: R_world_from_thorax \
                 = Rz(yaw) Ry(pitch) Rx(roll). Each arm hangs from the thorax by a floating \
                 joint <prefix>base_mount to its own base link <prefix>base, origin at its \
                 shoulder; its joints and links carry its prefix. -->",
                models.join(", ")
            );
        }
    }
    w!(r#"<robot name="{}">"#, esc(robot_name));
    w!(r#"  <link name="{WORLD_LINK}"/>"#);

    let mut parent = WORLD_LINK;
    for k in 0..3 {
        let child = THORAX_CHILDREN[k];
        w!(r#"  <joint name="{}" type="continuous">"#, THORAX_JOINTS[k]);
        w!(r#"    <parent link="{parent}"/>"#);
        w!(r#"    <child link="{child}"/>"#);
        w!(r#"    <origin xyz="0 0 0" rpy="0 0 0"/>"#);
        w!(
            r#"    <axis xyz="{}"/>"#,
            vec3(&Vector3::from(THORAX_AXES[k]))
        );
        w!("  </joint>");
        if child == THORAX_LINK {
            thorax_axes(&mut o);
        } else {
            w!(r#"  <link name="{child}"/>"#);
        }
        parent = child;
    }
    for ((_, model), layout) in arms.iter().zip(&layouts) {
        arm_links(&mut o, model, layout);
    }
    w!("</robot>");
    o
}

/// One arm's mount (if any), chain and landmarks.
fn arm_links(o: &mut String, model: &Model, layout: &ArmLayout) {
    macro_rules! w {
        ($($arg:tt)*) => { let _ = writeln!(o, $($arg)*); };
    }
    if let Some((joint, link)) = &layout.mount {
        w!(
            "  <!-- The {} arm's base frame, origin at its shoulder: floating, as the shoulders \
             move against each other and against the trunk. -->",
            comment(layout.prefix.trim_end_matches('_'))
        );
        w!(r#"  <joint name="{}" type="floating">"#, esc(joint));
        w!(r#"    <parent link="{THORAX_LINK}"/>"#);
        w!(r#"    <child link="{}"/>"#, esc(link));
        w!(r#"    <origin xyz="0 0 0" rpy="0 0 0"/>"#);
        w!("  </joint>");
        w!(r#"  <link name="{}"/>"#, esc(link));
    }
    w!(
        "  <!-- Arm joints. effort = the largest tau_max at zero velocity over the range, \
         either direction ({EFFORT_SAMPLES} intervals); velocity {} rad/s is a placeholder, \
         the model has no velocity limit. -->",
        num(VELOCITY_LIMIT)
    );
    for (i, j) in model.joints.iter().enumerate() {
        let (name, link) = &layout.joints[i];
        w!(r#"  <joint name="{}" type="revolute">"#, esc(name));
        w!(r#"    <parent link="{}"/>"#, esc(layout.arm_parent(i)));
        w!(r#"    <child link="{}"/>"#, esc(link));
        w!(r#"    <origin xyz="{}" rpy="0 0 0"/>"#, vec3(&j.offset));
        w!(r#"    <axis xyz="{}"/>"#, vec3(&j.axis));
        w!(
            r#"    <limit lower="{}" upper="{}" effort="{}" velocity="{}"/>"#,
            num(j.lower),
            num(j.upper),
            num(peak_strength(j)),
            num(VELOCITY_LIMIT)
        );
        w!("  </joint>");
        joint_link(o, model, &layout.prefix, i, link);
    }

    w!("  <!-- Landmarks: fixed links at the model's landmark points. -->");
    for (k, joint, link) in &layout.landmarks {
        let l = &model.landmarks[*k];
        w!(r#"  <joint name="{}" type="fixed">"#, esc(joint));
        w!(
            r#"    <parent link="{}"/>"#,
            esc(layout.landmark_parent(l.joint))
        );
        w!(r#"    <child link="{}"/>"#, esc(link));
        w!(r#"    <origin xyz="{}" rpy="0 0 0"/>"#, vec3(&l.point));
        w!("  </joint>");
        w!(r#"  <link name="{}"/>"#, esc(link));
    }
}

/// The child link of model joint `i`: its body's inertia (if it has mass) and its segments.
fn joint_link(o: &mut String, model: &Model, prefix: &str, i: usize, link: &str) {
    macro_rules! w {
        ($($arg:tt)*) => { let _ = writeln!(o, $($arg)*); };
    }
    let body = model.bodies.get(i).filter(|b| b.mass > 0.0);
    if body.is_none() && !model.segments.iter().any(|s| s.joint == i) {
        w!(r#"  <link name="{}"/>"#, esc(link));
        return;
    }
    w!(r#"  <link name="{}">"#, esc(link));
    if let Some(b) = body {
        let t = &b.inertia;
        w!("    <inertial>");
        w!(r#"      <origin xyz="{}" rpy="0 0 0"/>"#, vec3(&b.com));
        w!(r#"      <mass value="{}"/>"#, num(b.mass));
        w!(
            r#"      <inertia ixx="{}" ixy="{}" ixz="{}" iyy="{}" iyz="{}" izz="{}"/>"#,
            num(t[(0, 0)]),
            num(t[(0, 1)]),
            num(t[(0, 2)]),
            num(t[(1, 1)]),
            num(t[(1, 2)]),
            num(t[(2, 2)])
        );
        w!("    </inertial>");
    }
    segment_visuals(o, model, prefix, i, link);
    w!("  </link>");
}

/// Each segment carried by joint `i`'s link as a bone cylinder, and the joint centre as a
/// sphere once.
fn segment_visuals(o: &mut String, model: &Model, prefix: &str, i: usize, link: &str) {
    macro_rules! w {
        ($($arg:tt)*) => { let _ = writeln!(o, $($arg)*); };
    }
    let mut first = true;
    for s in model.segments.iter().filter(|s| s.joint == i) {
        let radius = SEGMENT_RADII
            .iter()
            .find(|(n, _)| *n == s.name)
            .map_or(DEFAULT_RADIUS, |(_, r)| *r);
        let [roll, pitch, yaw] = z_onto(&s.direction);
        // Material names are global in some parsers (urdfdom): prefixed per arm.
        let bone = esc(&format!("{prefix}{}_bone", s.name));
        w!(r#"    <visual name="{bone}">"#);
        w!(
            r#"      <origin xyz="{}" rpy="{} {} {}"/>"#,
            vec3(&(s.direction * (s.length / 2.0))),
            num(roll),
            num(pitch),
            num(yaw)
        );
        w!(
            r#"      <geometry><cylinder radius="{}" length="{}"/></geometry>"#,
            num(radius),
            num(s.length)
        );
        w!(r#"      <material name="{bone}"><color rgba="{BONE_RGBA}"/></material>"#);
        w!("    </visual>");
        // The joint centre at the segment's proximal end, once per link.
        if first {
            first = false;
            w!(r#"    <visual name="{}">"#, esc(&format!("{link}_joint")));
            w!(r#"      <origin xyz="0 0 0" rpy="0 0 0"/>"#);
            w!(
                r#"      <geometry><sphere radius="{}"/></geometry>"#,
                num(JOINT_SPHERE_RADIUS)
            );
            w!(
                r#"      <material name="{}"><color rgba="{JOINT_RGBA}"/></material>"#,
                esc(&format!("{link}_joint"))
            );
            w!("    </visual>");
        }
    }
}

/// The thorax link with its frame drawn as three axis cylinders (see [`THORAX_AXIS_LENGTH`]).
fn thorax_axes(o: &mut String) {
    let _ = writeln!(o, r#"  <link name="{THORAX_LINK}">"#);
    for (axis, d, rgba) in THORAX_AXES_RGBA {
        let d = Vector3::from(d);
        let [roll, pitch, yaw] = z_onto(&d);
        let name = format!("thorax_{axis}_axis");
        let _ = writeln!(o, r#"    <visual name="{name}">"#);
        let _ = writeln!(
            o,
            r#"      <origin xyz="{}" rpy="{} {} {}"/>"#,
            vec3(&(d * (THORAX_AXIS_LENGTH / 2.0))),
            num(roll),
            num(pitch),
            num(yaw)
        );
        let _ = writeln!(
            o,
            r#"      <geometry><cylinder radius="{}" length="{}"/></geometry>"#,
            num(THORAX_AXIS_RADIUS),
            num(THORAX_AXIS_LENGTH)
        );
        let _ = writeln!(
            o,
            r#"      <material name="{name}"><color rgba="{rgba}"/></material>"#
        );
        let _ = writeln!(o, "    </visual>");
    }
    let _ = writeln!(o, "  </link>");
}

/// URDF rpy (roll, pitch, yaw; R = Rz(yaw) Ry(pitch) Rx(roll)) turning +z onto unit `d`.
fn z_onto(d: &Vector3<f64>) -> [f64; 3] {
    let pitch = d.x.hypot(d.y).atan2(d.z);
    let yaw = if d.x == 0.0 && d.y == 0.0 {
        0.0
    } else {
        d.y.atan2(d.x)
    };
    [0.0, pitch, yaw]
}

/// Shortest text that parses back to the same f64; plain decimals where they stay short.
fn num(x: f64) -> String {
    if x == 0.0 {
        "0".to_owned()
    } else if x.is_finite() && (1e-4..1e9).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn vec3(v: &Vector3<f64>) -> String {
    format!("{} {} {}", num(v.x), num(v.y), num(v.z))
}

/// Escapes text for an XML attribute.
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c if (c as u32) < 0x20 && c != '\t' => {
                let _ = write!(o, "&#{};", c as u32);
            }
            c => o.push(c),
        }
    }
    o
}

/// Text safe inside an XML comment (no `--`, no trailing `-`).
fn comment(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        if c == '-' && o.ends_with('-') {
            o.push(' ');
        }
        o.push(if c.is_control() { ' ' } else { c });
    }
    if o.ends_with('-') {
        o.push(' ');
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_round_trip() {
        for x in [
            0.1,
            -0.0,
            1.0 / 3.0,
            1e-20,
            -2.5e12,
            std::f64::consts::PI,
            5e-5,
        ] {
            let s = num(x);
            assert_eq!(s.parse::<f64>().unwrap(), x, "{s}");
        }
    }

    #[test]
    fn escaping() {
        assert_eq!(esc(r#"a<b>&"c'"#), "a&lt;b&gt;&amp;&quot;c&apos;");
        assert!(!comment("a--b-").contains("--"));
        assert!(!comment("a--b-").ends_with('-'));
    }

    #[test]
    fn cylinder_rpy_turns_z_onto_direction() {
        for d in [
            Vector3::new(0.0, 0.0, -1.0),
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(0.6, -0.8, 0.0),
            Vector3::new(1.0, 2.0, -3.0).normalize(),
        ] {
            let [roll, pitch, yaw] = z_onto(&d);
            assert_eq!(roll, 0.0);
            let z = rot_z(yaw) * rot_y(pitch) * Vector3::z();
            assert!((z - d).norm() < 1e-15, "{d:?} -> {z:?}");
        }
    }
}
