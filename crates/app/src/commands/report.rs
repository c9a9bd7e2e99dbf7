//! `sinew report`: figures of a project's motion (PNG, see `crate::report`), a glTF of the
//! motion and an `index.md`, in an output directory. Every file is written atomically; bad
//! input (a project that does not load, an unknown muscle group, an unreadable fatigue report,
//! an output directory that cannot be made) is an error before anything is computed.
//!
//! Files: `joint_angles.png`, `infeasibility.png`, `muscle_forces.png`, `zmp_path.png`,
//! `fatigue.png` (with `--fatigue`), `motion.glb` (the motion at 60 fps with the body and the
//! muscles, as `sinew export --out motion.glb` writes it) and `index.md`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use sinew_core::atomic_write::write_atomic;
use sinew_core::gltf_export::{GltfExportOptions, write_gltf};
use sinew_optim::motion_io::{DEFAULT_FPS, sample_coordinates};
use sinew_optim::project::Project;

use crate::report::index::Entry;
use crate::report::{evaluation, fatigue, index, infeasibility, joint_angles, muscle_forces, zmp_path};

/// `sinew report …`
#[derive(Args, Debug)]
pub struct ReportArgs {
    /// The project whose motion is reported (`*.sinew.json`), e.g. a repaired or optimized one.
    pub project: PathBuf,
    /// Where to write the figures, the glTF and index.md (created if needed; files of the same
    /// names are replaced).
    #[arg(long)]
    pub out_dir: PathBuf,
    /// Muscle groups of the force figure, comma-separated (`sinew model info` lists the
    /// model's); default: iliopsoas_r, quadriceps_r and soleus_gastroc_l (the kick's hip flexors
    /// and knee extensors of the kicking leg, plantarflexors of the supporting leg).
    #[arg(long, value_delimiter = ',', value_name = "GROUP,…")]
    pub groups: Option<Vec<String>>,
    /// A `sinew fatigue` report (JSON) to draw over its repetitions as fatigue.png: from each
    /// object of its `repetitions` array, whichever it has of `peak_height` (m), `max_k`,
    /// `objective` and `group_fatigue` (each group's lowest f^N; the six most fatigued are
    /// drawn); other keys are ignored.
    #[arg(long, value_name = "REPORT.json")]
    pub fatigue: Option<PathBuf>,
}

/// Progress over the report's steps: a bar on a terminal, a line per step otherwise.
struct Steps {
    bar: Option<ProgressBar>,
    total: u64,
    done: u64,
}

impl Steps {
    fn new(total: u64) -> Self {
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = ProgressBar::new(total);
            bar.set_style(
                ProgressStyle::with_template("{bar:30} {pos}/{len} {elapsed} {msg}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            bar
        });
        Self { bar, total, done: 0 }
    }

    fn start(&mut self, what: &str) {
        match &self.bar {
            Some(bar) => bar.set_message(what.to_string()),
            None => eprintln!("[{}/{}] {what}", self.done + 1, self.total),
        }
    }

    fn finish_one(&mut self) {
        self.done += 1;
        if let Some(bar) = &self.bar {
            bar.inc(1);
        }
    }

    fn clear(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// Runs the report.
pub fn run(args: ReportArgs) -> Result<(), String> {
    let started = Instant::now();
    let (project, model) = Project::load_with_model(&args.project).map_err(|e| e.to_string())?;
    let groups = muscle_forces::resolve_groups(args.groups.as_deref(), &model)?;
    let fatigue_series = args.fatigue.as_deref().map(fatigue::read).transpose()?;
    make_dir(&args.out_dir)?;
    let out = |name: &str| args.out_dir.join(name);

    let mut steps = Steps::new(7 + u64::from(fatigue_series.is_some()));
    let result = (|| -> Result<Vec<Entry>, String> {
        steps.start(&format!(
            "evaluating K at {} samples of {}",
            project.sample_count(),
            args.project.display()
        ));
        let report = evaluation::evaluate(&project, &model).map_err(|e| format!("{}: {e}", args.project.display()))?;
        steps.finish_one();
        let mut entries = Vec::new();

        steps.start("joint_angles.png");
        joint_angles::write(&out("joint_angles.png"), &project, &model)?;
        entries.push(Entry {
            file: "joint_angles.png".into(),
            caption: format!(
                "Each of the {} DOFs of the motion (blue, degrees or metres) against the user's motion \
                 (orange: {}) over normalized time t/t_f.",
                project.dofs.len(),
                if project.reference.is_some() {
                    "the reference trajectory"
                } else {
                    "the keyframes interpolated"
                }
            ),
        });
        steps.finish_one();

        steps.start("infeasibility.png");
        infeasibility::write(&out("infeasibility.png"), &report)?;
        entries.push(Entry {
            file: "infeasibility.png".into(),
            caption: format!(
                "K at each of the {} samples over time (log scale) with ε = {} N²·m² dashed, and its three parts (torques beyond strength, balance, planted-foot slip beyond tolerance) as thin lines: max K = {:.6}.",
                report.n_samples(),
                report.epsilon,
                report.max_k()
            ),
        });
        steps.finish_one();

        steps.start("muscle_forces.png");
        muscle_forces::write(&out("muscle_forces.png"), &report, &model, &groups)?;
        entries.push(Entry {
            file: "muscle_forces.png".into(),
            caption: format!(
                "f/f^max over time of the muscles of {} (black: the group's Σf/Σf^max).",
                groups.join(", ")
            ),
        });
        steps.finish_one();

        steps.start("zmp_path.png");
        zmp_path::write(&out("zmp_path.png"), &report)?;
        entries.push(Entry {
            file: "zmp_path.png".into(),
            caption: "Top view of the ZMP at each sample inside each contact phase's support polygon, with the \
                      centre of mass projected on the floor."
                .into(),
        });
        steps.finish_one();

        if let (Some(series), Some(path)) = (&fatigue_series, &args.fatigue) {
            steps.start("fatigue.png");
            fatigue::write(&out("fatigue.png"), series)?;
            entries.push(Entry {
                file: "fatigue.png".into(),
                caption: format!(
                    "The fatigue report {} over its {} repetitions.",
                    path.display(),
                    series.repetitions
                ),
            });
            steps.finish_one();
        }

        steps.start("motion.glb");
        let (times, frames) = sample_coordinates(&project, &model, DEFAULT_FPS)
            .map_err(|e| format!("{}: {e}", args.project.display()))?;
        let summary = write_gltf(
            &out("motion.glb"),
            &model,
            &times,
            &frames,
            &GltfExportOptions::default(),
        )
        .map_err(|e| e.to_string())?;
        entries.push(Entry {
            file: "motion.glb".into(),
            caption: format!(
                "The motion as glTF 2.0: {} frames at {DEFAULT_FPS} fps, {} bodies, {} muscles.",
                summary.frames, summary.bodies, summary.muscles
            ),
        });
        steps.finish_one();

        steps.start("index.md");
        let text = index::markdown(&args.project.display().to_string(), &project, &report, &entries);
        let index_path = out("index.md");
        write_atomic(&index_path, text.as_bytes())
            .map_err(|e| format!("{}: cannot write: {e}", index_path.display()))?;
        steps.finish_one();
        eprintln!(
            "{}: max K {:.6} (ε = {}, {}), t_f = {:.4} s",
            args.project.display(),
            report.max_k(),
            report.epsilon,
            if report.feasible() { "feasible" } else { "infeasible" },
            report.t_f
        );
        Ok(entries)
    })();
    steps.clear();
    let entries = result?;
    eprintln!(
        "wrote {} files to {} ({:.2} s): {}, index.md",
        entries.len() + 1,
        args.out_dir.display(),
        started.elapsed().as_secs_f64(),
        entries.iter().map(|e| e.file.as_str()).collect::<Vec<_>>().join(", ")
    );
    Ok(())
}

/// Creates the output directory (and its parents) or says why not.
fn make_dir(dir: &Path) -> Result<(), String> {
    if dir.exists() && !dir.is_dir() {
        return Err(format!("--out-dir {}: exists and is not a directory", dir.display()));
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("--out-dir {}: cannot create the directory: {e}", dir.display()))
}
