//! The `stockflow` binary: exit codes, flags and atomic output files.

use crate::support::{stockflow, stockflow_with_input};
use std::process::Output;

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

const SHIP: &str = "models/ship_autopilot.lst";
const GOLDEN: &str = "models/ship_autopilot.golden.csv";
const DECAY: &str = "models/exponential_decay.lst";

#[test]
fn run_with_no_flags_runs_the_papers_scenario() {
    let out = stockflow(&["run", SHIP]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let text = stdout(&out);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 202);
    assert!(lines[0].starts_with("time,ALFA11,BETA,OMEGA,PSI,"));
    assert!(lines[201].starts_with("200.0,"));
}

#[test]
fn flags_override_the_listing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.csv");
    let out = stockflow(&[
        "run",
        SHIP,
        "-o",
        path.to_str().unwrap(),
        "--vars",
        "PSI,alfa12",
        "--stop",
        "3",
        "--dt",
        "0.005",
        "--method",
        "rk4",
        "--set",
        "K31=0.8",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(stdout(&out).is_empty());
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "time,PSI,ALFA12");
    // dt 0.005 with the listing's save_every = 1: rows at 0, 1, 2, 3.
    assert_eq!(lines.len(), 5);
    assert!(lines[4].starts_with("3.0,"));
}

#[test]
fn check_summarises_the_model() {
    let out = stockflow(&["check", SHIP]);
    assert_eq!(out.status.code(), Some(0));
    assert!(
        stdout(&out).contains("7 levels, 23 auxiliaries, 27 constants"),
        "{}",
        stdout(&out)
    );
}

#[test]
fn model_errors_exit_with_one() {
    let out = stockflow(&["check", "tests/errors/build/undefined_name.lst"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("undefined name"));
    let out = stockflow(&["run", "no/such/file.lst"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("cannot read no/such/file.lst"));
}

#[test]
fn a_closed_stderr_is_no_panic() {
    // Thousands of errors, far more than a pipe holds, into a pipe whose reader has gone
    // (`stockflow check ... 2>&1 | head -1`).
    let dir = tempfile::tempdir().unwrap();
    let names: Vec<String> = (0..3000).map(|i| format!("A{i}")).collect();
    let path = listing(&dir, "wide.lst", &format!("aux Y = {}\n", names.join("+")));
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_stockflow"))
        .args(["check", &path])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stderr.take());
    assert_eq!(child.wait().unwrap().code(), Some(1));
}

#[test]
fn usage_errors_exit_with_two() {
    for args in [
        vec!["run", SHIP, "--set", "K99=1"],
        vec!["run", SHIP, "--set", "U30=1"],
        vec!["run", SHIP, "--vars", "PSII"],
        vec!["run", SHIP, "--set", "K31"],
        vec!["run", SHIP, "--method", "euler2"],
        vec!["plot", GOLDEN, "-o", "figure.svg", "--vars", "PSII"],
        vec!["compare", GOLDEN, GOLDEN, "--vars", "PSII"],
        vec!["loops", SHIP, "--max-loops", "0"],
        vec!["graph", SHIP, "--around", "K31"],
        vec!["test", SHIP, "--bless", "--rtol", "0.1"],
        vec!["frobnicate"],
    ] {
        let out = stockflow(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
    }
    for args in [
        ["run", SHIP, "--vars", "PSII"].as_slice(),
        &["compare", GOLDEN, GOLDEN, "--vars", "PSII"],
    ] {
        let out = stockflow(args);
        assert!(
            stderr(&out).contains("has a column `PSII` (did you mean `PSI`?)")
                || stderr(&out).contains("no variable `PSII` (did you mean `PSI`?)"),
            "{}",
            stderr(&out)
        );
    }
}

#[test]
fn compare_pairs_rounded_times_within_the_time_tolerance() {
    let dir = tempfile::tempdir().unwrap();
    let third = "0.3333333333333333";
    let ours = stockflow(&[
        "run",
        "models/exponential_decay.lst",
        "--dt",
        third,
        "--save-every",
        third,
    ]);
    let ours_path = dir.path().join("ours.csv");
    std::fs::write(&ours_path, &ours.stdout).unwrap();
    // Another tool's output of the same run, its times rounded to four decimals:
    // X(t) = 100*exp(-t/4), the closed form, to eight significant digits.
    let theirs: String = (0..=60)
        .map(|i| {
            let t = f64::from(i) / 3.0;
            format!("{t:.4},{:.8e}\n", 100.0 * (-t / 4.0).exp())
        })
        .collect();
    let theirs_path = dir.path().join("theirs.csv");
    std::fs::write(&theirs_path, format!("Time,X\n{theirs}")).unwrap();
    let (ours, theirs) = (ours_path.to_str().unwrap(), theirs_path.to_str().unwrap());
    let args = ["compare", theirs, ours, "--rtol", "1e-4"];
    // Without it, only the whole times pair: 40 of each side's rows have no partner.
    let said = String::from_utf8_lossy(&stockflow(&args).stdout).into_owned();
    assert!(said.contains("40 expected rows have no row"), "{said}");
    let out = stockflow(&[&args[..], &["--time-tolerance", "1e-4"]].concat());
    // RK4 at dt = 1/3 is within 1e-4 of the closed form, a time 3e-5 off included.
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let out = stockflow(&["compare", theirs, ours, "--time-tolerance", "-1"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
}

#[test]
fn a_byte_order_mark_takes_no_column() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bom.lst");
    std::fs::write(&path, "\u{feff}aux R = 2*Q\n").unwrap();
    let out = stockflow(&["check", path.to_str().unwrap()]);
    let said = stderr(&out);
    assert!(
        said.contains(&format!("{}:1:11\n", path.display())) && said.contains("1 | aux R = 2*Q\n"),
        "{said}"
    );
}

#[test]
fn a_failed_run_leaves_the_old_output_file_alone() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.csv");
    std::fs::write(&path, "previous results\n").unwrap();
    let out = stockflow(&[
        "run",
        "tests/errors/run/division_by_zero.lst",
        "-o",
        path.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("became infinity"), "{}", stderr(&out));
    assert_eq!(
        std::fs::read_to_string(&path).unwrap(),
        "previous results\n"
    );
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "temporary files left behind: {names:?}");
}

#[test]
fn outputs_never_replace_the_listing_or_each_other() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(crate::support::root().join(DECAY)).unwrap();
    let model = listing(&dir, "decay.lst", &text);
    let figure = dir.path().join("run.svg");
    let figure = figure.to_str().unwrap();
    for args in [
        vec!["run", &model, "-o", &model],
        vec!["run", &model, "--plot", &model],
        vec!["run", &model, "-o", figure, "--plot", figure],
        vec!["graph", &model, "-o", &model],
        vec!["fix", &model, "-o", &model],
    ] {
        let out = stockflow(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        assert_eq!(std::fs::read_to_string(&model).unwrap(), text, "{args:?}");
    }
    let script = format!("run\nsave {model}\n");
    let out = stockflow_with_input(&["repl", &model], &script);
    assert!(
        stdout(&out).contains("is the model listing itself"),
        "{}",
        stdout(&out)
    );
    assert_eq!(std::fs::read_to_string(&model).unwrap(), text);
}

#[test]
fn a_device_or_a_dash_gets_the_output_straight_through() {
    // `-o /dev/stdout` writes into the pipe this test reads; replacing the path with a
    // regular file (as a staged output would) is what broke `-o /dev/null`.
    let dir = tempfile::tempdir().unwrap();
    for target in ["/dev/stdout", "-"] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_stockflow"))
            .args([
                "run",
                &crate::support::root().join(DECAY).to_string_lossy(),
                "-o",
                target,
            ])
            .current_dir(dir.path())
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0), "{target}: {}", stderr(&out));
        assert!(stdout(&out).starts_with("time,X,OUTFLOW\n"), "{target}");
    }
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "a file named `-`"
    );
}

#[test]
fn a_grid_broken_by_a_flag_is_a_usage_error_not_the_listings() {
    // The listing's dt = 0.125 is fine on its own: --stop 7.3 breaks the grid, and
    // --dt 0.3 the listing's save_every = 1.
    for flags in [["--stop", "7.3"], ["--dt", "0.3"]] {
        let out = stockflow(&[&["run", "models/sir_epidemic.lst"][..], &flags].concat());
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {}", stderr(&out));
        assert!(!stderr(&out).contains("set here"), "{}", stderr(&out));
    }
}

#[test]
fn rk45_warns_of_a_model_whose_steps_look_held_down_by_stiffness() {
    let dir = tempfile::tempdir().unwrap();
    // What `run` says on stderr of the listing `text`, which must run.
    let warning = |name: &str, text: &str| {
        let out = stockflow(&["run", &listing(&dir, name, text)]);
        assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
        stderr(&out)
    };
    let stiff = "settings stop = 1, dt = 0.1, method = rk45\ninit X = 0\nflow X = +dt*R\naux R = -1e4*(X - COS(TIME))\n";
    let said = warning("stiff.lst", stiff);
    assert!(said.contains("per dt: the model is stiff"), "{said}");
    // A model that turns stiff only after the start: Robertson's kinetics, whose Jacobian at
    // t = 0 is not, by Hairer's test along the run.
    let robertson = "settings stop = 40, dt = 1, method = rk45\ninit Y1 = 1\nflow Y1 = +dt*(-0.04*Y1 + 1e4*Y2*Y3)\ninit Y2 = 0\nflow Y2 = +dt*(0.04*Y1 - 1e4*Y2*Y3 - 3e7*Y2*Y2)\ninit Y3 = 0\nflow Y3 = +dt*(3e7*Y2*Y2)\n";
    let said = warning("robertson.lst", robertson);
    assert!(
        said.contains("per dt: the model is stiff (19906 of them were held at the edge of its stability, not by its accuracy, the model turning stiff at TIME = 0.04607945)"),
        "{said}"
    );
    // A fast start that soon dies out, beside an oscillation whose accuracy then sets the
    // steps (ros23 takes ten times as many): the linearization at the start alone, which
    // the warning once relied on, called it stiff.
    let fading = "settings stop = 100, dt = 5, method = rk45\ninit X = 1\nflow X = -dt*1e3*X*X\ninit Y = 1\nflow Y = +dt*V\ninit V = 0\nflow V = -dt*Y\n";
    assert_eq!(warning("fading.lst", fading), "");
    // Many steps a dt over an oscillation on a coarse grid are accuracy's, not stiffness.
    let coarse = "settings stop = 400, dt = 40, method = rk45\ninit X = 1\nflow X = +dt*V\ninit V = 0\nflow V = -dt*X\n";
    assert_eq!(warning("coarse.lst", coarse), "");
    let out = stockflow(&["run", SHIP, "--method", "rk45"]);
    assert_eq!(stderr(&out), "");
}

#[test]
fn check_fails_a_model_that_cannot_take_its_first_step() {
    let dir = tempfile::tempdir().unwrap();
    for (init, aux, error) in [
        ("0/0", "1", "`X` became NaN at TIME = 0"),
        (
            "1",
            "SMOOTH(X, 0)",
            "the flow of `A.SMOOTH.1` became NaN at TIME = 0",
        ),
    ] {
        let text =
            format!("settings stop = 10, dt = 1\ninit X = {init}\nflow X = -dt*A\naux A = {aux}\n");
        let model = listing(&dir, "start.lst", &text);
        let out = stockflow(&["check", &model]);
        assert_eq!(out.status.code(), Some(1), "{text}: {}", stdout(&out));
        assert!(stderr(&out).contains(error), "{text}: {}", stderr(&out));
    }
}

#[test]
fn check_takes_the_settings_its_stability_check_asks_for() {
    let dir = tempfile::tempdir().unwrap();
    let model = listing(&dir, "bare.lst", "init X = 1\nflow X = -dt*X\n");
    let out = stockflow(&["check", &model]);
    assert!(stdout(&out).contains("pass --dt"), "{}", stdout(&out));
    let out = stockflow(&["check", &model, "--dt", "3", "--stop", "3"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(stdout(&out).contains("settings: start 0, stop 3, dt 3"));
    assert!(
        stderr(&out).contains("the mode -1 needs dt <= 2"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn output_that_cannot_be_written_fails_the_command() {
    // /dev/full refuses every write (No space left on device).
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        eprintln!("no /dev/full here: not checked");
        return;
    };
    for args in [["check", DECAY], ["linearize", DECAY], ["loops", DECAY]] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_stockflow"))
            .args(args)
            .current_dir(crate::support::root())
            .stdout(full.try_clone().unwrap())
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
        assert!(
            stderr(&out).contains("cannot write output"),
            "{}",
            stderr(&out)
        );
    }
}

#[test]
fn a_const_set_twice_is_refused() {
    let out = stockflow(&["run", DECAY, "--set", "TAU=3", "--set", "tau=4"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("`TAU` is set twice (3 and 4)"),
        "{}",
        stderr(&out)
    );
}

fn listing(dir: &tempfile::TempDir, name: &str, text: &str) -> String {
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

#[test]
fn negative_times_work_in_the_listing_and_on_the_command_line() {
    let dir = tempfile::tempdir().unwrap();
    let file = listing(
        &dir,
        "neg.lst",
        "settings start = -5, stop = -1, dt = 1\naux A = TIME\n",
    );
    let out = stockflow(&["run", &file]);
    assert_eq!(stdout(&out).lines().nth(1), Some("-5.0,-5.0"));
    let out = stockflow(&["run", &file, "--start", "-3"]);
    assert_eq!(
        stdout(&out).lines().nth(1),
        Some("-3.0,-3.0"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn bad_settings_are_usage_errors_on_the_command_line_and_model_errors_in_the_file() {
    for flags in [
        &["--dt", "0"][..],
        &["--dt", "-1"],
        &["--save-every", "0.005"],
        &["--stop", "-1"],
        &["--set", "K31=nan"],
    ] {
        let mut args = vec!["run", SHIP];
        args.extend_from_slice(flags);
        let out = stockflow(&args);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {}", stderr(&out));
    }
    let dir = tempfile::tempdir().unwrap();
    let file = listing(&dir, "bad.lst", "settings stop = 1, dt = 0\naux A = 1\n");
    for command in ["run", "check"] {
        let out = stockflow(&[command, &file]);
        assert_eq!(out.status.code(), Some(1), "{command}");
        assert!(
            stderr(&out).contains("bad.lst:1:20"),
            "{command}: {}",
            stderr(&out)
        );
    }
}

#[test]
fn check_finds_what_run_would_refuse() {
    let dir = tempfile::tempdir().unwrap();
    let file = listing(
        &dir,
        "consts.lst",
        "settings stop = 1, dt = 1\nconst K = 1/0\nconst J = LN(0)\naux A = K + J\n",
    );
    let out = stockflow(&["check", &file]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("`K` evaluates to inf")
            && stderr(&out).contains("`J` evaluates to -inf"),
        "{}",
        stderr(&out)
    );
}

#[cfg(unix)]
#[test]
fn output_files_keep_their_permissions_and_links() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    let real = dir.path().join("real.csv");
    std::fs::write(&real, "old").unwrap();
    std::fs::set_permissions(&real, std::fs::Permissions::from_mode(0o640)).unwrap();
    let link = dir.path().join("link.csv");
    std::os::unix::fs::symlink(&real, &link).unwrap();
    let out = stockflow(&[
        "run",
        "models/smoothing_step.lst",
        "-o",
        link.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(link.is_symlink());
    assert!(std::fs::read_to_string(&real).unwrap().starts_with("time,"));
    let mode = std::fs::metadata(&real).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o640);
}

#[cfg(unix)]
#[test]
fn a_link_to_a_file_not_yet_made_makes_it() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("link.csv");
    std::os::unix::fs::symlink("made.csv", &link).unwrap();
    let out = stockflow(&["run", "models/bathtub.lst", "-o", link.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(link.is_symlink());
    let made = std::fs::read_to_string(dir.path().join("made.csv")).unwrap();
    assert!(made.starts_with("time,"));
}

#[test]
fn output_errors_name_the_users_path_and_why() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nodir").join("x.csv");
    let folder = dir.path().to_str().unwrap();
    for (path, why) in [
        (
            missing.to_str().unwrap(),
            "x.csv: its folder does not exist",
        ),
        (folder, ": it is a folder"),
    ] {
        let out = stockflow(&["run", "models/bathtub.lst", "-o", path]);
        assert_eq!(out.status.code(), Some(1));
        let err = stderr(&out);
        assert!(err.contains(why) && !err.contains(".partial"), "{err}");
    }
}

#[test]
fn a_figure_that_cannot_be_made_leaves_the_csv_as_it_was() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    std::fs::write(&csv, "old").unwrap();
    let csv = csv.to_str().unwrap();
    let nowhere = dir.path().join("nodir").join("f.svg");
    // A figure format it cannot draw is a usage error, found before anything runs.
    for (figure, code) in [("f.txt", 2), (nowhere.to_str().unwrap(), 1)] {
        let out = stockflow(&["run", "models/bathtub.lst", "--plot", figure, "-o", csv]);
        assert_eq!(out.status.code(), Some(code), "{figure}");
        assert_eq!(std::fs::read_to_string(csv).unwrap(), "old", "{figure}");
    }
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[cfg(unix)]
#[test]
fn an_interrupted_run_leaves_no_file() {
    let dir = tempfile::tempdir().unwrap();
    let listing = dir.path().join("long.lst");
    // Few rows, so that the run would take long but write little if the signal were lost.
    let text = "settings stop = 1e9, dt = 1, save_every = 1e6\ninit X = 1\nflow X = -dt*X/1e6\n";
    std::fs::write(&listing, text).unwrap();
    let csv = dir.path().join("long.csv");
    std::fs::write(&csv, "old").unwrap();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_stockflow"))
        .args([
            "run",
            listing.to_str().unwrap(),
            "-o",
            csv.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Once the temporary file is there, the handler (set before it) is too.
    let started = std::time::Instant::now();
    while std::fs::read_dir(dir.path()).unwrap().count() < 3 {
        assert!(started.elapsed().as_secs() < 60, "the run never started");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    // SAFETY: signalling a child this test started and has not yet waited for.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("run cancelled at TIME = "));
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "old");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}

#[cfg(unix)]
#[test]
fn test_finds_listings_past_odd_links_and_refuses_paths_that_are_none() {
    // `models/*`: the listings among the files given are tested, the rest passed over.
    let out = stockflow(&["test", "models/bathtub.lst", "models/bathtub.golden.csv"]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    for name in ["bathtub.lst", "bathtub.golden.csv"] {
        std::fs::copy(format!("models/{name}"), root.join(name)).unwrap();
    }
    std::os::unix::fs::symlink("/nonexistent/x.lst", root.join("dangling.lst")).unwrap();
    std::os::unix::fs::symlink(".", root.join("loop")).unwrap();
    let out = stockflow(&["test", root.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("1 passed, 0 failed"));
    // As `root/*` gives them: a dangling link passed over, a model named twice tested once.
    let (listing, dangling) = (root.join("bathtub.lst"), root.join("dangling.lst"));
    let twice = root.join(".").join("bathtub.lst");
    let args = [&listing, &twice, &dangling].map(|p| p.to_str().unwrap().to_string());
    let out = stockflow(&["test", &args[0], &args[1], &args[2]]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("1 passed, 0 failed"));
    let out = stockflow(&["test", root.join("typo.lst").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("no such file"), "{}", stderr(&out));
}

#[test]
fn a_variable_asked_for_twice_is_refused() {
    let out = stockflow(&["run", "models/bathtub.lst", "--vars", "WATER,water"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("`water` names `WATER` a second time"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn stats_report_the_work() {
    let out = stockflow(&["run", SHIP, "--method", "rk4", "--stats", "--stop", "10"]);
    assert_eq!(out.status.code(), Some(0));
    let err = stderr(&out);
    assert!(
        err.contains("stats: method rk4, 1000 steps, 0 rejected, 4000 rate evaluations"),
        "{err}"
    );
}

#[test]
fn the_implicit_method_needs_no_stability_warning() {
    let out = stockflow(&[
        "run", SHIP, "--method", "ros2", "--dt", "0.125", "--stop", "1",
    ]);
    assert_eq!(out.status.code(), Some(0));
    assert!(!stderr(&out).contains("stability"), "{}", stderr(&out));
}

/// Width and height from a PNG's IHDR chunk.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    assert_eq!(&bytes[12..16], b"IHDR");
    let word = |at: usize| u32::from_be_bytes(bytes[at..at + 4].try_into().unwrap());
    (word(16), word(20))
}

#[test]
fn run_draws_svg_and_png_figures_of_the_requested_size() {
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("ship.svg");
    let out = stockflow(&[
        "run",
        SHIP,
        "--vars",
        "PSI,ALFA12",
        "--plot",
        svg.to_str().unwrap(),
        "--size",
        "640x480",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert!(
        stdout(&out).is_empty(),
        "with --plot and no -o there is no CSV"
    );
    let text = std::fs::read_to_string(&svg).unwrap();
    assert!(
        text.starts_with("<svg")
            && text.contains("width=\"640\"")
            && text.contains("height=\"480\"")
    );
    assert!(
        text.contains("ship_autopilot")
            && text.contains("PSI")
            && text.trim_end().ends_with("</svg>")
    );
    let png = dir.path().join("ship.png");
    let csv = dir.path().join("ship.csv");
    let out = stockflow(&[
        "run",
        SHIP,
        "--plot",
        png.to_str().unwrap(),
        "-o",
        csv.to_str().unwrap(),
        "--vars",
        "PSI",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(png_size(&std::fs::read(&png).unwrap()), (1000, 400));
    assert!(
        std::fs::read_to_string(&csv)
            .unwrap()
            .starts_with("time,PSI\n")
    );
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 3, "temporary files left behind: {names:?}");
}

#[test]
fn plot_draws_an_existing_csv() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("overlay.png");
    let out = stockflow(&[
        "plot",
        "models/predator_prey.golden.csv",
        "-o",
        png.to_str().unwrap(),
        "--overlay",
        "--vars",
        "HARES,LYNXES",
        "--size",
        "800x300",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    assert_eq!(png_size(&std::fs::read(&png).unwrap()), (800, 300));
    let out = stockflow(&[
        "plot",
        "models/predator_prey.golden.csv",
        "-o",
        "figure.pdf",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        stderr(&out).contains("`figure.pdf` is not an .svg or a .png file"),
        "{}",
        stderr(&out)
    );
}

#[test]
fn plots_refuse_what_they_cannot_draw() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("huge.csv");
    std::fs::write(&csv, "time,X\n0,1e300\n1,-1.7e308\n").unwrap();
    let svg = dir.path().join("h.svg");
    let out = stockflow(&["plot", csv.to_str().unwrap(), "-o", svg.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("too large to plot"),
        "{}",
        stderr(&out)
    );
    let png = dir.path().join("b.png");
    let out = stockflow(&[
        "plot",
        "models/bathtub.golden.csv",
        "-o",
        png.to_str().unwrap(),
        "--size",
        "16x16",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("too small"), "{}", stderr(&out));
    let out = stockflow(&["plot", "models/bathtub.golden.csv", "-o", "figure.jpg"]);
    assert!(
        stderr(&out).contains("`figure.jpg` is not an .svg or a .png file"),
        "{}",
        stderr(&out)
    );
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        1,
        "no temporary files left"
    );
}

#[test]
fn fix_refuses_a_listing_it_cannot_make_whole() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.txt");
    std::fs::write(&path, "A = B\nB = A\n").unwrap();
    let out = stockflow(&["fix", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("circular definition"),
        "{}",
        stderr(&out)
    );
    std::fs::write(&path, "init\nflow\naux\n").unwrap();
    let out = stockflow(&["fix", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out).contains("no equations found"),
        "{}",
        stderr(&out)
    );
    // A problem of the paste is shown where it stands, by `fix` and by `run --lenient`.
    std::fs::write(&path, "init X = 0\nflow X = +dt*R\naux R = 2*Q\n").unwrap();
    let place = format!("--> {}:3:11\n", path.display());
    for args in [&["fix"][..], &["run", "--lenient", "--dt", "1"]] {
        let out = stockflow(&[args, &[path.to_str().unwrap()]].concat());
        assert_eq!(out.status.code(), Some(1));
        assert!(
            stderr(&out).contains(&place) && stderr(&out).contains("3 | aux R = 2*Q\n"),
            "{}",
            stderr(&out)
        );
    }
}

#[test]
fn test_says_where_a_golden_file_no_longer_covers_its_listing() {
    let dir = tempfile::tempdir().unwrap();
    let decay =
        "settings stop = 4, dt = 1\ninit S = 10\nflow S = -dt*OUT\naux OUT = S*K\nconst K = 0.5\n";
    let model = listing(&dir, "m.LST", decay);
    listing(&dir, "old.lst", decay);
    let folder = dir.path().to_str().unwrap();
    let out = stockflow(&["test", "--bless", folder]);
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    // Settings changed and a variable added: it passes on the golden file's settings, and
    // says so; the golden file of a renamed listing fails the suite.
    std::fs::write(
        &model,
        decay.replace("stop = 4", "stop = 8") + "aux NEWV = S*2\n",
    )
    .unwrap();
    std::fs::rename(dir.path().join("old.lst"), dir.path().join("new.lst")).unwrap();
    let out = stockflow(&["test", folder]);
    let report = stdout(&out);
    assert_eq!(out.status.code(), Some(1), "{report}");
    for expected in [
        "note: the listing's settings have changed since the golden file was made (stop 8 (golden 4))",
        "note: not in the golden file, so not tested: NEWV",
        "old.golden.csv\nno listing beside it",
        "1 passed, 1 failed",
    ] {
        assert!(report.contains(expected), "{expected}: {report}");
    }
    // Blessing says what it changed.
    let report = stdout(&stockflow(&["test", "--bless", &model]));
    for expected in ["settings: stop 8 (was 4)", "columns added: NEWV"] {
        assert!(report.contains(expected), "{expected}: {report}");
    }
    // A variable gone: the others are still compared.
    std::fs::write(
        &model,
        decay
            .replace("-dt*OUT", "-dt*S*K")
            .replace("aux OUT = S*K\n", ""),
    )
    .unwrap();
    let report = stdout(&stockflow(&["test", &model]));
    assert!(
        report.contains("column `OUT` is missing from the actual output"),
        "{report}"
    );
}

#[test]
fn test_names_the_golden_file_whose_settings_no_run_can_take() {
    let dir = tempfile::tempdir().unwrap();
    let decay = "settings stop = 4, dt = 1\ninit S = 10\nflow S = -dt*S\n";
    let model = listing(&dir, "m.lst", decay);
    assert_eq!(
        stockflow(&["test", "--bless", &model]).status.code(),
        Some(0)
    );
    let golden = dir.path().join("m.golden.csv");
    let text = std::fs::read_to_string(&golden).unwrap();
    for (bad, why) in [
        ("dt=0", "dt must be positive, found 0"),
        ("dt=3", "not a whole number of dt = 3 steps"),
    ] {
        std::fs::write(&golden, text.replacen("dt=1", bad, 1)).unwrap();
        let report = stdout(&stockflow(&["test", &model]));
        let place = format!("{}: its `# settings:` line: ", golden.display());
        assert!(report.contains(&place) && report.contains(why), "{report}");
    }
}

#[test]
fn test_needs_models_to_test() {
    let empty = tempfile::tempdir().unwrap();
    let out = stockflow(&["test", empty.path().to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(stderr(&out).contains("no models (*.lst) found"));
    // Listings without golden files: nothing tested is no pass.
    std::fs::copy("models/bathtub.lst", empty.path().join("bathtub.lst")).unwrap();
    let out = stockflow(&["test", empty.path().to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("nothing was tested"),
        "{}",
        stderr(&out)
    );
}
