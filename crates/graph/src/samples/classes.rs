//! What the classes of a library are to one another, measured once per training run: the skills
//! of each class, the classes within a rival's reach of each, and the faces two task classes share.

/// A rival row is added for a positive whose sample lies closer than this margin δ to another
/// class: beyond it the rival's calibrated score 1 − δ is well below the select hinge's target.
pub const RIVAL_REACH: f64 = 0.02;

/// A face two task classes of one family share: feature `feature` (family order) ends at the
/// lower class where it starts at the upper one, and every other feature's ranges overlap over a
/// positive length (or are one and the same value).
#[derive(Clone, Debug)]
pub(super) struct TaskFace {
    pub family: usize,
    pub lower: usize,
    pub upper: usize,
    pub feature: usize,
}

/// Classes of each class, other than itself and among those `related` to it, whose box lies
/// within a margin `reach` of its box: Σ k_j·gap_j / (extra + Σ k_j) over the features, gap_j the
/// distance between the two boxes in feature j, `(k, extra)` the class's margin weights. Quadratic
/// in the classes, once per training run (≈ 10 flops per pair of classes and feature).
pub(super) fn neighbours<'a>(
    boxes: &[Vec<(f64, f64)>],
    related: impl Fn(usize, usize) -> bool,
    weights: impl Fn(usize) -> (&'a [f64], f64),
    reach: f64,
) -> Vec<Vec<usize>> {
    (0..boxes.len())
        .map(|a| {
            let (k, extra) = weights(a);
            let den = extra + k.iter().sum::<f64>();
            if den <= 0.0 {
                // every margin is 0: no class is nearer than another, so there is no rival
                return Vec::new();
            }
            (0..boxes.len())
                .filter(|&b| b != a && related(a, b))
                .filter(|&b| {
                    let num: f64 = boxes[a]
                        .iter()
                        .zip(&boxes[b])
                        .zip(k)
                        .map(|((&(alo, ahi), &(blo, bhi)), w)| {
                            w * (blo - ahi).max(alo - bhi).max(0.0)
                        })
                        .sum();
                    num / den < reach
                })
                .collect()
        })
        .collect()
}

/// Skills of each class.
pub(super) fn class_skills(skill_class: &[usize], n_classes: usize) -> Vec<Vec<u32>> {
    let mut out = vec![Vec::new(); n_classes];
    for (s, &c) in skill_class.iter().enumerate() {
        out[c].push(s as u32);
    }
    out
}

/// The faces two task classes of one family share ([`TaskFace`]).
pub(super) fn shared_faces(boxes: &[Vec<(f64, f64)>], family: &[usize]) -> Vec<TaskFace> {
    let mut faces = Vec::new();
    for (a, ba) in boxes.iter().enumerate() {
        for (b, bb) in boxes.iter().enumerate() {
            if a == b || family[a] != family[b] {
                continue;
            }
            for k in 0..ba.len() {
                let touch = ba[k].1 > ba[k].0 && bb[k].1 > bb[k].0 && ba[k].1 == bb[k].0;
                // a range of positive length in common, or one fixed value (a corner or an
                // edge where two boxes merely meet is no face)
                let overlap = (0..ba.len()).filter(|&m| m != k).all(|m| {
                    let (lo, hi) = (ba[m].0.max(bb[m].0), ba[m].1.min(bb[m].1));
                    lo < hi || (ba[m].0 == ba[m].1 && ba[m] == bb[m])
                });
                if touch && overlap {
                    faces.push(TaskFace {
                        family: family[a],
                        lower: a,
                        upper: b,
                        feature: k,
                    });
                }
            }
        }
    }
    faces
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shared_faces_are_touching_ranges_in_one_feature_with_the_others_overlapping() {
        let boxes = vec![
            vec![(0.0, 0.5), (0.0, 1.0)], // 0
            vec![(0.5, 1.0), (0.2, 0.8)], // 1: above 0 in feature 0
            vec![(0.5, 1.0), (1.0, 1.5)], // 2: meets 0 at a corner only
            vec![(0.6, 1.0), (0.0, 1.0)], // 3: a gap from 0; below 2 in feature 1
            vec![(0.5, 1.0), (0.0, 1.0)], // 4: another family
            vec![(0.5, 0.5), (0.0, 1.0)], // 5: a single value in feature 0 has no face there
            vec![(0.0, 0.5), (0.3, 0.3)], // 6: family 2, feature 1 fixed at 0.3
            vec![(0.5, 1.0), (0.3, 0.3)], // 7: above 6 in feature 0, the same fixed value
        ];
        let family = [0, 0, 0, 0, 1, 0, 2, 2];
        let faces: Vec<(usize, usize, usize)> = shared_faces(&boxes, &family)
            .iter()
            .map(|f| (f.lower, f.upper, f.feature))
            .collect();
        assert_eq!(faces, vec![(0, 1, 0), (3, 2, 1), (6, 7, 0)]);
    }
}
