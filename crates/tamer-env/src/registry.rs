use crate::{EnvError, Environment, MountainCar, MountainCarConfig, ReachArm, ReachConfig};

/// The environments tamer-lab ships, by their CLI and protocol names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EnvKind {
    MountainCar,
    Reach,
}

impl EnvKind {
    /// Every environment, in the order `env list` shows them.
    pub const ALL: [EnvKind; 2] = [EnvKind::MountainCar, EnvKind::Reach];

    /// The name used on the command line and in protocol files.
    pub fn id(self) -> &'static str {
        match self {
            EnvKind::MountainCar => "mountain-car",
            EnvKind::Reach => "reach",
        }
    }

    /// One line on what the task is.
    pub fn summary(self) -> &'static str {
        match self {
            EnvKind::MountainCar => {
                "Gymnasium MountainCar-v0: rock an underpowered car up to the flag"
            }
            EnvKind::Reach => "Fetch-Reach analogue: move a 4-joint arm's gripper to a goal",
        }
    }
}

impl std::str::FromStr for EnvKind {
    type Err = EnvError;
    fn from_str(name: &str) -> Result<Self, EnvError> {
        EnvKind::ALL
            .into_iter()
            .find(|k| k.id() == name)
            .ok_or_else(|| EnvError::UnknownEnvironment {
                name: name.to_string(),
                allowed: EnvKind::ALL.map(EnvKind::id).join(", "),
            })
    }
}

impl std::fmt::Display for EnvKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

/// Builds an environment with its default configuration.
pub fn make_env(kind: EnvKind) -> Box<dyn Environment> {
    match kind {
        EnvKind::MountainCar => Box::new(MountainCar::default()),
        EnvKind::Reach => Box::new(ReachArm::default()),
    }
}

/// The environment and its parameters; `params` is the environment's own config
/// (every field optional, defaults are Gymnasium's / FetchReach's).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "env", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Domain {
    /// Gymnasium MountainCar-v0.
    MountainCar {
        /// The environment's parameters (episode length: `max_episode_steps`).
        #[serde(default)]
        params: MountainCarConfig,
    },
    /// The Fetch-Reach analogue.
    Reach {
        /// The environment's parameters (episode length: `max_episode_steps`).
        #[serde(default)]
        params: ReachConfig,
    },
}

impl Domain {
    /// `kind` with its default parameters.
    pub fn default_for(kind: EnvKind) -> Self {
        match kind {
            EnvKind::MountainCar => Domain::MountainCar {
                params: MountainCarConfig::default(),
            },
            EnvKind::Reach => Domain::Reach {
                params: ReachConfig::default(),
            },
        }
    }

    /// Which environment this is.
    pub fn kind(&self) -> EnvKind {
        match self {
            Domain::MountainCar { .. } => EnvKind::MountainCar,
            Domain::Reach { .. } => EnvKind::Reach,
        }
    }

    /// Builds the environment with the protocol's parameters.
    pub fn make(&self) -> Result<Box<dyn Environment>, EnvError> {
        Ok(match self {
            Domain::MountainCar { params } => Box::new(MountainCar::new(params.clone())?),
            Domain::Reach { params } => Box::new(ReachArm::new(params.clone())?),
        })
    }
}
