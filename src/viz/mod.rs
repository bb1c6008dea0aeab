//! The interactive window: watch, steer and perturb a transport run live.
//!
//! The window owns a headless [`host::SimHost`] and steps it a whole number of fixed steps
//! per frame ([`host::StepBudget`]); drawing and the panel only read the simulation, and the
//! user's actions (the broadcast target and gains, a failed actuator, a push on the load)
//! are written into the same components a scene sets. [`host`] needs no rendering; the
//! rest is built with the `window` cargo feature.

pub mod host;

#[cfg(feature = "window")]
mod draw;
#[cfg(feature = "window")]
mod panel;
#[cfg(feature = "window")]
mod state;
#[cfg(feature = "window")]
mod window;

#[cfg(feature = "window")]
pub use state::{SmokeTest, WindowOptions};
#[cfg(feature = "window")]
pub use window::run_window;

/// Whether a display is available for a window (an X11 or Wayland session).
pub fn display_available() -> bool {
    ["DISPLAY", "WAYLAND_DISPLAY"].iter().any(|v| std::env::var_os(v).is_some_and(|s| !s.is_empty()))
}
