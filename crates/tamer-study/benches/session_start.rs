//! What a session costs before its first screen: the one-writer lock and the new log
//! (`Session::start_recorded` with its provenance, the manifest read for the models'
//! hashes), and the check of the installed weights against the manifest that loading the
//! speech models does first (cached by size and modification time after the first hash).
//! Issue 22's target for the three together: under 50 ms.
use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use std::path::Path;
use tamer_models::ModelsDir;
use tamer_study::{Build, Protocol, Provenance, Session, VirtualClock};

fn bench(c: &mut Criterion) {
    let protocols = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../study_protocols");
    let protocol = Protocol::load(protocols.join("mountain_car.json")).unwrap();
    let models = ModelsDir::resolve(None);
    c.bench_function("session start: lock, log, provenance", |b| {
        b.iter_batched(
            || tempfile::tempdir().unwrap(),
            |dir| {
                let provenance =
                    Provenance::collect(Build::library(), &protocol, Some(&models), None);
                let clock = VirtualClock::default();
                let session = Session::start_recorded(
                    protocol.clone(),
                    dir.path(),
                    "P01",
                    &clock,
                    provenance,
                    None,
                )
                .unwrap();
                drop(session);
                dir
            },
            BatchSize::PerIteration,
        );
    });
    let manifest = tamer_models::manifest::Manifest::read(&models);
    let Ok(manifest) = manifest else {
        eprintln!(
            "no models in {}: the weights check is not measured ({})",
            models.root().display(),
            tamer_models::INSTALL_HINT
        );
        return;
    };
    let files: Vec<_> = manifest
        .files
        .keys()
        .map(|f| models.root().join(f))
        .collect();
    c.bench_function("weights check against the manifest (cached)", |b| {
        b.iter(|| {
            for file in &files {
                tamer_models::manifest::check_file(&models, file).unwrap();
            }
        });
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
