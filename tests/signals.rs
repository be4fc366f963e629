//! A conversion stopped by SIGINT, SIGTERM, SIGHUP or a file-size limit says why, exits
//! non-zero and leaves no partial file; a partial left by a run killed outright (SIGKILL) is
//! named and removed by the next run to that output, while a running conversion's partial is
//! left alone.
use armcomfort_e2e::*;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_armcomfort");

/// Long enough (about a second or more) to be caught while it writes.
fn long_input(dir: &Path) -> PathBuf {
    let p = dir.join("long.mcap");
    box_replay(&p, 60_000);
    p
}

fn partials(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(".out.mcap.partial-")
        })
        .map(|e| e.path())
        .collect();
    v.sort();
    v
}

fn start(input: &Path, out: &Path) -> Child {
    Command::new(BIN)
        .args([
            "convert",
            input.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits until the running conversion has created its partial output.
fn wait_for_partial(dir: &Path, child: &mut Child) -> PathBuf {
    let t0 = Instant::now();
    loop {
        if let Some(p) = partials(dir).pop() {
            return p;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the conversion ended before it could be signalled"
        );
        assert!(t0.elapsed() < Duration::from_secs(60), "no partial file");
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn kill(child: &Child, signal: &str) {
    let s = Command::new("kill")
        .args(["-s", signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(s.success());
}

fn stopped_by(signal: &str, number: i32, words: &str) {
    let dir = tempfile::tempdir().unwrap();
    let input = long_input(dir.path());
    let out = dir.path().join("out.mcap");
    let mut child = start(&input, &out);
    wait_for_partial(dir.path(), &mut child);
    kill(&child, signal);
    let o = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(128 + number), "{stderr}");
    assert!(stderr.contains(words), "{stderr}");
    assert!(stderr.contains("long.mcap"), "names the file: {stderr}");
    assert!(
        partials(dir.path()).is_empty(),
        "a partial file survived {signal}"
    );
    assert!(!out.exists());
}

#[test]
fn sigint_stops_the_conversion_and_removes_its_partial_file() {
    stopped_by("INT", 2, "interrupted by SIGINT");
}

#[test]
fn sigterm_stops_the_conversion_and_removes_its_partial_file() {
    stopped_by("TERM", 15, "interrupted by SIGTERM");
}

#[test]
fn sighup_stops_the_conversion_and_removes_its_partial_file() {
    stopped_by("HUP", 1, "interrupted by SIGHUP");
}

#[test]
fn a_file_size_limit_is_a_clean_error_with_no_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    let input = long_input(dir.path());
    let out = dir.path().join("out.mcap");
    // 20,000 blocks of 1 kB: the output is a few hundred MB.
    let o = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -f 20000; exec {BIN} convert {} -o {}",
            input.display(),
            out.display()
        ))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "an error, not SIGXFSZ: {stderr}");
    assert!(stderr.contains("File too large"), "{stderr}");
    assert!(
        stderr.contains("file-size limit"),
        "says what to do: {stderr}"
    );
    assert!(partials(dir.path()).is_empty());
    assert!(!out.exists());
}

#[test]
fn a_killed_runs_partial_is_named_and_removed_by_the_next_run_to_that_output() {
    let dir = tempfile::tempdir().unwrap();
    let input = long_input(dir.path());
    let out = dir.path().join("out.mcap");
    let mut killed = start(&input, &out);
    let stale = wait_for_partial(dir.path(), &mut killed);
    kill(&killed, "KILL");
    killed.wait().unwrap();
    assert_eq!(partials(dir.path()), std::slice::from_ref(&stale));

    let r = convert_with(BIN, &sample("box_transfer.mcap"), &out, &[]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    let said = format!("{}{}", r.stdout, r.stderr);
    let name = stale.file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        said.contains("removed") && said.contains(&name) && said.contains("killed"),
        "names the stale partial it removed: {said}"
    );
    assert!(partials(dir.path()).is_empty());
    assert!(out.exists());
}

#[test]
fn a_running_conversions_partial_is_not_taken_for_a_stale_one() {
    let dir = tempfile::tempdir().unwrap();
    let input = long_input(dir.path());
    let out = dir.path().join("out.mcap");
    let mut running = start(&input, &out);
    let live = wait_for_partial(dir.path(), &mut running);

    let r = convert_with(BIN, &sample("box_transfer.mcap"), &out, &[]);
    assert_eq!(r.status, 0, "{}", r.stderr);
    assert!(!format!("{}{}", r.stdout, r.stderr).contains("removed"));
    assert!(
        live.exists(),
        "the running conversion's partial was removed"
    );
    assert!(out.exists());

    kill(&running, "INT");
    let o = running.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(130));
    assert!(partials(dir.path()).is_empty());
}
