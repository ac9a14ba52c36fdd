//! The real window: a winit 0.30 [`ApplicationHandler`] that owns the egui context, the
//! egui-winit input state and egui-wgpu's [`Painter`] (surface, device, renderer), and runs
//! [`GuiApp::ui`] once per frame.
//!
//! Frames are paced at about 60 per second while a session runs (egui asks for a repaint
//! every frame then) and drawn on demand otherwise. `--bench-frames` draws as fast as it can
//! and records each frame's time, from taking the input to the GPU having finished it.

use crate::app::{AppConfig, GuiApp};
use crate::recording::Recording;
use crate::scene::SceneTarget;
use crate::screens::replay::ReplayApp;
use crate::settings::MachineSettings;
use crate::worker::{SharedClock, Worker, WorkerConfig};
use anyhow::Context as _;
use egui::ViewportId;
use egui_wgpu::winit::Painter;
use std::fmt;
use std::num::NonZeroU32;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tamer_models::ModelsDir;
use tamer_speech::TranscriberConfig;
use tamer_study::{Build, SystemClock};
use winit::application::ApplicationHandler;
use winit::event::{StartCause, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::window::{Window, WindowId};

/// No usable GPU (or software renderer) was found.
#[derive(Debug, thiserror::Error)]
#[error(
    "no graphics adapter could draw the window ({reason}). Install Mesa's Vulkan drivers \
     (Debian/Ubuntu: `apt-get install mesa-vulkan-drivers libvulkan1 libegl1 libgl1-mesa-dri`; \
     scripts/setup.sh does this), or run on a machine with a GPU driver"
)]
pub struct GpuError {
    /// What wgpu said.
    pub reason: String,
}

/// How to run the window.
pub struct WindowOptions {
    /// The protocols folder for the start screen.
    pub protocol_dir: PathBuf,
    /// The protocol selected first.
    pub protocol: Option<PathBuf>,
    /// Where session logs go.
    pub data_dir: PathBuf,
    /// The models folder.
    pub models: ModelsDir,
    /// The program, for the provenance each session log records.
    pub build: Build,
    /// A WAV clip for the device check's "play test recording" button.
    pub test_recording: Option<PathBuf>,
    /// Open the microphone.
    pub microphone: bool,
    /// The input device to open ([`tamer_audio::InputDevice::id`]), over the one saved in
    /// `settings`; `None`: the saved pick, else the system's default.
    pub microphone_device: Option<String>,
    /// Where the start screen remembers a picked microphone (`None`: not remembered).
    pub settings: Option<PathBuf>,
    /// Load the speech models.
    pub speech: bool,
    /// Start (false) or resume (true) this participant's session at once (demos,
    /// screenshots, benchmarks, and resuming after a crash).
    pub auto_start: Option<(String, bool)>,
    /// Press consent and continue automatically (demos, screenshots, benchmarks).
    pub auto_advance: bool,
    /// Open the experimenter's dashboard at start.
    pub dashboard: bool,
    /// Save a screenshot here when `run_seconds` are up, then close.
    pub screenshot: Option<PathBuf>,
    /// Close after this many seconds (with the screenshot, if one is asked for).
    pub run_seconds: Option<f64>,
    /// Draw this many frames of the training screen as fast as possible, then close and
    /// report their times.
    pub bench_frames: Option<usize>,
    /// Window size in logical points.
    pub size: [f64; 2],
    /// Show a recorded session in the replay viewer instead of the study screens.
    pub replay: Option<ReplayOptions>,
    /// Where every session's markers go (Lab Streaming Layer); `None`: no markers.
    pub markers: Option<std::sync::Arc<dyn tamer_study::MarkerSink>>,
}

/// What the replay viewer opens on.
pub struct ReplayOptions {
    /// The recorded session.
    pub recording: Recording,
    /// Session time to show first (default: the start).
    pub at: Option<f64>,
    /// Start playing at this speed (1, 4 or 16).
    pub play: Option<f64>,
    /// Play the saved utterances at 1x.
    pub sound: bool,
    /// The output device for them ([`tamer_audio::OutputDevice::id`]); `None`: the default.
    pub speaker: Option<String>,
}

/// What the window shows: the study, or a recorded session.
enum Content {
    Study(Box<GuiApp>),
    Replay(Box<ReplayApp>),
}

impl Content {
    fn ui(&mut self, ui: &mut egui::Ui) {
        match self {
            Content::Study(app) => app.ui(ui),
            Content::Replay(app) => app.ui(ui),
        }
    }

    /// Whether the window may close now (a running session asks first).
    fn request_close(&mut self) -> bool {
        match self {
            Content::Study(app) => app.request_close(),
            Content::Replay(_) => true,
        }
    }

    fn close_confirmed(&self) -> bool {
        match self {
            Content::Study(app) => app.close_confirmed(),
            Content::Replay(_) => false,
        }
    }

    /// Whether a scene is showing: the frames the benchmark counts.
    fn shows_scene(&self) -> bool {
        match self {
            Content::Study(app) => app.on_training_screen(),
            Content::Replay(app) => app.scene().is_some(),
        }
    }

    fn orbit_for_benchmark(&mut self) {
        match self {
            Content::Study(app) => app.orbit_for_benchmark(),
            Content::Replay(app) => app.orbit_for_benchmark(),
        }
    }
}

/// Frame times of `--bench-frames`, milliseconds.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchReport {
    /// The adapter that drew them (e.g. "llvmpipe (LLVM 15.0.6, 256 bits)" for lavapipe).
    pub adapter: String,
    /// The surface size in pixels.
    pub size: [u32; 2],
    /// Each frame's time, ms.
    pub frames_ms: Vec<f64>,
}

impl BenchReport {
    /// The `q` quantile (0..1) of the frame times, nearest rank.
    pub fn quantile(&self, q: f64) -> f64 {
        let mut v = self.frames_ms.clone();
        v.sort_by(f64::total_cmp);
        if v.is_empty() {
            return f64::NAN;
        }
        let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
        v[rank - 1]
    }

    /// Mean frame time, ms.
    pub fn mean(&self) -> f64 {
        self.frames_ms.iter().sum::<f64>() / self.frames_ms.len().max(1) as f64
    }
}

impl fmt::Display for BenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let max = self.frames_ms.iter().copied().fold(f64::NAN, f64::max);
        writeln!(
            f,
            "frame times: {} frames of the training screen at {}x{} on {}",
            self.frames_ms.len(),
            self.size[0],
            self.size[1],
            self.adapter
        )?;
        writeln!(f, "  mean   p50    p95    max    (ms)")?;
        writeln!(
            f,
            "  {:<6.2} {:<6.2} {:<6.2} {:<6.2}",
            self.mean(),
            self.quantile(0.5),
            self.quantile(0.95),
            max
        )?;
        let p95 = self.quantile(0.95);
        write!(
            f,
            "  p95 {} the 16.7 ms (60 frames/s) target",
            if p95 <= 16.7 { "meets" } else { "misses" }
        )
    }
}

/// Opens the window and runs until it is closed; returns the benchmark's report when
/// `bench_frames` was given.
pub fn run_window(options: WindowOptions) -> anyhow::Result<Option<BenchReport>> {
    let event_loop = EventLoop::new().context(
        "cannot connect to a display: run from a desktop session, or under `xvfb-run` on a \
         machine without one",
    )?;
    let mut runner = Runner {
        options,
        gfx: None,
        error: None,
        bench: Vec::new(),
        bench_warmup: 0,
        bench_size: [0, 0],
        opened: Instant::now(),
        last_frame: Instant::now(),
        shot_taken: false,
        shot_result: Arc::new(std::sync::Mutex::new(None)),
    };
    event_loop.run_app(&mut runner)?;
    if let Some(e) = runner.error {
        return Err(e);
    }
    if let Some(result) = runner.shot_result.lock().expect("screenshot lock").take() {
        result?;
    }
    Ok(runner.options.bench_frames.map(|_| BenchReport {
        adapter: runner
            .gfx
            .as_ref()
            .map(|g| g.adapter.clone())
            .unwrap_or_default(),
        size: runner.bench_size,
        frames_ms: runner.bench,
    }))
}

struct Gfx {
    window: Arc<Window>,
    painter: Painter,
    egui: egui_winit::State,
    app: Content,
    adapter: String,
}

struct Runner {
    options: WindowOptions,
    gfx: Option<Gfx>,
    error: Option<anyhow::Error>,
    bench: Vec<f64>,
    bench_warmup: usize,
    bench_size: [u32; 2],
    opened: Instant,
    last_frame: Instant,
    shot_taken: bool,
    shot_result: Arc<std::sync::Mutex<Option<anyhow::Result<()>>>>,
}

/// Frames drawn before the benchmark starts counting (pipeline creation, first uploads).
const BENCH_WARMUP: usize = 30;

/// The pace of a running session: about 60 frames per second.
const FRAME_INTERVAL: Duration = Duration::from_micros(16_667);

impl Runner {
    fn init(&mut self, event_loop: &ActiveEventLoop) -> anyhow::Result<Gfx> {
        let o = &self.options;
        let attributes = Window::default_attributes()
            .with_title("tamer-lab")
            .with_inner_size(winit::dpi::LogicalSize::new(o.size[0], o.size[1]))
            .with_resizable(true);
        let window = Arc::new(event_loop.create_window(attributes)?);
        let ctx = egui::Context::default();
        // Panels are left unfilled and each frame is cleared to their colour instead (see
        // `clear_color`): under a software rasteriser every pixel egui fills costs, and the
        // training screen's HUD panel fill alone took 16 ms of a 40 ms frame at 1280x720.
        ctx.all_styles_mut(|style| style.visuals.panel_fill = egui::Color32::TRANSPARENT);
        let bench = o.bench_frames.is_some();
        let config = egui_wgpu::WgpuConfiguration {
            surface: egui_wgpu::SurfaceConfig {
                present_mode: if bench {
                    wgpu::PresentMode::AutoNoVsync
                } else {
                    wgpu::PresentMode::AutoVsync
                },
                desired_maximum_frame_latency: Some(1),
            },
            wgpu_setup: egui_wgpu::WgpuSetup::from_display_handle(
                event_loop.owned_display_handle(),
            ),
            ..Default::default()
        };
        let mut painter = pollster::block_on(Painter::new(
            ctx.clone(),
            config,
            false,
            egui_wgpu::RendererOptions::default(),
        ));
        pollster::block_on(painter.set_window(ViewportId::ROOT, Some(window.clone()))).map_err(
            |e| GpuError {
                reason: e.to_string(),
            },
        )?;
        let render_state = painter.render_state().ok_or_else(|| GpuError {
            reason: "the renderer did not start".into(),
        })?;
        let info = render_state.adapter.get_info();
        let adapter = format!("{} ({:?})", info.name, info.backend);
        let mut target = SceneTarget::egui_default(render_state.target_format);
        let software = info.device_type == wgpu::DeviceType::Cpu;
        // A software rasteriser keeps the cores busy while it draws, and whisper.cpp's second
        // thread then only waits for them.
        let transcriber = if software {
            TranscriberConfig::default()
        } else {
            TranscriberConfig::for_spare_cores()
        };
        if software {
            // A software rasteriser (lavapipe) pays for every sample and every pixel: no
            // MSAA there, and the scene at half resolution.
            target.scene_samples = 1;
            target.scene_divisor = 2;
        }
        let egui_state = egui_winit::State::new(
            ctx.clone(),
            ViewportId::ROOT,
            event_loop,
            Some(window.scale_factor() as f32),
            None,
            painter.max_texture_side(),
        );
        let app = match self.options.replay.take() {
            Some(replay) => {
                let mut app = ReplayApp::new(replay.recording, target);
                if replay.sound {
                    app = app.with_sound(replay.speaker.as_deref());
                }
                app.dashboard_open = self.options.dashboard;
                if let Some(t) = replay.at {
                    app.seek(t);
                }
                if let Some(speed) = replay.play {
                    app.play(speed);
                }
                Content::Replay(Box::new(app))
            }
            None => Content::Study(Box::new(self.study_app(&ctx, target, transcriber))),
        };
        Ok(Gfx {
            window,
            painter,
            egui: egui_state,
            app,
            adapter,
        })
    }

    fn study_app(
        &self,
        ctx: &egui::Context,
        target: SceneTarget,
        transcriber: TranscriberConfig,
    ) -> GuiApp {
        let o = &self.options;
        // The saved settings, read once: the worker opens their microphone, and the start
        // screen says if they could not be read.
        let (saved, settings_error) = match o.settings.as_deref().map(MachineSettings::load) {
            Some(Ok(saved)) => (saved, None),
            Some(Err(e)) => (MachineSettings::default(), Some(e)),
            None => (MachineSettings::default(), None),
        };
        let clock: SharedClock = Arc::new(SystemClock::new());
        let worker = Worker::spawn(WorkerConfig {
            clock,
            models: o.models.clone(),
            build: o.build.clone(),
            microphone: o.microphone,
            microphone_device: o.microphone_device.clone().or(saved.microphone),
            speech: o.speech,
            transcriber,
            repaint: Some(ctx.clone()),
            markers: o.markers.clone(),
        });
        let mut app = GuiApp::new(
            AppConfig {
                protocol_dir: o.protocol_dir.clone(),
                protocol: o.protocol.clone(),
                data_dir: o.data_dir.clone(),
                models: o.models.clone(),
                test_recording: o.test_recording.clone(),
                settings: o.settings.clone(),
                settings_error,
                target,
            },
            worker,
        );
        app.auto_advance = o.auto_advance;
        app.set_dashboard_open(o.dashboard);
        if let Some((participant, resume)) = &o.auto_start {
            app.start_now(participant, *resume);
        }
        app
    }

    fn frame(&mut self, event_loop: &ActiveEventLoop) {
        let Some(g) = &mut self.gfx else { return };
        let started = Instant::now();
        self.last_frame = started;
        let raw = g.egui.take_egui_input(&g.window);
        let ctx = g.egui.egui_ctx().clone();
        let app = &mut g.app;
        let bench = self.options.bench_frames.is_some();
        if bench {
            app.orbit_for_benchmark();
        }
        let mut full = ctx.run_ui(raw, |ui| app.ui(ui));
        if g.app.close_confirmed() {
            event_loop.exit();
        }
        g.egui
            .handle_platform_output(&g.window, std::mem::take(&mut full.platform_output));
        let primitives = ctx.tessellate(std::mem::take(&mut full.shapes), full.pixels_per_point);
        let elapsed = self.opened.elapsed().as_secs_f64();
        let due = self.options.run_seconds.is_some_and(|s| elapsed >= s);
        let mut captures = Vec::new();
        if due && !self.shot_taken {
            self.shot_taken = true;
            if let Some(path) = self.options.screenshot.clone() {
                let result = self.shot_result.clone();
                captures.push(egui::ScreenshotCallback::new(move |image| {
                    *result.lock().expect("screenshot lock") = Some(save_png(&image, &path));
                }));
            }
        }
        let size = g.window.inner_size();
        let srgb_target = g
            .painter
            .render_state()
            .is_some_and(|rs| rs.target_format.is_srgb());
        g.painter.paint_and_update_textures(
            ViewportId::ROOT,
            full.pixels_per_point,
            clear_color(ctx.theme(), srgb_target),
            &primitives,
            &mut full.textures_delta,
            captures,
            &g.window,
        );
        let in_training = g.app.shows_scene();
        if bench {
            if let Some(rs) = g.painter.render_state() {
                let _ = rs.device.poll(wgpu::PollType::wait_indefinitely());
            }
            if in_training {
                if self.bench_warmup < BENCH_WARMUP {
                    self.bench_warmup += 1;
                } else {
                    self.bench.push(started.elapsed().as_secs_f64() * 1e3);
                    self.bench_size = [size.width, size.height];
                }
            }
            if self.bench.len() >= self.options.bench_frames.unwrap_or(0) {
                event_loop.exit();
            }
            g.window.request_redraw();
            return;
        }
        if self.shot_taken
            && (self.options.screenshot.is_none()
                || self.shot_result.lock().expect("screenshot lock").is_some())
        {
            event_loop.exit();
            return;
        }
        let delay = full
            .viewport_output
            .get(&ViewportId::ROOT)
            .map_or(Duration::from_secs(1), |v| v.repaint_delay);
        if self.shot_taken || delay.is_zero() {
            event_loop.set_control_flow(ControlFlow::WaitUntil(started + FRAME_INTERVAL));
        } else {
            // Idle screens still refresh 20 times a second for the microphone meter.
            let wait = delay.min(Duration::from_millis(50));
            event_loop.set_control_flow(ControlFlow::WaitUntil(Instant::now() + wait));
        }
    }
}

impl ApplicationHandler for Runner {
    fn new_events(&mut self, _event_loop: &ActiveEventLoop, cause: StartCause) {
        if let (StartCause::ResumeTimeReached { .. }, Some(g)) = (cause, &self.gfx) {
            g.window.request_redraw();
        }
    }

    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.gfx.is_some() {
            return;
        }
        match self.init(event_loop) {
            Ok(gfx) => {
                gfx.window.request_redraw();
                self.opened = Instant::now();
                self.gfx = Some(gfx);
            }
            Err(e) => {
                self.error = Some(e);
                event_loop.exit();
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(g) = &mut self.gfx else { return };
        let response = g.egui.on_window_event(&g.window, &event);
        match event {
            WindowEvent::CloseRequested => {
                if g.app.request_close() {
                    event_loop.exit();
                } else {
                    g.window.request_redraw();
                }
            }
            WindowEvent::Resized(size) => {
                if let (Some(w), Some(h)) =
                    (NonZeroU32::new(size.width), NonZeroU32::new(size.height))
                {
                    g.painter.on_window_resized(ViewportId::ROOT, w, h);
                }
                g.window.request_redraw();
            }
            WindowEvent::RedrawRequested => self.frame(event_loop),
            _ => {
                if response.repaint {
                    g.window.request_redraw();
                }
            }
        }
    }

    fn exiting(&mut self, _event_loop: &ActiveEventLoop) {
        if let Some(g) = &mut self.gfx {
            g.painter.destroy();
        }
    }
}

/// Writes an egui screenshot as PNG.
fn save_png(image: &egui::ColorImage, path: &Path) -> anyhow::Result<()> {
    let [w, h] = image.size;
    let bytes: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_array()).collect();
    let buffer = image::RgbaImage::from_raw(w as u32, h as u32, bytes)
        .context("screenshot buffer has the wrong size")?;
    if let Some(dir) = path.parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    buffer
        .save(path)
        .with_context(|| format!("writing the screenshot {}", path.display()))
}

/// The colour every frame starts from: the theme's panel colour, since panels are drawn
/// without a fill of their own. An sRGB target takes the clear colour in linear light.
fn clear_color(theme: egui::Theme, srgb_target: bool) -> [f32; 4] {
    let panel = match theme {
        egui::Theme::Dark => egui::Visuals::dark().panel_fill,
        egui::Theme::Light => egui::Visuals::light().panel_fill,
    };
    if srgb_target {
        egui::Rgba::from(panel).to_array()
    } else {
        panel.to_normalized_gamma_f32()
    }
}

/// Writes a copy of the protocol at `protocol` for benchmarks and screenshots: no
/// questionnaires and no practice, so auto-advance reaches the first condition's training
/// screen at once. The questionnaire folder is made absolute so the copy loads from `dir`.
pub fn training_only_protocol(protocol: &Path, dir: &Path) -> anyhow::Result<PathBuf> {
    let text = std::fs::read_to_string(protocol)
        .with_context(|| format!("reading {}", protocol.display()))?;
    let mut value: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", protocol.display()))?;
    let base = std::fs::canonicalize(protocol.parent().unwrap_or(Path::new(".")))
        .with_context(|| format!("resolving the folder of {}", protocol.display()))?;
    let q = &mut value["questionnaires"];
    let qdir = q["dir"].as_str().unwrap_or("questionnaires").to_owned();
    q["dir"] = serde_json::Value::String(base.join(qdir).display().to_string());
    for list in ["pre", "post_condition", "post_study"] {
        q[list] = serde_json::json!([]);
    }
    value["practice"]["iterations"] = serde_json::json!(0);
    let name = protocol.file_name().unwrap_or_default();
    let out = dir.join(name);
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    std::fs::write(&out, serde_json::to_string_pretty(&value)?)
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(out)
}
