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
    // SAFETY: still no other thread.
    unsafe { tamer_learner::prepare_process_for_small_networks(args.matmul_threads()) };
    match cli::run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
