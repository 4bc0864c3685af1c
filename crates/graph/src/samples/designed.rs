//! The designed similarity (docs/model.md#samples): the score the calibration fits each skill to
//! at any point, (1 − δ_env)·(1 − δ_task) with δ the margins to the skill's class boxes.

use super::entity::SampleLibrary;

impl SampleLibrary {
    /// The designed score of every skill at a raw query: `env` in schema order, `task` in the
    /// feature order of family `family`. A model that fitted its calibration exactly would
    /// score so.
    pub fn designed_scores(&self, env: &[f64], family: usize, task: &[f64]) -> Vec<f32> {
        let env: Vec<f64> = env
            .iter()
            .enumerate()
            .map(|(j, &x)| self.env_bounds.normalise(j, x))
            .collect();
        let mut norm = vec![0.0; self.slot_weights.len()];
        for (j, &slot) in self.family_slots[family].iter().enumerate() {
            norm[slot] = self.task_bounds.normalise(slot, task[j]);
        }
        (0..self.n_skills)
            .map(|s| {
                let e = 1.0 - self.env_class_margin(&env, self.skill_env_class[s]);
                let t = 1.0 - self.task_class_margin(&norm, family, self.skill_task_class[s]);
                (e * t) as f32
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::super::entity::tests::paper_samples;

    #[test]
    fn designed_scores_are_one_inside_a_class_and_fall_with_the_margin() {
        let s = paper_samples(3);
        // floc_3 (d_ref 0.4, r_perc 3) in the fixed arena is skill 4 of the shipped library
        let inside = s.designed_scores(&[1.0, 6.0], 0, &[1.0, 0.0, 0.4, 3.0]);
        assert_eq!(inside[4], 1.0);
        // d_ref 0.6 lies 0.15 past floc_3's box: δ_task = 1·(0.15 / 0.5) / 4
        let between = s.designed_scores(&[1.0, 6.0], 0, &[1.0, 0.0, 0.6, 3.0]);
        assert!(
            (f64::from(between[4]) - (1.0 - 0.075)).abs() < 1e-6,
            "{}",
            between[4]
        );
        // the other arena: δ_env = 0.95
        assert!(f64::from(inside[5]) < 0.06);
    }
}
