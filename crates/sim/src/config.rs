//! One simulator instance's configuration: every constant of docs/simulator.md#state-and-constants, #adversarial-attacks-health-rewards, #flocking-reward
//! as a named field, and the parse from environment + task feature vectors (docs/simulator.md#state-and-constants).

use std::fmt;

/// What went wrong when building a simulator: the message names the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A family the simulator cannot run (docs/service.md#refine-jobs-and-workers: a job for another family fails).
    #[error("unknown task family `{0}`: the simulator runs `flocking` and `adversarial`")]
    UnknownFamily(String),
    /// A feature vector of the wrong length.
    #[error("{field}: expected {expected} numbers ({names}), got {got}")]
    WrongLength {
        field: &'static str,
        expected: usize,
        names: &'static str,
        got: usize,
    },
    /// A value that is NaN, infinite or out of its range.
    #[error("{field}: {message}")]
    Invalid {
        field: &'static str,
        message: String,
    },
}

fn invalid(field: &'static str, message: impl Into<String>) -> SimError {
    SimError::Invalid {
        field,
        message: message.into(),
    }
}

/// Arena boundary (env feature `boundary`: 0 = periodic, 1 = fixed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Boundary {
    /// Torus of side L: minimum-image deltas, positions wrap (docs/simulator.md#one-step).
    Periodic,
    /// Spring walls at ±L/2 (docs/simulator.md#one-step step 3).
    Fixed,
}

impl Boundary {
    /// Parses the env feature value (0 or 1; values within 1e-6 of those are accepted).
    pub fn from_feature(value: f64) -> Result<Self, SimError> {
        if !value.is_finite() {
            return Err(invalid(
                "env.boundary",
                format!("must be 0 (periodic) or 1 (fixed), got {value}"),
            ));
        }
        if value.abs() < 1e-6 {
            Ok(Boundary::Periodic)
        } else if (value - 1.0).abs() < 1e-6 {
            Ok(Boundary::Fixed)
        } else {
            Err(invalid(
                "env.boundary",
                format!("must be 0 (periodic) or 1 (fixed), got {value}"),
            ))
        }
    }

    /// Parses `periodic` / `fixed` (or `0` / `1`).
    pub fn parse(text: &str) -> Result<Self, SimError> {
        match text.trim().to_ascii_lowercase().as_str() {
            "periodic" => Ok(Boundary::Periodic),
            "fixed" => Ok(Boundary::Fixed),
            other => match other.parse::<f64>() {
                Ok(v) => Boundary::from_feature(v),
                Err(_) => Err(invalid(
                    "env.boundary",
                    format!("expected `periodic`, `fixed`, 0 or 1, got `{text}`"),
                )),
            },
        }
    }

    /// The feature value: 0 periodic, 1 fixed.
    pub fn feature(self) -> f64 {
        match self {
            Boundary::Periodic => 0.0,
            Boundary::Fixed => 1.0,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Boundary::Periodic => "periodic",
            Boundary::Fixed => "fixed",
        }
    }
}

impl fmt::Display for Boundary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The task families the simulator can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Family {
    Flocking,
    Adversarial,
}

impl Family {
    /// Parses a family name; anything else is [`SimError::UnknownFamily`].
    pub fn parse(name: &str) -> Result<Self, SimError> {
        match name.trim() {
            "flocking" => Ok(Family::Flocking),
            "adversarial" => Ok(Family::Adversarial),
            other => Err(SimError::UnknownFamily(other.to_string())),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Family::Flocking => "flocking",
            Family::Adversarial => "adversarial",
        }
    }

    /// The task feature names in paper vector order (docs/model.md#feature-schema).
    pub fn feature_names(self) -> &'static [&'static str] {
        match self {
            Family::Flocking => &["v_max", "v_min", "d_ref", "r_perc"],
            Family::Adversarial => &["v_max", "v_min", "delta_h", "n_o", "r_atta"],
        }
    }
}

impl fmt::Display for Family {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How the velocity limit v_max is applied (docs/simulator.md#one-step step 7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VelocityClip {
    /// Each component clipped to [−v_max, v_max] (ref; ‖v‖ can reach √2·v_max). Default.
    Component,
    /// ‖v‖ scaled down to v_max (paper).
    Norm,
}

/// Flocking task parameters and constants (docs/simulator.md#flocking-leaders, #flocking-reward).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FlockingParams {
    /// Reference neighbour distance d_ref, m (task feature; paper 0.4–0.7, ref 0.6).
    pub d_ref: f64,
    /// Number of leaders, the first rows (docs/simulator.md#flocking-leaders Default 1; 0 = the ref training config).
    pub n_leaders: usize,
    /// Leader speed, m/s (ref `leader_v` 0.3).
    pub leader_speed: f64,
    /// Fixed arena: leader waypoints; `None` = the demo path of docs/scenario.md scaled into the arena.
    pub leader_path: Option<Vec<[f64; 2]>>,
    /// Fixed arena: the leader path is a closed loop (Default) or stops at its last point (ref).
    pub leader_path_closed: bool,
    /// Repulsion gain k_repl (paper = ref 15).
    pub k_repl: f64,
    /// Attraction gain k_attr (ref 6; paper 1–2.5).
    pub k_attr: f64,
    /// Alignment gain k_alig (paper = ref 2).
    pub k_alig: f64,
    /// Reward dead-band around d_ref, m (ref 0.05; 0 = the paper's form).
    pub dead_band: f64,
}

impl FlockingParams {
    pub fn new(d_ref: f64) -> Self {
        Self {
            d_ref,
            n_leaders: 1,
            leader_speed: 0.3,
            leader_path: None,
            leader_path_closed: true,
            k_repl: 15.0,
            k_attr: 6.0,
            k_alig: 2.0,
            dead_band: 0.05,
        }
    }
}

/// Which rule the scripted red team follows (docs/simulator.md#the-scripted-red-team, `red.model`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RedModel {
    /// The paper's rule for homogeneous robots: aim at the nearest green agent itself, and clip
    /// the force per axis to green's actuator limit (±1 before the action gain). Default.
    Paper,
    /// The reference code's rule: aim 0.2 m behind the nearest green agent, force not clipped.
    Reference,
}

impl RedModel {
    /// Parses `paper` / `reference`.
    pub fn parse(text: &str) -> Result<Self, SimError> {
        match text.trim().to_ascii_lowercase().as_str() {
            "paper" => Ok(RedModel::Paper),
            "reference" | "ref" => Ok(RedModel::Reference),
            other => Err(invalid(
                "red.model",
                format!("expected `paper` or `reference`, got `{other}`"),
            )),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            RedModel::Paper => "paper",
            RedModel::Reference => "reference",
        }
    }

    /// Distance of the target point behind the nearest green agent, m.
    pub fn offset(self) -> f64 {
        match self {
            RedModel::Paper => 0.0,
            RedModel::Reference => 0.2,
        }
    }

    /// Per-component force clip (before the action gain); `None` = unclipped.
    pub fn clip(self) -> Option<f64> {
        match self {
            RedModel::Paper => Some(1.0),
            RedModel::Reference => None,
        }
    }
}

impl fmt::Display for RedModel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The red team's scripted policy f = k_p (p_c − p) + k_v (v_c − v) (docs/simulator.md#the-scripted-red-team); the target point
/// and the force clip follow [`RedPolicy::model`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RedPolicy {
    /// `paper` (Default) or `reference` (docs/simulator.md#the-scripted-red-team).
    pub model: RedModel,
    /// Position gain k_p (paper 1).
    pub k_p: f64,
    /// Velocity gain k_v (paper 2).
    pub k_v: f64,
    /// Scale of red's force after the clip (1 = the model as stated; < 1 = a weaker red, used
    /// by training curricula, never by evaluation).
    pub strength: f64,
}

impl RedPolicy {
    /// The rule of `model` with the paper's gains.
    pub fn new(model: RedModel) -> Self {
        Self {
            model,
            k_p: 1.0,
            k_v: 2.0,
            strength: 1.0,
        }
    }

    /// The target point's distance behind the nearest green agent, m.
    pub fn offset(&self) -> f64 {
        self.model.offset()
    }

    /// The per-component force clip, if any.
    pub fn clip(&self) -> Option<f64> {
        self.model.clip()
    }

    /// The force of the rule on an agent at (p, v) chasing a green agent at (p_k, v_k), with
    /// `to_target(point)` the (min-image) vector from p to `point` — before the action gain.
    pub fn force(&self, to_target: Vec2Delta, v: [f64; 2], v_k: [f64; 2]) -> [f64; 2] {
        let speed = (v_k[0] * v_k[0] + v_k[1] * v_k[1]).sqrt();
        let back = self.offset() / (speed + 1e-6);
        let mut f = [0.0; 2];
        for c in 0..2 {
            f[c] = self.k_p * (to_target[c] - back * v_k[c]) + self.k_v * (v_k[c] - v[c]);
            if let Some(clip) = self.clip() {
                f[c] = f[c].clamp(-clip, clip);
            }
            f[c] *= self.strength;
        }
        f
    }
}

/// The vector from an agent to the green agent it chases (min-image in a periodic arena).
pub type Vec2Delta = [f64; 2];

impl Default for RedPolicy {
    fn default() -> Self {
        Self::new(RedModel::Paper)
    }
}

/// Adversarial task parameters and constants (docs/simulator.md#adversarial-attacks-health-rewards).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdversarialParams {
    /// Red agents (the green count is [`SimConfig::n_agents`]); paper 50 v 50.
    pub n_red: usize,
    /// Damage per attacker per step Δh (task feature; paper = ref 1).
    pub delta_h: f64,
    /// Maximum simultaneous attackers n_o (task feature; paper 3, ref 2).
    pub n_o: usize,
    /// Attack radius r_atta, m (task feature; paper 0.3, ref 0.4).
    pub r_atta: f64,
    /// Maximum health hp_max (paper = ref 80).
    pub hp_max: f64,
    /// Attack cone factor k_I = k_II (paper = ref 0.4).
    pub k_ang: f64,
    /// Kill / death reward k_surv (paper = ref 5).
    pub k_surv: f64,
    /// Reward per credited attack k_situ (paper = ref 1).
    pub k_situ: f64,
    /// Regeneration per step without attackers, as a fraction of Δh (paper 0.1·Δh).
    pub regen_fraction: f64,
    /// Red's scripted policy.
    pub red: RedPolicy,
    /// Damage-taken reward: −k_damage per health point an agent loses to attacks in a step
    /// (the reference's "being tailed" term, coefficient 0 there). Default 0.
    pub k_damage: f64,
    /// Team reward sharing s ∈ [0, 1]: each agent's reward becomes (1 − s)·own + s·(mean over
    /// its team's agents alive at the step's start). Default 0 (individual, as the reference).
    pub reward_sharing: f64,
    /// Observe health: append own health and the observed enemies' health (each / hp_max, 0 for
    /// an empty slot) to the observation, 4·(1 + n_h) + 1 + n_h/2 = 32 values for n_h = 6.
    /// Default off: the 28-value layout of docs/simulator.md#observation-and-action.
    pub observe_health: bool,
}

impl AdversarialParams {
    pub fn new(delta_h: f64, n_o: usize, r_atta: f64) -> Self {
        Self {
            n_red: 50,
            delta_h,
            n_o,
            r_atta,
            hp_max: 80.0,
            k_ang: 0.4,
            k_surv: 5.0,
            k_situ: 1.0,
            regen_fraction: 0.1,
            red: RedPolicy::default(),
            k_damage: 0.0,
            reward_sharing: 0.0,
            observe_health: false,
        }
    }
}

/// The scenario and its family-specific parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "family", rename_all = "lowercase")]
pub enum Task {
    Flocking(FlockingParams),
    Adversarial(AdversarialParams),
}

/// Everything one simulator instance needs. Defaults follow docs/simulator.md;
/// every field is public and may be overridden before [`crate::Env::new`] (which validates).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimConfig {
    /// Arena boundary (env feature 1).
    pub boundary: Boundary,
    /// Arena side L, m (env feature 2); the arena is [−L/2, L/2]².
    pub length: f64,
    /// Time step, s (ref 0.1; one physics frame per env step).
    pub dt: f64,
    /// Agent mass, kg (paper = ref 1).
    pub mass: f64,
    /// Agent disc radius r_a, m (ref 0.035 flocking, 0.04 adversarial).
    pub radius: f64,
    /// Agents: flocking N, or the green team in adversarial (paper 50).
    pub n_agents: usize,
    /// Velocity limit, m/s (task feature).
    pub v_max: f64,
    /// Minimum speed, m/s (task feature; 0 = no-op).
    pub v_min: f64,
    /// How v_max is applied (Default per component, as the ref).
    pub velocity_clip: VelocityClip,
    /// Action → force gain, N (ref `sensitivity` 1).
    pub force_gain: f64,
    /// Agent–agent contact stiffness k_ball, N/m (ref 30).
    pub k_ball: f64,
    /// Wall stiffness k_wall, N/m (ref 100).
    pub k_wall: f64,
    /// Wall damping c_wall, N·s/m (ref 5).
    pub c_wall: f64,
    /// Perception radius r_perc, m (flocking task feature; adversarial default 3, paper).
    pub r_perc: f64,
    /// Topological limit n_h (paper 6; adversarial n_h/2 teammates + n_h/2 enemies).
    pub n_h: usize,
    /// Episode length in steps (paper 200).
    pub episode_len: u32,
    /// Reproduce the reference's quirks where they are cheap (docs/simulator.md#adversarial-attacks-health-rewards absolute regeneration 0.1,
    /// docs/simulator.md#adversarial-attacks-health-rewards one-sided rewards). Default off.
    pub ref_compat: bool,
    /// The scenario.
    pub task: Task,
}

/// Largest supported topological limit n_h (the neighbour slots are fixed-size arrays).
pub const MAX_NEIGHBOURS: usize = 16;

/// The adversarial episode of evaluation, probes, `sim run` and the scenario's fight: until a
/// team is eliminated or this many steps (training episodes stay [`SimConfig::episode_len`] 200).
pub const ADVERSARIAL_EPISODE_STEPS: u32 = 500;

/// Largest team (flocking N, or either adversarial team): every buffer of an environment is
/// sized from the agent count, so the count is bounded before anything is allocated.
pub const MAX_AGENTS: usize = 100_000;

impl SimConfig {
    /// A flocking configuration with the defaults of docs/simulator.md#state-and-constants, #flocking-reward.
    pub fn flocking(
        boundary: Boundary,
        length: f64,
        v_max: f64,
        v_min: f64,
        d_ref: f64,
        r_perc: f64,
    ) -> Self {
        Self {
            boundary,
            length,
            dt: 0.1,
            mass: 1.0,
            radius: 0.035,
            n_agents: 50,
            v_max,
            v_min,
            velocity_clip: VelocityClip::Component,
            force_gain: 1.0,
            k_ball: 30.0,
            k_wall: 100.0,
            c_wall: 5.0,
            r_perc,
            n_h: 6,
            episode_len: 200,
            ref_compat: false,
            task: Task::Flocking(FlockingParams::new(d_ref)),
        }
    }

    /// An adversarial configuration with the defaults of docs/simulator.md#state-and-constants, #adversarial-attacks-health-rewards (r_perc 3, paper).
    pub fn adversarial(
        boundary: Boundary,
        length: f64,
        v_max: f64,
        v_min: f64,
        delta_h: f64,
        n_o: usize,
        r_atta: f64,
    ) -> Self {
        Self {
            radius: 0.04,
            r_perc: 3.0,
            task: Task::Adversarial(AdversarialParams::new(delta_h, n_o, r_atta)),
            ..Self::flocking(boundary, length, v_max, v_min, 0.6, 3.0)
        }
    }

    /// Builds a configuration from an environment feature vector `(boundary, L)` and a task
    /// vector of `family` (docs/simulator.md#state-and-constants): flocking `(v_max, v_min, d_ref, r_perc)`, adversarial
    /// `(v_max, v_min, Δh, n_o, r_atta)`; `n_o` is rounded to the nearest integer ≥ 1.
    pub fn from_features(env: &[f64], family: &str, task: &[f64]) -> Result<Self, SimError> {
        let family = Family::parse(family)?;
        if env.len() != 2 {
            return Err(SimError::WrongLength {
                field: "env",
                expected: 2,
                names: "boundary, L",
                got: env.len(),
            });
        }
        let names = family.feature_names();
        if task.len() != names.len() {
            let names = match family {
                Family::Flocking => "v_max, v_min, d_ref, r_perc",
                Family::Adversarial => "v_max, v_min, delta_h, n_o, r_atta",
            };
            return Err(SimError::WrongLength {
                field: "task",
                expected: family.feature_names().len(),
                names,
                got: task.len(),
            });
        }
        let boundary = Boundary::from_feature(env[0])?;
        let length = env[1];
        for (name, value) in names.iter().zip(task) {
            if !value.is_finite() {
                return Err(SimError::Invalid {
                    field: "task",
                    message: format!("{name} must be finite, got {value}"),
                });
            }
        }
        let cfg = match family {
            Family::Flocking => {
                SimConfig::flocking(boundary, length, task[0], task[1], task[2], task[3])
            }
            Family::Adversarial => {
                let n_o = task[3].round().max(1.0) as usize;
                SimConfig::adversarial(boundary, length, task[0], task[1], task[2], n_o, task[4])
            }
        };
        cfg.validate()?;
        Ok(cfg)
    }

    /// The scenario family.
    pub fn family(&self) -> Family {
        match self.task {
            Task::Flocking(_) => Family::Flocking,
            Task::Adversarial(_) => Family::Adversarial,
        }
    }

    /// Half the arena side h = L/2.
    pub fn half(&self) -> f64 {
        0.5 * self.length
    }

    /// Total rows: flocking N; adversarial green + red.
    pub fn total_agents(&self) -> usize {
        match &self.task {
            Task::Flocking(_) => self.n_agents,
            Task::Adversarial(a) => self.n_agents + a.n_red,
        }
    }

    /// Observation length: 4·(1 + n_h) (28 for both paper families, docs/simulator.md#observation-and-action); adversarial with
    /// [`AdversarialParams::observe_health`] adds 1 + n_h/2 (32 for n_h = 6).
    pub fn obs_dim(&self) -> usize {
        let base = 4 * (1 + self.n_h);
        match &self.task {
            Task::Adversarial(a) if a.observe_health => base + 1 + self.n_h / 2,
            _ => base,
        }
    }

    /// Adversarial only: sets whether health is observed from a skill's observation width
    /// (28 → off, 32 → on for n_h = 6), so a skill acts on the layout it was trained with.
    pub fn match_obs_dim(&mut self, obs_dim: usize) -> Result<(), SimError> {
        if let Task::Adversarial(a) = &mut self.task {
            a.observe_health = false;
            let plain = 4 * (1 + self.n_h);
            if obs_dim == plain + 1 + self.n_h / 2 {
                a.observe_health = true;
            }
        }
        if self.obs_dim() != obs_dim {
            return Err(invalid(
                "obs_dim",
                format!(
                    "this {} simulator observes {} values per agent, the skill takes {obs_dim}",
                    self.family(),
                    self.obs_dim()
                ),
            ));
        }
        Ok(())
    }

    /// The red model of an adversarial configuration (`None` in flocking).
    pub fn red_model(&self) -> Option<RedModel> {
        match &self.task {
            Task::Adversarial(a) => Some(a.red.model),
            Task::Flocking(_) => None,
        }
    }

    /// Sets the red model of an adversarial configuration (no-op in flocking).
    pub fn set_red_model(&mut self, model: RedModel) {
        if let Task::Adversarial(a) = &mut self.task {
            a.red.model = model;
        }
    }

    /// Checks every field; [`crate::Env::new`] calls this.
    pub fn validate(&self) -> Result<(), SimError> {
        fn positive(field: &'static str, v: f64) -> Result<(), SimError> {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(
                    field,
                    format!("must be a finite number > 0, got {v}"),
                ))
            }
        }
        fn non_negative(field: &'static str, v: f64) -> Result<(), SimError> {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(invalid(
                    field,
                    format!("must be a finite number ≥ 0, got {v}"),
                ))
            }
        }
        positive("env.length", self.length)?;
        positive("dt", self.dt)?;
        positive("mass", self.mass)?;
        non_negative("radius", self.radius)?;
        positive("task.v_max", self.v_max)?;
        non_negative("task.v_min", self.v_min)?;
        if self.v_min > self.v_max {
            return Err(invalid(
                "task.v_min",
                format!("must not exceed v_max = {}, got {}", self.v_max, self.v_min),
            ));
        }
        non_negative("force_gain", self.force_gain)?;
        non_negative("k_ball", self.k_ball)?;
        non_negative("k_wall", self.k_wall)?;
        non_negative("c_wall", self.c_wall)?;
        positive("task.r_perc", self.r_perc)?;
        if self.n_agents == 0 {
            return Err(invalid("n_agents", "must be at least 1"));
        }
        if self.n_agents > MAX_AGENTS {
            return Err(invalid(
                "n_agents",
                format!("must be at most {MAX_AGENTS}, got {}", self.n_agents),
            ));
        }
        if self.n_h == 0 || self.n_h > MAX_NEIGHBOURS {
            return Err(invalid(
                "n_h",
                format!("must be in 1..={MAX_NEIGHBOURS}, got {}", self.n_h),
            ));
        }
        if self.episode_len == 0 {
            return Err(invalid("episode_len", "must be at least 1"));
        }
        match &self.task {
            Task::Flocking(f) => {
                positive("task.d_ref", f.d_ref)?;
                if f.n_leaders > self.n_agents {
                    return Err(invalid(
                        "n_leaders",
                        format!("must not exceed n_agents = {}", self.n_agents),
                    ));
                }
                non_negative("leader_speed", f.leader_speed)?;
                non_negative("k_repl", f.k_repl)?;
                non_negative("k_attr", f.k_attr)?;
                non_negative("k_alig", f.k_alig)?;
                non_negative("dead_band", f.dead_band)?;
                if let Some(path) = &f.leader_path {
                    if path.is_empty() || path.iter().flatten().any(|v| !v.is_finite()) {
                        return Err(invalid("leader_path", "needs at least one finite waypoint"));
                    }
                }
            }
            Task::Adversarial(a) => {
                if self.n_h & 1 == 1 {
                    return Err(invalid("n_h", format!("adversarial needs an even n_h (n_h/2 teammates + n_h/2 enemies), got {}", self.n_h)));
                }
                if a.n_red == 0 || a.n_red > MAX_AGENTS {
                    return Err(invalid(
                        "n_red",
                        format!("must be in 1..={MAX_AGENTS}, got {}", a.n_red),
                    ));
                }
                non_negative("task.delta_h", a.delta_h)?;
                if a.n_o == 0 {
                    return Err(invalid("task.n_o", "must be at least 1"));
                }
                positive("task.r_atta", a.r_atta)?;
                positive("hp_max", a.hp_max)?;
                if !(a.k_ang.is_finite() && a.k_ang > 0.0 && a.k_ang <= 1.0) {
                    return Err(invalid(
                        "k_ang",
                        format!("must be in (0, 1], got {}", a.k_ang),
                    ));
                }
                non_negative("k_surv", a.k_surv)?;
                non_negative("k_situ", a.k_situ)?;
                non_negative("regen_fraction", a.regen_fraction)?;
                for (field, v) in [("red.k_p", a.red.k_p), ("red.k_v", a.red.k_v)] {
                    if !v.is_finite() {
                        return Err(invalid(field, format!("must be finite, got {v}")));
                    }
                }
                non_negative("red.strength", a.red.strength)?;
                non_negative("k_damage", a.k_damage)?;
                if !(0.0..=1.0).contains(&a.reward_sharing) {
                    return Err(invalid(
                        "reward_sharing",
                        format!("must be in [0, 1], got {}", a.reward_sharing),
                    ));
                }
            }
        }
        Ok(())
    }
}
