//! The terrain curriculum of SPEC section 6: every agent has a category and
//! a level (0..20, difficulty D = α + l·(β − α)/20 from `acro_terrain`).
//! After an episode, the distance it covered against the expected
//! v_cmd · 20 s moves it: above 80 % one level up, below 40 % one down; an
//! agent that passes the last level goes to a random level of its category.
//! `revisit_share` sends a share of episodes to a random lower level of the
//! agent's category and back, so that obstacles every agent has climbed past
//! stay in the batch.
//! `weights` share the agents out unevenly (legged_gym's `terrain_proportions`).

use crate::ConfigError;
use acro_terrain::lanes::{Category, LEVELS, difficulty};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use std::collections::BTreeMap;

/// The `[env.curriculum]` section: the terrain mix and the promotion rule.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CurriculumConfig {
    /// Categories in the mix (agents are spread over them evenly unless `weights` says otherwise).
    pub categories: Vec<String>,
    /// Relative share of the agents per category (name → weight, 1 where
    /// absent): `{ steps = 4, flat = 1 }` puts four times as many agents on
    /// steps as on flat ground.
    pub weights: BTreeMap<String, f64>,
    /// Agents start at a random level up to this one.
    pub max_initial_level: u32,
    /// The window the expected distance is counted over \[s\].
    pub window: f64,
    /// An episode covering more than this share of the expected distance (command × window) promotes the agent a level.
    pub promote_above: f64,
    /// An episode covering less than this share of it demotes the agent a level.
    pub demote_below: f64,
    /// The share of episodes (0 ≤ share < 1) an agent spends on a random level
    /// below its own, which such an episode neither promotes nor demotes. With
    /// 0 (the default) every agent trains at its own level only, and once all
    /// of a category's agents have climbed past its low levels nothing trains
    /// there again: the paper_cpu run lost steps level 0 that way by 5000.
    pub revisit_share: f64,
    /// How an episode's distance is counted.
    pub progress: Progress,
}

/// How the distance an episode covered is counted against command × window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Progress {
    /// Along the lane (x), from the start: in a lane whose goals
    /// zigzag, even a robot that tracks its command exactly covers only the
    /// share of the path that runs along x, so the weave-pole lanes can
    /// neither promote nor demote (paper_cpu: level 12.7-12.9 from 3250 to
    /// 7700, one net change in 100 iterations).
    #[default]
    AlongX,
    /// Along the path through the lane's goals: the distance along x times
    /// the goal path's length per metre of x (1 for a straight lane).
    AlongGoals,
}

impl Progress {
    /// The distance the promotion rule counts, from the distance along x and
    /// the lane's [`path_stretch`](acro_terrain::lanes::Lane::path_stretch).
    pub fn counted(self, along_x: f64, path_stretch: f64) -> f64 {
        match self {
            Progress::AlongX => along_x,
            Progress::AlongGoals => along_x * path_stretch,
        }
    }
}

impl Default for CurriculumConfig {
    fn default() -> Self {
        CurriculumConfig {
            categories: Category::ALL.iter().map(|c| c.name().to_string()).collect(),
            weights: BTreeMap::new(),
            max_initial_level: 3,
            window: 20.0,
            promote_above: 0.8,
            demote_below: 0.4,
            revisit_share: 0.0,
            progress: Progress::AlongX,
        }
    }
}

impl CurriculumConfig {
    /// The categories as [`Category`] values; an unknown name is refused.
    pub fn parsed_categories(&self) -> Result<Vec<Category>, ConfigError> {
        if self.categories.is_empty() {
            return Err(ConfigError::new("curriculum.categories", "name at least one"));
        }
        self.categories.iter().map(|c| Category::parse(c).ok_or_else(|| ConfigError::new("curriculum.categories", format!("'{c}' is none of {:?}", Category::ALL.map(|c| c.name()))))).collect()
    }

    /// Each category's weight, in the order of `categories`.
    fn category_weights(&self) -> Vec<f64> {
        self.categories.iter().map(|c| self.weights.get(c).copied().unwrap_or(1.0)).collect()
    }

    /// Which category each of `agents` agents gets, in agent order.
    pub fn assign(&self, agents: usize) -> Result<Vec<Category>, ConfigError> {
        Ok(assign_categories(&self.parsed_categories()?, &self.category_weights(), agents))
    }

    /// The same assignment without the weights: how checkpoints written before
    /// `weights` existed had their agents spread.
    pub fn assign_evenly(&self, agents: usize) -> Result<Vec<Category>, ConfigError> {
        Ok(assign_categories(&self.parsed_categories()?, &[], agents))
    }

    /// Refuses an empty or unknown category, a weight of a category not in the
    /// mix or one not positive, an initial level past the last, and a promotion
    /// rule that cannot work.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.parsed_categories()?;
        for (name, weight) in &self.weights {
            if !self.categories.contains(name) {
                return Err(ConfigError::new("curriculum.weights", format!("'{name}' is not in curriculum.categories {:?}", self.categories)));
            }
            if !(weight.is_finite() && *weight > 0.0) {
                return Err(ConfigError::new("curriculum.weights", format!("{name} = {weight}: a weight must be positive and finite")));
            }
        }
        if self.max_initial_level >= LEVELS {
            return Err(ConfigError::new("curriculum.max_initial_level", format!("{} is not below {LEVELS}", self.max_initial_level)));
        }
        if !(self.window > 0.0) || !(0.0 <= self.demote_below && self.demote_below < self.promote_above) {
            return Err(ConfigError::new("curriculum", "window must be positive and demote_below < promote_above"));
        }
        if !(0.0..1.0).contains(&self.revisit_share) {
            return Err(ConfigError::new("curriculum.revisit_share", format!("{} is not in [0, 1)", self.revisit_share)));
        }
        Ok(())
    }
}

/// Deals `agents` agents out over `categories` in proportion to `weights`
/// (all 1 where empty), interleaved: smooth weighted round-robin, so that any
/// run of consecutive agents (a world's share, the first few) holds the mix
/// too. Equal weights give agent k category k mod n, the spread of every
/// checkpoint written before the weights existed.
fn assign_categories(categories: &[Category], weights: &[f64], agents: usize) -> Vec<Category> {
    let weights: Vec<f64> = if weights.is_empty() { vec![1.0; categories.len()] } else { weights.to_vec() };
    let total: f64 = weights.iter().sum();
    let mut credit = vec![0.0; categories.len()];
    (0..agents)
        .map(|_| {
            for (c, w) in credit.iter_mut().zip(&weights) {
                *c += w;
            }
            // The first of the largest credits: ties go to the earlier category.
            let pick = (0..credit.len()).fold(0, |best, i| if credit[i] > credit[best] { i } else { best });
            credit[pick] -= total;
            categories[pick]
        })
        .collect()
}

/// What an episode did to its agent's level.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LevelChange {
    /// Up one level.
    Promoted,
    /// Down one level.
    Demoted,
    /// Kept its level.
    Stayed,
    /// Passed the last level: sent to a random level of its category.
    Recycled,
    /// A revisit of a lower level (`revisit_share`): the agent's own level is kept.
    Revisited,
}

/// The 8 × 20 curriculum: every agent's category and level, promoted and demoted by how far its episodes go.
#[derive(Debug, Clone)]
pub struct Curriculum {
    config: CurriculumConfig,
    agents: Vec<(Category, u32)>,
    /// The lower level an agent's current episode revisits, if it does.
    revisiting: Vec<Option<u32>>,
    /// Pretraining: everyone on flat ground, levels kept for later.
    pretraining: bool,
    /// Evaluation: lanes fixed, no promotion or demotion.
    frozen: bool,
    rng: ChaCha8Rng,
}

impl Curriculum {
    /// Agents spread over the categories by their weights, each at a random level up to `max_initial_level`.
    pub fn new(config: CurriculumConfig, agents: usize, seed: u64) -> Result<Curriculum, ConfigError> {
        config.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let agents: Vec<_> = config.assign(agents)?.into_iter().map(|c| (c, rng.random_range(0..=config.max_initial_level))).collect();
        let revisiting = vec![None; agents.len()];
        Ok(Curriculum { config, agents, revisiting, pretraining: false, frozen: false, rng })
    }

    /// Pretraining on (every agent on flat ground, levels kept) or off.
    pub fn set_pretraining(&mut self, on: bool) {
        self.pretraining = on;
    }

    /// Where agent `k` trains now: (category, level, difficulty).
    pub fn lane(&self, k: usize) -> (Category, u32, f64) {
        // Pretraining spreads agents over the 20 flat lanes (all flat): robots
        // of the same collision group must not share a start point.
        let (category, level) = if self.pretraining {
            (Category::Flat, k as u32 % LEVELS)
        } else {
            let (category, level) = self.agents[k];
            (category, self.revisiting[k].unwrap_or(level))
        };
        (category, level, difficulty(category, level))
    }

    /// After an episode of agent `k`: `distance` covered toward the goals
    /// \[m\] with commanded speed `command` [m/s]. With `revisit_share`, it
    /// also draws whether the next episode revisits a lower level.
    pub fn update(&mut self, k: usize, distance: f64, command: f64) -> LevelChange {
        if self.pretraining || self.frozen {
            return LevelChange::Stayed;
        }
        let change = if self.revisiting[k].take().is_some() { LevelChange::Revisited } else { self.promote_or_demote(k, distance, command) };
        let level = self.agents[k].1;
        // No draw at share 0: runs from before the share replay exactly.
        if self.config.revisit_share > 0.0 && level > 0 && self.rng.random_bool(self.config.revisit_share) {
            self.revisiting[k] = Some(self.rng.random_range(0..level));
        }
        change
    }

    /// The promotion rule on the agent's own level.
    fn promote_or_demote(&mut self, k: usize, distance: f64, command: f64) -> LevelChange {
        let expected = command * self.config.window;
        let level = self.agents[k].1;
        let change = if distance > self.config.promote_above * expected {
            if level + 1 >= LEVELS { LevelChange::Recycled } else { LevelChange::Promoted }
        } else if distance < self.config.demote_below * expected && level > 0 {
            LevelChange::Demoted
        } else {
            LevelChange::Stayed
        };
        self.agents[k].1 = match change {
            LevelChange::Promoted => level + 1,
            LevelChange::Demoted => level - 1,
            LevelChange::Recycled => self.rng.random_range(0..LEVELS),
            LevelChange::Stayed | LevelChange::Revisited => level,
        };
        change
    }

    /// Mean level per category in the mix (for the progress line and the log).
    pub fn mean_levels(&self) -> Vec<(Category, f64)> {
        let mut out = Vec::new();
        for category in self.config.parsed_categories().unwrap_or_default() {
            let levels: Vec<u32> = self.agents.iter().filter(|(c, _)| *c == category).map(|(_, l)| *l).collect();
            if !levels.is_empty() {
                out.push((category, levels.iter().sum::<u32>() as f64 / levels.len() as f64));
            }
        }
        out
    }

    /// Puts agent `k` on a lane and keeps it there (the skills evaluation).
    pub fn fix_lane(&mut self, k: usize, category: Category, level: u32) {
        self.agents[k] = (category, level.min(LEVELS - 1));
        self.revisiting[k] = None;
        self.frozen = true;
    }

    /// Restores a level (resuming a run from a checkpoint).
    pub fn set_level(&mut self, k: usize, level: u32) {
        self.agents[k].1 = level.min(LEVELS - 1);
        self.revisiting[k] = None;
    }

    /// Every agent's (category, own level), in agent order: a revisit does not show here.
    pub fn agents(&self) -> &[(Category, u32)] {
        &self.agents
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn along_goals_promotes_an_agent_that_tracks_its_command_through_a_slalom() {
        let config: CurriculumConfig = toml::from_str("categories = [\"weave_poles\"]\nprogress = \"along_goals\"").unwrap();
        assert_eq!(config.progress, Progress::AlongGoals);
        assert!(toml::from_str::<CurriculumConfig>("progress = \"along_path\"").is_err(), "an unknown mode is refused");
        assert_eq!(CurriculumConfig::default().progress, Progress::AlongX);
        // 20 s at 0.6 m/s along a path 2.2 m long per metre of x: 5.45 m along x.
        let (along_x, stretch, command) = (12.0 / 2.2, 2.2, 0.6);
        let mut c = Curriculum::new(config.clone(), 1, 1).unwrap();
        let level = c.agents()[0].1;
        assert_eq!(c.update(0, Progress::AlongGoals.counted(along_x, stretch), command), LevelChange::Promoted);
        assert_eq!(c.agents()[0].1, level + 1);
        let mut c = Curriculum::new(config, 1, 1).unwrap();
        assert_eq!(c.update(0, Progress::AlongX.counted(along_x, stretch), command), LevelChange::Stayed, "along x it neither promotes nor demotes");
    }

    #[test]
    fn agents_spread_over_every_category_with_flat_in_the_mix() {
        let c = Curriculum::new(CurriculumConfig::default(), 64, 1).unwrap();
        for category in Category::ALL {
            assert_eq!(c.agents().iter().filter(|(cat, _)| *cat == category).count(), 8, "{category:?}");
        }
        assert!(c.agents().iter().all(|(_, l)| *l <= 3));
    }

    #[test]
    fn promotion_above_80_demotion_below_40_percent_of_the_expected_distance() {
        let mut c = Curriculum::new(CurriculumConfig { max_initial_level: 0, ..Default::default() }, 1, 1).unwrap();
        // 0.5 m/s over 20 s: 10 m expected.
        assert_eq!(c.update(0, 8.1, 0.5), LevelChange::Promoted);
        assert_eq!(c.lane(0).1, 1);
        assert_eq!(c.update(0, 7.9, 0.5), LevelChange::Stayed);
        assert_eq!(c.update(0, 4.1, 0.5), LevelChange::Stayed);
        assert_eq!(c.update(0, 3.9, 0.5), LevelChange::Demoted);
        assert_eq!(c.lane(0).1, 0);
        assert_eq!(c.update(0, 0.0, 0.5), LevelChange::Stayed, "level 0 is the floor");
    }

    #[test]
    fn passing_the_last_level_sends_the_agent_to_a_random_level_of_its_category() {
        let mut c = Curriculum::new(CurriculumConfig::default(), 1, 7).unwrap();
        let category = c.lane(0).0;
        let mut seen = std::collections::BTreeSet::new();
        for _ in 0..50 {
            c.agents[0].1 = LEVELS - 1;
            assert_eq!(c.update(0, 100.0, 0.6), LevelChange::Recycled);
            let (cat, level, _) = c.lane(0);
            assert_eq!(cat, category);
            assert!(level < LEVELS);
            seen.insert(level);
        }
        assert!(seen.len() > 5, "random levels: {seen:?}");
    }

    #[test]
    fn a_share_of_episodes_revisits_a_lower_level_and_leaves_the_own_level_alone() {
        let config = CurriculumConfig { categories: vec!["steps".into()], revisit_share: 0.25, ..Default::default() };
        let mut c = Curriculum::new(config, 1, 3).unwrap();
        c.set_level(0, 10);
        let (mut revisits, mut seen) = (0, std::collections::BTreeSet::new());
        for episode in 0..4000 {
            let (category, level, _) = c.lane(0);
            assert_eq!(category, Category::Steps);
            // Revisits pass or fall at random; the agent's own episodes neither promote nor demote it.
            let distance = if level < 10 { [0.0, 100.0][episode % 2] } else { 6.0 };
            let change = c.update(0, distance, 0.5);
            assert_eq!(change == LevelChange::Revisited, level < 10, "episode {episode} on level {level}: {change:?}");
            if level < 10 {
                revisits += 1;
                seen.insert(level);
            }
            assert_eq!(c.agents()[0].1, 10, "the own level is kept");
        }
        assert!((850..1150).contains(&revisits), "{revisits} of 4000 episodes revisited");
        assert_eq!(seen.len(), 10, "every lower level is revisited: {seen:?}");
        // Level 0 has nothing below it; share 0 never revisits.
        for (share, level) in [(0.25, 0), (0.0, 10)] {
            let mut c = Curriculum::new(CurriculumConfig { revisit_share: share, ..Default::default() }, 1, 3).unwrap();
            c.set_level(0, level);
            assert!((0..200).all(|_| c.update(0, 6.0, 0.5) == LevelChange::Stayed && c.lane(0).1 == level));
        }
    }

    #[test]
    fn a_revisit_share_outside_0_to_1_is_refused() {
        for share in [-0.1, 1.0, f64::NAN] {
            let e = CurriculumConfig { revisit_share: share, ..Default::default() }.validate().unwrap_err().to_string();
            assert!(e.contains("revisit_share"), "{share}: {e}");
        }
        assert!(CurriculumConfig { revisit_share: 0.1, ..Default::default() }.validate().is_ok());
    }

    #[test]
    fn difficulty_follows_the_level_and_pretraining_is_flat() {
        let mut c = Curriculum::new(CurriculumConfig { categories: vec!["steps".into()], max_initial_level: 0, ..Default::default() }, 1, 1).unwrap();
        let d0 = c.lane(0).2;
        c.update(0, 100.0, 0.6);
        assert!(c.lane(0).2 > d0);
        c.set_pretraining(true);
        assert_eq!(c.lane(0).0, Category::Flat);
        assert_eq!(acro_terrain::lanes::difficulty(Category::Flat, 7), acro_terrain::lanes::difficulty(Category::Flat, 0));
        assert_eq!(c.update(0, 100.0, 0.6), LevelChange::Stayed);
        c.set_pretraining(false);
        assert_eq!(c.lane(0).0, Category::Steps);
    }

    #[test]
    fn equal_weights_spread_agents_as_before_the_weights_existed() {
        let config = CurriculumConfig::default();
        let c = Curriculum::new(config.clone(), 20, 1).unwrap();
        let categories = config.parsed_categories().unwrap();
        for (k, (category, _)) in c.agents().iter().enumerate() {
            assert_eq!(*category, categories[k % categories.len()], "agent {k}");
        }
        let ones = CurriculumConfig { weights: config.categories.iter().map(|c| (c.clone(), 1.0)).collect(), ..config.clone() };
        assert_eq!(ones.assign(20).unwrap(), config.assign_evenly(20).unwrap());
    }

    #[test]
    fn weights_share_the_agents_out_in_proportion_and_interleaved() {
        let config: CurriculumConfig = toml::from_str(
            r#"categories = ["flat", "steps", "boxes"]
               weights = { steps = 4, boxes = 3 }"#,
        )
        .unwrap();
        let agents = config.assign(800).unwrap();
        let count = |c| agents.iter().filter(|a| **a == c).count();
        assert_eq!((count(Category::Flat), count(Category::Steps), count(Category::Boxes)), (100, 400, 300));
        // Any 8 consecutive agents hold the mix to within one agent a category.
        for window in agents.windows(8) {
            for (category, share) in [(Category::Flat, 1), (Category::Steps, 4), (Category::Boxes, 3)] {
                let n = window.iter().filter(|a| **a == category).count();
                assert!(n.abs_diff(share) <= 1, "{category:?} {n} of 8: {window:?}");
            }
        }
    }

    #[test]
    fn bad_weights_are_refused_with_the_reason() {
        let refused = |weights: &str| {
            let config: CurriculumConfig = toml::from_str(&format!("categories = [\"steps\", \"boxes\"]\nweights = {weights}")).unwrap();
            config.validate().unwrap_err().to_string()
        };
        assert!(refused("{ gaps = 2 }").contains("'gaps' is not in"), "{}", refused("{ gaps = 2 }"));
        assert!(refused("{ steps = 0 }").contains("positive"));
        assert!(refused("{ steps = -1.5 }").contains("positive"));
        assert!(refused("{ boxes = nan }").contains("positive"));
    }

    #[test]
    fn bad_configs_are_refused_naming_the_key() {
        let e = Curriculum::new(CurriculumConfig { categories: vec!["lava".into()], ..Default::default() }, 1, 1).unwrap_err();
        assert!(e.to_string().contains("'lava'"), "{e}");
        let e = toml::from_str::<CurriculumConfig>("max_initial_levle = 2").unwrap_err().to_string();
        assert!(e.contains("max_initial_levle"), "{e}");
    }
}
