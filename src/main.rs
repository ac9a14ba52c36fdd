//! The `tamer-lab` command line.
use clap::Parser;

mod cli;

fn main() -> std::process::ExitCode {
    // SAFETY: nothing has touched the environment or started a thread of ours yet.
    #[cfg(unix)]
    unsafe {
        tamer_speech::blas_threads::restart_with_quiet_openblas()
    };
    // Parsing starts no thread, so the settings can depend on the command.
    let args = cli::Cli::parse();
    // Rust ignores SIGPIPE, so printing into a closed pipe (`... | head`) panicked. A
    // command-line tool should end quietly there, as `cat` does; the window keeps the
    // ignore, so a dropped socket is an error it handles, never its death.
    #[cfg(unix)]
    if !args.opens_window() {
        // SAFETY: no other thread yet, and SIG_DFL is a valid disposition for SIGPIPE.
        unsafe { libc::signal(libc::SIGPIPE, libc::SIG_DFL) };
    }
    // SAFETY: still no other thread.
    unsafe { tamer_learner::prepare_process_for_small_networks(args.matmul_threads()) };
    // Diagnostics (ours, wgpu's, winit's, whisper.cpp's) go to each session's tamer-lab.log.
    if let Err(problem) = tamer_logging::init() {
        eprintln!("warning: {problem}");
    }
    match cli::run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
