//! The fuzz harness in the test suite: a short fixed-seed run per target, every kept
//! regression input through every target (without catching panics), and proof that the
//! failure paths work (a panicking target, an insane result, a hang, the memory cap).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use armcomfort_fuzz::runner::{exec_rng, generate, seeds};
use armcomfort_fuzz::targets::check_recording;
use armcomfort_fuzz::{
    Config, FailureKind, Outcome, Target, hash, regressions_dir, run, run_with_executor,
};

#[global_allocator]
static A: armcomfort_alloc_probe::Probe = armcomfort_alloc_probe::Probe;

/// Executions per target in the suite (about 30 s in all on the project's 2-core machine).
fn short_run(t: Target) -> u64 {
    match t {
        Target::Mcap | Target::Ros2 | Target::Converted => 5_000,
        Target::FirstPass => 8_000,
        Target::C3d | Target::Trc => 40_000,
    }
}

#[test]
fn short_fixed_seed_run_per_target_has_no_failures() {
    for t in Target::ALL {
        let r = run(t, 12, short_run(t));
        eprintln!("{r}");
        for f in &r.failures {
            eprintln!("  exec {} {:?}: {}", f.exec, f.kind, f.message);
        }
        assert!(r.failures.is_empty(), "{r}");
        assert_eq!(r.execs, short_run(t));
        // The mutations make both readable and refused inputs.
        assert!(r.accepted > r.execs / 20, "{r}");
        assert!(r.refused > r.execs / 20, "{r}");
        // The memory cap's allocator is installed and measured something.
        assert!(r.peak_bytes > 0, "{r}");
    }
}

#[test]
fn inputs_depend_only_on_the_seed_and_the_execution_index() {
    for t in Target::ALL {
        for i in [0u64, 1, 999, 123_456] {
            let a = generate(t, seeds(), &mut exec_rng(5, i));
            let b = generate(t, seeds(), &mut exec_rng(5, i));
            assert_eq!(hash(&a), hash(&b), "{} exec {i}", t.name());
        }
        let a = generate(t, seeds(), &mut exec_rng(5, 1));
        let b = generate(t, seeds(), &mut exec_rng(6, 1));
        assert_ne!(a, b, "{}", t.name());
    }
}

#[test]
fn every_seed_is_read_by_its_target() {
    let s = seeds();
    for (seed, _) in &s.mcap {
        for t in [Target::Mcap, Target::FirstPass] {
            assert_eq!(
                t.execute(&seed.bytes),
                Ok(Outcome::Accepted),
                "{} {}",
                t.name(),
                seed.name
            );
        }
    }
    for (seed, _) in &s.c3d {
        assert_eq!(
            Target::C3d.execute(&seed.bytes),
            Ok(Outcome::Accepted),
            "{}",
            seed.name
        );
    }
    for seed in &s.trc {
        assert_eq!(
            Target::Trc.execute(&seed.bytes),
            Ok(Outcome::Accepted),
            "{}",
            seed.name
        );
    }
    for (seed, _) in &s.ros2 {
        // The bags with the corpus's marker names are set up under the UE_ADL preset; the one
        // named by index (`marker_<i>`) matches no built-in marker set and is refused sanely.
        let expect = if seed.name.contains("by_index") {
            Outcome::Refused
        } else {
            Outcome::Accepted
        };
        assert_eq!(
            Target::FirstPass.execute(&seed.bytes),
            Ok(expect),
            "{}",
            seed.name
        );
        for t in [Target::Mcap, Target::Ros2] {
            assert_eq!(
                t.execute(&seed.bytes),
                Ok(Outcome::Accepted),
                "{} {}",
                t.name(),
                seed.name
            );
        }
    }
    for (seed, _) in &s.converted {
        assert_eq!(
            Target::Converted.execute(&seed.bytes),
            Ok(Outcome::Accepted),
            "{}",
            seed.name
        );
    }
    assert_eq!(s.converted.len(), 4);
    assert_eq!(s.mcap.len(), 14);
    assert_eq!(s.ros2.len(), 18);
    assert_eq!(s.c3d.len(), 2);
    assert_eq!(s.trc.len(), 8);
}

#[test]
fn every_kept_regression_input_goes_through_every_target_without_panicking() {
    let dir = regressions_dir();
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "bin"))
        .collect();
    files.sort();
    assert!(
        !files.is_empty(),
        "no regression inputs in {}",
        dir.display()
    );
    for p in &files {
        let data = std::fs::read(p).unwrap();
        for t in Target::ALL {
            // Not caught: a panic fails this test with its own message.
            let base = armcomfort_alloc_probe::live();
            armcomfort_alloc_probe::reset_peak();
            let r = t.execute(&data);
            let peak = armcomfort_alloc_probe::peak().saturating_sub(base);
            assert!(r.is_ok(), "{} on {}: {r:?}", t.name(), p.display());
            // Within the long run's cap, with room for the other tests running alongside.
            assert!(
                peak < 192 << 20,
                "{} on {}: {peak} bytes at once",
                t.name(),
                p.display()
            );
        }
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("armcomfort-fuzz-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn saved(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .map(|rd| rd.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default()
}

#[test]
fn a_panicking_target_is_caught_reported_and_its_input_saved() {
    let dir = temp_dir("panic");
    let cfg = Config {
        crash_dir: Some(dir.clone()),
        ..Config::new(Target::Trc, 3, 300)
    };
    let r = run_with_executor(&cfg, &|data| {
        if data.len() % 5 == 0 {
            panic!("deliberate panic on {} bytes", data.len());
        }
        Ok(Outcome::Accepted)
    });
    assert_eq!(r.execs, 300, "the run goes on after a panic");
    assert!(!r.failures.is_empty() && r.failures.len() < 150, "{r}");
    for f in &r.failures {
        assert_eq!(f.kind, FailureKind::Panic);
        assert!(f.message.contains("deliberate panic"), "{}", f.message);
        let path = f.saved.as_ref().expect("saved");
        assert_eq!(std::fs::read(path).unwrap(), f.input);
        assert_eq!(hash(&f.input), f.hash);
        assert!(
            path.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("trc-"),
            "{}",
            path.display()
        );
    }
    assert_eq!(r.accepted as usize + r.failures.len(), 300);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_insane_result_is_a_failure() {
    let r = run_with_executor(&Config::new(Target::C3d, 3, 100), &|data| {
        if data.first() == Some(&0) {
            Err("insane".into())
        } else {
            Ok(Outcome::Refused)
        }
    });
    assert!(
        r.failures
            .iter()
            .all(|f| f.kind == FailureKind::Insane && f.saved.is_none())
    );
    assert_eq!(r.refused as usize + r.failures.len(), 100);
}

#[test]
fn the_recording_oracle_rejects_visible_nan_markers_and_ragged_frames() {
    let (seed, _) = &seeds().c3d[0];
    let mut rec = armcomfort_reader::read_c3d(&seed.bytes, "x.c3d").unwrap();
    assert_eq!(check_recording(&rec, "x.c3d"), Ok(()));
    let good = rec.clone();
    rec.frames[3].points[1] = Some([f64::NAN, 0.0, 0.0]);
    assert!(
        check_recording(&rec, "x.c3d")
            .unwrap_err()
            .contains("visible marker")
    );
    let mut rec = good.clone();
    rec.frames[2].points.pop();
    assert!(
        check_recording(&rec, "x.c3d")
            .unwrap_err()
            .contains("labels")
    );
    let mut rec = good;
    rec.warnings.push("a warning without the file name".into());
    assert!(
        check_recording(&rec, "x.c3d")
            .unwrap_err()
            .contains("file name")
    );
}

/// Runs this test binary again with only `child_process_entry`, in mode `mode`.
fn child(mode: &str, dir: &Path) -> std::process::Output {
    Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "child_process_entry",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("ARMCOMFORT_FUZZ_CHILD", mode)
        .env("ARMCOMFORT_FUZZ_DIR", dir)
        .output()
        .unwrap()
}

/// Does nothing unless started by [`child`]: then hangs or allocates past the cap.
#[test]
fn child_process_entry() {
    let Ok(mode) = std::env::var("ARMCOMFORT_FUZZ_CHILD") else {
        return;
    };
    let dir = PathBuf::from(std::env::var("ARMCOMFORT_FUZZ_DIR").unwrap());
    let cfg = Config {
        crash_dir: Some(dir),
        timeout: Duration::from_millis(300),
        memory_cap: 64 << 20,
        ..Config::new(Target::Trc, 1, 10)
    };
    run_with_executor(&cfg, &|_| {
        if mode == "hang" {
            std::thread::sleep(Duration::from_secs(30));
        } else {
            let v = vec![1u8; 128 << 20];
            std::hint::black_box(&v);
        }
        Ok(Outcome::Accepted)
    });
    unreachable!("the child should have been stopped");
}

#[test]
fn a_hang_is_stopped_by_the_watchdog_and_its_input_saved() {
    let dir = temp_dir("hang");
    let out = child("hang", &dir);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{stderr}");
    assert!(
        stderr.contains("hang: one execution has run for"),
        "{stderr}"
    );
    let files = saved(&dir);
    assert_eq!(files.len(), 1, "{files:?}");
    let first = generate(Target::Trc, seeds(), &mut exec_rng(1, 0));
    assert_eq!(std::fs::read(&files[0]).unwrap(), first);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_memory_cap_aborts_and_saves_the_input() {
    let dir = temp_dir("cap");
    let out = child("alloc", &dir);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("memory cap exceeded: an allocation of 134217728 bytes"),
        "{stderr}"
    );
    let files = saved(&dir);
    assert_eq!(files.len(), 1, "{files:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ros2_seeds_are_the_three_bags_in_six_layouts_and_decode_every_marker_message_cleanly() {
    use armcomfort_reader::mcap_input::MarkerSupport;
    let s = seeds();
    for bag in armcomfort_fuzz::seeds::ROS2_BAGS {
        let stem = bag.trim_end_matches(".mcap");
        let n = s
            .ros2
            .iter()
            .filter(|(seed, _)| seed.name.starts_with(&format!("{stem}-")))
            .count();
        assert_eq!(n, 6, "{bag}");
    }
    for (seed, f) in &s.ros2 {
        let r = armcomfort_reader::MessageReader::new(std::io::Cursor::new(&seed.bytes), "s.mcap")
            .unwrap();
        let mut decoded = 0;
        let mut decoder = None;
        for m in r {
            let m = m.unwrap();
            assert_eq!(m.channel.message_encoding, "cdr", "{}", seed.name);
            assert!(
                matches!(m.channel.marker_support(), MarkerSupport::Supported(_)),
                "{}",
                seed.name
            );
            assert_eq!(m.channel.id, f.channel_id);
            let d = decoder.get_or_insert_with(|| {
                armcomfort_reader::MarkerDecoder::new("s.mcap", &m.channel).unwrap()
            });
            let frame = d.decode(&m.data).unwrap();
            assert!(frame.names.len() > 10, "{}", seed.name);
            decoded += 1;
        }
        // Cut short like the other MCAP seeds.
        assert_eq!(decoded, 60, "{}", seed.name);
    }
    // Both byte orders are among them.
    let big_endian = s.ros2.iter().filter(|(_, f)| {
        let m = armcomfort_fuzz::ros2_mut::first_message(f).unwrap();
        m[..2] == [0, 0]
    });
    assert_eq!(big_endian.count(), 6);
}

/// A `Markers` schema whose markers take no bytes on the wire (`float64[0] x`), so the count
/// is bounded only by the message's length.
fn zero_byte_markers_file(count: u32) -> Vec<u8> {
    let text = "std_msgs/Header header\nmocap4r2_msgs/Marker[] markers\n\
        ===\nMSG: mocap4r2_msgs/Marker\nint8[0] marker_index\ngeometry_msgs/Point translation\n\
        ===\nMSG: std_msgs/Header\nint32 sec\n\
        ===\nMSG: geometry_msgs/Point\nfloat64[0] x\nfloat64[0] y\nfloat64[0] z\n";
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .create(std::io::Cursor::new(Vec::new()))
        .unwrap();
    let schema = w
        .add_schema("mocap4r2_msgs/msg/Markers", "ros2msg", text.as_bytes())
        .unwrap();
    let ch = w
        .add_channel(schema, "/markers", "cdr", &Default::default())
        .unwrap();
    let mut msg = vec![0, 1, 0, 0, 0, 0, 0, 0];
    msg.extend_from_slice(&count.to_le_bytes());
    msg.resize(msg.len() + count as usize, 0);
    w.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 1,
            publish_time: 1,
        },
        &msg,
    )
    .unwrap();
    w.finish().unwrap();
    w.into_inner().into_inner()
}

#[test]
fn a_million_markers_of_zero_bytes_are_refused_without_building_their_values() {
    let data = zero_byte_markers_file(1_000_000);
    // A zstd chunk: the file is small, the message 1 MB.
    assert!(data.len() < 10_000, "{}", data.len());
    let base = armcomfort_alloc_probe::live();
    armcomfort_alloc_probe::reset_peak();
    let r = Target::Ros2.execute(&data);
    let peak = armcomfort_alloc_probe::peak().saturating_sub(base);
    assert!(r.is_ok(), "{r:?}");
    // Before: about 270 bytes of values per marker, 270 MB, past the harness's 256 MiB cap.
    assert!(peak < 32 << 20, "{peak} bytes at once");
    let ch = armcomfort_reader::MessageReader::new(std::io::Cursor::new(&data), "z.mcap")
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    let mut d = armcomfort_reader::MarkerDecoder::new("z.mcap", &ch.channel).unwrap();
    let e = d.decode(&ch.data).unwrap_err().to_string();
    assert!(
        e.contains("field markers: the message holds more than"),
        "{e}"
    );
}
