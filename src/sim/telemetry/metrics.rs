//! The table of a run's metrics, each entry once: its name (the column of `sweep.csv` and
//! `compare.csv`, and the key in `summary.json` of those read straight from a field), its
//! label and unit, how it is read of a
//! [`Summary`], how it is printed, and the tables that show it ([`Show`]). The summary's
//! printed table, `sweep.csv`, `compare.csv` and `compare`'s printed table, the trials' table
//! and the sweep figures take their metrics from here, in the table's order: a new metric is
//! one entry here (and the `Summary` field it reads).

use super::summary::Summary;

/// How a metric is read of a run's summary.
#[derive(Clone, Copy)]
pub enum Read {
    /// A moment that may never come (`agreed_at_s`): over trials, the mean when every
    /// trial has one.
    Time(fn(&Summary) -> Option<f64>),
    /// A moment established once a condition has held for the run's dwell (`converged_at_s`):
    /// when it was, and since when the condition holds if it is not yet established, named
    /// (`inside the layers`). Over trials, as [`Read::Time`].
    Established {
        /// The moment, s.
        at: fn(&Summary) -> Option<f64>,
        /// Since when the condition holds, not yet for the dwell, s.
        since: fn(&Summary) -> Option<f64>,
        /// The condition, as the printed summary names it.
        holds: &'static str,
    },
    /// A number every run has: over trials, the mean.
    Value(fn(&Summary) -> f64),
}

/// How a number is printed (a moment always as `0.272 s`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Format {
    /// `0.100000`: this many decimals.
    Fixed(usize),
    /// `2.280e-6`: this many decimals of the mantissa.
    Sci(usize),
}

/// A table that shows a metric.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Show {
    /// The printed summary of a run.
    Summary,
    /// `sweep.csv` (a row per run).
    Sweep,
    /// `compare.csv` and `compare`'s printed table (a row per law).
    Compare,
    /// The printed table of `--trials` (a row per trial).
    Trials,
    /// A panel of each sweep figure.
    SweepFigure,
    /// A panel of each sweep figure when the teams steer by bearings (some run's directions
    /// disagreed or agreed late).
    SweepFigureWithBearings,
}

/// One metric.
#[derive(Clone, Copy)]
pub struct Metric {
    /// Its name: the summary's key, the CSV files' column.
    pub name: &'static str,
    /// Its label on a figure's axis and in tables (without the unit).
    pub label: &'static str,
    /// Its unit (SI, as `summary.json` has it).
    pub unit: &'static str,
    /// How it is read.
    pub read: Read,
    /// How its number is printed.
    pub format: Format,
    /// The tables that show it.
    pub shows: &'static [Show],
}

impl Metric {
    /// Its axis label: `converged at (s)`.
    pub fn axis(&self) -> String {
        format!("{} ({})", self.label, self.unit)
    }

    /// Whether `table` shows it.
    pub fn shown_in(&self, table: Show) -> bool {
        self.shows.contains(&table)
    }

    /// Its value for one run.
    pub fn of(&self, summary: &Summary) -> Option<f64> {
        match self.read {
            Read::Time(f) | Read::Established { at: f, .. } => f(summary),
            Read::Value(f) => Some(f(summary)),
        }
    }

    /// Its value over runs (trials): the mean (of a time: when every run has one).
    pub fn mean(&self, runs: &[Summary]) -> Option<f64> {
        let values: Option<Vec<f64>> = runs.iter().map(|s| self.of(s)).collect();
        values.filter(|v| !v.is_empty()).map(|v| v.iter().sum::<f64>() / v.len() as f64)
    }

    /// Its number as printed, with its unit: `0.272 s`, `2.280e-6 m`.
    pub fn text(&self, value: f64) -> String {
        match self.read {
            Read::Time(_) | Read::Established { .. } => format!("{value:.3} s"),
            Read::Value(_) => format!("{} {}", self.number(value), self.unit),
        }
    }

    /// Its number as printed, without the unit.
    pub fn number(&self, value: f64) -> String {
        match self.format {
            Format::Fixed(d) => format!("{value:.d$}"),
            Format::Sci(d) => format!("{value:.d$e}"),
        }
    }

    /// Its line of the printed summary: the number with its unit, or for a moment not come
    /// `never`, or `not established (inside the layers since 0.5 s, less than the 0.1 s
    /// dwell)`.
    pub fn summary_text(&self, summary: &Summary) -> String {
        match (self.read, self.of(summary)) {
            (_, Some(v)) => self.text(v),
            (Read::Established { since, holds, .. }, None) => match since(summary) {
                Some(t) => {
                    format!("not established ({holds} since {t:.3} s, less than the {} s dwell)", summary.dwell_s)
                }
                None => "never".into(),
            },
            (_, None) => "never".into(),
        }
    }

    /// Its cell of the trials' table: the number without its unit (the header has it), or
    /// `never`, or `not est.`.
    pub fn trial_cell(&self, summary: &Summary) -> String {
        match (self.read, self.of(summary)) {
            (Read::Time(_) | Read::Established { .. }, Some(t)) => format!("{t:.3}"),
            (Read::Value(_), Some(v)) => self.number(v),
            (Read::Established { since, .. }, None) if since(summary).is_some() => "not est.".into(),
            (_, None) => "never".into(),
        }
    }
}

const fn metric(
    name: &'static str,
    label_unit: (&'static str, &'static str),
    read: Read,
    format: Format,
    shows: &'static [Show],
) -> Metric {
    Metric { name, label: label_unit.0, unit: label_unit.1, read, format, shows }
}

use Format::{Fixed, Sci};
use Show::{Compare, Summary as Printed, Sweep, SweepFigure, SweepFigureWithBearings, Trials};

/// Every metric, in the order the tables show them.
pub const METRICS: &[Metric] = &[
    metric(
        "converged_at_s",
        ("converged at", "s"),
        Read::Established { at: |s| s.converged_at_s, since: |s| s.inside_layers_since_s, holds: "inside the layers" },
        Fixed(3),
        &[Printed, Sweep, Compare, Trials, SweepFigure],
    ),
    metric(
        "settled_at_s",
        ("settled at", "s"),
        Read::Established { at: |s| s.settled_at_s, since: |s| s.settled_since_s, holds: "settled" },
        Fixed(3),
        &[Printed, Sweep, Compare, SweepFigure],
    ),
    metric(
        "final_speed_along_m_s",
        ("final speed along", "m/s"),
        Read::Value(|s| s.final_speed_along_m_s),
        Fixed(6),
        &[Printed, Sweep, Trials],
    ),
    metric(
        "final_speed_across_m_s",
        ("final speed across", "m/s"),
        Read::Value(|s| s.final_speed_across_m_s),
        Sci(3),
        &[Printed, Sweep],
    ),
    metric(
        "speed_error_along_m_s",
        ("speed error along", "m/s"),
        Read::Value(|s| s.final_speed_along_m_s - s.target_speed_m_s),
        Sci(3),
        &[Compare],
    ),
    metric(
        "speed_error_across_m_s",
        ("speed error across", "m/s"),
        Read::Value(|s| s.final_speed_across_m_s),
        Sci(3),
        &[Compare],
    ),
    metric(
        "max_lateral_drift_m",
        ("max lateral drift", "m"),
        Read::Value(|s| s.max_lateral_drift_m),
        Sci(3),
        &[Printed, Sweep, Compare, SweepFigure],
    ),
    metric(
        "max_rotation_rad",
        ("max rotation", "rad"),
        Read::Value(|s| s.max_rotation_rad),
        Sci(3),
        &[Printed, Sweep, Compare],
    ),
    metric(
        "mean_internal_force_n",
        ("mean internal force", "N"),
        Read::Value(|s| s.mean_internal_force_n),
        Fixed(4),
        &[Printed, Sweep, Compare],
    ),
    metric(
        "max_internal_force_n",
        ("max internal force", "N"),
        Read::Value(|s| s.max_internal_force_n),
        Fixed(4),
        &[Printed, Compare],
    ),
    metric("mean_effort_n", ("mean effort", "N"), Read::Value(|s| s.mean_effort_n), Fixed(4), &[Printed, Compare]),
    metric(
        "agreed_at_s",
        ("agreed within 1 deg at", "s"),
        Read::Time(|s| s.agreed_at_s),
        Fixed(3),
        &[Sweep, SweepFigureWithBearings],
    ),
    metric(
        "final_disagreement_deg",
        ("final disagreement", "deg"),
        Read::Value(|s| s.final_disagreement_deg),
        Fixed(4),
        &[Sweep],
    ),
    metric(
        "max_grip_force_n",
        ("max grip force", "N"),
        Read::Value(|s| s.max_grip_force_n),
        Fixed(4),
        &[Printed, Sweep, Compare, Trials, SweepFigure],
    ),
    metric(
        "mean_measured_internal_force_n",
        ("measured int. force", "N"),
        Read::Value(|s| s.mean_measured_internal_force_n),
        Fixed(4),
        &[Printed, Sweep, Compare, SweepFigure],
    ),
    metric(
        "goal_reached_at_s",
        ("goal reached at", "s"),
        Read::Time(|s| s.goal.as_ref().and_then(|g| g.goal_reached_at_s)),
        Fixed(3),
        &[Sweep, Compare, Trials],
    ),
    metric(
        "grasps_broken",
        ("grasps broken", "grasps"),
        Read::Value(|s| s.grasps_broken as f64),
        Fixed(0),
        &[Sweep, Compare],
    ),
];

/// The metric named `name`.
pub fn named(name: &str) -> Option<&'static Metric> {
    METRICS.iter().find(|m| m.name == name)
}

/// The metrics `table` shows, in order.
pub fn shown_in(table: Show) -> impl Iterator<Item = &'static Metric> {
    METRICS.iter().filter(move |m| m.shown_in(table))
}

/// `sweep.csv`'s metrics, in order.
pub fn sweep() -> impl Iterator<Item = &'static Metric> {
    shown_in(Show::Sweep)
}

/// `compare.csv`'s metrics, in order.
pub fn compare() -> impl Iterator<Item = &'static Metric> {
    shown_in(Show::Compare)
}

/// The columns after the parameters: the team size, whether the run finished, its metrics
/// (SI units, as in `summary.json`) and the error of a failed run.
pub static METRIC_COLUMNS: std::sync::LazyLock<Vec<&'static str>> = std::sync::LazyLock::new(|| {
    let mut columns = vec!["team_size", "status"];
    columns.extend(sweep().map(|m| m.name));
    columns.push("error");
    columns
});

/// The swept parameters' columns of a `sweep.csv` header.
pub fn swept_columns(header: &[String]) -> Vec<String> {
    let end = header.iter().position(|h| h == METRIC_COLUMNS[0]).unwrap_or(header.len());
    header.iter().take(end).skip(1).cloned().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_every_table_reads_what_its_name_says() {
        let mut names: Vec<&str> = METRICS.iter().map(|m| m.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), METRICS.len());
        // Each metric's reading is its own summary field: a summary with distinct values.
        let summary = Summary {
            converged_at_s: Some(1.0),
            settled_at_s: Some(2.0),
            final_speed_along_m_s: 3.0,
            final_speed_across_m_s: 4.0,
            max_lateral_drift_m: 5.0,
            max_rotation_rad: 6.0,
            mean_internal_force_n: 7.0,
            max_internal_force_n: 8.0,
            mean_effort_n: 9.0,
            agreed_at_s: Some(10.0),
            final_disagreement_deg: 11.0,
            target_speed_m_s: 0.5,
            goal: Some(super::super::summary::GoalSummary { goal_reached_at_s: Some(12.0), ..Default::default() }),
            ..Summary::default()
        };
        let json = serde_json::to_value(&summary).unwrap();
        for m in METRICS {
            let want = match m.name {
                "speed_error_along_m_s" => 2.5,
                "speed_error_across_m_s" => 4.0,
                name => json[name].as_f64().unwrap(),
            };
            assert_eq!(m.of(&summary), Some(want), "{}", m.name);
        }
        // A time some trial never reached has no mean; a value has.
        let mut never = summary.clone();
        never.converged_at_s = None;
        assert_eq!(named("converged_at_s").unwrap().mean(&[summary.clone(), never.clone()]), None);
        assert_eq!(named("max_rotation_rad").unwrap().mean(&[summary, never]), Some(6.0));
    }

    #[test]
    fn each_metric_prints_as_its_entry_says() {
        let mut summary =
            Summary { dwell_s: 1.0, max_lateral_drift_m: 2.28e-6, final_speed_along_m_s: 0.1, ..Summary::default() };
        let converged = named("converged_at_s").unwrap();
        // Not come, not begun, reached:
        assert_eq!(converged.summary_text(&summary), "never");
        assert_eq!(converged.trial_cell(&summary), "never");
        summary.inside_layers_since_s = Some(0.5);
        assert_eq!(
            converged.summary_text(&summary),
            "not established (inside the layers since 0.500 s, less than the 1 s dwell)"
        );
        assert_eq!(converged.trial_cell(&summary), "not est.");
        summary.converged_at_s = Some(0.2724);
        assert_eq!(converged.summary_text(&summary), "0.272 s");
        assert_eq!(converged.trial_cell(&summary), "0.272");
        assert_eq!(named("max_lateral_drift_m").unwrap().summary_text(&summary), "2.280e-6 m");
        assert_eq!(named("final_speed_along_m_s").unwrap().summary_text(&summary), "0.100000 m/s");
        assert_eq!(named("final_speed_along_m_s").unwrap().trial_cell(&summary), "0.100000");
        // A time that is not established-after-a-dwell has no "not est.".
        assert_eq!(named("agreed_at_s").unwrap().trial_cell(&summary), "never");
        // The printed summary has exactly the metrics the table shows there, in its order.
        let text = summary.to_string();
        let mut at = 0;
        for m in METRICS {
            let found = text.lines().position(|l| l.trim_start().starts_with(&format!("{}  ", m.label)));
            assert_eq!(found.is_some(), m.shown_in(Show::Summary), "{}", m.name);
            if let Some(line) = found {
                assert!(line > at, "{} is out of the table's order", m.name);
                at = line;
            }
        }
    }
}
