//! The Slurm sweep scripts (`scripts/slurm/`) end to end, on a real one-node cluster that
//! `scripts/slurm/local-cluster.sh` starts on this machine: `sweep.sh --wait` runs a 6-seed
//! `simulate` as an array of 3 shards and a merge job, and the merged result is what the
//! same `simulate` prints when run here unsharded.
//!
//! Needs root and the Debian packages slurmctld, slurmd, slurm-client and munge, which
//! `scripts/setup.sh` installs; without them the test fails and says so.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A tiny MountainCar run: 2 training and 5 evaluation episodes per seed, no practice.
const SIMULATE: &[&str] = &[
    "--env",
    "mountain-car",
    "--condition",
    "deep-tamer",
    "--modality",
    "keys",
    "--seeds",
    "6",
    "--train-episodes",
    "2",
    "--eval-episodes",
    "5",
    "--curve-episodes",
    "0",
    "--practice-episodes",
    "0",
    "--json",
];

/// How long the sweep may take before it is killed (it takes well under a minute).
const SWEEP_TIMEOUT_SECONDS: u32 = 600;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// The Slurm and munge programs the cluster needs that are on neither PATH nor /usr/sbin.
fn missing_slurm_programs() -> Vec<&'static str> {
    let mut dirs: Vec<PathBuf> = std::env::var_os("PATH")
        .map(|path| std::env::split_paths(&path).collect())
        .unwrap_or_default();
    dirs.extend(["/usr/sbin", "/sbin", "/usr/bin"].map(PathBuf::from));
    [
        "munged",
        "mungekey",
        "slurmctld",
        "slurmd",
        "sbatch",
        "sinfo",
    ]
    .into_iter()
    .filter(|program| !dirs.iter().any(|dir| dir.join(program).is_file()))
    .collect()
}

/// A running local cluster; dropping it stops the daemons, however the test ends.
struct Cluster {
    dir: PathBuf,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let cluster = Cluster {
            dir: dir.to_path_buf(),
        };
        let out = cluster.script("start");
        assert!(
            out.status.success(),
            "scripts/slurm/local-cluster.sh start {} failed:\n{}",
            dir.display(),
            text(&out.stderr)
        );
        cluster
    }

    fn script(&self, action: &str) -> Output {
        Command::new(repo().join("scripts/slurm/local-cluster.sh"))
            .arg(action)
            .arg(&self.dir)
            .output()
            .expect("scripts/slurm/local-cluster.sh runs")
    }

    fn conf(&self) -> PathBuf {
        self.dir.join("etc/slurm.conf")
    }

    /// The last lines of the daemons' logs, for a failure message.
    fn logs(&self) -> String {
        ["log/slurmctld.log", "log/slurmd.log"]
            .iter()
            .map(|log| {
                let body = std::fs::read_to_string(self.dir.join(log)).unwrap_or_default();
                let lines: Vec<&str> = body.lines().collect();
                let tail = lines[lines.len().saturating_sub(30)..].join("\n");
                format!("==== {log}\n{tail}\n")
            })
            .collect()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let out = self.script("stop");
        if !out.status.success() {
            eprintln!("stopping the local cluster failed:\n{}", text(&out.stderr));
        }
    }
}

#[test]
fn a_sweep_of_three_slurm_array_shards_merges_to_what_the_unsharded_simulate_prints() {
    let missing = missing_slurm_programs();
    assert!(
        missing.is_empty(),
        "Slurm is not installed (missing {}): run scripts/setup.sh, which installs the \
         Debian packages slurmctld slurmd slurm-client munge",
        missing.join(", ")
    );
    let tamer_lab = env!("CARGO_BIN_EXE_tamer-lab");
    let tmp = tempfile::tempdir().unwrap();
    // sweep.sh names the result by its path with symbolic links resolved.
    let tmp_path = tmp.path().canonicalize().unwrap();
    let sweep_dir = tmp_path.join("sweep");

    let cluster = Cluster::start(&tmp_path.join("cluster"));
    let started = std::time::Instant::now();
    let sweep = Command::new("timeout")
        .arg(SWEEP_TIMEOUT_SECONDS.to_string())
        .arg(repo().join("scripts/slurm/sweep.sh"))
        .args(["--shards", "3", "--wait", "--out"])
        .arg(&sweep_dir)
        .arg("--")
        .args(SIMULATE)
        .env("SLURM_CONF", cluster.conf())
        .env("TAMER_LAB", tamer_lab)
        .output()
        .expect("timeout and scripts/slurm/sweep.sh run");
    let sweep_seconds = started.elapsed().as_secs_f64();
    assert!(
        sweep.status.success(),
        "sweep.sh failed ({}, after {sweep_seconds:.0} s):\n{}{}\n{}",
        sweep.status,
        text(&sweep.stdout),
        text(&sweep.stderr),
        cluster.logs()
    );
    eprintln!("the sweep took {sweep_seconds:.1} s on the local cluster");
    let merged_path = sweep_dir.join("merged.json");
    assert!(
        text(&sweep.stdout).contains(&merged_path.display().to_string()),
        "sweep.sh does not say where the result is:\n{}",
        text(&sweep.stdout)
    );
    let merged = std::fs::read_to_string(&merged_path).expect("the merge job wrote merged.json");

    // Seeds 0-5, each simulated by exactly one of the 3 array tasks, 2 seeds each.
    let mut seed_files: Vec<String> = std::fs::read_dir(&sweep_dir)
        .unwrap()
        .map(|entry| entry.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| name.starts_with("seed-"))
        .collect();
    seed_files.sort();
    assert_eq!(
        seed_files,
        (0..6).map(|s| format!("seed-{s}.json")).collect::<Vec<_>>()
    );
    for shard in 0..3 {
        assert!(
            sweep_dir.join(format!("logs/shard-{shard}.out")).is_file(),
            "no log of array task {shard}"
        );
    }
    assert!(!sweep_dir.join("logs/shard-3.out").exists());

    let local = Command::new(tamer_lab)
        .arg("simulate")
        .args(SIMULATE)
        .output()
        .expect("tamer-lab runs");
    assert!(
        local.status.success(),
        "simulate failed: {}",
        text(&local.stderr)
    );
    let local = text(&local.stdout);

    let summary: serde_json::Value = serde_json::from_str(&merged).expect("merged.json is JSON");
    let seeds: Vec<u64> = summary["per_seed"]
        .as_array()
        .expect("per_seed")
        .iter()
        .map(|seed| seed["seed"].as_u64().unwrap())
        .collect();
    assert_eq!(seeds, [0, 1, 2, 3, 4, 5]);
    assert_eq!(
        merged, local,
        "the merged sweep differs from the unsharded run"
    );
}
