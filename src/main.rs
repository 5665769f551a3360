//! The `ferrogym` binary: see `ferrogym --help`.

mod cli;

use clap::Parser;

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("FERROGYM_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = cli::Cli::parse();
    if let Err(e) = ferrogym::mujoco::init() {
        eprintln!("ferrogym: {e}");
        return std::process::ExitCode::from(2);
    }
    match cli::run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ferrogym: error: {e:#}");
            std::process::ExitCode::from(1)
        }
    }
}
