//! The `neuromorph` binary: parse, set up logging, run, report the error on one line.

// mimalloc keeps freed pages for the next step (see `neuromorph::runtime`).
#[global_allocator]
static ALLOC: mimalloc::MiMalloc = mimalloc::MiMalloc;

use std::process::ExitCode;

use clap::Parser;
use neuromorph::cli::{self, Cli, ExitStatus};

fn main() -> ExitCode {
    neuromorph::runtime::init();
    let args = Cli::parse();
    cli::init_logging(&args.global);
    if cli::honours_interrupt(&args.command) {
        neuromorph::interrupt::install_handler();
    }
    match cli::run(args) {
        Ok(status) => status.into(),
        Err(err) if cli::is_broken_pipe(&err) => ExitCode::SUCCESS,
        Err(err) if cli::is_interrupted(&err) => {
            eprintln!("{}", cli::one_line(&err));
            ExitStatus::Interrupted.into()
        }
        Err(err) => {
            eprintln!("error: {}", cli::one_line(&err));
            ExitStatus::Error.into()
        }
    }
}
