//! The study's plan and its state on disk: which runs it makes at which resolution, where
//! each one lives, and whether it has finished, can go on from a checkpoint, or has yet to
//! start.
//!
//! # Folders (under `results/reproduce/`, `ROOT` below)
//!
//! One folder `ROOT/cpw<N>/` per resolution (a *level*, N cells per wavelength): the
//! study's own (the template's resolution) and each other of the mesh study (`[mesh_study]`
//! of the template, for its cases). A level's runs stay where they are when the study
//! moves to another resolution. In each:
//!
//! * `cases/<run>/` and `cases/companions/<waves>/`: the generated case folders (written
//!   again at every start; a run keeps its own copy of the case it ran).
//! * `runs/<run>/<run id>/`: the coupled runs (`fsi run`'s run folders);
//!   `runs/companions/<waves>/`: the companion runs without ice (`fluid-solver tank`).
//! * `study.json` in each job's folder (`runs/<run>/`, `runs/companions/<waves>/`): the wall
//!   time that `fsi reproduce` spent on it, over all its starts, and whether it finished.
//!
//! A coupled run has finished when its latest run folder holds `coupling_summary.json` and
//! ran the case that the table and template give now (compared as TOML, without the output
//! intervals); a run folder with checkpoints goes on from its last one.

use super::generate::{self, Template};
use super::table::{Run, Table1, Waves};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use toml::{Table, Value};

pub use super::generate::Resolution;

/// What a level is for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Purpose {
    /// The study at the template's resolution: every run of Table 1 (or of `--cases`).
    Study,
    /// The fluid-mesh convergence study: its cases at another resolution.
    Mesh,
    /// Fig. 4: the waves of one case without ice (companions only) at these cells per
    /// wave height, at the study's cells per wavelength.
    Waves {
        /// Fluid cells per wave height of this level.
        cells_per_height: f64,
    },
    /// Fig. 5 and Table 2(a): one case at the study's fluid resolution on this ice mesh;
    /// its companion is the study's.
    Solid {
        /// The ice mesh, cells along x and y.
        cells: [u32; 2],
    },
}

/// One set of runs at one resolution, in its own folders.
#[derive(Debug, Clone)]
pub struct Level {
    /// Its folder's name: `cpw<N>` ([`Resolution::label`]) for the study and the mesh study,
    /// `cpw<N>-M<m>` for the waves of Fig. 4, `cpw<N>-solid<cells>` for the ice meshes.
    pub name: String,
    /// What the level is for.
    pub purpose: Purpose,
    /// Its fluid resolution and window bound.
    pub resolution: Resolution,
    /// The template at this level (its resolution, cells per height or ice mesh applied).
    pub template: Template,
    /// `ROOT/<name>/`.
    pub dir: PathBuf,
    /// The Table 1 runs of the level (for the waves of Fig. 4, the run whose companion is
    /// run).
    pub runs: Vec<Run>,
}

impl Level {
    /// `<dir>/cases`: the generated case folders.
    pub fn cases_dir(&self) -> PathBuf {
        self.dir.join("cases")
    }
    /// `<dir>/runs`: the jobs' folders.
    pub fn runs_dir(&self) -> PathBuf {
        self.dir.join("runs")
    }
}

/// What a job runs.
#[derive(Debug, Clone)]
pub enum Kind {
    /// A coupled run of Table 1 (three processes).
    Coupled(Box<Run>),
    /// The tank without ice for one wave condition (`fluid-solver tank`).
    Companion(Waves),
}

/// One run of the study: a coupled run or a companion run, at one level.
#[derive(Debug, Clone)]
pub struct Job {
    /// The level's name (`cpw100`).
    pub level: String,
    /// The run's name ([`Run::name`]) or the wave condition's ([`Waves::name`]).
    pub name: String,
    /// Coupled or companion run.
    pub kind: Kind,
    /// The generated case folder.
    pub case_dir: PathBuf,
    /// `runs/<run>/` (holding run folders) or `runs/companions/<waves>/` (the run itself).
    pub dir: PathBuf,
    /// The generated case, as compared with what a run ran.
    pub case: Table,
    /// Fluid cells (estimated from the case: columns x rows) x windows at the bound, for
    /// the time estimate.
    pub work: f64,
}

/// Where a job stands.
#[derive(Debug, Clone, PartialEq)]
pub enum State {
    /// Finished; its run folder (the job folder for a companion).
    Done(PathBuf),
    /// Started: goes on in this run folder (from its last checkpoint).
    Partial(PathBuf),
    /// Finished, but with another case than the one generated now (the table or the
    /// template changed since): run again, unless `--only-missing`.
    Stale(PathBuf),
    /// Not started, or nothing to go on from (no checkpoint, or one of another case).
    New,
}

/// `study.json` of a job folder.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
pub struct Record {
    /// Wall time of all of `fsi reproduce`'s starts of this job (s).
    pub wall_s: f64,
    /// Whether the job finished.
    pub finished: bool,
    /// The case it finished with (companions; a coupled run keeps its case in its folder).
    #[serde(default)]
    pub case: Option<Table>,
}

impl Record {
    /// `dir/study.json`, or the default (no wall time, not finished) when it is missing or
    /// does not read.
    pub fn read(dir: &Path) -> Record {
        std::fs::read_to_string(dir.join("study.json"))
            .ok()
            .and_then(|s| serde_json::from_str(&s).ok())
            .unwrap_or_default()
    }

    /// Writes `dir/study.json` (creating `dir`); the error names the path.
    pub fn write(&self, dir: &Path) -> Result<(), String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let p = dir.join("study.json");
        ipc_schema::report::write_json(&p, self).map_err(|e| format!("{}: {e}", p.display()))
    }
}

/// The keys that only say how often a run writes output; a run that differs in them alone
/// ran the same case.
const OUTPUT_KEYS: &[&[&str]] = &[
    &["coupling", "checkpoint_interval"],
    &["fluid", "participant", "vtk_interval"],
    &["solid", "vtk_interval"],
];

/// The case without its output intervals.
fn physics(case: &Table) -> Table {
    let mut c = case.clone();
    for path in OUTPUT_KEYS {
        let (last, parents) = path.split_last().expect("non-empty");
        let mut t = Some(&mut c);
        for k in parents {
            t = t.and_then(|t| t.get_mut(*k)).and_then(Value::as_table_mut);
        }
        if let Some(t) = t {
            t.remove(*last);
        }
    }
    c
}

/// Whether two cases are the same run (equal but for the output intervals).
pub fn same_case(a: &Table, b: &Table) -> bool {
    physics(a) == physics(b)
}

fn read_case(path: &Path) -> Option<Table> {
    std::fs::read_to_string(path).ok()?.parse().ok()
}

/// The fluid cells of a generated case, estimated as the mesher lays them out: columns of
/// `dx` over the tank, rows of the band (2 half-heights at `dy_surface`) and the graded
/// rows below and above it. For the time estimate only.
fn cells(case: &Table) -> f64 {
    let tank = case
        .get("fluid")
        .and_then(|f| f.get("tank"))
        .and_then(Value::as_table);
    let num = |k: &str| {
        tank.and_then(|t| t.get(k))
            .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
    };
    let (Some(len), Some(dx), Some(band), Some(dy)) = (
        num("length"),
        num("dx"),
        num("band_half_height"),
        num("dy_surface"),
    ) else {
        return 1e5;
    };
    let rows =
        2.0 * band / dy + num("cells_below").unwrap_or(0.0) + num("cells_above").unwrap_or(0.0);
    (len / dx).ceil() * rows.ceil()
}

fn windows(case: &Table, res: &Resolution) -> f64 {
    let end = case
        .get("coupling")
        .and_then(|c| c.get("end_time"))
        .and_then(Value::as_float)
        .unwrap_or(20.0);
    end / res.max_dt
}

/// The whole study: its levels (the study's own first) and their jobs.
#[derive(Debug, Clone)]
pub struct Plan {
    /// `ROOT` (`results/reproduce/`).
    pub root: PathBuf,
    /// Table 1.
    pub table: Table1,
    /// The levels, the study's own first.
    pub levels: Vec<Level>,
    /// The archive of finished runs ([`super::archive`]), when the study reads one: a job
    /// with nothing in `root` that is finished there is done.
    pub archive: Option<PathBuf>,
}

impl Plan {
    /// The archived folder of `dir` (a folder under `self.root`) in `archive`, if `dir` is
    /// under the root.
    pub fn archived(&self, archive: &Path, dir: &Path) -> Option<PathBuf> {
        Some(archive.join(dir.strip_prefix(&self.root).ok()?))
    }

    /// The levels for `cases` (all when None): the study at the template's resolution, each
    /// other resolution of `[mesh_study]` for its cases, and the levels of `[wave_study]`
    /// and `[solid_study]` when their case is wanted. Errors: a case not in Table 1, a
    /// template without an adaptive `coupling.time_window.max_dt`, two mesh-study levels
    /// with one folder name.
    pub fn new(
        root: &Path,
        table: Table1,
        tpl: &Template,
        cases: Option<&[u32]>,
    ) -> Result<Plan, String> {
        let own = Resolution::of(tpl)?;
        let mut levels = vec![Level {
            name: own.label(),
            purpose: Purpose::Study,
            resolution: own,
            template: tpl.clone(),
            dir: root.join(own.label()),
            runs: table.runs(cases)?,
        }];
        if let Some(ms) = &tpl.mesh_study {
            let wanted: Vec<u32> = ms
                .cases
                .iter()
                .copied()
                .filter(|c| cases.is_none_or(|l| l.contains(c)))
                .collect();
            for res in &ms.levels {
                if *res == own || wanted.is_empty() {
                    continue;
                }
                let template = res.apply(tpl)?;
                // the mesh study's runs: the named cases, with barriers where they have them
                let runs = table
                    .runs(Some(&wanted))?
                    .into_iter()
                    .filter(Run::is_reference)
                    .collect();
                if levels.iter().any(|l| l.name == res.label()) {
                    return Err(format!(
                        "mesh_study.levels: two levels of {} cells per wavelength (their folder {}): give each resolution its own",
                        res.cells_per_wavelength,
                        res.label()
                    ));
                }
                levels.push(Level {
                    name: res.label(),
                    purpose: Purpose::Mesh,
                    resolution: *res,
                    template,
                    dir: root.join(res.label()),
                    runs,
                });
            }
        }
        let wanted = |c: u32| cases.is_none_or(|l| l.contains(&c));
        if let Some(ws) = tpl.wave_study.as_ref().filter(|w| wanted(w.case)) {
            let runs: Vec<Run> = table.runs(Some(&[ws.case]))?.into_iter().take(1).collect();
            for &m in &ws.cells_per_height {
                // the study's own companion is the level at its cells per height
                if m == own.cells_per_height {
                    continue;
                }
                let mut template = tpl.clone();
                template.generate.cells_per_height = m;
                let name = format!("{}-M{m}", own.label());
                levels.push(Level {
                    dir: root.join(&name),
                    name,
                    purpose: Purpose::Waves {
                        cells_per_height: m,
                    },
                    resolution: Resolution {
                        cells_per_height: m,
                        ..own
                    },
                    template,
                    runs: runs.clone(),
                });
            }
        }
        if let Some(ss) = tpl.solid_study.as_ref().filter(|s| wanted(s.case)) {
            let runs: Vec<Run> = table
                .runs(Some(&[ss.case]))?
                .into_iter()
                .filter(Run::is_reference)
                .collect();
            for &cells in &ss.cells {
                if cells == tpl.generate.solid_cells {
                    continue;
                }
                let mut template = tpl.clone();
                template.generate.solid_cells = cells;
                let name = format!("{}-solid{}", own.label(), cells[0] * cells[1]);
                levels.push(Level {
                    dir: root.join(&name),
                    name,
                    purpose: Purpose::Solid { cells },
                    resolution: own,
                    template,
                    runs: runs.clone(),
                });
            }
        }
        Ok(Plan {
            root: root.to_path_buf(),
            table,
            levels,
            archive: None,
        })
    }

    /// The plan reading the archive of finished runs in `dir` ([`super::archive`]).
    pub fn with_archive(mut self, dir: &Path) -> Plan {
        self.archive = Some(dir.to_path_buf());
        self
    }

    /// `job` as it stands: when it has nothing in `root` and the archive holds it finished
    /// with the same case, the archived job (its folder the archive's).
    fn resolved(&self, job: Job) -> Job {
        let Some(archive) = &self.archive else {
            return job;
        };
        if job.state() != State::New {
            return job;
        }
        let Some(dir) = self.archived(archive, &job.dir) else {
            return job;
        };
        let held = Job { dir, ..job.clone() };
        if matches!(held.state(), State::Done(_)) {
            held
        } else {
            job
        }
    }

    /// Writes every level's case folders (again).
    pub fn generate(&self) -> Result<(), String> {
        for l in &self.levels {
            generate::write_study(&l.cases_dir(), &self.table, &l.template, &l.runs)?;
        }
        Ok(())
    }

    /// The folder of the companion run of `waves` for a run at `level` (a level of ice
    /// meshes has the study's).
    pub fn companion_dir(&self, level: &str, waves: &Waves) -> Option<PathBuf> {
        let l = self.level(level)?;
        let l = match l.purpose {
            Purpose::Solid { .. } => self.study(),
            _ => l,
        };
        let local = l.runs_dir().join("companions").join(waves.name());
        let finished = |d: &Path| Record::read(d).finished;
        match &self.archive {
            Some(a) if !finished(&local) => self
                .archived(a, &local)
                .filter(|d| finished(d))
                .or(Some(local)),
            _ => Some(local),
        }
    }

    /// The jobs in the order they run: level by level from the coarsest (at one resolution:
    /// the waves of Fig. 4, the study, then the ice meshes), each level's companions before
    /// its coupled runs (their analysis needs the companion).
    pub fn jobs(&self) -> Result<Vec<Job>, String> {
        let mut order: Vec<&Level> = self.levels.iter().collect();
        let rank = |l: &Level| match l.purpose {
            Purpose::Waves { .. } => 0,
            Purpose::Study | Purpose::Mesh => 1,
            Purpose::Solid { .. } => 2,
        };
        order.sort_by(|a, b| {
            a.resolution
                .cells_per_wavelength
                .total_cmp(&b.resolution.cells_per_wavelength)
                .then(rank(a).cmp(&rank(b)))
        });
        let mut jobs = Vec::new();
        for l in order {
            let comp = |w: &Waves| l.cases_dir().join("companions").join(w.name());
            let companions = match l.purpose {
                Purpose::Solid { .. } => Vec::new(),
                _ => Table1::companions(&l.runs),
            };
            for w in companions {
                let case_dir = comp(&w);
                let case = generate::companion_case(&self.table, &l.template, &w)?
                    .parse::<Table>()
                    .map_err(|e: toml::de::Error| e.to_string())?;
                jobs.push(self.resolved(Job {
                    level: l.name.clone(),
                    name: w.name(),
                    kind: Kind::Companion(w),
                    case_dir,
                    dir: l.runs_dir().join("companions").join(w.name()),
                    work: cells(&case) * windows(&case, &l.resolution),
                    case,
                }));
            }
            let mut coupled: Vec<&Run> = match l.purpose {
                Purpose::Waves { .. } => Vec::new(),
                _ => l.runs.iter().collect(),
            };
            // the mesh study's runs first: the choice of the study's resolution waits on them
            coupled.sort_by_key(|r| !self.in_mesh_study(r));
            for r in coupled {
                let (text, _) = generate::run_case(&self.table, &l.template, r)?;
                let case: Table = text.parse().map_err(|e: toml::de::Error| e.to_string())?;
                jobs.push(self.resolved(Job {
                    level: l.name.clone(),
                    name: r.name(),
                    kind: Kind::Coupled(Box::new(r.clone())),
                    case_dir: l.cases_dir().join(r.name()),
                    dir: l.runs_dir().join(r.name()),
                    work: cells(&case) * windows(&case, &l.resolution),
                    case,
                }));
            }
        }
        Ok(jobs)
    }

    /// The level named `name`.
    pub fn level(&self, name: &str) -> Option<&Level> {
        self.levels.iter().find(|l| l.name == name)
    }

    /// Whether the mesh study runs `run` (at a level of its own).
    pub fn in_mesh_study(&self, run: &Run) -> bool {
        self.levels
            .iter()
            .any(|m| m.purpose == Purpose::Mesh && m.runs.iter().any(|x| x.name() == run.name()))
    }

    /// The study's own level (the template's resolution).
    pub fn study(&self) -> &Level {
        &self.levels[0]
    }

    /// Whether `level` is the study's own.
    pub fn is_study(&self, level: &str) -> bool {
        self.study().name == level
    }
}

impl Job {
    /// Where the job stands on disk.
    pub fn state(&self) -> State {
        match &self.kind {
            Kind::Companion(_) => {
                let rec = Record::read(&self.dir);
                let ran = read_case(&self.dir.join("case.toml"));
                match (rec.finished, ran) {
                    (true, Some(c)) if same_case(&c, &self.case) => State::Done(self.dir.clone()),
                    (true, Some(_)) => State::Stale(self.dir.clone()),
                    (false, Some(c))
                        if same_case(&c, &self.case)
                            && self.dir.join("fluid_restart.bin").exists() =>
                    {
                        State::Partial(self.dir.clone())
                    }
                    _ => State::New,
                }
            }
            Kind::Coupled(_) => {
                let Some(last) = self.latest_run() else {
                    return State::New;
                };
                let same = read_case(&last.join("case").join("case.toml"))
                    .is_some_and(|c| same_case(&c, &self.case));
                let finished = last.join("coupling_summary.json").is_file();
                let checkpoints = std::fs::read_dir(last.join("checkpoints"))
                    .map(|mut d| d.next().is_some())
                    .unwrap_or(false);
                match (same, finished) {
                    (true, true) => State::Done(last),
                    (false, true) => State::Stale(last),
                    (true, false) if checkpoints => State::Partial(last),
                    _ => State::New,
                }
            }
        }
    }

    /// The newest run folder of a coupled job (run ids sort by their start time).
    pub fn latest_run(&self) -> Option<PathBuf> {
        let mut dirs: Vec<PathBuf> = std::fs::read_dir(&self.dir)
            .ok()?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.join("case").is_dir())
            .collect();
        dirs.sort();
        dirs.pop()
    }

    /// The companion run of a coupled job.
    pub fn companion_dir(&self, plan: &Plan) -> Option<PathBuf> {
        let Kind::Coupled(r) = &self.kind else {
            return None;
        };
        plan.companion_dir(&self.level, &r.waves())
    }

    /// `cpw100/case01-with-barriers`, for messages.
    pub fn label(&self) -> String {
        format!("{}/{}", self.level, self.name)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo(p: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(p)
    }

    fn plan(root: &Path, cases: Option<&[u32]>) -> Plan {
        let t = Table1::read(&repo("cases/huang2019/table1.toml")).unwrap();
        let tpl = Template::read(&repo("cases/huang2019/template.toml")).unwrap();
        Plan::new(root, t, &tpl, cases).unwrap()
    }

    #[test]
    fn the_study_has_its_runs_companions_and_mesh_levels() {
        let p = plan(Path::new("/tmp/none"), None);
        let jobs = p.jobs().unwrap();
        let study: Vec<&Job> = jobs.iter().filter(|j| p.is_study(&j.level)).collect();
        let coupled = study
            .iter()
            .filter(|j| matches!(j.kind, Kind::Coupled(_)))
            .count();
        // cases 1-9 twice, 10-18 once, 19 once; 19 wave conditions
        assert_eq!(coupled, 28);
        assert_eq!(study.len() - coupled, 19);
        // the mesh study: cases 1 (with barriers) and 19 at each other resolution, with
        // their two companions, the coarsest first
        let of = |f: &dyn Fn(&Purpose) -> bool| -> Vec<&Job> {
            jobs.iter()
                .filter(|j| f(&p.level(&j.level).unwrap().purpose))
                .collect()
        };
        let mesh = of(&|p| *p == Purpose::Mesh);
        let levels = p
            .levels
            .iter()
            .filter(|l| l.purpose == Purpose::Mesh)
            .count();
        assert!(levels >= 2);
        assert_eq!(mesh.len(), 4 * levels);
        assert!(mesh.iter().all(|j| !j.name.contains("without-barriers")));
        // Fig. 4: case 19's waves without ice at 3 more cells per height (15 is the
        // study's); Fig. 5: case 19 on 3 more ice meshes, with the study's companion
        let waves = of(&|p| matches!(p, Purpose::Waves { .. }));
        assert_eq!(waves.len(), 3);
        assert!(waves.iter().all(|j| matches!(j.kind, Kind::Companion(_))));
        let solid = of(&|p| matches!(p, Purpose::Solid { .. }));
        assert_eq!(solid.len(), 3);
        let c = solid[0].companion_dir(&p).unwrap();
        assert!(c.starts_with(p.study().runs_dir()), "{}", c.display());
        let cells: Vec<&toml::Value> = solid.iter().map(|j| &j.case["solid"]["cells"]).collect();
        assert_eq!(cells[0].as_array().unwrap()[0].as_integer(), Some(50));
        assert!(!p.is_study(&jobs[0].level) && jobs[0].name.starts_with("waves-"));
        // the study's runs: those of the mesh study first
        let names: Vec<&str> = study
            .iter()
            .filter(|j| matches!(j.kind, Kind::Coupled(_)))
            .map(|j| j.name.as_str())
            .collect();
        assert_eq!(names[..2], ["case01-with-barriers", "case19-with-barriers"]);
        let works: Vec<f64> = jobs.iter().map(|j| j.work).collect();
        assert!(works.iter().all(|w| w.is_finite() && *w > 0.0));
    }

    #[test]
    fn a_run_is_done_only_with_the_case_generated_now() {
        let root_tmp = tempfile::tempdir().expect("a temporary folder");
        let root = root_tmp.path().to_path_buf();
        let p = plan(&root, Some(&[19]));
        let jobs = p.jobs().unwrap();
        let j = jobs
            .iter()
            .find(|j| p.is_study(&j.level) && matches!(j.kind, Kind::Coupled(_)))
            .unwrap();
        assert_eq!(j.state(), State::New);
        let run = j.dir.join("20261221-000000-1-0");
        std::fs::create_dir_all(run.join("case")).unwrap();
        std::fs::create_dir_all(run.join("checkpoints").join("0000000001")).unwrap();
        let text = toml::to_string(&j.case).unwrap();
        std::fs::write(run.join("case").join("case.toml"), &text).unwrap();
        assert_eq!(j.state(), State::Partial(run.clone()));
        std::fs::write(run.join("coupling_summary.json"), "{}").unwrap();
        assert_eq!(j.state(), State::Done(run.clone()));
        // another VTK interval is the same run; another time step is not
        let mut c = j.case.clone();
        c["solid"]["vtk_interval"] = Value::Float(2.0);
        std::fs::write(
            run.join("case").join("case.toml"),
            toml::to_string(&c).unwrap(),
        )
        .unwrap();
        assert_eq!(j.state(), State::Done(run.clone()));
        c["coupling"]["time_window"]["max_dt"] = Value::Float(0.01);
        std::fs::write(
            run.join("case").join("case.toml"),
            toml::to_string(&c).unwrap(),
        )
        .unwrap();
        assert_eq!(j.state(), State::Stale(run));
    }
}
