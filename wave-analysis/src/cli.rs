//! The commands of the `wave-analysis` executable (kept in the library so tests run them).

use crate::cases::{G, PaperCase, RHO_WATER, paper_case, table1};
use crate::dispersion::Plate;
use crate::plot::{Figure, Series, Style};
use crate::run::{AnalysisSection, IncidentSource, analyse_run, summary_plots, theory_curves};
use crate::theory::{Converged, PlateProblem, PlateSolution};
use ipc_schema::report::{Entry, Tolerance, VerifyReport};
use std::path::{Path, PathBuf};

/// Points of case 19 at which the paper gives vibration amplitudes (Fig. 5): distance from
/// the weather edge (m).
pub const POINTS_CASE19: [(&str, f64); 5] = [
    ("W_A", 0.1),
    ("W_B", 0.3),
    ("W_C", 0.5),
    ("W_D", 0.7),
    ("W_E", 0.9),
];

/// Explicit case values of `theory` (each overrides the paper case's).
#[derive(Debug, Default, Clone)]
pub struct TheoryArgs {
    /// Table 1 case (1–19) whose values fill the fields left `None`.
    pub paper_case: Option<usize>,
    /// Young's modulus E (Pa).
    pub youngs_modulus: Option<f64>,
    /// Poisson's ratio ν (–).
    pub nu: Option<f64>,
    /// Ice density ρ_i (kg/m³).
    pub rho_i: Option<f64>,
    /// Ice thickness t (m).
    pub thickness: Option<f64>,
    /// Ice length L (m).
    pub length: Option<f64>,
    /// Water depth h (m).
    pub depth: Option<f64>,
    /// Wave period (s).
    pub period: Option<f64>,
    /// Wave height H (m); the plate displacement is given for the incident amplitude H/2.
    pub height: Option<f64>,
}

impl TheoryArgs {
    /// The problem, the wave height and a name for the output folder.
    pub fn resolve(&self) -> Result<(PlateProblem, f64, String), String> {
        let base: Option<PaperCase> = self.paper_case.map(paper_case).transpose()?;
        let pick = |v: Option<f64>, b: Option<f64>, flag: &str| {
            v.or(b).ok_or_else(|| {
                format!(
                    "theory: --{flag} is required (or give --paper-case N for Table 1's values)"
                )
            })
        };
        let b = base.as_ref();
        let problem = PlateProblem {
            plate: Plate {
                youngs_modulus: pick(self.youngs_modulus, b.map(|c| c.youngs_modulus), "E")?,
                poisson: pick(self.nu, b.map(|c| c.poisson), "nu")?,
                density: pick(self.rho_i, b.map(|c| c.rho_ice), "rho-i")?,
                thickness: pick(self.thickness, b.map(|c| c.thickness), "thickness")?,
            },
            length: pick(self.length, b.map(|c| c.length), "length")?,
            depth: pick(self.depth, b.map(|c| c.depth), "depth")?,
            period: pick(self.period, b.map(|c| c.period), "period")?,
            rho_w: RHO_WATER,
            g: G,
        };
        let height = pick(self.height, b.map(|c| c.height), "height")?;
        if !(height.is_finite() && height > 0.0) {
            return Err(format!(
                "theory: --height {height} must be a finite number > 0"
            ));
        }
        let explicit = self.youngs_modulus.is_some()
            || self.nu.is_some()
            || self.rho_i.is_some()
            || self.thickness.is_some()
            || self.length.is_some()
            || self.depth.is_some()
            || self.period.is_some()
            || self.height.is_some();
        let name = match (&base, explicit) {
            (Some(c), false) => c.name(),
            (Some(c), true) => format!("{}-modified", c.name()),
            (None, _) => "custom".to_string(),
        };
        Ok((problem, height, name))
    }
}

/// The Table 1 case named by `theory CASE` (`case19`, `case01`, `19`) or `--paper-case N`.
pub fn parse_case(case: Option<&str>, paper_case: Option<usize>) -> Result<Option<usize>, String> {
    let Some(c) = case else {
        return Ok(paper_case);
    };
    let n = c
        .strip_prefix("case")
        .unwrap_or(c)
        .parse::<usize>()
        .map_err(|_| {
            format!("theory: case `{c}` is not a Table 1 case (case01 … case19 or 1 … 19)")
        })?;
    match paper_case {
        Some(p) if p != n => Err(format!("theory: case `{c}` and --paper-case {p} disagree")),
        _ => Ok(Some(n)),
    }
}

/// Default convergence: R and T change by less than 1e-7 between N and 2N, N ≤ 512.
pub const TOL: f64 = 1e-7;
/// Default largest number N of evanescent open-water modes tried while converging (N
/// doubles from 8; see [`TOL`]).
pub const MAX_N: usize = 512;

fn solve(p: &PlateProblem, modes: Option<usize>, quick: bool) -> Result<Converged, String> {
    match modes {
        Some(n) => {
            let s = p.solve(n).map_err(|e| e.to_string())?;
            Ok(Converged {
                history: vec![(n, s.r, s.t)],
                change: f64::NAN,
                solution: s,
            })
        }
        None => {
            let (tol, max) = if quick { (1e-5, 64) } else { (TOL, MAX_N) };
            p.solve_converged(tol, max).map_err(|e| e.to_string())
        }
    }
}

fn displacement_figure(s: &PlateSolution, length: f64, amplitude: f64, title: &str) -> Figure {
    let xs: Vec<f64> = (0..=400).map(|i| length * i as f64 / 400.0).collect();
    let w: Vec<_> = xs
        .iter()
        .map(|&x| (x, s.displacement(x) * amplitude))
        .collect();
    Figure::new(
        title,
        "distance from weather edge x (m)",
        "plate displacement W (m)",
    )
    .with(Series::new(
        "|W|",
        w.iter().map(|(x, c)| (*x, c.norm())).collect(),
        Style::Line,
    ))
    .with(Series::new(
        "Re W (phase of incident crest at x = 0)",
        w.iter().map(|(x, c)| (*x, c.re)).collect(),
        Style::Dashed,
    ))
    .with(Series::new(
        "Im W",
        w.iter().map(|(x, c)| (*x, c.im)).collect(),
        Style::Dashed,
    ))
}

/// `wave-analysis theory`.
pub fn theory(args: TheoryArgs, modes: Option<usize>, out: Option<PathBuf>) -> Result<(), String> {
    let (p, height, name) = args.resolve()?;
    let c = solve(&p, modes, false)?;
    let s = &c.solution;
    let out = out.unwrap_or_else(|| PathBuf::from("results/theory").join(&name));
    let fg = p.fg();
    println!(
        "case {name}: E = {} Pa, nu = {}, rho_i = {} kg/m3, t = {} m, L = {} m, h = {} m, period = {} s, H = {} m",
        p.plate.youngs_modulus,
        p.plate.poisson,
        p.plate.density,
        p.plate.thickness,
        p.length,
        p.depth,
        p.period,
        height
    );
    println!("  flexural rigidity D = {:.6e} N m", fg.rigidity);
    println!(
        "  open-water wavelength   = {:.6} m (k = {:.6} 1/m)",
        2.0 * std::f64::consts::PI / s.k_open,
        s.k_open
    );
    println!(
        "  under-plate wavelength  = {:.6} m (k = {:.6} 1/m)",
        2.0 * std::f64::consts::PI / s.k_plate,
        s.k_plate
    );
    println!(
        "  R = {:.8}  T = {:.8}  |R + T - 1| = {:.2e}",
        s.r,
        s.t,
        s.energy_error()
    );
    println!(
        "  modes: N = {} evanescent open-water modes (N + 1 open-water, N + 3 plate modes)",
        s.evanescent
    );
    println!("  convergence (N, R, T):");
    for (n, r, t) in &c.history {
        println!("    {n:5} {r:.10} {t:.10}");
    }
    let amp = height / 2.0;
    println!("  plate displacement amplitude |W| for incident amplitude H/2 = {amp} m:");
    for f in [0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0] {
        let x = f * p.length;
        println!("    x = {x:.3} m: {:.6e} m", s.displacement(x).norm() * amp);
    }
    let rows: Vec<Vec<f64>> = (0..=400)
        .map(|i| {
            let x = p.length * i as f64 / 400.0;
            let w = s.displacement(x) * amp;
            vec![x, w.re, w.im, w.norm()]
        })
        .collect();
    crate::signal::write_csv(
        &out.join("W.csv"),
        &["x_m", "re_W_m", "im_W_m", "abs_W_m"],
        &rows,
    )
    .map_err(|e| format!("cannot write {}: {e}", out.join("W.csv").display()))?;
    displacement_figure(s, p.length, amp, &format!("Plate displacement, {name}"))
        .save(&out.join("W.png"))?;
    let (r, t) = theory_curves(&p, 0.3, 3.0, 90);
    let ratio = 2.0 * std::f64::consts::PI / s.k_open / p.length;
    let mut fig = Figure::new(
        format!("Linear theory R, T for the ice and depth of {name}"),
        "λ / L (–)",
        "R, T (–)",
    )
    .with(Series::new("R", r, Style::Line))
    .with(Series::new("T", t, Style::Line))
    .with(Series::new(
        format!("this case (λ/L = {ratio:.3})"),
        vec![(ratio, s.r), (ratio, s.t)],
        Style::Points,
    ));
    fig.y_range = Some((0.0, 1.05));
    fig.save(&out.join("rt_vs_lambda.png"))?;
    println!(
        "  wrote {}/W.csv, W.png, rt_vs_lambda.png (+ .csv)",
        out.display()
    );
    Ok(())
}

/// `wave-analysis analyse`.
pub fn analyse(
    runs: &[PathBuf],
    config: Option<&Path>,
    incident: Option<IncidentSource>,
    out: Option<PathBuf>,
) -> Result<(), String> {
    let mut results = Vec::new();
    let mut configs = Vec::new();
    for run in runs {
        let dest = run.join("analysis");
        let r = analyse_run(run, config, &dest, incident).map_err(|e| e.to_string())?;
        let cfg_path = crate::run::config_path(run, config);
        configs.push(AnalysisSection::read(&cfg_path).map_err(|e| e.to_string())?);
        println!("run {}:", run.display());
        println!(
            "  window [{:.3}, {:.3}] s, {} periods: {}",
            r.window_t0, r.window_t1, r.window_periods, r.window_reason
        );
        println!("  E_incident: {}", r.incident_source);
        for g in &r.gauges {
            println!(
                "  gauge {} (x = {} m): E = {:.6e} m^2, first harmonic {:.6e} m, half peak-to-peak {:.6e} m",
                g.name, g.x, g.energy, g.amplitude, g.half_peak_to_peak
            );
        }
        let show = |v: Option<f64>| v.map(|v| format!("{v:.5}")).unwrap_or_else(|| "-".into());
        println!(
            "  R (separation) = {}, T (separation) = {}; R (eq. 23) = {}, T (eq. 24) = {}; linear theory R = {}, T = {}",
            show(r.r_separated),
            show(r.t_separated),
            show(r.r),
            show(r.t),
            show(r.theory_r),
            show(r.theory_t)
        );
        if r.r.is_some() && r.r_separated.is_some() {
            println!(
                "  (separation fits the incident and reflected waves to several gauges; eq. 23-24 read one gauge each, which in front of the ice depends on where it stands in the partly standing wave)"
            );
        }
        if let Some(d) = r.overwash_mean_depth {
            println!(
                "  mean overwash depth at mid-ice = {d:.6e} m (max {})",
                show(r.overwash_max_depth)
            );
        }
        for p in &r.points {
            println!(
                "  ice point {} (s = {} m): first-harmonic amplitude {:.6e} m, half peak-to-peak {:.6e} m, theory {}",
                p.name,
                p.s,
                p.amplitude,
                p.half_peak_to_peak,
                p.theory
                    .map(|v| format!("{v:.6e} m"))
                    .unwrap_or_else(|| "-".into())
            );
        }
        for w in &r.warnings {
            println!("  warning: {w}");
        }
        println!("  wrote {}", dest.display());
        results.push(r);
    }
    if !runs.is_empty() {
        let out = out.unwrap_or_else(|| match runs {
            [one] => one.join("analysis"),
            _ => runs[0]
                .parent()
                .unwrap_or(Path::new("."))
                .join("analysis-summary"),
        });
        summary_plots(&results, &configs, &out)?;
        crate::signal::write_csv(
            &out.join("runs.csv"),
            &[
                "period_s",
                "height_m",
                "lambda_over_L",
                "R",
                "T",
                "R_separated",
                "overwash_mean_depth_m",
            ],
            &results
                .iter()
                .map(|r| {
                    vec![
                        r.period,
                        r.height,
                        r.lambda_over_l.unwrap_or(f64::NAN),
                        r.r.unwrap_or(f64::NAN),
                        r.t.unwrap_or(f64::NAN),
                        r.r_separated.unwrap_or(f64::NAN),
                        r.overwash_mean_depth.unwrap_or(f64::NAN),
                    ]
                })
                .collect::<Vec<_>>(),
        )
        .map_err(|e| e.to_string())?;
        println!("wrote summary plots to {}", out.display());
    }
    Ok(())
}

/// (case number, R, T, energy error, modes) of one verified case.
type CaseSummary = (f64, f64, f64, f64, f64);

/// Table 1's wavelengths agree with the linear dispersion relation to their 2–3 significant
/// figures: within this relative tolerance (`cases::tests`).
pub const TABLE1_WAVELENGTH_TOLERANCE: f64 = 0.006;

/// Largest |R + T − 1| of the converged linear theory (issue 5: R + T = 1 to 1e-8).
pub const ENERGY_TOLERANCE: f64 = 1e-8;

/// `wave-analysis verify --out PATH`: for case01..case19 of Table 1, R, T, energy_error,
/// wavelength_open (reference: Table 1's stated λ), wavelength_plate, modes; for case19
/// W_A..W_E. Convergence histories go to `<out stem>_convergence.csv`, figures beside.
///
/// * **Checked:** `energy_error` |R + T − 1| against 0 (a lossless scatterer conserves
///   energy), absolute [`ENERGY_TOLERANCE`] = 1e-8 (issue 5; the theory's unit tests assert
///   it from 4 to 40 modes); `wavelength_open` against Table 1's λ of the
///   paper (the linear open-water wavelength, published to 2–3 significant figures),
///   relative [`TABLE1_WAVELENGTH_TOLERANCE`] = 0.6 % (that rounding).
/// * **Reported only** (no published value): R, T, `wavelength_plate`, `modes`, W_A..W_E.
///
/// Fails (after writing every entry and figure) when an entry fails.
pub fn verify(out: &Path, quick: bool) -> Result<(), String> {
    let mut report =
        VerifyReport::create(out).map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    let io = |e: std::io::Error| format!("cannot write {}: {e}", out.display());
    let stem = out.with_extension("");
    let fig_dir = PathBuf::from(format!("{}_figures", stem.display()));
    let mut conv = String::from("case,N,R,T\n");
    let mut summary: Vec<CaseSummary> = Vec::new();
    let mut conv_fig = Figure::new(
        "Mode convergence: change of R between N/2 and N",
        "log10 N (evanescent modes)",
        "log10 |R(N) - R(N/2)| (–)",
    );
    for c in table1() {
        let p = c.problem();
        let conv_result = solve(&p, None, quick)?;
        let s = &conv_result.solution;
        let name = c.name();
        for (n, r, t) in &conv_result.history {
            conv.push_str(&format!("{name},{n},{r},{t}\n"));
        }
        if [1, 10, 19].contains(&c.number) {
            let h = &conv_result.history;
            conv_fig = conv_fig.with(Series::new(
                &name,
                h.windows(2)
                    .map(|w| {
                        (
                            (w[1].0 as f64).log10(),
                            (w[1].1 - w[0].1).abs().max(1e-16).log10(),
                        )
                    })
                    .collect(),
                Style::LinePoints,
            ));
        }
        println!(
            "{name}: R = {:.8}, T = {:.8}, |R+T-1| = {:.1e}, λ_open = {:.5} m (Table 1: {} m), λ_plate = {:.5} m, N = {} (last change {:.1e}; R, T converge like N^-2, so the truncation error is about a third of it)",
            s.r,
            s.t,
            s.energy_error(),
            2.0 * std::f64::consts::PI / s.k_open,
            c.wavelength,
            2.0 * std::f64::consts::PI / s.k_plate,
            s.evanescent,
            conv_result.change
        );
        let entries = [
            Entry::reported(&name, "R", s.r, "-"),
            Entry::reported(&name, "T", s.t, "-"),
            Entry::checked(
                &name,
                "energy_error",
                s.energy_error(),
                0.0,
                "-",
                Tolerance::Absolute(ENERGY_TOLERANCE),
            ),
            // Table 1's λ is the linear open-water wavelength of its period and depth,
            // published to 2–3 significant figures.
            Entry::checked(
                &name,
                "wavelength_open",
                2.0 * std::f64::consts::PI / s.k_open,
                c.wavelength,
                "m",
                Tolerance::Relative(TABLE1_WAVELENGTH_TOLERANCE),
            ),
            Entry::reported(
                &name,
                "wavelength_plate",
                2.0 * std::f64::consts::PI / s.k_plate,
                "m",
            ),
            Entry::reported(&name, "modes", (s.evanescent + 1) as f64, "-"),
        ];
        for e in entries {
            report.push(e).map_err(io)?;
        }
        if c.number == 19 {
            let amp = c.height / 2.0;
            for (q, x) in POINTS_CASE19 {
                let w = s.displacement(x).norm() * amp;
                println!("  {q} (x = {x} m): {w:.6e} m");
                report.push(Entry::reported(&name, q, w, "m")).map_err(io)?;
            }
            displacement_figure(
                s,
                c.length,
                amp,
                "Plate displacement, case19 (H/2 = 0.0085 m)",
            )
            .with(Series::new(
                "points A-E",
                POINTS_CASE19
                    .iter()
                    .map(|(_, x)| (*x, s.displacement(*x).norm() * amp))
                    .collect(),
                Style::Points,
            ))
            .save(&fig_dir.join("case19_W.png"))?;
        }
        summary.push((
            c.number as f64,
            s.r,
            s.t,
            s.energy_error(),
            (s.evanescent + 1) as f64,
        ));
    }
    std::fs::write(format!("{}_convergence.csv", stem.display()), conv).map_err(io)?;
    conv_fig.save(&fig_dir.join("modes_convergence.png"))?;
    let pts = |f: &dyn Fn(&CaseSummary) -> f64| -> Vec<(f64, f64)> {
        summary.iter().map(|s| (s.0, f(s))).collect()
    };
    let mut f = Figure::new(
        "Linear theory, Table 1 cases",
        "Table 1 case (–)",
        "R, T (–)",
    )
    .with(Series::new("R", pts(&|s| s.1), Style::Points))
    .with(Series::new("T", pts(&|s| s.2), Style::Points));
    f.y_range = Some((0.0, 1.05));
    f.save(&fig_dir.join("cases_RT.png"))?;
    Figure::new(
        "Energy error |R + T − 1|",
        "Table 1 case (–)",
        "log10 |R + T − 1| (–)",
    )
    .with(Series::new(
        "energy error",
        pts(&|s| s.3.max(1e-17).log10()),
        Style::Points,
    ))
    .save(&fig_dir.join("cases_energy_error.png"))?;
    // R, T vs λ/L for the ice and depth of cases 1–9 (the paper's Fig. 9 dashed lines).
    let c1 = paper_case(1)?;
    let (r, t) = theory_curves(&c1.problem(), 0.5, 2.5, if quick { 20 } else { 80 });
    let mut f = Figure::new(
        "Linear theory, ice and depth of cases 1-9 (Fig. 9)",
        "λ / L (–)",
        "R, T (–)",
    )
    .with(Series::new("R", r, Style::Dashed))
    .with(Series::new("T", t, Style::Dashed));
    let mut marks_r = Vec::new();
    let mut marks_t = Vec::new();
    for c in table1().into_iter().filter(|c| c.number <= 9) {
        let s = &solve(&c.problem(), None, true)?.solution;
        let ratio = 2.0 * std::f64::consts::PI / s.k_open / c.length;
        marks_r.push((ratio, s.r));
        marks_t.push((ratio, s.t));
    }
    f = f
        .with(Series::new("R, cases 1-9", marks_r, Style::Points))
        .with(Series::new("T, cases 1-9", marks_t, Style::Points));
    f.y_range = Some((0.0, 1.05));
    f.save(&fig_dir.join("cases1-9_rt_vs_lambda.png"))?;
    println!(
        "wrote {} ({} entries), convergence and figures beside it",
        out.display(),
        report.entries().len()
    );
    // a failing entry: the table of failures, then a non-zero exit
    let verdict = report.finish();
    eprint!("{verdict}");
    verdict.into_result()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn case_names() {
        assert_eq!(parse_case(Some("case19"), None), Ok(Some(19)));
        assert_eq!(parse_case(Some("7"), None), Ok(Some(7)));
        assert_eq!(parse_case(None, Some(3)), Ok(Some(3)));
        assert_eq!(
            parse_case(Some("demo"), None).unwrap_err(),
            "theory: case `demo` is not a Table 1 case (case01 … case19 or 1 … 19)"
        );
        assert!(parse_case(Some("case2"), Some(3)).is_err());
    }

    #[test]
    fn theory_args_need_values_or_a_case() {
        let e = TheoryArgs::default().resolve().unwrap_err();
        assert_eq!(
            e,
            "theory: --E is required (or give --paper-case N for Table 1's values)"
        );
        let a = TheoryArgs {
            paper_case: Some(19),
            ..Default::default()
        };
        let (p, h, name) = a.resolve().unwrap();
        assert_eq!((p.period, h, name.as_str()), (0.7, 0.017, "case19"));
        let a = TheoryArgs {
            paper_case: Some(19),
            period: Some(0.9),
            ..Default::default()
        };
        assert_eq!(a.resolve().unwrap().2, "case19-modified");
    }

    #[test]
    fn analyse_several_runs_writes_summary_plots() {
        let root_tmp = tempfile::tempdir().expect("a temporary folder");
        let root = root_tmp.path().to_path_buf();
        let runs = [root.join("ice"), root.join("ice2")];
        crate::run::tests::write_run(&runs[0], 0.0075, 0.01, true);
        crate::run::tests::write_run(&runs[1], 0.005, 0.011, true);
        crate::run::tests::write_run(&root.join("no-ice"), 0.0, 0.0, false);
        let out = root.join("summary");
        analyse(&runs, None, None, Some(out.clone())).unwrap();
        for f in [
            "rt_vs_lambda.png",
            "rt_vs_lambda.csv",
            "overwash_vs_height.png",
            "runs.csv",
        ] {
            assert!(out.join(f).exists(), "{f}");
        }
        assert!(runs[1].join("analysis/summary.json").exists());
        std::fs::remove_dir_all(root).unwrap();
    }

    #[test]
    fn quick_verify_writes_every_entry() {
        let dir_tmp = tempfile::tempdir().expect("a temporary folder");
        let dir = dir_tmp.path().to_path_buf();
        let out = dir.join("theory.json");
        verify(&out, true).unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        let list = v.as_array().unwrap();
        assert_eq!(list.len(), 19 * 6 + 5);
        for e in list {
            let q = e["quantity"].as_str().unwrap();
            assert!(e["value"].is_number(), "{e}");
            // checked: the wavelength against Table 1, the energy error against 0; the
            // others reported only
            if q == "wavelength_open" || q == "energy_error" {
                assert!(e["reference"].is_number(), "{e}");
                assert!(e["tolerance"].is_object(), "{e}");
                assert_eq!(e["pass"], true, "{e}");
            } else {
                assert!(e["reference"].is_null(), "{e}");
                assert!(e["tolerance"].is_null() && e["pass"].is_null(), "{e}");
            }
            if q == "energy_error" {
                assert!(e["value"].as_f64().unwrap() < 1e-8, "{e}");
            }
        }
        assert!(dir.join("theory_figures/case19_W.png").exists());
        std::fs::remove_dir_all(dir).unwrap();
    }
}
