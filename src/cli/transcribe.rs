//! `tamer-lab transcribe`: WAV files to text with the installed Whisper model.
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::Args;
use tamer_audio::Audio16k;
use tamer_models::ModelsDir;
use tamer_speech::{Transcriber, Transcript};

use super::speech::WhisperArgs;

#[derive(Debug, Args)]
pub struct TranscribeArgs {
    /// WAV files (any rate and channel count; each is one utterance of up to 30 s).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// One JSON object per file instead of text.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    whisper: WhisperArgs,
}

pub fn run(args: TranscribeArgs) -> anyhow::Result<()> {
    let models = ModelsDir::resolve(args.whisper.models_dir.clone());
    let mut transcriber = Transcriber::installed(&models, args.whisper.config())?;
    let mut failed = 0;
    for file in &args.files {
        // One bad or runaway file is reported and the batch goes on.
        let (audio, transcript) = match transcribe_file(&mut transcriber, file) {
            Ok(done) => done,
            Err(error) => {
                eprintln!("error: {error:#}");
                failed += 1;
                continue;
            }
        };
        let words = transcript.heard_words();
        let hallucination = transcript.hallucination();
        if args.json {
            let record = serde_json::json!({
                "file": file,
                "transcript": words,
                "raw": transcript.text,
                "hallucination": hallucination,
                "no_speech_prob": transcript.no_speech_prob,
                "mean_logprob": transcript.mean_logprob,
                "duration_s": audio.duration(),
                "transcribe_s": transcript.seconds,
                "audio_ctx": transcript.audio_ctx,
                "tokens": transcript.tokens,
            });
            println!("{record}");
        } else if let Some(why) = hallucination {
            println!(
                "{}: (dropped: {}: {:?})",
                file.display(),
                why.describe(),
                transcript.text
            );
        } else {
            println!("{}: {words}", file.display());
        }
    }
    if failed > 0 {
        anyhow::bail!(
            "{failed} of {} files could not be transcribed",
            args.files.len()
        );
    }
    Ok(())
}

/// Loads one WAV file and transcribes it; the error names the file.
fn transcribe_file(
    transcriber: &mut Transcriber,
    file: &Path,
) -> anyhow::Result<(Audio16k, Transcript)> {
    let audio = tamer_audio::load_wav(file)?;
    let transcript = transcriber
        .transcribe(&audio.samples)
        .with_context(|| format!("transcribing {}", file.display()))?;
    Ok((audio, transcript))
}
