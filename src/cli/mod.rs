//! Command-line interface: clap arguments and one module per subcommand.
