//! Marker names to arm landmarks.
//!
//! A [`MarkerMap`] says which marker(s) make each landmark (one marker, or the mean of
//! several); [`resolve`] turns it into marker indices for one recording, and
//! [`ResolvedMap::compute`] gives the landmark positions of a frame without allocating.
//!
//! Name matching: a `Subject:` prefix is ignored on both sides (everything up to the first
//! `:`), so `ACRO_tip` matches the label `Daphnee:ACRO_tip`; a name written with its prefix
//! matches that exact label first. Otherwise matching is **case-sensitive** (`rsho` does not
//! match `RSHO`), because marker sets use case to tell markers apart (`STYLr` / `STYLR`-style
//! names exist); a near miss by case is pointed out in the error. Landmark keys in a map
//! (`shoulder`, `hand_frame`, ...) are case-insensitive. The built-in presets
//! ([`crate::setup::presets`]) match ignoring case, and give maps in the recording's own labels.

use std::collections::BTreeSet;
use std::fmt;

/// What a group of mapped markers stands for: a landmark the solver uses, a trunk point, an
/// axis or the hand's frame (the map's keys). Not to be confused with the model's landmark
/// points, `armcomfort_solver::model::Landmark`. Positions are the mean of their markers; `ElbowAxis` and
/// `WristAxis` are directions from a second marker to a first (for the first-frame fit);
/// `HandFrame` is a set of 3+ hand markers that give the hand's orientation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MarkerRole {
    /// The shoulder (acromion).
    Shoulder,
    /// The elbow (lateral epicondyle, or the mean of both).
    Elbow,
    /// The wrist (mean of the styloids).
    Wrist,
    /// The hand (its markers' mean).
    Hand,
    /// C7 or T1 spinous process (map key `c7`, alias `t1`).
    C7,
    /// T8 or T10 spinous process (map key `t8`, alias `t10`).
    T8,
    /// Incisura jugularis, the sternal notch (Plug-in Gait CLAV).
    Ij,
    /// Processus xiphoideus (Plug-in Gait STRN).
    Px,
    /// Lateral and medial epicondyle, in that order (the elbow's flexion axis).
    ElbowAxis,
    /// Radial and ulnar styloid (or wrist-bar thumb and pinky side), in that order.
    WristAxis,
    /// 3+ markers on the hand giving its orientation (not averaged).
    HandFrame,
}

const N_ROLES: usize = 11;

impl MarkerRole {
    /// Every landmark, in map order.
    pub const ALL: [MarkerRole; N_ROLES] = [
        MarkerRole::Shoulder,
        MarkerRole::Elbow,
        MarkerRole::Wrist,
        MarkerRole::Hand,
        MarkerRole::C7,
        MarkerRole::T8,
        MarkerRole::Ij,
        MarkerRole::Px,
        MarkerRole::ElbowAxis,
        MarkerRole::WristAxis,
        MarkerRole::HandFrame,
    ];

    /// The map key.
    pub fn name(self) -> &'static str {
        match self {
            MarkerRole::Shoulder => "shoulder",
            MarkerRole::Elbow => "elbow",
            MarkerRole::Wrist => "wrist",
            MarkerRole::Hand => "hand",
            MarkerRole::C7 => "c7",
            MarkerRole::T8 => "t8",
            MarkerRole::Ij => "ij",
            MarkerRole::Px => "px",
            MarkerRole::ElbowAxis => "elbow_axis",
            MarkerRole::WristAxis => "wrist_axis",
            MarkerRole::HandFrame => "hand_frame",
        }
    }

    /// Other accepted map keys.
    pub fn aliases(self) -> &'static [&'static str] {
        match self {
            MarkerRole::C7 => &["t1"],
            MarkerRole::T8 => &["t10"],
            _ => &[],
        }
    }

    /// Map key (or alias), ASCII case-insensitive.
    pub fn from_key(key: &str) -> Option<MarkerRole> {
        MarkerRole::ALL.into_iter().find(|l| {
            l.name().eq_ignore_ascii_case(key)
                || l.aliases().iter().any(|a| a.eq_ignore_ascii_case(key))
        })
    }

    /// Shoulder, elbow, wrist and hand must be mapped and found; the rest are optional.
    pub fn is_required(self) -> bool {
        matches!(
            self,
            MarkerRole::Shoulder | MarkerRole::Elbow | MarkerRole::Wrist | MarkerRole::Hand
        )
    }

    /// Fewest markers that make this landmark.
    pub fn min_markers(self) -> usize {
        match self {
            MarkerRole::HandFrame => 3,
            MarkerRole::ElbowAxis | MarkerRole::WristAxis => 2,
            _ => 1,
        }
    }

    /// A direction (first marker minus second), not a point.
    pub fn is_axis(self) -> bool {
        matches!(self, MarkerRole::ElbowAxis | MarkerRole::WristAxis)
    }

    fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for MarkerRole {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

use armcomfort_reader::shown;

/// Errors of parsing a map and resolving it against a recording's labels.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LandmarkError {
    #[error(
        "landmark map item `{}`: {problem}; write items as landmark=MARKER or \
         landmark=MARKER+MARKER separated by commas, landmarks: {}",
        shown::name(item),
        key_list()
    )]
    /// An item of a landmark map does not parse.
    BadItem {
        /// The item as written.
        item: String,
        /// What is wrong with it.
        problem: String,
    },
    /// A landmark the solver needs is not in the map.
    #[error(
        "landmark map: `{landmark}` is required but not given; add `{landmark}=MARKER` (or \
         MARKER+MARKER for a mean) to the map"
    )]
    MissingRequired {
        /// The landmark.
        landmark: MarkerRole,
    },
    /// A mapped marker is not in the recording.
    #[error(
        "landmark `{landmark}` not found in the recording: looked for {}, missing {}{hint}. \
         The recording has: {}. Give the marker names with --map, e.g. --map \
         \"shoulder=M,elbow=M,wrist=M+M,hand=M\"",
        shown::list(looked_for, " + "),
        shown::list(missing, ", "),
        shown::list(available, ", ")
    )]
    NotFound {
        /// The landmark.
        landmark: MarkerRole,
        /// The markers it is mapped to.
        looked_for: Vec<String>,
        /// Those the recording lacks.
        missing: Vec<String>,
        /// Sorted, prefixes stripped.
        available: Vec<String>,
        /// Empty, or e.g. " (names are case-sensitive: did you mean `RSHO`?)".
        hint: String,
    },
    #[error(
        "landmark `{landmark}`: marker `{}` matches several labels ({}); write the full \
         label with its subject prefix in --map",
        shown::name(marker),
        shown::list(candidates, ", ")
    )]
    /// A mapped marker matches several prefixed labels.
    Ambiguous {
        /// The landmark.
        landmark: MarkerRole,
        /// The marker as mapped.
        marker: String,
        /// The labels it matches.
        candidates: Vec<String>,
    },
    /// No built-in preset fits the recording's marker names.
    #[error(
        "no built-in marker set matches this recording ({}). The recording has: {}. Name the \
         markers with --map \"{}\"",
        near_misses(lacking, searched),
        shown::list(available, ", "),
        suggestion.as_deref().unwrap_or("shoulder=M,elbow=M,wrist=M+M,hand=M")
    )]
    NoPresetMatches {
        /// Near misses, nearest first: (preset and arm, its required markers that are absent).
        lacking: Vec<(String, Vec<String>)>,
        /// The `--map` the nearest miss suggests: the markers it found, `MARKER` where a
        /// required landmark has none.
        suggestion: Option<String>,
        /// The presets looked at.
        searched: Vec<String>,
        /// The recording's marker names.
        available: Vec<String>,
    },
    /// `--preset` names no built-in preset.
    #[error("unknown marker set `{}`; use one of: {known}", shown::name(name))]
    UnknownPreset {
        /// The name given.
        name: String,
        /// The built-in presets' names.
        known: String,
    },
    /// The preset was found for the other arm only.
    #[error(
        "the {preset} markers in this recording are of the {} arm only, not the {} one: use \
         --side {}, or give a --map for the {} arm",
        shown::list(&found.iter().map(|s| side_name(*s)).collect::<Vec<_>>(), " and "),
        side_name(*wanted),
        found.first().map_or("right", |s| side_name(*s)),
        side_name(*wanted)
    )]
    OtherArmOnly {
        /// The preset.
        preset: String,
        /// The arm asked for (`--side`).
        wanted: Side,
        /// The arms found.
        found: Vec<Side>,
    },
}

fn near_misses(lacking: &[(String, Vec<String>)], searched: &[String]) -> String {
    if lacking.is_empty() {
        return format!(
            "none of the markers of {} is here",
            shown::list(searched, ", ")
        );
    }
    lacking
        .iter()
        .map(|(p, m)| format!("{p} lacks {}", shown::list(m, ", ")))
        .collect::<Vec<_>>()
        .join("; ")
}

fn key_list() -> String {
    MarkerRole::ALL
        .iter()
        .map(|l| {
            let mut s = l.name().to_string();
            for a in l.aliases() {
                s.push('/');
                s.push_str(a);
            }
            s
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// Which marker(s) play each [`MarkerRole`] (`--map`). Unmapped roles have no markers.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct MarkerMap {
    markers: [Vec<String>; N_ROLES],
}

impl MarkerMap {
    /// Parses `shoulder=ACRO_tip,elbow=EPICl,wrist=STYLr+STYLu,hand=INDEX+LASTC,...`.
    /// Whitespace around items and names is ignored, as are empty items (a trailing comma).
    /// Shoulder, elbow, wrist and hand are required; `hand_frame` needs 3+ markers.
    pub fn parse(spec: &str) -> Result<Self, LandmarkError> {
        let mut map = MarkerMap::default();
        for raw in spec.split(',') {
            let item = raw.trim();
            if item.is_empty() {
                continue;
            }
            let bad = |problem: String| LandmarkError::BadItem {
                item: item.to_string(),
                problem,
            };
            let Some((key, value)) = item.split_once('=') else {
                return Err(bad("no `=` between landmark and marker".into()));
            };
            let key = key.trim();
            let Some(landmark) = MarkerRole::from_key(key) else {
                return Err(bad(format!("unknown landmark `{key}`")));
            };
            if !map.markers[landmark.index()].is_empty() {
                return Err(bad(format!("`{landmark}` is given twice")));
            }
            let names: Vec<String> = value.split('+').map(|m| m.trim().to_string()).collect();
            map.set(landmark, names).map_err(|e| match e {
                LandmarkError::BadItem { problem, .. } => bad(problem),
                other => other,
            })?;
        }
        for l in MarkerRole::ALL {
            if l.is_required() && map.markers[l.index()].is_empty() {
                return Err(LandmarkError::MissingRequired { landmark: l });
            }
        }
        Ok(map)
    }

    /// Parses a map that may name both arms: items whose landmark carries a `right.` or
    /// `left.` prefix (`right.shoulder=RSHO,left.shoulder=LSHO,...`) belong to that arm, the
    /// others (the trunk's, say `ij=CLAV`) to both. Without a prefixed item it is [`parse`]'s
    /// one map, with no side; with them, one map per arm, right first, each checked as
    /// [`parse`] checks a map.
    ///
    /// [`parse`]: MarkerMap::parse
    pub fn parse_arms(spec: &str) -> Result<Vec<(Option<Side>, Self)>, LandmarkError> {
        let mut sides: [Vec<&str>; 2] = [Vec::new(), Vec::new()];
        let mut shared: Vec<&str> = Vec::new();
        let mut prefixed = false;
        for raw in spec.split(',') {
            let item = raw.trim();
            // Keys are case-insensitive, so are their side prefixes (`Right.shoulder`).
            let strip = |prefix: &str| {
                item.get(..prefix.len())
                    .filter(|p| p.eq_ignore_ascii_case(prefix))
                    .map(|_| &item[prefix.len()..])
            };
            match (strip("right."), strip("left.")) {
                (Some(rest), _) => {
                    sides[0].push(rest);
                    prefixed = true;
                }
                (_, Some(rest)) => {
                    sides[1].push(rest);
                    prefixed = true;
                }
                _ => shared.push(item),
            }
        }
        if !prefixed {
            return Ok(vec![(None, MarkerMap::parse(spec)?)]);
        }
        let mut out = Vec::new();
        for (k, side) in [Side::Right, Side::Left].into_iter().enumerate() {
            if sides[k].is_empty() {
                return Err(LandmarkError::BadItem {
                    item: spec.to_string(),
                    problem: format!(
                        "it names the {} arm's landmarks (`{}.`) but not the {}'s; for one arm \
                         leave the prefix out and give --side",
                        side_name([Side::Left, Side::Right][k]),
                        side_name([Side::Left, Side::Right][k]),
                        side_name(side)
                    ),
                });
            }
            let items: Vec<&str> = sides[k].iter().chain(&shared).copied().collect();
            let map = MarkerMap::parse(&items.join(",")).map_err(|e| match e {
                LandmarkError::MissingRequired { landmark } => LandmarkError::BadItem {
                    item: spec.to_string(),
                    problem: format!(
                        "the {} arm has no `{}.{landmark}`",
                        side_name(side),
                        side_name(side)
                    ),
                },
                other => other,
            })?;
            out.push((Some(side), map));
        }
        Ok(out)
    }

    /// Sets (replaces) the markers of one landmark; an empty list unmaps it.
    pub fn set(&mut self, landmark: MarkerRole, markers: Vec<String>) -> Result<(), LandmarkError> {
        let item = || format!("{landmark}={}", markers.join("+"));
        if markers.is_empty() {
            self.markers[landmark.index()] = markers;
            return Ok(());
        }
        if markers.iter().any(|m| m.is_empty()) {
            return Err(LandmarkError::BadItem {
                item: item(),
                problem: "empty marker name".into(),
            });
        }
        let unique: BTreeSet<&str> = markers.iter().map(String::as_str).collect();
        if unique.len() != markers.len() {
            return Err(LandmarkError::BadItem {
                item: item(),
                problem: "a marker is listed twice".into(),
            });
        }
        if landmark.is_axis() && markers.len() != 2 {
            return Err(LandmarkError::BadItem {
                item: item(),
                problem: format!(
                    "`{landmark}` takes exactly 2 markers (first minus second gives its \
                     direction), got {}",
                    markers.len()
                ),
            });
        }
        if markers.len() < landmark.min_markers() {
            return Err(LandmarkError::BadItem {
                item: item(),
                problem: format!(
                    "`{landmark}` needs at least {} markers, got {}",
                    landmark.min_markers(),
                    markers.len()
                ),
            });
        }
        self.markers[landmark.index()] = markers;
        Ok(())
    }

    /// The marker names of a landmark (empty = not mapped).
    pub fn markers(&self, landmark: MarkerRole) -> &[String] {
        &self.markers[landmark.index()]
    }

    /// Sets a landmark's markers as a built-in preset gives them (already valid).
    pub(crate) fn set_unchecked(&mut self, landmark: MarkerRole, markers: Vec<String>) {
        self.markers[landmark.index()] = markers;
    }
}

/// Back to the `--map` syntax (round-trips through [`MarkerMap::parse`]).
impl fmt::Display for MarkerMap {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut first = true;
        for l in MarkerRole::ALL {
            let m = self.markers(l);
            if m.is_empty() {
                continue;
            }
            if !first {
                f.write_str(",")?;
            }
            first = false;
            write!(f, "{l}={}", m.join("+"))?;
        }
        Ok(())
    }
}

/// The arm's side: the solver's, one definition.
pub use armcomfort_solver::Side;

/// "right" or "left", as messages and `--side` spell it.
pub fn side_name(side: Side) -> &'static str {
    match side {
        Side::Right => "right",
        Side::Left => "left",
    }
}

/// "Subject:NAME" -> "NAME".
pub(crate) fn strip_prefix(label: &str) -> &str {
    label.split_once(':').map_or(label, |(_, rest)| rest)
}

pub(crate) struct Labels<'a> {
    pub(crate) full: Vec<&'a str>,
}

impl<'a> Labels<'a> {
    pub(crate) fn new<S: AsRef<str>>(names: &'a [S]) -> Self {
        Labels {
            full: names.iter().map(AsRef::as_ref).collect(),
        }
    }

    /// Exact label first, then prefix-stripped names. `Ok(None)` = absent.
    fn find(&self, landmark: MarkerRole, name: &str) -> Result<Option<usize>, LandmarkError> {
        let exact: Vec<usize> = (0..self.full.len())
            .filter(|&i| self.full[i] == name)
            .collect();
        let hits = if exact.is_empty() {
            let bare = strip_prefix(name);
            (0..self.full.len())
                .filter(|&i| strip_prefix(self.full[i]) == bare)
                .collect()
        } else {
            exact
        };
        match hits.as_slice() {
            [] => Ok(None),
            [i] => Ok(Some(*i)),
            _ => Err(LandmarkError::Ambiguous {
                landmark,
                marker: name.to_string(),
                candidates: hits.iter().map(|&i| self.full[i].to_string()).collect(),
            }),
        }
    }

    fn case_hint(&self, missing: &[String]) -> String {
        let near: Vec<String> = missing
            .iter()
            .filter_map(|m| {
                let bare = strip_prefix(m);
                self.full
                    .iter()
                    .map(|l| strip_prefix(l))
                    .find(|l| l.eq_ignore_ascii_case(bare))
                    .map(|l| format!("`{}` for `{}`", shown::name(l), shown::name(m)))
            })
            .collect();
        if near.is_empty() {
            String::new()
        } else {
            format!(
                " (names are case-sensitive: did you mean {}?)",
                shown::list(&near, ", ")
            )
        }
    }

    /// Label `i` as a map names it: without its subject prefix when that bare name is the
    /// only one, else in full.
    pub(crate) fn display(&self, i: usize) -> String {
        let Some(full) = self.full.get(i) else {
            return String::new();
        };
        let bare = strip_prefix(full);
        let unique = self.full.iter().filter(|l| strip_prefix(l) == bare).count() == 1;
        if unique { bare } else { full }.to_string()
    }

    pub(crate) fn available(&self) -> Vec<String> {
        let set: BTreeSet<&str> = self.full.iter().map(|l| strip_prefix(l)).collect();
        set.into_iter().map(str::to_string).collect()
    }
}

/// Marker indices per landmark for one recording's labels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ResolvedMap {
    indices: [Vec<usize>; N_ROLES],
    /// Optional landmarks that were mapped but not found (they stay missing), one sentence
    /// each.
    pub warnings: Vec<String>,
}

/// Finds every mapped marker among `marker_names` (the recording's labels, prefixed or not).
/// A required landmark with an absent marker is an error; an optional one is left unmapped
/// with a warning.
pub fn resolve<S: AsRef<str>>(
    map: &MarkerMap,
    marker_names: &[S],
) -> Result<ResolvedMap, LandmarkError> {
    let labels = Labels::new(marker_names);
    let mut indices: [Vec<usize>; N_ROLES] = Default::default();
    let mut warnings = Vec::new();
    for l in MarkerRole::ALL {
        let names = map.markers(l);
        if names.is_empty() {
            continue;
        }
        let mut found = Vec::with_capacity(names.len());
        let mut missing = Vec::new();
        for n in names {
            match labels.find(l, n)? {
                Some(i) => found.push(i),
                None => missing.push(n.clone()),
            }
        }
        if missing.is_empty() {
            indices[l.index()] = found;
        } else if l.is_required() {
            return Err(LandmarkError::NotFound {
                landmark: l,
                looked_for: names.to_vec(),
                hint: labels.case_hint(&missing),
                missing,
                available: labels.available(),
            });
        } else {
            warnings.push(format!(
                "optional landmark `{l}` left out: marker(s) {} not in the recording{}",
                shown::list(&missing, ", "),
                labels.case_hint(&missing)
            ));
        }
    }
    Ok(ResolvedMap { indices, warnings })
}

/// Each marker role's position in one frame (metres, same frame as the markers): the
/// landmarks, the trunk points, the axes and the hand-frame markers. `None` = missing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RoleFrame {
    /// Shoulder.
    pub shoulder: Option<[f64; 3]>,
    /// Elbow.
    pub elbow: Option<[f64; 3]>,
    /// Wrist.
    pub wrist: Option<[f64; 3]>,
    /// Hand.
    pub hand: Option<[f64; 3]>,
    /// C7 (or T1) spinous process.
    pub c7: Option<[f64; 3]>,
    /// T8 (or T10) spinous process.
    pub t8: Option<[f64; 3]>,
    /// Sternal notch.
    pub ij: Option<[f64; 3]>,
    /// Xiphoid process.
    pub px: Option<[f64; 3]>,
    /// First minus second marker (m); `None` when unmapped or either is missing.
    pub elbow_axis: Option<[f64; 3]>,
    /// First minus second wrist-axis marker (m), as `elbow_axis`.
    pub wrist_axis: Option<[f64; 3]>,
    /// One entry per hand-frame marker in map order (each may be missing on its own, so the
    /// caller can use any 3 present); empty when no hand frame is mapped.
    pub hand_frame: Vec<Option<[f64; 3]>>,
}

impl RoleFrame {
    /// Position of a point landmark; `None` for [`MarkerRole::HandFrame`] (see `hand_frame`).
    pub fn get(&self, landmark: MarkerRole) -> Option<[f64; 3]> {
        match landmark {
            MarkerRole::Shoulder => self.shoulder,
            MarkerRole::Elbow => self.elbow,
            MarkerRole::Wrist => self.wrist,
            MarkerRole::Hand => self.hand,
            MarkerRole::C7 => self.c7,
            MarkerRole::T8 => self.t8,
            MarkerRole::Ij => self.ij,
            MarkerRole::Px => self.px,
            MarkerRole::ElbowAxis => self.elbow_axis,
            MarkerRole::WristAxis => self.wrist_axis,
            MarkerRole::HandFrame => None,
        }
    }

    fn slot(&mut self, landmark: MarkerRole) -> Option<&mut Option<[f64; 3]>> {
        Some(match landmark {
            MarkerRole::Shoulder => &mut self.shoulder,
            MarkerRole::Elbow => &mut self.elbow,
            MarkerRole::Wrist => &mut self.wrist,
            MarkerRole::Hand => &mut self.hand,
            MarkerRole::C7 => &mut self.c7,
            MarkerRole::T8 => &mut self.t8,
            MarkerRole::Ij => &mut self.ij,
            MarkerRole::Px => &mut self.px,
            MarkerRole::ElbowAxis => &mut self.elbow_axis,
            MarkerRole::WristAxis => &mut self.wrist_axis,
            MarkerRole::HandFrame => return None,
        })
    }
}

fn present(points: &[Option<[f64; 3]>], i: usize) -> Option<[f64; 3]> {
    points
        .get(i)
        .copied()
        .flatten()
        .filter(|p| p.iter().all(|c| c.is_finite()))
}

impl ResolvedMap {
    /// Marker indices of a landmark; `None` when unmapped or left out.
    pub fn indices(&self, landmark: MarkerRole) -> Option<&[usize]> {
        let v = &self.indices[landmark.index()];
        (!v.is_empty()).then_some(v.as_slice())
    }

    /// Every marker index any landmark uses, sorted, once each.
    pub fn used_markers(&self) -> Vec<usize> {
        let set: BTreeSet<usize> = self.indices.iter().flatten().copied().collect();
        set.into_iter().collect()
    }

    /// A frame whose `hand_frame` already has its capacity, so [`ResolvedMap::compute`] never
    /// allocates.
    pub fn new_frame(&self) -> RoleFrame {
        RoleFrame {
            hand_frame: Vec::with_capacity(self.indices[MarkerRole::HandFrame.index()].len()),
            ..RoleFrame::default()
        }
    }

    /// Landmark positions: the mean of the landmark's markers, missing if any of them is
    /// missing (a `None`, a non-finite coordinate, or an index beyond `points`).
    pub fn compute(&self, points: &[Option<[f64; 3]>], out: &mut RoleFrame) {
        for l in MarkerRole::ALL {
            let idx = &self.indices[l.index()];
            let Some(slot) = out.slot(l) else { continue };
            *slot = if l.is_axis() {
                difference(points, idx)
            } else {
                mean(points, idx)
            };
        }
        out.hand_frame.clear();
        out.hand_frame.extend(
            self.indices[MarkerRole::HandFrame.index()]
                .iter()
                .map(|&i| present(points, i)),
        );
    }
}

fn difference(points: &[Option<[f64; 3]>], idx: &[usize]) -> Option<[f64; 3]> {
    let [a, b] = idx else { return None };
    let (a, b) = (present(points, *a)?, present(points, *b)?);
    Some([a[0] - b[0], a[1] - b[1], a[2] - b[2]])
}

fn mean(points: &[Option<[f64; 3]>], idx: &[usize]) -> Option<[f64; 3]> {
    if idx.is_empty() {
        return None;
    }
    let mut sum = [0.0; 3];
    for &i in idx {
        let p = present(points, i)?;
        for k in 0..3 {
            sum[k] += p[k];
        }
    }
    let n = idx.len() as f64;
    Some(sum.map(|s| s / n))
}

#[cfg(test)]
mod tests {

    #[test]
    fn a_map_naming_both_arms_gives_each_arm_its_keys_and_the_shared_trunk() {
        let arms = MarkerMap::parse_arms(
            "Right.shoulder=RSHO,right.elbow=RELB,right.wrist=RWRA+RWRB,right.hand=RFIN,\
             LEFT.shoulder=LSHO,left.elbow=LELB,left.wrist=LWRA+LWRB,left.hand=LFIN,ij=CLAV",
        )
        .unwrap();
        assert_eq!(arms.len(), 2);
        let (r, l) = (&arms[0], &arms[1]);
        assert_eq!((r.0, l.0), (Some(Side::Right), Some(Side::Left)));
        assert_eq!(r.1.markers(MarkerRole::Wrist), ["RWRA", "RWRB"]);
        assert_eq!(l.1.markers(MarkerRole::Shoulder), ["LSHO"]);
        for (_, m) in &arms {
            assert_eq!(m.markers(MarkerRole::Ij), ["CLAV"]);
        }
        // Without a side prefix: one map, no side.
        let one = MarkerMap::parse_arms("shoulder=A,elbow=B,wrist=C,hand=D").unwrap();
        assert_eq!(one.len(), 1);
        assert_eq!(one[0].0, None);
        // An arm lacking a required landmark is named.
        let e = MarkerMap::parse_arms(
            "right.shoulder=A,right.elbow=B,right.wrist=C,right.hand=D,left.shoulder=E",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("the left arm has no `left.elbow`"), "{e}");
    }
    use super::*;

    fn labels(names: &[&str]) -> Vec<String> {
        names.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn parse_example_and_round_trip() {
        let spec = "shoulder=ACRO_tip,elbow=EPICl,wrist=STYLr+STYLu,hand=INDEX+LASTC,\
                    hand_frame=INDEX+LASTC+MEDH+LATH";
        let map = MarkerMap::parse(spec).unwrap();
        assert_eq!(map.markers(MarkerRole::Wrist), ["STYLr", "STYLu"]);
        assert_eq!(map.markers(MarkerRole::HandFrame).len(), 4);
        assert!(map.markers(MarkerRole::C7).is_empty());
        assert_eq!(MarkerMap::parse(&map.to_string()).unwrap(), map);
    }

    #[test]
    fn parse_aliases_whitespace_and_case_of_keys() {
        let map = MarkerMap::parse(
            " Shoulder = RSHO , elbow=RELB, wrist=RWRA + RWRB, hand=RFIN, T1=C7, t10=T10, ",
        )
        .unwrap();
        assert_eq!(map.markers(MarkerRole::C7), ["C7"]);
        assert_eq!(map.markers(MarkerRole::T8), ["T10"]);
        assert_eq!(map.markers(MarkerRole::Wrist), ["RWRA", "RWRB"]);
    }

    #[test]
    fn parse_errors_name_the_item() {
        let base = "shoulder=A,elbow=B,wrist=C,hand=D";
        let cases = [
            (
                format!("{base},knee=E"),
                "knee=E",
                "unknown landmark `knee`",
            ),
            (format!("{base},c7"), "c7", "no `=`"),
            (format!("{base},c7=X+"), "c7=X+", "empty marker name"),
            (format!("{base},elbow=E"), "elbow=E", "given twice"),
            (format!("{base},t8=X+X"), "t8=X+X", "listed twice"),
            (
                format!("{base},hand_frame=X+Y"),
                "hand_frame=X+Y",
                "at least 3",
            ),
        ];
        for (spec, item, what) in cases {
            let err = MarkerMap::parse(&spec).unwrap_err();
            let msg = err.to_string();
            assert!(
                matches!(&err, LandmarkError::BadItem { item: i, .. } if i == item),
                "{spec}: {msg}"
            );
            assert!(msg.contains(what), "{msg}");
            assert!(msg.contains("landmark=MARKER"), "{msg}");
        }
        let err = MarkerMap::parse("shoulder=A,elbow=B,wrist=C").unwrap_err();
        assert_eq!(
            err,
            LandmarkError::MissingRequired {
                landmark: MarkerRole::Hand
            }
        );
        assert!(err.to_string().contains("hand=MARKER"));
    }

    #[test]
    fn axes_take_exactly_two_markers_first_minus_second() {
        let base = "shoulder=A,elbow=B,wrist=C,hand=D";
        for bad in ["elbow_axis=L", "elbow_axis=L+M+N", "wrist_axis=R"] {
            let e = MarkerMap::parse(&format!("{base},{bad}")).unwrap_err();
            assert!(e.to_string().contains("exactly 2 markers"), "{bad}: {e}");
        }
        let map = MarkerMap::parse(&format!("{base},elbow_axis=L+M")).unwrap();
        let r = resolve(&map, &labels(&["A", "B", "C", "D", "L", "M"])).unwrap();
        let mut pts = vec![Some([0.0, 0.0, 0.0]); 6];
        pts[4] = Some([0.3, 0.5, 0.1]);
        pts[5] = Some([0.3, 0.45, 0.1]);
        let mut f = r.new_frame();
        r.compute(&pts, &mut f);
        let a = f.elbow_axis.unwrap();
        assert!((a[1] - 0.05).abs() < 1e-12 && a[0] == 0.0 && a[2] == 0.0);
        pts[5] = None;
        r.compute(&pts, &mut f);
        assert_eq!(f.elbow_axis, None, "one missing marker, no axis");
        assert_eq!(MarkerMap::parse(&map.to_string()).unwrap(), map);
    }
}
