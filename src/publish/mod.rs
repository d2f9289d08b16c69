//! Publishing: the figures (one colour per variant across every figure) and the paper's claims,
//! as data, measured on the ablations' runs. The galleries' renders are `crate::render`.

mod claims;
mod paths_plot;
mod plots;
mod tables;
mod transfer_plot;

pub use claims::{claims_markdown, claims_path};
pub use paths_plot::{plot_episode_paths, EpisodePath, PathPanel};
pub use plots::{plot_coverage, plot_panels, register_font, variant_color, variant_label, Curve, Panel};
pub use tables::seed_table_header;
pub use transfer_plot::{plot_transfer_outcomes, OutcomeBar, OUTCOME_COLORS};
