//! The `ferrogym` binary: see `ferrogym --help`.

mod cli;

use clap::Parser;

fn main() -> std::process::ExitCode {
    // FERROGYM_MUJOCO=debian|official|DIR: start again on that MuJoCo library when another one
    // was loaded (before any thread exists; returns only when nothing changes or it cannot).
    if let ferrogym::mujoco::library::Selection::Refused(why) = ferrogym::mujoco::library::reexec_for_requested() {
        eprintln!("ferrogym: {why}");
        return std::process::ExitCode::from(2);
    }
    quiet_on_closed_stdout();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("FERROGYM_LOG")
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = cli::Cli::parse();
    pin_cpu_numerics(&cli.command);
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

/// Makes libtorch compute the same floats on every x86-64 machine in the commands that evaluate a
/// saved policy (eval, track, behaviour, rollout, frame), so that a shipped policy's committed
/// figures come out again elsewhere. PyTorch's MKL picks its matrix-product kernels by processor:
/// the same capsule policy tracked the square path at 0.642 rad on the machine that committed it
/// and 0.684 rad on an AMD EPYC (AVX2), the tiny differences of rounding grown by the contact
/// dynamics over a minute. MKL's conditional numerical reproducibility mode
/// `MKL_CBWR=COMPATIBLE` takes the same code path on every Intel-compatible processor, and
/// `ATEN_CPU_CAPABILITY=avx2` keeps ATen's element-wise kernels off AVX-512 where a machine has
/// it. Training keeps MKL's fastest path: the compatible one made SAC's updates 1.5× (64 × 64
/// networks) to 2.6× (256 × 256) slower here. Either variable set by the user wins. Called
/// before any thread or libtorch call exists.
fn pin_cpu_numerics(command: &cli::Command) {
    use cli::Command as C;
    if !matches!(command, C::Eval(_) | C::Track(_) | C::Rollout(_) | C::Frame(_)) && !is_behaviour(command) {
        return;
    }
    if std::env::var_os("MKL_CBWR").is_none() {
        std::env::set_var("MKL_CBWR", "COMPATIBLE");
    }
    #[cfg(target_arch = "x86_64")]
    if std::env::var_os("ATEN_CPU_CAPABILITY").is_none()
        && std::is_x86_feature_detected!("avx2")
        && std::is_x86_feature_detected!("fma")
    {
        std::env::set_var("ATEN_CPU_CAPABILITY", "avx2");
    }
}

/// True for `ferrogym behaviour` (a command of the `torch` feature).
fn is_behaviour(command: &cli::Command) -> bool {
    #[cfg(feature = "torch")]
    if matches!(command, cli::Command::Behaviour(_)) {
        return true;
    }
    let _ = command;
    false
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
