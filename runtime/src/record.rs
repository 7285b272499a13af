//! What a run produces, before it is written anywhere.

use crate::model::{BodyState, ElementState, Energy, Momentum};

/// The state at one output time.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sample {
    pub t: f64,
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    /// Point positions, `dimensions` per point, flattened in point order.
    pub positions: Vec<f64>,
    /// Point velocities, flattened like `positions`.
    pub velocities: Vec<f64>,
    pub elements: Vec<ElementState>,
    pub energy: Energy,
    /// Work done by the external forces since t = 0 (J).
    pub work: f64,
    /// Total momentum, where the model knows it (systems with a body).
    pub momentum: Option<Momentum>,
    /// The rigid body's state, for a system with one.
    pub body: Option<BodyState>,
    /// The deployer's figures, for a system with a deploying tether.
    pub deployment: Option<crate::deploy::DeploySample>,
}

impl Sample {
    /// Total energy less the work of external forces: conserved.
    pub fn total(&self) -> f64 {
        self.energy.kinetic + self.energy.elastic + self.energy.gravity - self.work
    }
}

/// Integrator statistics.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Stats {
    pub accepted_steps: usize,
    pub rejected_steps: usize,
    pub rhs_evaluations: usize,
    /// Kinks of the force law (slack/taut switches) located and stepped onto.
    pub events_located: usize,
    pub smallest_step: f64,
    pub largest_step: f64,
    pub wall_time_s: f64,
}

/// Energy audit over every accepted step, not only the output samples.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EnergyAudit {
    pub initial_total: f64,
    /// max |E(t) − E(0)| over accepted steps (J).
    pub max_abs_drift: f64,
    /// Time where it occurred.
    pub max_drift_time: f64,
    /// Drift divided by the peak kinetic energy.
    pub relative_to_peak_kinetic: f64,
    pub peak_kinetic: f64,
    /// E(t_end) − E(0).
    pub final_drift: f64,
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "status", rename_all = "kebab-case")]
pub enum Outcome {
    Completed,
    /// Stopped by a signal (SIGINT, SIGTERM) after the step that ended at
    /// `t`; the samples so far and a checkpoint to resume from are kept.
    Interrupted {
        t: f64,
    },
    /// The run stopped early; the samples so far are kept.
    Diverged {
        t: f64,
        /// The point whose state went bad, where one can be named.
        point: Option<String>,
        reason: String,
    },
}

/// Result of the static solve that set up the initial state.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StaticReport {
    pub iterations: usize,
    /// Max-norm of the residual force at the solution (N).
    pub residual: f64,
    pub held: Vec<String>,
    /// For a relative equilibrium: the rotation rate Ω (rad/s) and the body's
    /// residual radial (m/s²) and angular (rad/s²) accelerations.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub orbit_rate: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body_radial_residual: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body_angular_residual: Option<f64>,
}

/// Everything a run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    pub model: String,
    pub dimensions: usize,
    pub point_names: Vec<String>,
    pub element_names: Vec<String>,
    /// End points `(a, b)` of each element, as indices into `point_names`,
    /// in element order (used to draw the tether shapes).
    pub element_ends: Vec<(usize, usize)>,
    pub samples: Vec<Sample>,
    pub stats: Stats,
    pub audit: EnergyAudit,
    pub outcome: Outcome,
    pub statics: Option<StaticReport>,
    /// Peaks located on every accepted step (tension, strain, speed,
    /// libration), where the run tracked them.
    pub peaks: Option<crate::peaks::Peaks>,
    /// Where a deploying tether's nodes and elements are.
    pub deploy_layout: Option<crate::deploy::DeployLayout>,
    /// The deployment's events and totals.
    pub deployment: Option<crate::deploy::DeployReport>,
}
