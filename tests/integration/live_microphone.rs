//! The live microphone path, end to end, through a real sound server: a PulseAudio null sink
//! is a virtual microphone, recorded clips are played into it with `paplay`, and cpal captures
//! its monitor through ALSA's PulseAudio plugin, exactly as it captures a USB headset.
//!
//! - `tamer-lab listen --json` must print each of the clip's five utterances, with its words
//!   and the sign of its verdict, and onsets spaced as the clip spaces them.
//! - `tamer-lab gui --microphone alsa:pulse` under Xvfb, in a spoken condition, must log those
//!   utterances as scored feedback, and name the picked device in the session's provenance.
//! - `tamer-lab replay --play 1 --speaker alsa:pulse` must play a session's saved utterance
//!   into the sound server as the playhead passes its onset (recorded off the sink with
//!   `parec`), and `--no-sound` must play nothing.
//!
//! Each test starts its own PulseAudio daemon (no default script, so suspend-on-idle is never
//! loaded and the sink's monitor keeps delivering samples) on a socket in a temporary folder,
//! and stops it at the end. Needs `pulseaudio`, `pulseaudio-utils` and `libasound2-plugins`
//! (scripts/setup.sh installs them) and the installed models.

use crate::xvfb;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde_json::Value;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
/// The null sink's name; its monitor source is the virtual microphone.
const SINK: &str = "tamer_test_mic";
/// ALSA's PulseAudio plugin as a device id (`tamer-lab listen --list-microphones`).
const PULSE_DEVICE: &str = "alsa:pulse";
/// Five phrases, 1.5 s apart (assets/audio/fixtures.json describes each segment).
const CLIP: &str = "assets/audio/multi_utterance.wav";

/// A PulseAudio daemon of this test's own, stopped when dropped.
struct VirtualMicrophone {
    dir: tempfile::TempDir,
    daemon: Child,
}

impl VirtualMicrophone {
    fn start() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let socket = dir.path().join("native");
        let daemon = Command::new("pulseaudio")
            .args([
                "-n",
                "--daemonize=no",
                "--exit-idle-time=-1",
                "--use-pid-file=no",
            ])
            .arg("--log-target=stderr")
            .arg("-L")
            .arg(format!(
                "module-native-protocol-unix auth-anonymous=1 socket={}",
                socket.display()
            ))
            .arg("-L")
            .arg(format!("module-null-sink sink_name={SINK} rate=48000"))
            .env("HOME", dir.path())
            .env("XDG_RUNTIME_DIR", dir.path())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("pulseaudio runs (install pulseaudio: scripts/setup.sh)");
        let mic = Self { dir, daemon };
        let started = Instant::now();
        while !mic.pactl(&["info"]).status.success() {
            assert!(
                started.elapsed() < Duration::from_secs(15),
                "PulseAudio did not answer on {} within 15 s",
                socket.display()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        for (what, name) in [
            ("set-default-source", format!("{SINK}.monitor")),
            ("set-default-sink", SINK.to_string()),
        ] {
            let out = mic.pactl(&[what, &name]);
            assert!(out.status.success(), "pactl {what} {name}: {out:?}");
        }
        let modules = mic.pactl(&["list", "short", "modules"]);
        let modules = String::from_utf8_lossy(&modules.stdout);
        assert!(
            !modules.contains("module-suspend-on-idle"),
            "suspend-on-idle would stop the monitor between clips: {modules}"
        );
        mic
    }

    /// The environment a client of this daemon needs.
    fn server(&self) -> String {
        format!("unix:{}", self.dir.path().join("native").display())
    }

    fn pactl(&self, args: &[&str]) -> std::process::Output {
        Command::new("pactl")
            .args(args)
            .env("PULSE_SERVER", self.server())
            .output()
            .expect("pactl runs (install pulseaudio-utils: scripts/setup.sh)")
    }

    /// Plays a WAV into the sink, as a person speaking into the microphone, and waits for
    /// it to finish.
    fn play(&self, wav: &Path) {
        let out = Command::new("paplay")
            .arg(format!("--device={SINK}"))
            .arg(wav)
            .env("PULSE_SERVER", self.server())
            .output()
            .expect("paplay runs (install pulseaudio-utils: scripts/setup.sh)");
        assert!(out.status.success(), "paplay {}: {out:?}", wav.display());
    }
}

impl VirtualMicrophone {
    /// Starts recording what is played into the sink (its monitor), 16 kHz mono, to `wav`;
    /// stop it with SIGTERM.
    fn record(&self, wav: &Path) -> Child {
        Command::new("parec")
            .arg(format!("--device={SINK}.monitor"))
            .args(["--file-format=wav", "--rate=16000", "--channels=1"])
            .arg(wav)
            .env("PULSE_SERVER", self.server())
            .spawn()
            .expect("parec runs (install pulseaudio-utils: scripts/setup.sh)")
    }
}

impl Drop for VirtualMicrophone {
    fn drop(&mut self) {
        let _ = self.daemon.kill();
        let _ = self.daemon.wait();
    }
}

/// The clip's segments from the fixture list: (transcript, expected sign, onset in the clip).
fn clip_segments() -> Vec<(String, i64, f64)> {
    let text = std::fs::read_to_string(Path::new(ROOT).join("assets/audio/fixtures.json")).unwrap();
    let list: Value = serde_json::from_str(&text).unwrap();
    let clip = list["fixtures"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["file"] == "multi_utterance.wav")
        .expect("multi_utterance.wav in fixtures.json")
        .clone();
    clip["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["transcript"].as_str().unwrap().to_string(),
                s["expected_sign"].as_i64().unwrap(),
                s["onset_s"].as_f64().unwrap(),
            )
        })
        .collect()
}

/// Lower-case words without punctuation.
fn words(text: &str) -> String {
    text.to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || c.is_whitespace())
        .collect::<String>()
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

/// Checks that `heard` (transcript, score, onset) is the clip's segments in order: the same
/// words, the expected sign where there is one, and onsets spaced as in the clip (the
/// capture clock counts samples, so spacing survives any start offset).
fn assert_heard_the_clip(heard: &[(String, f64, f64)]) {
    let segments = clip_segments();
    assert_eq!(
        heard.len(),
        segments.len(),
        "one utterance per phrase: heard {heard:?}"
    );
    for ((transcript, score, _), (want, sign, _)) in heard.iter().zip(&segments) {
        assert_eq!(words(transcript), words(want), "transcript of '{want}'");
        if *sign != 0 {
            assert_eq!(
                score.signum() as i64,
                *sign,
                "'{transcript}' scored {score}"
            );
        }
    }
    for i in 1..heard.len() {
        let spacing = heard[i].2 - heard[i - 1].2;
        let want = segments[i].2 - segments[i - 1].2;
        assert!(
            (spacing - want).abs() < 0.15,
            "onset spacing {spacing:.3} s between '{}' and '{}', the clip has {want:.3} s",
            heard[i - 1].0,
            heard[i].0
        );
    }
}

/// Lines of a child's pipe, as they come.
fn lines(pipe: impl std::io::Read + Send + 'static) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(pipe).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

#[test]
fn listen_hears_clips_played_into_a_virtual_microphone() {
    let mic = VirtualMicrophone::start();
    // The sound server's device is listed, and the default input goes through it.
    let listed = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(["listen", "--list-microphones"])
        .env("PULSE_SERVER", mic.server())
        .output()
        .unwrap();
    let listed = String::from_utf8_lossy(&listed.stdout);
    assert!(
        listed
            .lines()
            .any(|l| l.starts_with(&format!("{PULSE_DEVICE}\t"))),
        "{listed}"
    );
    assert!(
        listed
            .lines()
            .any(|l| l.ends_with("(default)") && l.contains("PulseAudio")),
        "{listed}"
    );
    let mut listen = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(["listen", "--json"])
        .env("PULSE_SERVER", mic.server())
        .current_dir(ROOT)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = lines(listen.stdout.take().unwrap());
    let stderr = lines(listen.stderr.take().unwrap());
    let mut said = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    let listening_at = loop {
        let line = stderr
            .recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .unwrap_or_else(|_| panic!("listen never opened the device; it said {said:?}"));
        said.push(line.clone());
        if let Some((time, _)) = line.split_once(" s] listening on") {
            break time.trim_start_matches('[').trim().parse::<f64>().unwrap();
        }
    };
    // Played a while after the stream opened, so that samples timed from the stream's opening
    // rather than from their arrival would show (the sound server starts delivering late).
    let heard_line = Instant::now();
    std::thread::sleep(Duration::from_secs(2));
    let played_after = heard_line.elapsed().as_secs_f64();
    mic.play(&Path::new(ROOT).join(CLIP));

    let mut heard = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    while heard.len() < clip_segments().len() {
        let Ok(line) = stdout.recv_timeout(deadline.saturating_duration_since(Instant::now()))
        else {
            break;
        };
        let v: Value = serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: {line}"));
        heard.push((
            v["transcript"].as_str().unwrap().to_string(),
            v["score"].as_f64().unwrap(),
            v["onset"].as_f64().unwrap(),
        ));
        // Reported, not asserted: RESULTS.md has the figures of a quiet machine.
        let after_end = v["after_end_s"].as_f64().expect("live feedback says when");
        eprintln!(
            "{:?}: ready {after_end:.3} s after the speech ended",
            heard.last()
        );
    }
    let _ = listen.kill();
    let _ = listen.wait();
    said.extend(stderr.try_iter());
    assert_heard_the_clip(&heard);
    // The clip is played `played_after` s after listen said it was listening, and its first
    // word starts 0.5 s in, so its onset cannot be earlier than that (allowing 0.1 s for the
    // detector): samples timed from when the stream was built came 0.8-1.4 s early.
    let first_word = clip_segments()[0].2;
    let earliest = listening_at + played_after + first_word - 0.1;
    assert!(
        heard[0].2 >= earliest,
        "the first phrase's onset {:.3} s is before the clip could have reached the microphone \
         ({earliest:.3} s: listening at {listening_at:.3} s, played {played_after:.3} s later, \
         first word {first_word} s into the clip)",
        heard[0].2
    );
    assert!(
        said[..].iter().any(|l| l.contains("48000 Hz")),
        "captured at the sink's 48 kHz (resampled to 16 kHz): {said:?}"
    );
}

/// A one-condition protocol (language feedback, voice activity detection, no practice or
/// forms) written into `dir`.
fn spoken_protocol(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(Path::new(ROOT).join("study_protocols/demo.json")).unwrap();
    let mut p: Value = serde_json::from_str(&text).unwrap();
    p["id"] = "live".into();
    p["conditions"] = serde_json::json!([{"condition": "nlp"}]);
    p["microphone"] = "voice-activity".into();
    p["practice"]["iterations"] = 0.into();
    p["training"]["minutes"] = 1.0.into();
    p["questionnaires"] = serde_json::json!({
        "dir": format!("{ROOT}/study_protocols/questionnaires"),
        "pre": [],
        "post_condition": [],
    });
    let path = dir.join("live.json");
    std::fs::write(&path, serde_json::to_string_pretty(&p).unwrap()).unwrap();
    path
}

fn log_records(log: &Path) -> Vec<Value> {
    std::fs::read_to_string(log)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

#[test]
fn gui_spoken_condition_scores_speech_from_a_virtual_microphone() {
    let _window = xvfb::one_window_at_a_time();
    let mic = VirtualMicrophone::start();
    let dir = tempfile::tempdir().unwrap();
    let protocol = spoken_protocol(dir.path());
    let data = dir.path().join("data");
    let shot = dir.path().join("window.png");
    let mut gui = xvfb::tamer_lab("1600x900")
        .args(["gui", "--participant", "P01", "--auto-advance"])
        .args(["--microphone", PULSE_DEVICE])
        .args(["--run-seconds", "50"])
        .arg("--protocol")
        .arg(&protocol)
        .arg("--data-dir")
        .arg(&data)
        .arg("--screenshot")
        .arg(&shot)
        .env("PULSE_SERVER", mic.server())
        .env("TAMER_LAB_CONFIG_DIR", dir.path().join("config"))
        .current_dir(ROOT)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("xvfb-run runs (install the xvfb package: scripts/setup.sh)");
    let log = data.join("live/P01/session.jsonl");
    let deadline = Instant::now() + Duration::from_secs(40);
    while !log_records(&log)
        .iter()
        .any(|r| r["event"] == "stage_started" && r["name"] == "training nlp")
    {
        if Instant::now() > deadline || gui.try_wait().unwrap().is_some() {
            let _ = gui.kill();
            let out = gui.wait_with_output().unwrap();
            panic!(
                "the spoken condition never started; log {:?}\n{}",
                log_records(&log),
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    mic.play(&Path::new(ROOT).join(CLIP));
    let out = gui.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "tamer-lab gui failed: {stderr}");

    let records = log_records(&log);
    let heard: Vec<(String, f64, f64)> = records
        .iter()
        .filter(|r| r["event"] == "utterance_scored")
        .map(|r| {
            (
                r["transcript"].as_str().unwrap().to_string(),
                r["score"].as_f64().unwrap(),
                r["onset"].as_f64().unwrap(),
            )
        })
        .collect();
    assert_heard_the_clip(&heard);
    let spoken_feedback = records
        .iter()
        .filter(|r| r["event"] == "feedback" && r["source"] == "speech")
        .count();
    // "go left" carries no verdict in the nlp condition's sense but still scores; every
    // scored utterance in a spoken condition becomes feedback.
    assert_eq!(
        spoken_feedback,
        heard.len(),
        "each utterance reached the learner"
    );
    let started = &records[0];
    let device = started["provenance"]["audio"]["device"]
        .as_str()
        .unwrap_or("");
    assert_eq!(
        device, "PulseAudio Sound Server",
        "the session names the picked capture device: {started}"
    );
    assert!(shot.is_file(), "the window saved its screenshot: {stderr}");
}

/// 100 ms RMS levels of a 16-bit WAV.
fn levels(wav: &Path) -> Vec<f64> {
    let mut reader = hound::WavReader::open(wav).unwrap();
    let samples: Vec<f64> = reader
        .samples::<i16>()
        .map(|s| f64::from(s.unwrap()) / 32768.0)
        .collect();
    let window = reader.spec().sample_rate as usize / 10;
    samples
        .chunks_exact(window)
        .map(|w| (w.iter().map(|x| x * x).sum::<f64>() / window as f64).sqrt())
        .collect()
}

#[test]
fn replay_plays_a_saved_utterance_into_the_sound_server() {
    let _window = xvfb::one_window_at_a_time();
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let out = Command::new(env!("CARGO_BIN_EXE_tamer-lab"))
        .args(["study", "run", "--headless", "--participant", "P01"])
        .args(["--protocol", "study_protocols/demo.json"])
        .args(["--script", "study_protocols/scripts/demo_headless.json"])
        .arg("--data-dir")
        .arg(&data)
        .current_dir(ROOT)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let log = data.join("demo/P01/session.jsonl");
    let records = log_records(&log);
    let start = records[0]["time"].as_f64().unwrap();
    let first = records
        .iter()
        .find(|r| r["event"] == "utterance_scored" && r["audio"].is_string())
        .expect("the demo saves its utterances' audio");
    let onset = first["onset"].as_f64().unwrap() - start;

    let mic = VirtualMicrophone::start();
    let mut heard = Vec::new();
    for sound in [true, false] {
        let wav = dir.path().join(format!("speaker-{sound}.wav"));
        let mut recorder = mic.record(&wav);
        std::thread::sleep(Duration::from_millis(300));
        let mut replay = xvfb::tamer_lab("1600x900");
        replay
            .arg("replay")
            .arg(&log)
            .args(["--at", &format!("{}", onset - 1.0), "--play", "1"])
            .args(["--run-seconds", "5"])
            .env("PULSE_SERVER", mic.server());
        if sound {
            replay.args(["--speaker", PULSE_DEVICE]);
        } else {
            replay.arg("--no-sound");
        }
        let out = replay.output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::thread::sleep(Duration::from_millis(300));
        // SIGTERM, so parec writes the WAV header's lengths before it exits.
        let pid = libc::pid_t::try_from(recorder.id()).unwrap();
        // SAFETY: signals our own child, which has not been waited for yet.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGTERM) }, 0);
        recorder.wait().unwrap();
        heard.push(levels(&wav));
    }
    // With sound, the utterance is there: some 100 ms windows well above the null sink's
    // silence, for about as long as a short phrase; without, nothing at all.
    let voiced = heard[0].iter().filter(|l| **l > 0.01).count();
    assert!(
        (3..=25).contains(&voiced),
        "{voiced} voiced windows in {:?}",
        heard[0]
    );
    let loudest = heard[1].iter().copied().fold(0.0, f64::max);
    assert!(loudest < 0.001, "--no-sound played something: {loudest}");
}
