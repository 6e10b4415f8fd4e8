//! One module per subcommand.

pub mod augment;
pub mod compare;
pub mod evaluate;
pub mod generate;
pub mod inspect_pair;
pub mod interpolate;
pub mod match_pair;
pub mod preprocess;
pub mod refine;
pub mod report;
pub mod run;
pub mod scan;
pub mod train;
