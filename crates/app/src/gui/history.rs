//! Undo and redo of the keyframe edits and of accepted repairs: a bounded stack of whole edit
//! states (the keyframes, the motion and its rest conditions), so that what comes back is bit for bit what was there.
//! A state is small (a few hundred f64 for the shipped examples), so whole copies are simpler and
//! safer than inverse operations.

use std::collections::VecDeque;

use sinew_optim::at_rest::AtRest;
use sinew_optim::motion::{Keyframe, SplineMotion};

/// How many steps are kept by default; the oldest is forgotten first.
pub const DEFAULT_LIMIT: usize = 200;

/// Everything an edit changes: the keyframes, the displayed motion and its rest conditions.
#[derive(Clone, Debug, PartialEq)]
pub struct EditState {
    /// The keyframes, sorted by u, poses in the motion's DOF order.
    pub keyframes: Vec<Keyframe>,
    /// The displayed motion.
    pub motion: SplineMotion,
    /// Which ends of the motion are at rest (the project's `at_rest`).
    pub at_rest: AtRest,
}

/// One step: what it was called and the state on the other side of it.
#[derive(Clone, Debug)]
struct Step {
    label: String,
    state: EditState,
}

/// The undo and redo stacks.
#[derive(Clone, Debug)]
pub struct History {
    undo: VecDeque<Step>,
    redo: Vec<Step>,
    limit: usize,
}

impl Default for History {
    fn default() -> Self {
        Self::new(DEFAULT_LIMIT)
    }
}

impl History {
    /// An empty history keeping at most `limit` undo steps (at least 1).
    pub fn new(limit: usize) -> Self {
        Self {
            undo: VecDeque::new(),
            redo: Vec::new(),
            limit: limit.max(1),
        }
    }

    /// Records an edit named `label` whose state before was `before`; forgets the redo steps
    /// and, past the limit, the oldest undo step.
    pub fn record(&mut self, label: impl Into<String>, before: EditState) {
        self.redo.clear();
        self.undo.push_back(Step {
            label: label.into(),
            state: before,
        });
        while self.undo.len() > self.limit {
            self.undo.pop_front();
        }
    }

    /// Undoes the newest step: returns its name and the state to restore, and keeps `current`
    /// for redo. `None` when there is nothing to undo.
    pub fn undo(&mut self, current: EditState) -> Option<(String, EditState)> {
        let step = self.undo.pop_back()?;
        self.redo.push(Step {
            label: step.label.clone(),
            state: current,
        });
        Some((step.label, step.state))
    }

    /// Redoes the newest undone step: returns its name and the state to restore, and keeps
    /// `current` for undo. `None` when there is nothing to redo.
    pub fn redo(&mut self, current: EditState) -> Option<(String, EditState)> {
        let step = self.redo.pop()?;
        self.undo.push_back(Step {
            label: step.label.clone(),
            state: current,
        });
        Some((step.label, step.state))
    }

    /// Steps that can be undone.
    pub fn undo_len(&self) -> usize {
        self.undo.len()
    }

    /// Steps that can be redone.
    pub fn redo_len(&self) -> usize {
        self.redo.len()
    }

    /// The name of the step undo would undo.
    pub fn next_undo(&self) -> Option<&str> {
        self.undo.back().map(|s| s.label.as_str())
    }

    /// The name of the step redo would redo.
    pub fn next_redo(&self) -> Option<&str> {
        self.redo.last().map(|s| s.label.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(v: f64) -> EditState {
        EditState {
            keyframes: vec![Keyframe { u: 0.0, pose: vec![v] }],
            motion: SplineMotion::constant(&[v], 4, 1.0).unwrap(),
            at_rest: AtRest::default(),
        }
    }

    #[test]
    fn undo_and_redo_walk_the_states_back_and_forth() {
        let mut h = History::new(10);
        assert!(h.undo(state(0.0)).is_none());
        h.record("a", state(0.0));
        h.record("b", state(1.0));
        let (label, s) = h.undo(state(2.0)).unwrap();
        assert_eq!((label.as_str(), s), ("b", state(1.0)));
        let (label, s) = h.undo(state(1.0)).unwrap();
        assert_eq!((label.as_str(), s), ("a", state(0.0)));
        assert!(h.undo(state(0.0)).is_none());
        let (label, s) = h.redo(state(0.0)).unwrap();
        assert_eq!((label.as_str(), s), ("a", state(1.0)));
        let (label, s) = h.redo(state(1.0)).unwrap();
        assert_eq!((label.as_str(), s), ("b", state(2.0)));
        assert!(h.redo(state(2.0)).is_none());
        assert_eq!((h.undo_len(), h.redo_len()), (2, 0));
    }

    #[test]
    fn a_new_edit_forgets_the_redo_steps() {
        let mut h = History::new(10);
        h.record("a", state(0.0));
        h.undo(state(1.0)).unwrap();
        assert_eq!(h.next_redo(), Some("a"));
        h.record("c", state(0.0));
        assert_eq!(h.redo_len(), 0);
        assert_eq!(h.next_undo(), Some("c"));
    }

    #[test]
    fn the_oldest_steps_go_past_the_limit() {
        let mut h = History::new(3);
        for i in 0..5 {
            h.record(format!("{i}"), state(i as f64));
        }
        assert_eq!(h.undo_len(), 3);
        let mut labels = Vec::new();
        let mut current = state(5.0);
        while let Some((label, s)) = h.undo(current.clone()) {
            labels.push(label);
            current = s;
        }
        assert_eq!(labels, ["4", "3", "2"]);
        assert_eq!(current, state(2.0));
    }
}
