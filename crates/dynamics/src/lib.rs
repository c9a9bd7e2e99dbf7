//! Sinew's rigid-body dynamics (Featherstone's algorithms in ground coordinates, arranged as
//! Pinocchio arranges them): an immutable [`MultibodyModel`], a reusable [`DynamicsData`], and
//! one algorithm per file — forward kinematics, RNEA, CRBA, ABA, centre of mass, Jacobians.

pub mod aba;
pub mod balance;
pub mod center_of_mass;
pub mod crba;
pub mod data;
pub mod error;
pub mod forward_kinematics;
pub mod jacobian;
pub mod joint;
pub mod multibody;
pub mod rnea;
pub mod spatial;
pub mod state;

pub use data::DynamicsData;
pub use error::{DynamicsError, DynamicsResult};
pub use multibody::{JointKind, MultibodyModel};
pub use rnea::{ExternalForce, rnea, rnea_incremental, rnea_with_external};
