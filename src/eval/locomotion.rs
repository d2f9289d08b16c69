//! Locomotion as the field measures it, beside the paper's state-space coverage: where the trunk
//! went (METRA's count of distinct planar cells, at a quadruped's scale), in how many directions
//! the skills travel, and how high the moving skills carry the trunk.

use std::collections::HashSet;
use std::f64::consts::{FRAC_PI_4, FRAC_PI_8, TAU};

use super::audit::SkillAudit;
use super::rollout::SkillTrajectory;

/// The side of a planar cell (m).
pub const PLANAR_CELL_M: f64 = 0.5;
/// Directions of travel are counted in this many sectors, the first centered on +x.
pub const TRAVEL_SECTORS: usize = 8;

/// The distinct `PLANAR_CELL_M` cells the trunk visited over every skill's rollout, each
/// skill's path measured from where it started (falling skills up to their fall).
pub fn planar_cells(trajectories: &[SkillTrajectory]) -> usize {
    let cell = |x: f64| (x / PLANAR_CELL_M).floor() as i64;
    let mut visited = HashSet::new();
    for t in trajectories {
        let start = t.start_position;
        visited.insert((0, 0));
        for p in &t.base_position {
            visited.insert((
                cell(p[0] - start[0] + PLANAR_CELL_M / 2.0),
                cell(p[1] - start[1] + PLANAR_CELL_M / 2.0),
            ));
        }
    }
    visited.len()
}

/// The sector (0 … `TRAVEL_SECTORS` − 1, counter-clockwise from +x) of a planar direction.
pub fn sector(dx: f64, dy: f64) -> usize {
    let angle = dy.atan2(dx).rem_euclid(TAU);
    ((angle + FRAC_PI_8) / FRAC_PI_4).floor() as usize % TRAVEL_SECTORS
}

/// How many of the `TRAVEL_SECTORS` directions the travelling skills' net displacements
/// (start to end, world frame) point into.
pub fn travel_directions(trajectories: &[SkillTrajectory], audits: &[SkillAudit]) -> usize {
    let sectors: HashSet<usize> = trajectories
        .iter()
        .zip(audits)
        .filter(|(_, a)| a.travels)
        .filter_map(|(t, _)| {
            let end = t.base_position.last()?;
            Some(sector(end[0] - t.start_position[0], end[1] - t.start_position[1]))
        })
        .collect();
    sectors.len()
}

/// The lowest and highest mean trunk height (m) of the skills that move; (0, 0) when none does.
pub fn moving_height_range(audits: &[SkillAudit]) -> [f64; 2] {
    let heights: Vec<f64> = audits.iter().filter(|a| a.moves).map(|a| a.mean_height).collect();
    if heights.is_empty() {
        return [0.0; 2];
    }
    [
        heights.iter().copied().fold(f64::INFINITY, f64::min),
        heights.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(points: &[[f64; 2]]) -> SkillTrajectory {
        SkillTrajectory {
            start_position: [0.0, 0.0, 0.3],
            base_position: points.iter().map(|p| [p[0], p[1], 0.3]).collect(),
            ..Default::default()
        }
    }

    #[test]
    fn planar_cells_count_each_visited_cell_once_over_all_skills() {
        // A skill that stays in its start cell, one that walks 1 m along +x (cells 0, 1, 2), and
        // one that walks 0.6 m along −y (cells 0, −1).
        let still = path(&[[0.1, 0.1], [0.0, 0.2]]);
        let forward = path(&[[0.3, 0.0], [0.6, 0.0], [0.8, 0.0], [1.0, 0.0]]);
        let sideways = path(&[[0.0, -0.3], [0.0, -0.6]]);
        assert_eq!(planar_cells(&[still.clone()]), 1);
        assert_eq!(planar_cells(&[still, forward.clone(), sideways]), 4);
        assert_eq!(
            planar_cells(&[forward.clone(), forward]),
            3,
            "the same cells twice count once"
        );
    }

    #[test]
    fn sectors_are_centered_on_the_axes_and_diagonals() {
        assert_eq!(sector(1.0, 0.0), 0);
        assert_eq!(sector(1.0, 0.3), 0, "17° is still +x");
        assert_eq!(sector(1.0, 1.0), 1);
        assert_eq!(sector(0.0, 1.0), 2);
        assert_eq!(sector(-1.0, 0.0), 4);
        assert_eq!(sector(1.0, -0.3), 0, "−17° is still +x");
        assert_eq!(sector(0.0, -1.0), 6);
        assert_eq!(sector(1.0, -1.0), 7);
    }

    #[test]
    fn only_travelling_skills_count_for_directions_and_only_movers_for_heights() {
        let audit = |moves: bool, travels: bool, mean_height: f64| SkillAudit {
            moves,
            travels,
            mean_height,
            ..Default::default()
        };
        let trajectories = [
            path(&[[3.0, 0.1]]),   // +x
            path(&[[2.9, -0.2]]),  // +x again
            path(&[[-0.1, -2.0]]), // −y
            path(&[[0.0, 4.0]]),   // +y, but it does not travel (say, it fell)
        ];
        let audits = [
            audit(true, true, 0.30),
            audit(true, true, 0.22),
            audit(true, true, 0.26),
            audit(false, false, 0.05),
        ];
        assert_eq!(travel_directions(&trajectories, &audits), 2);
        assert_eq!(moving_height_range(&audits), [0.22, 0.30]);
        assert_eq!(moving_height_range(&audits[3..]), [0.0, 0.0], "no mover");
    }
}
