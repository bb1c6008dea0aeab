//! The printed summary of a run (what the command line prints at the end): its facts, then
//! the metrics the metrics table shows there ([`super::metrics::Show::Summary`]), in that
//! table's order, then what the run had (radio, events, contacts, supervisor) when it had it.

use super::metrics::{Show, shown_in};
use super::summary::Summary;
use std::fmt;

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut rows: Vec<(&str, String)> = vec![
            ("scene", self.scene.clone()),
            ("robots", self.robots.to_string()),
            ("steps", format!("{} x {} s = {:.3} s", self.steps, self.dt, self.simulated_s)),
            ("controller", self.controller.clone()),
        ];
        rows.extend(shown_in(Show::Summary).map(|m| (m.label, m.summary_text(self))));
        rows.extend([
            ("wall time", format!("{:.3} s ({:.0} steps/s)", self.wall_s, self.steps_per_s)),
            ("real-time factor", format!("{:.1}x", self.real_time_factor)),
        ]);
        if self.messages_sent > 0 || self.final_disagreement_deg > 0.0 {
            let agreed = self.agreed_at_s.map(|t| format!("{t:.3} s")).unwrap_or_else(|| "never".into());
            rows.push((
                "directions",
                format!(
                    "disagree by {:.4} deg at the end (agreed within 1 deg from {agreed}); load heading off by {:.4} deg",
                    self.final_disagreement_deg, self.heading_error_final_deg
                ),
            ));
            rows.push((
                "radio",
                format!(
                    "{} messages sent, {} delivered, {} lost",
                    self.messages_sent, self.messages_delivered, self.messages_lost
                ),
            ));
        }
        if !self.events.is_empty() {
            let recovered = self.events.iter().filter(|e| e.recovered_at_s.is_some()).count();
            rows.push(("events", format!("{} (the team recovered after {recovered})", self.events.len())));
        }
        if !self.events_not_reached.is_empty() {
            let list: Vec<String> = self.events_not_reached.iter().map(|i| format!("events[{i}]")).collect();
            rows.push(("events not reached", format!("{} (the run ended before they took effect)", list.join(", "))));
        }
        if self.contacts > 0 || self.colliders {
            rows.push((
                "contacts",
                format!(
                    "{} begun; largest impulse {:.3e} N s, deepest penetration {:.3e} m",
                    self.contacts, self.max_contact_impulse_n_s, self.max_penetration_m
                ),
            ));
        }
        if let Some(s) = &self.supervisor {
            let reached = s.reached_at_s.iter().filter(|r| r.is_some()).count();
            rows.push((
                "waypoints",
                format!(
                    "{reached} of {} reached; cross-track error max {:.4} m, rms {:.4} m",
                    s.waypoints.len(),
                    s.max_cross_track_m,
                    s.rms_cross_track_m
                ),
            ));
        }
        if self.status != "complete" {
            rows.insert(0, ("status", format!("{} after {} steps", self.status, self.completed_steps)));
        }
        for (k, v) in rows {
            writeln!(f, "{k:>20}  {v}")?;
        }
        Ok(())
    }
}
