//! The observation layout: the single definition of where each block sits,
//! how it is scaled, and how heights are turned into inputs. The model file
//! carries it (as JSON) and the policy node compares it with its own.

use serde::{Deserialize, Serialize};

/// One named block of the observation vector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Block {
    /// `base_lin_vel`, `heights`, `history`, ...
    pub name: String,
    /// Its first index in the vector.
    pub offset: usize,
    /// How many values.
    pub size: usize,
    /// Each value is multiplied by this (before the clip).
    pub scale: f64,
}

/// A masked input that names no block of the layout.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("masked input '{name}' is none of the blocks {blocks:?}")]
pub struct UnknownBlock {
    /// The name asked for.
    pub name: String,
    /// The blocks the layout has.
    pub blocks: Vec<String>,
}

/// Where each block sits and how inputs are scaled: the model's input contract.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Layout {
    /// In vector order.
    pub blocks: Vec<Block>,
    /// The vector's length.
    pub size: usize,
    /// Every value is clipped to ±clip after scaling.
    pub clip: f64,
    /// Height input = clip(base_z − height_offset − ground, ±height_clip) · scale.
    pub height_offset: f64,
    /// Relative heights are clipped to ±this \[m\] before scaling.
    pub height_clip: f64,
    /// Blocks fed as zeros: the paper's input ablations (Table 3). A
    /// proprioception block is zeroed before it enters the history, so the
    /// history does not hand it back one step late. Empty for a full model
    /// (and then absent from the JSON, which stays as it was).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub masked: Vec<String>,
}

impl Block {
    /// Where the block sits in the observation.
    pub fn range(&self) -> std::ops::Range<usize> {
        self.offset..self.offset + self.size
    }
}

impl Layout {
    /// SPEC section 5 with legged_gym's scales: lin vel 2.0, ang vel 0.25,
    /// joint pos 1.0, joint vel 0.05, heights 5.0, command 2.0; clip 100.
    pub fn standard() -> Layout {
        let spec: [(&str, usize, f64); 12] = [
            ("base_lin_vel", 3, 2.0),
            ("base_ang_vel", 3, 0.25),
            ("roll_pitch", 2, 1.0),
            ("heading", 2, 1.0),
            ("velocity_command", 1, 2.0),
            ("joint_pos", 12, 1.0),
            ("joint_vel", 12, 0.05),
            ("previous_action", 12, 1.0),
            ("foot_contacts", 4, 1.0),
            ("heights", acro_terrain::scan::SCAN_POINTS, 5.0),
            ("history", crate::PROPRIO_SIZE * crate::HISTORY_LENGTH, 1.0),
            ("", 0, 0.0),
        ];
        let mut blocks = Vec::new();
        let mut offset = 0;
        for (name, size, scale) in spec.into_iter().filter(|(n, _, _)| !n.is_empty()) {
            blocks.push(Block { name: name.into(), offset, size, scale });
            offset += size;
        }
        Layout { blocks, size: offset, clip: 100.0, height_offset: 0.5, height_clip: 1.0, masked: Vec::new() }
    }

    /// This layout with `names` fed as zeros; refused, naming it, where a
    /// name is no block of the layout.
    pub fn with_masked(mut self, names: &[String]) -> Result<Layout, UnknownBlock> {
        self.masked = names.to_vec();
        self.masked_ranges()?;
        Ok(self)
    }

    /// Where the masked blocks sit in the observation.
    pub fn masked_ranges(&self) -> Result<Vec<std::ops::Range<usize>>, UnknownBlock> {
        self.masked
            .iter()
            .map(|name| match self.block(name) {
                Some(b) => Ok(b.range()),
                None => Err(UnknownBlock { name: name.clone(), blocks: self.blocks.iter().map(|b| b.name.clone()).collect() }),
            })
            .collect()
    }

    /// The block called `name`.
    pub fn block(&self, name: &str) -> Option<&Block> {
        self.blocks.iter().find(|b| b.name == name)
    }

    /// The input for one height sample (`None`: unknown, read as nominal
    /// ground, i.e. 0 — a hole in a real elevation map must not look like a cliff).
    pub fn height_value(&self, relative_height: Option<f64>) -> f64 {
        self.height_value_scaled(relative_height, self.block("heights").map(|b| b.scale).unwrap_or(1.0))
    }

    /// `height_value` with the heights block's scale looked up by the caller
    /// (once per scan, not once per point).
    pub(crate) fn height_value_scaled(&self, relative_height: Option<f64>, scale: f64) -> f64 {
        match relative_height {
            Some(h) => (-h - self.height_offset).clamp(-self.height_clip, self.height_clip) * scale,
            None => 0.0,
        }
    }

    /// As the model file's metadata carries it.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("layout serialises")
    }

    /// From a model file's metadata.
    pub fn from_json(text: &str) -> Result<Layout, serde_json::Error> {
        serde_json::from_str(text)
    }

    /// The first way `other` differs from this layout, in words. The masks
    /// are not compared: they say which inputs to feed as zeros, which any
    /// builder does, not where the inputs sit.
    pub fn first_difference(&self, other: &Layout) -> Option<String> {
        if self.size != other.size {
            return Some(format!("observation size {} (expected {})", other.size, self.size));
        }
        for (i, (mine, theirs)) in self.blocks.iter().zip(&other.blocks).enumerate() {
            if mine != theirs {
                return Some(format!(
                    "block {i} is {} at {}+{} scale {} (expected {} at {}+{} scale {})",
                    theirs.name, theirs.offset, theirs.size, theirs.scale, mine.name, mine.offset, mine.size, mine.scale
                ));
            }
        }
        if self.blocks.len() != other.blocks.len() {
            return Some(format!("{} blocks (expected {})", other.blocks.len(), self.blocks.len()));
        }
        for (field, a, b) in [("clip", self.clip, other.clip), ("height_offset", self.height_offset, other.height_offset), ("height_clip", self.height_clip, other.height_clip)] {
            if a != b {
                return Some(format!("{field} {b} (expected {a})"));
            }
        }
        None
    }
}
