//! `--at-rest none|start|end|both`: the rest conditions given on the command line (`repair`,
//! `optimize`, `fatigue`, `import`).

use clap::ValueEnum;
use sinew_optim::at_rest::AtRest;

/// `--at-rest`: which ends of the motion are at rest (every DOF's velocity zero there).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum AtRestArg {
    /// Neither end.
    None,
    /// The start (t = 0).
    Start,
    /// The end (t = t_f).
    End,
    /// Both ends.
    Both,
}

impl AtRestArg {
    /// The rest conditions.
    pub fn conditions(self) -> AtRest {
        AtRest {
            start: matches!(self, Self::Start | Self::Both),
            end: matches!(self, Self::End | Self::Both),
        }
    }
}
