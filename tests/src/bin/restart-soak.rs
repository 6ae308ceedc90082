//! `restart-soak` (`./fsi soak`): N short coupled runs (`cases/test/ice-smoke`, 20 windows,
//! a checkpoint every 4), each killed with SIGKILL (a random process at a random window)
//! and resumed, compared with a run that was not stopped. Reports runs, kills, resumes,
//! failed resumes, mismatches, orphan processes and shared-memory leftovers; exits
//! non-zero unless the last four are zero. Outside CI: a few seconds per run.

use clap::Parser;
use fsi_tests::restart::{
    Rng, differences, killed_and_resumed, leftovers, pids, straight_run, write_case,
};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "restart-soak", version)]
struct Cli {
    /// Number of killed-and-resumed runs.
    #[arg(long, default_value_t = 20)]
    runs: usize,
    /// Seed of the random choices (default: from the clock; printed either way).
    #[arg(long)]
    seed: Option<u64>,
    /// Scratch folder (removed at the end unless something failed).
    #[arg(long, default_value = "results/soak")]
    dir: std::path::PathBuf,
}

fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| s.rsplit(')').next().map(|r| r.trim_start().to_string()))
        .is_some_and(|r| !r.starts_with('Z'))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Some(s) = cli.seed {
        // SAFETY: single-threaded at this point.
        unsafe { std::env::set_var("FSI_TEST_SEED", s.to_string()) };
    }
    let mut rng = Rng::from_env("restart-soak");
    let _ = std::fs::remove_dir_all(&cli.dir);
    if let Err(e) = std::fs::create_dir_all(&cli.dir) {
        eprintln!("restart-soak: cannot create {}: {e}", cli.dir.display());
        return ExitCode::FAILURE;
    }
    let dir = cli.dir.canonicalize().unwrap_or(cli.dir.clone());
    let cli = Cli { dir, ..cli };
    let case = write_case(&cli.dir.join("soak-case"), 0.1, 0.02);
    let before = leftovers();
    let reference = straight_run(&cli.dir.join("reference"), &case);
    let (mut kills, mut resumes, mut failed, mut mismatches, mut orphans) = (0, 0, 0, 0, 0);
    for k in 0..cli.runs {
        let victim = ["fluid", "solid", "coupler"][rng.range(0, 3) as usize];
        let at = rng.range(5, 18) as usize;
        kills += 1;
        match killed_and_resumed(&cli.dir.join(format!("run{k:03}")), &case, victim, at) {
            Ok(s) => {
                resumes += s.resumes;
                let d = differences(&reference, &s.run_dir);
                let stray: Vec<u32> = pids(&s.run_dir)
                    .unwrap_or_default()
                    .into_iter()
                    .map(|(_, p)| p)
                    .filter(|&p| alive(p))
                    .collect();
                orphans += stray.len();
                if !d.is_empty() {
                    mismatches += 1;
                }
                println!(
                    "run {k:3}: {victim:7} killed after {:2} windows, resumed: {}{}",
                    s.at_window,
                    if d.is_empty() {
                        "same histories".to_string()
                    } else {
                        format!("MISMATCH {d:?}")
                    },
                    if stray.is_empty() {
                        String::new()
                    } else {
                        format!(", orphans {stray:?}")
                    }
                );
            }
            Err(e) => {
                failed += 1;
                println!("run {k:3}: {victim} after {at} windows: FAILED: {e}");
            }
        }
    }
    let after: Vec<String> = leftovers()
        .into_iter()
        .filter(|l| !before.contains(l))
        .collect();
    let report = serde_json::json!({
        "runs": cli.runs, "kills": kills, "resumes": resumes, "failed_resumes": failed,
        "mismatches": mismatches, "orphans": orphans, "shared_memory_leftovers": after.len(),
    });
    println!(
        "{}",
        serde_json::to_string_pretty(&report).unwrap_or_default()
    );
    let ok = failed == 0 && mismatches == 0 && orphans == 0 && after.is_empty();
    if ok {
        let _ = std::fs::remove_dir_all(&cli.dir);
        ExitCode::SUCCESS
    } else {
        eprintln!("restart-soak: failures above; kept {}", cli.dir.display());
        ExitCode::FAILURE
    }
}
