//! Bad input to `fsi run`, as a new user gives it: each is refused with the file, the field,
//! the value and what is allowed (or the process and its own words), at once, and the run
//! exits non-zero. One test per class of the bad-input probe of issue 20 that the supervisor
//! owns; the classes owned by a section's crate are unit tests there.

use fsi_tests::{TestRun, bin_dir};
use std::path::Path;
use std::process::Output;
use std::time::{Duration, Instant};

/// `fsi --results <dir>/results run <case>` with `env`, waited for.
fn fsi(run: &TestRun, case: &Path, env: &[(&str, &str)]) -> (Output, Duration) {
    let mut cmd = std::process::Command::new(bin_dir().join("fsi"));
    cmd.args(["--results", run.dir.join("results").to_str().unwrap()])
        .args(["run", case.to_str().unwrap()])
        .env_remove("FSI_TIMEOUT")
        .env_remove("FSI_SPIN_US")
        .env_remove("FSI_ECHO");
    for (k, v) in env {
        cmd.env(k, v);
    }
    let t = Instant::now();
    let out = cmd
        .output()
        .expect("run fsi (cargo build --workspace --bins first)");
    (out, t.elapsed())
}

/// The last line of the supervisor's output.
fn last_line(out: &Output) -> String {
    let text = String::from_utf8_lossy(&out.stderr);
    text.lines().last().unwrap_or("").to_string()
}

fn all(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Class "errors name the run's copy, after a 3 s grace": a bad value in a participant's
/// section names the file the user edited, and comes at once.
#[test]
fn a_bad_participant_section_names_the_users_file_at_once() {
    let run = TestRun::new("bi7");
    let case = run.write_case("end_time = 0.5", "stiffness = -1.0");
    let (out, took) = fsi(&run, &case, &[]);
    let last = last_line(&out);
    let file = case.join("case.toml").display().to_string();
    assert!(!out.status.success(), "{}", all(&out));
    assert!(
        last.contains("failed: exit status 1:")
            && last.contains(&format!(
                "{file}: invalid value dummy.stiffness = -1: must be > 0 (Pa/m)"
            )),
        "{last}\n{}",
        all(&out)
    );
    assert!(!last.contains("results/"), "{last}");
    assert!(took < Duration::from_millis(2500), "took {took:?}");
}

/// Class "the last line without the reason": a participant that fails with a message that
/// is not an error line is named with its own last line.
#[test]
fn a_failing_participant_is_named_with_its_own_words() {
    let run = TestRun::new("bi8");
    let case = run.write_case(
        "end_time = 0.5\nsolid = \"/bin/sh\"\n\
         solid_args = [\"-c\", \"echo 'the disk is on fire' >&2; exit 3\"]",
        "",
    );
    let (out, _) = fsi(&run, &case, &[]);
    assert_eq!(
        last_line(&out),
        "fsi: error: solid failed: exit status 3: the disk is on fire",
        "{}",
        all(&out)
    );
}

/// Class "exit 0 before connecting": the run stops at once naming the participant, instead
/// of the coupler waiting out its start-up timeout.
#[test]
fn a_participant_exiting_0_before_connecting_stops_the_run_at_once() {
    let run = TestRun::new("bi9");
    let case = run.write_case(
        "end_time = 0.5\nstartup_timeout = 60.0\nsolid = \"/bin/sh\"\n\
         solid_args = [\"-c\", \"exit 0\"]",
        "",
    );
    let (out, took) = fsi(&run, &case, &[]);
    assert!(!out.status.success(), "{}", all(&out));
    assert_eq!(
        last_line(&out),
        "fsi: error: solid failed: exited with status 0 before it connected to the coupler",
        "{}",
        all(&out)
    );
    assert!(took < Duration::from_secs(5), "took {took:?}");
}

/// Class "blame with FSI_TIMEOUT": the fluid gives up waiting for its first command because
/// the solid never connects; the solid is named.
#[test]
fn a_solid_that_never_connects_is_blamed_not_the_fluid() {
    let run = TestRun::new("bi10");
    let case = run.write_case(
        "end_time = 0.5\nstartup_timeout = 30.0\nsolid = \"/bin/sh\"\n\
         solid_args = [\"-c\", \"sleep 60\"]",
        "",
    );
    let (out, took) = fsi(&run, &case, &[("FSI_TIMEOUT", "1")]);
    let last = last_line(&out);
    assert!(
        last.starts_with(
            "fsi: error: solid failed: did not connect to the coupler: fluid gave up waiting"
        ) && last.contains("timed out"),
        "{last}\n{}",
        all(&out)
    );
    assert!(took < Duration::from_secs(15), "took {took:?}");
}

/// Class "invalid FSI_* variables": refused before anything starts, with the variable, its
/// value and what is allowed.
#[test]
fn invalid_fsi_variables_are_refused() {
    let run = TestRun::new("bi6");
    let case = run.write_case("end_time = 0.5", "");
    for (var, value, allowed) in [
        (
            "FSI_TIMEOUT",
            "10s",
            "must be a finite number of seconds > 0",
        ),
        ("FSI_TIMEOUT", "0", "must be a finite number of seconds > 0"),
        (
            "FSI_SPIN_US",
            "-1",
            "must be a whole number of microseconds >= 0",
        ),
        ("FSI_ECHO", "everything", "must be \"all\""),
    ] {
        let (out, _) = fsi(&run, &case, &[(var, value)]);
        assert!(!out.status.success(), "{var}={value}: {}", all(&out));
        let last = last_line(&out);
        assert!(
            last.contains(&format!(
                "invalid environment variable {var}=\"{value}\": {allowed}"
            )),
            "{last}"
        );
        assert!(
            !run.dir.join("results").exists(),
            "{var}: a run was started"
        );
    }
}

/// Class "unknown sections", through `fsi run`: a misspelt section stops the run before
/// anything starts, with the file, the line and the allowed names.
#[test]
fn a_misspelt_section_stops_fsi_run() {
    let run = TestRun::new("bi1");
    let case = run.write_case("end_time = 0.5", "");
    let file = case.join("case.toml");
    let mut text = std::fs::read_to_string(&file).unwrap();
    text += "\n[wave]\nheight = 0.1\n";
    std::fs::write(&file, &text).unwrap();
    let line = text.lines().position(|l| l == "[wave]").unwrap() + 1;
    let (out, _) = fsi(&run, &case, &[]);
    let last = last_line(&out);
    assert!(
        last.contains(&format!(
            "{}: line {line}: unknown section [wave] (did you mean [waves]?); allowed sections are [coupling] (coupler)",
            file.display()
        )),
        "{last}"
    );
    assert!(!run.dir.join("results").exists(), "a run was started");
}
