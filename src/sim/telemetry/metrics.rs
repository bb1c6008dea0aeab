//! The table of a run's metrics, each entry once: its name (the key in `summary.json`, the
//! column of `sweep.csv` and `compare.csv`), its unit, its label (the figures' axes), how it is
//! read of a [`Summary`], and the tables that show it. `sweep.csv`'s and `compare.csv`'s
//! columns, `compare`'s printed table and the sweep figures' labels take their metrics from
//! here, in the table's order. (The summary's printed table and the trials' table still list
//! theirs by hand.)

use super::summary::Summary;

/// How a metric is read of a run's summary.
#[derive(Clone, Copy)]
pub enum Read {
    /// A moment that may never come (`converged_at_s`): over trials, the mean when every
    /// trial has one.
    Time(fn(&Summary) -> Option<f64>),
    /// A number every run has: over trials, the mean.
    Value(fn(&Summary) -> f64),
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
    /// Whether `sweep.csv` has it (a row per run).
    pub sweep: bool,
    /// Whether `compare.csv` and the compare table have it (a row per law).
    pub compare: bool,
}

impl Metric {
    /// Its axis label: `converged at (s)`.
    pub fn axis(&self) -> String {
        format!("{} ({})", self.label, self.unit)
    }

    /// Its value for one run.
    pub fn of(&self, summary: &Summary) -> Option<f64> {
        match self.read {
            Read::Time(f) => f(summary),
            Read::Value(f) => Some(f(summary)),
        }
    }

    /// Its value over runs (trials): the mean (of a time: when every run has one).
    pub fn mean(&self, runs: &[Summary]) -> Option<f64> {
        let values: Option<Vec<f64>> = runs.iter().map(|s| self.of(s)).collect();
        values.filter(|v| !v.is_empty()).map(|v| v.iter().sum::<f64>() / v.len() as f64)
    }
}

const fn metric(
    name: &'static str,
    label_unit: (&'static str, &'static str),
    read: Read,
    sweep: bool,
    compare: bool,
) -> Metric {
    Metric { name, label: label_unit.0, unit: label_unit.1, read, sweep, compare }
}

/// Every metric, in the order the tables show them.
pub const METRICS: &[Metric] = &[
    metric("converged_at_s", ("converged at", "s"), Read::Time(|s| s.converged_at_s), true, true),
    metric("settled_at_s", ("settled at", "s"), Read::Time(|s| s.settled_at_s), true, true),
    metric(
        "final_speed_along_m_s",
        ("final speed along", "m/s"),
        Read::Value(|s| s.final_speed_along_m_s),
        true,
        false,
    ),
    metric(
        "final_speed_across_m_s",
        ("final speed across", "m/s"),
        Read::Value(|s| s.final_speed_across_m_s),
        true,
        false,
    ),
    metric(
        "speed_error_along_m_s",
        ("speed error along", "m/s"),
        Read::Value(|s| s.final_speed_along_m_s - s.target_speed_m_s),
        false,
        true,
    ),
    metric(
        "speed_error_across_m_s",
        ("speed error across", "m/s"),
        Read::Value(|s| s.final_speed_across_m_s),
        false,
        true,
    ),
    metric("max_lateral_drift_m", ("max lateral drift", "m"), Read::Value(|s| s.max_lateral_drift_m), true, true),
    metric("max_rotation_rad", ("max rotation", "rad"), Read::Value(|s| s.max_rotation_rad), true, true),
    metric("mean_internal_force_n", ("mean internal force", "N"), Read::Value(|s| s.mean_internal_force_n), true, true),
    metric("max_internal_force_n", ("max internal force", "N"), Read::Value(|s| s.max_internal_force_n), false, true),
    metric("mean_effort_n", ("mean effort", "N"), Read::Value(|s| s.mean_effort_n), false, true),
    metric("agreed_at_s", ("agreed within 1 deg at", "s"), Read::Time(|s| s.agreed_at_s), true, false),
    metric(
        "final_disagreement_deg",
        ("final disagreement", "deg"),
        Read::Value(|s| s.final_disagreement_deg),
        true,
        false,
    ),
];

/// The metric named `name`.
pub fn named(name: &str) -> Option<&'static Metric> {
    METRICS.iter().find(|m| m.name == name)
}

/// `sweep.csv`'s metrics, in order.
pub fn sweep() -> impl Iterator<Item = &'static Metric> {
    METRICS.iter().filter(|m| m.sweep)
}

/// `compare.csv`'s metrics, in order.
pub fn compare() -> impl Iterator<Item = &'static Metric> {
    METRICS.iter().filter(|m| m.compare)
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
}
