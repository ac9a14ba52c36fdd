//! The `tamer-lab` command line.
use clap::Parser;

mod cli;

fn main() -> std::process::ExitCode {
    // SAFETY: nothing has touched the environment or started a thread of ours yet.
    unsafe {
        #[cfg(unix)]
        tamer_speech::blas_threads::restart_with_quiet_openblas();
        tamer_learner::prepare_process_for_small_networks();
    }
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(error) => {
            eprintln!("error: {error:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
