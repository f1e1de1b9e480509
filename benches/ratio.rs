//! The performance harness: stockflow against the paper's model hand-written in Rust, timed
//! as whole processes, plus memory and model-building scaling. `cargo bench --bench ratio`
//! prints the table (docs/performance.md explains it).

#[path = "reference/ship.rs"]
mod ship;

use ship::Coding;
use std::io::Write;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The workload of the speed target: Euler, dt = 1e-4, 0..2000, a row every 1000 steps.
const DT: f64 = 1e-4;
const STOP: f64 = 2000.0;
const STRIDE: u64 = 1000;
const MODEL: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/models/ship_autopilot.lst");

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let coding = match args.get(1).map(String::as_str) {
        Some("--reference") => Some(Coding::Fastest),
        Some("--reference-as-written") => Some(Coding::AsWritten),
        _ => None,
    };
    if let Some(coding) = coding {
        let stop: f64 = args[2].parse().expect("stop time");
        return reference(coding, stop);
    }
    let repeats: usize = std::env::var("STOCKFLOW_BENCH_REPEATS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(5);
    // Memory first: a child's peak RSS counts the harness's own memory at the moment it was
    // spawned (Linux carries the pre-exec high-water mark), so measure while that is small.
    memory();
    speed(repeats);
    building(repeats);
}

/// The hand-written model as a program: CSV with the same columns and number format.
fn reference(coding: Coding, stop: f64) {
    let stdout = std::io::stdout().lock();
    let mut out = csv::Writer::from_writer(std::io::BufWriter::with_capacity(1 << 16, stdout));
    let mut header = vec!["time"];
    header.extend(ship::COLUMNS);
    out.write_record(&header).unwrap();
    let mut buffer = ryu::Buffer::new();
    let mut write = |t: f64, values: &[f64; 30]| {
        out.write_field(buffer.format(t)).unwrap();
        for v in values {
            out.write_field(buffer.format(*v)).unwrap();
        }
        out.write_record(None::<&[u8]>).unwrap();
    };
    // A constant coding at each call, so that each loop is compiled for its own.
    let run = match coding {
        Coding::Fastest => ship::simulate(Coding::Fastest, DT, stop, STRIDE, &mut write),
        Coding::AsWritten => ship::simulate(Coding::AsWritten, DT, stop, STRIDE, &mut write),
    };
    if let Err(ship::NotFinite { column, time }) = run {
        panic!("{column} is not finite at TIME = {time}");
    }
    out.flush().unwrap();
}

/// What a finished child process cost.
struct Measured {
    wall: Duration,
    peak_rss_kib: i64,
    stdout: Vec<u8>,
}

// The child is reaped by wait4 below, which also reports its peak memory.
#[allow(clippy::zombie_processes)]
fn measure(command: &mut Command, capture: bool) -> Measured {
    let started = Instant::now();
    let child = command
        .stdout(if capture {
            Stdio::piped()
        } else {
            Stdio::null()
        })
        .stderr(Stdio::inherit())
        .spawn()
        .expect("spawn");
    let pid = child.id() as libc::pid_t;
    let mut stdout = Vec::new();
    if let Some(mut out) = child.stdout {
        std::io::Read::read_to_end(&mut out, &mut stdout).unwrap();
    }
    let mut status = 0;
    // SAFETY: an all-zero rusage is a valid value for the kernel to overwrite.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: pid is our own child, not yet reaped; status and usage are valid for writes.
    let reaped = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let wall = started.elapsed();
    assert_eq!(reaped, pid, "wait4 failed");
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "child failed"
    );
    Measured {
        wall,
        peak_rss_kib: usage.ru_maxrss,
        stdout,
    }
}

fn stockflow(stop: f64, method: &str) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_stockflow"));
    c.args([
        "run",
        MODEL,
        "--dt",
        &DT.to_string(),
        "--stop",
        &stop.to_string(),
    ])
    .args([
        "--save-every",
        &(DT * STRIDE as f64).to_string(),
        "--method",
        method,
    ]);
    c
}

fn handwritten(coding: Coding, stop: f64) -> Command {
    let flag = match coding {
        Coding::Fastest => "--reference",
        Coding::AsWritten => "--reference-as-written",
    };
    let mut c = Command::new(std::env::current_exe().unwrap());
    c.args([flag, &stop.to_string()]);
    c
}

/// One program's runs in `interleaved`: the wall time of each round and the first output.
struct Runs {
    walls: Vec<Duration>,
    stdout: Vec<u8>,
}

impl Runs {
    fn best(&self) -> f64 {
        self.walls.iter().min().unwrap().as_secs_f64()
    }

    /// The median over the rounds of this program's time over `base`'s in the same round.
    fn median_ratio(&self, base: &Runs) -> f64 {
        let mut ratios: Vec<f64> = (self.walls.iter().zip(&base.walls))
            .map(|(a, b)| a.as_secs_f64() / b.as_secs_f64())
            .collect();
        ratios.sort_by(f64::total_cmp);
        ratios[ratios.len() / 2]
    }
}

/// Every program once per round, `repeats` rounds: the machine's speed moves during a run of
/// the harness (by up to 2× here), and taking each program's runs in turn lets every program
/// see the same states, where timing one program's runs and then the next's did not.
fn interleaved(repeats: usize, programs: &[&dyn Fn() -> Command]) -> Vec<Runs> {
    let mut runs: Vec<Runs> = programs
        .iter()
        .map(|_| Runs {
            walls: Vec::new(),
            stdout: Vec::new(),
        })
        .collect();
    for round in 0..repeats {
        for (runs, program) in runs.iter_mut().zip(programs) {
            let measured = measure(&mut program(), true);
            runs.walls.push(measured.wall);
            if round == 0 {
                runs.stdout = measured.stdout;
            }
        }
    }
    runs
}

fn speed(repeats: usize) {
    let steps = (STOP / DT) as u64;
    println!(
        "## Speed: ship autopilot, dt = {DT}, stop = {STOP} ({steps} steps), {repeats} rounds, \
         each program once a round\n"
    );
    println!("| program | best wall s | ns/step | ratio of bests | median ratio in a round |");
    println!("| --- | ---: | ---: | ---: | ---: |");
    let runs = interleaved(
        repeats,
        &[
            &|| handwritten(Coding::Fastest, STOP),
            &|| handwritten(Coding::AsWritten, STOP),
            &|| stockflow(STOP, "euler"),
            &|| stockflow(STOP, "rk4"),
        ],
    );
    let [reference, as_written, euler, rk4] = &runs[..] else {
        unreachable!("four programs")
    };
    for (name, r) in [
        ("hand-written Rust (Euler)", reference),
        ("hand-written, as written and checked", as_written),
        ("stockflow euler", euler),
        ("stockflow rk4", rk4),
    ] {
        let s = r.best();
        println!(
            "| {name} | {s:.3} | {:.1} | {:.2} | {:.2} |",
            s * 1e9 / steps as f64,
            s / reference.best(),
            r.median_ratio(reference)
        );
    }
    println!(
        "\nstockflow euler / hand-written as written and checked (every term evaluated as the \
         listing writes it, every value checked as stockflow does): {:.2} (median ratio in a \
         round {:.2})",
        euler.best() / as_written.best(),
        euler.median_ratio(as_written)
    );
    println!(
        "\nRK4 / Euler per step: {:.2} (median ratio in a round {:.2})",
        rk4.best() / euler.best(),
        rk4.median_ratio(euler)
    );
    let worst = agreement(&reference.stdout, &euler.stdout)
        .max(agreement(&as_written.stdout, &euler.stdout));
    println!(
        "Largest difference, stockflow vs hand-written (every saved value): {worst:e} (relative, or absolute below 1e-12)\n"
    );
}

/// Largest relative difference between two CSV outputs (absolute where both are tiny).
fn agreement(a: &[u8], b: &[u8]) -> f64 {
    let parse = |bytes: &[u8]| -> Vec<Vec<f64>> {
        let text = std::str::from_utf8(bytes).unwrap();
        text.lines()
            .skip(1)
            .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
            .collect()
    };
    let (a, b) = (parse(a), parse(b));
    assert_eq!(a.len(), b.len(), "row counts differ");
    let mut worst = 0.0_f64;
    for (x, y) in a.iter().flatten().zip(b.iter().flatten()) {
        let scale = x.abs().max(y.abs());
        let diff = (x - y).abs();
        worst = worst.max(if scale < 1e-12 { diff } else { diff / scale });
    }
    assert!(
        worst < 1e-9,
        "stockflow and the hand-written model disagree: {worst:e}"
    );
    worst
}

fn memory() {
    println!("## Memory: peak RSS (Euler, dt = {DT})\n");
    println!("| steps | stockflow KiB | hand-written KiB |");
    println!("| ---: | ---: | ---: |");
    for stop in [20.0, 2000.0] {
        // Output goes to /dev/null: the harness holds nothing that a child could inherit.
        let ours = measure(&mut stockflow(stop, "euler"), false).peak_rss_kib;
        let theirs = measure(&mut handwritten(Coding::Fastest, stop), false).peak_rss_kib;
        println!("| {} | {ours} | {theirs} |", (stop / DT) as u64);
    }
    println!();
}

/// A listing of about `n` equations: levels with a decay flow, chains of auxiliaries, consts.
fn generated(n: usize) -> String {
    let mut text = String::from("settings stop = 1, dt = 0.1\n");
    for i in 0..n / 5 {
        let previous = if i == 0 {
            "1".to_string()
        } else {
            format!("B{}", i - 1)
        };
        text.push_str(&format!(
            "const K{i} = {}\ninit L{i} = 1\nflow L{i} = +dt*A{i} -dt*K{i}*L{i}\naux A{i} = {previous} + L{i}*0.5\naux B{i} = MAX(A{i}, K{i})\n",
            i as f64 * 1e-3
        ));
    }
    text
}

fn building(repeats: usize) {
    println!("## Model building: parse + build + lower a generated listing, best of {repeats}\n");
    println!("| equations | ms | µs per equation |");
    println!("| ---: | ---: | ---: |");
    for n in [1_000, 10_000, 100_000] {
        let text = generated(n);
        let best = (0..repeats)
            .map(|_| {
                let started = Instant::now();
                let built = stockflow::compile_text(&text).expect("generated listing builds");
                let fixed = stockflow::eval::lower::Fixed {
                    start: 0.0,
                    stop: 1.0,
                    dt: 0.1,
                };
                stockflow::eval::lower(&built.model, fixed, &[]).expect("lowers");
                started.elapsed()
            })
            .min()
            .unwrap();
        let ms = best.as_secs_f64() * 1e3;
        println!("| {n} | {ms:.1} | {:.2} |", ms * 1e3 / n as f64);
    }
    std::io::stdout().flush().unwrap();
}
