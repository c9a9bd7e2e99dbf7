//! The contact schedule (DESIGN §3): which feet support the body over normalized time.

use serde::{Deserialize, Serialize};
use sinew_dynamics::balance::Support;

/// Which feet are on the ground.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stance {
    /// No foot: flight.
    #[default]
    None,
    /// Left foot only.
    Left,
    /// Right foot only.
    Right,
    /// Both feet.
    Both,
}

impl Stance {
    /// The dynamics' support type.
    pub fn support(self) -> Support {
        match self {
            Stance::None => Support::None,
            Stance::Left => Support::Left,
            Stance::Right => Support::Right,
            Stance::Both => Support::Both,
        }
    }

    /// Whether the left foot is on the ground.
    pub fn left(self) -> bool {
        matches!(self, Stance::Left | Stance::Both)
    }

    /// Whether the right foot is on the ground.
    pub fn right(self) -> bool {
        matches!(self, Stance::Right | Stance::Both)
    }
}

/// One interval `[start, end)` of normalized time with a stance (the last phase includes u = 1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactPhase {
    /// Start (u).
    pub start: f64,
    /// End (u).
    pub end: f64,
    /// Feet on the ground.
    pub stance: Stance,
}

/// Phases covering [0, 1].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactSchedule {
    /// The phases, in time order.
    pub phases: Vec<ContactPhase>,
}

impl ContactSchedule {
    /// One stance for the whole motion.
    pub fn constant(stance: Stance) -> Self {
        Self {
            phases: vec![ContactPhase {
                start: 0.0,
                end: 1.0,
                stance,
            }],
        }
    }

    /// Checks that the phases are ordered, contiguous and cover [0, 1].
    pub fn validate(&self) -> Result<(), String> {
        if self.phases.is_empty() {
            return Err("the contact schedule has no phase".into());
        }
        if self.phases[0].start != 0.0 || self.phases[self.phases.len() - 1].end != 1.0 {
            return Err("the contact schedule must cover u = 0 to 1".into());
        }
        for (i, w) in self.phases.windows(2).enumerate() {
            if (w[0].end - w[1].start).abs() > 1e-12 {
                return Err(format!("contact phases {} and {} leave a gap or overlap", i, i + 1));
            }
        }
        if let Some(p) = self
            .phases
            .iter()
            .position(|p| p.start.partial_cmp(&p.end) != Some(std::cmp::Ordering::Less))
        {
            return Err(format!("contact phase {p} is empty or reversed"));
        }
        Ok(())
    }

    /// The stance at normalized time u.
    pub fn stance_at(&self, u: f64) -> Stance {
        for p in &self.phases {
            if u >= p.start && u < p.end {
                return p.stance;
            }
        }
        self.phases.last().map_or(Stance::None, |p| p.stance)
    }
}
