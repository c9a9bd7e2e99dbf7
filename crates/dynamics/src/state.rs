//! Checks of a state before it enters the algorithms: sizes and finite values, with the
//! offending coordinate named.

use crate::error::{DynamicsResult, err};
use crate::multibody::MultibodyModel;

fn coordinate_name(model: &MultibodyModel, v_index: usize) -> String {
    match model.body_of_v.get(v_index) {
        Some(&b) if b < model.bodies.len() => {
            let body = &model.bodies[b];
            format!("coordinate {} of joint '{}'", v_index - body.idx_v, body.joint_name)
        }
        _ => format!("coordinate {v_index}"),
    }
}

/// Fails, naming the first bad entry, if a vector has the wrong size or a non-finite value.
/// `names` (optional) gives a name per velocity coordinate for the message.
pub fn check_state(
    model: &MultibodyModel,
    names: Option<&[String]>,
    q: &[f64],
    v: &[f64],
    a: Option<&[f64]>,
) -> DynamicsResult<()> {
    if q.len() != model.nq {
        return err(format!(
            "q has {} values, the model has {} position coordinates",
            q.len(),
            model.nq
        ));
    }
    let mut vectors = vec![("q", q), ("velocity", v)];
    if let Some(a) = a {
        vectors.push(("acceleration", a));
    }
    for (what, x) in vectors {
        if what != "q" && x.len() != model.nv {
            return err(format!(
                "{what} has {} values, the model has {} velocity coordinates",
                x.len(),
                model.nv
            ));
        }
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            let name = match (names, what) {
                (Some(n), w) if w != "q" || model.nq == model.nv => {
                    n.get(i).cloned().unwrap_or_else(|| coordinate_name(model, i))
                }
                _ => format!("entry {i}"),
            };
            return err(format!("{what} of {name} is {} (not a finite number)", x[i]));
        }
    }
    Ok(())
}
