//! The worker thread: it owns the study [`Session`] (and with it the environment and the
//! learner), the microphone and the channel to the speech thread, and publishes an owned
//! [`Published`] state after every change. The render loop only sends [`Command`]s and reads
//! the latest [`Published`]; it never waits for the learner, the microphone or Whisper.
//!
//! Speech has a thread of its own, so transcribing an utterance (hundreds of milliseconds)
//! never holds up the agent's steps.

use crate::stats::SessionStats;
use crate::view::SessionView;
use crossbeam_channel::{Receiver, Sender, never, unbounded};
use std::collections::{BTreeMap, VecDeque};
use std::io::{BufRead, BufReader, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;
use tamer_audio::{
    CaptureEvent, InputDevice, MicConfig, Microphone, SegmentMode, TurnTaker, Utterance, VadConfig,
    VadEvent,
};
use tamer_learner::Condition;
use tamer_models::ModelsDir;
use tamer_speech::{SpeechPipeline, SpokenFeedback, TranscriberConfig};
use tamer_study::{
    AudioSource, Build, Clock, Event, Input, MarkerSink, MicrophoneMode, Protocol, Provenance,
    Record, Recording, Session, UtteranceEvent, VirtualClock, read_log, step, utterance_event,
};

/// The session clock, shared by the worker, the microphone and (in tests) the test itself.
pub type SharedClock = Arc<dyn Clock + Send + Sync>;

/// A clock that moves only when a test says so: a [`VirtualClock`] that can be shared.
#[derive(Debug, Default)]
pub struct ManualClock(Mutex<VirtualClock>);

impl ManualClock {
    /// A clock reading `start` seconds.
    pub fn starting_at(start: f64) -> Self {
        Self(Mutex::new(VirtualClock::starting_at(start)))
    }

    /// Moves the clock forward by `seconds`.
    pub fn advance(&self, seconds: f64) {
        self.0.lock().expect("clock lock").advance(seconds);
    }
}

impl Clock for ManualClock {
    fn now(&self) -> f64 {
        self.0.lock().expect("clock lock").now()
    }
}

/// How the worker is set up.
#[derive(Clone)]
pub struct WorkerConfig {
    /// The session clock (the wall clock in a real session).
    pub clock: SharedClock,
    /// Where the speech models are.
    pub models: ModelsDir,
    /// The program, for the provenance each session log records.
    pub build: Build,
    /// Open the microphone (off in headless tests: there is no sound card).
    pub microphone: bool,
    /// The input device to open, by [`tamer_audio::InputDevice::id`]; `None`: the system's
    /// default. [`Command::ChooseMicrophone`] changes it between sessions.
    pub microphone_device: Option<String>,
    /// Load the speech pipeline (Whisper and the sentiment model) on the speech thread.
    pub speech: bool,
    /// Whisper's settings for the speech thread.
    pub transcriber: TranscriberConfig,
    /// Told to repaint whenever a new state is published.
    pub repaint: Option<egui::Context>,
    /// Where every session's markers go (Lab Streaming Layer, `gui --lsl`); `None`: no
    /// markers.
    pub markers: Option<Arc<dyn MarkerSink>>,
}

/// What to start: a protocol file, a participant and the data folder.
#[derive(Clone, Debug, PartialEq)]
pub struct StartRequest {
    /// The protocol file.
    pub protocol: PathBuf,
    /// The participant id (`P07`, ...).
    pub participant: String,
    /// Logs go to `<data_dir>/<protocol id>/<participant>/session.jsonl`.
    pub data_dir: PathBuf,
    /// Continue an interrupted session instead of starting a new one.
    pub resume: bool,
}

/// A request from the render thread.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Start (or resume) a session.
    Start(StartRequest),
    /// An input for the session engine.
    Input(Input),
    /// Push-to-talk pressed.
    TalkPress,
    /// Push-to-talk released.
    TalkRelease,
    /// Play a recorded WAV file into the speech path as if heard from now on (the device
    /// check without a microphone, and tests): it goes through the same meter, voice
    /// detector, transcriber and scorer as live speech.
    PlayRecording(PathBuf),
    /// Capture from this input device from now on (`None`: the system's default). Refused
    /// while a session runs, so one session's speech comes from one device.
    ChooseMicrophone(Option<String>),
    /// Close the session (after it ended) and go back to the start screen.
    CloseSession,
    /// Step the engine to the clock's time and publish (a virtual clock moved).
    Tick,
}

/// The microphone's state, for the meter and the warnings.
#[derive(Clone, Debug, PartialEq)]
pub enum MicState {
    /// Not used (headless).
    Off,
    /// Capturing from this device.
    Live {
        /// The device's name.
        device: String,
    },
    /// It could not be opened.
    Failed(String),
    /// It stopped during the session.
    Lost(String),
}

/// The speech pipeline's state.
#[derive(Clone, Debug, PartialEq)]
pub enum SpeechState {
    /// Not loaded (headless).
    Off,
    /// Loading the models.
    Loading,
    /// Warm and ready.
    Ready,
    /// The models are missing or broken: the message says what to run.
    Unavailable(String),
}

/// What was last heard, on any screen (the start screen's say-something test): what the
/// session received, with the pipeline's feedback (transcript, score, latency) when it was
/// scored.
#[derive(Clone, Debug, PartialEq)]
pub struct Heard {
    /// The event the session received (also when no session runs).
    pub event: UtteranceEvent,
    /// The scored feedback, when there was one.
    pub feedback: Option<SpokenFeedback>,
}

impl Heard {
    /// Why the utterance gave no feedback, if it gave none.
    pub fn discarded(&self) -> Option<&str> {
        match &self.event {
            UtteranceEvent::Discarded { reason, .. } => Some(reason),
            _ => None,
        }
    }
}

/// Facts about the running session that do not change while it runs.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionInfo {
    /// The participant id.
    pub participant: String,
    /// Protocol id.
    pub protocol_id: String,
    /// Protocol title.
    pub protocol_title: String,
    /// The participant's condition order.
    pub order: Vec<Condition>,
    /// Feedback keys and their values.
    pub keys: BTreeMap<String, f64>,
    /// How speech is delimited.
    pub microphone: MicrophoneMode,
    /// The log file.
    pub log_path: PathBuf,
}

/// Everything the render thread shows, as of `seq`.
#[derive(Clone, Debug)]
pub struct Published {
    /// The number of the last command handled (0 before any).
    pub seq: u64,
    /// Session time when this was published (the log's clock).
    pub now: f64,
    /// The running session, if any.
    pub session: Option<SessionInfo>,
    /// What the engine says to show.
    pub view: Option<SessionView>,
    /// The last input the engine ignored and why (e.g. a key in a spoken condition).
    pub notice: Option<(f64, String)>,
    /// The dashboard's figures, from the log (shared: cloned only when they change).
    pub stats: Arc<SessionStats>,
    /// The microphone.
    pub mic: MicState,
    /// The input devices the audio system listed when the worker started (empty without a
    /// microphone), for the start screen's picker.
    pub input_devices: Vec<InputDevice>,
    /// The picked device's id (`None`: the system's default).
    pub microphone_device: Option<String>,
    /// The last meter reading, 0..1 (see [`tamer_audio::Level::meter_fraction`]).
    pub level: f32,
    /// Whether push-to-talk is held.
    pub talking: bool,
    /// The speech pipeline.
    pub speech: SpeechState,
    /// Utterances waiting for or in transcription.
    pub scoring: usize,
    /// The last utterance heard.
    pub heard: Option<Heard>,
    /// The last error (a session that would not start, a log that failed).
    pub error: Option<String>,
    /// Once the session has ended: its spoken conditions that trained without one
    /// utterance reaching the learner ([`tamer_study::LogContents::spoken_conditions_without_speech`]).
    pub silent_conditions: Vec<Condition>,
}

impl Published {
    fn initial(speech: bool, now: f64) -> Self {
        Self {
            seq: 0,
            now,
            session: None,
            view: None,
            notice: None,
            stats: Arc::default(),
            mic: MicState::Off,
            input_devices: Vec::new(),
            microphone_device: None,
            level: 0.0,
            talking: false,
            speech: if speech {
                SpeechState::Loading
            } else {
                SpeechState::Off
            },
            scoring: 0,
            heard: None,
            error: None,
            silent_conditions: Vec::new(),
        }
    }
}

/// The latest published state and a condition variable for [`Worker::wait_for`].
type Board = Arc<(Mutex<Arc<Published>>, Condvar)>;

/// Handle to the worker thread; dropping it stops the thread.
pub struct Worker {
    commands: Sender<(u64, Option<Command>)>,
    board: Board,
    next_seq: u64,
    clock: SharedClock,
    thread: Option<JoinHandle<()>>,
}

impl Worker {
    /// Starts the worker (and, if configured, the speech thread and the microphone).
    pub fn spawn(config: WorkerConfig) -> Self {
        let (tx, rx) = unbounded();
        let board: Board = Arc::new((
            Mutex::new(Arc::new(Published::initial(
                config.speech,
                config.clock.now(),
            ))),
            Condvar::new(),
        ));
        let clock = config.clock.clone();
        let thread_board = board.clone();
        let thread = std::thread::Builder::new()
            .name("tamer-gui worker".into())
            .spawn(move || State::new(config, thread_board).run(rx))
            .expect("spawning the worker thread");
        Self {
            commands: tx,
            board,
            next_seq: 1,
            clock,
            thread: Some(thread),
        }
    }

    /// Sends a command; returns its sequence number (see [`Worker::wait_for`]).
    pub fn send(&mut self, command: Command) -> u64 {
        let seq = self.next_seq;
        self.next_seq += 1;
        let _ = self.commands.send((seq, Some(command)));
        seq
    }

    /// The latest published state (a cheap clone of an `Arc`; never waits for the worker
    /// beyond the instant it takes to swap a pointer).
    pub fn latest(&self) -> Arc<Published> {
        self.board.0.lock().expect("board lock").clone()
    }

    /// Blocks until command `seq` has been handled and published, up to `timeout`; for
    /// tests and tools, never the render loop. Returns the state, or `None` on time-out.
    pub fn wait_for(&self, seq: u64, timeout: Duration) -> Option<Arc<Published>> {
        let (lock, cvar) = &*self.board;
        let guard = lock.lock().expect("board lock");
        let (guard, result) = cvar
            .wait_timeout_while(guard, timeout, |p| p.seq < seq)
            .expect("board lock");
        (!result.timed_out()).then(|| guard.clone())
    }

    /// The session clock.
    pub fn clock(&self) -> &SharedClock {
        &self.clock
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        let _ = self.commands.send((0, None));
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Messages from the speech thread.
enum SpeechMsg {
    Ready,
    Unavailable(String),
    /// The report on an utterance, and its audio for the session to keep.
    Heard(Heard, Recording),
    /// The utterance as it stood at this pause is a finished sentence: its turn may end.
    TurnEnded(Utterance),
}

/// Reads the session log's new lines as they are appended (the engine's own record of each
/// feedback event, so the HUD shows exactly what the learner got).
struct LogTail {
    reader: BufReader<std::fs::File>,
    partial: String,
}

impl LogTail {
    fn open(path: &Path) -> std::io::Result<Self> {
        let mut file = std::fs::File::open(path)?;
        file.seek(SeekFrom::End(0))?;
        Ok(Self {
            reader: BufReader::new(file),
            partial: String::new(),
        })
    }

    fn read_new(&mut self) -> Vec<Record> {
        let mut out = Vec::new();
        loop {
            let mut line = std::mem::take(&mut self.partial);
            match self.reader.read_line(&mut line) {
                Ok(0) | Err(_) => {
                    self.partial = line;
                    return out;
                }
                Ok(_) if !line.ends_with('\n') => {
                    self.partial = line;
                    return out;
                }
                Ok(_) => {
                    if let Ok(record) = serde_json::from_str::<Record>(&line) {
                        out.push(record);
                    }
                }
            }
        }
    }
}

struct Running {
    session: Session,
    tail: Option<LogTail>,
    /// The block's latest steps (time, observation, action): the pairs feedback is about.
    recent_steps: VecDeque<(f64, Vec<f64>, usize)>,
}

/// Steps kept for [`State::prediction_before`]: ten seconds at the usual 10 Hz, more than
/// the longest gap between a speech onset and its score.
const RECENT_STEPS: usize = 100;

struct State {
    config: WorkerConfig,
    board: Board,
    published: Published,
    running: Option<Running>,
    instruments: BTreeMap<String, Arc<tamer_questionnaires::Instrument>>,
    mic: Option<Microphone>,
    mic_mode: Option<MicrophoneMode>,
    recorded: VecDeque<CaptureEvent>,
    /// The detector's events as turns, ended at pauses the speech thread found finished.
    turns: TurnTaker,
    speech_jobs: Option<Sender<SpeechJob>>,
    speech_results: Receiver<SpeechMsg>,
}

/// How often the worker wakes without a command: steps due at the protocol's rate (10 Hz)
/// are applied within this, and the level meter updates at the microphone's 20 Hz.
const WAKE: Duration = Duration::from_millis(20);

impl State {
    fn new(config: WorkerConfig, board: Board) -> Self {
        let mut published = board.0.lock().expect("board lock").as_ref().clone();
        published.microphone_device = config.microphone_device.clone();
        if config.microphone {
            published.input_devices = tamer_audio::input_devices().unwrap_or_default();
        }
        let (speech_jobs, speech_results) = if config.speech {
            let (job_tx, job_rx) = unbounded::<SpeechJob>();
            let (res_tx, res_rx) = unbounded();
            let models = config.models.clone();
            let transcriber = config.transcriber;
            std::thread::Builder::new()
                .name("tamer-gui speech".into())
                .spawn(move || speech_thread(&models, transcriber, &job_rx, &res_tx))
                .expect("spawning the speech thread");
            (Some(job_tx), res_rx)
        } else {
            (None, never())
        };
        let mut state = Self {
            config,
            board,
            published,
            running: None,
            instruments: BTreeMap::new(),
            mic: None,
            mic_mode: None,
            recorded: VecDeque::new(),
            turns: TurnTaker::default(),
            speech_jobs,
            speech_results,
        };
        state.open_mic(MicrophoneMode::VoiceActivity);
        state
    }

    fn open_mic(&mut self, mode: MicrophoneMode) {
        if !self.config.microphone || self.mic_mode == Some(mode) {
            return;
        }
        self.mic = None;
        let segment = mode.segment_mode();
        self.turns = TurnTaker::new(segment.turn_end_silence());
        let clock = self.config.clock.clone();
        let config = MicConfig::new(segment, Arc::new(move || clock.now()))
            .on_device(self.config.microphone_device.clone());
        match Microphone::open(config) {
            Ok(mic) => {
                self.published.mic = MicState::Live {
                    device: mic.device_name().to_owned(),
                };
                self.mic = Some(mic);
                self.mic_mode = Some(mode);
            }
            Err(e) => {
                self.published.mic = MicState::Failed(e.to_string());
                self.mic_mode = Some(mode);
            }
        }
    }

    fn run(mut self, commands: Receiver<(u64, Option<Command>)>) {
        loop {
            let mic_events = self.mic.as_ref().map_or_else(never, |m| m.events().clone());
            let speech_results = self.speech_results.clone();
            crossbeam_channel::select! {
                recv(commands) -> msg => match msg {
                    Ok((seq, Some(command))) => {
                        self.handle(command);
                        self.published.seq = seq;
                    }
                    Ok((_, None)) | Err(_) => return,
                },
                recv(mic_events) -> event => match event {
                    Ok(event) => self.capture(event),
                    Err(_) => self.mic = None,
                },
                recv(speech_results) -> msg => {
                    if let Ok(msg) = msg {
                        self.speech(msg);
                    }
                },
                default(WAKE) => {},
            }
            self.release_recorded();
            self.tick();
            self.publish();
        }
    }

    fn now(&self) -> f64 {
        self.config.clock.now()
    }

    fn handle(&mut self, command: Command) {
        match command {
            Command::Start(request) => self.start(&request),
            Command::Input(input) => self.input(input),
            Command::TalkPress => {
                if let Some(mic) = &self.mic {
                    mic.press();
                    self.published.talking = true;
                }
            }
            Command::TalkRelease => {
                if let Some(mic) = &self.mic {
                    mic.release();
                }
                self.published.talking = false;
            }
            Command::PlayRecording(path) => {
                let mode = SegmentMode::Vad(VadConfig::default());
                self.turns = TurnTaker::new(mode.turn_end_silence());
                match tamer_audio::replay_wav(&path, self.now(), &mode) {
                    Ok(events) => self.recorded.extend(events),
                    Err(e) => self.published.error = Some(crate::error_text(&e)),
                }
            }
            Command::ChooseMicrophone(device) => self.choose_microphone(device),
            Command::CloseSession => {
                self.running = None;
                self.published.session = None;
                self.published.view = None;
                self.published.notice = None;
                self.published.stats = Arc::default();
                self.published.silent_conditions.clear();
                self.open_mic(MicrophoneMode::VoiceActivity);
            }
            Command::Tick => {}
        }
    }

    fn choose_microphone(&mut self, device: Option<String>) {
        if self.running.is_some() {
            self.published.error =
                Some("the microphone can only be changed between sessions".into());
            return;
        }
        self.config.microphone_device = device.clone();
        self.published.microphone_device = device;
        let mode = self
            .mic_mode
            .take()
            .unwrap_or(MicrophoneMode::VoiceActivity);
        self.open_mic(mode);
    }

    fn start(&mut self, request: &StartRequest) {
        if self.running.is_some() {
            self.published.error = Some("a session is already running".into());
            return;
        }
        let protocol = match Protocol::load(&request.protocol) {
            Ok(p) => p,
            Err(e) => {
                self.published.error = Some(crate::error_text(&e));
                return;
            }
        };
        let info = |session: &Session| SessionInfo {
            participant: session.participant().to_owned(),
            protocol_id: session.protocol().id.clone(),
            protocol_title: session.protocol().title.clone(),
            order: session.order().to_vec(),
            keys: session.protocol().keys.clone(),
            microphone: session.protocol().microphone,
            log_path: session.log_path().to_owned(),
        };
        let clock = self.config.clock.clone();
        let audio = self.mic.as_ref().map(|mic| AudioSource {
            device: mic.device_name().to_owned(),
            sample_rate: mic.device_sample_rate(),
        });
        let provenance = Provenance::collect(
            self.config.build.clone(),
            &protocol,
            Some(&self.config.models),
            audio,
        );
        let result = if request.resume {
            Session::resume_recorded(
                protocol,
                &request.data_dir,
                &request.participant,
                &*clock,
                false,
                provenance,
                self.config.markers.clone(),
            )
        } else {
            Session::start_recorded(
                protocol,
                &request.data_dir,
                &request.participant,
                &*clock,
                provenance,
                self.config.markers.clone(),
            )
        };
        match result {
            Ok(session) => {
                // A resumed session's dashboard starts from what its log already holds.
                let stats = read_log(session.log_path())
                    .map(|log| SessionStats::from_records(&log.records))
                    .unwrap_or_default();
                self.published.stats = Arc::new(stats);
                let tail = LogTail::open(session.log_path()).ok();
                self.published.session = Some(info(&session));
                self.published.error = None;
                self.open_mic(session.protocol().microphone);
                self.instruments.clear();
                self.running = Some(Running {
                    session,
                    tail,
                    recent_steps: VecDeque::new(),
                });
            }
            Err(e) => {
                let hint = if request.resume {
                    ""
                } else {
                    " (to continue that session, press Resume)"
                };
                self.published.error = Some(format!("{}{hint}", crate::error_text(&e)));
            }
        }
    }

    fn input(&mut self, input: Input) {
        let prediction = self.prediction_before(&input);
        let clock = self.config.clock.clone();
        if let Some(r) = &mut self.running
            && let Err(e) = step(&mut r.session, input, &*clock)
        {
            self.published.error = Some(crate::error_text(&e));
        }
        if prediction.is_some() {
            self.read_tail(prediction);
        }
    }

    fn capture(&mut self, event: CaptureEvent) {
        match event {
            CaptureEvent::Level(level) => self.published.level = level.meter_fraction(),
            CaptureEvent::Speech(event) => {
                let mut turns = Vec::new();
                self.turns.push(event, &mut turns);
                for event in turns {
                    self.turn_event(event);
                }
            }
            CaptureEvent::DeviceLost(e) => {
                self.mic = None;
                self.published.mic = MicState::Lost(e.to_string());
                self.published.level = 0.0;
            }
        }
    }

    /// A turn's start, pause or close: the session hears of the start, the speech thread
    /// gets the audio.
    fn turn_event(&mut self, event: VadEvent) {
        match event {
            VadEvent::SpeechStarted { onset, .. } => {
                self.input(Input::Utterance(UtteranceEvent::SpeechStarted { onset }));
            }
            VadEvent::Paused(paused) => {
                if let Some(jobs) = &self.speech_jobs {
                    let _ = jobs.send(SpeechJob::Speculate(paused));
                }
            }
            VadEvent::Utterance(utterance) => {
                if let Some(jobs) = &self.speech_jobs {
                    self.published.scoring += 1;
                    let _ = jobs.send(SpeechJob::Close(utterance));
                }
            }
            VadEvent::Resumed { .. } => {}
        }
    }

    fn speech(&mut self, msg: SpeechMsg) {
        match msg {
            SpeechMsg::TurnEnded(paused) => {
                // Speech heard before now that is still queued decides first.
                let queued: Vec<CaptureEvent> =
                    (self.mic.as_ref()).map_or_else(Vec::new, |m| m.events().try_iter().collect());
                for event in queued {
                    self.capture(event);
                }
                self.release_recorded();
                if let Some(closed) = self.turns.end_turn(&paused, self.now()) {
                    self.turn_event(closed);
                }
            }
            SpeechMsg::Ready => self.published.speech = SpeechState::Ready,
            SpeechMsg::Unavailable(why) => self.published.speech = SpeechState::Unavailable(why),
            SpeechMsg::Heard(heard, recording) => {
                self.published.scoring = self.published.scoring.saturating_sub(1);
                // A clip without a score still ends a speaking halt (the engine logs why).
                self.input(Input::Recorded(heard.event.clone(), recording));
                self.published.heard = Some(heard);
            }
        }
    }

    /// Hands recorded events to the speech path once the clock reaches their time.
    fn release_recorded(&mut self) {
        let now = self.now();
        while let Some(event) = self.recorded.front() {
            let at = match event {
                CaptureEvent::Level(l) => l.time,
                CaptureEvent::Speech(s) => s.emitted_at(),
                CaptureEvent::DeviceLost(_) => now,
            };
            if at > now {
                break;
            }
            let event = self.recorded.pop_front().expect("front exists");
            self.capture(event);
        }
    }

    fn tick(&mut self) {
        if let Some(closed) = self.turns.poll(self.now()) {
            self.turn_event(closed);
        }
        self.input(Input::Tick);
        self.read_tail(None);
    }

    /// Takes the log's new records: the HUD's feedback and notices, the dashboard's figures
    /// and the steps feedback is about. `prediction` is H's prediction for the feedback the
    /// input just applied, if it gave one.
    fn read_tail(&mut self, mut prediction: Option<f64>) {
        let Some(r) = &mut self.running else { return };
        let records = r.tail.as_mut().map(LogTail::read_new).unwrap_or_default();
        for record in records {
            if !matches!(record.event, Event::EnvStep { .. }) {
                Arc::make_mut(&mut self.published.stats).add(&record);
            }
            match record.event {
                Event::StageStarted { .. } => r.recent_steps.clear(),
                Event::EnvStep {
                    observation,
                    action,
                    ..
                } => {
                    if r.recent_steps.len() == RECENT_STEPS {
                        r.recent_steps.pop_front();
                    }
                    r.recent_steps.push_back((record.time, observation, action));
                }
                Event::Feedback { .. } => {
                    if let Some(p) = prediction.take() {
                        Arc::make_mut(&mut self.published.stats).add_prediction(p);
                    }
                }
                Event::Ignored { input, reason } => {
                    self.published.notice = Some((record.time, format!("{input}: {reason}")));
                }
                Event::SessionFinished | Event::SessionAborted => {
                    self.published.silent_conditions = read_log(r.session.log_path())
                        .map(|log| log.spoken_conditions_without_speech())
                        .unwrap_or_default();
                }
                _ => {}
            }
        }
    }

    /// H's prediction, before the update, for the state-action pair that was on screen when
    /// the feedback `input` would give is credited from (the key press, or the speech
    /// onset): the teacher's consistency on the dashboard compares each verdict with it.
    /// Steps due before the input are taken first, as [`step`] itself would take them.
    fn prediction_before(&mut self, input: &Input) -> Option<f64> {
        let credited_from = match input {
            Input::Key(_) => None,
            Input::Utterance(UtteranceEvent::Scored { onset, .. })
            | Input::Recorded(UtteranceEvent::Scored { onset, .. }, _) => Some(*onset),
            _ => return None,
        };
        let clock = self.config.clock.clone();
        let r = self.running.as_mut()?;
        r.session.training()?;
        if let Err(e) = step(&mut r.session, Input::Tick, &*clock) {
            self.published.error = Some(crate::error_text(&e));
            return None;
        }
        self.read_tail(None);
        let r = self.running.as_ref()?;
        let now = r.session.time(&*clock);
        // Utterance times are on the caller's clock; the log's on the session's.
        let at = credited_from.map_or(now, |onset| onset + (now - clock.now()));
        let (_, observation, action) = r.recent_steps.iter().rev().find(|(t, ..)| *t <= at)?;
        let h = r.session.training()?.learner().predict(observation).ok()?;
        h.get(*action).copied()
    }

    fn publish(&mut self) {
        let clock = self.config.clock.clone();
        // Session time (the caller's clock plus the offset a resumed session carries), the
        // clock the log's feedback times are on.
        self.published.now = self
            .running
            .as_ref()
            .map_or_else(|| clock.now(), |r| r.session.time(&*clock));
        self.published.view = self
            .running
            .as_ref()
            .map(|r| SessionView::copy(&r.session.view(&*clock), &mut self.instruments));
        let (lock, cvar) = &*self.board;
        *lock.lock().expect("board lock") = Arc::new(self.published.clone());
        cvar.notify_all();
        if let Some(ctx) = &self.config.repaint {
            ctx.request_repaint();
        }
    }
}

/// Work for the speech thread, in the order the detector reported it.
enum SpeechJob {
    /// An utterance as it stood at a pause: transcribed ahead of its close, and its turn
    /// ended there when the transcript is a finished sentence.
    Speculate(Utterance),
    /// A closed utterance: its value goes to the session.
    Close(Utterance),
}

fn speech_thread(
    models: &ModelsDir,
    transcriber: TranscriberConfig,
    jobs: &Receiver<SpeechJob>,
    results: &Sender<SpeechMsg>,
) {
    let mut pipeline = match SpeechPipeline::installed(models, transcriber) {
        Ok(p) => p,
        Err(e) => {
            let _ = results.send(SpeechMsg::Unavailable(format!(
                "{} ({})",
                crate::error_text(&e),
                tamer_models::INSTALL_HINT
            )));
            // Drain jobs so the worker's count of pending utterances stays right.
            for job in jobs {
                let SpeechJob::Close(utterance) = job else {
                    continue;
                };
                let heard = heard(
                    &utterance,
                    Err("the speech models are not installed".into()),
                );
                let _ = results.send(SpeechMsg::Heard(heard, utterance.into()));
            }
            return;
        }
    };
    let _ = results.send(SpeechMsg::Ready);
    for job in jobs {
        let utterance = match job {
            // A later pause or the close is already waiting: this pause is stale, and the
            // close computes its own value. A failed speculation is retried by the close,
            // which reports the error.
            SpeechJob::Speculate(paused) => {
                if jobs.is_empty()
                    && let Ok(Some(feedback)) = pipeline.speculate(&paused)
                    && feedback.ends_turn()
                    && results.send(SpeechMsg::TurnEnded(paused)).is_err()
                {
                    return;
                }
                continue;
            }
            SpeechJob::Close(utterance) => utterance,
        };
        let result = pipeline
            .feedback(&utterance)
            .map_err(|e| crate::error_text(&e));
        let heard = heard(&utterance, result);
        if results
            .send(SpeechMsg::Heard(heard, utterance.into()))
            .is_err()
        {
            return;
        }
    }
}

/// What the session hears of an utterance, through the study's one mapping.
fn heard(utterance: &Utterance, result: Result<Option<SpokenFeedback>, String>) -> Heard {
    let scored = result
        .as_ref()
        .map(|f| f.as_ref().map(|f| (f.transcript.clone(), f.score)))
        .map_err(Clone::clone);
    Heard {
        event: utterance_event(scored, utterance.onset, utterance.end),
        feedback: result.ok().flatten(),
    }
}
