//! One module per subcommand.

pub mod evaluate;
pub mod generate;
pub mod preprocess;
pub mod report;
pub mod run;
pub mod scan;
