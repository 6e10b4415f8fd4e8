//! Command-line interface: clap arguments and one module per subcommand.
//!
//! Adding a subcommand: one file `commands/<name>.rs` with its `XxxArgs` (clap `Args`) and
//! `run(args, &GlobalArgs) -> anyhow::Result<ExitStatus>`, one variant of [`Command`] and its
//! arm in [`run`].

pub mod args;
pub mod commands;
pub mod exit;

pub use args::{Cli, Command, GlobalArgs};
pub use exit::ExitStatus;

/// Runs the parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<ExitStatus> {
    match cli.command {
        Command::Generate(a) => commands::generate::run(a, &cli.global),
        Command::Scan(a) => commands::scan::run(a, &cli.global),
        Command::Run(a) => commands::run::run(a, &cli.global),
        Command::Preprocess(a) => commands::preprocess::run(a, &cli.global),
        Command::Evaluate(a) => commands::evaluate::run(a, &cli.global),
        Command::Report(a) => commands::report::run(a, &cli.global),
        Command::Compare(a) => commands::compare::run(a, &cli.global),
        Command::Train(a) => commands::train::run(a, &cli.global),
        Command::Match(a) => commands::match_pair::run(a, &cli.global),
        Command::Refine(a) => commands::refine::run(a, &cli.global),
        Command::Augment(a) => commands::augment::run(a, &cli.global),
        Command::Interpolate(a) => commands::interpolate::run(a, &cli.global),
        Command::InspectPair(a) => commands::inspect_pair::run(a, &cli.global),
    }
}

/// Logs go to stderr (stdout carries results only). Default level `info` for this crate and
/// `warn` for dependencies; each `-v` raises it, each `-q` lowers it; `RUST_LOG` overrides.
pub fn init_logging(global: &GlobalArgs) {
    let level = match i32::from(global.verbose) - i32::from(global.quiet) {
        ..=-3 => "off",
        -2 => "error",
        -1 => "warn",
        0 => "info",
        1 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(format!("warn,neuromorph={level}")));
    // A second initialisation (tests calling this twice) is harmless: keep the first.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .without_time()
        .with_target(false)
        .try_init();
}

/// True when Ctrl-C stopped the command (a `PipelineError::Interrupted` among the causes).
pub fn is_interrupted(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        matches!(
            e.downcast_ref::<crate::pipeline::PipelineError>(),
            Some(crate::pipeline::PipelineError::Interrupted { .. })
        )
    })
}

/// True for the commands that stop cleanly on Ctrl-C (checkpoint, item ledger): the binary
/// installs the handler for them only, so that for the others Ctrl-C still ends the process.
pub fn honours_interrupt(command: &Command) -> bool {
    matches!(command, Command::Run(_) | Command::Train(_) | Command::Augment(_))
}

/// An error and all its causes on one line (`a: b: c`).
pub fn one_line(err: &anyhow::Error) -> String {
    crate::pipeline::error_chain(err.as_ref())
}

/// True when the error comes from writing to a closed pipe (`neuromorph scan d | head`), which
/// is not a failure.
pub fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain()
        .any(|e| e.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe))
}
