//! Figures (SVG/PNG via plotters). Never computes physics.
