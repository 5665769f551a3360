//! The `ferrogym` binary: see `ferrogym --help`.

mod cli;

use clap::Parser;

fn main() -> std::process::ExitCode {
    quiet_on_closed_stdout();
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
        Err(e) if is_broken_pipe(&e) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ferrogym: error: {}", describe(&e));
            std::process::ExitCode::from(1)
        }
    }
}

/// A command whose reader went away (`ferrogym envs | head -1`) ends quietly with status 0, as
/// Unix tools do, instead of panicking with "failed printing to stdout: Broken pipe": Rust
/// ignores SIGPIPE, so `println!` panics on a closed pipe, and this hook turns exactly that panic
/// into a quiet exit. Every other panic is reported as before.
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.starts_with("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info);
    }));
}

/// True when the error is a write to a closed pipe.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().filter_map(|c| c.downcast_ref::<std::io::Error>()).any(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
}

/// The error and its causes as one line, each cause once: an error whose message already quotes
/// its source (e.g. "binding 127.0.0.1:50051: Address already in use") is not followed by the
/// source again.
fn describe(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}
