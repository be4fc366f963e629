//! The fuzz loop: generate, execute under `catch_unwind`, check, report. A watchdog thread
//! ends the process (exit code 3) when one execution runs past the time limit, and the
//! memory cap of the installed `armcomfort_alloc_probe::Probe` aborts it; both first save the input
//! being executed to the crash directory. One run at a time per process: the input being
//! executed is process-wide state, so the allocator can save it.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, AtomicUsize, Ordering::Relaxed};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use crate::seeds::Seeds;
use crate::targets::{Outcome, Target};
use crate::{c3d_mut, hash, mcap_mut, ros2_mut, trc_mut};
use armcomfort_alloc_probe as alloc;

/// How a run goes.
#[derive(Debug, Clone)]
pub struct Config {
    /// The reader to fuzz.
    pub target: Target,
    /// The run's seed; with the execution index it fixes every input.
    pub seed: u64,
    /// How many executions to run.
    pub execs: u64,
    /// Failing inputs are written here as `<target>-<hash>.bin`; `None`: kept in the report.
    pub crash_dir: Option<PathBuf>,
    /// One execution longer than this ends the process (exit code 3).
    pub timeout: Duration,
    /// Live heap bytes at which the process aborts (only where `armcomfort_alloc_probe::Probe` is installed).
    pub memory_cap: usize,
    /// A progress line on stderr this often.
    pub progress_every: Option<Duration>,
}

impl Config {
    /// A config with defaults: no crash directory, a 2 s timeout, a 256 MiB memory cap and no progress lines.
    pub fn new(target: Target, seed: u64, execs: u64) -> Config {
        Config {
            target,
            seed,
            execs,
            crash_dir: None,
            timeout: Duration::from_secs(2),
            memory_cap: 256 << 20,
            progress_every: None,
        }
    }
}

/// What kind of failure an execution had.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FailureKind {
    /// The target panicked (caught by `catch_unwind`).
    Panic,
    /// An oracle of [`crate::targets`] failed.
    Insane,
}

/// One failing execution.
#[derive(Debug, Clone)]
pub struct Failure {
    /// The index of the execution in the run.
    pub exec: u64,
    /// Panic or failed oracle.
    pub kind: FailureKind,
    /// The panic message, or the oracle's reason.
    pub message: String,
    /// [`crate::hash`] of the input (the name of the saved file).
    pub hash: u64,
    /// Where the input was saved, if a crash directory was set and the write worked.
    pub saved: Option<PathBuf>,
    /// The failing input; empty past the first 100 failures.
    pub input: Vec<u8>,
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct Report {
    /// The target that was run.
    pub target: Target,
    /// The run's seed.
    pub seed: u64,
    /// Executions done.
    pub execs: u64,
    /// Executions the reader accepted (read, maybe with warnings).
    pub accepted: u64,
    /// Executions the reader refused with an error.
    pub refused: u64,
    /// Wall-clock time of the whole run.
    pub elapsed: Duration,
    /// Wall-clock time of the slowest single execution.
    pub slowest: Duration,
    /// Most heap bytes one execution had live above what was live before it (0 without
    /// `armcomfort_alloc_probe::Probe`).
    pub peak_bytes: usize,
    /// Every failure (the first 100 keep their input).
    pub failures: Vec<Failure>,
}

impl Report {
    /// Executions per second of wall-clock time.
    pub fn execs_per_sec(&self) -> f64 {
        self.execs as f64 / self.elapsed.as_secs_f64().max(1e-9)
    }
}

impl std::fmt::Display for Report {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} executions in {:.1} s ({:.0}/s), {} read, {} refused, slowest {:.1} ms, \
             peak {:.1} MiB above baseline, {} failures",
            self.target.name(),
            self.execs,
            self.elapsed.as_secs_f64(),
            self.execs_per_sec(),
            self.accepted,
            self.refused,
            self.slowest.as_secs_f64() * 1e3,
            self.peak_bytes as f64 / f64::from(1 << 20),
            self.failures.len()
        )
    }
}

// The input being executed, for the allocator and the watchdog (valid while an execution
// runs: the runner keeps the buffer alive and unchanged until the execution returns).
static INPUT_PTR: AtomicPtr<u8> = AtomicPtr::new(std::ptr::null_mut());
static INPUT_LEN: AtomicUsize = AtomicUsize::new(0);
static INPUT_TARGET: AtomicUsize = AtomicUsize::new(usize::MAX);
static CRASH_DIR: Mutex<Option<PathBuf>> = Mutex::new(None);
static RUN_LOCK: Mutex<()> = Mutex::new(());
static LAST_PANIC: Mutex<String> = Mutex::new(String::new());
static IN_EXEC: AtomicBool = AtomicBool::new(false);

type PanicHook = Box<dyn Fn(&std::panic::PanicHookInfo<'_>) + Sync + Send>;

fn current() -> Option<(&'static str, &'static [u8])> {
    let p = INPUT_PTR.load(Relaxed);
    if p.is_null() {
        return None;
    }
    let len = INPUT_LEN.load(Relaxed);
    let target = Target::ALL
        .get(INPUT_TARGET.load(Relaxed))
        .map_or("input", |t| t.name());
    // SAFETY: set from a live Vec by `run_with_executor` before an execution and cleared
    // after it; the callers run while that execution is in progress.
    Some((target, unsafe { std::slice::from_raw_parts(p, len) }))
}

/// Writes `data` as `<dir>/<target>-<hash>.bin`.
pub fn save(dir: &Path, target: &str, data: &[u8]) -> std::io::Result<PathBuf> {
    std::fs::create_dir_all(dir)?;
    let path = dir.join(format!("{target}-{:016x}.bin", hash(data)));
    std::fs::write(&path, data)?;
    Ok(path)
}

fn save_current() -> String {
    let dir = CRASH_DIR.try_lock().ok().and_then(|d| d.clone());
    match (current(), dir) {
        (Some((t, data)), Some(dir)) => match save(&dir, t, data) {
            Ok(p) => format!("input saved as {}", p.display()),
            Err(e) => format!("input not saved ({e})"),
        },
        (Some(_), None) => "no crash directory: input not saved".into(),
        (None, _) => "no execution in progress".into(),
    }
}

/// Called by the allocator, once, when the cap is exceeded.
fn memory_cap_hit(size: usize, live: usize, cap: usize) -> ! {
    let saved = save_current();
    eprintln!(
        "armcomfort-fuzz: memory cap exceeded: an allocation of {size} bytes would make {live} \
         bytes live, over the {cap}-byte cap; {saved}; aborting"
    );
    std::process::abort()
}

struct Watchdog {
    /// Nanoseconds since `base` when the current execution started; `u64::MAX` between them.
    started: AtomicU64,
    stop: AtomicBool,
    base: Instant,
}

fn watch(w: Arc<Watchdog>, timeout: Duration) {
    let nap = (timeout / 4).clamp(Duration::from_millis(5), Duration::from_millis(100));
    while !w.stop.load(Relaxed) {
        std::thread::sleep(nap);
        let s = w.started.load(Relaxed);
        let now = w.base.elapsed().as_nanos() as u64;
        if s != u64::MAX && now.saturating_sub(s) > timeout.as_nanos() as u64 {
            let saved = save_current();
            eprintln!(
                "armcomfort-fuzz: hang: one execution has run for {:.1} s, over the {:.1} s \
                 limit; {saved}; exiting",
                Duration::from_nanos(now - s).as_secs_f64(),
                timeout.as_secs_f64()
            );
            std::process::exit(3);
        }
    }
}

/// The seeds, loaded once per process.
pub fn seeds() -> &'static Seeds {
    static SEEDS: OnceLock<Seeds> = OnceLock::new();
    SEEDS.get_or_init(|| match Seeds::load() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("armcomfort-fuzz: {e}");
            std::process::exit(2)
        }
    })
}

/// The input of one execution of `target`: a seed of its format, mutated (a few unmutated
/// seeds, and now and then one of another format).
pub fn generate(target: Target, seeds: &Seeds, rng: &mut StdRng) -> Vec<u8> {
    let target = if rng.random_bool(0.02) {
        Target::ALL[rng.random_range(0..Target::ALL.len())]
    } else {
        target
    };
    let plain = rng.random_bool(0.02);
    let mut input = match target {
        Target::Mcap | Target::FirstPass => {
            let (s, f) = &seeds.mcap[rng.random_range(0..seeds.mcap.len())];
            if plain {
                s.bytes.clone()
            } else {
                mcap_mut::mutate(rng, f, &seeds.donors)
            }
        }
        Target::Ros2 => {
            let (s, f) = &seeds.ros2[rng.random_range(0..seeds.ros2.len())];
            if plain {
                s.bytes.clone()
            } else {
                ros2_mut::mutate(rng, f, &seeds.donors)
            }
        }
        Target::C3d => {
            let (s, l) = &seeds.c3d[rng.random_range(0..seeds.c3d.len())];
            if plain {
                s.bytes.clone()
            } else {
                c3d_mut::mutate(rng, &s.bytes, l)
            }
        }
        Target::Converted => {
            let (s, f) = &seeds.converted[rng.random_range(0..seeds.converted.len())];
            if plain {
                s.bytes.clone()
            } else {
                mcap_mut::mutate(rng, f, &seeds.donors)
            }
        }
        Target::Trc => {
            let s = &seeds.trc[rng.random_range(0..seeds.trc.len())];
            if plain {
                s.bytes.clone()
            } else {
                trc_mut::mutate(rng, &s.bytes)
            }
        }
    };
    input.truncate(crate::bytes::MAX_INPUT);
    input
}

/// The generator of execution `i` of a run with `seed`.
pub fn exec_rng(seed: u64, i: u64) -> StdRng {
    StdRng::seed_from_u64(seed.rotate_left(32) ^ i.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Runs `target` on `execs` inputs from `seed`.
pub fn run(target: Target, seed: u64, execs: u64) -> Report {
    run_with(&Config::new(target, seed, execs))
}

/// Runs `cfg.target` as `cfg` says (executions, crash directory, timeout, memory cap, progress).
pub fn run_with(cfg: &Config) -> Report {
    let t = cfg.target;
    run_with_executor(cfg, &|data| t.execute(data))
}

/// Like [`run_with`], with inputs generated for `cfg.target` but executed by `exec` (tests
/// give a deliberately failing one to prove the failure paths).
pub fn run_with_executor(cfg: &Config, exec: &dyn Fn(&[u8]) -> Result<Outcome, String>) -> Report {
    let _one_run = RUN_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let seeds = seeds();
    if let Ok(mut d) = CRASH_DIR.lock() {
        d.clone_from(&cfg.crash_dir);
    }
    let cap_before = alloc::cap();
    alloc::set_cap_hook(memory_cap_hit);
    if alloc::installed() {
        alloc::set_cap(cfg.memory_cap);
    }
    // Panics inside an execution are recorded quietly; any other (the harness's own) goes
    // to the previous hook.
    let previous: Arc<PanicHook> = Arc::new(std::panic::take_hook());
    {
        let previous = Arc::clone(&previous);
        std::panic::set_hook(Box::new(move |info| {
            if IN_EXEC.load(Relaxed) {
                if let Ok(mut m) = LAST_PANIC.lock() {
                    *m = info.to_string();
                }
            } else {
                previous(info);
            }
        }));
    }
    let dog = Arc::new(Watchdog {
        started: AtomicU64::new(u64::MAX),
        stop: AtomicBool::new(false),
        base: Instant::now(),
    });
    let watcher = {
        let d = Arc::clone(&dog);
        let timeout = cfg.timeout;
        std::thread::spawn(move || watch(d, timeout))
    };
    let target_index = Target::ALL.iter().position(|&x| x == cfg.target);
    let mut report = Report {
        target: cfg.target,
        seed: cfg.seed,
        execs: 0,
        accepted: 0,
        refused: 0,
        elapsed: Duration::ZERO,
        slowest: Duration::ZERO,
        peak_bytes: 0,
        failures: Vec::new(),
    };
    let start = Instant::now();
    let mut last_progress = start;
    for i in 0..cfg.execs {
        let mut rng = exec_rng(cfg.seed, i);
        let input = generate(cfg.target, seeds, &mut rng);
        INPUT_LEN.store(input.len(), Relaxed);
        INPUT_PTR.store(input.as_ptr().cast_mut(), Relaxed);
        INPUT_TARGET.store(target_index.unwrap_or(usize::MAX), Relaxed);
        let base = alloc::live();
        alloc::reset_peak();
        let t0 = Instant::now();
        dog.started
            .store(dog.base.elapsed().as_nanos() as u64, Relaxed);
        IN_EXEC.store(true, Relaxed);
        let r = catch_unwind(AssertUnwindSafe(|| exec(&input)));
        IN_EXEC.store(false, Relaxed);
        dog.started.store(u64::MAX, Relaxed);
        let took = t0.elapsed();
        report.peak_bytes = report.peak_bytes.max(alloc::peak().saturating_sub(base));
        INPUT_PTR.store(std::ptr::null_mut(), Relaxed);
        report.slowest = report.slowest.max(took);
        report.execs += 1;
        let failure = match r {
            Ok(Ok(Outcome::Accepted)) => {
                report.accepted += 1;
                None
            }
            Ok(Ok(Outcome::Refused)) => {
                report.refused += 1;
                None
            }
            Ok(Err(reason)) => Some((FailureKind::Insane, reason)),
            Err(_) => {
                let msg = LAST_PANIC
                    .lock()
                    .map(|m| m.clone())
                    .unwrap_or_else(|_| "panic".into());
                Some((FailureKind::Panic, msg))
            }
        };
        if let Some((kind, message)) = failure {
            let saved = cfg
                .crash_dir
                .as_ref()
                .and_then(|d| save(d, cfg.target.name(), &input).ok());
            let keep = report.failures.len() < 100;
            report.failures.push(Failure {
                exec: i,
                kind,
                message,
                hash: hash(&input),
                saved,
                input: if keep { input } else { Vec::new() },
            });
        }
        if let Some(every) = cfg.progress_every
            && last_progress.elapsed() >= every
        {
            last_progress = Instant::now();
            report.elapsed = start.elapsed();
            eprintln!("{report}");
        }
    }
    report.elapsed = start.elapsed();
    dog.stop.store(true, Relaxed);
    let _ = watcher.join();
    drop(std::panic::take_hook());
    if let Ok(h) = Arc::try_unwrap(previous) {
        std::panic::set_hook(h);
    }
    alloc::set_cap(cap_before);
    report
}
