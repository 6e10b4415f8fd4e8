//! One module per subcommand.

pub mod generate;
pub mod inspect_pair;
pub mod run;
pub mod scan;
