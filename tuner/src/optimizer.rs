//! The optimizer's state between the generations of a search: CMA-ES, random search
//! or a portfolio.

use crate::cmaes::Cmaes;
use crate::portfolio::Portfolio;
use serde::{Deserialize, Serialize};

/// The optimizer's state between generations.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "lowercase")]
pub(crate) enum Optimizer {
    Cmaes { es: Box<Cmaes> },
    Random { words: [u64; 4], spare: Option<u64> },
    Portfolio { p: Box<Portfolio> },
}
