//! One module per subcommand.

pub mod generate;
pub mod preprocess;
pub mod run;
pub mod scan;
