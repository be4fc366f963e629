//! Marker sets found by their names: `inspect` says which preset, for which arm(s) and what
//! it lacks; `convert` with no map solves as with the map written out; a near miss names the
//! missing markers and the map to write.
use armcomfort_e2e::*;
use std::path::Path;

const BIN: &str = env!("CARGO_BIN_EXE_armcomfort");

fn angles(out: &Path) -> Vec<Vec<(String, f64)>> {
    read_mcap(out).channels["/arm/joint_angles"]
        .decoded()
        .iter()
        .map(|m| joints(m, "angle").into_iter().collect())
        .collect()
}

#[test]
fn a_corpus_trial_converts_without_a_map_as_with_the_corpus_map() {
    let dir = tempfile::tempdir().unwrap();
    let trial = test_data("ue_adl/ADL001FR1.trc");
    let axes = ["--up", "z", "--forward", "y", "--no-viz"];
    let found = dir.path().join("found.mcap");
    let r = convert_with(BIN, &trial, &found, &axes);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    assert!(
        r.stdout.contains("preset ue-adl, right arm from --side"),
        "{}",
        r.stdout
    );
    let mapped = dir.path().join("mapped.mcap");
    let mut args = vec!["--map", UE_ADL_MAP];
    args.extend(axes);
    let r = convert_with(BIN, &trial, &mapped, &args);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    let (a, b) = (angles(&found), angles(&mapped));
    assert_eq!(a.len(), 339);
    assert_eq!(a, b, "the preset's solve is the explicit map's");
}

#[test]
fn inspect_and_convert_find_both_arms_of_a_two_armed_trial() {
    let dir = tempfile::tempdir().unwrap();
    let trial = test_data("ue_adl/both_arms/ADL001CL1_both.trc");
    let mcap = dir.path().join("both.mcap");
    import(BIN, &trial, &mcap);
    let r = run_bin(BIN, &["inspect", mcap.to_str().unwrap()]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let out = &r.stdout;
    assert!(
        out.contains("marker set: ue-adl-protocol (UE_ADL protocol marker names")
            && out.contains("), right and left arms\n"),
        "{out}"
    );
    assert!(
        out.contains("  right arm: all 12 of its markers\n"),
        "{out}"
    );
    assert!(out.contains("  left arm: all 12 of its markers\n"), "{out}");
    assert!(
        out.contains(
            "landmarks convert would use (preset ue-adl-protocol, left arm; both arms into \
             one file, --side for one):\n  shoulder   = LGTH\n"
        ),
        "{out}"
    );
    assert!(
        out.contains(
            "landmarks convert would use (preset ue-adl-protocol, right arm; both arms into \
             one file, --side for one):\n  shoulder   = RGTH\n"
        ),
        "{out}"
    );
    // One arm of it with --side, named in the summary with the other found too.
    let out = dir.path().join("left.mcap");
    let r = convert_with(BIN, &mcap, &out, &["--side", "left", "--no-viz"]);
    assert_eq!(r.status, 0, "{}{}", r.stdout, r.stderr);
    assert!(
        r.stdout
            .contains("preset ue-adl-protocol, left arm, right arm found too (shoulder=LGTH,"),
        "{}",
        r.stdout
    );
}

#[test]
fn a_near_miss_names_what_it_lacks_and_the_map_to_write() {
    // The corpus trial under Plug-in Gait names, its hand marker under another name.
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(test_data("ue_adl/ADL001FR1.trc")).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    lines[3] = lines[3]
        .replace("\tSHOULDER\t", "\tS:RSHO\t")
        .replace("\tELBOW_LAT\t", "\tS:RELB\t")
        .replace("\tWRIST_RAD\t", "\tS:RWRA\t")
        .replace("\tWRIST_ULN\t", "\tS:RWRB\t")
        .replace("\tHAND\t", "\tS:HANDX\t");
    let renamed = dir.path().join("renamed.trc");
    std::fs::write(&renamed, lines.join("\n") + "\n").unwrap();
    let r = convert_with(BIN, &renamed, &dir.path().join("out.mcap"), &[]);
    fails(
        &r,
        "renamed.trc",
        &[
            "plug-in-gait (right arm) lacks RFIN",
            "--map \"shoulder=RSHO,elbow=RELB,wrist=RWRA+RWRB,hand=MARKER,wrist_axis=RWRA+RWRB\"",
        ],
    );
    assert!(!dir.path().join("out.mcap").exists());
}
