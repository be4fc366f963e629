//! `armcomfort inspect`: what an MCAP holds and what `convert` would make of it.

use crate::error::PipelineError;
use crate::setup::landmarks::{MarkerMap, MarkerRole, resolve, side_name};
use crate::setup::presets::{Detection, Preset};
use armcomfort_reader::mcap_input::MarkerSupport;
use armcomfort_reader::{marker_channel_stats, scan};
use std::fmt::Write as _;
use std::path::Path;

/// A printable report.
pub fn inspect(path: &Path, map: Option<&MarkerMap>) -> Result<String, PipelineError> {
    let name = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let mut f = std::fs::File::open(path)
        .map_err(|e| PipelineError::file(&name, format!("cannot open: {e}")))?;
    let ov = scan(&mut f, &name)?;
    let mut out = String::new();
    let secs = |ns: u64| ns as f64 * 1e-9;
    let _ = writeln!(
        out,
        "{name}: {} bytes, {} messages, {} chunks ({}), summary: {}",
        ov.file_size,
        ov.message_count,
        ov.chunk_count,
        if ov.compressions.is_empty() {
            "no chunks".to_string()
        } else {
            ov.compressions.join(", ")
        },
        if ov.has_summary { "yes" } else { "no" }
    );
    if let (Some(a), Some(b)) = (ov.message_start_time, ov.message_end_time) {
        match (utc(a), utc(b)) {
            (Some(ua), Some(ub)) => {
                let _ = writeln!(
                    out,
                    "time: {ua} to {ub} ({:.3} s)",
                    secs(b.saturating_sub(a))
                );
            }
            _ => {
                let _ = writeln!(
                    out,
                    "time: {:.3} s to {:.3} s ({:.3} s)",
                    secs(a),
                    secs(b),
                    secs(b.saturating_sub(a))
                );
            }
        }
    }
    let _ = writeln!(out, "channels:");
    for c in &ov.channels {
        let ch = &c.channel;
        let kind = match &c.marker {
            MarkerSupport::Supported(_) if crate::input::channel::is_output_topic(&ch.topic) => {
                "armcomfort output (solved or measured landmarks, not a recording)".to_string()
            }
            MarkerSupport::Supported(e) => format!("marker channel ({e:?})"),
            MarkerSupport::NotMarkerSchema => String::new(),
            MarkerSupport::Unsupported { reason } => format!("not usable as markers: {reason}"),
        };
        let _ = writeln!(
            out,
            "  {:<24} {} [{} / {}] {} messages {kind}",
            ch.topic,
            if ch.schema_name.is_empty() {
                "(no schema)"
            } else {
                &ch.schema_name
            },
            ch.schema_encoding,
            ch.message_encoding,
            c.message_count
        );
    }
    for w in &ov.warnings {
        let _ = writeln!(out, "warning: {w}");
    }
    let markers: Vec<_> = ov
        .marker_channels()
        .filter(|c| !crate::input::channel::is_output_topic(&c.channel.topic))
        .map(|c| (c.channel.id, c.channel.topic.clone(), c.message_count))
        .collect();
    if markers.is_empty() {
        let _ = writeln!(
            out,
            "no marker channel: `armcomfort convert` needs armcomfort.MarkerFrame (make one with `armcomfort import`) or ROS 2 mocap4r2_msgs/msg/Markers"
        );
        return Ok(out);
    }
    for (id, topic, count) in markers {
        if count == 0 {
            let _ = writeln!(
                out,
                "\nmarker channel {topic}: no messages (nothing to convert)"
            );
            continue;
        }
        let mut f = std::fs::File::open(path)
            .map_err(|e| PipelineError::file(&name, format!("cannot open: {e}")))?;
        let st = marker_channel_stats(&mut f, &name, id)?;
        let dur = match (st.first_time_ns, st.last_time_ns) {
            (Some(a), Some(b)) => secs(b.saturating_sub(a)),
            _ => 0.0,
        };
        let _ = writeln!(
            out,
            "\nmarker channel {}: {} frames, {:.3} s, {} Hz, {} markers",
            st.channel.topic,
            st.frames,
            dur,
            st.rate_hz.map_or("?".into(), |r| format!("{r:.3}")),
            st.names.len()
        );
        if st.duplicate_times > 0 || st.backwards_times > 0 {
            let _ = writeln!(
                out,
                "  time stamps: {} repeated, {} going backwards",
                st.duplicate_times, st.backwards_times
            );
        }
        for (i, n) in st.names.iter().enumerate() {
            let miss = st.missing.get(i).copied().unwrap_or(0);
            let _ = writeln!(
                out,
                "  {:<24} missing {:>6} ({:5.1} %)",
                n,
                miss,
                100.0 * st.missing_fraction(i)
            );
        }
        // The map of each arm convert would solve: both where the set was found for both.
        let arms: Result<Vec<(crate::setup::landmarks::MarkerMap, String)>, _> = match map {
            Some(m) => Ok(vec![(m.clone(), "--map".to_string())]),
            None => Preset::detect(&st.names).map(|d| {
                describe_detection(&mut out, &d);
                let sides: Vec<_> = d.arms.iter().filter_map(|a| a.side).collect();
                let both = sides.len() > 1;
                let chosen: Vec<_> = if both {
                    d.arms.iter().collect()
                } else {
                    vec![d.default_arm()]
                };
                chosen
                    .into_iter()
                    .map(|arm| {
                        let mut label = format!("preset {}", d.preset);
                        if let Some(s) = arm.side {
                            label.push_str(&format!(", {} arm", side_name(s)));
                        }
                        if both {
                            label.push_str("; both arms into one file, --side for one");
                        }
                        (arm.map.clone(), label)
                    })
                    .collect()
            }),
        };
        let arms = match arms {
            Ok(a) => a,
            Err(e) => {
                let _ = writeln!(out, "landmarks: {e}");
                continue;
            }
        };
        for (m, label) in arms {
            describe_map(&mut out, &m, &label, &st.names);
        }
    }
    Ok(out)
}

/// The landmarks of map `m` as convert would use them on `names`, under `label`.
fn describe_map(
    out: &mut String,
    m: &crate::setup::landmarks::MarkerMap,
    label: &str,
    names: &[String],
) {
    match resolve(m, names) {
        Ok(r) => {
            let _ = writeln!(out, "landmarks convert would use ({label}):");
            for l in MarkerRole::ALL {
                let mk = m.markers(l);
                if mk.is_empty() {
                    continue;
                }
                let state = if r.indices(l).is_some() {
                    ""
                } else {
                    "  (left out: not in the recording)"
                };
                let _ = writeln!(out, "  {:<10} = {}{state}", l.name(), mk.join(" + "));
            }
            for w in &r.warnings {
                let _ = writeln!(out, "  note: {w}");
            }
        }
        Err(e) => {
            let _ = writeln!(out, "landmarks: {e}");
        }
    }
}

/// Which preset matched, for which arm(s), and which of its markers each arm lacks.
fn describe_detection(out: &mut String, d: &Detection) {
    let _ = writeln!(
        out,
        "marker set: {} ({}), {}",
        d.preset,
        d.preset.source(),
        d.arms_text()
    );
    for a in &d.arms {
        let who = a
            .side
            .map_or("markers".to_string(), |s| format!("{} arm", side_name(s)));
        let total = a.found.len() + a.missing.len();
        if a.missing.is_empty() {
            let _ = writeln!(out, "  {who}: all {total} of its markers");
        } else {
            let _ = writeln!(
                out,
                "  {who}: {} of its {total} markers, missing {}",
                a.found.len(),
                armcomfort_reader::shown::list(&a.missing, ", ")
            );
        }
    }
}

/// Log times from 1990 on are Unix time (rosbag2 and live recorders stamp so; `import` starts
/// at 0): as UTC, e.g. `2025-12-06T05:46:40.000Z`. Written out here because nothing else in
/// the build needs a date crate.
fn utc(ns: u64) -> Option<String> {
    const FROM_1990_NS: u64 = 631_152_000 * 1_000_000_000;
    if ns < FROM_1990_NS {
        return None;
    }
    let secs = ns / 1_000_000_000;
    let (days, rem) = ((secs / 86_400) as i64, secs % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's `civil_from_days`).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    Some(format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}.{:03}Z",
        rem / 3_600,
        rem % 3_600 / 60,
        rem % 60,
        ns % 1_000_000_000 / 1_000_000
    ))
}

#[cfg(test)]
mod utc_tests {
    use super::utc;

    #[test]
    fn unix_times_print_as_utc_and_small_times_do_not() {
        assert_eq!(
            utc(1_765_000_000_123_000_000).as_deref(),
            Some("2025-12-06T05:46:40.123Z")
        );
        // 2000-02-29 (a leap day) 23:59:59.
        assert_eq!(
            utc(951_868_799_000_000_000).as_deref(),
            Some("2000-02-29T23:59:59.000Z")
        );
        assert_eq!(utc(5_790_000_000), None);
    }
}
