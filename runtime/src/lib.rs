//! The tros runtime. It owns the [`Model`] trait that generated kernels
//! implement, the integrators (RKF45, Dormand–Prince 5(4) and DOP853 with
//! error control and event location), the Newton solver for statics and for the relative
//! equilibrium of an orbiting body, the
//! energy audit, deployment (nodes born and captured during a run), and the writers of results, plots and summaries. It knows
//! nothing of any particular model.

pub mod checkpoint;
pub mod deploy;
pub mod integrate;
pub mod model;
pub mod orbital;
pub mod output;
pub mod peaks;
pub mod record;
pub mod simulate;
pub mod statics;

pub use model::*;
pub use record::*;
/// For generated kernels: the gimbal-lock check of Euler angles.
pub use tros_spec::attitude::gimbal_lock;
