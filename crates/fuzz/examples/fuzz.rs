//! The long fuzz run:
//!
//! ```text
//! cargo run --release -p armcomfort-fuzz --example fuzz -- --execs 1000000 --seed 1 [--target mcap|c3d|trc|first-pass|ros2|converted|all]
//! ```
//!
//! `--target all` (the default) splits the executions evenly over the six targets. Failing
//! inputs are saved in `crates/fuzz/regressions/` (or `--crash-dir DIR`); the process exits 1
//! if any execution failed, aborts past the memory cap (`--cap-mib`, 256) and exits 3 on an
//! execution longer than `--timeout-ms` (2000).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use armcomfort_fuzz::{Config, Target, regressions_dir, run_with};

#[global_allocator]
static A: armcomfort_alloc_probe::Probe = armcomfort_alloc_probe::Probe;

struct Args {
    execs: u64,
    seed: u64,
    targets: Vec<Target>,
    crash_dir: PathBuf,
    timeout: Duration,
    cap: usize,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        execs: 10_000,
        seed: 1,
        targets: Target::ALL.to_vec(),
        crash_dir: regressions_dir(),
        timeout: Duration::from_secs(2),
        cap: 256 << 20,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        let number = |v: String| {
            v.replace('_', "")
                .parse::<u64>()
                .map_err(|e| format!("{v}: {e}"))
        };
        match flag.as_str() {
            "--execs" => a.execs = number(value()?)?,
            "--seed" => a.seed = number(value()?)?,
            "--target" => {
                let v = value()?;
                a.targets = if v == "all" {
                    Target::ALL.to_vec()
                } else {
                    vec![Target::parse(&v).ok_or_else(|| {
                        format!("unknown target {v:?}: mcap, c3d, trc, first-pass, ros2 or all")
                    })?]
                };
            }
            "--crash-dir" => a.crash_dir = PathBuf::from(value()?),
            "--timeout-ms" => a.timeout = Duration::from_millis(number(value()?)?),
            "--cap-mib" => {
                a.cap = usize::try_from(number(value()?)?).map_err(|e| e.to_string())? << 20
            }
            "-h" | "--help" => {
                return Err(
                    "usage: fuzz [--execs N] [--seed N] [--target mcap|c3d|trc|first-pass|ros2|converted|all] \
                            [--crash-dir DIR] [--timeout-ms MS] [--cap-mib MIB]"
                        .into(),
                );
            }
            other => return Err(format!("unknown argument {other:?} (see --help)")),
        }
    }
    Ok(a)
}

fn main() -> ExitCode {
    let a = match parse() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let per = a.execs / a.targets.len() as u64;
    let started = Instant::now();
    let mut total = 0u64;
    let mut failures = 0usize;
    for (k, &t) in a.targets.iter().enumerate() {
        // The remainder goes to the last target.
        let n = if k + 1 == a.targets.len() {
            a.execs - per * (a.targets.len() as u64 - 1)
        } else {
            per
        };
        let cfg = Config {
            crash_dir: Some(a.crash_dir.clone()),
            timeout: a.timeout,
            memory_cap: a.cap,
            progress_every: Some(Duration::from_secs(60)),
            ..Config::new(t, a.seed, n)
        };
        let r = run_with(&cfg);
        println!("{r}");
        for f in &r.failures {
            println!(
                "  exec {} {:?}: {} ({})",
                f.exec,
                f.kind,
                f.message,
                f.saved
                    .as_ref()
                    .map_or("not saved".to_string(), |p| p.display().to_string())
            );
        }
        total += r.execs;
        failures += r.failures.len();
    }
    let secs = started.elapsed().as_secs_f64();
    println!(
        "total: {total} executions in {secs:.1} s ({:.0}/s), seed {}, {failures} failures",
        total as f64 / secs.max(1e-9),
        a.seed
    );
    if failures > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}
