//! Named slices of an observation vector: how discriminators and evaluation address o^m.

use std::ops::Range;

/// One named, contiguous slice of an observation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObsSlice {
    pub name: &'static str,
    pub range: Range<usize>,
}

/// The named slices of an observation vector, in order and covering it without gaps.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObsLayout {
    slices: Vec<ObsSlice>,
}

impl ObsLayout {
    /// Builds a layout from `(name, length)` pairs laid end to end.
    pub fn from_lengths(parts: &[(&'static str, usize)]) -> Self {
        let mut start = 0;
        let slices = parts
            .iter()
            .map(|&(name, len)| {
                let slice = ObsSlice {
                    name,
                    range: start..start + len,
                };
                start += len;
                slice
            })
            .collect();
        Self { slices }
    }

    /// The paper's motion observation o^m (Eq. 1) of a legged robot with `joints` joints:
    /// [v (body frame), ω (body frame), g (projected gravity), θ − θ_default, θ̇].
    pub fn legged(joints: usize) -> Self {
        Self::from_lengths(&[
            ("lin_vel", 3),
            ("ang_vel", 3),
            ("gravity", 3),
            ("joint_pos", joints),
            ("joint_vel", joints),
        ])
    }

    /// o^m of the 12-joint A1 (and Go2): 33 values.
    pub fn a1_motion() -> Self {
        Self::legged(12)
    }

    pub fn len(&self) -> usize {
        self.slices.last().map_or(0, |s| s.range.end)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn slices(&self) -> &[ObsSlice] {
        &self.slices
    }

    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.slices.iter().map(|s| s.name)
    }

    /// The index range of the slice called `name`, if there is one.
    pub fn range(&self, name: &str) -> Option<Range<usize>> {
        self.slices.iter().find(|s| s.name == name).map(|s| s.range.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a1_motion_layout_is_the_papers_33_values() {
        let layout = ObsLayout::a1_motion();
        assert_eq!(layout.len(), 33);
        assert_eq!(layout.range("lin_vel"), Some(0..3));
        assert_eq!(layout.range("ang_vel"), Some(3..6));
        assert_eq!(layout.range("gravity"), Some(6..9));
        assert_eq!(layout.range("joint_pos"), Some(9..21));
        assert_eq!(layout.range("joint_vel"), Some(21..33));
        assert_eq!(layout.range("foot_contacts"), None);
    }
}
