//! Learning curves from the export's `episodes.csv`: per domain, condition and training
//! episode, the mean episode return over participants with its 95% t confidence interval.
//!
//! A participant's returns for one condition and episode are averaged first (there is
//! one in a study export; a repeated condition would give more), so the interval is over
//! participants, the unit the study samples. Rows whose `episode_return` is empty or `NA`
//! are left out.
use crate::error::Result;
use crate::plots::mean_ci;
use crate::table::{Table, is_missing};

/// Columns of `episodes.csv` the learning curves need.
pub const EPISODE_COLUMNS: [&str; 5] = [
    "participant",
    "domain",
    "condition",
    "episode",
    "episode_return",
];

/// One episode of one condition's curve.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CurvePoint {
    /// The episode number (as in the export, 1-based there).
    pub episode: f64,
    /// Participants with a return for this episode.
    pub participants: usize,
    /// Mean over participants of their episode return.
    pub mean: f64,
    /// Lower end of the 95% t confidence interval of the mean (the mean itself for one
    /// participant).
    pub lower: f64,
    /// Upper end.
    pub upper: f64,
}

/// One condition's learning curve.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LearningCurve {
    /// The condition.
    pub condition: String,
    /// Its episodes in increasing order.
    pub points: Vec<CurvePoint>,
}

impl LearningCurve {
    /// The curve up to the last episode that at least half of its participants reached. In a
    /// timed session later episodes are reached only by the quickest few, so their mean is
    /// not the condition's, and the interval over one or two participants is too wide to
    /// read (the export keeps every episode).
    pub fn reached_by_most(&self) -> LearningCurve {
        let everyone = self
            .points
            .iter()
            .map(|p| p.participants)
            .max()
            .unwrap_or(0);
        LearningCurve {
            condition: self.condition.clone(),
            points: self
                .points
                .iter()
                .take_while(|p| 2 * p.participants >= everyone)
                .cloned()
                .collect(),
        }
    }
}

/// The learning curves of `domain`, one per condition: those in `order` first (the
/// models' level order), then any others in sorted order; conditions without episodes
/// in this domain are left out.
pub fn learning_curves(
    episodes: &Table,
    domain: &str,
    order: &[String],
) -> Result<Vec<LearningCurve>> {
    let hint = "episodes.csv must have the study export's columns (see the tamer-analysis \
                crate docs)";
    let [participant, domain_col, condition, episode, value] =
        EPISODE_COLUMNS.map(|c| episodes.column_index(c, hint));
    let (participant, domain_col, condition, episode, value) =
        (participant?, domain_col?, condition?, episode?, value?);
    // (condition, episode, participant, return)
    let mut rows: Vec<(String, f64, String, f64)> = Vec::new();
    for (r, row) in episodes.rows.iter().enumerate() {
        if row[domain_col] != domain || is_missing(&row[value]) {
            continue;
        }
        rows.push((
            row[condition].clone(),
            episodes.number(r, episode)?,
            row[participant].clone(),
            episodes.number(r, value)?,
        ));
    }
    let mut conditions: Vec<String> = order
        .iter()
        .filter(|c| rows.iter().any(|r| &r.0 == *c))
        .cloned()
        .collect();
    let mut others: Vec<String> = rows
        .iter()
        .map(|r| r.0.clone())
        .filter(|c| !order.contains(c))
        .collect();
    others.sort();
    others.dedup();
    conditions.extend(others);

    Ok(conditions
        .into_iter()
        .map(|cond| {
            let mut mine: Vec<&(String, f64, String, f64)> =
                rows.iter().filter(|r| r.0 == cond).collect();
            mine.sort_by(|a, b| a.1.total_cmp(&b.1).then_with(|| a.2.cmp(&b.2)));
            let mut points = Vec::new();
            for same_episode in mine.chunk_by(|a, b| a.1 == b.1) {
                let per_participant: Vec<f64> = same_episode
                    .chunk_by(|a, b| a.2 == b.2)
                    .map(|p| p.iter().map(|r| r.3).sum::<f64>() / p.len() as f64)
                    .collect();
                if let Some((mean, lower, upper)) = mean_ci(&per_participant, 0.95) {
                    points.push(CurvePoint {
                        episode: same_episode[0].1,
                        participants: per_participant.len(),
                        mean,
                        lower,
                        upper,
                    });
                }
            }
            LearningCurve {
                condition: cond,
                points,
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(rows: &[&str]) -> Table {
        Table {
            source_name: "episodes.csv".into(),
            columns: EPISODE_COLUMNS.map(str::to_owned).to_vec(),
            rows: rows
                .iter()
                .map(|r| r.split(',').map(str::to_owned).collect())
                .collect(),
        }
    }

    #[test]
    fn curves_average_participants_per_episode_with_a_t_interval() {
        let episodes = table(&[
            "P1,mc,nlp,1,-200",
            "P2,mc,nlp,1,-180",
            "P3,mc,nlp,1,-190",
            "P1,mc,nlp,2,-150",
            "P1,mc,baseline,1,-170",
            "P1,reach,baseline,1,-5",
            "P2,mc,baseline,1,NA",
        ]);
        let curves = learning_curves(&episodes, "mc", &["baseline".into(), "nlp".into()]).unwrap();
        assert_eq!(curves.len(), 2);
        assert_eq!(curves[0].condition, "baseline");
        assert_eq!(curves[0].points.len(), 1);
        assert_eq!(curves[0].points[0].participants, 1);
        let nlp = &curves[1].points;
        assert_eq!(nlp.len(), 2);
        // -200, -180, -190: mean -190, sd 10, se 10/sqrt(3), qt(0.975, 2) = 4.302653
        assert_eq!(
            (nlp[0].episode, nlp[0].participants, nlp[0].mean),
            (1.0, 3, -190.0)
        );
        let half = 4.302653 * 10.0 / 3f64.sqrt();
        assert!((nlp[0].upper - (-190.0 + half)).abs() < 1e-4, "{nlp:?}");
        assert_eq!((nlp[1].mean, nlp[1].lower), (-150.0, -150.0));
    }

    /// Four participants reach episode 1, two episode 2, one episode 3: the plotted curve
    /// ends at episode 2.
    #[test]
    fn the_plotted_curve_ends_where_fewer_than_half_remain() {
        let episodes = table(&[
            "P1,mc,nlp,1,-200",
            "P2,mc,nlp,1,-190",
            "P3,mc,nlp,1,-180",
            "P4,mc,nlp,1,-170",
            "P1,mc,nlp,2,-150",
            "P2,mc,nlp,2,-140",
            "P1,mc,nlp,3,-100",
        ]);
        let curve = &learning_curves(&episodes, "mc", &[]).unwrap()[0];
        let plotted: Vec<f64> = curve
            .reached_by_most()
            .points
            .iter()
            .map(|p| p.episode)
            .collect();
        assert_eq!(plotted, vec![1.0, 2.0]);
        assert_eq!(curve.points.len(), 3);
    }

    #[test]
    fn a_participants_repeated_episode_counts_once() {
        let episodes = table(&["P1,mc,nlp,1,-200", "P1,mc,nlp,1,-100", "P2,mc,nlp,1,-150"]);
        let curves = learning_curves(&episodes, "mc", &[]).unwrap();
        let point = &curves[0].points[0];
        assert_eq!((point.participants, point.mean), (2, -150.0));
    }
}
