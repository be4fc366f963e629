//! Built-in marker sets: which of them a recording's marker names follow, for which arm(s),
//! and the landmark map that gives.
//!
//! Matching ignores case and a `Subject:` prefix (`Derrick:rsho` is Plug-in Gait's `RSHO`);
//! sided sets accept their documented side prefixes (the ISB names also `R_`, `r`, `Right`,
//! `R.`, ...). A set *fits* an arm when every marker of its required landmarks (shoulder,
//! elbow, wrist, hand) is there. When several sets fit, the one with the most of its markers
//! found wins; on a tie the one missing fewest, then the first in [`Preset::ALL`]. Within the
//! winner, each arm that fits is reported ([`Detection::arms`], right before left); convert
//! solves one of them ([`Detection::arm`]: the one `--side` names).
//!
//! The maps built here name the recording's own labels (their case and, where a bare name is
//! not unique, their subject prefix), so [`crate::setup::landmarks::resolve`], which is
//! case-sensitive for hand-written maps, finds them as detected.

use crate::setup::landmarks::{
    Labels, LandmarkError, MarkerMap, MarkerRole, Side, side_name, strip_prefix,
};
use std::fmt;

/// Built-in marker sets (their sources are named beside their definitions below).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Preset {
    /// Vicon Plug-in Gait upper body, both sides: RSHO, RELB, RWRA+RWRB, RFIN (RUPA, RFRA
    /// extra), trunk C7, T10, CLAV (ij), STRN (px).
    PlugInGait,
    /// ISB (Wu et al. 2005) / CAST anatomical landmarks as labelled for Qualisys and Visual3D:
    /// acromion, epicondyles, styloids, 2nd and 5th metacarpal heads, C7, T8, IJ, PX.
    IsbCast,
    /// OptiTrack Motive's conventional skeleton names: RShoulderTop, RElbowOut,
    /// RWristOut+RWristIn, RHandOut; BackTop, Chest.
    MotiveConventional,
    /// The UE_ADL database's TRC export (one arm per file, side not in the names).
    UeAdl,
    /// The UE_ADL protocol's own names, both arms: RGTH, RLEP, RMEP, RSPR, RSPU, RFB,
    /// RHAN1..4, STRN.
    UeAdlProtocol,
    /// The pyomeca box-transfer trial (right arm): ACRO_tip, EPICl+EPICm, STYLr+STYLu,
    /// INDEX+LASTC, hand frame INDEX+LASTC+MEDH+LATH; trunk T1, T10, STER, XIPH.
    PyomecaBoxTransfer,
}

/// A marker: its accepted spellings after the side prefix (the first is the one shown).
type Spell = &'static [&'static str];

struct Def {
    name: &'static str,
    /// Where the names come from (shown by `inspect`).
    source: &'static str,
    /// Side prefixes (right, left), compared ignoring case; `None`: the names carry no side.
    prefixes: Option<(&'static [&'static str], &'static [&'static str])>,
    /// For a set without side prefixes: the arm it is on, if the set says.
    fixed_side: Option<Side>,
    /// The arm's landmarks and their markers (side-prefixed when the set has prefixes).
    arm: &'static [(MarkerRole, &'static [Spell])],
    /// The arm's markers that make no landmark: counted and reported, not mapped.
    extra: &'static [Spell],
    /// Markers without a side (the trunk).
    trunk: &'static [(MarkerRole, &'static [Spell])],
}

const R_L: Option<(&[&str], &[&str])> = Some((&["R"], &["L"]));

// Vicon, "Plug-in Gait Reference Guide" and "Upper body modeling with Plug-in Gait" (Nexus
// documentation, docs.vicon.com): C7, T10, CLAV (jugular notch), STRN (xiphoid), RSHO
// (acromio-clavicular joint), RUPA, RELB (lateral epicondyle), RFRA, RWRA / RWRB (wrist bar
// thumb / pinkie side), RFIN (just below the 2nd knuckle); the same with L. RFRM is the
// forearm marker's other spelling (the shipped OptiTrack export of the set writes it).
const PIG: Def = Def {
    name: "plug-in-gait",
    source: "Vicon Plug-in Gait upper body (Plug-in Gait Reference Guide)",
    prefixes: R_L,
    fixed_side: None,
    arm: &[
        (MarkerRole::Shoulder, &[&["SHO"]]),
        (MarkerRole::Elbow, &[&["ELB"]]),
        (MarkerRole::Wrist, &[&["WRA"], &["WRB"]]),
        (MarkerRole::Hand, &[&["FIN"]]),
        (MarkerRole::WristAxis, &[&["WRA"], &["WRB"]]),
    ],
    extra: &[&["UPA"], &["FRA", "FRM"]],
    trunk: &[
        (MarkerRole::C7, &[&["C7"]]),
        (MarkerRole::T8, &[&["T10"]]),
        (MarkerRole::Ij, &[&["CLAV"]]),
        (MarkerRole::Px, &[&["STRN"]]),
    ],
};

// Wu et al. 2005, "ISB recommendation on definitions of joint coordinate systems ... Part II:
// shoulder, elbow, wrist and hand", J Biomech 38:981-992: AC (acromioclavicular joint), EL / EM
// (lateral / medial epicondyle), RS / US (radial / ulnar styloid), C7, T8, IJ, PX; Cappozzo et
// al. 1995, "Position and orientation in space of bones during movement: anatomical frame
// definition and determination" (CAST), Clin Biomech 10:171-178, for calibrating them. The
// second spellings are Van Sint Jan's (2007, "Color Atlas of Skeletal Landmark Definitions"):
// CAJ, HLE, HME, RSP, USP, HM2, HM5, CV7, TV8, SJN, SXS, as Qualisys's marker sets and
// OptiTrack's Biomech (57) set label them (Visual3D wiki, "OptiTrack Biomech (57) Marker
// Set"); the rest are the spellings labs write out.
const AC: Spell = &["AC", "CAJ", "ACR", "ACRO", "ACROMION"];
const EL: Spell = &["EL", "HLE", "LE", "LEL", "LHE", "EPL", "LATEPI"];
const EM: Spell = &["EM", "HME", "ME", "MEL", "MHE", "EPM", "MEDEPI"];
const RS: Spell = &["RS", "RSP", "RSTY", "RADSTY"];
const US: Spell = &["US", "USP", "USTY", "ULNSTY"];
const MH2: Spell = &["MH2", "HM2", "MC2", "MCP2", "MET2"];
const MH5: Spell = &["MH5", "HM5", "MC5", "MCP5", "MET5"];
const ISB: Def = Def {
    name: "isb-cast",
    source: "ISB (Wu et al. 2005, J Biomech 38:981) / CAST (Cappozzo et al. 1995) anatomical \
             landmarks, Qualisys and Visual3D labels",
    prefixes: Some((
        &["R", "R_", "R.", "R-", "RIGHT", "RIGHT_"],
        &["L", "L_", "L.", "L-", "LEFT", "LEFT_"],
    )),
    fixed_side: None,
    arm: &[
        (MarkerRole::Shoulder, &[AC]),
        (MarkerRole::Elbow, &[EL]),
        (MarkerRole::Wrist, &[RS, US]),
        (MarkerRole::Hand, &[MH2, MH5]),
        (MarkerRole::ElbowAxis, &[EL, EM]),
        (MarkerRole::WristAxis, &[RS, US]),
    ],
    extra: &[],
    trunk: &[
        (MarkerRole::C7, &[&["C7", "CV7"]]),
        (MarkerRole::T8, &[&["T8", "TV8"]]),
        (MarkerRole::Ij, &[&["IJ", "SJN"]]),
        (MarkerRole::Px, &[&["PX", "SXS"]]),
    ],
};

// OptiTrack Motive documentation, skeleton marker sets ("Skeleton Tracking", the Conventional
// / Baseline upper- and full-body marker placement pages): RShoulderTop, RShoulderBack,
// RUArmHigh, RElbowOut, RWristOut, RWristIn, RHandOut (and L...), BackTop ("on the spine right
// below the neck": C7), Chest ("the center of the sternum, about 5 cm below where the neck
// starts": the nearest to IJ), BackLeft, BackRight. No wrist axis: the pages do not say which
// wrist marker is the radial one.
const MOTIVE: Def = Def {
    name: "motive-conventional",
    source: "OptiTrack Motive conventional upper-body skeleton markers",
    prefixes: R_L,
    fixed_side: None,
    arm: &[
        (MarkerRole::Shoulder, &[&["SHOULDERTOP"]]),
        (MarkerRole::Elbow, &[&["ELBOWOUT"]]),
        (MarkerRole::Wrist, &[&["WRISTOUT"], &["WRISTIN"]]),
        (MarkerRole::Hand, &[&["HANDOUT"]]),
    ],
    extra: &[&["SHOULDERBACK"], &["UARMHIGH"]],
    trunk: &[
        (MarkerRole::C7, &[&["BACKTOP"]]),
        (MarkerRole::Ij, &[&["CHEST"]]),
    ],
};

// The UE_ADL database (GitHub MiaH-kin/UE_ADLdatabase, README; tests/data/README.md) as its TRC
// export names one arm per file: the map its README suggests (the side is the trial's, from
// --side).
const UE_ADL: Def = Def {
    name: "ue-adl",
    source: "UE_ADL database TRC export (MiaH-kin/UE_ADLdatabase README), one arm per file",
    prefixes: None,
    fixed_side: None,
    arm: &[
        (MarkerRole::Shoulder, &[&["SHOULDER"]]),
        (MarkerRole::Elbow, &[&["ELBOW_LAT"]]),
        (MarkerRole::Wrist, &[&["WRIST_RAD"], &["WRIST_ULN"]]),
        (MarkerRole::Hand, &[&["HAND"]]),
        (MarkerRole::Ij, &[&["STERNUM"]]),
        (MarkerRole::ElbowAxis, &[&["ELBOW_LAT"], &["ELBOW_MED"]]),
        (MarkerRole::WristAxis, &[&["WRIST_RAD"], &["WRIST_ULN"]]),
        (
            MarkerRole::HandFrame,
            &[
                &["HAND_CLUSTER1"],
                &["HAND_CLUSTER2"],
                &["HAND_CLUSTER3"],
                &["HAND_CLUSTER4"],
            ],
        ),
    ],
    extra: &[&["FINGERTIP"]],
    trunk: &[],
};

// The same database's protocol names (its README; the two-armed trials of
// ue_adl_dev/both_arms): RGTH (greater tuberosity), RLEP / RMEP (epicondyles), RSPR / RSPU
// (styloids), RFB (finger base), RFTP (fingertip), RHAN1..4 (hand cluster), the same with L,
// and STRN, which the TRC export calls STERNUM and maps to ij.
const UE_ADL_PROTOCOL: Def = Def {
    name: "ue-adl-protocol",
    source: "UE_ADL protocol marker names (MiaH-kin/UE_ADLdatabase README), both arms",
    prefixes: R_L,
    fixed_side: None,
    arm: &[
        (MarkerRole::Shoulder, &[&["GTH"]]),
        (MarkerRole::Elbow, &[&["LEP"]]),
        (MarkerRole::Wrist, &[&["SPR"], &["SPU"]]),
        (MarkerRole::Hand, &[&["FB"]]),
        (MarkerRole::ElbowAxis, &[&["LEP"], &["MEP"]]),
        (MarkerRole::WristAxis, &[&["SPR"], &["SPU"]]),
        (
            MarkerRole::HandFrame,
            &[&["HAN1"], &["HAN2"], &["HAN3"], &["HAN4"]],
        ),
    ],
    extra: &[&["FTP"]],
    trunk: &[(MarkerRole::Ij, &[&["STRN"]])],
};

// The pyomeca box-transfer trial (GitHub pyomeca/pyomeca, tests/data/markers_analogs.c3d; see
// tests/data/README.md): its own labels, right arm.
const PYOMECA: Def = Def {
    name: "pyomeca-box-transfer",
    source: "pyomeca box-transfer trial (pyomeca/pyomeca tests/data), right arm",
    prefixes: None,
    fixed_side: Some(Side::Right),
    arm: &[
        (MarkerRole::Shoulder, &[&["ACRO_tip"]]),
        (MarkerRole::Elbow, &[&["EPICl"], &["EPICm"]]),
        (MarkerRole::Wrist, &[&["STYLr"], &["STYLu"]]),
        (MarkerRole::Hand, &[&["INDEX"], &["LASTC"]]),
        (MarkerRole::C7, &[&["T1"]]),
        (MarkerRole::T8, &[&["T10"]]),
        (MarkerRole::Ij, &[&["STER"]]),
        (MarkerRole::Px, &[&["XIPH"]]),
        (MarkerRole::ElbowAxis, &[&["EPICl"], &["EPICm"]]),
        (MarkerRole::WristAxis, &[&["STYLr"], &["STYLu"]]),
        (
            MarkerRole::HandFrame,
            &[&["INDEX"], &["LASTC"], &["MEDH"], &["LATH"]],
        ),
    ],
    extra: &[],
    trunk: &[],
};

/// One arm of a preset found in a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArmMatch {
    /// The arm, when the names (or the set) say; `None`: a one-arm set whose names carry no
    /// side (convert takes `--side`).
    pub side: Option<Side>,
    /// The landmark map in the recording's own labels (a marker of an optional landmark that
    /// is absent keeps the set's name, so `resolve` warns that it is left out).
    pub map: MarkerMap,
    /// The set's markers of this arm (and the trunk's) found, as labelled in the recording.
    pub found: Vec<String>,
    /// Those the recording lacks, as the set names them (with this arm's prefix).
    pub missing: Vec<String>,
}

/// The preset a recording's marker names follow, and every arm of it they fit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Detection {
    /// The set.
    pub preset: Preset,
    /// The arms that fit (every marker of the required landmarks found): right before left;
    /// never empty.
    pub arms: Vec<ArmMatch>,
}

impl Detection {
    /// The arm convert solves by default: the first (the right when both fit).
    pub fn default_arm(&self) -> &ArmMatch {
        // `arms` is never empty (see `evaluate`); index 0 exists.
        &self.arms[0]
    }

    /// The default arm's map.
    pub fn map(&self) -> MarkerMap {
        self.default_arm().map.clone()
    }

    /// The arm `side` names: that side's match, or the one-arm match whose names carry no
    /// side. An error when the set was found for the other arm only.
    pub fn arm(&self, side: Side) -> Result<&ArmMatch, LandmarkError> {
        self.arms
            .iter()
            .find(|a| a.side == Some(side))
            .or_else(|| self.arms.iter().find(|a| a.side.is_none()))
            .ok_or_else(|| LandmarkError::OtherArmOnly {
                preset: self.preset.name().to_string(),
                wanted: side,
                found: self.arms.iter().filter_map(|a| a.side).collect(),
            })
    }

    /// "right arm", "right and left arms", "one arm (side not in the names)".
    pub fn arms_text(&self) -> String {
        let sides: Vec<&str> = self
            .arms
            .iter()
            .filter_map(|a| a.side.map(side_name))
            .collect();
        match sides.as_slice() {
            [] => "one arm (side not in the names: convert takes --side)".into(),
            [s] => format!("{s} arm"),
            _ => format!("{} arms", sides.join(" and ")),
        }
    }
}

/// One arm of one preset, evaluated against the labels.
struct Candidate {
    side: Option<Side>,
    fits: bool,
    map: MarkerMap,
    found: Vec<String>,
    missing: Vec<String>,
    /// Required markers absent (for a near miss).
    missing_required: Vec<String>,
    /// Required markers present.
    found_required: usize,
    /// The `--map` that would do, from the markers found (`MARKER` where none is).
    suggestion: String,
    ambiguous: Option<LandmarkError>,
}

impl Preset {
    /// Every built-in preset, in the order that breaks ties.
    pub const ALL: [Preset; 6] = [
        Preset::PlugInGait,
        Preset::IsbCast,
        Preset::MotiveConventional,
        Preset::UeAdl,
        Preset::UeAdlProtocol,
        Preset::PyomecaBoxTransfer,
    ];

    fn def(self) -> &'static Def {
        match self {
            Preset::PlugInGait => &PIG,
            Preset::IsbCast => &ISB,
            Preset::MotiveConventional => &MOTIVE,
            Preset::UeAdl => &UE_ADL,
            Preset::UeAdlProtocol => &UE_ADL_PROTOCOL,
            Preset::PyomecaBoxTransfer => &PYOMECA,
        }
    }

    /// The preset's name, as `--preset` takes it.
    pub fn name(self) -> &'static str {
        self.def().name
    }

    /// The marker-set document or standard its names come from.
    pub fn source(self) -> &'static str {
        self.def().source
    }

    /// By [`Preset::name`] (ASCII case-insensitive), optionally with `-right` or `-left`
    /// (`plug-in-gait-left`): the preset and the arm named.
    pub fn parse(name: &str) -> Result<(Preset, Option<Side>), LandmarkError> {
        let n = name.trim().to_ascii_lowercase();
        let (base, side) = if let Some(b) = n.strip_suffix("-right") {
            (b, Some(Side::Right))
        } else if let Some(b) = n.strip_suffix("-left") {
            (b, Some(Side::Left))
        } else {
            (n.as_str(), None)
        };
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == base)
            .map(|p| (p, side))
            .ok_or_else(|| LandmarkError::UnknownPreset {
                name: name.to_string(),
                known: Preset::ALL
                    .iter()
                    .map(|p| p.name())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The preset's map for `side` in its own spellings (the first of each marker, with the
    /// first side prefix); a set without sides ignores `side`.
    pub fn map(self, side: Side) -> MarkerMap {
        let d = self.def();
        let prefix = match (d.prefixes, side) {
            (None, _) => "",
            (Some((r, _)), Side::Right) => r[0],
            (Some((_, l)), Side::Left) => l[0],
        };
        let mut map = MarkerMap::default();
        for (role, markers) in d.arm {
            let names = markers
                .iter()
                .map(|s| format!("{prefix}{}", s[0]))
                .collect();
            map.set_unchecked(*role, names);
        }
        for (role, markers) in d.trunk {
            map.set_unchecked(*role, markers.iter().map(|s| s[0].to_string()).collect());
        }
        map
    }

    /// The preset that `marker_names` follow best (module docs: fit, most complete, ties),
    /// with every arm it fits.
    pub fn detect<S: AsRef<str>>(marker_names: &[S]) -> Result<Detection, LandmarkError> {
        detect_among(&Preset::ALL, marker_names)
    }

    /// This preset's arms in `marker_names`; an error naming what is missing when none fits.
    pub fn find<S: AsRef<str>>(self, marker_names: &[S]) -> Result<Detection, LandmarkError> {
        detect_among(&[self], marker_names)
    }

    fn evaluate(self, labels: &Labels<'_>) -> Vec<Candidate> {
        let d = self.def();
        let sides: Vec<(Option<Side>, &[&str])> = match d.prefixes {
            None => vec![(d.fixed_side, &[""][..])],
            Some((r, l)) => vec![(Some(Side::Right), r), (Some(Side::Left), l)],
        };
        sides
            .into_iter()
            .map(|(side, prefixes)| candidate(d, side, prefixes, labels))
            .collect()
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What one marker of a set is in the recording.
enum Hit {
    /// The label's index and the set's side prefix it was written with.
    Found(usize, String),
    Absent,
    Ambiguous(Vec<usize>),
}

fn find_marker(labels: &Labels<'_>, prefixes: &[&str], spell: Spell) -> Hit {
    let mut hits: Vec<(usize, &str)> = Vec::new();
    for (i, l) in labels.full.iter().enumerate() {
        let bare = strip_prefix(l);
        let matched = prefixes.iter().find(|p| {
            let (Some(head), Some(tail)) = (bare.get(..p.len()), bare.get(p.len()..)) else {
                return false;
            };
            head.eq_ignore_ascii_case(p) && spell.iter().any(|s| tail.eq_ignore_ascii_case(s))
        });
        if let Some(n) = matched
            && !hits.iter().any(|&(j, _)| j == i)
        {
            hits.push((i, n));
        }
    }
    match hits.as_slice() {
        [] => Hit::Absent,
        [(i, p)] => Hit::Found(*i, p.to_string()),
        _ => Hit::Ambiguous(hits.iter().map(|&(i, _)| i).collect()),
    }
}

fn candidate(d: &Def, side: Option<Side>, prefixes: &[&str], labels: &Labels<'_>) -> Candidate {
    // Each distinct marker once (a marker may make several landmarks): its hit.
    let mut hits: Vec<(&'static str, bool, Hit)> = Vec::new();
    let look = |spell: Spell, sided: bool, hits: &mut Vec<(&'static str, bool, Hit)>| {
        if !hits.iter().any(|(k, s, _)| *k == spell[0] && *s == sided) {
            let hit = find_marker(labels, if sided { prefixes } else { &[""] }, spell);
            hits.push((spell[0], sided, hit));
        }
    };
    for (_, markers) in d.arm {
        markers.iter().for_each(|s| look(s, true, &mut hits));
    }
    d.extra.iter().for_each(|s| look(s, true, &mut hits));
    for (_, markers) in d.trunk {
        markers.iter().for_each(|s| look(s, false, &mut hits));
    }
    // The prefix this arm is written with, for the names of its missing markers.
    let shown_prefix = hits
        .iter()
        .find_map(|(_, sided, h)| match h {
            Hit::Found(_, p) if *sided => Some(p.clone()),
            _ => None,
        })
        .unwrap_or_else(|| prefixes[0].to_string());
    let hit = |key: &str, sided: bool| {
        hits.iter()
            .find(|(k, s, _)| *k == key && *s == sided)
            .map(|(_, _, h)| h)
    };
    let display = |i: usize| labels.display(i);
    let shown = |key: &str, sided: bool| {
        if sided {
            format!("{shown_prefix}{key}")
        } else {
            key.to_string()
        }
    };

    let mut map = MarkerMap::default();
    let mut suggestion = Vec::new();
    let (mut missing_required, mut found_required) = (Vec::new(), 0);
    let mut ambiguous = None;
    let roles = d
        .arm
        .iter()
        .map(|(r, m)| (*r, *m, true))
        .chain(d.trunk.iter().map(|(r, m)| (*r, *m, false)));
    for (role, markers, sided) in roles {
        let mut names = Vec::new();
        let mut present = Vec::new();
        for s in markers {
            match hit(s[0], sided) {
                Some(Hit::Found(i, _)) => {
                    names.push(display(*i));
                    present.push(display(*i));
                    if role.is_required() {
                        found_required += 1;
                    }
                }
                Some(Hit::Ambiguous(is)) => {
                    names.push(shown(s[0], sided));
                    if role.is_required() {
                        found_required += 1;
                        ambiguous.get_or_insert_with(|| LandmarkError::Ambiguous {
                            landmark: role,
                            marker: shown(s[0], sided),
                            candidates: is.iter().map(|&i| labels.full[i].to_string()).collect(),
                        });
                    }
                }
                _ => {
                    names.push(shown(s[0], sided));
                    if role.is_required() {
                        missing_required.push(shown(s[0], sided));
                    }
                }
            }
        }
        map.set_unchecked(role, names);
        let enough = present.len() >= role.min_markers() && !(role.is_axis() && present.len() < 2);
        if enough {
            suggestion.push((role, format!("{role}={}", present.join("+"))));
        } else if role.is_required() {
            suggestion.push((role, format!("{role}=MARKER")));
        }
    }
    let mut found = Vec::new();
    let mut missing = Vec::new();
    for (key, sided, h) in &hits {
        match h {
            Hit::Found(i, _) => found.push(display(*i)),
            Hit::Ambiguous(_) => found.push(shown(key, *sided)),
            Hit::Absent => missing.push(shown(key, *sided)),
        }
    }
    Candidate {
        side,
        fits: missing_required.is_empty(),
        map,
        found,
        missing,
        missing_required,
        found_required,
        suggestion: {
            suggestion.sort_by_key(|(r, _)| *r);
            suggestion
                .into_iter()
                .map(|(_, s)| s)
                .collect::<Vec<_>>()
                .join(",")
        },
        ambiguous,
    }
}

fn detect_among<S: AsRef<str>>(
    presets: &[Preset],
    marker_names: &[S],
) -> Result<Detection, LandmarkError> {
    let labels = Labels::new(marker_names);
    let mut best: Option<(Preset, Vec<Candidate>, (usize, usize))> = None;
    let mut near: Vec<(Preset, Candidate)> = Vec::new();
    for &p in presets {
        let (fit, miss): (Vec<Candidate>, Vec<Candidate>) =
            p.evaluate(&labels).into_iter().partition(|c| c.fits);
        near.extend(miss.into_iter().map(|c| (p, c)));
        if fit.is_empty() {
            continue;
        }
        if let Some(e) = fit.iter().find_map(|c| c.ambiguous.clone()) {
            // It is this set, but two labels claim one marker: an explicit map must say which.
            return Err(e);
        }
        // Most markers found over the arms that fit, then fewest missing (ties: ALL order,
        // kept by the strict comparison).
        let found: usize = fit.iter().map(|c| c.found.len()).sum();
        let missing: usize = fit.iter().map(|c| c.missing.len()).sum();
        let better = match &best {
            None => true,
            Some((_, _, (bf, bm))) => found > *bf || (found == *bf && missing < *bm),
        };
        if better {
            best = Some((p, fit, (found, missing)));
        }
    }
    if let Some((preset, fit, _)) = best {
        return Ok(Detection {
            preset,
            arms: fit
                .into_iter()
                .map(|c| ArmMatch {
                    side: c.side,
                    map: c.map,
                    found: c.found,
                    missing: c.missing,
                })
                .collect(),
        });
    }
    // Near misses: sets of which some required marker is here, fewest required missing first.
    near.retain(|(_, c)| c.found_required > 0);
    near.sort_by_key(|(_, c)| c.missing_required.len());
    let lacking = near
        .iter()
        .map(|(p, c)| {
            let who = match c.side {
                Some(s) if p.def().prefixes.is_some() => format!("{p} ({} arm)", side_name(s)),
                _ => p.to_string(),
            };
            (who, c.missing_required.clone())
        })
        .collect();
    Err(LandmarkError::NoPresetMatches {
        lacking,
        suggestion: near.first().map(|(_, c)| c.suggestion.clone()),
        searched: presets.iter().map(|p| p.name().to_string()).collect(),
        available: labels.available(),
    })
}

/// The landmark map convert uses for a recording's `names`: `map` when given, else `preset`'s
/// (or the detected preset's) arm that `side` names; and how the summary names it.
pub fn choose_map<S: AsRef<str>>(
    map: Option<&MarkerMap>,
    preset: Option<Preset>,
    side: Side,
    names: &[S],
) -> Result<(MarkerMap, String), LandmarkError> {
    if let Some(m) = map {
        return Ok((m.clone(), format!("--map {m}")));
    }
    let d = match preset {
        Some(p) => p.find(names)?,
        None => Preset::detect(names)?,
    };
    let arm = d.arm(side)?;
    let which = match arm.side {
        Some(s) => format!("{} arm", side_name(s)),
        None => format!("{} arm from --side", side_name(side)),
    };
    let others: Vec<&str> = d
        .arms
        .iter()
        .filter_map(|a| a.side.filter(|s| Some(*s) != arm.side).map(side_name))
        .collect();
    let also = if others.is_empty() {
        String::new()
    } else {
        format!(", {} arm found too", others.join(" and "))
    };
    Ok((
        arm.map.clone(),
        format!("preset {}, {which}{also} ({})", d.preset, arm.map),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::setup::landmarks::resolve;

    fn labels(names: &[&str]) -> Vec<String> {
        names.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn plug_in_gait_both_arms_ignoring_case_and_prefix_with_missing_markers() {
        let pig = labels(&[
            "Derrick:rsho",
            "Derrick:RELB",
            "Derrick:RWRA",
            "Derrick:RWRB",
            "Derrick:RFIN",
            "Derrick:RUPA",
            "Derrick:LSHO",
            "Derrick:LELB",
            "Derrick:LWRA",
            "Derrick:LWRB",
            "Derrick:LFIN",
            "Derrick:LUPA",
            "Derrick:LFRA",
            "Derrick:C7",
            "Derrick:clav",
        ]);
        let d = Preset::detect(&pig).unwrap();
        assert_eq!(d.preset, Preset::PlugInGait);
        let sides: Vec<_> = d.arms.iter().map(|a| a.side).collect();
        assert_eq!(sides, [Some(Side::Right), Some(Side::Left)]);
        assert_eq!(d.arms_text(), "right and left arms");
        let (r, l) = (&d.arms[0], &d.arms[1]);
        assert_eq!(r.missing, ["RFRA", "T10", "STRN"]);
        assert_eq!(l.missing, ["T10", "STRN"]);
        // The recording's own spelling, subject prefix dropped (the bare names are unique).
        assert_eq!(r.map.markers(MarkerRole::Shoulder), ["rsho"]);
        assert_eq!(r.map.markers(MarkerRole::Ij), ["clav"]);
        assert_eq!(l.map.markers(MarkerRole::Wrist), ["LWRA", "LWRB"]);
        // Convert's arm: --side's; the map resolves (case-sensitive) to the detected labels.
        assert_eq!(d.arm(Side::Left).unwrap().side, Some(Side::Left));
        let res = resolve(&r.map, &pig).unwrap();
        assert_eq!(res.indices(MarkerRole::Shoulder), Some(&[0usize][..]));
        assert_eq!(res.indices(MarkerRole::Ij), Some(&[14usize][..]));
        // T10 and STRN absent: left out with today's warnings.
        assert_eq!(res.warnings.len(), 2, "{:?}", res.warnings);
    }

    #[test]
    fn isb_names_in_each_prefix_style_resolve_to_the_same_landmarks() {
        for (pre, names) in [
            ("R_", ["AC", "EL", "EM", "RS", "US", "MH2", "MH5"]),
            ("r", ["ac", "el", "em", "rs", "us", "mh2", "mh5"]),
            ("Right", ["CAJ", "HLE", "HME", "RSP", "USP", "HM2", "HM5"]),
            ("R.", ["AC", "LE", "ME", "RS", "US", "MC2", "MC5"]),
        ] {
            let mut l: Vec<String> = names.iter().map(|n| format!("S:{pre}{n}")).collect();
            l.extend(["S:C7", "S:T8", "S:IJ", "S:PX"].map(String::from));
            let d = Preset::detect(&l).unwrap();
            assert_eq!(d.preset, Preset::IsbCast, "{pre}");
            assert_eq!(d.arms.len(), 1);
            let a = d.arm(Side::Right).unwrap();
            assert!(a.missing.is_empty(), "{pre}: {:?}", a.missing);
            let r = resolve(&a.map, &l).unwrap();
            assert!(r.warnings.is_empty(), "{:?}", r.warnings);
            assert_eq!(r.indices(MarkerRole::Hand), Some(&[5usize, 6][..]));
            assert_eq!(r.indices(MarkerRole::ElbowAxis), Some(&[1usize, 2][..]));
            assert_eq!(r.indices(MarkerRole::Px), Some(&[10usize][..]));
            // The right arm only: --side left is refused, naming the arm found.
            let e = d.arm(Side::Left).unwrap_err().to_string();
            assert!(
                e.contains("right arm only") && e.contains("--side right"),
                "{e}"
            );
        }
        // A missing medial epicondyle is named with the recording's prefix style.
        let l = labels(&["L_AC", "L_EL", "L_RS", "L_US", "L_MH2", "L_MH5"]);
        let d = Preset::detect(&l).unwrap();
        assert_eq!(d.arms[0].side, Some(Side::Left));
        assert_eq!(d.arms[0].missing, ["L_EM", "C7", "T8", "IJ", "PX"]);
    }

    #[test]
    fn near_miss_names_the_missing_markers_and_the_map_to_write() {
        let l = labels(&["Q:RSHO", "Q:RELB", "Q:RWRA", "Q:RWRB", "Q:C7", "Q:FOO"]);
        let e = Preset::detect(&l).unwrap_err();
        let msg = e.to_string();
        match &e {
            LandmarkError::NoPresetMatches {
                lacking,
                suggestion,
                ..
            } => {
                assert_eq!(
                    lacking[0],
                    ("plug-in-gait (right arm)".into(), vec!["RFIN".into()])
                );
                assert_eq!(
                    suggestion.as_deref(),
                    Some(
                        "shoulder=RSHO,elbow=RELB,wrist=RWRA+RWRB,hand=MARKER,c7=C7,wrist_axis=RWRA+RWRB"
                    )
                );
            }
            other => panic!("{other:?}"),
        }
        assert!(
            msg.contains("(plug-in-gait (right arm) lacks RFIN)"),
            "{msg}"
        );
        assert!(msg.contains("The recording has: C7, FOO, RELB"), "{msg}");
        // Nothing of any set: the sets looked at are named.
        let msg = Preset::detect(&labels(&["A", "B"]))
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("none of the markers of plug-in-gait, isb-cast")
                && msg.contains("hand=M\""),
            "{msg}"
        );
    }

    #[test]
    fn the_most_complete_set_wins_and_ties_go_to_the_list_order() {
        // Both Motive's and the ISB arm fit; the ISB one has more of its markers here.
        let mut l = labels(&[
            "RShoulderTop",
            "RElbowOut",
            "RWristOut",
            "RWristIn",
            "RHandOut",
            "R_AC",
            "R_EL",
            "R_EM",
            "R_RS",
            "R_US",
            "R_MH2",
            "R_MH5",
        ]);
        assert_eq!(Preset::detect(&l).unwrap().preset, Preset::IsbCast);
        // Motive's trunk and extra markers make it the more complete.
        l.extend(["BackTop", "Chest", "RShoulderBack", "RUArmHigh"].map(String::from));
        l.retain(|n| n != "R_EM");
        let d = Preset::detect(&l).unwrap();
        assert_eq!(d.preset, Preset::MotiveConventional);
        assert_eq!(d.arms[0].missing, Vec::<String>::new());
        // A tie of found and missing counts goes to the first in Preset::ALL.
        let tie = labels(&[
            "RShoulderTop",
            "RElbowOut",
            "RWristOut",
            "RWristIn",
            "RHandOut",
            "BackTop",
            "Chest",
            "RShoulderBack",
            "RUArmHigh",
            "RGTH",
            "RLEP",
            "RSPR",
            "RSPU",
            "RFB",
        ]);
        // Motive: 9 found, 0 missing; protocol: 5 found, 8 missing: Motive by count.
        assert_eq!(
            Preset::detect(&tie).unwrap().preset,
            Preset::MotiveConventional
        );
    }

    #[test]
    fn named_preset_and_side_suffix_parse() {
        assert_eq!(
            Preset::parse("Plug-In-Gait-Left").unwrap(),
            (Preset::PlugInGait, Some(Side::Left))
        );
        assert_eq!(Preset::parse("ue-adl").unwrap(), (Preset::UeAdl, None));
        let e = Preset::parse("x").unwrap_err().to_string();
        assert!(
            e.contains("pyomeca-box-transfer") && e.contains("isb-cast"),
            "{e}"
        );
        // A named preset that does not fit says what it lacks.
        let e = Preset::PyomecaBoxTransfer
            .find(&labels(&["ACRO_tip", "EPICl"]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("pyomeca-box-transfer lacks EPICm, STYLr"), "{e}");
    }

    #[test]
    fn resolve_strips_prefix_and_computes_means() {
        let names = labels(&[
            "Derrick:RSHO",
            "Derrick:RELB",
            "Derrick:RWRA",
            "Derrick:RWRB",
            "Derrick:RFIN",
            "Derrick:C7",
        ]);
        let map = Preset::PlugInGait.map(Side::Right);
        let r = resolve(&map, &names).unwrap();
        assert_eq!(r.indices(MarkerRole::Wrist), Some(&[2usize, 3][..]));
        assert_eq!(r.indices(MarkerRole::C7), Some(&[5usize][..]));
        assert_eq!(r.indices(MarkerRole::T8), None);
        assert_eq!(r.warnings.len(), 3, "{:?}", r.warnings);
        assert!(r.warnings[0].contains("T10"));
        assert_eq!(r.used_markers(), vec![0, 1, 2, 3, 4, 5]);

        let pts = vec![
            Some([1.0, 0.0, 0.0]),
            Some([0.0, 1.0, 0.0]),
            Some([0.0, 0.0, 1.0]),
            Some([0.0, 0.0, 3.0]),
            None,
            Some([f64::NAN, 0.0, 0.0]),
        ];
        let mut f = r.new_frame();
        r.compute(&pts, &mut f);
        assert_eq!(f.shoulder, Some([1.0, 0.0, 0.0]));
        assert_eq!(f.wrist, Some([0.0, 0.0, 2.0]));
        // The wrist bar's axis: RWRA minus RWRB.
        assert_eq!(f.wrist_axis, Some([0.0, 0.0, -2.0]));
        assert_eq!(f.elbow_axis, None, "not in Plug-in Gait");
        assert_eq!(f.hand, None);
        assert_eq!(f.c7, None, "non-finite counts as missing");
        assert_eq!(f.t8, None);
        // Too short a frame: missing, not a panic.
        r.compute(&pts[..2], &mut f);
        assert_eq!(f.wrist, None);
        assert_eq!(f.elbow, Some([0.0, 1.0, 0.0]));
    }

    #[test]
    fn wrist_missing_if_one_marker_missing_and_hand_frame_per_marker() {
        let names = labels(&[
            "ACRO_tip", "EPICl", "EPICm", "STYLr", "STYLu", "INDEX", "LASTC", "MEDH", "LATH",
        ]);
        let r = resolve(&Preset::PyomecaBoxTransfer.map(Side::Right), &names).unwrap();
        let mut pts = vec![Some([0.0, 0.0, 0.0]); 9];
        pts[4] = None;
        pts[7] = None;
        let mut f = r.new_frame();
        r.compute(&pts, &mut f);
        assert_eq!(f.wrist, None);
        assert!(f.elbow.is_some());
        assert_eq!(f.hand_frame.len(), 4);
        assert_eq!(f.hand_frame[2], None);
        assert!(f.hand_frame[0].is_some());
    }

    #[test]
    fn missing_required_names_landmark_markers_and_available() {
        let names = labels(&["S:ZZ", "S:RSHO", "S:RELB", "S:RWRA", "S:rfin"]);
        let err = resolve(&Preset::PlugInGait.map(Side::Right), &names).unwrap_err();
        let msg = err.to_string();
        match &err {
            LandmarkError::NotFound {
                landmark,
                missing,
                available,
                ..
            } => {
                assert_eq!(*landmark, MarkerRole::Wrist);
                assert_eq!(missing, &["RWRB"]);
                assert_eq!(available, &["RELB", "RSHO", "RWRA", "ZZ", "rfin"]);
            }
            other => panic!("{other:?}"),
        }
        assert!(
            msg.contains("`wrist`") && msg.contains("RWRA + RWRB"),
            "{msg}"
        );
        assert!(msg.contains("--map"), "{msg}");
        assert!(!msg.contains("S:"), "prefixes stripped: {msg}");

        let names = labels(&["S:RSHO", "S:RELB", "S:RWRA", "S:RWRB", "S:rfin"]);
        let msg = resolve(&Preset::PlugInGait.map(Side::Right), &names)
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("case-sensitive") && msg.contains("`rfin`"),
            "{msg}"
        );
    }

    #[test]
    fn ambiguous_bare_name_and_full_label_disambiguates() {
        let names = labels(&["A:RSHO", "B:RSHO", "A:RELB", "A:RWRA", "A:RWRB", "A:RFIN"]);
        let err = resolve(&Preset::PlugInGait.map(Side::Right), &names).unwrap_err();
        assert!(matches!(err, LandmarkError::Ambiguous { .. }), "{err}");
        assert!(err.to_string().contains("A:RSHO, B:RSHO"));
        let map = MarkerMap::parse("shoulder=B:RSHO,elbow=RELB,wrist=RWRA+RWRB,hand=RFIN").unwrap();
        let r = resolve(&map, &names).unwrap();
        assert_eq!(r.indices(MarkerRole::Shoulder), Some(&[1usize][..]));
        // A prefixed map name also matches an already-stripped label.
        let map = MarkerMap::parse("shoulder=X:RELB,elbow=RELB,wrist=RELB,hand=RELB").unwrap();
        assert!(resolve(&map, &labels(&["RELB"])).is_ok());
    }
}
