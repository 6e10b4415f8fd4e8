//! The network's hyper-parameters (spec §2.4–2.6), as checkpoints and training configurations
//! store them.

use serde::{Deserialize, Serialize};

/// Network hyper-parameters (spec §2.4–2.6). Defaults are the official ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NeuroMorphConfig {
    /// Hidden width H of every EdgeConv.
    pub hidden: usize,
    /// Softmax temperature σ of the matcher.
    pub sigma: f64,
    /// Pool the max over the vertices of a frame (paper) instead of over the channels of each
    /// vertex (official code).
    pub global_pool: bool,
    /// Initialise every ResnetBlockFC's fc_1 weight with zeros (the ONet intent, which the
    /// official code overwrites).
    pub zero_init_fc1: bool,
}

impl Default for NeuroMorphConfig {
    fn default() -> Self {
        Self { hidden: 128, sigma: 100.0, global_pool: false, zero_init_fc1: false }
    }
}
