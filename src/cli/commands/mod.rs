//! One module per subcommand.

pub mod generate;
pub mod interpolate;
pub mod match_pair;
pub mod preprocess;
pub mod run;
pub mod scan;
pub mod train;
