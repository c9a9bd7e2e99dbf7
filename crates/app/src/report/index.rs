//! `index.md`: the report's front page — the key numbers of the motion (max K, ε, whether it
//! is feasible, t_f, the samples, the last command's report when the project has one) and the
//! files with a one-line caption each.

use std::fmt::Write as _;

use sinew_optim::project::Project;

use super::evaluation::{KParts, MotionReport};

/// A file of the report and its caption.
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    /// The file name (in the report directory).
    pub file: String,
    /// One line.
    pub caption: String,
}

/// The markdown text of `index.md`.
pub fn markdown(source: &str, project: &Project, report: &MotionReport, entries: &[Entry]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Sinew report: `{source}`\n");
    if !project.description.is_empty() {
        let _ = writeln!(s, "{}\n", project.description.replace(['\n', '\r'], " "));
    }
    let _ = writeln!(s, "| quantity | value |");
    let _ = writeln!(s, "| --- | --- |");
    let _ = writeln!(s, "| max K | {:.6} N²·m² |", report.max_k());
    let _ = writeln!(s, "| ε | {} N²·m² |", report.epsilon);
    let _ = writeln!(
        s,
        "| feasible (max K ≤ ε) | {} |",
        if report.feasible() { "yes" } else { "no" }
    );
    if let Some(i) = report.worst_sample().filter(|&i| report.k[i] > 0.0) {
        let parts = report.k_parts[i];
        let listed: Vec<String> = KParts::NAMES
            .iter()
            .zip(parts.values())
            .map(|(name, v)| format!("{name} {v:.4}"))
            .collect();
        let _ = writeln!(
            s,
            "| K's parts at its largest (t = {:.3} s) | {} N²·m² (largest: {}) |",
            report.times[i],
            listed.join(", "),
            parts.largest()
        );
    }
    let _ = writeln!(s, "| t_f | {:.4} s |", report.t_f);
    let _ = writeln!(s, "| samples n_s | {} |", report.n_samples());
    let _ = writeln!(s, "| ZMP | {} |", report.zmp_summary());
    let _ = writeln!(
        s,
        "| model | {}, {} DOFs in the motion |",
        project.model,
        project.dofs.len()
    );
    if !project.muscle_edits.is_empty() {
        let edits: Vec<String> = project
            .muscle_edits
            .iter()
            .map(|e| format!("{} × {}", e.target, e.scale))
            .collect();
        let _ = writeln!(s, "| muscle edits | {} |", edits.join(", "));
    }
    if let Some(r) = &project.results {
        let _ = writeln!(
            s,
            "| last command | `{}`{}: max K {:.6} → {:.6} in {} iterations ({}) |",
            r.command,
            r.objective.as_ref().map(|o| format!(" {o}")).unwrap_or_default(),
            r.initial_max_k,
            r.final_max_k,
            r.iterations,
            r.termination
        );
    }
    let _ = writeln!(s, "\n## Files\n");
    for e in entries {
        if e.file.ends_with(".png") {
            let _ = writeln!(s, "### {}\n\n![{}]({})\n\n{}\n", e.file, e.file, e.file, e.caption);
        } else {
            let _ = writeln!(s, "- [{}]({}): {}", e.file, e.file, e.caption);
        }
    }
    s
}
