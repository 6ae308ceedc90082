//! `fsi`: the one entry point (started by the `./fsi` script at the repository root, which
//! builds the workspace first).
//!
//! * `fsi verify <area>` and `fsi bench <area>` hand over to the executable that owns the
//!   area, which writes `results/verify/<area>.json` or `results/bench/<area>.json`;
//!   `fsi verify beam` then runs case 19 coupled with each solid and adds the comparison
//!   (not with `--quick`). The owner prints the table of failing entries and exits non-zero
//!   when any entry fails; `fsi verify` then reads the file back, judges it again
//!   ([`ipc_schema::report::Verdict`]), prints the counts and fails too.
//! * `fsi run [CASE]` starts the three participants of a coupled run.

use clap::{Parser, Subcommand};
use ipc_schema::report::{Entry, Tolerance, Verdict, VerifyReport};
use std::path::PathBuf;
use std::process::{Command, ExitCode};

#[derive(Parser)]
#[command(
    name = "fsi",
    version,
    about = "Wave-ice fluid-structure co-simulation: run, verify, benchmark"
)]
struct Cli {
    /// Folder under which `verify/`, `bench/` and run folders are written.
    #[arg(long, global = true, default_value = "results")]
    results: PathBuf,
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a coupled case as three processes (fluid, solid, coupler) under supervision;
    /// results in <results>/<case>/<run-id>/. A case without [coupling] is the fluid's
    /// alone and runs as `fluid-solver run` (results in results/fluid/<case>/).
    Run {
        /// Case folder holding case.toml (default: the built-in demo, cases/case19; with
        /// --resume: the run's own copy, RUN_DIR/case).
        case: Option<PathBuf>,
        /// Go on in the run folder RUN_DIR from its last complete checkpoint (written every
        /// coupling.checkpoint_interval, at the end and on Ctrl-C / SIGTERM); the case may
        /// differ from the run's only in coupling.end_time and coupling.checkpoint_interval.
        #[arg(long, value_name = "RUN_DIR")]
        resume: Option<PathBuf>,
        /// With --resume: take the participants' states even when they were written by
        /// another build of them (a warning instead of a refusal; a state whose layout
        /// changed is still refused).
        #[arg(long, requires = "resume")]
        any_build: bool,
    },
    /// Run the verification cases of one area and write results/verify/<area>.json.
    Verify {
        /// One of: solid, beam, fluid, coupling, theory, turek-hron.
        area: String,
        /// Further arguments for the area's executable (e.g. `--quick`).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Run the benchmark of one area and write results/bench/<area>.json.
    Bench {
        /// One of: solid, fluid, coupling.
        area: String,
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Analyse a finished run folder: R, T, overwash depth, vibration amplitudes, plots.
    Analyse {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Stop-and-resume soak (not for CI): N short coupled runs, each killed with SIGKILL
    /// at a random window and resumed, compared with an unstopped run (`--runs N`,
    /// `--seed S`).
    Soak {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// The study of Huang et al. (2019) from cases/huang2019/table1.toml and template.toml:
    /// runs what has not finished (a stopped run goes on from its last checkpoint), with the
    /// study's progress and the time left, then analyses every finished run and writes
    /// RESULTS/reproduce/{report.md, summary.json, figures/} (RESULTS: --results). Exits
    /// non-zero when a run or an acceptance entry fails.
    Reproduce {
        /// Only these cases of Table 1 (comma-separated numbers, e.g. 1,19).
        #[arg(long, value_delimiter = ',')]
        cases: Option<Vec<u32>>,
        /// Keep finished runs whose case has changed since (the table or the template); by
        /// default they run again.
        #[arg(long)]
        only_missing: bool,
        /// Copy this build's executables into RESULTS/reproduce/bin/ again (the study runs
        /// its own copy, made at the first start, so that stopped runs go on with the build
        /// that wrote their checkpoints); stopped runs then start again.
        #[arg(long)]
        fresh_executables: bool,
        /// The archive of finished runs (reduced outputs, committed to the repository so
        /// that the study outlives a checkout's results/): every finished run is copied
        /// there, and a run finished there with the same case is not run again.
        #[arg(long, default_value = coupler::reproduce::archive::DEFAULT_DIR)]
        archive: PathBuf,
        /// Neither read nor write the archive.
        #[arg(long)]
        no_archive: bool,
        /// Run nothing: analyse the finished runs and write the report.
        #[arg(long, conflicts_with = "generate_only")]
        report_only: bool,
        /// Write the case folders (under RESULTS/reproduce/, or --out) and stop.
        #[arg(long)]
        generate_only: bool,
        /// The folder of table1.toml and template.toml.
        #[arg(long, default_value = "cases/huang2019")]
        study: PathBuf,
        /// Instead of the template's (the paper's 100): fluid cells per wavelength along x,
        /// for a mesh study.
        #[arg(long)]
        cells_per_wavelength: Option<f64>,
        /// Instead of the template's (the paper's 15): cells per wave height in the
        /// free-surface band.
        #[arg(long)]
        cells_per_height: Option<f64>,
        /// Instead of the template's (1 ms): the adaptive window's bound (s), for a mesh
        /// study whose time step follows the mesh.
        #[arg(long)]
        max_dt: Option<f64>,
        /// With --generate-only: the study's case folders go here instead (without the mesh
        /// study's).
        #[arg(long, requires = "generate_only")]
        out: Option<PathBuf>,
    },
    /// Linear thin-plate theory for a case: R, T, plate displacement, wavelengths.
    Theory {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

/// Which executable owns each verification/benchmark area.
const AREAS: &[(&str, &str)] = &[
    ("solid", "solid-solver"),
    ("beam", "beam-solver"),
    ("fluid", "fluid-solver"),
    ("coupling", "coupler"),
    ("theory", "wave-analysis"),
];

fn owner(area: &str) -> Result<&'static str, String> {
    AREAS
        .iter()
        .find(|(a, _)| *a == area)
        .map(|(_, exe)| *exe)
        .ok_or_else(|| {
            let names: Vec<_> = AREAS.iter().map(|(a, _)| *a).collect();
            format!("unknown area '{area}'; allowed: {}", names.join(", "))
        })
}

/// The sibling executable `name` in the folder of this one.
fn sibling(name: &str) -> Result<PathBuf, String> {
    let here = std::env::current_exe().map_err(|e| format!("cannot locate fsi executable: {e}"))?;
    Ok(here.with_file_name(name))
}

/// Runs the sibling executable `name` with `args` and maps its exit status.
fn run_sibling(name: &str, args: &[String]) -> Result<ExitCode, String> {
    let exe = sibling(name)?;
    let status = Command::new(&exe)
        .args(args)
        .status()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    if status.success() {
        Ok(ExitCode::SUCCESS)
    } else {
        Err(format!("{name} failed ({status})"))
    }
}

/// Runs `<exe> <verb> [args...]` and maps its exit status.
fn pass_through(exe_name: &str, verb: &str, args: &[String]) -> Result<ExitCode, String> {
    let exe = sibling(exe_name)?;
    let status = Command::new(&exe)
        .arg(verb)
        .args(args)
        .status()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    if status.success() {
        Ok(ExitCode::SUCCESS)
    } else {
        Err(format!("{exe_name} {verb} failed ({status})"))
    }
}

/// The verdict of a verification file, printed: the counts, and the table of failures when
/// `table` (the owning executable has printed it already otherwise). `Err` when an entry
/// fails.
fn judge(out: &std::path::Path, table: bool) -> Result<Verdict, String> {
    let verdict =
        Verdict::of_file(out).map_err(|e| format!("cannot read {}: {e}", out.display()))?;
    if table {
        eprint!("fsi: {verdict}");
    } else {
        eprintln!("fsi: {}", verdict.summary());
    }
    verdict.clone().into_result().map(|()| verdict)
}

/// Runs `<owner> <verb> --out <results>/<verb>/<area>.json [args...]` from the folder of this
/// executable and returns its exit status; for `verify`, the file's verdict as well (a
/// failing entry is an error even if the owner exited 0).
fn delegate(
    verb: &str,
    area: &str,
    args: &[String],
    results: &std::path::Path,
) -> Result<ExitCode, String> {
    let exe_name = owner(area)?;
    let exe = sibling(exe_name)?;
    let out = results.join(verb).join(format!("{area}.json"));
    let status = Command::new(&exe)
        .arg(verb)
        .arg("--out")
        .arg(&out)
        .args(args)
        .status()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    // the verdict of the entries written (up to a failure of the run too)
    let verdict = (verb == "verify" && out.is_file()).then(|| judge(&out, false));
    if !status.success() {
        return Err(format!(
            "{exe_name} {verb} failed ({status}); entries written so far are in {}",
            out.display()
        ));
    }
    if let Some(v) = verdict {
        v?;
    }
    eprintln!("fsi: wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

/// `fsi verify turek-hron [--quick] [--cases DIR]`: the benchmark's FSI cases as three
/// processes each (`fsi1`; `fsi3` with its own acceleration and again with Aitken's at the
/// same tolerance, `fsi3_aitken`), run under `<results>/verify/turek-hron.runs/`, then
/// `fluid-solver verify-turek-hron`, which runs the CFD cases and writes their entries and
/// the coupled runs' into `results/verify/turek-hron.json`. `--quick`: CFD1 on the coarsest
/// mesh (level 1), and FSI1 there with windows of 0.02 s for the case's 10 s. A coupled run
/// that fails is named and the others go on; the command then fails.
fn turek_hron(args: &[String], results: &std::path::Path) -> Result<ExitCode, String> {
    let out = results.join("verify").join("turek-hron.json");
    let quick = args.iter().any(|a| a == "--quick");
    let cases = args
        .iter()
        .position(|a| a == "--cases")
        .and_then(|k| args.get(k + 1))
        .map_or_else(|| PathBuf::from("cases/verify/turek-hron"), PathBuf::from);
    let root = results.join("verify").join("turek-hron.runs");
    let exe_dir = sibling("fsi")?
        .parent()
        .map(PathBuf::from)
        .ok_or("cannot locate the folder of the fsi executable")?;
    // (entry name, case folder, what the run changes in its case.toml)
    type Edit = fn(&mut toml::Table) -> Result<(), String>;
    // the quick FSI1: the coarsest mesh, windows twice as long, the case's 10 s (the flag
    // still creeps towards its deflection at 6 s: u_y(A) 2.7 % short over 4-6 s)
    let coarse: Edit = |t| {
        set(t, &["fluid", "channel", "level"], toml::Value::Integer(1))?;
        set(t, &["coupling", "dt"], toml::Value::Float(0.02))?;
        set(
            t,
            &["fluid", "participant", "vtk_interval"],
            toml::Value::Float(0.0),
        )?;
        set(t, &["solid", "vtk_interval"], toml::Value::Float(0.0))
    };
    let aitken: Edit = |t| {
        let mut a = toml::Table::new();
        a.insert("type".into(), "aitken".into());
        a.insert("initial_relaxation".into(), toml::Value::Float(0.1));
        set(t, &["coupling", "acceleration"], toml::Value::Table(a))
    };
    let runs: Vec<(&str, &str, Option<Edit>)> = if quick {
        vec![("fsi1", "fsi1", Some(coarse))]
    } else {
        vec![
            ("fsi1", "fsi1", None),
            ("fsi3", "fsi3", None),
            ("fsi3_aitken", "fsi3", Some(aitken)),
        ]
    };
    let mut all = vec!["--out".to_string(), out.display().to_string()];
    all.extend(args.iter().cloned());
    let mut failed = Vec::new();
    for (name, folder, edit) in runs {
        let source = cases.join(folder);
        let case_dir = match edit {
            Some(edit) => edited_case(&source, &root.join("cases").join(name), edit)?,
            None => source,
        };
        eprintln!(
            "[fsi] verify turek-hron: {name} coupled ({})",
            case_dir.display()
        );
        match coupler::supervisor::run(&coupler::supervisor::RunOptions {
            case_dir: case_dir.clone(),
            results: root.clone(),
            exe_dir: exe_dir.clone(),
            resume: None,
            any_build: false,
        }) {
            Ok(run_dir) => {
                all.push("--coupled".into());
                all.push(format!("{name}={}", run_dir.display()));
            }
            Err(e) => {
                eprintln!("[fsi] verify turek-hron: {name} failed: {e}");
                failed.push(format!("{name}: {e}"));
            }
        }
    }
    let run = pass_through("fluid-solver", "verify-turek-hron", &all);
    // the verdict of the entries written (up to a failure of a run too)
    if out.is_file() {
        judge(&out, true)?;
    }
    run?;
    if !failed.is_empty() {
        return Err(format!("coupled runs failed: {}", failed.join("; ")));
    }
    eprintln!("fsi: wrote {}", out.display());
    Ok(ExitCode::SUCCESS)
}

/// Sets `path` (section names, then the key) of a TOML table, creating the sections; an
/// error names a section that is not a table.
fn set(t: &mut toml::Table, path: &[&str], value: toml::Value) -> Result<(), String> {
    let Some((key, sections)) = path.split_last() else {
        return Ok(());
    };
    let mut t = t;
    for (k, s) in sections.iter().enumerate() {
        t = t
            .entry(s.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| format!("[{}] must be a section (a table)", sections[..=k].join(".")))?;
    }
    t.insert(key.to_string(), value);
    Ok(())
}

/// A copy of the case folder `source` in `dir` whose `case.toml` has `edit` applied (the
/// comments are not kept: the copy says at its top what it was made from).
fn edited_case(
    source: &std::path::Path,
    dir: &std::path::Path,
    edit: fn(&mut toml::Table) -> Result<(), String>,
) -> Result<PathBuf, String> {
    let file = source.join("case.toml");
    let text = std::fs::read_to_string(&file)
        .map_err(|e| format!("cannot read {}: {e}", file.display()))?;
    let mut table: toml::Table =
        toml::from_str(&text).map_err(|e| format!("{}: {e}", file.display()))?;
    edit(&mut table).map_err(|e| format!("{}: {e}", file.display()))?;
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let body = toml::to_string(&table).map_err(|e| e.to_string())?;
    let copy = dir.join("case.toml");
    std::fs::write(
        &copy,
        format!(
            "# made by fsi verify turek-hron from {}\n{body}",
            file.display()
        ),
    )
    .map_err(|e| format!("cannot write {}: {e}", copy.display()))?;
    Ok(dir.to_path_buf())
}

/// The coupled part of `fsi verify beam` (skipped with `--quick`): case 19 with the
/// continuum solid (`cases/case19`) and with the beam (`cases/case19-beam`, the same fluid),
/// each run and analysed under `<results>/verify/beam.runs/`. Appended to
/// `results/verify/beam.json`: the beam's first-harmonic amplitude at A-E against the
/// continuum's (within 5 %), both against the linear thin-plate theory, and R (eq. 23), T
/// (eq. 24), the run's wall time and the solid's time per coupling iteration of both
/// (reported, no tolerance). Fails when an entry fails.
fn beam_coupled(results: &std::path::Path) -> Result<ExitCode, String> {
    let out = results.join("verify").join("beam.json");
    let root = results.join("verify").join("beam.runs");
    let exe_dir = sibling("fsi")?
        .parent()
        .map(PathBuf::from)
        .ok_or("cannot locate the folder of the fsi executable")?;
    let mut runs = Vec::new();
    for (solid, case) in [("continuum", "cases/case19"), ("beam", "cases/case19-beam")] {
        eprintln!("[fsi] verify beam: coupled {case} ({solid} solid)");
        let started = std::time::Instant::now();
        let run_dir = coupler::supervisor::run(&coupler::supervisor::RunOptions {
            case_dir: PathBuf::from(case),
            results: root.clone(),
            exe_dir: exe_dir.clone(),
            resume: None,
            any_build: false,
        })
        .map_err(|e| format!("coupled {case}: {e}"))?;
        let wall = started.elapsed().as_secs_f64();
        let dir = run_dir.display().to_string();
        pass_through("wave-analysis", "analyse", std::slice::from_ref(&dir))?;
        runs.push((solid, run_dir, wall));
    }
    let read =
        |p: PathBuf| std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()));
    // point -> [first harmonic, theory], from analysis/amplitudes.csv
    let amplitudes = |dir: &std::path::Path| {
        coupler::bench::runs::amplitude_columns(dir, &["first_harmonic_amplitude_m", "theory_m"])
            .map_err(|e| e.to_string())
    };
    let summary = |dir: &std::path::Path| -> Result<serde_json::Value, String> {
        serde_json::from_str(&read(dir.join("analysis").join("summary.json"))?)
            .map_err(|e| format!("summary.json of {}: {e}", dir.display()))
    };
    // relative tolerance `tol`, or reported (shown beside the theory where one is given)
    let entry =
        |quantity: String, value: f64, reference: Option<f64>, unit: &str, tol: Option<f64>| {
            let e = Entry::new("case19_coupled", quantity, value, reference, unit);
            match tol {
                Some(t) => e.within(Tolerance::Relative(t)),
                None => e,
            }
        };
    let mut entries = Vec::new();
    let (cont, beam) = (amplitudes(&runs[0].1)?, amplitudes(&runs[1].1)?);
    for ((name, c), (_, b)) in cont.iter().zip(&beam) {
        let (c, b, theory) = (&c[0], &b[0], &c[1]);
        entries.push(entry(
            format!("amplitude_{name}_beam"),
            *b,
            Some(*c),
            "m",
            Some(0.05),
        ));
        entries.push(entry(
            format!("amplitude_{name}_beam_vs_theory"),
            *b,
            Some(*theory),
            "m",
            None,
        ));
        entries.push(entry(
            format!("amplitude_{name}_continuum_vs_theory"),
            *c,
            Some(*theory),
            "m",
            None,
        ));
    }
    for (solid, dir, wall) in &runs {
        let s = summary(dir)?;
        let get = |k: &str| s.get(k).and_then(serde_json::Value::as_f64);
        for (q, key, theory) in [
            ("R_eq23", "r", "theory_r"),
            ("R_separation", "r_separated", "theory_r"),
            ("T_eq24", "t", "theory_t"),
        ] {
            if let Some(v) = get(key) {
                entries.push(entry(format!("{q}_{solid}"), v, get(theory), "1", None));
            }
        }
        entries.push(entry(format!("wall_time_{solid}"), *wall, None, "s", None));
        // the solid's callback time per coupling iteration (one implicit step)
        let c: serde_json::Value = serde_json::from_str(&read(dir.join("coupling_summary.json"))?)
            .map_err(|e| format!("coupling_summary.json of {}: {e}", dir.display()))?;
        if let (Some(w), Some(n)) = (c["wall"]["solid"].as_f64(), c["iterations"].as_f64()) {
            let ms = 1e3 * w / n.max(1.0);
            entries.push(entry(
                format!("solid_step_ms_{solid}"),
                ms,
                None,
                "ms",
                None,
            ));
        }
    }
    // the beam-solver's entries stay, an earlier comparison is replaced
    let mut report = VerifyReport::update(&out, |case| case == "case19_coupled")
        .map_err(|e| format!("{}: {e}", out.display()))?;
    for e in entries {
        report
            .push(e)
            .map_err(|e| format!("{}: {e}", out.display()))?;
    }
    eprintln!(
        "fsi: added the coupled case-19 comparison to {}",
        out.display()
    );
    // the verdict of the whole file, the beam-solver's entries and these
    judge(&out, true)?;
    Ok(ExitCode::SUCCESS)
}

/// Options of `fsi bench coupled`.
#[derive(Parser)]
#[command(name = "fsi bench coupled")]
struct CoupledBench {
    /// The case (its [coupling] gives the reference settings).
    #[arg(long, default_value = "cases/case01-paper")]
    case: PathBuf,
    /// End of the spin-up with adaptive windows, s (kept and reused once there).
    #[arg(long, default_value_t = 10.0)]
    spinup_end: f64,
    /// The timed span after it, s.
    #[arg(long, default_value_t = 2.0)]
    span: f64,
    /// Largest adaptive window of the benchmarked settings, s.
    /// Default 1 ms: within 1 % of the paper's fixed 0.5 ms on paper case 1 (2.5 ms: 2 % off
    /// at point D).
    #[arg(long, default_value_t = 0.001)]
    max_dt: f64,
    /// Skip the reference span (and the accuracy comparison).
    #[arg(long)]
    no_reference: bool,
    /// Take the reference span of an earlier run of this benchmark when it is finished and
    /// from the same spin-up and case (to compare other benchmarked settings with it).
    #[arg(long)]
    reuse_reference: bool,
}

/// `fsi bench coupled`: see `coupler::bench::coupled`.
fn bench_coupled(args: &[String], results: &std::path::Path) -> Result<ExitCode, String> {
    let a = CoupledBench::try_parse_from(
        std::iter::once("fsi bench coupled".to_string()).chain(args.iter().cloned()),
    )
    .map_err(|e| e.to_string())?;
    for (name, v) in [
        ("--spinup-end", a.spinup_end),
        ("--span", a.span),
        ("--max-dt", a.max_dt),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(format!("{name} {v}: must be > 0 (s)"));
        }
    }
    let exe_dir = sibling("fsi")?
        .parent()
        .map(PathBuf::from)
        .ok_or("cannot locate the folder of the fsi executable")?;
    let out = results.join("bench").join("coupled.json");
    let json = coupler::bench::coupled::run(&coupler::bench::coupled::Options {
        case: a.case,
        spinup_end: a.spinup_end,
        span: a.span,
        max_dt: a.max_dt,
        reference: !a.no_reference,
        reuse_reference: a.reuse_reference,
        root: results.join("bench").join("coupled.runs"),
        exe_dir,
    })
    .map_err(|e| e.to_string())?;
    ipc_schema::report::write_json(&out, &json).map_err(|e| format!("{}: {e}", out.display()))?;
    eprintln!(
        "fsi: wrote {}\n{}",
        out.display(),
        serde_json::to_string_pretty(&json).unwrap_or_default()
    );
    Ok(ExitCode::SUCCESS)
}

/// `fsi run [CASE] [--resume RUN_DIR]`.
fn run(
    case: Option<&std::path::Path>,
    resume: Option<&std::path::Path>,
    any_build: bool,
    results: &std::path::Path,
) -> Result<ExitCode, String> {
    let case_dir = match (case, resume) {
        (Some(c), _) => PathBuf::from(c),
        (None, Some(r)) => r.join("case"),
        (None, None) => PathBuf::from("cases/case19"),
    };
    let case_dir = if case_dir.is_file() {
        case_dir.parent().map(PathBuf::from).unwrap_or_default()
    } else {
        case_dir
    };
    if !case_dir.join("case.toml").is_file() {
        return Err(format!("{} holds no case.toml", case_dir.display()));
    }
    // a case without [coupling] is the fluid's alone (the cavity, a tank, the Turek-Hron
    // channel's CFD cases): `fluid-solver run` runs it and prints its entries (a file that
    // does not read goes on to the supervisor, whose messages name what is wrong)
    let case_file = case_dir.join("case.toml");
    let fluid_alone = ipc_schema::case::read(&case_file)
        .ok()
        .and_then(|text| {
            ipc_schema::case::section::<serde::de::IgnoredAny>(&text, "coupling", &case_file).ok()
        })
        .is_some_and(|s| s.is_none());
    if fluid_alone && resume.is_none() {
        eprintln!(
            "[fsi] {} has no [coupling]: the fluid alone (fluid-solver run)",
            case_dir.display()
        );
        return pass_through("fluid-solver", "run", &[case_dir.display().to_string()]);
    }
    let exe_dir = sibling("fsi")?
        .parent()
        .map(PathBuf::from)
        .ok_or("cannot locate the folder of the fsi executable")?;
    let options = coupler::supervisor::RunOptions {
        case_dir,
        results: results.to_path_buf(),
        exe_dir,
        resume: resume.map(PathBuf::from),
        any_build,
    };
    match coupler::supervisor::run(&options) {
        // A case that carries an `analysis.toml` is analysed at once (R, T, overwash,
        // vibration amplitudes into RUN/analysis/); the run's own results stay either way.
        Ok(run_dir) if run_dir.join("case").join("analysis.toml").is_file() => {
            let dir = run_dir.display().to_string();
            eprintln!("[fsi] analysing {dir} (case/analysis.toml)");
            pass_through("wave-analysis", "analyse", std::slice::from_ref(&dir))
                .map_err(|e| format!("the run finished ({dir}) but its analysis failed: {e}"))
        }
        Ok(_) => Ok(ExitCode::SUCCESS),
        Err(e @ coupler::supervisor::RunError::Interrupted(_)) => {
            eprintln!("fsi: {e}");
            Ok(ExitCode::from(e.exit_code()))
        }
        Err(e) => Err(e.to_string()),
    }
}

/// What `fsi reproduce` does with the study (see [`Cmd::Reproduce`]).
struct ReproduceMode {
    generate_only: bool,
    report_only: bool,
    only_missing: bool,
    fresh_executables: bool,
    /// The archive of finished runs (None: `--no-archive`).
    archive: Option<PathBuf>,
    /// With `generate_only`: the study's folders go here alone.
    out: Option<PathBuf>,
}

/// `fsi reproduce`: see `coupler::reproduce`.
fn reproduce(
    cases: Option<&[u32]>,
    mode: ReproduceMode,
    study: &std::path::Path,
    (per_wavelength, per_height): (Option<f64>, Option<f64>),
    max_dt: Option<f64>,
    results: &std::path::Path,
) -> Result<ExitCode, String> {
    use coupler::reproduce::{generate, report, run, study as plan, table};
    let t = table::Table1::read(&study.join("table1.toml"))?;
    let mut tpl = generate::Template::read(&study.join("template.toml"))?;
    for (name, v, field) in [
        (
            "--cells-per-wavelength",
            per_wavelength,
            &mut tpl.generate.cells_per_wavelength,
        ),
        (
            "--cells-per-height",
            per_height,
            &mut tpl.generate.cells_per_height,
        ),
    ] {
        if let Some(v) = v {
            if !(v.is_finite() && v >= 2.0) {
                return Err(format!("{name} {v}: must be a number >= 2 (cells)"));
            }
            *field = v;
        }
    }
    if let Some(dt) = max_dt {
        tpl.set_max_dt(dt)?;
    }
    if let Some(out) = &mode.out {
        let runs = t.runs(cases)?;
        let written = generate::write_study(out, &t, &tpl, &runs)?;
        eprintln!(
            "[fsi] reproduce: wrote {} runs and {} companion runs without ice under {}",
            runs.len(),
            written.len() - runs.len(),
            out.display()
        );
        return Ok(ExitCode::SUCCESS);
    }
    let root = results.join("reproduce");
    let mut p = plan::Plan::new(&root, t, &tpl, cases)?;
    if let Some(a) = &mode.archive {
        p = p.with_archive(a);
    }
    p.generate()?;
    let jobs = p.jobs()?;
    // runs finished before the archive knew them
    for j in &jobs {
        run::archive(&p, j);
    }
    let coupled = jobs
        .iter()
        .filter(|j| matches!(j.kind, plan::Kind::Coupled(_)))
        .count();
    eprintln!(
        "[fsi] reproduce: {} runs ({coupled} coupled, {} companions without ice) at {} levels under {}",
        jobs.len(),
        jobs.len() - coupled,
        p.levels.len(),
        root.display()
    );
    if mode.generate_only {
        return Ok(ExitCode::SUCCESS);
    }
    let outcome = if mode.report_only {
        run::Outcome::default()
    } else {
        let exe_dir = sibling("fsi")?
            .parent()
            .map(PathBuf::from)
            .ok_or("cannot locate the folder of the fsi executable")?;
        let exe_dir = run::frozen_executables(&root, &exe_dir, mode.fresh_executables)?;
        run::run_all(
            &p,
            &jobs,
            &run::Options {
                only_missing: mode.only_missing,
                restart_stopped: mode.fresh_executables,
                exe_dir,
            },
        )
    };
    let (analysed, errors) = report::analyse(&p, &jobs);
    let published = PathBuf::from("docs/reproduction/summary.json");
    let entries = report::write(
        &p,
        &jobs,
        &analysed,
        &errors,
        published.is_file().then_some(published.as_path()),
    )?;
    eprintln!(
        "[fsi] reproduce: analysed {} runs; wrote {} and {}",
        analysed.len(),
        root.join("report.md").display(),
        root.join("summary.json").display()
    );
    if published.is_file() {
        eprintln!("{}", report::compare(&entries, &published));
    }
    for e in &errors {
        eprintln!("[fsi] reproduce: {e}");
    }
    for (job, e) in &outcome.failed {
        eprintln!("[fsi] reproduce: {job} failed: {e}");
    }
    let failed: Vec<&ipc_schema::report::Entry> = entries.iter().filter(|e| e.failed()).collect();
    eprintln!("{}", ipc_schema::report::listing(&entries));
    if let Some(sig) = outcome.interrupted {
        eprintln!("[fsi] reproduce: stopped; run it again to go on");
        return Ok(ExitCode::from((128 + sig).clamp(0, 255) as u8));
    }
    if !outcome.failed.is_empty() || !errors.is_empty() || !failed.is_empty() {
        return Err(format!(
            "reproduce: {} runs failed, {} analyses failed, {} of {} entries failed",
            outcome.failed.len(),
            errors.len(),
            failed.len(),
            entries.len()
        ));
    }
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    ipc_schema::logging::init();
    let cli = Cli::parse();
    let result = match &cli.command {
        Cmd::Run {
            case,
            resume,
            any_build,
        } => run(case.as_deref(), resume.as_deref(), *any_build, &cli.results),
        Cmd::Verify { area, args } if area == "turek-hron" => turek_hron(args, &cli.results),
        Cmd::Verify { area, args } if area == "beam" && !args.iter().any(|a| a == "--quick") => {
            delegate("verify", area, args, &cli.results).and_then(|_| beam_coupled(&cli.results))
        }
        Cmd::Verify { area, args } => delegate("verify", area, args, &cli.results),
        Cmd::Bench { area, args } if area == "coupled" => bench_coupled(args, &cli.results),
        Cmd::Bench { area, args } => delegate("bench", area, args, &cli.results),
        Cmd::Analyse { args } => pass_through("wave-analysis", "analyse", args),
        Cmd::Theory { args } => pass_through("wave-analysis", "theory", args),
        Cmd::Soak { args } => run_sibling("restart-soak", args),
        Cmd::Reproduce {
            cases,
            only_missing,
            report_only,
            fresh_executables,
            archive,
            no_archive,
            generate_only,
            study,
            cells_per_wavelength,
            cells_per_height,
            max_dt,
            out,
        } => reproduce(
            cases.as_deref(),
            ReproduceMode {
                generate_only: *generate_only,
                report_only: *report_only,
                only_missing: *only_missing,
                fresh_executables: *fresh_executables,
                archive: (!*no_archive).then(|| archive.clone()),
                out: out.clone(),
            },
            study,
            (*cells_per_wavelength, *cells_per_height),
            *max_dt,
            &cli.results,
        ),
    };
    match result {
        Ok(code) => code,
        Err(msg) => {
            eprintln!("fsi: error: {msg}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A verification file with a failing entry makes `fsi verify` fail (`main` turns the
    /// `Err` into a non-zero exit); reported-only entries do not.
    #[test]
    fn a_failing_entry_fails_the_verification() {
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        let out = dir.join("area.json");
        let mut report = VerifyReport::create(&out).unwrap();
        let tol = Tolerance::Relative(0.01);
        report
            .push(Entry::checked("c", "ok", 1.005, 1.0, "m", tol))
            .unwrap();
        report
            .push(Entry::reported("c", "steps", 12.0, "1"))
            .unwrap();
        let v = judge(&out, true).unwrap();
        assert_eq!((v.entries, v.passed, v.reported), (2, 1, 1));
        report
            .push(Entry::checked("c", "off", 1.02, 1.0, "m", tol))
            .unwrap();
        let e = judge(&out, true).unwrap_err();
        assert!(e.starts_with("1 of 3 entries failed"), "{e}");
        // a file whose `pass` says true is judged again
        let text = std::fs::read_to_string(&out)
            .unwrap()
            .replace("\"pass\": false", "\"pass\": true");
        std::fs::write(&out, text).unwrap();
        assert!(judge(&out, false).is_err());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
