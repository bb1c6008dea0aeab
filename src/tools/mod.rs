//! Tools over scenes and run files: the stability analysis of Sec. V and the figures.

pub mod analysis;
pub mod figures;
