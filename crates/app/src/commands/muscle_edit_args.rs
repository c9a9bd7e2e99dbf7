//! `--remove` and `--scale`: strength edits given on the command line (paper §9: a weakened,
//! missing or trained muscle). They are added to the project's own `muscle_edits` (factors
//! multiply), so the written project records every edit its motion was solved with.

use clap::Args;
use sinew_core::Model;
use sinew_optim::project::{MuscleEditSpec, Project};

/// Muscle edits of `repair` and `optimize`.
#[derive(Args, Debug, Default, Clone)]
pub struct MuscleEditArgs {
    /// Remove a muscle or a muscle group of the model (its force is exactly zero); repeatable.
    #[arg(long = "remove", value_name = "GROUP|MUSCLE")]
    pub remove: Vec<String>,
    /// Multiply F0 of a muscle or muscle group by FACTOR (≥ 0), e.g. `--scale vasti_r=0.5`;
    /// repeatable.
    #[arg(long = "scale", value_name = "GROUP=FACTOR", value_parser = parse_scale)]
    pub scale: Vec<(String, f64)>,
}

/// `NAME=FACTOR` with a finite, non-negative factor.
fn parse_scale(text: &str) -> Result<(String, f64), String> {
    let (name, factor) = text
        .rsplit_once('=')
        .ok_or_else(|| format!("'{text}' is not NAME=FACTOR"))?;
    let name = name.trim();
    if name.is_empty() {
        return Err(format!("'{text}': the muscle or group name is empty"));
    }
    let factor: f64 = factor
        .trim()
        .parse()
        .map_err(|_| format!("'{text}': '{}' is not a number", factor.trim()))?;
    if !(factor.is_finite() && factor >= 0.0) {
        return Err(format!("'{text}': the factor must be finite and ≥ 0"));
    }
    Ok((name.to_string(), factor))
}

impl MuscleEditArgs {
    /// Appends the edits to `project.muscle_edits` after checking each names a muscle or a
    /// muscle group of `model` (an error names the option and the target). Returns a note for
    /// each target the project already edits (the factors multiply: `--scale X=0.9` on a project
    /// that stores X × 0.9 gives 0.81), for the terminal.
    pub fn apply(&self, project: &mut Project, model: &Model) -> Result<Vec<String>, String> {
        let known = |t: &str| model.muscle_index(t).is_some() || model.group(t).is_some();
        let stored: Vec<MuscleEditSpec> = project.muscle_edits.clone();
        let mut notes = Vec::new();
        let mut note = |option: &str, target: &str, factor: f64| {
            let already: Vec<f64> = stored.iter().filter(|e| e.target == target).map(|e| e.scale).collect();
            if !already.is_empty() {
                let before: f64 = already.iter().product();
                notes.push(format!(
                    "note: {option} {target}: the project already scales {target} by {before}; the factors multiply (now {})",
                    before * factor
                ));
            }
        };
        for target in &self.remove {
            if !known(target) {
                return Err(unknown("--remove", target, model));
            }
            note("--remove", target, 0.0);
            project.muscle_edits.push(MuscleEditSpec {
                target: target.clone(),
                scale: 0.0,
            });
        }
        for (target, factor) in &self.scale {
            if !known(target) {
                return Err(unknown("--scale", target, model));
            }
            note("--scale", target, *factor);
            project.muscle_edits.push(MuscleEditSpec {
                target: target.clone(),
                scale: *factor,
            });
        }
        Ok(notes)
    }
}

fn unknown(option: &str, target: &str, model: &Model) -> String {
    let groups: Vec<&str> = model.groups.iter().map(|g| g.name.as_str()).collect();
    format!(
        "{option} {target}: the model has no muscle or muscle group of that name (groups: {}; \
         `sinew model info` lists the muscles)",
        if groups.is_empty() {
            "none".to_string()
        } else {
            groups.join(", ")
        }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_arguments_parse_and_bad_ones_are_refused() {
        assert_eq!(parse_scale("vasti_r=0.5"), Ok(("vasti_r".into(), 0.5)));
        assert_eq!(parse_scale(" glut_med1_l = 2 "), Ok(("glut_med1_l".into(), 2.0)));
        assert!(parse_scale("vasti_r").is_err());
        assert!(parse_scale("=0.5").is_err());
        assert!(parse_scale("vasti_r=half").is_err());
        assert!(parse_scale("vasti_r=-1").is_err());
        assert!(parse_scale("vasti_r=inf").is_err());
    }

    #[test]
    fn an_edit_of_a_target_the_project_already_edits_is_noted_and_multiplies() {
        let model = sinew_core::default_model::default_model();
        let group = model.groups.first().expect("a muscle group").name.clone();
        let mut project = Project::from_json_str(
            include_str!("../../../../assets/motions/kick.sinew.json"),
            "kick.sinew.json",
        )
        .expect("the kick");
        project.muscle_edits = vec![MuscleEditSpec {
            target: group.clone(),
            scale: 0.9,
        }];
        let args = MuscleEditArgs {
            remove: Vec::new(),
            scale: vec![(group.clone(), 0.5)],
        };
        let notes = args.apply(&mut project, &model).expect("a known group");
        assert_eq!(notes.len(), 1, "{notes:?}");
        assert!(
            notes[0].contains("already scales") && notes[0].contains("now 0.45"),
            "{}",
            notes[0]
        );
        assert_eq!(project.muscle_edits.len(), 2);
        // A target the project does not edit: no note.
        let other = model.muscles[0].name.clone();
        let args = MuscleEditArgs {
            remove: vec![other],
            scale: Vec::new(),
        };
        assert!(args.apply(&mut project, &model).expect("a known muscle").is_empty());
    }
}
