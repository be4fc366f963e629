//! The arm model (SPEC section 2) as data: a `ModelSpec` read from TOML or JSON, and the
//! immutable `Model` it resolves to for one subject (lengths, de Leva inertials, strength).

use crate::error::ModelError;
use crate::spatial::skew;
use crate::strength::{Direction, JointStrength, StrengthCurve, StrengthProfile};
use crate::subject::{DeLeva, SegmentInertial, Subject, deleva_inertial, deleva_length};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Most joints a model may have; the per-frame workspaces are fixed-size arrays of this length.
pub const MAX_DOF: usize = 12;

/// Most marker-measured directions (`[[axes]]`) a model may have.
pub const MAX_AXES: usize = 4;

/// Landmarks a model may have (shoulder, elbow, wrist, hand and a few more).
pub const MAX_LANDMARKS: usize = 8;

/// Which arm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Right arm.
    Right,
    /// Left arm (mirrored axes).
    Left,
}

/// How a segment gets its mass, centre of mass and inertia.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged, deny_unknown_fields)]
pub enum InertiaSpec {
    /// A de Leva (1996) row by segment name (`upper_arm`, `forearm`, `hand`, `hand2`).
    DeLeva {
        /// The row's segment name.
        deleva: String,
    },
    /// Explicit fractions (mass of body mass; centre of mass and radii of gyration of length).
    Explicit {
        /// Mass, fraction of body mass.
        mass_fraction: f64,
        /// Centre of mass, fraction of length from the proximal end.
        com_fraction: f64,
        /// Radii of gyration, fractions of length.
        radii: [f64; 3],
        /// Where the numbers come from.
        source: String,
    },
}

/// A segment of a model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentSpec {
    /// Segment name (`upper_arm`, `forearm`, `hand`).
    pub name: String,
    /// The joint whose frame carries the segment.
    pub frame: String,
    /// Unit vector from the proximal to the distal end, in that frame.
    pub direction: [f64; 3],
    /// Where its inertia comes from.
    pub inertia: InertiaSpec,
    /// Default length (m); the subject's measured length, else the de Leva mean, when absent.
    #[serde(default)]
    pub length_m: Option<f64>,
}

/// Translation from the previous joint's frame to this joint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OffsetSpec {
    /// The named segment's length along its direction; the segment must hang from the
    /// previous joint.
    Segment(String),
    /// A fixed vector (m) in the previous joint's frame.
    Fixed([f64; 3]),
}

/// A joint of a model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointSpec {
    /// Joint name, e.g. `elbow_flexion`.
    pub name: String,
    /// Unit rotation axis in the joint's own frame (which equals the previous frame at q = 0).
    pub axis: [f64; 3],
    /// Translation from the previous joint (none: zero).
    #[serde(default)]
    pub offset: Option<OffsetSpec>,
    /// Range of motion [lower, upper] in degrees.
    pub range_deg: [f64; 2],
    /// Where the range comes from.
    #[serde(default)]
    pub range_source: String,
}

/// A landmark of a model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LandmarkSpec {
    /// Landmark name (`shoulder`, `elbow`, `wrist`, `hand`, ...).
    pub name: String,
    /// `base` or a joint name.
    pub frame: String,
    /// Fixed point (m) in that frame.
    #[serde(default)]
    pub point: Option<[f64; 3]>,
    /// Add this segment's length along its direction (the segment must be in the same frame).
    #[serde(default)]
    pub along: Option<String>,
}

/// A direction fixed in a joint frame that two markers can measure (the epicondyles give the
/// elbow's axis): the first-frame fit uses it to pin the rotations points leave free.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    /// Axis name, e.g. `elbow_axis`.
    pub name: String,
    /// `base` or a joint name.
    pub frame: String,
    /// Unit direction in that frame.
    pub vector: [f64; 3],
    /// Where the axis comes from.
    #[serde(default)]
    pub source: String,
}

/// A model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSpec {
    /// Model name.
    pub name: String,
    /// Which arm.
    pub side: Side,
    /// Where the model comes from.
    #[serde(default)]
    pub source: String,
    /// Segments (inertia and lengths).
    pub segments: Vec<SegmentSpec>,
    /// Joints, proximal to distal.
    pub joints: Vec<JointSpec>,
    /// Landmarks (points fixed in joint frames).
    pub landmarks: Vec<LandmarkSpec>,
    /// Marker-measured directions.
    #[serde(default)]
    pub axes: Vec<AxisSpec>,
}

impl ModelSpec {
    /// The default 8-DOF right arm.
    pub fn right_arm() -> Result<ModelSpec, ModelError> {
        Self::from_toml(
            include_str!("../data/right_arm_8dof.toml"),
            "embedded right_arm_8dof.toml",
        )
    }
    /// The 8-DOF left arm (the same file format, axes mirrored).
    pub fn left_arm() -> Result<ModelSpec, ModelError> {
        Self::from_toml(
            include_str!("../data/left_arm_8dof.toml"),
            "embedded left_arm_8dof.toml",
        )
    }
    /// The 7-DOF right arm (no wrist_rotation).
    pub fn right_arm_7dof() -> Result<ModelSpec, ModelError> {
        Self::from_toml(
            include_str!("../data/right_arm_7dof.toml"),
            "embedded right_arm_7dof.toml",
        )
    }

    /// Parses a model file from TOML; `what` names it in errors.
    pub fn from_toml(text: &str, what: &str) -> Result<ModelSpec, ModelError> {
        toml::from_str(text).map_err(|e| crate::error::toml_error(text, what, &e))
    }

    /// Parses a model file from JSON; `what` names it in errors.
    pub fn from_json(text: &str, what: &str) -> Result<ModelSpec, ModelError> {
        serde_json::from_str(text).map_err(|e| ModelError::Parse {
            what: what.to_string(),
            message: e.to_string(),
        })
    }

    fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// `base` -> `None`, a joint's name -> its index; anything else is an error at `field`.
    fn frame_joint(
        &self,
        frame: &str,
        what: &str,
        field: String,
    ) -> Result<Option<usize>, ModelError> {
        if frame == "base" {
            return Ok(None);
        }
        self.joint_index(frame).map(Some).ok_or_else(|| {
            ModelError::invalid(
                what,
                field,
                format!("{frame:?} is neither \"base\" nor a joint"),
            )
        })
    }
}

/// One revolute joint of a resolved model.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Joint name.
    pub name: String,
    /// Unit rotation axis in the joint's own frame.
    pub axis: Vector3<f64>,
    /// Translation from the previous joint's frame (m).
    pub offset: Vector3<f64>,
    /// Lower end of the range (rad).
    pub lower: f64,
    /// Upper end of the range (rad).
    pub upper: f64,
    /// Strength curves of both torque directions.
    pub strength: JointStrength,
}

/// A segment of a resolved model, for reporting and export.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Segment name.
    pub name: String,
    /// The joint whose frame carries it.
    pub joint: usize,
    /// Unit vector proximal to distal, joint frame.
    pub direction: Vector3<f64>,
    /// Length (m).
    pub length: f64,
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the joint frame.
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, joint-frame axes.
    pub inertia: Matrix3<f64>,
    /// Where its inertia comes from.
    pub source: String,
}

/// Everything moving with one joint frame, combined (segments and a hand load).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct BodyInertial {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass in the joint frame (m).
    pub com: Vector3<f64>,
    /// Inertia about the centre of mass, joint-frame axes (kg m^2).
    pub inertia: Matrix3<f64>,
}

/// A point fixed in a joint frame (or the base).
#[derive(Clone, Debug, PartialEq)]
pub struct Landmark {
    /// Landmark name.
    pub name: String,
    /// `None` = the base frame.
    pub joint: Option<usize>,
    /// Point in that frame (m).
    pub point: Vector3<f64>,
}

/// A resolved [`AxisSpec`].
#[derive(Clone, Debug, PartialEq)]
pub struct BodyAxis {
    /// Axis name.
    pub name: String,
    /// `None` = the base frame.
    pub joint: Option<usize>,
    /// Unit vector in the joint frame.
    pub vector: Vector3<f64>,
}

/// An immutable, subject-specific arm model.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Model name.
    pub name: String,
    /// Which arm.
    pub side: Side,
    /// Where the model comes from.
    pub source: String,
    /// Joints, proximal to distal.
    pub joints: Vec<Joint>,
    /// Segments, for reporting and export.
    pub segments: Vec<Segment>,
    /// Landmarks; `hand` is the task point.
    pub landmarks: Vec<Landmark>,
    /// Marker-measured directions.
    pub axes: Vec<BodyAxis>,
    /// One combined inertial per joint (zero mass for the dummy links).
    pub bodies: Vec<BodyInertial>,
    /// Point mass (kg) held at the hand landmark.
    pub hand_load_kg: f64,
    /// Name of the strength profile.
    pub strength_profile: String,
    /// Where the strength profile comes from.
    pub strength_source: String,
    /// Factor on every tau_max (lean body mass relative to the source subject, or set).
    pub strength_scale: f64,
    /// Index of the `hand` landmark (the task point).
    pub hand: usize,
}

impl Model {
    /// The default right arm for the default subject and strength profile.
    pub fn default_right_arm() -> Result<Model, ModelError> {
        Model::build(
            &ModelSpec::right_arm()?,
            &Subject::default(),
            &StrengthProfile::default_profile()?,
        )
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// Joint names, proximal to distal.
    pub fn joint_names(&self) -> Vec<String> {
        self.joints.iter().map(|j| j.name.clone()).collect()
    }

    /// Index of the landmark named `name`.
    pub fn landmark(&self, name: &str) -> Option<usize> {
        self.landmarks.iter().position(|l| l.name == name)
    }

    /// Index of the axis named `name`.
    pub fn axis(&self, name: &str) -> Option<usize> {
        self.axes.iter().position(|a| a.name == name)
    }

    /// The segment named `name`.
    pub fn segment(&self, name: &str) -> Option<&Segment> {
        self.segments.iter().find(|s| s.name == name)
    }

    /// Sum of the segment lengths from the shoulder to the hand landmark.
    pub fn reach(&self) -> f64 {
        self.segments.iter().map(|s| s.length).sum()
    }

    /// Resolves `spec` for `subject` with strength from `profile`, validating everything:
    /// the joints' names, then the segments, joints, landmarks and axes in turn, then one
    /// inertial per joint.
    pub fn build(
        spec: &ModelSpec,
        subject: &Subject,
        profile: &StrengthProfile,
    ) -> Result<Model, ModelError> {
        let what = format!("model {}", spec.name);
        let what = what.as_str();
        subject.validate("subject")?;
        profile.validate(&format!("strength profile {}", profile.name))?;
        let table = DeLeva::embedded()?;
        check_joint_names(spec, what)?;
        let scale = profile.scale_for(subject);
        let segments = build_segments(spec, subject, table, what)?;
        let joints = build_joints(spec, profile, &segments, scale, what)?;
        let landmarks = build_landmarks(spec, &segments, what)?;
        let hand = hand_landmark(&landmarks, what)?;
        let axes = build_axes(spec, what)?;
        let bodies = joint_bodies(spec.joints.len(), &segments, &landmarks[hand], subject);
        Ok(Model {
            name: spec.name.clone(),
            side: spec.side,
            source: spec.source.clone(),
            joints,
            segments,
            landmarks,
            axes,
            bodies,
            hand_load_kg: subject.hand_load_kg,
            strength_profile: profile.name.clone(),
            strength_source: profile.source.clone(),
            strength_scale: scale,
            hand,
        })
    }
}

/// 1 to `MAX_DOF` joints, each named, uniquely, and none "base".
fn check_joint_names(spec: &ModelSpec, what: &str) -> Result<(), ModelError> {
    let n = spec.joints.len();
    if n == 0 || n > MAX_DOF {
        return Err(ModelError::invalid(
            what,
            "joints",
            format!("has {n} joints; 1 to {MAX_DOF} are supported"),
        ));
    }
    for (i, j) in spec.joints.iter().enumerate() {
        if j.name.is_empty() || spec.joints[..i].iter().any(|o| o.name == j.name) {
            return Err(ModelError::invalid(
                what,
                format!("joints[{i}].name"),
                format!("{:?} is empty or repeated", j.name),
            ));
        }
        if j.name == "base" {
            return Err(ModelError::invalid(
                what,
                format!("joints[{i}].name"),
                "\"base\" is reserved for the base frame",
            ));
        }
    }
    Ok(())
}

/// The segments with their lengths and inertials; every length the subject gives must name
/// one of them.
fn build_segments(
    spec: &ModelSpec,
    subject: &Subject,
    table: &DeLeva,
    what: &str,
) -> Result<Vec<Segment>, ModelError> {
    let mut segments = Vec::new();
    for (i, s) in spec.segments.iter().enumerate() {
        let field = |f: &str| format!("segments[{i}] ({}).{f}", s.name);
        if spec.segments[..i].iter().any(|o| o.name == s.name) {
            return Err(ModelError::invalid(what, field("name"), "is repeated"));
        }
        let joint = spec.joint_index(&s.frame).ok_or_else(|| {
            ModelError::invalid(
                what,
                field("frame"),
                format!("no joint named {:?}", s.frame),
            )
        })?;
        let direction = unit(&s.direction).ok_or_else(|| {
            ModelError::invalid(
                what,
                field("direction"),
                format!("{:?} is not a unit vector", s.direction),
            )
        })?;
        let (length, inertial, source) = match &s.inertia {
            InertiaSpec::DeLeva { deleva } => {
                deleva_segment(s, deleva, subject, table, what, &field)?
            }
            InertiaSpec::Explicit {
                mass_fraction,
                com_fraction,
                radii,
                source,
            } => {
                let fractions = (*mass_fraction, *com_fraction, radii);
                explicit_segment(s, fractions, source, subject, what, &field)?
            }
        };
        if !(length.is_finite() && length > 0.0) {
            return Err(ModelError::invalid(
                what,
                field("length_m"),
                format!("{length} is not a length"),
            ));
        }
        segments.push(Segment {
            name: s.name.clone(),
            joint,
            direction,
            length,
            mass: inertial.mass,
            com: direction * inertial.com,
            inertia: principal_inertia(&direction, &inertial.moments),
            source,
        });
    }
    for name in subject.segment_lengths.keys() {
        if !segments.iter().any(|s| &s.name == name) {
            let names: Vec<&str> = segments.iter().map(|s| s.name.as_str()).collect();
            return Err(ModelError::invalid(
                "subject",
                format!("segment_lengths.{name}"),
                format!("the model has no such segment; it has {names:?}"),
            ));
        }
    }
    Ok(segments)
}

/// A de Leva segment's length (the subject's, the spec's, or de Leva's from the stature),
/// inertial and source.
fn deleva_segment(
    s: &SegmentSpec,
    deleva: &str,
    subject: &Subject,
    table: &DeLeva,
    what: &str,
    field: &dyn Fn(&str) -> String,
) -> Result<(f64, SegmentInertial, String), ModelError> {
    let row = table.row(deleva, subject.sex).ok_or_else(|| {
        let names: Vec<&str> = table.segment_names().collect();
        ModelError::invalid(
            what,
            field("inertia.deleva"),
            format!("{deleva:?} is not one of {names:?}"),
        )
    })?;
    let length = subject
        .segment_lengths
        .get(&s.name)
        .copied()
        .or(s.length_m)
        .unwrap_or_else(|| deleva_length(table, row, subject));
    let si = deleva_inertial(row, subject.mass_kg, length);
    Ok((
        length,
        si,
        format!(
            "{} ({} {}, {deleva})",
            table.source,
            subject.sex.as_str(),
            "row"
        ),
    ))
}

/// An explicit segment's length (the subject's or the spec's: one is needed), inertial from
/// its fractions `(mass, com, radii)`, and source.
fn explicit_segment(
    s: &SegmentSpec,
    (mass_fraction, com_fraction, radii): (f64, f64, &[f64; 3]),
    source: &str,
    subject: &Subject,
    what: &str,
    field: &dyn Fn(&str) -> String,
) -> Result<(f64, SegmentInertial, String), ModelError> {
    let length = subject
        .segment_lengths
        .get(&s.name)
        .copied()
        .or(s.length_m)
        .ok_or_else(|| {
            ModelError::invalid(
                what,
                field("length_m"),
                "an explicit inertia needs a length (here or in the subject)",
            )
        })?;
    let ok = |x: f64| x.is_finite() && x >= 0.0;
    if !(ok(mass_fraction)
        && mass_fraction < 1.0
        && ok(com_fraction)
        && radii.iter().all(|r| ok(*r)))
    {
        return Err(ModelError::invalid(
            what,
            field("inertia"),
            "fractions must be finite and non-negative",
        ));
    }
    let row = crate::subject::DeLevaRow {
        length_mm: length * 1e3,
        mass: mass_fraction,
        com: com_fraction,
        r_sag: radii[0],
        r_trans: radii[1],
        r_long: radii[2],
    };
    Ok((
        length,
        deleva_inertial(&row, subject.mass_kg, length),
        source.to_string(),
    ))
}

/// A segment's inertia tensor from its principal moments `[i_ap, i_ml, i_long]` about its
/// principal axes at the zero posture: antero-posterior (base x), medio-lateral, long.
fn principal_inertia(direction: &Vector3<f64>, moments: &[f64; 3]) -> Matrix3<f64> {
    let direction = *direction;
    let ap0 = Vector3::x() - direction * direction.x;
    let ap = if ap0.norm() > 1e-6 {
        ap0.normalize()
    } else {
        Vector3::y()
    };
    let ml = direction.cross(&ap);
    let [i_ap, i_ml, i_long] = *moments;
    ap * ap.transpose() * i_ap
        + ml * ml.transpose() * i_ml
        + direction * direction.transpose() * i_long
}

/// The joints: axis, offset (fixed, or along the previous joint's segment), range and strength.
fn build_joints(
    spec: &ModelSpec,
    profile: &StrengthProfile,
    segments: &[Segment],
    scale: f64,
    what: &str,
) -> Result<Vec<Joint>, ModelError> {
    let mut joints = Vec::with_capacity(spec.joints.len());
    for (i, j) in spec.joints.iter().enumerate() {
        let field = |f: &str| format!("joints[{i}] ({}).{f}", j.name);
        let axis = unit(&j.axis).ok_or_else(|| {
            ModelError::invalid(
                what,
                field("axis"),
                format!("{:?} is not a unit vector", j.axis),
            )
        })?;
        let offset = joint_offset(i, j, segments, what, &field)?;
        let [lo, hi] = j.range_deg;
        if !(lo.is_finite() && hi.is_finite() && lo < hi && lo >= -360.0 && hi <= 360.0) {
            return Err(ModelError::invalid(
                what,
                field("range_deg"),
                format!("[{lo}, {hi}] is not a range in degrees"),
            ));
        }
        let curve = |d: Direction| -> Result<StrengthCurve, ModelError> {
            let e = profile.entry(&j.name, d).ok_or_else(|| {
                ModelError::invalid(
                    &format!("strength profile {}", profile.name),
                    "entries",
                    format!(
                        "no entry for joint {:?} direction {:?}; each DOF needs both directions",
                        j.name, d
                    ),
                )
            })?;
            Ok(StrengthCurve::from_entry(e, scale))
        };
        joints.push(Joint {
            name: j.name.clone(),
            axis,
            offset,
            lower: lo.to_radians(),
            upper: hi.to_radians(),
            strength: JointStrength {
                positive: curve(Direction::Positive)?,
                negative: curve(Direction::Negative)?,
            },
        });
    }
    Ok(joints)
}

/// Joint `i`'s offset from the previous joint's frame: none, a fixed vector, or the length of
/// a segment hanging from the previous joint.
fn joint_offset(
    i: usize,
    j: &JointSpec,
    segments: &[Segment],
    what: &str,
    field: &dyn Fn(&str) -> String,
) -> Result<Vector3<f64>, ModelError> {
    Ok(match &j.offset {
        None => Vector3::zeros(),
        Some(OffsetSpec::Fixed(v)) => {
            if v.iter().any(|x| !x.is_finite()) {
                return Err(ModelError::invalid(what, field("offset"), "must be finite"));
            }
            Vector3::from(*v)
        }
        Some(OffsetSpec::Segment(name)) => {
            let seg = segments.iter().find(|s| &s.name == name).ok_or_else(|| {
                ModelError::invalid(what, field("offset"), format!("no segment named {name:?}"))
            })?;
            if i == 0 || seg.joint != i - 1 {
                return Err(ModelError::invalid(
                    what,
                    field("offset"),
                    format!(
                        "segment {name:?} must hang from the previous joint to give this joint's offset"
                    ),
                ));
            }
            seg.direction * seg.length
        }
    })
}

/// The landmarks: each in a frame, at a point, optionally moved to the end of a segment.
fn build_landmarks(
    spec: &ModelSpec,
    segments: &[Segment],
    what: &str,
) -> Result<Vec<Landmark>, ModelError> {
    let mut landmarks = Vec::new();
    for (i, l) in spec.landmarks.iter().enumerate() {
        let field = |f: &str| format!("landmarks[{i}] ({}).{f}", l.name);
        if spec.landmarks[..i].iter().any(|o| o.name == l.name) {
            return Err(ModelError::invalid(what, field("name"), "is repeated"));
        }
        let joint = spec.frame_joint(&l.frame, what, field("frame"))?;
        let mut point = Vector3::from(l.point.unwrap_or([0.0; 3]));
        if point.iter().any(|x| !x.is_finite()) {
            return Err(ModelError::invalid(what, field("point"), "must be finite"));
        }
        if let Some(name) = &l.along {
            let seg = segments.iter().find(|s| &s.name == name).ok_or_else(|| {
                ModelError::invalid(what, field("along"), format!("no segment named {name:?}"))
            })?;
            if Some(seg.joint) != joint {
                return Err(ModelError::invalid(
                    what,
                    field("along"),
                    format!("segment {name:?} is not in frame {:?}", l.frame),
                ));
            }
            point += seg.direction * seg.length;
        }
        landmarks.push(Landmark {
            name: l.name.clone(),
            joint,
            point,
        });
    }
    Ok(landmarks)
}

/// The task point: the landmark named "hand", which must move with a joint.
fn hand_landmark(landmarks: &[Landmark], what: &str) -> Result<usize, ModelError> {
    let hand = landmarks
        .iter()
        .position(|l| l.name == "hand")
        .ok_or_else(|| {
            ModelError::invalid(
                what,
                "landmarks",
                "needs a landmark named \"hand\" (the task point)",
            )
        })?;
    if landmarks[hand].joint.is_none() {
        return Err(ModelError::invalid(
            what,
            "landmarks (hand).frame",
            "the hand must move with a joint",
        ));
    }
    Ok(hand)
}

/// The measured axes (at most `MAX_AXES`), each a unit vector in a frame.
fn build_axes(spec: &ModelSpec, what: &str) -> Result<Vec<BodyAxis>, ModelError> {
    if spec.axes.len() > MAX_AXES {
        return Err(ModelError::invalid(
            what,
            "axes",
            format!("has {}; at most {MAX_AXES} are supported", spec.axes.len()),
        ));
    }
    let mut axes = Vec::with_capacity(spec.axes.len());
    for (i, a) in spec.axes.iter().enumerate() {
        let field = |f: &str| format!("axes[{i}] ({}).{f}", a.name);
        if spec.axes[..i].iter().any(|o| o.name == a.name) {
            return Err(ModelError::invalid(what, field("name"), "is repeated"));
        }
        let joint = spec.frame_joint(&a.frame, what, field("frame"))?;
        let vector = unit(&a.vector)
            .ok_or_else(|| ModelError::invalid(what, field("vector"), "must be a unit vector"))?;
        axes.push(BodyAxis {
            name: a.name.clone(),
            joint,
            vector,
        });
    }
    Ok(axes)
}

/// One inertial per joint of `n`: its segments plus, on the hand's joint, the hand load.
fn joint_bodies(
    n: usize,
    segments: &[Segment],
    hand: &Landmark,
    subject: &Subject,
) -> Vec<BodyInertial> {
    let mut bodies = vec![BodyInertial::default(); n];
    for s in segments {
        bodies[s.joint] = combine(
            &bodies[s.joint],
            &BodyInertial {
                mass: s.mass,
                com: s.com,
                inertia: s.inertia,
            },
        );
    }
    if subject.hand_load_kg > 0.0
        && let Some(j) = hand.joint
    {
        bodies[j] = combine(
            &bodies[j],
            &BodyInertial {
                mass: subject.hand_load_kg,
                com: hand.point,
                inertia: Matrix3::zeros(),
            },
        );
    }
    bodies
}

fn unit(v: &[f64; 3]) -> Option<Vector3<f64>> {
    let v = Vector3::from(*v);
    let n = v.norm();
    (n.is_finite() && (n - 1.0).abs() < 1e-6).then(|| v / n)
}

/// Two rigid bodies in one frame as one (parallel-axis theorem).
fn combine(a: &BodyInertial, b: &BodyInertial) -> BodyInertial {
    let mass = a.mass + b.mass;
    if mass <= 0.0 {
        return BodyInertial::default();
    }
    let com = (a.com * a.mass + b.com * b.mass) / mass;
    let shift = |m: f64, r: Vector3<f64>| -> Matrix3<f64> {
        let s = skew(&r);
        -(s * s) * m
    };
    let inertia = a.inertia + shift(a.mass, a.com - com) + b.inertia + shift(b.mass, b.com - com);
    BodyInertial { mass, com, inertia }
}
